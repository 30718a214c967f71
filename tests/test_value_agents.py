"""GCIQL, QRL and CRL: OGBench's parameter counts, each loss against NumPy on hand-made batches,
what trains what, the IQE quasimetric, and a short PointMaze run that beats a random policy."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hgr_mjx import pipeline, tasks
from hgr_mjx.agents import common, crl, gcbc, gciql, qrl, registry
from hgr_mjx.data.dataset import from_npz
from hgr_mjx.envs.locomaze import maps
from hgr_mjx.evaluation import rollout
from hgr_mjx.envs.registry import make_env
from tests.test_agents import _hand_batch, tiny


def _count(tree) -> int:
    return sum(x.size for x in jax.tree_util.tree_leaves(tree))


def _grads(loss_fn, params):
    return jax.jit(jax.grad(lambda q: loss_fn(q)[0]))(params)


def _trained(grads) -> set[str]:
    """The top-level parameter entries with a nonzero gradient."""
    return {k for k, g in grads.items() if sum(float(jnp.abs(x).sum()) for x in jax.tree_util.tree_leaves(g)) > 0}


def _logn(mean, x):
    return -0.5 * ((x - mean) ** 2).sum(-1) - 0.5 * mean.shape[-1] * np.log(2 * np.pi)


def _np_ddpg_bc(q, mean, actions, alpha):
    return -q.mean() / (np.abs(q).mean() + 1e-6) - alpha * _logn(mean, actions).mean()


def test_parameter_counts_match_ogbench_table():
    """Ant dims (29-D obs, 8-D actions): OGBench's 3.37M (GCIQL), 2.42M (QRL), 3.79M (CRL)."""
    want = {'gciql': (3.37, dict(value=559_105, critic=1_126_402, target_critic=1_126_402, actor=559_624)),
            'qrl': (2.42, dict(value=806_401, dynamics=1_057_792, log_lam=1, actor=559_624)),
            'crl': (3.79, dict(phi=1_620_992, psi=1_612_800, actor=559_624))}
    for name, (millions, parts) in want.items():
        spec = registry.make_agent(name)
        params = jax.eval_shape(lambda: spec.module.init(jax.random.PRNGKey(0), 29, 8, spec.config).params)
        assert {k: _count(v) for k, v in params.items()} == parts, name
        assert round(_count(params) / 1e6, 2) == millions, name


def test_ddpg_bc_is_scale_free_in_q():
    """-E q / sg(E|q|) - alpha E log pi: scaling q leaves the loss and its gradient unchanged."""
    rng = np.random.default_rng(0)
    x, lp = jnp.asarray(rng.normal(size=(16, 3))), jnp.asarray(rng.normal(size=16))
    w = jnp.asarray([0.5, -1.0, 2.0])
    loss = lambda w, c: common.ddpg_bc_loss(c * (x @ w), lp, 0.3)[0]  # noqa: E731
    q = np.asarray(x @ w)
    np.testing.assert_allclose(loss(w, 1.0), -q.mean() / (np.abs(q).mean() + 1e-6) - 0.3 * np.asarray(lp).mean(),
                               rtol=1e-5)
    np.testing.assert_allclose(jax.grad(loss)(w, 10.0), jax.grad(loss)(w, 1.0), rtol=1e-4)
    np.testing.assert_allclose(loss(w, 10.0), loss(w, 1.0), rtol=1e-5)


# --- GCIQL ------------------------------------------------------------------------------------------------------


def _gciql():
    spec = tiny('gciql')
    st = gciql.init(jax.random.PRNGKey(0), 3, 2, spec.config)
    p = {**st.params, 'target_critic': jax.tree_util.tree_map(lambda x: 0.8 * x + 0.01, st.params['critic'])}
    return p, st.hparams, gciql.networks(spec.config, 2), _hand_batch(seed=3)


def test_gciql_losses_against_numpy():
    p, hp, n, b = _gciql()
    s, s2, a, g, ga = (np.asarray(b[k]) for k in ('observations', 'next_observations', 'actions', 'value_goals',
                                                   'actor_goals'))
    V = lambda x, y: np.asarray(n.value.apply(p['value'], np.concatenate([x, y], -1)))[0]  # noqa: E731
    Q = lambda w, x, act, y: np.asarray(n.critic.apply(p[w], np.concatenate([x, y, act], -1)))  # noqa: E731
    q_t, v = Q('target_critic', s, a, g).min(0), V(s, g)
    ref_v = (np.where(q_t - v >= 0, 0.9, 0.1) * (q_t - v) ** 2).mean()
    target = np.asarray(b['rewards']) + 0.99 * np.asarray(b['masks']) * V(s2, g)
    ref_q = ((Q('critic', s, a, g) - target) ** 2).sum(0).mean()
    mean = np.asarray(n.actor.apply(p['actor'], np.concatenate([s, ga], -1)))
    ref_pi = _np_ddpg_bc(Q('critic', s, np.clip(mean, -1, 1), ga).min(0), mean, a, 0.3)
    np.testing.assert_allclose(gciql.value_loss(p, b, hp, n)[0], ref_v, rtol=1e-4)
    np.testing.assert_allclose(gciql.critic_loss(p, b, hp, n)[0], ref_q, rtol=1e-4)
    np.testing.assert_allclose(gciql.actor_loss(p, b, hp, n)[0], ref_pi, rtol=1e-4)
    total, m = gciql.total_loss(p, b, hp, None, tiny('gciql').config, 2)
    np.testing.assert_allclose(total, m['value/loss'] + m['critic/loss'] + m['actor/loss'], rtol=1e-6)


def test_gciql_gradient_routing_and_target():
    """V learns from the value loss only, Q from the critic loss only, the actor from its own loss;
    the target critic from none: it is the Polyak average of the pre-update critic."""
    p, hp, n, b = _gciql()
    assert _trained(_grads(lambda q: gciql.value_loss(q, b, hp, n), p)) == {'value'}
    assert _trained(_grads(lambda q: gciql.critic_loss(q, b, hp, n), p)) == {'critic'}
    assert _trained(_grads(lambda q: gciql.actor_loss(q, b, hp, n), p)) == {'actor'}
    spec = tiny('gciql')
    st = gciql.init(jax.random.PRNGKey(0), 3, 2, spec.config)
    st = st.replace(params={**st.params, 'target_critic': jax.tree_util.tree_map(jnp.zeros_like, st.params['critic'])})
    new, metrics = jax.jit(gciql.update, static_argnums=2)(st, b, spec.config)
    for x, y in zip(jax.tree_util.tree_leaves(new.params['target_critic']), jax.tree_util.tree_leaves(st.params['critic'])):
        np.testing.assert_allclose(x, 0.005 * y, rtol=1e-6)
    assert sorted(new.opt_state.mu) == ['actor', 'critic', 'value'] and np.isfinite(float(metrics['grad_norm']))


# --- QRL --------------------------------------------------------------------------------------------------------


def np_union_lengths(x: np.ndarray, y: np.ndarray, k: int) -> np.ndarray:
    """Per component of k intervals, the length of the union of [x_j, y_j] over x_j < y_j (merged by hand)."""
    x, y = x.reshape(*x.shape[:-1], -1, k), y.reshape(*y.shape[:-1], -1, k)
    out = np.zeros(x.shape[:-1])
    for idx in np.ndindex(*x.shape[:-1]):
        spans = sorted((a, b) for a, b in zip(x[idx], y[idx]) if a < b)
        total, lo, hi = 0.0, None, None
        for a, b in spans:
            if hi is None or a > hi:
                total += 0.0 if hi is None else hi - lo
                lo, hi = a, b
            else:
                hi = max(hi, b)
        out[idx] = total + (0.0 if hi is None else hi - lo)
    return out


def test_iqe_is_the_length_of_the_interval_union():
    rng = np.random.default_rng(0)
    x, y = rng.normal(size=(40, 24)), rng.normal(size=(40, 24))
    y[:5] = x[:5]  # d(x, x) = 0
    y[5:10, :8] = x[5:10, :8] - 1.0  # a component with only empty intervals
    x[10:15, 8:12] = x[10:15, 8:9]  # intervals with the same start
    x[15:20, 16:20], y[15:20, 16:20] = 0.25, 1.5  # identical intervals
    got = np.asarray(qrl.iqe_components(jnp.asarray(x, jnp.float32), jnp.asarray(y, jnp.float32), 8))
    np.testing.assert_allclose(got, np_union_lengths(x, y, 8), rtol=1e-5, atol=1e-6)
    assert got.shape == (40, 3) and np.all(got[:5] == 0) and np.all(got[5:10, 0] == 0)
    assert np.all(got[15:20, 2] >= 1.25 - 1e-6)
    value = qrl.IQEValue((16,), 24, 8)
    params = value.init(jax.random.PRNGKey(0), jnp.zeros((1, 3)), jnp.zeros((1, 3)))
    z = [jnp.asarray(rng.normal(size=(200, 24)), jnp.float32) for _ in range(3)]
    d = lambda u, v: np.asarray(value.apply(params, u, v, method=qrl.IQEValue.distance))  # noqa: E731
    assert np.all(d(z[0], z[2]) <= d(z[0], z[1]) + d(z[1], z[2]) + 1e-5)  # a quasimetric: triangle inequality
    assert np.abs(d(z[0], z[1]) - d(z[1], z[0])).max() > 0.1  # and not symmetric
    comps = np_union_lengths(np.asarray(z[0]), np.asarray(z[1]), 8)
    np.testing.assert_allclose(d(z[0], z[1]), 0.5 * comps.mean(-1) + 0.5 * comps.max(-1), rtol=1e-5)  # mix 0 -> 1/2


def _qrl():
    spec = tiny('qrl', latent_dim=16)
    st = qrl.init(jax.random.PRNGKey(0), 3, 2, spec.config)
    b = _hand_batch(seed=4)
    b['next_observations'] = b['observations'] + 3.0 * b['next_observations']  # far steps: the constraint is violated
    return {**st.params, 'log_lam': jnp.float32(0.3)}, st.hparams, qrl.networks(spec.config, 2), b


def test_qrl_losses_share_one_phi_call():
    """total_loss encodes the batch once (`codes`) and hands the codes to every loss: the same values
    and gradients as each loss encoding for itself."""
    p, hp, n, b = _qrl()
    z = qrl.codes(p, b, n)
    enc = lambda x: n.value.apply(p['value'], x, method=qrl.IQEValue.encode)  # noqa: E731
    for k in ('observations', 'next_observations', 'value_goals', 'actor_goals'):
        np.testing.assert_allclose(z[k], enc(b[k]), rtol=1e-5, atol=1e-6)
    for f in qrl.LOSSES:
        np.testing.assert_allclose(f(p, b, hp, n, z)[0], f(p, b, hp, n)[0], rtol=1e-5)
    cfg = tiny('qrl', latent_dim=16).config
    shared = _grads(lambda q: qrl.total_loss(q, b, hp, None, cfg, 2), p)
    alone = _grads(lambda q: (sum(f(q, b, hp, n)[0] for f in qrl.LOSSES),), p)
    jax.tree_util.tree_map(lambda u, v: np.testing.assert_allclose(u, v, rtol=1e-4, atol=1e-5), shared, alone)


def test_qrl_losses_against_numpy():
    p, hp, n, b = _qrl()
    s, s2, a, g, ga = (np.asarray(b[k]) for k in ('observations', 'next_observations', 'actions', 'value_goals',
                                                   'actor_goals'))
    enc = lambda x: np.asarray(n.value.apply(p['value'], jnp.asarray(x), method=qrl.IQEValue.encode))  # noqa: E731
    mix = 1 / (1 + np.exp(-float(p['value']['params']['mix'])))

    def d(zx, zy):
        c = np_union_lengths(zx, zy, 8)
        return mix * c.mean(-1) + (1 - mix) * c.max(-1)

    lam = np.exp(0.3)
    d_neg, d_pos = d(enc(s), enc(g)), d(enc(s), enc(s2))
    violation = (np.maximum(d_pos - 1, 0) ** 2).mean()
    assert violation > 0.05
    ref_v = (100 * np.log1p(np.exp(5 - d_neg / 100))).mean() + lam * violation
    f = lambda z, act: z + np.asarray(n.dynamics.apply(p['dynamics'], np.concatenate([z, act], -1)))  # noqa: E731
    pred = f(enc(s), a)
    ref_dyn = (d(enc(s2), pred) + d(pred, enc(s2))).mean() / 2
    mean = np.asarray(n.actor.apply(p['actor'], np.concatenate([s, ga], -1)))
    ref_pi = _np_ddpg_bc(-d(f(enc(s), np.clip(mean, -1, 1)), enc(ga)), mean, a, 0.003)
    np.testing.assert_allclose(qrl.value_loss(p, b, hp, n)[0], ref_v, rtol=1e-4)
    np.testing.assert_allclose(qrl.lambda_loss(p, b, hp, n)[0], lam * (0.05 - violation), rtol=1e-4)
    np.testing.assert_allclose(qrl.dynamics_loss(p, b, hp, n)[0], ref_dyn, rtol=1e-4)
    np.testing.assert_allclose(qrl.actor_loss(p, b, hp, n)[0], ref_pi, rtol=1e-4)


def test_qrl_gradient_routing_and_the_dual_step():
    """phi (and the IQE mix) learn from the distance and dynamics losses, f from the dynamics loss,
    log lambda from its own loss only, rising while one-step distances break the constraint."""
    p, hp, n, b = _qrl()
    assert _trained(_grads(lambda q: qrl.value_loss(q, b, hp, n), p)) == {'value'}
    assert _trained(_grads(lambda q: qrl.lambda_loss(q, b, hp, n), p)) == {'log_lam'}
    assert _trained(_grads(lambda q: qrl.dynamics_loss(q, b, hp, n), p)) == {'value', 'dynamics'}
    assert _trained(_grads(lambda q: qrl.actor_loss(q, b, hp, n), p)) == {'actor'}
    assert float(_grads(lambda q: qrl.lambda_loss(q, b, hp, n), p)['log_lam']) < 0  # descent raises lambda
    near = {**b, 'next_observations': b['observations']}  # d(s, s) = 0: the constraint holds with room
    assert float(_grads(lambda q: qrl.lambda_loss(q, near, hp, n), p)['log_lam']) > 0  # ... and lambda falls


# --- CRL --------------------------------------------------------------------------------------------------------


def test_crl_losses_against_numpy_and_routing():
    """In-batch binary NCE on the (B, B) logits of both members; DDPG+BC on the min member's logit."""
    spec = tiny('crl', latent_dim=8)
    st = crl.init(jax.random.PRNGKey(0), 3, 2, spec.config)
    p, hp, n, b = st.params, st.hparams, crl.networks(spec.config, 2), _hand_batch(seed=6)
    s, a, g, ga = (np.asarray(b[k]) for k in ('observations', 'actions', 'value_goals', 'actor_goals'))
    phi = lambda x, act: np.asarray(n.phi.apply(p['phi'], np.concatenate([x, act], -1)))  # noqa: E731
    psi = lambda y: np.asarray(n.psi.apply(p['psi'], y))  # noqa: E731
    logits = np.einsum('eik,ejk->eij', phi(s, a), psi(g)) / np.sqrt(8)
    eye = np.eye(len(s), dtype=bool)[None]
    ref_c = np.where(eye, np.log1p(np.exp(-logits)), np.log1p(np.exp(logits))).mean()
    mean = np.asarray(n.actor.apply(p['actor'], np.concatenate([s, ga], -1)))
    q = (phi(s, np.clip(mean, -1, 1)) * psi(ga)).sum(-1).min(0) / np.sqrt(8)
    np.testing.assert_allclose(crl.contrastive_loss(p, b, hp, n)[0], ref_c, rtol=1e-4)
    np.testing.assert_allclose(crl.actor_loss(p, b, hp, n)[0], _np_ddpg_bc(q, mean, a, 0.1), rtol=1e-4)
    assert logits.shape == (2, 8, 8)
    assert _trained(_grads(lambda x: crl.contrastive_loss(x, b, hp, n), p)) == {'phi', 'psi'}
    assert _trained(_grads(lambda x: crl.actor_loss(x, b, hp, n), p)) == {'actor'}
    assert set(crl.scores(p, b['observations'], b['value_goals'], spec.config)) == {'value'}


# --- learning -----------------------------------------------------------------------------------------------------


ACTOR = gcbc.Config(actor_hidden_dims=(64, 64))  # the three agents' actor is GCBC's flat one; one compile serves all


@pytest.fixture(scope='module')
def short_hops():
    """A jitted success rate of 32 episodes between medium-maze cells two BFS steps apart (80 steps
    each), for the shared actor's parameters, or for uniform random actions with `random`."""
    env = make_env('pointmaze-medium-v0')
    t = maps.maze_tables('medium')
    cols = t.walls.shape[1]
    pairs = [(a, b) for a in t.free_cells for b in t.free_cells if t.dist[b[0] * cols + b[1], a[0] * cols + a[1]] == 2]
    pick = np.random.default_rng(0).choice(len(pairs), 32, replace=False)
    init, goal = (jnp.asarray(np.array([pairs[i][k] for i in pick])) for k in (0, 1))

    def act(params, obs, g, key, temperature):
        uniform = jax.random.uniform(key, obs.shape, minval=-1.0, maxval=1.0)
        return jnp.where(params['random'], uniform, gcbc.act(params, obs, g, key, temperature, ACTOR))

    @jax.jit
    def success(params, key):
        k_reset, k_act = jax.random.split(key)
        state = jax.vmap(env.reset_to_cells)(jax.random.split(k_reset, 32), init, goal)
        final, _ = rollout(env, state, act, params, k_act, 80)
        return final.success.mean()

    return success


UPDATES = {'gciql': 4000, 'qrl': 1000, 'crl': 2000}  # where each had passed 30 % in a trial run


def test_each_agent_beats_a_random_policy_on_pointmaze(generated, short_hops):
    """A few thousand updates (UPDATES) of tiny networks, batch 128, on a 10-episode
    pointmaze-medium-navigate set with OGBench's pointmaze alphas: each agent reaches cells two
    steps away in >= 20 % of the episodes, where uniform random actions reach none."""
    path, _ = generated('navigate')
    ds = from_npz(path, obs_dim=2, action_dim=2)
    key = jax.random.PRNGKey(1)
    random_params = {'random': True, 'actor': gcbc.init(key, 2, 2, ACTOR).params['actor']}
    assert float(short_hops(random_params, key)) == 0.0
    train = jax.jit(pipeline.train_steps, static_argnums=(0, 1, 4), donate_argnums=(2,))
    got = {}
    for name, updates in UPDATES.items():
        small = dict(actor_hidden_dims=(64, 64), value_hidden_dims=(64, 64), batch_size=128)
        if name != 'gciql':
            small['latent_dim'] = 32
        spec = registry.make_agent(name, {**tasks.get('pointmaze-medium-navigate').overrides(name), **small})
        st = spec.module.init(jax.random.PRNGKey(0), 2, 2, spec.config)
        st, metrics = train(spec.module, spec.config, st, ds, updates)
        assert all(np.isfinite(float(v)) for v in metrics.values()), (name, metrics)
        got[name] = float(short_hops({'random': False, 'actor': st.params['actor']}, key))
    print('short-hop success', got)
    assert all(v >= 0.2 for v in got.values()), got


def test_task_configs_carry_ogbench_alphas_and_shared_overrides():
    """configs/*.yaml: each agent's alpha from OGBench's hyperparameters.sh, and the goal and discount
    overrides GCIVL has on that dataset."""
    for task_name, alphas in (('pointmaze-large-stitch', (0.003, 0.0003, 0.03)), ('cube-single-play', (1.0, 0.3, 3.0)),
                              ('humanoidmaze-giant-stitch', (0.1, 0.001, 0.1))):
        task = tasks.get(task_name)
        shared = {k: v for k, v in task.overrides('gcivl').items() if k != 'alpha'}
        for name, alpha in zip(('gciql', 'qrl', 'crl'), alphas):
            assert task.overrides(name) == {**shared, 'alpha': alpha}, (task_name, name)
            assert registry.make_agent(name, task.overrides(name)).config.alpha == alpha
    assert tasks.get('humanoidmaze-giant-stitch').overrides('qrl')['discount'] == 0.995
    for task_name in tasks.names():
        assert {'gciql', 'qrl', 'crl'} <= set(tasks.get(task_name).agent_overrides), task_name

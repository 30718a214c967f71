"""Agents: losses against NumPy references, gradient routing, frozen encoders, acting, learning."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hgr_mjx import pipeline, tasks
from hgr_mjx.agents import common, contrastive, gcbc, gcivl, hiql, hiql_contrastive, nets, registry
from hgr_mjx.agents.gcivl import ivl_value_loss
from hgr_mjx.data import sampling
from hgr_mjx.data.dataset import from_npz

TINY = dict(actor_hidden_dims=(16, 16), value_hidden_dims=(16, 16), batch_size=32, rep_hidden_dims=(16, 16),
            pretrain_batch_size=32)


def tiny(name: str, **more) -> registry.AgentSpec:
    """Agent `name` with tiny networks (the TINY keys its Config has) and `more`."""
    fields = registry.config_fields(name)
    return registry.make_agent(name, {**{k: v for k, v in TINY.items() if k in fields}, **more})


_update = jax.jit(lambda module, state, batch, cfg: module.update(state, batch, cfg), static_argnums=(0, 3))


def np_expectile(adv, diff, tau):
    return np.where(adv >= 0, tau, 1 - tau) * diff**2


def test_expectile_value_loss_matches_numpy():
    rng = np.random.default_rng(0)
    v, nvt, vt = (rng.normal(size=(2, 8)) for _ in range(3))
    r = -(rng.random(8) > 0.3).astype(float)
    m = 1.0 + r
    got, adv = ivl_value_loss(jnp.asarray(v), jnp.asarray(nvt), jnp.asarray(vt), jnp.asarray(r), jnp.asarray(m), 0.99, 0.7)
    q = r + 0.99 * m * nvt.min(0)
    ref_adv = q - vt.mean(0)
    ref = sum(np_expectile(ref_adv, r + 0.99 * m * nvt[i] - v[i], 0.7).mean() for i in range(2))
    np.testing.assert_allclose(adv, ref_adv, rtol=1e-5)
    np.testing.assert_allclose(got, ref, rtol=1e-5)


def test_awr_weights_capped_at_100():
    adv = np.array([-2.0, 0.0, 0.5, 1.5, 3.0])
    np.testing.assert_allclose(common.awr_weights(jnp.asarray(adv), 3.0), np.minimum(np.exp(3.0 * adv), 100.0), rtol=1e-6)
    assert float(common.awr_weights(jnp.asarray(10.0), 3.0)) == 100.0


def test_bc_log_prob_matches_numpy():
    rng = np.random.default_rng(1)
    mean, a = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    ref = -0.5 * ((a - mean) ** 2).sum(-1) - 1.5 * np.log(2 * np.pi)
    np.testing.assert_allclose(nets.gaussian_log_prob(jnp.asarray(mean), jnp.asarray(a)), ref, rtol=1e-5)


def test_binary_nce_matches_numpy():
    rng = np.random.default_rng(2)
    pos, neg = rng.normal(size=16) * 3, rng.normal(size=16) * 3
    sig = lambda x: 1 / (1 + np.exp(-x))  # noqa: E731
    ref = -(np.log(sig(pos)).mean() + np.log(1 - sig(neg)).mean())
    np.testing.assert_allclose(contrastive.binary_nce(jnp.asarray(pos), jnp.asarray(neg)), ref, rtol=1e-5)


def _triples(seed: int, n: int = 6) -> dict:
    rng = np.random.default_rng(seed)
    batch = {k: jnp.asarray(rng.normal(size=(n, 3)), jnp.float32) for k in ('anchors', 'positives', 'negatives')}
    batch['neg_same_traj'] = jnp.ones(n, bool)
    return batch


def test_nce_loss_on_hand_made_batch():
    cfg = contrastive.Config(hidden_dims=(16, 16), batch_size=32)
    st = contrastive.init(jax.random.PRNGKey(0), 3, cfg)
    batch = _triples(3)
    got, m = contrastive.nce_loss(st.params, batch, {'temperature': jnp.float32(0.5)}, None, cfg)
    u, vp = contrastive.encode(st.params, batch['anchors'], batch['positives'], cfg)
    _, vn = contrastive.encode(st.params, batch['anchors'], batch['negatives'], cfg)
    u, vp, vn = (np.asarray(x, np.float64) for x in (u, vp, vn))
    np.testing.assert_allclose(np.linalg.norm(u, axis=-1), np.sqrt(10), rtol=1e-5)
    pos, neg = (u * vp).sum(-1) / 0.5, (u * vn).sum(-1) / 0.5
    ref = -(np.log(1 / (1 + np.exp(-pos))).mean() + np.log(1 - 1 / (1 + np.exp(-neg))).mean())
    np.testing.assert_allclose(got, ref, rtol=1e-4)
    np.testing.assert_allclose(m['rep/logit_pos'], pos.mean(), rtol=1e-4, atol=1e-5)


def test_in_batch_negatives_loss_jitted_and_vmapped():
    """The in-batch ablation: anchor i's negatives are the positives of every j != i; the loss must
    jit and vmap (it runs inside the vmapped ablation sweep)."""
    cfg = contrastive.Config(hidden_dims=(16, 16), batch_size=32, negatives='in_batch')
    st = contrastive.init(jax.random.PRNGKey(0), 3, cfg)
    batch = _triples(4)
    hp = {'temperature': jnp.float32(0.5)}
    got, m = jax.jit(lambda p, b: contrastive.nce_loss(p, b, hp, None, cfg))(st.params, batch)
    u, vp = (np.asarray(x, np.float64) for x in contrastive.encode(st.params, batch['anchors'], batch['positives'], cfg))
    logits = u @ vp.T / 0.5
    pos, neg = np.diag(logits), logits[~np.eye(6, dtype=bool)]
    log_sig = lambda x: -np.log1p(np.exp(-x))  # noqa: E731
    np.testing.assert_allclose(got, -(log_sig(pos).mean() + log_sig(-neg).mean()), rtol=1e-4)
    np.testing.assert_allclose(m['rep/logit_neg'], neg.mean(), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(m['rep/accuracy'], 0.5 * ((pos > 0).mean() + (neg < 0).mean()), atol=1e-6)
    states = jax.vmap(lambda k: contrastive.init(k, 3, cfg))(jax.random.split(jax.random.PRNGKey(1), 2))
    new, metrics = jax.jit(jax.vmap(lambda s: contrastive.update(s, batch, cfg)))(states)
    assert np.all(np.isfinite(np.asarray(metrics['rep/loss']))) and metrics['rep/loss'].shape == (2,)


def _hand_batch(obs_dim=3, b=8, seed=0):
    rng = np.random.default_rng(seed)
    keys = ('observations', 'next_observations', 'value_goals', 'low_actor_goals', 'high_actor_goals',
            'high_actor_targets', 'actor_goals')
    batch = {k: jnp.asarray(rng.normal(size=(b, obs_dim)), jnp.float32) for k in keys}
    batch['actions'] = jnp.asarray(rng.uniform(-1, 1, (b, 2)), jnp.float32)
    batch['rewards'] = jnp.asarray(-(rng.random(b) > 0.3).astype(np.float32))
    batch['masks'] = -batch['rewards']
    return batch


def _hiql_parts(name: str, seed: int = 0, **more):
    """(state, networks, encoding on raw observations) of HIQL or hiql-contrastive on 3-D observations."""
    spec = tiny(name, **more)
    st = spec.module.init(jax.random.PRNGKey(seed), 3, 2, spec.config)
    if name == 'hiql':
        return st, hiql.networks(spec.config, 2), hiql.encoding(spec.config)
    return st, hiql.networks(spec.config, 2, with_goal_rep=False), hiql_contrastive.encoding(spec.config)


def _logn(mu, x):
    return -0.5 * ((x - mu) ** 2).sum(-1) - 0.5 * mu.shape[-1] * np.log(2 * np.pi)


@pytest.mark.parametrize('name, inputs', [('hiql', None), ('hiql-contrastive', 'drop-in'),
                                          ('hiql-contrastive', 'literal')])
def test_hiql_actor_losses_against_numpy(name, inputs):
    """pi_l regresses a with AWR weights from V(s', w) - V(s, w); pi_h regresses the goal code of s_tgt
    with weights from V(s_tgt, g) - V(s, g) (HIQL: phi([s; s_tgt]); the paper's method: psi'(s_tgt)),
    pi_h seeing [s, g] (HIQL, drop-in) or [phi'(s), psi'(g)] (literal)."""
    st, nn_, enc = _hiql_parts(name, **({} if inputs is None else dict(inputs=inputs)))
    batch = _hand_batch()
    p, hp = st.params, st.hparams
    V = lambda s, g: np.asarray(nn_.value.apply(p['value'], enc.pair(p, s, g))).mean(0)  # noqa: E731
    s, s2, w = batch['observations'], batch['next_observations'], batch['low_actor_goals']
    gh, tgt = batch['high_actor_goals'], batch['high_actor_targets']
    low_mean = np.asarray(nn_.low_actor.apply(p['low_actor'], enc.pair(p, s, w)))
    ref_low = -(np.minimum(np.exp(3 * (V(s2, w) - V(s, w))), 100) * _logn(low_mean, np.asarray(batch['actions']))).mean()
    if name == 'hiql':
        target = np.asarray(nn_.goal_rep.apply(p['goal_rep'], jnp.concatenate([s, tgt], -1)))
        high_in = jnp.concatenate([s, gh], -1)
    else:
        cfg = contrastive.Config(hidden_dims=(16, 16))
        target = np.asarray(contrastive.encode(p, s, tgt, cfg)[1])
        codes = contrastive.encode(p, s, gh, cfg)
        high_in = jnp.concatenate([s, gh] if inputs == 'drop-in' else [codes[0], codes[1]], -1)
    high_mean = np.asarray(nn_.high_actor.apply(p['high_actor'], high_in))
    ref_high = -(np.minimum(np.exp(3 * (V(tgt, gh) - V(s, gh))), 100) * _logn(high_mean, target)).mean()
    low, _ = hiql.low_actor_loss(p, batch, hp, nn_, enc)
    high, _ = hiql.high_actor_loss(p, batch, hp, nn_, enc)
    np.testing.assert_allclose(low, ref_low, rtol=1e-4)
    np.testing.assert_allclose(high, ref_high, rtol=1e-4)


@pytest.mark.parametrize('name', ['hiql', 'hiql-contrastive'])
def test_hiql_value_loss_uses_target_heads_and_online_codes(name):
    st, nn_, enc = _hiql_parts(name, seed=1)
    p = {**st.params, 'target_value': jax.tree_util.tree_map(lambda x: x * 0.9 + 0.01, st.params['value'])}
    batch = _hand_batch(seed=5)
    got, _ = hiql.value_loss(p, batch, st.hparams, nn_, enc)
    s, s2, g = batch['observations'], batch['next_observations'], batch['value_goals']
    V = lambda which, x, y: nn_.value.apply(p[which], enc.pair(p, x, y))  # noqa: E731
    ref, _ = ivl_value_loss(V('value', s, g), V('target_value', s2, g), V('target_value', s, g), batch['rewards'],
                            batch['masks'], st.hparams['discount'], st.hparams['expectile'])
    np.testing.assert_allclose(got, ref, rtol=1e-5)


def _grads_of(loss_fn, params):
    return jax.jit(jax.grad(lambda q: loss_fn(q)[0]))(params)


def _norm(tree):
    return float(sum(jnp.sum(jnp.abs(x)) for x in jax.tree_util.tree_leaves(tree)))


@pytest.mark.parametrize('rep_grad', [False, True])
def test_hiql_gradient_routing(rep_grad):
    """phi gets gradient only from the online value loss (and the low actor with low_actor_rep_grad)."""
    st, nn_, enc = _hiql_parts('hiql')
    batch, hp = _hand_batch(), st.hparams
    gv = _grads_of(lambda q: hiql.value_loss(q, batch, hp, nn_, enc), st.params)
    gl = _grads_of(lambda q: hiql.low_actor_loss(q, batch, hp, nn_, enc, rep_grad), st.params)
    gh = _grads_of(lambda q: hiql.high_actor_loss(q, batch, hp, nn_, enc), st.params)
    assert _norm(gv['goal_rep']) > 0 and _norm(gv['value']) > 0
    assert _norm(gv['target_value']) == 0 and _norm(gv['low_actor']) == 0 and _norm(gv['high_actor']) == 0
    assert (_norm(gl['goal_rep']) > 0) == rep_grad
    assert _norm(gl['value']) == 0 and _norm(gh['value']) == 0 and _norm(gh['goal_rep']) == 0
    assert _norm(gl['low_actor']) > 0 and _norm(gh['high_actor']) > 0


def test_polyak_uses_pre_update_params():
    spec = tiny('gcivl')
    st = spec.module.init(jax.random.PRNGKey(0), 3, 2, spec.config)
    st = st.replace(params={**st.params, 'target_value': jax.tree_util.tree_map(jnp.zeros_like, st.params['value'])})
    new, _ = _update(gcivl, st, _hand_batch(), spec.config)
    expected = jax.tree_util.tree_map(lambda p: 0.005 * p, st.params['value'])
    for a, b in zip(jax.tree_util.tree_leaves(new.params['target_value']), jax.tree_util.tree_leaves(expected)):
        np.testing.assert_allclose(a, b, rtol=1e-6)


def test_gcivl_losses_are_named_terms():
    spec = tiny('gcivl')
    st = spec.module.init(jax.random.PRNGKey(0), 3, 2, spec.config)
    batch = _hand_batch()
    value, actor = gcivl._nets(spec.config, 2)
    lv, _ = gcivl.value_loss(st.params, batch, st.hparams, value)
    la, _ = gcivl.actor_loss(st.params, batch, st.hparams, value, actor)
    total, m = gcivl.total_loss(st.params, batch, st.hparams, None, spec.config, 2)
    np.testing.assert_allclose(total, lv + la, rtol=1e-6)
    np.testing.assert_allclose(m['value/loss'], lv) and np.testing.assert_allclose(m['actor/loss'], la)


def test_encoders_stay_frozen_and_have_no_optimiser_state():
    spec = tiny('hiql-contrastive')
    st = spec.module.init(jax.random.PRNGKey(0), 3, 2, spec.config)
    assert sorted(st.opt_state.mu) == sorted(set(st.params) - {'target_value', 'phi', 'psi'})
    before = jax.tree_util.tree_map(np.asarray, {k: st.params[k] for k in ('phi', 'psi')})
    ds = _toy_dataset()
    for seed in range(3):
        st, _ = _update(spec.module, st, spec.module.sample_batch(jax.random.PRNGKey(seed), ds, st.hparams,
                                                                  spec.config), spec.config)
    after = {k: st.params[k] for k in ('phi', 'psi')}
    for a, b in zip(jax.tree_util.tree_leaves(before), jax.tree_util.tree_leaves(after)):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(KeyError, match='not in the parameters'):
        common.trainable(st.params, ('target_vlaue',))


@pytest.mark.parametrize('name', registry.AGENT_NAMES)
def test_act_deterministic_and_clipped(name):
    spec = tiny(name)
    st = spec.module.init(jax.random.PRNGKey(0), 3, 2, spec.config)
    params = jax.tree_util.tree_map(lambda x: x * 50.0, st.params)  # push outputs far outside [-1, 1]
    obs, goal = jnp.ones((4, 3)), -jnp.ones((4, 3))
    a1 = spec.module.act(params, obs, goal, jax.random.PRNGKey(1), 0.0, spec.config)
    a2 = spec.module.act(params, obs, goal, jax.random.PRNGKey(2), 0.0, spec.config)
    np.testing.assert_array_equal(a1, a2)
    assert a1.shape == (4, 2) and float(jnp.max(jnp.abs(a1))) == 1.0
    a3 = spec.module.act(st.params, obs, goal, jax.random.PRNGKey(3), 1.0, spec.config)
    a4 = spec.module.act(st.params, obs, goal, jax.random.PRNGKey(4), 1.0, spec.config)
    assert not np.array_equal(a3, a4)


def test_nan_batch_is_refused():
    batch = _hand_batch()
    batch['observations'] = batch['observations'].at[0, 0].set(jnp.nan)
    with pytest.raises(FloatingPointError, match="observations"):
        common.assert_finite_batch(batch)


def test_parameter_counts_match_ogbench():
    """OGBench's HIQL phi on ant dims (29-D obs) has 563,722 params; the twin V MLP 1,098,754."""
    st = hiql.init(jax.random.PRNGKey(0), 29, 8, hiql.Config())
    count = lambda t: sum(x.size for x in jax.tree_util.tree_leaves(t))  # noqa: E731
    assert count(st.params['goal_rep']) == 563_722
    assert count(st.params['value']) == 1_098_754


def _toy_dataset():
    from hgr_mjx.data.dataset import compact

    rng = np.random.default_rng(0)
    n = 20 * 30
    terminals = np.zeros(n, bool)
    terminals[29::30] = True
    obs = np.cumsum(rng.normal(size=(n, 3)) * 0.1, 0).astype(np.float32)
    return compact(dict(observations=obs, actions=rng.uniform(-1, 1, (n, 2)).astype(np.float32), terminals=terminals))


@pytest.fixture(scope='module')
def toy(generated):
    path, _ = generated('stitch')
    return from_npz(path, obs_dim=2, action_dim=2)


_train = jax.jit(pipeline.train_steps, static_argnums=(0, 1, 4), donate_argnums=(2,))


def test_tiny_gcbc_fits_toy_dataset(toy):
    """GCBC's action error falls by >= 25 % in 500 steps (the data's action noise is sigma 0.5)."""
    spec = tiny('gcbc', batch_size=128, actor_hidden_dims=(32, 32))
    st = spec.module.init(jax.random.PRNGKey(0), 2, 2, spec.config)
    st, first = _train(spec.module, spec.config, st, toy, 50)
    for _ in range(9):
        st, last = _train(spec.module, spec.config, st, toy, 50)
    assert float(last['actor/mse']) < 0.75 * float(first['actor/mse']), (first['actor/mse'], last['actor/mse'])


@pytest.mark.parametrize('dtype', ['float32', 'bfloat16'])
def test_tiny_hiql_values_rank_near_goals_above_random_ones(toy, dtype):
    """After 500 steps HIQL's V(s, g) is higher for g 5 steps ahead in s's trajectory than for a
    random dataset state g, by a margin it does not have at initialisation (in bf16 too)."""
    spec = tiny('hiql', batch_size=128, compute_dtype=dtype)
    st = spec.module.init(jax.random.PRNGKey(0), 2, 2, spec.config)
    nn_, enc = hiql.networks(spec.config, 2), hiql.encoding(spec.config)
    idx = sampling.random_rows(jax.random.PRNGKey(5), toy, 2000)
    near, far = jnp.minimum(idx + 5, toy.final_idx[idx]), sampling.random_rows(jax.random.PRNGKey(6), toy, 2000)

    def gap(p):
        def v(g):
            return nn_.value.apply(p['value'], enc.pair(p, toy.observations[idx], toy.observations[g])).mean()
        return float(v(near) - v(far))

    before = gap(st.params)
    for _ in range(10):
        st, metrics = _train(spec.module, spec.config, st, toy, 50)
    assert abs(before) < 0.2 and gap(st.params) > 0.5, (before, gap(st.params))
    assert np.isfinite(float(metrics['value/loss']))


def test_train_steps_equals_updates_by_hand(toy):
    """train_steps is the scan of sample_batch then update, the key split once per step; its metrics
    are the mean over the updates."""
    spec = tiny('gcivl')
    st = spec.module.init(jax.random.PRNGKey(0), 2, 2, spec.config)
    s_scan, m_scan = jax.jit(pipeline.train_steps, static_argnums=(0, 1, 4))(spec.module, spec.config, st, toy, 3)
    s, ms = st, []
    for _ in range(3):
        key, k_batch = jax.random.split(s.key)
        s, m = spec.module.update(s.replace(key=key), spec.module.sample_batch(k_batch, toy, s.hparams, spec.config),
                                  spec.config)
        ms.append(m)
    for a, b in zip(jax.tree_util.tree_leaves(s_scan.params), jax.tree_util.tree_leaves(s.params)):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
    for k in m_scan:
        np.testing.assert_allclose(m_scan[k], np.mean([float(m[k]) for m in ms]), rtol=1e-4, atol=1e-6, err_msg=k)
    with pytest.raises(ValueError, match='num_steps must be >= 1'):
        pipeline.train_steps(spec.module, spec.config, st, toy, 0)


def test_contrastive_pretraining_separates_pairs(toy):
    cfg = contrastive.Config(hidden_dims=(32, 32), batch_size=256, horizon=10)
    st = contrastive.init(jax.random.PRNGKey(0), 2, cfg)
    st, first = _train(contrastive, cfg, st, toy, 100)
    for _ in range(4):
        st, last = _train(contrastive, cfg, st, toy, 100)
    assert float(last['rep/loss']) < float(first['rep/loss']) - 0.1
    assert float(last['rep/accuracy']) > 0.6  # chance is 0.5
    assert float(last['rep/logit_pos']) > float(last['rep/logit_neg'])


def test_unknown_agent_and_bad_keys():
    with pytest.raises(ValueError, match='Valid agents'):
        registry.make_agent('sac')
    with pytest.raises(ValueError, match="unknown hiql config keys \\['alpha'\\]"):
        registry.make_agent('hiql', {'alpha': 3})
    with pytest.raises(ValueError, match='gcivl: value_p_curgoal/trajgoal/randomgoal: .*must sum to 1'):
        registry.make_agent('gcivl', {'value_p_curgoal': 0.5})
    with pytest.raises(ValueError, match='low_actor_rep_grad must be False'):
        registry.make_agent('hiql-contrastive', {'low_actor_rep_grad': True})
    with pytest.raises(ValueError, match='negatives must be one of'):
        registry.make_agent('hiql-contrastive', {'negatives': 'other_traj'})


def test_hiql_contrastive_pretraining_config_follows_its_fields():
    spec = registry.make_agent('hiql-contrastive', dict(rep_dim=64, horizon=10, pretrain_steps=500,
                                                        compute_dtype='bfloat16'))
    module, cfg = spec.pretrain
    assert module is contrastive
    assert (cfg.rep_dim, cfg.horizon, cfg.steps, cfg.compute_dtype) == (64, 10, 500, 'bfloat16')
    assert registry.make_agent('hiql').pretrain is None
    assert dataclasses.asdict(hiql_contrastive.Config())['lr'] == hiql.Config().lr  # HIQL's fields and defaults


def test_task_configs_merge_and_validate(tmp_path):
    task = tasks.get('pointmaze-large-stitch')
    spec = registry.make_agent('gcivl', {**task.overrides('gcivl'), 'alpha': 5})
    assert spec.config.alpha == 5 and spec.config.actor_p_randomgoal == 0.5
    assert tasks.get('antmaze-giant-navigate').overrides('hiql')['discount'] == 0.995
    assert registry.make_agent('gcbc', tasks.get('antmaze-large-explore').overrides('gcbc')).config == gcbc.Config()
    with pytest.raises(ValueError, match='Valid tasks'):
        tasks.get('pointmaze-tiny-navigate')
    (tmp_path / 'bad.yaml').write_text('dataset: pointmaze-medium-navigate-v0\nagents:\n  hiql: {high_alpah: 3}\n')
    with pytest.raises(ValueError, match="bad.yaml.*high_alpah"):
        tasks.get('bad', str(tmp_path))
    (tmp_path / 'bad2.yaml').write_text('dataset: pointmaze-medium-navigate-v0\nagents:\n  gcivl: {actor_p_randomgoal: 0.5}\n')
    with pytest.raises(ValueError, match='sum to 1'):
        tasks.get('bad2', str(tmp_path))


def test_a_task_without_its_env_is_neither_listed_nor_loaded(tmp_path):
    """A config whose env family does not exist (OGBench's puzzle, outside the paper) gets the unknown-task error."""
    (tmp_path / 'puzzle-3x3-play.yaml').write_text('dataset: puzzle-3x3-play-v0\nagents:\n  hiql: {}\n')
    (tmp_path / 'pointmaze-medium-navigate.yaml').write_text('dataset: pointmaze-medium-navigate-v0\n')
    assert tasks.names(str(tmp_path)) == ['pointmaze-medium-navigate']
    with pytest.raises(ValueError, match="Unknown task 'puzzle-3x3-play'. Valid tasks: pointmaze-medium"):
        tasks.get('puzzle-3x3-play', str(tmp_path))


def test_hiql_contrastive_inputs_literal_and_drop_in():
    """'literal': V and pi_l see [phi'(s), psi'(g)], pi_h sees [phi'(s), psi'(g)]; 'drop-in': V and
    pi_l see [s, psi'(g)], pi_h sees [s, g] (OGBench's HIQL inputs). pi_h predicts psi' in both, and
    every action runs on the networks of its variant's input sizes."""
    s, g = jax.random.normal(jax.random.PRNGKey(1), (2, 4, 3))
    pre = contrastive.Config(hidden_dims=(16, 16))
    for inputs, state_dim, high_dim in (('literal', 10, 20), ('drop-in', 3, 6)):
        spec = tiny('hiql-contrastive', inputs=inputs)
        st = spec.module.init(jax.random.PRNGKey(0), 3, 2, spec.config)
        phi, psi = contrastive.encode(st.params, s, g, pre)
        enc = hiql_contrastive.encoding(spec.config)
        np.testing.assert_allclose(enc.goal(st.params, s, g), psi, rtol=1e-6)
        want_state, want_high = (phi, jnp.concatenate([phi, psi], -1)) if inputs == 'literal' else (s, jnp.concatenate([s, g], -1))
        np.testing.assert_allclose(enc.state(st.params, s), want_state, rtol=1e-6)
        np.testing.assert_allclose(enc.high(st.params, s, g), want_high, rtol=1e-6)
        nn_ = hiql.networks(spec.config, 2, with_goal_rep=False)
        assert nn_.value.apply(st.params['value'], jnp.zeros((4, state_dim + 10))).shape == (2, 4)
        with pytest.raises(Exception):  # the other variant's input does not fit
            nn_.value.apply(st.params['value'], jnp.zeros((4, 13 + 10 - state_dim)))
        assert nn_.high_actor.apply(st.params['high_actor'], jnp.zeros((4, high_dim))).shape == (4, 10)
        a = spec.module.act(st.params, s, g, jax.random.PRNGKey(2), 0.0, spec.config)
        assert a.shape == (4, 2)
        assert set(spec.module.scores(st.params, s, g, spec.config)) == {'code', 'value'}
    with pytest.raises(ValueError, match="inputs must be one of"):
        tiny('hiql-contrastive', inputs='raw')


@pytest.mark.parametrize('name', [*registry.AGENT_NAMES, 'contrastive'])
def test_bfloat16_compute_keeps_float32_params_and_close_losses(name):
    """compute_dtype='bfloat16': the same losses within bf16 rounding, float32 parameters and
    optimiser state after an update; an unknown dtype is refused by name."""
    batch = _hand_batch(b=64)
    if name == 'contrastive':
        batch = {'anchors': batch['observations'], 'positives': batch['next_observations'],
                 'negatives': batch['value_goals'], 'neg_same_traj': jnp.ones(64, bool)}
        make = lambda dtype: contrastive.Config(hidden_dims=(16, 16), compute_dtype=dtype)  # noqa: E731
        module, init = contrastive, lambda cfg: contrastive.init(jax.random.PRNGKey(0), 3, cfg)  # noqa: E731
    else:
        make = lambda dtype: tiny(name, compute_dtype=dtype).config  # noqa: E731
        module = registry.MODULES[name]
        init = lambda cfg: module.init(jax.random.PRNGKey(0), 3, 2, cfg)  # noqa: E731
    f32, bf16 = make('float32'), make('bfloat16')
    st = init(f32)
    (_, m32), (new, m16) = _update(module, st, batch, f32), _update(module, st, batch, bf16)
    for k in m32:
        if k.endswith('/loss'):
            assert m16[k].dtype == jnp.float32
            np.testing.assert_allclose(m16[k], m32[k], rtol=3e-2, atol=3e-2, err_msg=k)
    assert all(x.dtype == jnp.float32 for x in jax.tree_util.tree_leaves((new.params, new.opt_state))
               if jnp.issubdtype(x.dtype, jnp.floating))
    assert bool(jnp.isfinite(m16['grad_norm']))
    with pytest.raises(ValueError, match="compute_dtype must be one of"):
        make('float16')

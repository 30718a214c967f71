"""Agents: losses against NumPy references, gradient routing, frozen encoders, acting, learning."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hgr_mjx import config
from hgr_mjx.agents import common, contrastive, gcbc, gcivl, hiql, nets, registry
from hgr_mjx.agents.gcivl import ivl_value_loss
from hgr_mjx.data.dataset import from_npz

TINY = dict(actor_hidden_dims=(16, 16), value_hidden_dims=(16, 16), batch_size=32)
TINY_PRE = dict(hidden_dims=(16, 16), batch_size=32)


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
    sig = lambda x: 1 / (1 + np.exp(-x))
    ref = -(np.log(sig(pos)).mean() + np.log(1 - sig(neg)).mean())
    np.testing.assert_allclose(contrastive.binary_nce(jnp.asarray(pos), jnp.asarray(neg)), ref, rtol=1e-5)


def test_contrastive_loss_on_hand_made_batch():
    cfg = contrastive.Config(**TINY_PRE)
    st = contrastive.init(jax.random.PRNGKey(0), 3, cfg)
    rng = np.random.default_rng(3)
    batch = {k: jnp.asarray(rng.normal(size=(6, 3)), jnp.float32) for k in ('anchors', 'positives', 'negatives')}
    batch['neg_same_traj'] = jnp.ones(6, bool)
    got, m = contrastive.loss(st.params, batch, {'temperature': jnp.float32(0.5)}, None, cfg)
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
    cfg = contrastive.Config(**{**TINY_PRE, 'negatives': 'in_batch'})
    st = contrastive.init(jax.random.PRNGKey(0), 3, cfg)
    rng = np.random.default_rng(4)
    batch = {k: jnp.asarray(rng.normal(size=(6, 3)), jnp.float32) for k in ('anchors', 'positives', 'negatives')}
    batch['neg_same_traj'] = jnp.ones(6, bool)
    hp = {'temperature': jnp.float32(0.5)}
    got, m = jax.jit(lambda p, b: contrastive.loss(p, b, hp, None, cfg))(st.params, batch)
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


@pytest.mark.parametrize('rep_mode', ['joint', 'contrastive'])
def test_hiql_actor_targets_and_weights(rep_mode):
    """pi_l regresses a with AWR weights from V(s', w) - V(s, w); pi_h regresses the subgoal code of s_tgt."""
    cfg = hiql.Config(rep_mode=rep_mode, rep_hidden_dims=(16, 16), **TINY)
    st = hiql.init(jax.random.PRNGKey(0), 3, 2, cfg)
    batch = _hand_batch()
    _, m = hiql.loss(st.params, batch, st.hparams, None, cfg, 2)
    mods = hiql._modules(cfg, 2)
    codes = hiql._Codes(st.params, cfg, mods)
    V = lambda s, g: np.asarray(mods['value'].apply(st.params['value'], codes.pair(s, g))).mean(0)
    s, s2, w = batch['observations'], batch['next_observations'], batch['low_actor_goals']
    gh, st_ = batch['high_actor_goals'], batch['high_actor_targets']
    low_adv = V(s2, w) - V(s, w)
    high_adv = V(st_, gh) - V(s, gh)
    low_mean = np.asarray(mods['low_actor'].apply(st.params['low_actor'], codes.pair(s, w)))
    target = np.asarray(codes.goal_code(s, st_))
    if rep_mode == 'joint':
        np.testing.assert_allclose(target, np.asarray(mods['goal_rep'].apply(st.params['goal_rep'],
                                                                             jnp.concatenate([s, st_], -1))), rtol=1e-6)
    else:
        np.testing.assert_allclose(target, np.asarray(mods['psi'].apply(st.params['psi'], st_)), rtol=1e-6)
    high_mean = np.asarray(mods['high_actor'].apply(st.params['high_actor'], codes.high_input(s, gh)))
    logn = lambda mu, x: -0.5 * ((x - mu) ** 2).sum(-1) - 0.5 * mu.shape[-1] * np.log(2 * np.pi)
    ref_low = -(np.minimum(np.exp(3 * low_adv), 100) * logn(low_mean, np.asarray(batch['actions']))).mean()
    ref_high = -(np.minimum(np.exp(3 * high_adv), 100) * logn(high_mean, target)).mean()
    np.testing.assert_allclose(m['actor/low/loss'], ref_low, rtol=1e-4)
    np.testing.assert_allclose(m['actor/high/loss'], ref_high, rtol=1e-4)


@pytest.mark.parametrize('rep_mode', ['joint', 'contrastive'])
def test_hiql_value_loss_targets(rep_mode):
    """The value loss: online heads at (s, g); target heads at (s', g) and (s, g), GCIVL's loss."""
    cfg = hiql.Config(rep_mode=rep_mode, rep_hidden_dims=(16, 16), **TINY)
    st = hiql.init(jax.random.PRNGKey(1), 3, 2, cfg)
    st = st.replace(params={**st.params, 'target_value': jax.tree_util.tree_map(lambda x: x * 0.9 + 0.01,
                                                                                st.params['value'])})
    batch = _hand_batch(seed=5)
    _, m = hiql.loss(st.params, batch, st.hparams, None, cfg, 2)
    mods = hiql._modules(cfg, 2)
    codes = hiql._Codes(st.params, cfg, mods)
    s, s2, g = batch['observations'], batch['next_observations'], batch['value_goals']
    V = lambda which, x, y: mods['value'].apply(st.params[which], codes.pair(x, y))  # noqa: E731
    ref, _ = ivl_value_loss(V('value', s, g), V('target_value', s2, g), V('target_value', s, g), batch['rewards'],
                            batch['masks'], st.hparams['discount'], st.hparams['expectile'])
    np.testing.assert_allclose(m['value/loss'], ref, rtol=1e-5)


def _grads_of(metric, params, batch, hparams, cfg):
    return jax.grad(lambda p: hiql.loss(p, batch, hparams, None, cfg, 2)[1][metric])(params)


def _norm(tree):
    return float(sum(jnp.sum(jnp.abs(x)) for x in jax.tree_util.tree_leaves(tree)))


@pytest.mark.parametrize('rep_grad', [False, True])
def test_hiql_gradient_routing(rep_grad):
    """phi gets gradient only from the online value loss (and the low actor with low_actor_rep_grad)."""
    cfg = hiql.Config(low_actor_rep_grad=rep_grad, **TINY)
    st = hiql.init(jax.random.PRNGKey(0), 3, 2, cfg)
    batch = _hand_batch()
    gv = _grads_of('value/loss', st.params, batch, st.hparams, cfg)
    gl = _grads_of('actor/low/loss', st.params, batch, st.hparams, cfg)
    gh = _grads_of('actor/high/loss', st.params, batch, st.hparams, cfg)
    assert _norm(gv['goal_rep']) > 0 and _norm(gv['value']) > 0
    assert _norm(gv['target_value']) == 0 and _norm(gv['low_actor']) == 0 and _norm(gv['high_actor']) == 0
    assert (_norm(gl['goal_rep']) > 0) == rep_grad
    assert _norm(gl['value']) == 0 and _norm(gh['value']) == 0 and _norm(gh['goal_rep']) == 0
    assert _norm(gl['low_actor']) > 0 and _norm(gh['high_actor']) > 0


def test_polyak_uses_pre_update_params():
    cfg = gcivl.Config(**TINY)
    st = gcivl.init(jax.random.PRNGKey(0), 3, 2, cfg)
    st = st.replace(params={**st.params, 'target_value': jax.tree_util.tree_map(jnp.zeros_like, st.params['value'])})
    batch = _hand_batch()
    new, _ = gcivl.update(st, batch, cfg)
    expected = jax.tree_util.tree_map(lambda p: 0.005 * p, st.params['value'])
    for a, b in zip(jax.tree_util.tree_leaves(new.params['target_value']), jax.tree_util.tree_leaves(expected)):
        np.testing.assert_allclose(a, b, rtol=1e-6)


@pytest.mark.parametrize('finetune', [False, True])
def test_frozen_encoders_stay_bit_identical(finetune):
    spec = registry.make_agent('hiql-contrastive', dict(TINY, finetune_encoders=finetune), TINY_PRE)
    st = spec.module.init(jax.random.PRNGKey(0), 3, 2, spec.config)
    before = jax.tree_util.tree_map(np.asarray, {k: st.params[k] for k in ('phi', 'psi')})
    for seed in range(3):
        st, _ = spec.module.update(st, _hand_batch(seed=seed), spec.config)
    same = all(np.array_equal(a, b) for a, b in zip(jax.tree_util.tree_leaves(before),
                                                      jax.tree_util.tree_leaves({k: st.params[k] for k in ('phi', 'psi')})))
    assert same == (not finetune)


@pytest.mark.parametrize('name', ['gcbc', 'gcivl', 'hiql', 'hiql-contrastive'])
def test_act_deterministic_and_clipped(name):
    spec = registry.make_agent(name, {k: v for k, v in TINY.items() if name != 'gcbc' or k != 'value_hidden_dims'},
                               TINY_PRE if name == 'hiql-contrastive' else None)
    st = spec.module.init(jax.random.PRNGKey(0), 3, 2, spec.config)
    params = jax.tree_util.tree_map(lambda x: x * 50.0, st.params)  # push outputs far outside [-1, 1]
    obs, goal = jnp.ones((4, 3)), -jnp.ones((4, 3))
    a1 = spec.module.act(params, obs, goal, jax.random.PRNGKey(1), 0.0, spec.config)
    a2 = spec.module.act(params, obs, goal, jax.random.PRNGKey(2), 0.0, spec.config)
    np.testing.assert_array_equal(a1, a2)
    assert a1.shape == (4, 2) and float(jnp.max(jnp.abs(a1))) <= 1.0
    assert float(jnp.max(jnp.abs(a1))) == 1.0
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
    count = lambda t: sum(x.size for x in jax.tree_util.tree_leaves(t))
    assert count(st.params['goal_rep']) == 563_722
    assert count(st.params['value']) == 1_098_754


@pytest.fixture(scope='module')
def toy(generated):
    path, _ = generated('stitch')
    return from_npz(path, obs_dim=2, action_dim=2)


@pytest.mark.parametrize('name, metric, margin, dtype', [
    ('gcbc', 'actor/mse', 0.25, 'float32'),  # action error falls by >= 25 % (the data's noise is sigma 0.5)
    ('hiql', 'value/loss', 0.3, 'float32'),  # value loss falls by >= 30 %
    ('hiql', 'value/loss', 0.3, 'bfloat16'),  # and the same with bf16 activations
])
def test_tiny_agents_fit_toy_dataset(toy, name, metric, margin, dtype):
    overrides = dict(TINY, batch_size=128) if name != 'gcbc' else dict(actor_hidden_dims=(32, 32), batch_size=128)
    spec = registry.make_agent(name, dict(overrides, compute_dtype=dtype))
    st = spec.module.init(jax.random.PRNGKey(0), 2, 2, spec.config)
    st, first = registry.train_steps_jit(spec.module, spec.config, st, toy, 50, 'mean')  # chunk means
    for _ in range(9):
        st, last = registry.train_steps_jit(spec.module, spec.config, st, toy, 50, 'mean')
    assert float(last[metric]) < (1 - margin) * float(first[metric]), (first[metric], last[metric])


def test_train_steps_metric_modes_share_the_updates(toy):
    """'last' (the default) returns the final update's metrics, 'mean' the average; same states."""
    spec = registry.make_agent('gcivl', TINY)
    st = spec.module.init(jax.random.PRNGKey(0), 2, 2, spec.config)
    jitted = jax.jit(registry.train_steps, static_argnums=(0, 1, 4, 5))
    s_last, m_last = jitted(spec.module, spec.config, st, toy, 5, 'last')
    s_mean, m_mean = jitted(spec.module, spec.config, st, toy, 5, 'mean')
    s_four, _ = jitted(spec.module, spec.config, st, toy, 4, 'mean')
    key, k_batch = jax.random.split(s_four.key)  # the fifth update by hand
    s_hand, m_hand = spec.module.update(s_four.replace(key=key), spec.module.sample_batch(k_batch, toy, spec.config),
                                        spec.config)
    for a, b, c in zip(*(jax.tree_util.tree_leaves(s.params) for s in (s_last, s_mean, s_hand))):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(a, c, rtol=1e-6, atol=1e-7)
    assert sorted(m_last) == sorted(m_mean) == sorted(m_hand)
    for k in m_last:
        np.testing.assert_allclose(m_last[k], m_hand[k], rtol=1e-5, atol=1e-6)
    assert not np.isclose(float(m_last['actor/loss']), float(m_mean['actor/loss']))
    with pytest.raises(ValueError, match='metrics must be one of'):
        registry.train_steps(spec.module, spec.config, st, toy, 5, 'median')


def test_optimiser_state_covers_trainable_entries_only():
    spec = registry.make_agent('hiql-contrastive', TINY, TINY_PRE)
    st = spec.module.init(jax.random.PRNGKey(0), 3, 2, spec.config)
    mu = st.opt_state.mu
    assert sorted(mu) == sorted(set(st.params) - {'target_value', 'phi', 'psi'})
    with pytest.raises(KeyError, match='not in the parameters'):
        common.trainable(st.params, ('target_vlaue',))


def test_contrastive_pretraining_separates_pairs(toy):
    cfg = contrastive.Config(hidden_dims=(32, 32), batch_size=256, horizon=10)
    st = contrastive.init(jax.random.PRNGKey(0), 2, cfg)
    st, first = registry.train_steps_jit(contrastive, cfg, st, toy, 100)
    for _ in range(4):
        st, last = registry.train_steps_jit(contrastive, cfg, st, toy, 100)
    assert float(last['rep/loss']) < float(first['rep/loss']) - 0.1
    assert float(last['rep/accuracy']) > 0.6  # chance is 0.5
    assert float(last['rep/logit_pos']) > float(last['rep/logit_neg'])


def test_unknown_agent_and_bad_keys():
    with pytest.raises(ValueError, match='Valid agents'):
        registry.make_agent('sac')
    with pytest.raises(ValueError, match="unknown hiql config keys \\['alpha'\\]"):
        registry.make_agent('hiql', {'alpha': 3})
    with pytest.raises(ValueError, match='must sum to 1'):
        registry.make_agent('gcivl', {'value_p_curgoal': 0.5})
    with pytest.raises(ValueError, match='only to hiql-contrastive'):
        registry.make_agent('hiql', None, {'horizon': 5})


def test_task_configs_merge_and_validate(tmp_path):
    spec = config.resolve_agent('pointmaze-large-stitch', 'gcivl', {'alpha': 5})
    assert spec.config.alpha == 5 and spec.config.actor_p_randomgoal == 0.5
    assert config.resolve_agent('humanoidmaze-medium-navigate', 'hiql').config.subgoal_steps == 100
    assert config.resolve_agent('antmaze-large-explore', 'gcbc').config == gcbc.Config()
    with pytest.raises(ValueError, match='Valid tasks'):
        config.load_task_config('pointmaze-tiny-navigate')
    (tmp_path / 'bad.yaml').write_text('dataset: x\nagents:\n  hiql: {high_alpah: 3}\n')
    with pytest.raises(ValueError, match="bad.yaml.*high_alpah"):
        config.load_task_config('bad', str(tmp_path))
    (tmp_path / 'bad2.yaml').write_text('dataset: x\nagents:\n  gcivl: {actor_p_randomgoal: 0.5}\n')
    with pytest.raises(ValueError, match='sum to 1'):
        config.load_task_config('bad2', str(tmp_path))


@pytest.mark.parametrize('concat_raw', [False, True])
def test_precomputed_codes_give_the_same_losses(toy, concat_raw):
    """Frozen encoders: training on precomputed codes equals re-encoding every batch."""
    spec = registry.make_agent('hiql-contrastive', dict(TINY, concat_raw_state=concat_raw), TINY_PRE)
    st = spec.module.init(jax.random.PRNGKey(0), 2, 2, spec.config)
    cfg_codes, ds_codes = hiql.training_inputs(st.params, toy, spec.config, chunk_rows=4096)
    assert cfg_codes.inputs == 'codes' and ds_codes.obs_dim == 10 + (2 if concat_raw else 0) + 10
    key = jax.random.PRNGKey(1)
    b_obs = hiql.sample_batch(key, toy, spec.config)
    b_codes = hiql.sample_batch(key, ds_codes, cfg_codes)
    np.testing.assert_array_equal(b_obs['idx'], b_codes['idx'])
    l_obs, m_obs = hiql.loss(st.params, b_obs, st.hparams, key, spec.config, 2)
    l_codes, m_codes = hiql.loss(st.params, b_codes, st.hparams, key, cfg_codes, 2)
    np.testing.assert_allclose(l_codes, l_obs, rtol=1e-5)
    for k in m_obs:
        np.testing.assert_allclose(m_codes[k], m_obs[k], rtol=1e-4, atol=1e-5, err_msg=k)
    same = hiql.training_inputs(st.params, toy, registry.make_agent('hiql', TINY).config)
    assert same[1] is toy  # HIQL (a trained phi) keeps the observations


@pytest.mark.parametrize('name', ['gcbc', 'gcivl', 'hiql', 'hiql-contrastive', 'contrastive'])
def test_bfloat16_compute_keeps_float32_params_and_close_losses(name):
    """compute_dtype='bfloat16': the same losses within bf16 rounding, float32 parameters and
    optimiser state after an update; an unknown dtype is refused by name."""
    batch = _hand_batch(b=64)
    if name == 'contrastive':
        batch = {'anchors': batch['observations'], 'positives': batch['next_observations'],
                 'negatives': batch['value_goals'], 'neg_same_traj': jnp.ones(64, bool)}
        make = lambda dtype: contrastive.Config(**TINY_PRE, compute_dtype=dtype)
        init = lambda cfg: contrastive.init(jax.random.PRNGKey(0), 3, cfg)
        loss = lambda st, cfg: contrastive.loss(st.params, batch, st.hparams, None, cfg)
        module = contrastive
    else:
        overrides = {k: v for k, v in TINY.items() if name != 'gcbc' or k != 'value_hidden_dims'}
        make = lambda dtype: registry.make_agent(name, dict(overrides, compute_dtype=dtype),
                                                 dict(TINY_PRE, compute_dtype=dtype) if name == 'hiql-contrastive'
                                                 else None).config
        module = registry.MODULES[name]
        init = lambda cfg: module.init(jax.random.PRNGKey(0), 3, 2, cfg)
        loss = lambda st, cfg: module.loss(st.params, batch, st.hparams, None, cfg, 2)
    f32, bf16 = make('float32'), make('bfloat16')
    st = init(f32)
    (l32, m32), (l16, m16) = loss(st, f32), loss(st, bf16)
    assert l16.dtype == jnp.float32
    np.testing.assert_allclose(l16, l32, rtol=3e-2, atol=3e-2)
    new, metrics = module.update(st, batch, bf16)
    assert all(x.dtype == jnp.float32 for x in jax.tree_util.tree_leaves((new.params, new.opt_state))
               if jnp.issubdtype(x.dtype, jnp.floating))
    assert bool(jnp.isfinite(metrics['grad_norm']))
    with pytest.raises(ValueError, match="compute_dtype must be one of"):
        make('float16')

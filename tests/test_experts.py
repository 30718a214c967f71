"""The experts: PPO learns a direction-following task (a toy stand-in for the ant); the ant expert's files."""

from __future__ import annotations

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import Env, State

from hgr_mjx.experts import ant, trainer
from hgr_mjx.experts.learners import envloop, ppo
from hgr_mjx.envs.registry import make_env


class ToyDirection(Env):
    """Reward a . z for a unit direction z in the observation; ends when |x| > 3 (termination path)."""

    observation_size = 3
    action_size = 2
    backend = 'toy'

    def reset(self, rng):
        z = jax.random.normal(rng, (2,))
        z = z / jnp.linalg.norm(z)
        return State(pipeline_state=None, obs=jnp.concatenate([z, jnp.zeros(1)]), reward=jnp.zeros(()),
                     done=jnp.zeros(()), metrics={'speed': jnp.zeros(())}, info={})

    def step(self, state, action):
        z = state.obs[:2]
        x = state.obs[2] + action[0]
        r = jnp.dot(action, z)
        return state.replace(obs=jnp.concatenate([z, x[None]]), reward=r, done=(jnp.abs(x) > 3).astype(jnp.float32),
                             metrics={'speed': r})


@pytest.mark.parametrize('tanh_squash', [False, True])
def test_ppo_learns_to_follow_the_direction(tanh_squash):
    env = ToyDirection()
    cfg = ppo.Config(num_envs=64, unroll_length=10, num_minibatches=4, update_epochs=4, episode_length=10,
                     learning_rate=3e-3, reward_scale=1.0, entropy_coef=1e-3, policy_hidden=(32,), value_hidden=(32,),
                     tanh_squash=tanh_squash)
    state = ppo.init(jax.random.PRNGKey(0), env, cfg)
    step = jax.jit(lambda s: ppo.iteration(s, env, cfg))
    state, first = step(state)
    for _ in range(100):
        state, m = step(state)
    assert float(first['reward_per_step']) < 0.2
    # |a . z| <= sqrt(2); aligned clipped actions score ~1.2. tanh's saturate slowly (a = z scores 1): lower bars
    assert float(m['reward_per_step']) > (0.5 if tanh_squash else 0.6), m
    assert int(state.env_steps) == 101 * 64 * 10
    obs = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(1), 256)).obs
    a = ppo.deterministic_action(state.params, state.obs_norm, obs, cfg, 2)
    assert float(jnp.mean(jnp.sum(a * obs[:, :2], -1))) > (0.6 if tanh_squash else 0.8)  # the expert follows z


def test_tanh_entropy_is_bounded_and_its_actions_in_range():
    """The squashed entropy peaks at a moderate std and stays below log 2 per dimension (the uniform's on
    [-1, 1]); the Gaussian entropy of the clipped policy grows with log std without limit."""
    tanh, clip = ppo.Config(tanh_squash=True), ppo.Config()
    mean, key = jnp.zeros((4096, 21)), jax.random.PRNGKey(0)
    h = {s: float(ppo.entropy(mean, jnp.full_like(mean, s), key, tanh).mean()) for s in (-2.0, 0.0, 1.0, 3.0)}
    assert h[0.0] > h[-2.0] and h[0.0] > h[3.0] and h[3.0] < h[1.0]
    assert max(h.values()) < 21 * np.log(2.0)
    assert float(ppo.entropy(mean, jnp.full_like(mean, 3.0), key, clip).mean()) > float(
        ppo.entropy(mean, mean, key, clip).mean()) + 21 * 2.9
    u = jnp.array([-30.0, -1.0, 0.0, 0.5, 30.0])
    np.testing.assert_allclose(ppo.squash(u, tanh), np.tanh(np.asarray(u)), rtol=1e-6)
    np.testing.assert_array_equal(ppo.squash(u, clip), [-1.0, -1.0, 0.0, 0.5, 1.0])
    grads = jax.grad(lambda s: ppo.entropy(mean[:1], jnp.full((1, 21), s), key, tanh).sum())(3.0)
    assert float(grads) < 0  # at a large std the bonus pulls the std back down


def test_staggered_starts_spread_the_resets():
    """stagger_starts: envs begin at random points of their first episode, so time-outs spread over
    iterations; the default starts every env at 0."""
    env = ToyDirection()
    cfg = ppo.Config(num_envs=256, unroll_length=4, num_minibatches=4, update_epochs=1, episode_length=50,
                     policy_hidden=(8,), value_hidden=(8,), stagger_starts=True)
    state = ppo.init(jax.random.PRNGKey(0), env, cfg)
    t0 = np.asarray(state.episode_t)
    assert t0.min() >= 0 and t0.max() < 50 and len(np.unique(t0)) > 40
    t1 = np.asarray(jax.jit(lambda s: ppo.iteration(s, env, cfg))(state)[0].episode_t)
    reset = t1 < t0 + 4  # timed out (or terminated) within the 4 steps, then counted from 0 again
    assert np.all(t1[~reset] == t0[~reset] + 4) and np.all(t1[reset] < 4)
    assert np.all(reset[t0 >= 46]) and 0 < reset.mean() < 0.5
    plain = ppo.init(jax.random.PRNGKey(0), env, dataclasses.replace(cfg, stagger_starts=False))
    assert not np.any(np.asarray(plain.episode_t))


def test_resets_are_fresh_draws_each_iteration():
    """Every env ends at each 2-step time-out and restarts from a reset draw: valid reset states, different
    across envs and new in each iteration."""
    env = ToyDirection()
    cfg = ppo.Config(num_envs=32, unroll_length=4, num_minibatches=4, update_epochs=1, episode_length=2,
                     policy_hidden=(8,), value_hidden=(8,))
    state = ppo.init(jax.random.PRNGKey(0), env, cfg)
    step = jax.jit(lambda s: ppo.iteration(s, env, cfg))
    seen = [np.asarray(state.env_state.obs)]
    for _ in range(2):
        state, _ = step(state)
        seen.append(np.asarray(state.env_state.obs))
    for obs in seen:
        np.testing.assert_allclose(np.linalg.norm(obs[:, :2], axis=1), 1.0, rtol=1e-5)  # reset states: unit z
        np.testing.assert_array_equal(obs[:, 2], 0.0)  # ... at x = 0
        assert len(np.unique(obs[:, 0])) == cfg.num_envs
    assert not np.any(np.isclose(seen[0][:, 0], seen[1][:, 0])) and not np.any(np.isclose(seen[1][:, 0], seen[2][:, 0]))
    np.testing.assert_array_equal(np.asarray(state.episode_t), 0)


def _toy_measure(env, act, key, num_envs, steps):
    obs = jax.vmap(env.reset)(jax.random.split(key, num_envs)).obs
    return {'alignment': float(jnp.mean(jnp.sum(act(obs) * obs[:, :2], -1))), 'steps': steps}


class ToyTimeout(ToyDirection):
    """ToyDirection that never terminates but ends an episode as a time-out itself (Brax's
    info['truncation']) once |x| > 0.5."""

    def reset(self, rng):
        return super().reset(rng).replace(info={'truncation': jnp.zeros(())})

    def step(self, state, action):
        s = super().step(state, action)
        return s.replace(done=jnp.zeros(()), info={'truncation': (jnp.abs(s.obs[2]) > 0.5).astype(jnp.float32)})


def test_env_metrics_honour_weights():
    """`x_weight` turns env/x into a mean over the weighted steps only; the weight itself is not logged."""
    m = envloop.env_metrics({'a': jnp.array([1.0, 2.0, 3.0, 4.0]), 'b': jnp.array([1.0, 2.0, 3.0, 4.0]),
                         'b_weight': jnp.array([1.0, 0.0, 1.0, 0.0]), 'c': jnp.ones(4), 'c_weight': jnp.zeros(4)})
    assert set(m) == {'env/a', 'env/b', 'env/c'}
    assert (float(m['env/a']), float(m['env/b']), float(m['env/c'])) == (2.5, 2.0, 0.0)


def test_env_time_outs_end_episodes():
    """An env's own time-out (info['truncation']) ends the episode as the episode_length limit does: the
    env restarts from a reset draw and its step count from 0."""
    env = ToyTimeout()
    cfg = ppo.Config(num_envs=64, unroll_length=1, num_minibatches=2, update_epochs=1, episode_length=100,
                     policy_hidden=(8,), value_hidden=(8,))
    state, _ = jax.jit(lambda s: ppo.iteration(s, env, cfg))(ppo.init(jax.random.PRNGKey(0), env, cfg))
    x, t = np.abs(np.asarray(state.env_state.obs[:, 2])), np.asarray(state.episode_t)
    restarted = t == 0
    assert np.all(x[restarted] == 0) and np.all((x[~restarted] > 0) & (x[~restarted] <= 0.5) & (t[~restarted] == 1))
    assert 0 < restarted.mean() < 1


def test_trainer_sittings_checkpoint_and_resume(tmp_path):
    """A sitting saves before it measures and every --checkpoint-minutes, so one killed while
    measuring resumes from --out; a resumed sitting continues the step count and the curve."""
    parser = trainer.build_parser('toy', 'toy expert', str(tmp_path / 'package'), ppo.Config(
        num_envs=16, unroll_length=4, num_minibatches=2, update_epochs=1, episode_length=8, reward_scale=1.0,
        policy_hidden=(8,), value_hidden=(8,)), env_steps=64 * 6)
    out = str(tmp_path / 'expert')

    def killed(*_, **__):
        raise KeyboardInterrupt  # the sitting dies while measuring

    with pytest.raises(KeyboardInterrupt):
        trainer.main(parser, ToyDirection(), killed, ['--out', out, '--keep-train-state', '--checkpoint-minutes', '0',
                                                      '--log-every', '1'])
    with open(f'{out}/expert.json') as f:
        saved = json.load(f)
    assert saved['env_steps'] == 6 * 64 and saved['quality'] is None and len(saved['curve']) == 6
    with open(f'{out}/curve.png', 'rb') as f:
        assert f.read(8) == b'\x89PNG\r\n\x1a\n'  # the curve, drawn at every save
    out2 = str(tmp_path / 'expert2')
    assert trainer.main(parser, ToyDirection(), _toy_measure, ['--resume', out, '--out', out2, '--env-steps', '128',
                                                               '--log-every', '1']) == 0
    with open(f'{out2}/expert.json') as f:
        meta = json.load(f)
    assert meta['env_steps'] == 8 * 64 and meta['resumed_from_env_steps'] == 6 * 64 and meta['env_steps_this_run'] == 128
    assert [r['env_steps'] for r in meta['curve']] == [64 * k for k in range(1, 9)]
    assert set(meta['quality']) == {'alignment', 'steps'} and meta['quality']['steps'] == 8
    act = trainer.load_policy(out2, 3, 2, 'toy')
    assert act(jnp.zeros((2, 3))).shape == (2, 2)
    with pytest.raises(FileNotFoundError, match='no train state'):  # saved without --keep-train-state
        trainer.main(parser, ToyDirection(), _toy_measure, ['--resume', out2, '--out', out2])
    out3 = str(tmp_path / 'expert3')  # --no-measure: saved with quality null, the measure never called;
    # --wall-minutes 0: the set-up has used the wall time, so one iteration of the 100 runs
    assert trainer.main(parser, ToyDirection(), killed, ['--resume', out, '--out', out3, '--env-steps', '6400',
                                                         '--wall-minutes', '0', '--keep-train-state',
                                                         '--no-measure']) == 0
    with open(f'{out3}/expert.json') as f:
        meta = json.load(f)
    assert meta['quality'] is None and meta['env_steps'] == 7 * 64
    # --override: a resumed sitting changes saved PPO settings (recorded), never the networks' shapes
    out4 = str(tmp_path / 'expert4')
    assert trainer.main(parser, ToyDirection(), _toy_measure, ['--resume', out, '--out', out4, '--env-steps', '64',
                                                               '--override', 'entropy_coef=0.5', '--override',
                                                               'update_epochs=2', '--no-measure']) == 0
    cfg4 = json.load(open(f'{out4}/expert.json'))['config']
    assert (cfg4['entropy_coef'], cfg4['update_epochs'], cfg4['num_envs']) == (0.5, 2, 16)
    for bad, match in ((['--override', 'entropy=0.5'], 'unknown setting'), (['--override', 'policy_hidden=4'], 'unknown'),
                       (['--override', 'update_epochs=0.5'], 'takes an integer'),
                       (['--override', 'stagger_starts=maybe'], 'true or false'), (['--override', 'clip_eps'], 'VALUE')):
        with pytest.raises(ValueError, match=match):
            trainer.main(parser, ToyDirection(), killed, ['--resume', out, '--out', out4] + bad)
    with pytest.raises(ValueError, match='a fresh sitting takes the flags'):
        trainer.main(parser, ToyDirection(), killed, ['--out', out4, '--override', 'entropy_coef=0.5'])
    # --measure-only: the saved expert measured later, as its sitting's end would have; nothing else changes
    for path, quality in ((out3, None), (out2, dict(json.load(open(f'{out2}/expert.json')))['quality'])):
        before = json.load(open(f'{path}/expert.json'))
        assert trainer.main(parser, ToyDirection(), _toy_measure, ['--measure-only', '--out', path]) == 0
        after = json.load(open(f'{path}/expert.json'))
        assert set(after['quality']) == {'alignment', 'steps'} and after['quality_measured']['command'] == (
            f'toy --measure-only --out {path}')
        assert {k: v for k, v in after.items() if k not in ('quality', 'quality_measured')} == {
            k: v for k, v in before.items() if k not in ('quality', 'quality_measured')}
        if quality is not None:
            assert after['quality'] == quality  # the same keys and policy: the same numbers


def test_ant_expert_save_load_and_observation_contract(tmp_path):
    """A saved ant expert loads as act(obs_29, direction) -> 8 actions in [-1, 1] that ignore xy."""
    cfg = ppo.Config(num_envs=8, unroll_length=2, num_minibatches=2, policy_hidden=(16,), value_hidden=(16,))
    policy = ppo.Policy(cfg.policy_hidden, ant.ACTION_SIZE)
    params = {'policy': policy.init(jax.random.PRNGKey(0), jnp.zeros((1, ant.OBS_SIZE)))}
    norm = ppo.ObsNorm.init(ant.OBS_SIZE).update(jax.random.normal(jax.random.PRNGKey(1), (64, ant.OBS_SIZE)))
    ant.save(str(tmp_path), ppo.policy_checkpoint(params, norm), dict(config=dataclasses.asdict(cfg)))
    act = ant.load_policy(str(tmp_path))
    obs = jax.random.normal(jax.random.PRNGKey(2), (5, 29)) * 3
    z = jnp.tile(jnp.array([0.6, 0.8]), (5, 1))
    a = np.asarray(act(obs, z))
    assert a.shape == (5, 8) and np.all(np.abs(a) <= 1.0)
    want = ppo.deterministic_action(params, norm, jnp.concatenate([obs[:, 2:], z], -1), cfg, 8)
    np.testing.assert_allclose(a, want, rtol=1e-6)
    moved = obs.at[:, :2].add(100.0)  # the expert never sees xy
    np.testing.assert_array_equal(act(moved, z), a)
    with pytest.raises(FileNotFoundError, match='train one'):
        ant.load_policy(str(tmp_path / 'missing'))


def test_ant_collector_records_the_stored_format(tmp_path):
    """Ant stitch collection with a (here untrained) saved expert: OGBench's row layout and noise."""
    from hgr_mjx.data import collectors, recipes

    cfg = ppo.Config(num_envs=8, unroll_length=2, num_minibatches=2, policy_hidden=(16,), value_hidden=(16,))
    params = {'policy': ppo.Policy(cfg.policy_hidden, 8).init(jax.random.PRNGKey(0), jnp.zeros((1, 29)))}
    ant.save(str(tmp_path), ppo.policy_checkpoint(params, ppo.ObsNorm.init(29)), dict(config=dataclasses.asdict(cfg)))
    expert = ant.load_policy(str(tmp_path))
    recipe = dataclasses.replace(recipes.get('antmaze-medium-stitch'), episode_length=12)
    env = make_env(recipe.env_name, terminate_at_goal=False)
    rows = collectors.collect(env, recipe, jax.random.PRNGKey(0), 3, chunk_steps=6, policy=expert)
    assert rows['observations'].shape == (36, 29) and rows['actions'].shape == (36, 8)
    assert rows['qpos'].shape == (36, 15) and rows['qvel'].shape == (36, 14)
    np.testing.assert_array_equal(rows['observations'][:, :15], rows['qpos'])  # ob_t is the state before the step
    np.testing.assert_array_equal(rows['terminals'].reshape(3, 12)[:, -1], True)
    assert np.all(np.abs(rows['actions']) <= 1.0)
    clean = np.asarray(expert(jnp.asarray(rows['observations']), jnp.asarray(rows['direction'])))
    noise = rows['actions'] - clean
    inside = np.abs(rows['actions']) < 0.999  # unclipped entries carry the N(0, 0.2) noise as drawn
    assert 0.12 < noise[inside].std() < 0.28, noise[inside].std()


def test_packaged_ant_expert_walks_where_it_is_told():
    """The expert shipped in the package: its recorded quality, the observation contract, and a short
    deterministic rollout on the open floor that follows the commanded direction."""
    import json
    import os

    from hgr_mjx.experts.ant.env import AntDirection

    with open(os.path.join(ant.PACKAGE_DIR, 'expert.json')) as f:
        meta = json.load(f)
    assert meta['quality']['mean_speed_along_direction'] > 1.5 and meta['quality']['healthy_fraction'] > 0.9, meta
    act = ant.load_policy()
    obs = jax.random.normal(jax.random.PRNGKey(5), (6, 29))
    east, north = jnp.tile(jnp.array([1.0, 0.0]), (6, 1)), jnp.tile(jnp.array([0.0, 1.0]), (6, 1))
    a = np.asarray(act(obs, east))
    assert a.shape == (6, 8) and np.all(np.abs(a) <= 1.0)
    np.testing.assert_array_equal(act(obs.at[:, :2].add(50.0), east), a)  # xy is not an input
    assert np.abs(a - np.asarray(act(obs, north))).max() > 1e-2  # the direction is

    def follow(expert_obs):  # AntDirection's observation is qpos[2:] || qvel || z
        return act(jnp.concatenate([jnp.zeros((*expert_obs.shape[:-1], 2)), expert_obs[..., :-2]], -1),
                   expert_obs[..., -2:])

    quality = ant.measure(AntDirection(), follow, jax.random.PRNGKey(6), num_envs=4, steps=60)
    assert quality['mean_speed_along_direction'] > 1.0 and quality['healthy_fraction'] == 1.0, quality


def test_curve_plot_has_a_panel_per_metric(tmp_path, monkeypatch):
    """plot_curve draws each logged metric (not the bookkeeping) against env steps; a metric that an
    older sitting did not log is a gap; an empty curve is an error that says so."""
    from hgr_mjx import plots

    curve = [dict(iteration=1, env_steps=10, seconds=1.0, env_steps_per_second=10, entropy=2.0),
             dict(iteration=2, env_steps=20, seconds=2.0, env_steps_per_second=10, entropy=1.5,
                  **{'env/head_height': 0.4})]
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    seen = {}
    real_save = plots.save_figure

    def spy(fig, path):
        seen['titles'] = sorted(ax.get_title() for ax in fig.axes if ax.axison)
        return real_save(fig, path)

    monkeypatch.setattr(plots, 'save_figure', spy)
    path = str(tmp_path / 'curve.png')
    plots.plot_curve(path, curve, 'toy')
    assert seen['titles'] == ['entropy', 'env/head_height'] and open(path, 'rb').read(4) == b'\x89PNG'
    assert not plt.get_fignums()  # closed after saving
    with pytest.raises(ValueError, match='no curve to plot'):
        plots.plot_curve(path, [], 'toy')

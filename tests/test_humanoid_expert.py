"""The humanoid expert's training env against OGBench's online-humanoid-xy recipe, and its contract."""

from __future__ import annotations

import dataclasses
import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from hgr_mjx.experts.humanoid.env import HumanoidDirection, expert_observation, stand_reward
from hgr_mjx.experts import humanoid
from hgr_mjx.experts.learners import ppo


def test_stand_reward_equals_dmc_tolerance():
    from ogbench.online_locomotion.humanoid import tolerance

    rng = np.random.default_rng(0)
    for head, zz in zip(rng.uniform(0.0, 2.0, 50), rng.uniform(-1.0, 1.0, 50)):
        want = tolerance(head, bounds=(1.4, float('inf')), margin=1.4 / 4) * tolerance(
            zz, bounds=(0.9, float('inf')), margin=1.9, sigmoid='linear', value_at_margin=0)
        np.testing.assert_allclose(float(stand_reward(jnp.float32(head), jnp.float32(zz))), want, rtol=1e-5, atol=1e-7)


def test_direction_env_follows_ogbench_online_humanoid():
    env = HumanoidDirection(resample_interval=2)
    reset, step = jax.jit(env.reset), jax.jit(env.step)
    s0 = reset(jax.random.PRNGKey(0))
    assert env.observation_size == 69 == s0.obs.shape[-1] and env.action_size == 21
    np.testing.assert_array_equal(s0.pipeline_state.qvel, 0.0)  # the online reset draws no velocities
    z0 = np.asarray(s0.info['direction'])
    a = jnp.asarray(np.random.default_rng(0).uniform(-1, 1, 21), jnp.float32)
    s1 = step(s0, a)
    d1 = s1.pipeline_state
    moved = float(np.asarray(d1.qpos[:2] - s0.pipeline_state.qpos[:2]) @ z0)
    stand = float(stand_reward(d1.xpos[2, 2], d1.xmat[1, 2, 2]))
    np.testing.assert_allclose(float(s1.reward), stand * (1 + 100 * moved), rtol=1e-4, atol=1e-6)
    assert float(s1.metrics['head_height']) == float(d1.xpos[2, 2]) and set(s1.metrics) == set(s0.metrics)
    np.testing.assert_array_equal(s1.info['direction'], z0)
    s2 = step(s1, a)
    assert not np.allclose(s2.info['direction'], z0)  # redrawn after 2 steps
    obs69 = np.asarray(s2.obs[:-2])
    assert obs69.shape == (67,) and float(s1.done) == 0.0


def test_training_aids():
    """height_bonus c adds c * min(head z, 1.4) / 1.4 to the task reward, on the same physics and metrics;
    standing_starts 1 starts upright just above the floor, standing_starts 0 fallen (OGBench's reset)."""
    plain, aided = HumanoidDirection(), HumanoidDirection(height_bonus=0.5, standing_starts=1.0, fall_restart_height=2.0)
    s0 = jax.jit(plain.reset)(jax.random.PRNGKey(3))
    a = jnp.asarray(np.random.default_rng(1).uniform(-1, 1, 21), jnp.float32)
    p1, q1 = jax.jit(plain.step)(s0, a), jax.jit(aided.step)(s0, a)
    np.testing.assert_array_equal(p1.pipeline_state.qpos, q1.pipeline_state.qpos)
    head = float(q1.pipeline_state.xpos[2, 2])
    np.testing.assert_allclose(float(q1.reward), float(p1.reward) + 0.5 * min(head, 1.4) / 1.4, rtol=1e-5, atol=1e-6)
    assert float(q1.metrics['task_reward']) == float(p1.reward) == float(p1.metrics['task_reward'])
    # the fallen-start means: the metric, weighted by the fallen-start indicator (1 here: s0 started fallen)
    for k in ('upright', 'head_height'):
        assert float(q1.metrics[f'{k}_from_fallen']) == float(q1.metrics[k]) and float(q1.metrics[f'{k}_from_fallen_weight']) == 1.0
    up_state = jax.jit(aided.reset)(jax.random.PRNGKey(4))
    assert float(up_state.info['fallen_start']) == 0.0 and float(s0.info['fallen_start']) == 1.0
    # fall_restart_height 2 m: an upright start with its head below 2 m ends as a time-out, a fallen start never
    assert float(q1.info['truncation']) == 0.0 and float(p1.info['truncation']) == 0.0
    q2 = jax.jit(aided.step)(s0.replace(info=dict(s0.info, fallen_start=jnp.zeros(()))), a)
    assert float(q2.info['truncation']) == 1.0 and float(q2.done) == 0.0
    up = up_state.pipeline_state
    assert float(up.xpos[2, 2]) > 1.4 and float(up.xmat[1, 2, 2]) > 0.99  # head up, torso vertical
    data = mujoco.MjData(plain.mj_model)
    data.qpos[:] = np.asarray(up.qpos)
    mujoco.mj_forward(plain.mj_model, data)
    assert data.ncon == 0 and np.min(np.asarray(up.xpos[1:, 2])) < 0.2  # on its feet, not touching yet
    assert float(s0.pipeline_state.xmat[1, 2, 2]) < 0.99  # the plain reset: a random orientation
    with pytest.raises(ValueError, match='standing_starts'):
        HumanoidDirection(standing_starts=2.0)


def test_humanoid_expert_contract(tmp_path):
    """A saved humanoid expert loads as act(obs_69, direction) -> 21 actions that ignore xy (the maze
    collectors call it as they call the ant expert)."""
    cfg = dataclasses.replace(humanoid.DEFAULTS, num_envs=8, unroll_length=2, num_minibatches=2,
                              policy_hidden=(16,), value_hidden=(16,))
    params = {'policy': ppo.Policy(cfg.policy_hidden, 21).init(jax.random.PRNGKey(0), jnp.zeros((1, 69)))}
    norm = ppo.ObsNorm.init(69).update(jax.random.normal(jax.random.PRNGKey(1), (64, 69)))
    humanoid.save(str(tmp_path), ppo.policy_checkpoint(params, norm), dict(config=dataclasses.asdict(cfg)))
    act = humanoid.load_policy(str(tmp_path))
    obs = jax.random.normal(jax.random.PRNGKey(2), (4, 69))
    z = jnp.tile(jnp.array([0.6, 0.8]), (4, 1))
    a = np.asarray(act(obs, z))
    assert a.shape == (4, 21) and np.all(np.abs(a) <= 1.0)
    np.testing.assert_allclose(a, ppo.deterministic_action(params, norm, expert_observation(obs, z), cfg, 21), rtol=1e-6)
    np.testing.assert_array_equal(act(obs.at[:, :2].add(30.0), z), a)
    with pytest.raises(FileNotFoundError, match='no humanoid expert'):
        humanoid.load_policy(str(tmp_path / 'missing'))


def test_get_up_needs_the_stand_term_held():
    """Getting up is the first window of `hold` steps above the threshold: the high stand term of a
    start's fall does not count, a window that runs past the episode's end does not either."""
    T, hold = 12, 4
    stand = np.zeros((T, 5), np.float32)
    stand[:3, 0] = 0.95                      # the fall from the start pose: 3 steps high, then down
    stand[:3, 1], stand[5:, 1] = 0.95, 0.95  # the same, then up at step 5 for good
    stand[9:, 2] = 0.95                      # up at step 9: 3 steps left, too few to count
    stand[8:, 3] = 0.95                      # up at step 8: exactly `hold` steps
    stand[:, 4] = 0.9                        # at the threshold, not above
    np.testing.assert_array_equal(humanoid.get_up_steps(jnp.asarray(stand), hold), [-1, 5, -1, 8, -1])


def test_rollout_picture(tmp_path):
    """`rollouts.png` of a (zero-action) policy: paths, head heights and, where a GL backend starts,
    rendered frames of the first episode (here without one: the picture is drawn all the same)."""
    from hgr_mjx.envs.locomaze import humanoid_render

    path = tmp_path / 'rollouts.png'
    humanoid.picture(HumanoidDirection(), lambda o: jnp.zeros(o.shape[:-1] + (21,)), jax.random.PRNGKey(0), str(path),
                     num_envs=2, steps=4, num_frames=3)
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    with pytest.raises(ValueError, match='qpos must be'):
        humanoid_render.render(np.zeros((2, 27)))


def test_frames_render_with_egl():
    """The torso-tracking frames, in a fresh process with MUJOCO_GL=egl (the backend is chosen at import)."""
    import subprocess
    import sys

    code = ('import numpy as np; from hgr_mjx.envs.locomaze import humanoid_render as r; '
            'f, why = r.render(np.tile(r.visual_model().qpos0, (2, 1)), width=64, height=48); '
            'print(why if f is None else f"{f.shape} {f.dtype} {f.std():.3f}")')
    out = subprocess.run([sys.executable, '-c', code], env={**os.environ, 'MUJOCO_GL': 'egl'}, capture_output=True,
                         text=True, timeout=300)
    if out.returncode != 0 or not out.stdout.startswith('('):
        pytest.skip(f'no EGL on this machine: {(out.stdout + out.stderr).strip()[-200:]}')
    shape, dtype, std = out.stdout.rsplit(' ', 2)
    assert shape == '(2, 48, 64, 3)' and dtype == 'uint8' and float(std) > 0


def test_humanoidmaze_dataset_from_a_saved_expert(tmp_path):
    """`generate_dataset` with a (fresh, untrained) humanoid expert writes OGBench's stored format:
    69-D observations, 21-D actions in [-1, 1], qpos 28 / qvel 27, one terminal per episode; the
    recipes have OGBench's sizes."""
    from hgr_mjx.data import generate, recipes

    assert (recipes.get('humanoidmaze-medium-navigate-v0').num_episodes,
            recipes.get('humanoidmaze-medium-navigate-v0').episode_length) == (1000, 2001)
    assert (recipes.get('humanoidmaze-giant-stitch-v0').num_episodes,
            recipes.get('humanoidmaze-giant-stitch-v0').episode_length) == (10000, 401)
    cfg = dataclasses.replace(humanoid.DEFAULTS, num_envs=8, unroll_length=2, num_minibatches=2,
                              policy_hidden=(16,), value_hidden=(16,))
    params = {'policy': ppo.Policy(cfg.policy_hidden, 21).init(jax.random.PRNGKey(0), jnp.zeros((1, 69)))}
    humanoid.save(str(tmp_path / 'expert'), ppo.policy_checkpoint(params, ppo.ObsNorm.init(69)),
                  dict(config=dataclasses.asdict(cfg)))
    path = str(tmp_path / 'humanoidmaze-medium-navigate-v0.npz')
    meta = generate.generate_dataset('humanoidmaze-medium-navigate-v0', path, num_episodes=1, episode_length=6,
                                     chunk_steps=3, expert_dir=str(tmp_path / 'expert'), compress=False)
    with np.load(path) as f:
        d = dict(f)
    assert d['observations'].shape == (6, 69) and d['actions'].shape == (6, 21)
    assert d['qpos'].shape == (6, 28) and d['qvel'].shape == (6, 27)
    assert np.all(np.abs(d['actions']) <= 1.0) and d['actions'].std() > 0.1  # noise 0.2 around the policy
    np.testing.assert_array_equal(d['terminals'], [0, 0, 0, 0, 0, 1])
    np.testing.assert_allclose(d['observations'][:, :2], d['qpos'][:, :2], atol=1e-6)
    assert meta['num_train_episodes'] == 1 and meta['recipe']['episode_length'] == 6


def test_training_in_progress_resumes():
    """experiments/humanoid_expert/ (the last GPU sitting's state) restores into a fresh train state of
    the humanoid's sizes, and its policy loads: the next sitting can `--resume` it."""
    from hgr_mjx.experts import trainer

    path = os.path.join(os.path.dirname(__file__), '..', 'experiments', 'humanoid_expert')
    cfg, meta = trainer.load_config(path, humanoid.PROG, 'humanoid')
    assert cfg.tanh_squash and meta['env_steps'] > 0 and meta['curve']

    class Sized:  # the humanoid's sizes only: restoring reads the networks, not the envs
        observation_size, action_size = 69, 21

        def reset(self, rng):
            return jnp.zeros(69)

    fresh = ppo.init(jax.random.PRNGKey(0), Sized(), dataclasses.replace(cfg, num_envs=8, num_minibatches=8))
    state = trainer.restore_train_state(path, fresh, humanoid.PROG)
    assert int(state.env_steps) == meta['env_steps'] and float(state.obs_norm.count) > 0
    changed = jax.tree_util.tree_map(lambda a, b: bool(jnp.any(a != b)), state.params, fresh.params)
    assert all(jax.tree_util.tree_leaves(changed))
    a = np.asarray(humanoid.load_policy(path)(jnp.zeros((3, 69)), jnp.tile(jnp.array([1.0, 0.0]), (3, 1))))
    assert a.shape == (3, 21) and np.all(np.abs(a) < 1.0)


def test_resume_builds_the_saved_env(tmp_path, monkeypatch):
    """A sitting records the env settings (solver, training aids) in expert.json['env']; `--resume` builds
    its env from them whatever the flags say, and measures on the same solver without the aids."""
    import json

    built, passed = [], {}
    monkeypatch.setattr(humanoid, 'HumanoidDirection', lambda **kw: built.append(kw) or kw)
    monkeypatch.setattr(humanoid.trainer, 'main', lambda parser, env, measure, argv, **kw: passed.update(kw) or 0)
    humanoid.main(['--height-bonus', '0.25', '--solver', '8', '8', '--out', str(tmp_path)])
    fresh = dict(ls_iterations=8, solver_iterations=8, height_bonus=0.25, standing_starts=humanoid.STANDING_STARTS,
                 fall_restart_height=0.0)
    assert built == [fresh, dict(ls_iterations=8, solver_iterations=8)] and passed['env_settings'] == fresh
    saved = dict(ls_iterations=16, solver_iterations=16, height_bonus=0.5, standing_starts=0.125)
    (tmp_path / 'expert.json').write_text(json.dumps(dict(config=dataclasses.asdict(humanoid.DEFAULTS), env=saved)))
    built.clear()
    humanoid.main(['--resume', str(tmp_path), '--height-bonus', '0.0', '--fall-restart-height', '0.9'])
    # the saved settings win over the flags; one the expert predates takes its flag
    assert built == [dict(saved, fall_restart_height=0.9), dict(ls_iterations=16, solver_iterations=16)]
    assert passed['env_settings'] == built[0]
    built.clear()  # --override changes a saved env setting for the resumed sitting
    humanoid.main(['--resume', str(tmp_path), '--override', 'standing_starts=0.75', '--override',
                   'fall_restart_height=1.0'])
    assert built[0] == dict(saved, standing_starts=0.75, fall_restart_height=1.0) and passed['env_settings'] == built[0]
    built.clear()  # --measure-only measures the expert in --out on its own solver
    humanoid.main(['--measure-only', '--out', str(tmp_path), '--solver', '8', '8'])
    assert built[1] == dict(ls_iterations=16, solver_iterations=16)
    meta = json.loads(open(os.path.join(os.path.dirname(__file__), '..', 'experiments', 'humanoid_expert',
                                        'expert.json')).read())
    assert set(meta['env']) == set(saved)  # the sitting in progress resumes on its own env


def test_sac_humanoid_is_ogbench_recipe_shaped_for_the_gpu(tmp_path, monkeypatch):
    """`--algorithm sac`: OGBench's humanoid SAC networks and task reward (no aid unless asked for), with
    the GPU shape of issue 55: 1-4k envs, batches of 8-32k, a few updates per batched step, n-step returns,
    normalised observations, a replay that fits whole rounds."""
    from hgr_mjx.experts import trainer

    built = []
    monkeypatch.setattr(humanoid, 'HumanoidDirection', lambda **kw: built.append(kw) or kw)
    monkeypatch.setattr(humanoid.trainer, 'main', lambda parser, env, measure, argv, **kw: 0)
    humanoid.main(['--algorithm', 'sac', '--out', str(tmp_path)])
    humanoid.main(['--algorithm', 'sac', '--standing-starts', '0.3', '--out', str(tmp_path)])
    humanoid.main(['--out', str(tmp_path)])
    assert [(b['height_bonus'], b['standing_starts']) for b in built[::2]] == [
        (0.0, 0.0), (0.0, 0.3), (humanoid.HEIGHT_BONUS, humanoid.STANDING_STARTS)]
    parser = humanoid.build_parser()
    cfg = trainer.config_from_args(parser.parse_args(['--algorithm', 'sac']), parser, 'sac')
    assert cfg == humanoid.SAC_DEFAULTS and cfg.critic_hidden == (1024,) * 3 and cfg.critic_layer_norm
    assert cfg.q_aggregate == 'mean' and cfg.discount == 0.99 and cfg.tau == 0.005
    assert 1024 <= cfg.num_envs <= 4096 and 8192 <= cfg.batch_size <= 32768 and 1 <= cfg.updates_per_step <= 8
    assert cfg.n_step > 1 and cfg.normalize_obs and cfg.replay_size % cfg.num_envs == 0
    assert cfg.replay_size >= 1_000_000  # OGBench's 1M transitions

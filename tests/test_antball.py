"""The dribbling expert's training env against OGBench's `online-antball-v0`, and the expert's contract."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hgr_mjx.experts.antball.env import AntBall, expert_observation
from hgr_mjx.envs.locomaze.soccer import BALL_QPOS
from hgr_mjx.experts import antball
from hgr_mjx.experts.learners import ppo


@pytest.fixture(scope='module')
def env():
    return AntBall()


@pytest.fixture(scope='module')
def step(env):
    return jax.jit(env.step)


@pytest.fixture
def ogbench_env(monkeypatch):
    """OGBench's AntBallEnv, whose constructor renders once; here its viewer is a stand-in."""
    from ogbench.online_locomotion.ant_ball import AntBallEnv

    cam = SimpleNamespace(lookat=np.zeros(3), distance=0.0, elevation=0.0)
    monkeypatch.setattr(AntBallEnv, 'render',
                        lambda self: setattr(self.mujoco_renderer, 'viewer', SimpleNamespace(cam=cam)))
    ref = AntBallEnv()
    ref.reset(seed=0)
    return ref


def test_model_equals_ogbench(env, ogbench_env):
    ref, ours = ogbench_env.model, env.mj_model
    assert (ours.nq, ours.nv, ours.nu, ours.nbody) == (ref.nq, ref.nv, ref.nu, ref.nbody) == (22, 20, 8, 15)
    for f in ('body_mass', 'body_inertia', 'body_pos', 'qpos0', 'dof_armature', 'dof_damping', 'actuator_gear',
              'jnt_range'):
        np.testing.assert_allclose(getattr(ours, f), getattr(ref, f), err_msg=f)
    for name in ('ball', 'floor', 'torso_geom'):
        for f in ('type', 'size', 'condim', 'priority', 'contype', 'conaffinity', 'friction', 'margin'):
            np.testing.assert_allclose(getattr(ours.geom(name), f), getattr(ref.geom(name), f), err_msg=f'{name}.{f}')


def test_observation_reward_and_termination_follow_ogbench(env, step, ogbench_env):
    ref = ogbench_env
    rng = np.random.default_rng(0)
    for _ in range(3):  # the ball falls from 3 m: a few steps in, it is still in the air
        ref.step(rng.uniform(-1, 1, 8))
    s0 = env.reset(jax.random.PRNGKey(0))
    data0 = s0.pipeline_state.replace(qpos=jnp.asarray(ref.data.qpos, jnp.float32),
                                      qvel=jnp.asarray(ref.data.qvel, jnp.float32))
    goal = jnp.asarray(ref.cur_goal_xy, jnp.float32)
    s0 = s0.replace(pipeline_state=data0, obs=env._obs(data0, goal), info=dict(s0.info, goal=goal))
    np.testing.assert_allclose(s0.obs, ref._get_obs(), atol=1e-5)
    a = rng.uniform(-1, 1, 8)
    _, ref_reward, terminated, _, _ = ref.step(a)
    s1 = step(s0, jnp.asarray(a, jnp.float32))
    np.testing.assert_allclose(float(s1.reward), ref_reward, atol=0.05)  # the ant's MJX contact gap, x 35
    q0, q1 = np.asarray(data0.qpos), np.asarray(s1.pipeline_state.qpos)
    dist = lambda q: (np.linalg.norm(q[:2] - q[15:17]), np.linalg.norm(q[15:17] - np.asarray(goal)))  # noqa: E731
    (ab0, bg0), (ab1, bg1) = dist(q0), dist(q1)
    np.testing.assert_allclose(float(s1.reward), 10 * (2.5 * (bg0 - bg1) + (ab0 - ab1)), rtol=1e-4, atol=1e-5)
    assert float(s1.done) == float(terminated) == 0.0
    high = s1.replace(pipeline_state=s1.pipeline_state.replace(qpos=s1.pipeline_state.qpos.at[2].set(3.0)))
    assert float(step(high, jnp.asarray(a, jnp.float32)).done) == 1.0  # torso above 1.0 ends the episode


def test_reset_draws_ogbench_ranges(env):
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(1), 256))
    q, goal = np.asarray(states.pipeline_state.qpos), np.asarray(states.info['goal'])
    assert np.abs(q[:, :2]).max() <= 1.0 and np.abs(q[:, :2]).max() > 0.9
    assert np.abs(q[:, 15:17]).max() <= 2.0 and np.abs(q[:, 15:17]).max() > 1.8
    assert np.abs(goal).max() <= 12.0 and np.abs(goal).max() > 11.0
    np.testing.assert_array_less(np.abs(q[:, 17] - 3.0), 0.1 + 1e-6)  # dropped from 3 m, with the reset noise
    obs = np.asarray(states.obs)
    np.testing.assert_allclose(obs[:, -4:-2], q[:, 15:17] - q[:, :2], atol=1e-6)
    np.testing.assert_allclose(obs[:, -2:], goal - q[:, 15:17], atol=1e-6)


def test_antball_expert_contract(tmp_path):
    """A saved dribbling expert loads as act(obs_42, goal_xy) -> 8 actions that see only relative xy."""
    cfg = dataclasses.replace(antball.DEFAULTS, num_envs=8, unroll_length=2, num_minibatches=2, policy_hidden=(16,),
                              value_hidden=(16,))
    assert not cfg.bootstrap_timeouts and cfg.episode_length == 200
    params = {'policy': ppo.Policy(cfg.policy_hidden, 8).init(jax.random.PRNGKey(0), jnp.zeros((1, 42)))}
    norm = ppo.ObsNorm.init(42).update(jax.random.normal(jax.random.PRNGKey(1), (64, 42)))
    antball.save(str(tmp_path), ppo.policy_checkpoint(params, norm), dict(config=dataclasses.asdict(cfg)))
    act = antball.load_policy(str(tmp_path))
    obs = jax.random.normal(jax.random.PRNGKey(2), (5, 42)) * 3
    goal = jax.random.normal(jax.random.PRNGKey(3), (5, 2)) * 5
    a = np.asarray(act(obs, goal))
    assert a.shape == (5, 8) and np.all(np.abs(a) <= 1.0)
    want = ppo.deterministic_action(params, norm, expert_observation(obs, goal), cfg, 8)
    np.testing.assert_allclose(a, want, rtol=1e-6)
    shift = jnp.array([7.0, -3.0])
    moved = obs.at[:, :2].add(shift).at[:, BALL_QPOS:BALL_QPOS + 2].add(shift)
    np.testing.assert_allclose(act(moved, goal + shift), a, atol=1e-5)  # translation-invariant input
    with pytest.raises(FileNotFoundError, match='experts.antball'):
        antball.load_policy(str(tmp_path / 'missing'))


def test_packaged_antball_expert():
    """The dribbler shipped in the package: its recorded quality (measured on the GPU after training;
    docs/plots/antball_expert_rollouts.png draws its episodes) and the AntSoccer-observation contract."""
    import json
    import os

    with open(os.path.join(antball.PACKAGE_DIR, 'expert.json')) as f:
        meta = json.load(f)
    quality = meta['quality']
    assert quality['success_fraction'] > 0.4 and quality['mean_ball_speed_to_goal'] > 0.3, quality
    assert quality['healthy_fraction'] > 0.95 and quality['steps'] == 200, quality
    assert not meta['config']['bootstrap_timeouts'] and meta['config']['episode_length'] == 200
    act = antball.load_policy()
    obs = jax.random.normal(jax.random.PRNGKey(4), (6, 42))
    goal = jax.random.normal(jax.random.PRNGKey(5), (6, 2)) * 4
    a = np.asarray(act(obs, goal))
    assert a.shape == (6, 8) and np.all(np.abs(a) <= 1.0)
    assert np.abs(a - np.asarray(act(obs, -goal))).max() > 1e-2  # the goal is an input

"""AntMaze in MJX against OGBench's own CPU environment (`pip install ogbench`).

Where they differ, and why the tolerances are what they are: with no contact the MJX step equals
C MuJoCo to float32 precision. With ground or wall contacts MJX picks a different tangent frame
for capsule-plane contacts (C MuJoCo aligns it with the capsule, MJX derives it from the normal
alone), and under the pyramidal friction cone of OGBench's ant the frame changes the friction
forces, so one env step from the same state lands about 1e-3 apart (float64 MJX gives the same
gap, so it is not precision). The contact budget on top of MJX is exact.
"""

from __future__ import annotations

import gymnasium
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import ogbench.locomaze  # noqa: F401
import pytest

from hgr_mjx.envs.locomaze import mjcf
from hgr_mjx.envs.locomaze.ant import AntMaze
from tests.model_parity import assert_models_equal

@pytest.fixture(scope='module')
def ant():
    """(env, jitted one-env-step qpos, qvel, action -> qpos, qvel) shared by the tests."""
    env = AntMaze('medium')

    def step(qpos, qvel, a):
        d = env.physics_step(env.make_data(qpos, qvel), a)
        return d.qpos, d.qvel

    return env, jax.jit(step)


def _ogbench():
    ref = gymnasium.make('antmaze-medium-v0').unwrapped
    ref.reset(seed=0)
    return ref


def wall_rollout(steps: int = 150, seed: int = 0) -> tuple[np.ndarray, ...]:
    """(qpos, qvel, action, next qpos, wall contact after the step) of an OGBench rollout that starts
    0.8 m from a wall face (the legs reach it), under uniform random actions."""
    ref = _ogbench()
    model, data = ref.model, ref.data
    q = np.array(model.qpos0, float)
    q[:2] = [0.0, -1.2]
    data.qpos[:], data.qvel[:] = q, 0.0
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(steps):
        a = rng.uniform(-1, 1, 8)
        qp, qv = data.qpos.copy(), data.qvel.copy()
        ref.step(a)
        names = {model.geom(g).name for c in data.contact[:data.ncon] for g in c.geom}
        rows.append((qp, qv, a, data.qpos.copy(), any(n.startswith(mjcf.WALL_GEOM_PREFIX) for n in names)))
    return tuple(np.stack(x) for x in zip(*rows))


def test_model_equals_ogbench():
    assert_models_equal(mjcf.antmaze_model('medium'), _ogbench().model)


def test_step_without_contacts_equals_ogbench(ant):
    env, step = ant
    ref = _ogbench()
    q = np.array(ref.model.qpos0, float)
    q[:3] = [0.0, 0.0, 8.0]  # in the air: joints, limits, damping and gravity, no contact
    ref.set_state(q, np.zeros(14))
    rng = np.random.default_rng(0)
    qpos, qvel = jnp.asarray(q, jnp.float32), jnp.zeros(14)
    for _ in range(5):
        a = rng.uniform(-1, 1, 8)
        ref.step(a)
        qpos, qvel = step(qpos, qvel, jnp.asarray(a, jnp.float32))
        np.testing.assert_allclose(qpos, ref.data.qpos, atol=1e-4)


def test_one_step_parity_with_wall_contacts(ant):
    """From each state of an OGBench rollout beside a wall, one MJX step lands near OGBench's."""
    env, step = ant
    qpos, qvel, actions, nxt, wall = wall_rollout()
    errs = []
    for qp, qv, a, ref_next in zip(qpos, qvel, actions, nxt):
        got, _ = step(jnp.asarray(qp, jnp.float32), jnp.asarray(qv, jnp.float32), jnp.asarray(a, jnp.float32))
        errs.append(np.abs(np.asarray(got) - ref_next).max())
    assert wall.sum() >= 5, 'the rollout must include wall contacts'
    assert np.median(errs) < 5e-3 and max(errs) < 3e-2, (np.median(errs), max(errs))


def test_contact_budget_is_exact(ant):
    """From the same states, 16 candidate pairs per collision function and 8 contact points step
    like MJX's one slot per pair, walls included. (Free rollouts of the two drift apart from float
    rounding alone: the ant is chaotic.)"""
    env, step = ant
    assert (env.max_geom_pairs, env.max_contact_points) == (16, 8)
    full = AntMaze('medium', max_geom_pairs=None, max_contact_points=None)
    full_step = jax.jit(lambda q, v, a: (lambda d: (d.qpos, d.qvel))(full.physics_step(full.make_data(q, v), a)))
    q = np.array(env.mj_model.qpos0, np.float32)
    q[:2] = [0.0, -1.2]
    rng = np.random.default_rng(1)
    a_seq = jnp.asarray(rng.uniform(-1, 1, (40, 8)), jnp.float32)
    state = (jnp.asarray(q), jnp.zeros(14))
    for a in a_seq:
        ours, ref = step(*state, a), full_step(*state, a)
        np.testing.assert_allclose(ours[0], ref[0], atol=1e-5)
        state = ref


def test_reset_and_goal_observation_follow_ogbench(ant):
    env, _ = ant
    states = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(jax.random.split(jax.random.PRNGKey(0), 64), 1)
    obs, goal, target = (np.asarray(x) for x in (states.obs, states.goal, states.target))
    assert obs.shape == (64, 29) and goal.shape == (64, 29) and env.action_size == 8
    init_xy, goal_xy = env.tables.tasks[0]  # cells of task 1
    from hgr_mjx.envs.locomaze import maps

    np.testing.assert_array_less(np.abs(obs[:, :2] - maps.ij_to_xy(init_xy)), 1.0 + 1e-6)  # U(-1, 1) cell noise
    np.testing.assert_array_equal(goal[:, :2], target)  # the goal observation sits at the goal point
    np.testing.assert_array_less(np.abs(target - maps.ij_to_xy(goal_xy)), 1.0 + 1e-6)
    qpos0 = env.mj_model.qpos0
    np.testing.assert_array_less(np.abs(obs[:, 2:15] - qpos0[2:]), 0.1 + 1e-6)  # reset noise U(-0.1, 0.1)
    assert np.abs(obs[:, 2:15] - qpos0[2:]).max() > 0.08
    np.testing.assert_allclose(obs[:, 15:].std(), 0.1, rtol=0.2)  # qvel = 0.1 N(0, 1)
    assert np.abs(goal[:, 15:]).mean() > 0.2  # the goal pose comes after 5 random actions: it moves


def test_direction_env_follows_ogbench_online_ant():
    """The expert's training env: 29-D input, reward = displacement along z, z redrawn on time, health end."""
    from hgr_mjx.experts.ant.env import AntDirection, expert_observation

    env = AntDirection(resample_interval=2)
    reset, step = jax.jit(env.reset), jax.jit(env.step)
    s0 = reset(jax.random.PRNGKey(0))
    assert env.observation_size == 29 == s0.obs.shape[-1] and env.action_size == 8
    z0 = np.asarray(s0.info['direction'])
    np.testing.assert_allclose(np.linalg.norm(z0), 1.0, rtol=1e-5)
    a = jnp.asarray(np.random.default_rng(0).uniform(-1, 1, 8), jnp.float32)
    s1 = step(s0, a)
    moved = np.asarray(s1.pipeline_state.qpos[:2] - s0.pipeline_state.qpos[:2])
    np.testing.assert_allclose(float(s1.reward), moved @ z0, rtol=1e-5, atol=1e-7)
    np.testing.assert_array_equal(s1.info['direction'], z0)  # kept for resample_interval steps
    s2 = step(s1, a)
    assert not np.allclose(s2.info['direction'], z0)  # redrawn after 2 steps
    obs29 = jnp.concatenate([s2.pipeline_state.qpos, s2.pipeline_state.qvel])
    np.testing.assert_array_equal(s2.obs, expert_observation(obs29, s2.info['direction']))
    assert float(s1.done) == 0.0
    high = s1.replace(pipeline_state=s1.pipeline_state.replace(qpos=s1.pipeline_state.qpos.at[2].set(3.0)))
    assert float(step(high, a).done) == 1.0  # torso above 1.0: unhealthy, the episode ends

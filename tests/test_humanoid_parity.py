"""HumanoidMaze in MJX against OGBench's own CPU environment (`pip install ogbench`).

Where they differ: without contacts one MJX env step equals C MuJoCo's to float32 precision
(qvel within 1e-4). The humanoid's contacts are stiff (solref 0.015) and frictionless (condim 1),
so a contact that begins inside a step at a slightly different substep (float32 against
float64 distances) changes that step's velocities by up to ~1 rad/s; the median step stays
close. Removing the sensors changes nothing: C MuJoCo steps the sensorless model exactly as
OGBench's.
"""

from __future__ import annotations

import gymnasium
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import ogbench.locomaze  # noqa: F401
import pytest

from hgr_mjx.envs.locomaze import humanoid_body, maps, mjcf
from hgr_mjx.envs.locomaze.humanoid import HumanoidMaze
from tests.model_parity import assert_models_equal

FIELDS = ('body_mass', 'body_inertia', 'body_pos', 'body_quat', 'body_ipos', 'jnt_type', 'jnt_axis', 'jnt_range',
          'jnt_stiffness', 'dof_armature', 'dof_damping', 'actuator_gear', 'actuator_ctrlrange', 'actuator_trnid',
          'qpos0', 'opt.gravity', 'opt.timestep', 'opt.integrator', 'opt.cone', 'opt.solver', 'opt.iterations',
          'opt.ls_iterations')



@pytest.fixture(scope='module')
def maze():
    """(env, jitted batched one env step (qpos, qvel, action) -> (qpos, qvel, observation))."""
    env = HumanoidMaze('medium')

    def step(qpos, qvel, a):
        d = env.physics_step(env.make_data(qpos, qvel), a)
        return d.qpos, d.qvel, env.observe(d)

    return env, jax.jit(jax.vmap(step))


def _ogbench(maze_type: str = 'medium'):
    ref = gymnasium.make(f'humanoidmaze-{maze_type}-v0').unwrapped
    ref.reset(seed=0)
    return ref


def wall_rollout(steps: int = 60, seed: int = 0):
    """OGBench rollout under uniform random actions from its random reset pose 0.5 m from a wall
    face, falling: (qpos, qvel, action, next qpos, next qvel, next observation, wall contact, contacts)."""
    ref = _ogbench()
    q = ref.data.qpos.copy()
    q[:2] = [0.0, -1.5]
    ref.set_state(q, ref.data.qvel.copy())
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(steps):
        a = rng.uniform(-1, 1, 21)
        qp, qv = ref.data.qpos.copy(), ref.data.qvel.copy()
        ob, *_ = ref.step(a)
        names = {ref.model.geom(g).name for c in ref.data.contact[:ref.data.ncon] for g in c.geom}
        rows.append((qp, qv, a, ref.data.qpos.copy(), ref.data.qvel.copy(), ob,
                     any(n.startswith(mjcf.WALL_GEOM_PREFIX) for n in names), ref.data.ncon))
    return tuple(np.stack(x) for x in zip(*rows))


@pytest.mark.parametrize('maze_type', ['medium', 'giant'])
def test_model_equals_ogbench(maze_type):
    ours, ref = humanoid_body.humanoid_model(maze_type), _ogbench(maze_type).model
    assert (ours.nq, ours.nv, ours.nu) == (28, 27, 21) and ours.nsensor == 0 and ref.nsensor == 34
    assert_models_equal(ours, ref, fields=FIELDS)


def test_observation_equals_ogbench(maze):
    """From OGBench states: the 69-D observation, the torso subtree velocity included (computed here,
    a sensor there)."""
    env, _ = maze
    ref = _ogbench()
    rng = np.random.default_rng(0)
    observe = jax.jit(lambda q, v: env.observe(env.make_data(q, v)))
    for _ in range(4):
        for _ in range(5):
            ref.step(rng.uniform(-1, 1, 21))
        np.testing.assert_allclose(observe(jnp.asarray(ref.data.qpos), jnp.asarray(ref.data.qvel)), ref.get_ob(),
                                   atol=2e-5)
        mj = mujoco.MjData(env.mj_model)
        mj.qpos[:], mj.qvel[:] = ref.data.qpos, ref.data.qvel
        mujoco.mj_forward(env.mj_model, mj)
        np.testing.assert_allclose(humanoid_body.c_observation(env.mj_model, mj), ref.get_ob(), atol=1e-9)


def test_one_step_parity_with_contacts(maze):
    """From each state of an OGBench rollout of the fallen humanoid beside a wall, one MJX step."""
    env, step = maze
    qpos, qvel, actions, nxt_q, nxt_v, nxt_ob, wall, ncon = wall_rollout()
    got_q, got_v, got_ob = (np.asarray(x) for x in step(*(jnp.asarray(x, jnp.float32) for x in (qpos, qvel, actions))))
    q_err, v_err = np.abs(got_q - nxt_q).max(1), np.abs(got_v - nxt_v).max(1)
    assert (ncon > 0).mean() > 0.5 and wall.sum() >= 3, ((ncon > 0).mean(), wall.sum())
    assert np.median(q_err) < 2e-3 and q_err.max() < 5e-2, (np.median(q_err), q_err.max())
    assert np.median(v_err) < 0.1 and v_err.max() < 3.0, (np.median(v_err), v_err.max())
    np.testing.assert_allclose(got_ob[:, :2], nxt_ob[:, :2], atol=5e-2)


def test_reset_states_are_free_of_contacts(maze):
    """OGBench's rejection on device: every reset pose has no contact in C MuJoCo, its quaternion is
    a normalised positive-orthant draw and its hinges lie in their ranges."""
    env, _ = maze
    data = jax.jit(jax.vmap(env.reset_model))(jax.random.split(jax.random.PRNGKey(0), 48))
    qpos, qvel = np.asarray(data.qpos, np.float64), np.asarray(data.qvel)
    mj = mujoco.MjData(env.mj_model)
    for q in qpos:
        mj.qpos[:] = q
        mujoco.mj_forward(env.mj_model, mj)
        assert mj.ncon == 0
    np.testing.assert_allclose(qpos[:, :3], np.tile([0.0, 0.0, 1.5], (48, 1)))
    np.testing.assert_allclose(np.linalg.norm(qpos[:, 3:7], axis=1), 1.0, rtol=1e-5)
    assert np.all(qpos[:, 3:7] >= 0)
    lo, hi = env.mj_model.jnt_range[1:, 0], env.mj_model.jnt_range[1:, 1]
    assert np.all(qpos[:, 7:] >= lo - 1e-6) and np.all(qpos[:, 7:] <= hi + 1e-6)
    np.testing.assert_allclose(qvel.std(), 0.1, rtol=0.2)


def test_episode_reset_and_goal_observation(maze):
    env, _ = maze
    states = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(jax.random.split(jax.random.PRNGKey(1), 8), 1)
    obs, goal, target = (np.asarray(x) for x in (states.obs, states.goal, states.target))
    assert obs.shape == (8, 69) == goal.shape and env.action_size == 21 and env.max_episode_steps == 2000
    init_ij, goal_ij = env.tables.tasks[0]
    np.testing.assert_array_less(np.abs(obs[:, :2] - maps.ij_to_xy(init_ij)), 1.0 + 1e-6)
    np.testing.assert_array_equal(goal[:, :2], target)
    assert np.all(goal[:, 23] < 1.0)  # the goal pose, 40 random steps after a drop from 1.5 m: on the floor
    assert HumanoidMaze('giant').max_episode_steps == 4000

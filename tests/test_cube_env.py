"""The cube env against OGBench's CPU env (`ogbench`): its tasks, and its observation and success
from the same physics state."""

from __future__ import annotations

import gymnasium
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import ogbench.manipspace  # noqa: F401  (registers cube-*-v0)
import pytest
from mujoco import mjx

from hgr_mjx.envs.manipspace import cube, cube_step


@pytest.fixture(scope='module', params=['single', 'double'])
def pair(request):
    ref = gymnasium.make(f'cube-{request.param}-v0').unwrapped
    return cube.CubeEnv(request.param), ref


def test_tasks_sizes_and_limits_are_ogbenchs(pair):
    env, ref = pair
    ref.reset(seed=0)
    assert env.num_tasks == ref.num_tasks == 5
    for k, info in enumerate(ref.task_infos):
        np.testing.assert_allclose(env.task_init[k], info['init_xyzs'], atol=1e-7)
        np.testing.assert_allclose(env.task_goal[k], info['goal_xyzs'], atol=1e-7)
    assert env.max_episode_steps == gymnasium.spec(env.name).max_episode_steps
    assert env.observation_size == ref.compute_observation().shape[0] and env.action_size == 5


def _same_state(env, ref) -> mjx.Data:
    """Our MJX data at OGBench's physics state. The pinch site's pose and the right pad's contact
    force are copied as OGBench's step left them: kinematics of the last substep's start, forces
    after it (our model's own forward pass at the end state differs from them by one substep)."""
    m = env.mj_model
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = ref.data.qpos, ref.data.qvel
    d.mocap_pos[:], d.mocap_quat[:] = ref.data.mocap_pos, ref.data.mocap_quat
    mujoco.mj_forward(m, d)
    d.site_xpos[env.pinch] = ref.data.site_xpos[ref._pinch_site_id]
    d.site_xmat[env.pinch] = ref.data.site_xmat[ref._pinch_site_id]
    d.cfrc_ext[env.right_pad] = ref.data.body('ur5e/robotiq/right_pad').cfrc_ext
    return mjx.put_data(m, d)


def test_observation_and_success_equal_ogbenchs_from_the_same_state(pair):
    """After OGBench's reset and random steps (some gripping, so the pad force is not 0), and with
    a cube forced onto its target: observation within float32 rounding, success equal."""
    env, ref = pair
    ref.reset(seed=1, options=dict(task_id=2))
    observe = jax.jit(env.observe)
    successes = jax.jit(env.cube_successes)
    rng = np.random.default_rng(0)
    seen_contact = False
    for t in range(30):
        if t == 20:  # put cube 0 on its target: success for single, one of two for double
            qadr = env.cube_qpos[0]
            ref.data.qpos[qadr:qadr + 3] = ref.data.mocap_pos[env.mocap[0]]
            mujoco.mj_forward(ref.model, ref.data)
        else:
            a = rng.uniform(-1, 1, 5)
            a[2], a[4] = -1.0, 1.0 if t > 10 else -1.0  # down to the floor, then close the gripper
            ref.step(a)
        data = _same_state(env, ref)
        ob = ref.compute_observation()
        np.testing.assert_allclose(np.asarray(observe(data)), ob, atol=2e-5, rtol=1e-5)
        np.testing.assert_array_equal(np.asarray(successes(data)), ref._compute_successes())
        seen_contact |= ob[18] > 0
    assert np.all(np.asarray(successes(data))[:1])
    assert seen_contact, 'the steps never pressed the pad: the contact entry went untested'


def test_unknown_env_type_is_an_error():
    with pytest.raises(ValueError, match='unknown cube env type'):
        cube.CubeEnv('octuple-deluxe')


def test_one_mjx_substep_equals_c_mujoco_on_the_primitive_model_with_contacts():
    """From states where the pads press on the floor (OGBench's own steps, 4-6 contacts), one MJX
    substep of the cube model (`cube_step.step`, the env's) against one C MuJoCo step of the same
    model. Measured: arm and cube velocities within 2e-5; the gripper linkage's within 0.13 rad/s at
    speeds of ~4 rad/s, qpos within 2.6e-4, the same in float64 MJX and with `mjx.step`: MJX's own
    contact-solver gap on this stiff linkage (pads solref 0.004, impratio 10), not float32 rounding.
    Over whole plans it stays small (tests/test_cube_replay.py)."""
    env = cube.CubeEnv('single')
    ref = gymnasium.make('cube-single-v0').unwrapped
    ref.reset(seed=2, options=dict(task_id=2))
    m = env.mj_model
    step = jax.jit(lambda d: cube_step.step(env.model, d))
    rng = np.random.default_rng(0)
    worst_q = worst_v = worst_rest = 0.0
    linkage = np.arange(6, 14)  # the gripper's 8 hinge dofs
    contacts = 0
    for t in range(24):
        a = rng.uniform(-1, 1, 5)
        a[2], a[4] = -1.0, 1.0 if t > 12 else -1.0
        ref.step(a)
        if t < 12 or t % 3:
            continue
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:], d.ctrl[:] = ref.data.qpos, ref.data.qvel, ref.data.ctrl
        d.mocap_pos[:], d.mocap_quat[:] = ref.data.mocap_pos, ref.data.mocap_quat
        mujoco.mj_forward(m, d)
        contacts += d.ncon
        # the MJX model has fewer contact slots than `m` (no arm-capsule contacts), so the state is
        # put on its own data, not `mjx.put_data(m, d)`
        got = step(mjx.make_data(env.model).replace(
            qpos=jnp.asarray(d.qpos, jnp.float32), qvel=jnp.asarray(d.qvel, jnp.float32),
            ctrl=jnp.asarray(d.ctrl, jnp.float32), mocap_pos=jnp.asarray(d.mocap_pos, jnp.float32),
            mocap_quat=jnp.asarray(d.mocap_quat, jnp.float32),
            qacc_warmstart=jnp.asarray(d.qacc_warmstart, jnp.float32)))
        mujoco.mj_step(m, d)
        worst_q = max(worst_q, float(np.abs(np.asarray(got.qpos) - d.qpos).max()))
        err_v = np.abs(np.asarray(got.qvel) - d.qvel)
        worst_v = max(worst_v, float(err_v.max()))
        worst_rest = max(worst_rest, float(np.delete(err_v, linkage).max()))
    assert contacts > 0
    assert worst_q < 4e-4 and worst_v < 0.2 and worst_rest < 1e-4, (worst_q, worst_v, worst_rest)

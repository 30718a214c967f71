"""cube-single's evaluation reset and the plan oracle on its five tasks, MJX against OGBench's env.

The reset and the step compile once, together, in the module fixture: one episode per task, 100
of its 200 steps (a plan takes ~88 and has its cube on target by ~75; `benchmarks/cube_play.py`
runs whole episodes)."""

from __future__ import annotations

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import ogbench.manipspace  # noqa: F401  (registers cube-*-v0)
import pytest

from hgr_mjx.data.collectors import play
from hgr_mjx.data.oracles.reference import ogbench_task_oracle
from hgr_mjx.envs.manipspace import arm_control, cube

PER_TASK = 1
STEPS = 100


@pytest.fixture(scope='module')
def rollout():
    env = cube.CubeEnv('single')
    ids = jnp.repeat(jnp.arange(1, env.num_tasks + 1), PER_TASK)
    init, final = jax.jit(lambda k: play.task_oracle_rollout(env, k, ids, STEPS))(jax.random.PRNGKey(0))
    return env, np.asarray(ids), init, final


def _cube_obs(ob: np.ndarray) -> np.ndarray:
    return ob[..., 19:22] / cube.XYZ_SCALE + np.asarray(cube.XYZ_CENTER)


def test_evaluation_reset_states_are_ogbenchs(rollout):
    """Per task, ours and OGBench's reset (3 seeds) agree on what is fixed and stay in the same ranges
    on what is random: the cube within U(+-0.01) of the task's init xy on the table, the goal
    observation's cube at the task's goal (settled over 2 steps: < 1 mm), the pinch in the arm's
    sampling box pointing down with the gripper open, the target the task's goal."""
    env, ids, init, _ = rollout
    ref = gymnasium.make('cube-single-v0').unwrapped
    obs, goal_obs = np.asarray(init.obs), np.asarray(init.goal)
    lo, hi = np.asarray(cube.ARM_SAMPLING)
    for k in range(env.num_tasks):
        task_init, task_goal = env.task_init[k, 0], env.task_goal[k, 0]
        ours = [(obs[i], goal_obs[i]) for i in np.flatnonzero(ids == k + 1)]
        theirs = []
        for seed in range(3):
            ob, info = ref.reset(seed=seed, options=dict(task_id=k + 1))
            theirs.append((ob, info['goal']))
        for ob, g in ours + theirs:
            c = _cube_obs(ob)
            assert np.all(np.abs(c[:2] - task_init[:2]) <= 0.0101) and abs(c[2] - 0.02) < 1e-3
            assert np.abs(_cube_obs(g) - task_goal).max() < 1e-3
            pinch = ob[12:15] / cube.XYZ_SCALE + np.asarray(cube.XYZ_CENTER)
            assert np.all(pinch > lo - 2e-3) and np.all(pinch < hi + 2e-3), pinch
            assert ob[17] < 1e-3  # 3 * opening: open
        np.testing.assert_allclose(np.asarray(init.target)[ids == k + 1], np.tile(task_goal, (PER_TASK, 1)), atol=1e-7)
    assert np.asarray(init.t).max() == 0 and not np.asarray(init.done).any()
    # Pointing down: the pinch frame's z axis is the world's -z.
    zaxis = np.asarray(init.data.site_xmat)[:, env.pinch].reshape(-1, 3, 3)[:, :, 2]
    np.testing.assert_allclose(zaxis, np.tile([0.0, 0.0, -1.0], (len(ids), 1)), atol=1e-3)
    yaw = np.asarray(jax.vmap(lambda m: arm_control.yaw_of(m.reshape(3, 3)))(init.data.site_xmat[:, env.pinch]))
    assert np.ptp(yaw) > 0.5  # the arm's yaw is random


def test_plan_oracle_solves_the_tasks_as_on_ogbenchs_env(rollout):
    """The oracle (OGBench's plan, `choose_task_cube`) on our env and on OGBench's: at least 4 of 5
    episodes solved on each (C MuJoCo: 0.98 over 50 episodes, spec/mjx-notes.md); a solved episode
    ended, frozen, at its success step."""
    env, ids, _, final = rollout
    success = np.asarray(final.success)
    assert success.mean() >= 0.8, success
    assert np.all(np.asarray(final.done)[success]) and np.all(np.asarray(final.t)[success] < STEPS)
    ref = np.concatenate([ogbench_task_oracle('single', k, 1) for k in range(1, env.num_tasks + 1)])
    assert ref.mean() >= 0.8, ref

"""The JAX cube play oracle (data/oracles/cube_plan.py) against OGBench's CubePlanOracle, fed the same
random numbers; the data-collection targets (CubeEnv.new_target); the task oracle's cube choice.
Nothing here steps the physics."""

from __future__ import annotations

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import ogbench.manipspace  # noqa: F401  (registers cube-*-v0)
import pytest
from ogbench.manipspace import lie
from ogbench.manipspace.oracles.plan.cube_plan import CubePlanOracle
from scipy.ndimage import gaussian_filter1d

from hgr_mjx.data.collectors import play
from hgr_mjx.data.oracles import cube_plan as cp
from hgr_mjx.envs.manipspace import cube


@pytest.fixture(scope='module')
def ogbench_double():
    env = gymnasium.make('cube-double-v0', terminate_at_goal=False, mode='data_collection', max_episode_steps=1001)
    return env, CubePlanOracle(env=env, noise=0.1, noise_smoothing=0.5)


def _ogbench_draws(seed: int, length: int) -> cp.PlanDraws:
    """The numbers OGBench's oracle drew after np.random.seed(seed), in its order: final pose (reset),
    hover heights, clearance offset, 10 time jitters (compute_keyframes), plan noise (compute_plan)."""
    np.random.seed(seed)
    final_pos = np.random.uniform(*np.asarray(cube.ARM_SAMPLING))
    final_yaw = np.random.uniform(-np.pi, np.pi)
    hover = np.array([np.random.uniform(0, 0.1), np.random.uniform(0, 0.1)])
    clearance = np.random.uniform(cp.CLEARANCE_LOW, cp.CLEARANCE_HIGH)
    jitter = np.array([np.random.uniform(-1, 1) for _ in range(10)])
    noise = np.zeros((cp.MAX_PLAN, 5))
    noise[:length] = np.random.normal(0, 1, size=(length, 5))
    return cp.PlanDraws(final_pos=final_pos, final_yaw=final_yaw, hover=hover, clearance=clearance, jitter=jitter,
                        noise=noise)


def _plan_input(info: dict) -> tuple:
    b = info['privileged/target_block']
    return (info['proprio/effector_pos'], info['proprio/effector_yaw'][0], info[f'privileged/block_{b}_pos'],
            info[f'privileged/block_{b}_yaw'][0], info['privileged/target_block_pos'],
            info['privileged/target_block_yaw'][0])


def test_plan_equals_ogbenchs_from_the_same_draws(ogbench_double):
    """Plans from 12 data-collection states (effector yaws spread by random steps): same length, and
    every point within float32 rounding (float64 gives 6e-14). Yaws compare modulo 2 pi."""
    env, oracle = ogbench_double
    make = jax.jit(cp.make_plan)
    for s in range(12):
        ob, info = env.reset(seed=s)
        for _ in range(3 * s):
            ob, _, _, _, info = env.step(env.action_space.sample())
        np.random.seed(s)
        oracle.reset(ob, info)
        ref = oracle._plan
        plan = make(*(jnp.asarray(x, jnp.float32) for x in _plan_input(info)), _ogbench_draws(s, len(ref)))
        assert int(plan.length) == len(ref)
        got = np.asarray(plan.points[: len(ref)])
        np.testing.assert_allclose(got[:, [0, 1, 2, 4]], ref[:, [0, 1, 2, 4]], atol=2e-5)
        np.testing.assert_allclose(np.asarray(cp.wrap(got[:, 3] - ref[:, 3])), 0.0, atol=5e-5)
        assert np.all(np.asarray(plan.points[len(ref):]) == got[-1])  # rows past the end repeat the last


def test_act_equals_select_action_including_the_unwrapped_yaw(ogbench_double):
    """Along a plan, OGBench's select_action and `act` from the same info give the same action and the
    same done step; an effector yaw near -pi against a plan yaw near +pi saturates as in OGBench."""
    env, oracle = ogbench_double
    ob, info = env.reset(seed=3)
    np.random.seed(3)
    oracle.reset(ob, info)
    plan = cp.make_plan(*(jnp.asarray(x, jnp.float32) for x in _plan_input(info)), _ogbench_draws(3, len(oracle._plan)))
    act = jax.jit(cp.act)
    for k in range(len(oracle._plan) + 2):
        ref = np.asarray(oracle.select_action(ob, info))
        got, done = act(plan.replace(step=jnp.int32(k)), jnp.asarray(info['proprio/effector_pos'], jnp.float32),
                        jnp.float32(info['proprio/effector_yaw'][0]), jnp.float32(info['proprio/gripper_opening'][0]))
        np.testing.assert_allclose(np.asarray(got), ref, atol=5e-4)
        assert bool(done) == oracle.done
        ob, _, _, _, info = env.step(ref)
    wrapped = plan.replace(points=plan.points.at[:, 3].set(3.1), step=jnp.int32(0))
    a, _ = act(wrapped, jnp.zeros(3), jnp.float32(-3.1), jnp.float32(0.0))
    assert float(a[3]) == 1.0  # 6.2 rad the long way, clipped: OGBench's quirk kept


def test_geodesic_midpoint_and_noise_filter_equal_ogbenchs_and_scipys():
    rng = np.random.default_rng(0)
    for _ in range(20):
        p0, p1 = rng.normal(size=3), rng.normal(size=3)
        y0, y1 = rng.uniform(-7, 7, 2)
        pose = lambda p, y: lie.SE3.from_rotation_and_translation(lie.SO3.from_z_radians(y), p)  # noqa: E731
        ref = lie.interpolate(pose(p0, y0), pose(p1, y1))
        xy, yaw = cp.se2_midpoint(jnp.asarray(p0), y0, jnp.asarray(p1), y1)
        np.testing.assert_allclose(np.asarray(xy), ref.translation()[:2], atol=1e-5)
        assert abs(float(cp.wrap(yaw - ref.rotation().compute_yaw_radians()))) < 1e-5
    noise = rng.normal(size=(cp.MAX_PLAN, 5)).astype(np.float32)
    for length in range(cp.MAX_PLAN - 4, cp.MAX_PLAN + 1):
        got = np.asarray(cp.smooth(jnp.asarray(noise), jnp.int32(length)))[:length]
        np.testing.assert_allclose(got, gaussian_filter1d(noise[:length], sigma=0.5, axis=0), atol=1e-6)


@pytest.fixture(scope='module')
def double_env():
    return cube.CubeEnv('double')


def _with_cubes(env, data, pos):
    qpos = data.qpos.at[env.cube_qpos[:, None] + np.arange(3)].set(jnp.asarray(pos, jnp.float32))
    return data.replace(qpos=qpos)


def test_new_target_picks_top_cubes_and_stacks_at_p_stack(double_env):
    """Two cubes side by side: either is the target; p_stack = 0.25 stacks a quarter of the targets
    on the other cube (+0.04 z), the rest lie on the table in the sampling box with z 0.02; the
    other target is hidden. Stacked cubes: only the upper one is a target, never stacked again."""
    env = double_env
    base = env.reset_data()
    side = _with_cubes(env, base, [[0.35, -0.1, 0.02], [0.5, 0.1, 0.02]])
    keys = jax.random.split(jax.random.PRNGKey(0), 4000)
    data, target = jax.jit(jax.vmap(env.new_target, in_axes=(0, None, None)))(keys, side, jnp.float32(0.25))
    mocap = np.asarray(data.mocap_pos)[:, env.mocap]  # (K, 2, 3)
    target = np.asarray(target)
    assert 0.45 < target.mean() < 0.55
    mine = mocap[np.arange(len(target)), target]
    hidden = mocap[np.arange(len(target)), 1 - target]
    np.testing.assert_allclose(hidden, np.broadcast_to(cube.HIDDEN_TARGET, hidden.shape))
    stacked = np.isclose(mine[:, 2], 0.06)
    assert 0.22 < stacked.mean() < 0.28
    other = np.asarray([[0.35, -0.1], [0.5, 0.1]])[1 - target]
    np.testing.assert_allclose(mine[stacked, :2], other[stacked], atol=1e-6)
    flat = mine[~stacked]
    assert np.allclose(flat[:, 2], 0.02)
    lo, hi = np.asarray(cube.TARGET_SAMPLING)
    assert np.all((flat[:, :2] >= lo) & (flat[:, :2] <= hi))
    tower = _with_cubes(env, base, [[0.4, 0.0, 0.02], [0.405, 0.0, 0.06]])
    np.testing.assert_array_equal(np.asarray(env.top_cubes(tower)), [False, True])
    data, target = jax.jit(jax.vmap(env.new_target, in_axes=(0, None, None)))(keys[:200], tower, jnp.float32(1.0))
    assert np.all(np.asarray(target) == 1)
    assert np.allclose(np.asarray(data.mocap_pos)[:, env.mocap[1], 2], 0.02)


def test_task_cube_choice_orders_stacks_and_parks_a_swap():
    goals = np.asarray([[0.425, 0.0, 0.06], [0.425, 0.0, 0.02]])
    cubes = np.asarray([[0.425, -0.2, 0.02], [0.425, 0.2, 0.02]])
    park = np.asarray([0.3, 0.3])
    i, target = play.choose_task_cube(cubes, goals, park)
    assert int(i) == 1 and np.allclose(target, goals[1])  # the bottom of the stack first
    cubes = np.asarray([[0.425, -0.2, 0.02], [0.425, 0.0, 0.02]])
    i, target = play.choose_task_cube(cubes, goals, park)
    assert int(i) == 0 and np.allclose(target, goals[0])  # then the top
    swap_goals = np.asarray([[0.425, 0.1, 0.02], [0.425, -0.1, 0.02]])
    swap = np.asarray([[0.425, -0.1, 0.02], [0.425, 0.1, 0.02]])
    i, target = play.choose_task_cube(swap, swap_goals, park)
    assert int(i) == 0 and np.allclose(target, [0.3, 0.3, 0.02])  # both goals taken: park one
    i, _ = play.choose_task_cube(np.asarray([[0.3, 0.3, 0.02], [0.425, 0.1, 0.02]]), swap_goals, park)
    assert int(i) == 1  # now cube 1's goal is free

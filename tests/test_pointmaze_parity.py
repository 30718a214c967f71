"""PointMaze in MJX against OGBench's own CPU environment (`pip install ogbench`)."""

from __future__ import annotations

import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import ogbench.locomaze  # noqa: F401
import pytest

from hgr_mjx.envs.locomaze import maps, mjcf
from hgr_mjx.envs.locomaze.point import PointMaze
from hgr_mjx.envs.registry import make_env

TOL = 1e-4
GEOM_FIELDS = ('type', 'size', 'pos', 'quat', 'contype', 'conaffinity', 'condim', 'friction', 'margin', 'gap',
               'solref', 'solimp', 'solmix', 'priority')


def _ogbench(maze: str, **kw):
    return gymnasium.make(f'pointmaze-{maze}-v0', **kw).unwrapped


@pytest.mark.parametrize('maze', ['medium', 'giant', 'teleport'])
def test_model_equals_ogbench(maze):
    ref = _ogbench(maze).model
    ours = mjcf.pointmaze_model(maze)
    assert ours.opt.timestep == ref.opt.timestep and ours.opt.integrator == ref.opt.integrator
    for f in ('nq', 'nv', 'nu', 'nbody'):
        assert getattr(ours, f) == getattr(ref, f), f
    for f in ('body_mass', 'body_inertia', 'body_pos', 'jnt_type', 'jnt_axis', 'dof_armature', 'dof_damping',
              'dof_frictionloss', 'actuator_gear', 'actuator_ctrlrange', 'opt.gravity'):
        a, b = (np.asarray(eval(f'm.{f}', {'m': m})) for m in (ours, ref))
        np.testing.assert_array_equal(a, b, err_msg=f)
    for g in range(ref.ngeom):
        name = ref.geom(g).name
        ref_g = ref.geom(g)
        if name in ('target',) or name.startswith('teleport'):
            assert ref_g.contype == 0 and ref_g.conaffinity == 0, name  # visual only; omitted here
            continue
        ours_g = ours.geom(name)
        for f in GEOM_FIELDS:
            np.testing.assert_allclose(getattr(ours_g, f), getattr(ref_g, f), err_msg=f'{name}.{f}')


def _wall_seeking_actions(rng, n):
    """Random actions with long pushes into walls and corners, so contacts are exercised."""
    acts = rng.uniform(-1, 1, (n, 2))
    for start in range(0, n, 100):
        acts[start:start + 40] = np.clip(rng.choice([-1.0, 1.0], 2) + 0.2 * rng.normal(size=2), -1, 1)
    return acts


@pytest.mark.parametrize('maze', ['medium', 'giant'])
def test_trajectories_match_ogbench_with_wall_contacts(maze, jitted_env):
    env, _, physics = jitted_env(maze)
    ref = _ogbench(maze)
    ref.reset(seed=0)
    rng = np.random.default_rng(1)
    q0 = np.array([0.3, -0.4])
    ref.set_state(q0, np.zeros(2))
    data = env.make_data(jnp.asarray(q0), jnp.zeros(2))
    errs, pen = [], []
    for a in _wall_seeking_actions(rng, 500):
        ref.step(a)
        data = physics(data, jnp.asarray(a, jnp.float32))
        errs.append(np.abs(np.asarray(data.qpos) - ref.data.qpos).max())
        pen.append(ref.data.ncon > 1)  # more than the floor contact: touching a wall
    assert sum(pen) > 50, 'the rollout must include wall contacts'
    assert max(errs) < TOL, f'max |qpos| error {max(errs):.2e}'


def test_contact_budget_and_solver_caps_are_exact(jitted_env):
    """max_geom_pairs = 4, ls_iterations = 8 and solver_iterations = 4 give the trajectory of MuJoCo's defaults."""
    env, _, physics = jitted_env('medium')
    assert env.max_geom_pairs == 4 and env.ls_iterations == 8 and env.solver_iterations == 4
    full = PointMaze('medium', max_geom_pairs=None, ls_iterations=None, solver_iterations=None)
    full_physics = jax.jit(full.physics_step)
    rng = np.random.default_rng(2)
    d1 = env.make_data(jnp.array([0.0, 0.0]), jnp.zeros(2))
    d2 = full.make_data(jnp.array([0.0, 0.0]), jnp.zeros(2))
    for a in _wall_seeking_actions(rng, 200):
        a = jnp.asarray(a, jnp.float32)
        d1, d2 = physics(d1, a), full_physics(d2, a)
        np.testing.assert_allclose(d1.qpos, d2.qpos, atol=1e-6)


@pytest.mark.parametrize('maze', ['medium', 'large', 'giant', 'teleport'])
def test_tasks_equal_ogbench(maze):
    ref = _ogbench(maze)
    t = maps.maze_tables(maze)
    for k, info in enumerate(ref.task_infos):
        assert tuple(t.tasks[k, 0]) == tuple(info['init_ij']) and tuple(t.tasks[k, 1]) == tuple(info['goal_ij'])
        np.testing.assert_array_equal(maps.ij_to_xy(t.tasks[k, 0]), info['init_xy'])
        np.testing.assert_array_equal(maps.ij_to_xy(t.tasks[k, 1]), info['goal_xy'])


def test_reset_noise_matches_ogbench_ranges():
    env = make_env('pointmaze-medium-v0')
    keys = jax.random.split(jax.random.PRNGKey(0), 2000)
    states = jax.vmap(env.reset, in_axes=(0, None))(keys, 1)
    init = np.asarray(states.obs)
    goal = np.asarray(states.goal)
    np.testing.assert_array_equal(states.goal, states.target)
    for pts, centre in ((init, [0, 0]), (goal, [20, 20])):
        off = pts - np.array(centre)
        assert np.all(np.abs(off) <= 1.0) and np.all(np.abs(off).max(0) > 0.99)
        np.testing.assert_allclose(off.mean(0), 0, atol=0.05)
        np.testing.assert_allclose(off.std(0), 1 / np.sqrt(3), atol=0.03)  # U(-1, 1)


@pytest.mark.parametrize('task_id', [1, 2, 3, 4, 5])
def test_success_and_termination_flags_match_ogbench(task_id, jitted_env):
    env, step, _ = jitted_env('medium')
    ref = _ogbench('medium')
    np.random.seed(task_id)
    ob, info = ref.reset(options=dict(task_id=task_id))
    state = env.state_at(jax.random.PRNGKey(0), jnp.asarray(ob), jnp.zeros(2), jnp.asarray(info['goal']))
    rng = np.random.default_rng(task_id)
    ended = False
    for t in range(1000):
        sub, _ = ref.get_oracle_subgoal(ref.get_xy(), ref.cur_goal_xy)
        d = (sub - ref.get_xy()) / (np.linalg.norm(sub - ref.get_xy()) + 1e-6)
        a = np.clip(d + rng.normal(0, 0.3, 2), -1, 1)
        ob, _, terminated, _, info = ref.step(a)
        state = step(state, jnp.asarray(a, jnp.float32))
        np.testing.assert_allclose(state.obs, ob, atol=TOL)
        assert bool(state.success) == bool(info['success']), t
        assert bool(state.done) == bool(terminated), t
        if terminated:
            ended = True
            break
    assert ended, 'the oracle should reach the goal'
    frozen = step(state, jnp.asarray([1.0, 1.0]))  # a finished episode stays as it is
    np.testing.assert_array_equal(frozen.obs, state.obs)
    assert int(frozen.t) == int(state.t)


def test_time_limit_ends_episode(jitted_env):
    """The last 3 steps of an episode (the session's compiled step, its state set 3 steps before the limit)."""
    env, step, _ = jitted_env('medium')
    state = env.state_at(jax.random.PRNGKey(0), jnp.array([0.0, 0.0]), jnp.zeros(2), jnp.array([20.0, 20.0]))
    state = state.replace(t=jnp.asarray(env.max_episode_steps - 3, state.t.dtype))
    for _ in range(3):
        assert not bool(state.done)
        state = step(state, jnp.zeros(2))
    assert bool(state.done) and not bool(state.success) and int(state.t) == env.max_episode_steps
    assert int(step(state, jnp.zeros(2)).t) == env.max_episode_steps  # frozen after the limit


def test_teleport_matches_ogbench(jitted_env):
    env, step, _ = jitted_env('teleport')
    ref = _ogbench('teleport')
    ref.reset(seed=0)
    pads_out = maps.ij_to_xy(np.array(maps.TELEPORT_OUT))
    for in_pad in maps.ij_to_xy(np.array(maps.TELEPORT_IN)):
        for start_offset, expect in (([0.0, 1.3], True), ([0.0, 1.7], False)):  # along the corridors
            q0 = in_pad + np.array(start_offset)
            ref.set_state(q0, np.zeros(2))
            ob, _, _, _, _ = ref.step(np.zeros(2))
            state = env.state_at(jax.random.PRNGKey(3), jnp.asarray(q0), jnp.zeros(2), jnp.array([100.0, 100.0]))
            state = step(state, jnp.zeros(2))
            np.testing.assert_allclose(state.obs, ob, atol=TOL)  # the observation predates the move
            moved_ref = bool(np.any(np.all(np.isclose(ref.get_xy(), pads_out), axis=1)))
            moved = bool(np.any(np.all(np.isclose(np.asarray(state.data.qpos), pads_out), axis=1)))
            assert moved == moved_ref == expect


def test_teleport_destinations_are_uniform(jitted_env):
    env, step, _ = jitted_env('teleport')
    q0 = jnp.asarray(maps.ij_to_xy(np.array(maps.TELEPORT_IN[0])))
    keys = jax.random.split(jax.random.PRNGKey(0), 600)
    states = jax.vmap(lambda k: env.state_at(k, q0, jnp.zeros(2), jnp.array([100.0, 100.0])))(keys)
    after = jax.vmap(step)(states, jnp.zeros((600, 2)))
    pads_out = maps.ij_to_xy(np.array(maps.TELEPORT_OUT))
    which = np.argmin(np.linalg.norm(np.asarray(after.data.qpos)[:, None] - pads_out[None], axis=-1), axis=1)
    counts = np.bincount(which, minlength=3)
    assert counts.min() > 150, counts


def test_nan_and_misshaped_actions_are_refused(jitted_env):
    env, _, _ = jitted_env('medium')
    state = env.state_at(jax.random.PRNGKey(0), jnp.zeros(2), jnp.zeros(2), jnp.ones(2))
    with pytest.raises(ValueError, match='NaN'):
        env.step(state, jnp.array([jnp.nan, 0.0]))
    with pytest.raises(ValueError, match='dimension'):
        env.step(state, jnp.zeros(3))


def test_unknown_env_lists_valid_names():
    with pytest.raises(ValueError, match='pointmaze-medium-v0'):
        make_env('pointmaze-tiny-v0')

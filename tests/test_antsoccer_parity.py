"""AntSoccer in MJX against OGBench's own CPU environment (`pip install ogbench`).

The ant's MJX gap (tests/test_antmaze_parity.py: capsule-plane tangent frames under the pyramidal
cone, about 1e-3 m per env step with contacts) is the only one: with the ball rolling freely the
step matches to float32 precision, and ant-ball and ball-wall contacts (the ball's condim-6
contacts are their own class under `max_contact_points`) stay within the same gap.
"""

from __future__ import annotations

import gymnasium
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import ogbench.locomaze  # noqa: F401
import pytest

from hgr_mjx.envs.locomaze import maps, mjcf
from hgr_mjx.envs.locomaze.soccer import BALL_QPOS, AntSoccer
from tests.model_parity import assert_models_equal


@pytest.fixture(scope='module')
def soccer():
    """(env, jitted batched one-env-step (qpos, qvel, action) -> (qpos, qvel)), compiled once."""
    env = AntSoccer('arena')

    def step(qpos, qvel, a):
        d = env.physics_step(env.make_data(qpos, qvel), a)
        return d.qpos, d.qvel

    return env, jax.jit(jax.vmap(step))


def _ogbench(maze: str = 'arena'):
    ref = gymnasium.make(f'antsoccer-{maze}-v0').unwrapped
    ref.reset(seed=0)
    return ref


def _pair_kinds(model, data) -> set[tuple[str, str]]:
    """The kinds of contact pairs now: 'ant', 'ball', 'floor' or 'wall' for each side."""
    def kind(g):
        name = model.geom(g).name
        return 'ball' if name == 'ball' else 'floor' if name == 'floor' else \
            'wall' if name.startswith(mjcf.WALL_GEOM_PREFIX) else 'ant'
    return {tuple(sorted((kind(c.geom[0]), kind(c.geom[1])))) for c in data.contact[:data.ncon]}


def ball_rollouts(steps: int = 40, seed: int = 0):
    """OGBench rollouts under uniform random actions, from three starts beside the arena's y = -2
    wall face: the ball resting against the wall and touching the ant's leg; the ball rolling into
    the ant; the ball rolling into the wall. Returns (qpos, qvel, action, next qpos, next qvel,
    ant-ball contact, ball-wall contact) per step."""
    ref = _ogbench()
    model, data = ref.model, ref.data
    starts = (((0.0, -0.95), (0.0, -1.745), (0.0, -0.5)),
              ((0.0, -0.5), (1.6, -0.5), (-3.0, 0.0)),
              ((2.0, 1.0), (0.0, -1.0), (0.0, -3.0)))
    rng = np.random.default_rng(seed)
    rows = []
    for ant_xy, ball_xy, ball_v in starts:
        q = np.array(model.qpos0, float)
        q[:2], q[BALL_QPOS:BALL_QPOS + 3] = ant_xy, (*ball_xy, 0.25)
        v = np.zeros(model.nv)
        v[14:16] = ball_v
        data.qpos[:], data.qvel[:] = q, v
        mujoco.mj_forward(model, data)
        for _ in range(steps):
            a = rng.uniform(-1, 1, 8)
            qp, qv = data.qpos.copy(), data.qvel.copy()
            ref.step(a)
            kinds = _pair_kinds(model, data)
            rows.append((qp, qv, a, data.qpos.copy(), data.qvel.copy(), ('ant', 'ball') in kinds,
                         ('ball', 'wall') in kinds))
    return tuple(np.stack(x) for x in zip(*rows))


@pytest.fixture(scope='module')
def rollout():
    return ball_rollouts()


@pytest.mark.parametrize('maze', ['arena', 'medium'])
def test_model_equals_ogbench(maze):
    assert_models_equal(mjcf.antsoccer_model(maze), _ogbench(maze).model)


def test_observation_and_success_follow_ogbench(soccer):
    """From OGBench states: the 42-D observation, the ball xy it reads, and success on the ball alone."""
    env, _ = soccer
    ref = _ogbench()
    rng = np.random.default_rng(0)
    for _ in range(5):
        ref.step(rng.uniform(-1, 1, 8))
        data = env.make_data(jnp.asarray(ref.data.qpos), jnp.asarray(ref.data.qvel))
        np.testing.assert_allclose(env.observe(data), ref.get_ob(), atol=1e-6)
        np.testing.assert_allclose(env.success_xy(data), ref.get_agent_ball_xy()[1], atol=1e-6)
        for goal in (ref.get_agent_ball_xy()[1] + [0.3, 0.3], ref.get_agent_ball_xy()[1] + [0.4, 0.0],
                     ref.get_agent_ball_xy()[0]):
            ref.set_goal(goal_xy=np.asarray(goal))
            assert bool(env.is_success(env.success_xy(data), jnp.asarray(goal, jnp.float32))) == ref.compute_success()


def test_one_step_parity_with_ball_contacts(soccer, rollout):
    """From each state of OGBench rollouts with ant-ball and ball-wall contacts, one MJX step (with
    the ant's caps) lands near OGBench's; the ball's own coordinates closer still."""
    env, step = soccer
    qpos, qvel, actions, nxt, _, ant_ball, ball_wall = rollout
    got, _ = step(*(jnp.asarray(x, jnp.float32) for x in (qpos, qvel, actions)))
    err = np.abs(np.asarray(got) - nxt).max(1)
    ball_err = np.abs(np.asarray(got)[:, BALL_QPOS:BALL_QPOS + 3] - nxt[:, BALL_QPOS:BALL_QPOS + 3]).max(1)
    assert ant_ball.sum() >= 10 and ball_wall.sum() >= 5, (ant_ball.sum(), ball_wall.sum())
    assert np.median(err) < 5e-3 and err.max() < 6e-2, (np.median(err), err.max())
    touching = ant_ball | ball_wall
    assert np.median(ball_err[touching]) < 5e-3 and np.median(ball_err[~touching]) < 1e-4, (
        np.median(ball_err[touching]), np.median(ball_err[~touching]))


def test_reset_and_goal_observation_follow_ogbench(soccer):
    env, _ = soccer
    states = jax.jit(jax.vmap(env.reset, in_axes=(0, None)))(jax.random.split(jax.random.PRNGKey(0), 32), 1)
    obs, goal, target = (np.asarray(x) for x in (states.obs, states.goal, states.target))
    assert obs.shape == (32, 42) == goal.shape and env.action_size == 8 and env.num_tasks == 5
    agent_ij, ball_ij, goal_ij = maps.SOCCER_TASKS['arena'][0]
    np.testing.assert_array_less(np.abs(obs[:, :2] - maps.ij_to_xy(np.array(agent_ij))), 1.0 + 1e-6)
    np.testing.assert_array_less(np.abs(obs[:, 15:17] - maps.ij_to_xy(np.array(ball_ij))), 1.0 + 1e-6)
    np.testing.assert_array_less(np.abs(target - maps.ij_to_xy(np.array(goal_ij))), 1.0 + 1e-6)
    np.testing.assert_array_equal(goal[:, :2], target)  # the goal observation: ant and ball at the goal
    np.testing.assert_array_equal(goal[:, 15:17], target)
    qpos0 = env.mj_model.qpos0
    np.testing.assert_array_less(np.abs(obs[:, 17:22] - qpos0[17:22]), 0.1 + 1e-6)  # the reset noise moves the ball
    assert np.abs(obs[:, 17:22] - qpos0[17:22]).max() > 0.08
    np.testing.assert_allclose(obs[:, 22:].std(), 0.1, rtol=0.25)  # qvel = 0.1 N(0, 1), the ball's included
    assert np.abs(goal[:, 22:36]).mean() > 0.2  # the goal pose comes after 10 random actions


def test_unknown_soccer_map():
    with pytest.raises(ValueError, match='unknown antsoccer map'):
        AntSoccer('giant')

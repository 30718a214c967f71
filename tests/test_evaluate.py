"""Batched evaluation against OGBench's sequential protocol, and success on hand-made episodes."""

from __future__ import annotations

import functools

import chex
import gymnasium
import jax
import jax.numpy as jnp
import numpy as np
import ogbench.locomaze  # noqa: F401
import pytest

from hgr_mjx.envs.locomaze.point import PointMaze
from hgr_mjx.evaluation import evaluate, rollout
from hgr_mjx.envs.registry import make_env
from tests.policies import oracle_policy


def ogbench_success_rate(p_random, episodes, seed=0):
    env = gymnasium.make('pointmaze-medium-v0').unwrapped  # no TimeLimit wrapper: count steps here
    rng = np.random.default_rng(seed)
    np.random.seed(seed)
    rates = []
    for task in range(1, 6):
        wins = 0
        for _ in range(episodes):
            ob, info = env.reset(options=dict(task_id=task))
            for _ in range(1000):
                sub, _ = env.get_oracle_subgoal(env.get_xy(), env.cur_goal_xy)
                d = (sub - ob) / (np.linalg.norm(sub - ob) + 1e-6)
                a = rng.uniform(-1, 1, 2) if rng.random() < p_random else d
                ob, _, terminated, _, info = env.step(np.clip(a, -1, 1))
                if terminated:
                    break
            wins += info['success']
        rates.append(wins / episodes)
    return np.array(rates)


@functools.lru_cache(maxsize=None)
def _jit_eval(episodes):
    env = make_env('pointmaze-medium-v0')
    return jax.jit(lambda params, key: evaluate(env, oracle_policy, params, key, episodes, record_trajectories=True))


def test_oracle_mostly_succeeds():
    # The noiseless waypoint oracle sometimes sticks on a wall corner, in OGBench's env as here (~0.9).
    res = _jit_eval(40)({'p_random': jnp.float32(0.0)}, jax.random.PRNGKey(0))
    assert res.success.shape == (5, 40) and res.trajectories.shape == (5, 40, 1001, 2)
    assert res.targets.shape == (5, 40, 2)  # the goal points success is judged on
    reached = np.linalg.norm(res.trajectories[:, :, -1] - res.targets, axis=-1) <= 1.0
    np.testing.assert_array_equal(reached, res.success)
    assert float(res.overall_success) > 0.8
    assert np.all(np.asarray(res.length)[np.asarray(res.success)] < 1000)
    # frozen after success: the trajectory stops moving once the episode ended
    t = int(res.length[0, 0])
    np.testing.assert_array_equal(res.trajectories[0, 0, t], res.trajectories[0, 0, -1])


@pytest.mark.parametrize('p', [0.0, 0.85])  # 0.85: rates well inside (0, 1), so the comparison has teeth
def test_success_rate_matches_ogbench_sequential_loop(p):
    ours = np.asarray(_jit_eval(40)({'p_random': jnp.float32(p)}, jax.random.PRNGKey(1)).task_success)
    theirs = ogbench_success_rate(p, 12)
    se = np.sqrt(ours * (1 - ours) / 40 + theirs * (1 - theirs) / 12 + 1e-3)
    assert np.all(np.abs(ours - theirs) < 4 * se), (ours, theirs)
    if p > 0:
        assert 0.1 < ours.mean() < 0.9


def test_success_on_hand_made_episodes():
    """Constant +x actions from (0, 0) along row 1: success at the last step, mid-way, and never."""
    env = PointMaze('medium', max_episode_steps=10)
    goals = jnp.array([[3.0, 0.0], [1.0, 0.0], [0.0, 8.0]])
    states = jax.vmap(lambda g: env.state_at(jax.random.PRNGKey(0), jnp.zeros(2), jnp.zeros(2), g))(goals)
    push = lambda params, obs, goal, key, t: jnp.tile(jnp.array([[1.0, 0.0]]), (obs.shape[0], 1))
    final, (obs, qpos) = rollout(env, states, push, None, jax.random.PRNGKey(0), 12, record=True)
    np.testing.assert_array_equal(final.success, [True, True, False])
    np.testing.assert_array_equal(final.t, [10, 1, 10])  # frozen at the success / the time limit
    np.testing.assert_array_equal(final.done, [True, True, True])
    np.testing.assert_allclose(obs[-1, 0, 0], 2.0, atol=1e-4)  # reached 1.0 from the goal exactly at step 10
    np.testing.assert_allclose(qpos[:, :, :2], obs[:, :, :2], atol=1e-6)  # the point's qpos is its xy
    # The rollout's own jit of the batched step (evaluation.batched_step) gives the plain vmap's numbers.
    plain, _ = jax.lax.scan(lambda s, _: (jax.vmap(env.step)(s, push(None, s.obs, None, None, 0.0)), None),
                            states, None, length=12)
    chex.assert_trees_all_equal(final, plain)

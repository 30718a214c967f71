"""The AntSoccer collectors: OGBench's row format, which expert acts when, the stuck rule, stitch's coin.

The walking expert is the packaged ant expert. The dribbling expert is a stand-in that keeps
every motor at zero (so the ant stands by the ball and the stuck rule must fire), and the action
noise is off, so each row's action shows which expert chose it.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hgr_mjx.data import collectors, recipes
from hgr_mjx.data.collectors import soccer
from hgr_mjx.envs.locomaze import maps
from hgr_mjx.experts import ant
from hgr_mjx.envs.registry import make_env


def stand_still(obs42, goal_xy):
    del goal_xy
    return jnp.zeros(obs42.shape[:-1] + (8,))


@pytest.fixture(scope='module')
def navigate():
    recipe = dataclasses.replace(recipes.get('antsoccer-arena-navigate'), episode_length=300, noise=0.0)
    env = make_env(recipe.env_name, terminate_at_goal=False)
    walk = ant.load_policy()
    rows = collectors.collect(env, recipe, jax.random.PRNGKey(0), 3, chunk_steps=300, policy=(walk, stand_still))
    return env, recipe, walk, rows


def test_navigate_rows_follow_the_stored_format(navigate):
    env, recipe, _, rows = navigate
    n = 3 * recipe.episode_length
    assert rows['observations'].shape == (n, 42) and rows['actions'].shape == (n, 8)
    assert rows['qpos'].shape == (n, 22) and rows['qvel'].shape == (n, 20)
    np.testing.assert_array_equal(rows['observations'], np.concatenate([rows['qpos'], rows['qvel']], -1))
    np.testing.assert_array_equal(rows['terminals'].reshape(3, -1)[:, -1], True)
    assert rows['terminals'].sum() == 3


def test_navigate_walks_to_the_ball_then_dribbles_then_unsticks(navigate):
    env, recipe, walk, rows = navigate
    obs, mode, actions = rows['observations'], rows['mode'], rows['actions']
    dist = np.linalg.norm(obs[:, :2] - obs[:, 15:17], axis=-1)
    free = mode != soccer.UNSTICK
    np.testing.assert_array_equal(mode[free] == soccer.DRIBBLE, dist[free] <= soccer.WALK_TO_BALL_BEYOND)
    np.testing.assert_array_equal(actions[mode == soccer.DRIBBLE], 0.0)
    to_ball = obs[:, 15:17] - obs[:, :2]
    d = to_ball / (np.linalg.norm(to_ball, axis=-1, keepdims=True) + 1e-6)
    w = mode == soccer.WALK
    want = np.asarray(walk(jnp.asarray(soccer.ant_observation(obs[w])), jnp.asarray(d[w])))
    np.testing.assert_allclose(actions[w], want, atol=2e-5)  # the ant expert, told the way to the ball
    assert (mode == soccer.WALK).any() and (mode == soccer.DRIBBLE).any()
    # The stand-in dribbler stands still: 150 rows after the ant stops, the stuck rule sends it off.
    stuck = rows['stuck'].reshape(3, -1)
    ep_mode = mode.reshape(3, -1)
    xy = obs[:, :2].reshape(3, -1, 2)
    for e in range(3):
        events = np.flatnonzero(stuck[e])
        assert len(events) >= 1, 'the stuck rule never fired'
        t = events[0]
        assert t > soccer.STUCK_AFTER
        spread = np.linalg.norm(xy[e, t - soccer.STUCK_WINDOW:t] - xy[e, t + 1], axis=-1).max()
        assert spread <= soccer.STUCK_RADIUS
        earlier = [np.linalg.norm(xy[e, s - soccer.STUCK_WINDOW:s] - xy[e, s + 1], axis=-1).max()
                   for s in range(soccer.STUCK_AFTER + 1, t)]
        assert all(g > soccer.STUCK_RADIUS for g in earlier)  # it fires at the first stuck row
        assert ep_mode[e, t + 1] == soccer.UNSTICK
    stats = soccer.soccer_stats(rows, 3, recipe.episode_length)
    assert stats['stuck_events_per_episode'] >= 1 and 0 < stats['dribble_fraction'] < 1


def test_stitch_coin_and_ball_start():
    recipe = dataclasses.replace(recipes.get('antsoccer-arena-stitch'), episode_length=4, noise=0.0)
    env = make_env(recipe.env_name, terminate_at_goal=False)
    rows = collectors.collect(env, recipe, jax.random.PRNGKey(1), 16, chunk_steps=4, policy=(stand_still, stand_still))
    mode = rows['mode'].reshape(16, 4)
    assert np.all(mode == mode[:, :1]) and set(np.unique(mode)) == {soccer.WALK, soccer.DRIBBLE}
    first = rows['observations'].reshape(16, 4, 42)[:, 0]
    agent_ij = maps.xy_to_ij(first[:, :2])
    ball_ij = maps.xy_to_ij(first[:, 15:17])
    dribble = mode[:, 0] == soccer.DRIBBLE
    np.testing.assert_array_equal(agent_ij[dribble], ball_ij[dribble])  # dribble episodes: the ball in the ant's cell
    assert not rows['stuck'].any()

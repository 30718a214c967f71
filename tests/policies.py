"""Hand-made policies the tests share (act_fn signature of `hgr_mjx.evaluation`)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from hgr_mjx.envs.locomaze import maps

MEDIUM = maps.maze_tables('medium')


def oracle_policy(params, obs, goal, key, temperature):
    """BFS-waypoint direction on the medium maze; with probability params['p_random'] a uniform
    random action instead."""
    del temperature
    sub = maps.oracle_subgoal_xy(MEDIUM, obs, goal)
    d = (sub - obs) / (jnp.linalg.norm(sub - obs, axis=-1, keepdims=True) + 1e-6)
    k1, k2 = jax.random.split(key)
    rand = jax.random.uniform(k1, obs.shape, minval=-1, maxval=1)
    return jnp.where(jax.random.uniform(k2, obs.shape[:1] + (1,)) < params['p_random'], rand, d)

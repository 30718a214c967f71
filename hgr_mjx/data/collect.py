"""Batched dataset collectors following OGBench's `generate_locomaze.py` recipe (play: `data/play.py`).

All episodes of a file run side by side (`vmap`), each stepped by one `lax.scan`; the scan is
cut into chunks only so the host can show progress. Per step, exactly as OGBench:
  * navigate / stitch: d = (oracle subgoal - xy) / (||.|| + 1e-6), the subgoal being the centre
    of the next BFS cell toward the current (noisy) goal; explore: a unit Gaussian direction
    redrawn every `explore_period` steps;
  * the point's action is d itself, the ant's is its expert's action for (ob, d)
    (`experts.ant`); then a <- clip(a + N(0, sigma), -1, 1);
  * the env steps with `terminate_at_goal=False`; navigate draws a new vertex-cell goal (with
    U(+-1) noise) at every success;
  * the row stores ob_t (before the step), a_t, terminal = (t == L - 1), and the physics state
    before the step as qpos/qvel.
Episodes start in a uniform free cell; navigate goals are uniform vertex cells, stitch goals
uniform over the cells at BFS distance exactly 4 (the start cell if none), explore has none.
Nothing in OGBench is seeded, so only the statistics can match OGBench's files.
"""

from __future__ import annotations

import functools
from typing import Callable

import chex
import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from hgr_mjx.envs.locomaze import maps
from hgr_mjx.envs.core import random_unit_direction
from hgr_mjx.envs.locomaze.maze import MazeEnv
from hgr_mjx.data.recipes import DatasetRecipe

Policy = Callable[[jax.Array, jax.Array], jax.Array]  # (observation, unit direction) -> action


def follow_direction(obs: jax.Array, direction: jax.Array) -> jax.Array:
    """The point's collection policy: the action is the direction itself."""
    del obs
    return direction


@struct.dataclass
class CollectorState:
    """Per-episode carry of the collection scan."""

    data: object  # mjx.Data
    obs: jax.Array
    goal_xy: jax.Array
    direction: jax.Array
    key: jax.Array
    goals_reached: jax.Array


def _start_cells(tables: maps.MazeTables, recipe: DatasetRecipe, key: jax.Array):
    """Initial cell and goal cell of one episode, by OGBench's rules for the dataset type."""
    k_init, k_goal = jax.random.split(key)
    free = jnp.asarray(tables.free_cells)
    init_k = jax.random.randint(k_init, (), 0, free.shape[0])
    init_ij = free[init_k]
    if recipe.dataset_type == 'stitch':
        count = jnp.asarray(tables.stitch_counts)[init_k]
        pick = jax.random.randint(k_goal, (), 0, jnp.maximum(count, 1))
        goal_k = jnp.asarray(tables.stitch_goals)[init_k, pick]
        goal_ij = jnp.where(count > 0, free[jnp.maximum(goal_k, 0)], init_ij)
    else:  # navigate draws a vertex goal; explore draws one too (OGBench does), then ignores it
        vertex = jnp.asarray(tables.vertex_cells)
        goal_ij = vertex[jax.random.randint(k_goal, (), 0, vertex.shape[0])]
    return init_ij, goal_ij


@functools.lru_cache(maxsize=None)
def make_collector(env: MazeEnv, recipe: DatasetRecipe, policy: Policy = follow_direction
                   ) -> tuple[Callable, Callable]:
    """Return (init_fn, chunk_fn) for batched collection (cached: one compile per env, recipe, policy).

    init_fn(keys (B, 2)) -> CollectorState batch.
    chunk_fn(state, t0, num_steps) -> (state, rows) runs steps t0 .. t0 + num_steps - 1 and
    returns rows with leading axes (num_steps, B).
    """
    tables = env.tables
    vertex = jnp.asarray(tables.vertex_cells)
    length = recipe.episode_length

    def init_one(key):
        k_cells, k_reset, k_run = jax.random.split(key, 3)
        init_ij, goal_ij = _start_cells(tables, recipe, k_cells)
        st = env.reset_to_cells(k_reset, init_ij, goal_ij)
        return CollectorState(data=st.data, obs=st.obs, goal_xy=st.target, direction=jnp.zeros(2),
                              key=k_run, goals_reached=jnp.zeros((), jnp.int32))

    def step_one(c: CollectorState, t):
        key, k_dir, k_noise, k_goal, k_goal_noise, k_tele = jax.random.split(c.key, 6)
        xy = env.xy(c.data)
        if recipe.dataset_type == 'explore':
            direction = jnp.where(t % recipe.explore_period == 0, random_unit_direction(k_dir), c.direction)
        else:
            sub = maps.oracle_subgoal_xy(tables, xy, c.goal_xy)
            direction = (sub - xy) / (jnp.linalg.norm(sub - xy) + 1e-6)
        clean = policy(c.obs, direction)
        action = jnp.clip(clean + recipe.noise * jax.random.normal(k_noise, (env.action_size,)), -1.0, 1.0)
        data = env.physics_step(c.data, action)
        next_obs = env.observe(data)
        success = env.is_success(env.xy(data), c.goal_xy)
        data = env.teleport(k_tele, data)
        goal_xy = c.goal_xy
        if recipe.dataset_type == 'navigate':
            new_goal = env.noisy_cell_xy(k_goal_noise, vertex[jax.random.randint(k_goal, (), 0, vertex.shape[0])])
            goal_xy = jnp.where(success, new_goal, goal_xy)
        row = dict(observations=c.obs, actions=action, terminals=t == length - 1,
                   qpos=c.data.qpos, qvel=c.data.qvel, success=success, direction=direction, goal=c.goal_xy)
        new = CollectorState(data=data, obs=next_obs, goal_xy=goal_xy, direction=direction, key=key,
                             goals_reached=c.goals_reached + (success & (t < length)).astype(jnp.int32))
        return new, row

    return batched(init_one, step_one)


def batched(init_one: Callable, step_one: Callable) -> tuple[Callable, Callable]:
    """(init_fn, chunk_fn) of a collector from its per-episode functions: init_one(key) -> carry,
    step_one(carry, t) -> (carry, row). chunk_fn(state, t0, num_steps) scans the vmapped step."""
    init_fn = jax.jit(jax.vmap(init_one))

    def chunk(state, t0, num_steps):
        def body(s, t):
            return jax.vmap(step_one, in_axes=(0, None))(s, t)

        return jax.lax.scan(body, state, t0 + jnp.arange(num_steps))

    return init_fn, jax.jit(chunk, static_argnums=2, donate_argnums=0)


def collect(env, recipe: DatasetRecipe, key: jax.Array, num_episodes: int,
            chunk_steps: int = 100, progress: Callable[[int], None] | None = None,
            policy: Policy = follow_direction) -> dict[str, np.ndarray]:
    """Collect `num_episodes` episodes of `recipe.episode_length` rows (stored format + stats).

    Returns the stored-format arrays (episode-major rows), plus per row the collector's extras (mazes:
    the oracle 'direction' before noise and the 'goal' it aimed at; play: 'plan_end' and
    'plan_success'; soccer: 'mode', 'stuck' and 'goal'), and 'goals_reached' per episode.
    `policy`: the mazes' (observation, direction) -> action; soccer: the pair (walk, dribble) of
    `data/soccer.py`.
    `progress(n)` is called after each chunk with the number of env steps done in it.
    """
    chex.assert_shape(key, (2,))
    if recipe.collector == 'play':  # the cube's scripted oracle (data/play.py); `policy` does not apply
        from hgr_mjx.data import play

        init_fn, chunk_fn = play.make_collector(env, recipe)
    elif recipe.collector == 'soccer':  # data/soccer.py; `policy` is the pair (walk, dribble)
        from hgr_mjx.data import soccer

        init_fn, chunk_fn = soccer.make_collector(env, recipe, *policy)
    else:
        init_fn, chunk_fn = make_collector(env, recipe, policy)
    keys = jax.random.split(key, num_episodes)
    state = init_fn(keys)
    length = recipe.episode_length
    # Equal chunks, so one compiled chunk serves the whole run; rows past L are dropped.
    num_chunks = -(-length // chunk_steps)
    n = -(-length // num_chunks)
    pieces: dict[str, list[np.ndarray]] = {}
    for c in range(num_chunks):
        state, rows = chunk_fn(state, jnp.int32(c * n), n)
        for k, v in rows.items():
            if k != 'success':
                pieces.setdefault(k, []).append(np.asarray(v))
        if progress is not None:
            progress(min(n, length - c * n) * num_episodes)
    out = {}
    for k, chunks in pieces.items():
        arr = np.concatenate(chunks, axis=0)[:length]  # (L, B, ...)
        arr = np.swapaxes(arr, 0, 1)  # (B, L, ...)
        out[k] = arr.reshape((num_episodes * length,) + arr.shape[2:])
    for k in ('observations', 'actions'):
        if not np.all(np.isfinite(out[k])):
            raise FloatingPointError(f'collection produced non-finite {k}')
    out['goals_reached'] = np.asarray(state.goals_reached)
    return out

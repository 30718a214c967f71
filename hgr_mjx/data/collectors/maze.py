"""The mazes' collector, following OGBench's `generate_locomaze.py` recipe (point, ant and humanoid).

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

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from hgr_mjx.envs.locomaze import maps
from hgr_mjx.envs.core import random_unit_direction
from hgr_mjx.envs.locomaze.maze import MazeEnv
from hgr_mjx.data.collectors.rollout import batched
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


def policy(recipe: DatasetRecipe, expert_dir: str | None = None, ball_expert_dir: str | None = None) -> Policy:
    """The collection policy: the point's direction, else the recipe's walking expert (the ant's or
    the humanoid's, from `expert_dir` or its package). FileNotFoundError, naming the command that
    trains it, for an expert that is not there."""
    del ball_expert_dir
    if not recipe.experts:
        return follow_direction
    (name,) = recipe.experts
    return load_expert(name, expert_dir)


def load_expert(name: str, path: str | None = None):
    """Expert `name`'s policy ('ant', 'antball', 'humanoid': `hgr_mjx/experts/<name>/`), from `path`
    or its package."""
    module = expert_package(name)
    return module.load_policy(path or module.PACKAGE_DIR)


def expert_package(name: str):
    """The package of expert `name` (`hgr_mjx/experts/<name>/`: its loader and its shipped files)."""
    import importlib

    return importlib.import_module(f'hgr_mjx.experts.{name}')


def stats(recipe: DatasetRecipe, rows: dict[str, np.ndarray], n_train: int) -> dict:
    """How the training episodes went, beyond the mean goal count: for navigate, the goals reached in
    each half of an episode (a steady rate means equal halves); for a walking expert, the fraction of
    rows whose torso is upright (its z axis points up; a flipped ant cannot walk on)."""
    out = {}
    length = recipe.episode_length
    if recipe.dataset_type == 'navigate':
        goal = rows['goal'][: n_train * length].reshape(n_train, length, -1)
        new_goal = np.any(goal[:, 1:] != goal[:, :-1], axis=-1)  # row t + 1 aims at a new goal: t succeeded
        half = (length - 1) // 2
        out['goals_reached_per_episode_half'] = [round(float(new_goal[:, :half].sum(1).mean()), 3),
                                                 round(float(new_goal[:, half:].sum(1).mean()), 3)]
    if recipe.needs_expert:
        q = rows['qpos'][: n_train * length, 3:7]  # the torso quaternion (w, x, y, z)
        up_z = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)
        out['upright_fraction'] = round(float(np.mean(up_z > 0.0)), 4)
    return out

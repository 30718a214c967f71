"""What a learned representation knows about a maze: its rank correlation with maze distance.

Each free cell of the maze stands as a state and as a goal through the `per_cell` dataset states
nearest its centre (maze observations start with the agent's x, y). An agent's
`scores(params, obs, goals, cfg)` (agents/__init__.py) then gives a (cells x cells) score
matrix: entry (i, j) is the mean score of the `per_cell` matched pairs (k-th state of cell i, k-th
state of cell j). The diagnostic is Spearman's rank correlation between that matrix and minus the
BFS distance between the cells, over all ordered pairs of free cells (the diagonal included):
1 when the scores order every goal by how far it is along the maze, 0 when they ignore it.
Everything here is jittable, so a run or a vmapped sweep computes it inside its own graph.
"""

from __future__ import annotations

from typing import Callable

import chex
import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from hgr_mjx.data.dataset import Dataset
from hgr_mjx.envs.locomaze import maps

PER_CELL = 4  # dataset states per cell: enough to average out the ant's joint angles at one point


@struct.dataclass
class Probe:
    """The maze's free cells as dataset states, and their distances.

    Attributes:
      states: (C, per_cell, obs_dim) the dataset states nearest each free cell's centre, in the
        order of the maze's `free_cells`.
      dist: (C, C) BFS distance in cells between free cells (float32).
      maze_type: which maze (static).
    """

    states: jax.Array
    dist: jax.Array
    maze_type: str = struct.field(pytree_node=False)


def maze_probe(env, ds: Dataset, per_cell: int = PER_CELL) -> Probe | None:
    """The probe of `env`'s maze from `ds` (None for an env without a maze). Jittable in `ds`."""
    tables = getattr(env, 'tables', None)
    if tables is None or not hasattr(env, 'maze_type'):
        return None
    flat = tables.flat(tables.free_cells)
    dist = tables.dist[np.ix_(flat, flat)]
    if (dist < 0).any():
        raise ValueError(f'maze {env.maze_type!r}: free cells that cannot reach each other; no distance to rank')
    centres = jnp.asarray(maps.ij_to_xy(tables.free_cells))
    xy = ds.observations[:, :2]
    far = jnp.where(ds.valids > 0, 0.0, jnp.inf)  # only valid rows stand for a cell

    def nearest(centre):
        d2 = jnp.sum((xy - centre) ** 2, -1) + far
        return jax.lax.top_k(-d2, per_cell)[1]

    idx = jax.lax.map(nearest, centres)  # (C, per_cell)
    return Probe(states=ds.observations[idx], dist=jnp.asarray(dist, jnp.float32), maze_type=env.maze_type)


def score_matrices(score_fn: Callable, params, probe: Probe) -> dict:
    """{name: (C, C) mean score of state cell i (rows) and goal cell j (columns)} from
    `score_fn(params, obs (N, d), goals (N, d)) -> {name: (N,)}`."""
    c, k, d = probe.states.shape
    goals = probe.states.reshape(c * k, d)

    def row(states_i):
        obs = jnp.broadcast_to(states_i[None], (c, k, d)).reshape(c * k, d)
        return {n: v.reshape(c, k).mean(-1) for n, v in score_fn(params, obs, goals).items()}

    return jax.lax.map(row, probe.states)


def _ranks(x: jax.Array) -> jax.Array:
    """0-based ranks of a flat array, ties given their average rank."""
    s = jnp.sort(x)
    return 0.5 * (jnp.searchsorted(s, x, side='left') + jnp.searchsorted(s, x, side='right') - 1)


def rank_correlation(x: jax.Array, y: jax.Array) -> jax.Array:
    """Spearman's rank correlation of two arrays of the same shape (0 where either is constant)."""
    chex.assert_equal_shape([x, y])
    rx, ry = _ranks(x.ravel().astype(jnp.float32)), _ranks(y.ravel().astype(jnp.float32))
    rx, ry = rx - rx.mean(), ry - ry.mean()
    den = jnp.sqrt(jnp.sum(rx ** 2) * jnp.sum(ry ** 2))
    return jnp.where(den > 0, jnp.sum(rx * ry) / jnp.where(den > 0, den, 1.0), 0.0)


def diagnose(module, cfg, params, probe: Probe | None) -> dict:
    """{'diagnostic/rank_corr_<score>': Spearman(score, -distance)} for each score of `module`
    (`module.scores`); {} for a module without scores or an env without a maze."""
    fn = getattr(module, 'scores', None)
    if fn is None or probe is None:
        return {}
    mats = score_matrices(lambda p, o, g: fn(p, o, g, cfg), params, probe)
    return {f'diagnostic/rank_corr_{n}': rank_correlation(m, -probe.dist) for n, m in mats.items()}


def picture_goals(maze_type: str, count: int = 3) -> np.ndarray:
    """Indices into the free cells of the goal cells a picture shows: the first `count` evaluation
    tasks' goals."""
    tables = maps.maze_tables(maze_type)
    free = {tuple(c): i for i, c in enumerate(tables.free_cells.tolist())}
    return np.array([free[tuple(t[1])] for t in tables.tasks.tolist()[:count]])

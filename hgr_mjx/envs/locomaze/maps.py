"""OGBench maze maps, cell <-> xy conversions, BFS tables and the oracle subgoal.

Everything is precomputed once in NumPy (`MazeTables`) and then used from jnp as pure gathers.
Cell (i, j) is (row, column); row 0 is the top row of the map as printed. World coordinates
follow OGBench: x = 4 j - 4, y = 4 i - 4, so cell (1, 1) sits at the origin.
"""

from __future__ import annotations

import dataclasses
import functools
from collections import deque

import jax.numpy as jnp
import numpy as np

MAZE_UNIT = 4.0
OFFSET = 4.0  # OGBench's _offset_x == _offset_y
MAZE_HEIGHT = 0.5
CELL_NOISE = 1.0  # U(-1, 1) * maze_unit / 4 on x and on y

_MAPS: dict[str, tuple[str, ...]] = {
    'arena': (
        '11111111',
        '10000001',
        '10000001',
        '10000001',
        '10000001',
        '10000001',
        '10000001',
        '11111111',
    ),
    'medium': (
        '11111111',
        '10011001',
        '10010001',
        '11000111',
        '10010001',
        '10100101',
        '10001001',
        '11111111',
    ),
    'large': (
        '111111111111',
        '100001000001',
        '101101010101',
        '100000010001',
        '101111011101',
        '100101000001',
        '110101010111',
        '100100010001',
        '111111111111',
    ),
    'giant': (
        '1111111111111111',
        '1010000001100001',
        '1010110101001101',
        '1000100100010001',
        '1011101111110101',
        '1000100010000101',
        '1110101001010111',
        '1000100100010001',
        '1010101111110101',
        '1011100010001101',
        '1000001000100001',
        '1111111111111111',
    ),
    'teleport': (
        '111111111111',
        '100000101001',
        '110100010011',
        '110111000001',
        '100001010101',
        '101101010101',
        '101101010101',
        '100001000101',
        '111111111111',
    ),
}

# (init cell, goal cell) of OGBench's five evaluation tasks per maze (MazeEnv.set_tasks).
_TASKS: dict[str, tuple[tuple[tuple[int, int], tuple[int, int]], ...]] = {
    'arena': (((1, 1), (6, 6)),),
    'medium': (((1, 1), (6, 6)), ((6, 1), (1, 6)), ((5, 3), (4, 2)), ((6, 5), (6, 1)), ((2, 6), (1, 1))),
    'large': (((1, 1), (7, 10)), ((5, 4), (7, 1)), ((7, 4), (1, 10)), ((3, 8), (5, 4)), ((1, 1), (5, 4))),
    'giant': (((1, 1), (10, 14)), ((1, 14), (10, 1)), ((8, 14), (1, 1)), ((8, 3), (5, 12)), ((5, 9), (3, 8))),
    'teleport': (((1, 10), (7, 1)), ((1, 1), (7, 10)), ((5, 6), (7, 10)), ((7, 1), (7, 10)), ((5, 6), (7, 1))),
}

# (agent cell, ball cell, goal cell) of AntSoccer's five evaluation tasks per map (BallEnv.set_tasks).
SOCCER_TASKS: dict[str, tuple[tuple[tuple[int, int], tuple[int, int], tuple[int, int]], ...]] = {
    'arena': (((1, 6), (2, 3), (5, 2)), ((2, 2), (5, 5), (2, 2)), ((6, 1), (2, 3), (6, 6)), ((6, 6), (1, 1), (6, 1)),
              ((4, 6), (6, 2), (1, 6))),
    'medium': (((1, 1), (3, 4), (6, 6)), ((6, 1), (6, 5), (1, 1)), ((5, 3), (4, 2), (6, 5)), ((6, 5), (1, 1), (5, 3)),
               ((1, 6), (6, 1), (1, 6))),
}

# Teleport maze: in-cells, out-cells, radius (the trigger distance is 1.5 x radius).
TELEPORT_IN = ((4, 6), (5, 1))
TELEPORT_OUT = ((1, 7), (6, 1), (6, 10))
TELEPORT_RADIUS = 1.0

MAZE_TYPES = tuple(_MAPS)
_NEIGHBOURS = ((-1, 0), (0, -1), (1, 0), (0, 1))  # OGBench's scan order


def maze_map(maze_type: str) -> np.ndarray:
    """The 0/1 wall map (1 = wall) of a maze, as an int array of shape (rows, cols)."""
    if maze_type not in _MAPS:
        raise ValueError(f'Unknown maze type {maze_type!r}; valid: {", ".join(MAZE_TYPES)}')
    return np.array([[int(c) for c in row] for row in _MAPS[maze_type]], dtype=np.int32)


def ij_to_xy(ij):
    """Cell centre in world coordinates; works on NumPy and jnp arrays (last axis = (i, j))."""
    ij = jnp.asarray(ij) if isinstance(ij, jnp.ndarray) else np.asarray(ij)
    xp = jnp if isinstance(ij, jnp.ndarray) else np
    return xp.stack([ij[..., 1] * MAZE_UNIT - OFFSET, ij[..., 0] * MAZE_UNIT - OFFSET], axis=-1).astype(xp.float32)


def xy_to_ij(xy):
    """Cell that contains a world point, with OGBench's truncation toward zero (int(...))."""
    xp = jnp if isinstance(xy, jnp.ndarray) else np
    i = xp.trunc((xy[..., 1] + OFFSET + 0.5 * MAZE_UNIT) / MAZE_UNIT)
    j = xp.trunc((xy[..., 0] + OFFSET + 0.5 * MAZE_UNIT) / MAZE_UNIT)
    return xp.stack([i, j], axis=-1).astype(xp.int32)


def bfs_distances(walls: np.ndarray, source: tuple[int, int]) -> np.ndarray:
    """4-neighbour BFS distance (in cells) from `source` to every cell; -1 for walls/unreachable."""
    dist = -np.ones(walls.shape, dtype=np.int32)
    if walls[source] != 0:
        return dist
    dist[source] = 0
    queue = deque([source])
    while queue:
        i, j = queue.popleft()
        for di, dj in _NEIGHBOURS:
            ni, nj = i + di, j + dj
            if 0 <= ni < walls.shape[0] and 0 <= nj < walls.shape[1] and walls[ni, nj] == 0 and dist[ni, nj] == -1:
                dist[ni, nj] = dist[i, j] + 1
                queue.append((ni, nj))
    return dist


def _is_corridor(walls: np.ndarray, i: int, j: int) -> bool:
    vertical = walls[i - 1, j] == 0 and walls[i + 1, j] == 0 and walls[i, j - 1] == 1 and walls[i, j + 1] == 1
    horizontal = walls[i, j - 1] == 0 and walls[i, j + 1] == 0 and walls[i - 1, j] == 1 and walls[i + 1, j] == 1
    return bool(vertical or horizontal)


@dataclasses.dataclass(frozen=True)
class MazeTables:
    """Precomputed NumPy tables for one maze. Cells are indexed flat: c = i * cols + j.

    Attributes:
      walls: (rows, cols) 0/1 map.
      free_cells: (F, 2) free cells in row-major order (OGBench's `all_cells`).
      vertex_cells: (V, 2) free cells that are not straight corridors (OGBench's `vertex_cells`).
      dist: (C, C) BFS distance from goal cell (first index) to cell (second index); -1 = none.
      next_cell: (C, C) oracle subgoal cell (flat index) for (goal cell, current cell), OGBench's rule:
        start from the current cell, scan neighbours in order (-1,0), (0,-1), (+1,0), (0,+1) and
        replace the candidate only on a strictly smaller BFS distance (unreachable counts as -1,
        exactly like OGBench's comparison of raw BFS values).
      stitch_goals: (F, F) for each free cell, the free cells at BFS distance exactly 4, padded
        with -1; `stitch_counts` (F,) how many there are.
      tasks: (T, 2, 2) the evaluation tasks' (init cell, goal cell).
    """

    maze_type: str
    walls: np.ndarray
    free_cells: np.ndarray
    vertex_cells: np.ndarray
    dist: np.ndarray
    next_cell: np.ndarray
    stitch_goals: np.ndarray
    stitch_counts: np.ndarray
    tasks: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return self.walls.shape

    @property
    def wall_cells(self) -> np.ndarray:
        return np.argwhere(self.walls == 1).astype(np.int32)

    def flat(self, ij) -> np.ndarray:
        ij = np.asarray(ij)
        return ij[..., 0] * self.walls.shape[1] + ij[..., 1]


@functools.lru_cache(maxsize=None)
def maze_tables(maze_type: str) -> MazeTables:
    """Build (once per process) every table the envs and collectors need for `maze_type`."""
    walls = maze_map(maze_type)
    rows, cols = walls.shape
    free = [(i, j) for i in range(rows) for j in range(cols) if walls[i, j] == 0]
    vertex = [(i, j) for (i, j) in free if not _is_corridor(walls, i, j)]
    n = rows * cols
    dist = -np.ones((n, n), dtype=np.int32)
    next_cell = np.tile(np.arange(n, dtype=np.int32), (n, 1))
    for gi in range(rows):
        for gj in range(cols):
            g = gi * cols + gj
            d = bfs_distances(walls, (gi, gj))
            dist[g] = d.reshape(-1)
            if walls[gi, gj] != 0:
                continue
            for si, sj in free:
                best = (si, sj)
                for di, dj in _NEIGHBOURS:
                    ni, nj = si + di, sj + dj
                    if 0 <= ni < rows and 0 <= nj < cols and walls[ni, nj] == 0 and d[ni, nj] < d[best]:
                        best = (ni, nj)
                next_cell[g, si * cols + sj] = best[0] * cols + best[1]
    stitch = -np.ones((len(free), len(free)), dtype=np.int32)
    counts = np.zeros(len(free), dtype=np.int32)
    for k, (i, j) in enumerate(free):
        d = bfs_distances(walls, (i, j))
        at4 = [m for m, (a, b) in enumerate(free) if d[a, b] == 4]
        counts[k] = len(at4)
        stitch[k, : len(at4)] = at4
    tasks = np.array(_TASKS[maze_type], dtype=np.int32)
    return MazeTables(
        maze_type=maze_type,
        walls=walls,
        free_cells=np.array(free, dtype=np.int32),
        vertex_cells=np.array(vertex, dtype=np.int32),
        dist=dist,
        next_cell=next_cell,
        stitch_goals=stitch,
        stitch_counts=counts,
        tasks=tasks,
    )


def oracle_subgoal_xy(tables: MazeTables, xy: jnp.ndarray, goal_xy: jnp.ndarray) -> jnp.ndarray:
    """OGBench's `get_oracle_subgoal` as a jnp gather: the centre of the next cell toward the goal.

    Inside the goal cell this is the goal cell's centre (never the noisy goal point).
    """
    rows, cols = tables.shape
    cur = xy_to_ij(xy)
    goal = xy_to_ij(goal_xy)
    cur_flat = jnp.clip(cur[..., 0], 0, rows - 1) * cols + jnp.clip(cur[..., 1], 0, cols - 1)
    goal_flat = jnp.clip(goal[..., 0], 0, rows - 1) * cols + jnp.clip(goal[..., 1], 0, cols - 1)
    nxt = jnp.asarray(tables.next_cell)[goal_flat, cur_flat]
    return ij_to_xy(jnp.stack([nxt // cols, nxt % cols], axis=-1))

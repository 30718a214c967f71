"""Maze maps, conversions, BFS tables and the oracle subgoal against OGBench's facts and code."""

from __future__ import annotations

import gymnasium
import jax.numpy as jnp
import numpy as np
import ogbench.locomaze  # noqa: F401
import pytest

from hgr_mjx.envs.locomaze import maps as mazes

COUNTS = {  # wall boxes, free cells, vertex cells (ogbench.md section 1.2)
    'medium': (38, 26, 21), 'large': (62, 46, 22), 'giant': (106, 86, 46), 'teleport': (63, 45, 24),
    'arena': (28, 36, 36),
}
TASK_BFS = {'medium': [10, 10, 6, 10, 8], 'large': [15, 19, 12, 14, 15], 'giant': [30, 26, 30, 26, 17],
            'teleport': [19, 15, 10, 21, 15]}
MEDIUM_VERTICES = '1,1 1,2 1,5 1,6 2,1 2,2 2,4 2,5 2,6 3,2 3,4 4,1 4,2 4,4 4,6 5,3 5,4 6,1 6,3 6,5 6,6'


@pytest.mark.parametrize('maze', list(COUNTS))
def test_cell_counts(maze):
    t = mazes.maze_tables(maze)
    assert (len(t.wall_cells), len(t.free_cells), len(t.vertex_cells)) == COUNTS[maze]


def test_medium_vertex_list():
    t = mazes.maze_tables('medium')
    expected = [tuple(int(v) for v in c.split(',')) for c in MEDIUM_VERTICES.split()]
    assert [tuple(c) for c in t.vertex_cells.tolist()] == expected


@pytest.mark.parametrize('maze', list(TASK_BFS))
def test_task_bfs_distances(maze):
    t = mazes.maze_tables(maze)
    got = [int(t.dist[t.flat(goal), t.flat(init)]) for init, goal in t.tasks]
    assert got == TASK_BFS[maze]


@pytest.mark.parametrize('maze', ['medium', 'giant', 'teleport'])
def test_maps_equal_ogbench(maze):
    ref = gymnasium.make(f'pointmaze-{maze}-v0').unwrapped
    np.testing.assert_array_equal(mazes.maze_map(maze), ref.maze_map)


def test_unknown_maze_lists_valid_names():
    with pytest.raises(ValueError, match='medium'):
        mazes.maze_map('tiny')


def test_cell_xy_round_trip_and_truncation():
    ij = np.array([[1, 1], [6, 6], [3, 2]])
    xy = mazes.ij_to_xy(ij)
    np.testing.assert_array_equal(xy, [[0, 0], [20, 20], [4, 8]])
    np.testing.assert_array_equal(mazes.xy_to_ij(xy + 1.9), ij)
    np.testing.assert_array_equal(mazes.xy_to_ij(jnp.asarray(xy - 1.9)), ij)
    # OGBench truncates toward zero: points left of the map still map to column 0.
    assert tuple(mazes.xy_to_ij(np.array([-7.5, -7.5]))) == (0, 0)


def test_stitch_goals_at_distance_four():
    t = mazes.maze_tables('large')
    for k, cell in enumerate(t.free_cells):
        goals = t.stitch_goals[k, : t.stitch_counts[k]]
        for g in goals:
            assert t.dist[t.flat(cell), t.flat(t.free_cells[g])] == 4


@pytest.mark.parametrize('maze', ['medium', 'giant'])
def test_oracle_subgoal_equals_ogbench(maze):
    ref = gymnasium.make(f'pointmaze-{maze}-v0').unwrapped
    t = mazes.maze_tables(maze)
    rng = np.random.default_rng(0)
    free = t.free_cells
    starts = mazes.ij_to_xy(free[rng.integers(len(free), size=200)]) + rng.uniform(-1.9, 1.9, (200, 2))
    goals = mazes.ij_to_xy(free[rng.integers(len(free), size=200)]) + rng.uniform(-1, 1, (200, 2))
    ours = np.asarray(mazes.oracle_subgoal_xy(t, jnp.asarray(starts), jnp.asarray(goals)))
    theirs = np.array([ref.get_oracle_subgoal(s, g)[0] for s, g in zip(starts, goals)])
    np.testing.assert_array_equal(ours, theirs)

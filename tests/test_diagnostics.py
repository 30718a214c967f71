"""The representation diagnostic: Spearman against SciPy, the maze probe, known answers, the picture."""

from __future__ import annotations

import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from hgr_mjx import diagnostics, plots
from hgr_mjx.data.dataset import compact
from hgr_mjx.envs.locomaze import maps


def test_rank_correlation_matches_scipy_with_ties():
    rng = np.random.default_rng(0)
    x = rng.integers(0, 6, size=(20, 20)).astype(np.float32)  # many ties, like cell distances
    y = x + rng.normal(scale=2.0, size=x.shape)
    want = stats.spearmanr(x.ravel(), y.ravel()).statistic
    np.testing.assert_allclose(diagnostics.rank_correlation(jnp.asarray(x), jnp.asarray(y)), want, rtol=1e-5)
    np.testing.assert_allclose(diagnostics.rank_correlation(jnp.asarray(x), -jnp.asarray(x)), -1.0, rtol=1e-6)
    assert float(diagnostics.rank_correlation(jnp.zeros(5), jnp.arange(5.0))) == 0.0  # constant: 0, not NaN


class _Maze:
    """What maze_probe reads of an env."""

    def __init__(self, maze_type: str):
        self.maze_type = maze_type
        self.tables = maps.maze_tables(maze_type)


def _cell_dataset(maze_type: str, copies: int = 5, far_invalid: bool = True):
    """Episodes of `copies` rows per free cell at growing distances from its centre (copy k at k *
    0.1 m), the obs padded to 4-D as an ant's would be; each episode's last row (invalid) lies
    exactly on the centre, so it would be picked were invalid rows not skipped."""
    free = maps.maze_tables(maze_type).free_cells
    centres = maps.ij_to_xy(free)
    rows, terms = [], []
    for c in centres:
        for k in range(1, copies + 1):
            rows.append(np.r_[c + [0.1 * k, 0.0], k, 0.0])
            terms.append(False)
        rows.append(np.r_[c, 99.0, 0.0])
        terms.append(True)
    obs = np.array(rows, np.float32)
    return compact(dict(observations=obs, actions=np.zeros((len(obs), 2), np.float32), terminals=np.array(terms)))


def test_probe_takes_the_nearest_valid_states_and_the_maze_distances():
    ds = _cell_dataset('medium')
    probe = jax.jit(lambda d: diagnostics.maze_probe(_Maze('medium'), d, per_cell=3))(ds)
    tables = maps.maze_tables('medium')
    c = len(tables.free_cells)
    assert probe.states.shape == (c, 3, 4) and probe.maze_type == 'medium'
    np.testing.assert_array_equal(np.sort(np.asarray(probe.states[:, :, 2]), -1), np.tile([1.0, 2.0, 3.0], (c, 1)))
    np.testing.assert_allclose(np.asarray(probe.states[:, :, :2]).mean(1) - [0.2, 0.0], maps.ij_to_xy(tables.free_cells), atol=1e-5)
    flat = tables.flat(tables.free_cells)
    np.testing.assert_array_equal(probe.dist, tables.dist[np.ix_(flat, flat)])
    assert float(probe.dist.max()) > 10 and np.all(np.diag(np.asarray(probe.dist)) == 0)
    assert diagnostics.maze_probe(types.SimpleNamespace(), ds) is None  # an env without a maze


def _scores_module(fn):
    return types.SimpleNamespace(scores=lambda params, obs, goals, cfg: fn(obs, goals))


def test_known_scores_give_known_correlations():
    """Minus the BFS distance ranks perfectly; minus the straight-line distance, which ignores the
    walls, ranks well but not perfectly; noise ranks at about 0; a module without scores gives {}."""
    tables = maps.maze_tables('medium')
    ds = _cell_dataset('medium')
    probe = diagnostics.maze_probe(_Maze('medium'), ds, per_cell=2)
    dist = jnp.asarray(tables.dist, jnp.float32)

    def flat_cell(xy):
        ij = maps.xy_to_ij(xy[..., :2])
        return ij[..., 0] * tables.walls.shape[1] + ij[..., 1]

    def bfs(obs, goals):
        return {'oracle': -dist[flat_cell(goals), flat_cell(obs)]}

    euclid = lambda obs, goals: {'euclid': -jnp.linalg.norm(obs[:, :2] - goals[:, :2], axis=-1)}  # noqa: E731
    noise = lambda obs, goals: {'noise': jax.random.normal(jax.random.PRNGKey(0), obs.shape[:1])}  # noqa: E731
    got = {**diagnostics.diagnose(_scores_module(bfs), None, None, probe),
           **diagnostics.diagnose(_scores_module(euclid), None, None, probe),
           **diagnostics.diagnose(_scores_module(noise), None, None, probe)}
    assert float(got['diagnostic/rank_corr_oracle']) == pytest.approx(1.0, abs=1e-6)
    assert 0.3 < float(got['diagnostic/rank_corr_euclid']) < 0.95
    assert abs(float(got['diagnostic/rank_corr_noise'])) < 0.1
    assert diagnostics.diagnose(types.SimpleNamespace(), None, None, probe) == {}
    assert diagnostics.diagnose(_scores_module(bfs), None, None, None) == {}


def test_score_matrices_average_matched_pairs():
    """Entry (i, j) is the mean over k of score(k-th state of cell i, k-th state of cell j)."""
    probe = diagnostics.Probe(states=jnp.arange(12.0).reshape(3, 2, 2), dist=jnp.zeros((3, 3)), maze_type='medium')
    mats = diagnostics.score_matrices(lambda p, o, g: {'s': o[:, 0] * 10 + g[:, 1]}, None, probe)
    s = np.asarray(probe.states)
    want = np.array([[np.mean([s[i, k, 0] * 10 + s[j, k, 1] for k in range(2)]) for j in range(3)] for i in range(3)])
    np.testing.assert_allclose(mats['s'], want)


def test_representation_picture(tmp_path):
    tables = maps.maze_tables('medium')
    c = len(tables.free_cells)
    goals = diagnostics.picture_goals('medium')
    np.testing.assert_array_equal(tables.free_cells[goals], tables.tasks[:3, 1])
    mats = {'code': np.random.default_rng(0).normal(size=(c, c)), 'value': -np.ones((c, c))}
    path = tmp_path / 'representation.png'
    plots.plot_representation(str(path), 'medium', mats, goals, {'code': 0.5, 'value': 0.1}, 'test')
    assert path.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'

"""Cross-trajectory positives: the joins' kNN graph, and positives on toy datasets with known answers."""

from __future__ import annotations

from collections import deque

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hgr_mjx.agents import contrastive
from hgr_mjx.data import joins, sampling
from hgr_mjx.data.dataset import compact


def _dataset(episodes: list[np.ndarray]):
    """Episodes of observations (each (L, d)); the last row of each is its terminal."""
    obs = np.concatenate(episodes).astype(np.float32)
    terms = np.concatenate([np.arange(len(e)) == len(e) - 1 for e in episodes])
    return compact(dict(observations=obs, actions=np.zeros((len(obs), 2), np.float32), terminals=terms))


def _cross():
    """Episode A walks along y = 0 (rows 0..49, A_t = (t, 0)); episode B walks up x = 25 (rows
    50..99, B_t = (25, t - 25)): they meet at A_25 = B_25 and nowhere else closer than one step."""
    t = np.arange(50.0)
    return _dataset([np.stack([t, 0 * t], -1), np.stack([25 + 0 * t, t - 25], -1)])


def test_the_crossing_is_the_only_join():
    ds = _cross()
    j = jax.jit(lambda d: joins.build(d, stride=1, neighbours=3, radius_scale=0.5))(ds)
    assert float(j.radius) == pytest.approx(0.5)  # the median step is 1
    np.testing.assert_array_equal(np.nonzero(np.asarray(j.count))[0], [25, 75])
    assert int(j.neighbours[25, 0]) == 75 and int(j.neighbours[75, 0]) == 25
    assert np.all(np.asarray(j.neighbours[25, 1:]) == -1)
    nxt = np.asarray(j.next_join)
    assert np.all(nxt[:26] == 25) and np.all(nxt[50:76] == 75)
    assert np.all(nxt[26:50] > np.asarray(ds.final_idx[26:50]))  # none ahead in A after the crossing


def test_cross_positives_are_the_known_states():
    """From A_20 with H = 10: a = 5 steps to the crossing, 1 to join, then b <= 4 along B: exactly
    B_25 .. B_29; from A_10 no join is within reach."""
    ds = _cross()
    j = joins.build(ds, stride=1, neighbours=3, radius_scale=0.5)
    pos, crossed = joins.cross_positives(jax.random.PRNGKey(0), ds, j, jnp.full(4000, 20), 10)
    assert bool(crossed.all())
    assert set(np.asarray(pos).tolist()) == {75, 76, 77, 78, 79}
    _, crossed = joins.cross_positives(jax.random.PRNGKey(1), ds, j, jnp.full(100, 10), 10)
    assert not bool(crossed.any())


def test_knn_matches_brute_force():
    """On continuous random states (no ties): each node's joins are its nearest nodes of other
    episodes below the radius, nearest first, capped at k."""
    rng = np.random.default_rng(0)
    eps = [np.cumsum(rng.normal(scale=0.3, size=(30, 3)), 0) + rng.normal(scale=0.5, size=3) for _ in range(6)]
    ds = _dataset(eps)
    j = joins.build(ds, stride=2, neighbours=3, radius_scale=2.0)
    x = np.asarray(ds.observations, np.float64)
    valid = np.asarray(ds.valid_idx)
    nodes = valid[::2]
    ep = np.asarray(ds.start_idx)
    step = np.median(np.linalg.norm(x[valid + 1] - x[valid], axis=-1))
    np.testing.assert_allclose(j.radius, 2.0 * step, rtol=1e-5)
    table = np.asarray(j.neighbours)
    for n in nodes:
        others = nodes[ep[nodes] != ep[n]]
        d = np.linalg.norm(x[others] - x[n], axis=-1)
        want = others[np.argsort(d)][:3][np.sort(d)[:3] < 2.0 * step]
        np.testing.assert_array_equal(table[n][table[n] >= 0], want)
    assert table[np.setdiff1d(np.arange(len(x)), nodes)].max() == -1  # only nodes have joins
    assert np.asarray(j.count).sum() > 0


def _graph_distances(ds, j, source: int, limit: int) -> dict[int, int]:
    """BFS over the joined graph (trajectory edges t -> t + 1 within an episode, join edges as
    built), each edge one transition, over paths with at most one join, up to `limit`: the
    shortest distance of every row within `limit`."""
    final = np.asarray(ds.final_idx)
    table = np.asarray(j.neighbours)
    dist, queue = {(source, 0): 0}, deque([(source, 0)])
    while queue:
        u, used = queue.popleft()
        d = dist[(u, used)]
        if d == limit:
            continue
        nxt = [(u + 1, used)] if u <= final[u] else []
        if used == 0:
            nxt += [(int(v), 1) for v in table[u] if v >= 0]
        for v in nxt:
            if v not in dist:
                dist[v] = d + 1
                queue.append(v)
    out: dict[int, int] = {}
    for (row, _), d in dist.items():
        out[row] = min(d, out.get(row, d))
    return out


def test_triples_lie_within_and_beyond_h_on_the_joined_graph():
    """Lattice random walks that revisit each other's states: every positive of a triple drawn with
    joins is within H transitions of its anchor along the joined graph (BFS over paths with at
    most one join), every same-trajectory negative beyond H, and cross positives do occur."""
    rng = np.random.default_rng(1)
    moves = np.array([[1, 0], [-1, 0], [0, 1], [0, -1]])
    eps = [np.cumsum(moves[rng.integers(0, 4, size=60)], 0) for _ in range(8)]
    ds = _dataset(eps)
    h = 6
    j = joins.build(ds, stride=1, neighbours=4, radius_scale=0.5)  # joins where lattice states coincide
    batch = jax.jit(lambda k: sampling.contrastive_triples(k, ds, 256, h, joins=j, p_cross=0.7))(jax.random.PRNGKey(2))
    crossed = np.asarray(batch['pos_cross'])
    assert crossed.mean() > 0.2 and float(batch['join_radius']) == pytest.approx(0.5)
    anchors, pos = np.asarray(batch['anchor_idx']), np.asarray(batch['pos_idx'])
    negs = np.asarray(batch['anchor_idx']) + np.asarray(batch['neg_tau'])
    for u, p, n, same in zip(anchors, pos, negs, np.asarray(batch['neg_same_traj'])):
        dist = _graph_distances(ds, j, int(u), h)
        assert int(p) in dist and 1 <= dist[int(p)] <= h
        if same:
            assert int(n) not in dist
    np.testing.assert_array_equal(np.asarray(batch['positives']), np.asarray(ds.observations)[pos])


def test_cross_trajectory_pretraining_runs_through_prepare():
    cfg = contrastive.Config(hidden_dims=(8,), batch_size=16, cross_trajectory=True, join_stride=1,
                             join_radius_scale=0.5, horizon=10)
    ds = _cross()
    data = jax.jit(lambda d: contrastive.prepare(d, cfg))(ds)
    assert isinstance(data, joins.JoinedData)
    state = contrastive.init(jax.random.PRNGKey(0), 2, cfg)
    batch = contrastive.sample_batch(jax.random.PRNGKey(1), data, state.hparams, cfg)
    _, metrics = contrastive.update(state, batch, cfg)
    assert {'rep/pos_cross', 'rep/join_radius', 'rep/cross_available'} <= set(metrics)
    assert contrastive.prepare(ds, contrastive.Config()) is ds
    with pytest.raises(ValueError, match='p_cross'):
        contrastive.Config(p_cross=1.5)

"""Trajectories joined where their states nearly coincide: cross-trajectory positives.

An hgr_mjx extension (docs/deviations.md). The paper's positives lie at most H steps ahead in the
anchor's own trajectory, and it names stitching across trajectories as its limit. Here the
dataset's trajectories are joined into one graph:
  * trajectory edges: row t -> t + 1 of an episode, one transition each;
  * join edges: from every `stride`-th valid row (a node) to each of its `neighbours` nearest nodes
    of *other* episodes closer than `radius`, over the first `dims` observation dims (0 = all);
    a join costs one transition.
`radius` = `radius_scale` x the median one-step displacement ||s_{t+1} - s_t|| of the dataset,
measured by `build`: two states closer than one typical step are one step apart.

Distances along the joined graph are over paths with at most one join. A cross positive of an
anchor u (row t of episode A) walks a >= 0 steps along A to a node with joins, joins to a node n
of episode B, and walks b >= 0 steps along B, with a + 1 + b <= H: it is within H of u. A path
with one join never comes back to A, so a state of A more than H steps after u is more than H
away: the paper's same-trajectory negatives stay negatives. (With any number of joins, a path
A -> B -> A could bring such a state within H; one join keeps both sides exact.)
"""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
from flax import struct

from hgr_mjx.data.dataset import Dataset

_NONE = jnp.iinfo(jnp.int32).max
_BLOCK_ELEMENTS = 1 << 24  # distance entries per kNN block (64 MB in float32)


@struct.dataclass
class Joins:
    """The join edges of a dataset (`build`).

    Attributes:
      neighbours: (N, k) joined rows of each node row, nearest first; -1 for none (and every
        row that is not a node).
      count: (N,) how many of a row's neighbours are joins.
      next_join: (N,) the first row at or after each row, in its episode, that has a join; a
        sentinel past the episode's last valid row where there is none.
      radius: the measured join radius.
    """

    neighbours: jax.Array
    count: jax.Array
    next_join: jax.Array
    radius: jax.Array


@struct.dataclass
class JoinedData:
    """A dataset with its joins: what a cross-trajectory pre-training samples from."""

    ds: Dataset
    joins: Joins


def _features(ds: Dataset, dims: int) -> jax.Array:
    x = ds.observations if dims == 0 else ds.observations[:, :dims]
    return x - x.mean(0)  # centred, so the matmul form of squared distances keeps its precision


def step_displacement(ds: Dataset, dims: int = 0) -> jax.Array:
    """The median ||s_{t+1} - s_t|| over the valid rows t (over the first `dims` dims; 0 = all)."""
    x = _features(ds, dims)
    i = ds.valid_idx
    return jnp.median(jnp.linalg.norm(x[i + 1] - x[i], axis=-1))


def build(ds: Dataset, stride: int = 4, neighbours: int = 4, radius_scale: float = 1.0, dims: int = 0) -> Joins:
    """The joins of `ds` (jittable; the kNN over nodes runs in blocks of query nodes)."""
    if stride < 1 or neighbours < 1 or radius_scale <= 0:
        raise ValueError(f'joins need stride >= 1, neighbours >= 1 and radius_scale > 0, got {stride}, '
                         f'{neighbours}, {radius_scale}')
    x = _features(ds, dims)
    radius = radius_scale * step_displacement(ds, dims)
    nodes = ds.valid_idx[::stride]  # (M,) rows
    m = nodes.shape[0]
    k = min(neighbours, m)
    xn, episode = x[nodes], ds.start_idx[nodes]
    sq = jnp.sum(xn ** 2, -1)
    block = max(1, min(m, _BLOCK_ELEMENTS // m))
    pad = -m % block
    q = jnp.concatenate([jnp.arange(m), jnp.zeros(pad, jnp.int32)]).reshape(-1, block)

    def nearest(qi):
        d2 = sq[qi, None] + sq[None, :] - 2.0 * xn[qi] @ xn.T
        d2 = jnp.where(episode[qi, None] == episode[None, :], jnp.inf, d2)  # joins cross episodes only
        neg, idx = jax.lax.top_k(-d2, k)
        return jnp.where(-neg < radius ** 2, nodes[idx], -1)

    nb = jax.lax.map(nearest, q).reshape(-1, k)[:m]  # (M, k) rows, joins first (nearest first)
    n = ds.observations.shape[0]
    table = jnp.full((n, k), -1, jnp.int32).at[nodes].set(nb.astype(jnp.int32))
    count = jnp.sum(table >= 0, -1).astype(jnp.int32)
    rows = jnp.arange(n, dtype=jnp.int32)
    next_join = jax.lax.cummin(jnp.where(count > 0, rows, _NONE), reverse=True)
    chex.assert_shape([table], (n, k))
    return Joins(neighbours=table, count=count, next_join=next_join, radius=radius)


def cross_positives(key: jax.Array, ds: Dataset, joins: Joins, anchors: jax.Array, horizon: int
                    ) -> tuple[jax.Array, jax.Array]:
    """(positive rows, crossed) for `anchors` (B,) rows: through the first join at or after a
    uniform offset in [0, H - 1] ahead (or, if none lies between it and the reach, the first join
    ahead), then a uniform walk along the joined episode, with a + 1 + b <= H and no walk past
    that episode's last valid row. `crossed` is False where no join lies within reach (the row
    returned is then the anchor's, to be replaced by the caller)."""
    k_look, k_nb, k_walk = jax.random.split(key, 3)
    b = anchors.shape[0]
    n = ds.observations.shape[0]
    reach = jnp.minimum(ds.final_idx[anchors], anchors + horizon - 1)  # the last row a join may be at
    look = jnp.minimum(anchors + jax.random.randint(k_look, (b,), 0, horizon), n - 1)
    j = joins.next_join[look]
    j = jnp.where(j <= reach, j, joins.next_join[anchors])  # none after the offset: the first one ahead
    crossed = j <= reach
    j = jnp.where(crossed, j, anchors)
    a = j - anchors
    pick = jax.random.randint(k_nb, (b,), 0, jnp.maximum(joins.count[j], 1))
    node = jnp.where(crossed, joins.neighbours[j, pick], anchors)
    budget = jnp.maximum(jnp.minimum(horizon - 1 - a, ds.final_idx[node] - node), 0)
    walk = jax.random.randint(k_walk, (b,), 0, budget + 1)
    return jnp.where(crossed, node + walk, anchors), crossed

"""Jittable goal samplers on a Dataset pytree (OGBench `impls/utils/datasets.py` semantics).

All sampling is index arithmetic and gathers on device:
  * rows i are uniform over valid rows; final(i) = the last valid row of i's episode;
  * traj goal, geometric: min(i + k, final), k ~ Geom(1 - gamma) on {1, 2, ...}
    (sampled as 1 + floor(log(1 - U) / log gamma), U ~ U[0, 1));
  * traj goal, uniform: round(u * min(i + 1, final) + (1 - u) * final), u ~ U[0, 1), computed as
    final - round(u * (final - min(i + 1, final))) on the offset from the trajectory end;
  * random goal: a uniform valid row; cur goal: i;
  * mixing: g = traj if U < p_traj / (1 - p_cur) else random; then g = i with prob. p_cur;
  * success = [g == i]; mask = 1 - success; reward = success - 1 with gc_negative.
gamma (`discount`) may be traced, so a vmapped sweep over it changes the goals and the TD target alike.
"""

from __future__ import annotations

import dataclasses

import chex
import jax
import jax.numpy as jnp

from hgr_mjx.data.dataset import Dataset
from hgr_mjx.data.joins import Joins, cross_positives


@dataclasses.dataclass(frozen=True)
class GoalMix:
    """Where goals come from: probabilities of the current state, the same trajectory, random."""

    p_cur: float
    p_traj: float
    p_rand: float
    geom: bool

    def __post_init__(self):
        total = self.p_cur + self.p_traj + self.p_rand
        if abs(total - 1.0) > 1e-6 or min(self.p_cur, self.p_traj, self.p_rand) < 0:
            raise ValueError(f'goal probabilities cur/traj/rand = {self.p_cur}/{self.p_traj}/{self.p_rand} '
                             f'must sum to 1 and be non-negative (they sum to {total})')

    @classmethod
    def from_config(cls, cfg, prefix: str) -> 'GoalMix':
        """The mix named by an agent Config's `{prefix}_p_curgoal/trajgoal/randomgoal` and `{prefix}_geom_sample`."""
        try:
            return cls(getattr(cfg, f'{prefix}_p_curgoal'), getattr(cfg, f'{prefix}_p_trajgoal'),
                       getattr(cfg, f'{prefix}_p_randomgoal'), getattr(cfg, f'{prefix}_geom_sample'))
        except ValueError as e:
            raise ValueError(f'{prefix}_p_curgoal/trajgoal/randomgoal: {e}') from e


def random_rows(key: jax.Array, ds: Dataset, n: int) -> jax.Array:
    """n uniform valid row indices."""
    return ds.valid_idx[jax.random.randint(key, (n,), 0, ds.valid_idx.shape[0])]


def geometric_offsets(key: jax.Array, n: int, discount: float | jax.Array) -> jax.Array:
    """k ~ Geom(1 - discount) on {1, 2, ...}, as numpy's `geometric(p=1 - discount)`."""
    u = jax.random.uniform(key, (n,))
    k = 1 + jnp.floor(jnp.log1p(-u) / jnp.log(discount))  # 1 - u in (0, 1]
    return jnp.minimum(k, 2**30).astype(jnp.int32)


def uniform_future(u: jax.Array, idx: jax.Array, final: jax.Array) -> jax.Array:
    """OGBench's uniform trajectory goal, round(u min(i + 1, f) + (1 - u) f), from u ~ U[0, 1).

    Computed on the offset from the trajectory end, f - round(u (f - min(i + 1, f))): in float32 on
    absolute row indices, rounding above ~2M rows would favour even rows.
    """
    span = (final - jnp.minimum(idx + 1, final)).astype(jnp.float32)
    return final - jnp.round(u * span).astype(jnp.int32)


def traj_goals(key: jax.Array, ds: Dataset, idx: jax.Array, geom: bool, discount) -> jax.Array:
    """A future row of the same trajectory (geometric or uniform, OGBench's formulas)."""
    final = ds.final_idx[idx]
    if geom:
        return jnp.minimum(idx + geometric_offsets(key, idx.shape[0], discount), final)
    return uniform_future(jax.random.uniform(key, idx.shape), idx, final)


def mixed_goals(key: jax.Array, ds: Dataset, idx: jax.Array, mix: GoalMix, discount) -> jax.Array:
    """Goal rows mixed from cur / traj / random as OGBench's `sample_goals`."""
    if mix.p_cur == 1.0:
        return idx
    k_traj, k_rand, k_pick, k_cur = jax.random.split(key, 4)
    traj = traj_goals(k_traj, ds, idx, mix.geom, discount)
    rand = random_rows(k_rand, ds, idx.shape[0])
    goals = jnp.where(jax.random.uniform(k_pick, idx.shape) < mix.p_traj / (1.0 - mix.p_cur), traj, rand)
    return jnp.where(jax.random.uniform(k_cur, idx.shape) < mix.p_cur, idx, goals)


def gc_batch(key: jax.Array, ds: Dataset, batch_size: int, value_mix: GoalMix, actor_mix: GoalMix,
             discount, gc_negative: bool = True) -> dict[str, jax.Array]:
    """OGBench GCDataset batch: observations, actions, next_observations, value/actor goals, rewards, masks."""
    k_idx, k_value, k_actor = jax.random.split(key, 3)
    idx = random_rows(k_idx, ds, batch_size)
    v_idx = mixed_goals(k_value, ds, idx, value_mix, discount)
    a_idx = mixed_goals(k_actor, ds, idx, actor_mix, discount)
    success = (idx == v_idx).astype(jnp.float32)
    return dict(
        observations=ds.observations[idx],
        actions=ds.actions[idx],
        next_observations=ds.observations[idx + 1],
        value_goals=ds.observations[v_idx],
        actor_goals=ds.observations[a_idx],
        rewards=success - (1.0 if gc_negative else 0.0),
        masks=1.0 - success,
        idx=idx,
        value_goal_idx=v_idx,
        actor_goal_idx=a_idx,
    )


def hierarchical_batch(key: jax.Array, ds: Dataset, batch_size: int, value_mix: GoalMix, actor_p_rand: float,
                       actor_geom: bool, subgoal_steps: int, discount, gc_negative: bool = True) -> dict[str, jax.Array]:
    """OGBench HGCDataset batch: adds low_actor_goals, high_actor_goals and high_actor_targets.

    low goal = min(i + k, final); high goal = random with prob. actor_p_rand, else a traj goal;
    high target = min(i + k, high goal) for traj goals and min(i + k, final) for random goals.
    (`actor_p_curgoal` is ignored, as in OGBench.)
    """
    k_idx, k_value, k_traj, k_rand, k_pick = jax.random.split(key, 5)
    idx = random_rows(k_idx, ds, batch_size)
    v_idx = mixed_goals(k_value, ds, idx, value_mix, discount)
    final = ds.final_idx[idx]
    low_idx = jnp.minimum(idx + subgoal_steps, final)
    traj = traj_goals(k_traj, ds, idx, actor_geom, discount)
    pick_rand = jax.random.uniform(k_pick, (batch_size,)) < actor_p_rand
    high_idx = jnp.where(pick_rand, random_rows(k_rand, ds, batch_size), traj)
    target_idx = jnp.where(pick_rand, low_idx, jnp.minimum(idx + subgoal_steps, traj))
    success = (idx == v_idx).astype(jnp.float32)
    obs = ds.observations
    return dict(
        observations=obs[idx],
        actions=ds.actions[idx],
        next_observations=obs[idx + 1],
        value_goals=obs[v_idx],
        rewards=success - (1.0 if gc_negative else 0.0),
        masks=1.0 - success,
        low_actor_goals=obs[low_idx],
        high_actor_goals=obs[high_idx],
        high_actor_targets=obs[target_idx],
        idx=idx,
        value_goal_idx=v_idx,
        low_goal_idx=low_idx,
        high_goal_idx=high_idx,
        high_target_idx=target_idx,
        high_goal_is_random=pick_rand,
    )


def contrastive_triples(key: jax.Array, ds: Dataset, batch_size: int, horizon: int,
                        no_negative: str = 'resample', max_tries: int = 8, joins: Joins | None = None,
                        p_cross: float = 0.5) -> dict[str, jax.Array]:
    """The paper's triples (u, v+, v-): v+ = s_{t+tau}, 1 <= tau <= H; v- = s_{t+tau}, tau > H.

    u is uniform over valid rows t, v+ and v- come from u's own trajectory (offsets uniform over
    their ranges, up to the last valid row). When no row of the trajectory lies more than H
    steps after t, `no_negative` decides:
      'resample' draws a new u (up to `max_tries` times; rows that still have none fall back to
        'other'), so every negative is a same-trajectory state beyond H;
      'other' keeps u and takes v- uniform from the whole dataset (another trajectory in general).
    `neg_same_traj` in the batch marks which negatives came from u's trajectory.
    Positives always exist, since u is a valid row (it has a successor).
    With `joins` (data/joins.py), a share `p_cross` of the anchors that have a join within reach
    take a cross-trajectory positive instead (`pos_cross` marks them); the negatives stay.
    """
    if no_negative not in ('resample', 'other'):
        raise ValueError(f"no_negative must be 'resample' or 'other', got {no_negative!r}")
    if horizon < 1:
        raise ValueError(f'horizon H must be >= 1, got {horizon}')
    k_anchor, k_other, k_pos, k_neg, k_cross, k_coin = jax.random.split(key, 6)
    tries = max_tries if no_negative == 'resample' else 1
    cand = random_rows(k_anchor, ds, tries * batch_size).reshape(tries, batch_size)
    has_neg = ds.final_idx[cand] - cand > horizon
    first = jnp.argmax(has_neg, axis=0)  # first try with a negative (0 if none)
    u_idx = jnp.take_along_axis(cand, first[None], axis=0)[0]
    room = ds.final_idx[u_idx] - u_idx  # >= 1
    pos_tau = 1 + jax.random.randint(k_pos, (batch_size,), 0, jnp.maximum(jnp.minimum(room, horizon), 1))
    neg_tau = horizon + 1 + jax.random.randint(k_neg, (batch_size,), 0, jnp.maximum(room - horizon, 1))
    same = room > horizon
    neg_idx = jnp.where(same, u_idx + neg_tau, random_rows(k_other, ds, batch_size))
    pos_idx = u_idx + pos_tau
    crossed = jnp.zeros(batch_size, bool)
    extra = {}
    if joins is not None:
        cross_idx, can = cross_positives(k_cross, ds, joins, u_idx, horizon)
        crossed = can & (jax.random.uniform(k_coin, (batch_size,)) < p_cross)
        pos_idx = jnp.where(crossed, cross_idx, pos_idx)
        extra = dict(cross_available=can, join_radius=joins.radius)
    chex.assert_shape([u_idx, neg_idx, pos_idx], (batch_size,))
    return dict(
        anchors=ds.observations[u_idx],
        positives=ds.observations[pos_idx],
        pos_idx=pos_idx,
        pos_cross=crossed,
        **extra,
        negatives=ds.observations[neg_idx],
        anchor_idx=u_idx,
        pos_tau=pos_tau,
        neg_tau=jnp.where(same, neg_tau, -1),
        neg_same_traj=same,
    )

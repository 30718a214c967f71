"""Jittable samplers: OGBench's goal mixing, geometric/uniform goals, HIQL targets, contrastive triples."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hgr_mjx.data import sampling
from hgr_mjx.data.dataset import compact


def synthetic(lengths, obs_dim=3):
    """Episodes of the given row counts; observation[t, 0] = t (the row index) for easy checks."""
    terminals = np.concatenate([np.eye(1, n, n - 1, dtype=bool)[0] for n in lengths])
    n = len(terminals)
    obs = np.zeros((n, obs_dim), np.float32)
    obs[:, 0] = np.arange(n)
    return compact(dict(observations=obs, actions=np.zeros((n, 2), np.float32), terminals=terminals))


@pytest.fixture(scope='module')
def many():
    return synthetic([50] * 200)


def _episode(ds, idx):
    return np.asarray(ds.start_idx)[idx]


def test_rows_are_valid_and_next_is_successor(many):
    b = jax.jit(sampling.gc_batch, static_argnums=(2, 3, 4))(
        jax.random.PRNGKey(0), many, 4096, sampling.GoalMix(0.2, 0.5, 0.3, True), sampling.GoalMix(0, 1, 0, False), 0.99)
    idx = np.asarray(b['idx'])
    assert np.all(np.asarray(many.valids)[idx] == 1)
    np.testing.assert_array_equal(b['next_observations'][:, 0], idx + 1)
    np.testing.assert_array_equal(b['rewards'], np.where(np.asarray(b['value_goal_idx']) == idx, 0.0, -1.0))
    np.testing.assert_array_equal(b['masks'], -np.asarray(b['rewards']))  # mask = 1 - success, reward = success - 1


def test_goal_mixing_frequencies(many):
    mix = sampling.GoalMix(0.2, 0.5, 0.3, True)
    key = jax.random.PRNGKey(1)
    idx = sampling.random_rows(key, many, 40000)
    g = np.asarray(sampling.mixed_goals(jax.random.PRNGKey(2), many, idx, mix, 0.99))
    idx = np.asarray(idx)
    same_ep = _episode(many, g) == _episode(many, idx)
    cur = g == idx
    future = same_ep & (g > idx)
    other = ~same_ep
    # random goals land in the same episode (or on i itself) with probability ~1/200
    assert abs(cur.mean() - 0.2) < 0.015
    assert abs(other.mean() - 0.3 * 199 / 200) < 0.015
    assert abs(future.mean() - (0.5 + 0.3 / 200)) < 0.02


def test_geometric_offsets_mean(many):
    k = np.asarray(sampling.geometric_offsets(jax.random.PRNGKey(0), 200000, 0.9))
    assert k.min() >= 1
    assert abs(k.mean() - 10.0) < 0.1  # E[Geom(1 - gamma)] = 1 / (1 - gamma)
    assert abs((k == 1).mean() - 0.1) < 0.005


def test_uniform_traj_goals_cover_the_future():
    ds = synthetic([101])
    idx = np.full(20000, 10, np.int32)
    g = np.asarray(sampling.traj_goals(jax.random.PRNGKey(0), ds, jax.numpy.asarray(idx), False, 0.99))
    final = 99  # last valid row
    assert g.min() == 11 and g.max() == final
    assert abs(g.mean() - (11 + final) / 2) < 0.5


def test_hierarchical_targets_and_clipping():
    ds = synthetic([30, 12, 60])
    b = sampling.hierarchical_batch(jax.random.PRNGKey(0), ds, 8192, sampling.GoalMix(0.2, 0.5, 0.3, True),
                                    0.3, False, 25, 0.99)
    idx = np.asarray(b['idx'])
    final = np.asarray(ds.final_idx)[idx]
    np.testing.assert_array_equal(b['low_goal_idx'], np.minimum(idx + 25, final))
    assert np.any(np.asarray(b['low_goal_idx']) == final) and np.any(np.asarray(b['low_goal_idx']) == idx + 25)
    high, tgt = np.asarray(b['high_goal_idx']), np.asarray(b['high_target_idx'])
    rand = np.asarray(b['high_goal_is_random'])
    assert abs(rand.mean() - 0.3) < 0.02
    traj = ~rand
    assert np.all((_episode(ds, high) == _episode(ds, idx))[traj] & (high[traj] > idx[traj]) | (idx[traj] == final[traj]))
    np.testing.assert_array_equal(tgt[traj], np.minimum(idx + 25, high)[traj])
    np.testing.assert_array_equal(tgt[rand], np.minimum(idx + 25, final)[rand])
    np.testing.assert_array_equal(b['high_actor_targets'][:, 0], tgt)


@pytest.mark.parametrize('horizon', [5, 25])
def test_contrastive_tau_ranges(horizon):
    ds = synthetic([400] * 20)
    b = sampling.contrastive_triples(jax.random.PRNGKey(0), ds, 8192, horizon)
    u = np.asarray(b['anchor_idx'])
    pos = np.asarray(b['positives'][:, 0]).astype(int)
    neg = np.asarray(b['negatives'][:, 0]).astype(int)
    final = np.asarray(ds.final_idx)[u]
    assert np.all(np.asarray(ds.valids)[u] == 1)
    assert np.all((pos - u >= 1) & (pos - u <= horizon) & (pos <= final + 1))
    assert np.all(np.asarray(b['neg_same_traj']))
    assert np.all((neg - u > horizon) & (neg <= final + 1) & (_episode(ds, neg) == _episode(ds, u)))
    # offsets are uniform over their ranges
    assert set(np.unique(pos - u)) == set(range(1, horizon + 1))


def test_contrastive_when_no_state_lies_beyond_h():
    ds = synthetic([10] * 30 + [200])  # short episodes have no state more than H = 25 ahead
    b = sampling.contrastive_triples(jax.random.PRNGKey(0), ds, 4096, 25, no_negative='resample')
    u = np.asarray(b['anchor_idx'])
    same = np.asarray(b['neg_same_traj'])
    # resampling (8 tries) moves anchors to rows that have a negative; the rest fall back to other rows
    p = (200 - 1 - 25) / (30 * 9 + 199)  # fraction of valid rows with a state more than H ahead
    assert abs(same.mean() - (1 - (1 - p) ** 8)) < 0.01
    assert np.all(np.asarray(ds.final_idx)[u[same]] - u[same] > 25)
    b2 = sampling.contrastive_triples(jax.random.PRNGKey(0), ds, 4096, 25, no_negative='other')
    u2, same2 = np.asarray(b2['anchor_idx']), np.asarray(b2['neg_same_traj'])
    np.testing.assert_array_equal(same2, np.asarray(ds.final_idx)[u2] - u2 > 25)
    assert (~same2).mean() > 0.2  # anchors are kept, negatives come from anywhere
    assert np.all(np.asarray(b2['neg_tau'])[~same2] == -1)


def test_goal_mix_must_sum_to_one():
    with pytest.raises(ValueError, match='sum to 1'):
        sampling.GoalMix(0.2, 0.5, 0.5, True)


def test_uniform_goals_have_no_parity_bias_at_large_row_indices():
    """Near row 5M (the explore datasets' size), uniform trajectory goals still cover every future row
    evenly: computed on offsets from the trajectory end, float32 rounding favours no row parity."""
    n = 200_000
    idx = jnp.full((n,), 5_000_001, jnp.int32) + jnp.arange(n, dtype=jnp.int32) % 7
    final = idx + 100
    g = np.asarray(sampling.uniform_future(jax.random.uniform(jax.random.PRNGKey(0), (n,)), idx, final))
    off = g - np.asarray(idx)
    assert off.min() == 1 and off.max() == 100
    assert abs((g % 2 == 0).mean() - 0.5) < 0.01
    inner = np.bincount(off, minlength=101)[2:100] / n  # uniform on [i + 1, final], half weight at both ends
    np.testing.assert_allclose(inner, 1 / 99, rtol=0.08)
    # what float32 on absolute indices gave: the rows' parity is biased
    u = np.asarray(jax.random.uniform(jax.random.PRNGKey(0), (n,)))
    absolute = np.round((np.asarray(idx) + 1).astype(np.float32) * u + np.asarray(final).astype(np.float32) * (1 - u))
    assert abs((absolute % 2 == 0).mean() - 0.5) > 0.1


def test_a_traced_discount_moves_the_sampled_goals():
    """gamma is traced: under vmap over two discounts the geometric goals follow each lane's gamma."""
    ds = synthetic([400] * 20)
    mix = sampling.GoalMix(0.0, 1.0, 0.0, True)
    idx = jax.numpy.zeros(20000, jax.numpy.int32)
    fn = jax.jit(jax.vmap(lambda gamma: sampling.mixed_goals(jax.random.PRNGKey(0), ds, idx, mix, gamma)))
    g = np.asarray(fn(jax.numpy.array([0.9, 0.99])))
    assert abs(g[0].mean() - 10) < 0.5 and abs(g[1].mean() - 100) < 3

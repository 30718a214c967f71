"""The Dataset pytree and OGBench's `.npz` format.

Stored format (what OGBench's generators write and `ogbench.load_dataset` reads):
  observations (N, obs_dim) f32, actions (N, act_dim) f32, terminals (N,) bool, and
  optionally qpos, qvel f32. One row per env step; an episode of L rows holds L - 1 transitions
  and ends with terminals = 1 on its last row, whose action has no stored successor.

Compact semantics (OGBench's `compact_dataset=True`, used by its agents and by hgr_mjx):
  valids = 1 - stored terminals; terminals = 1 on the last valid row and on the final row of
  every episode; next_observations[t] = observations[t + 1]. Only valid rows are ever sampled,
  and the trajectory end used for goals is the last valid row (`final_idx`).
"""

from __future__ import annotations

import os
import zipfile

import chex
import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from hgr_mjx.files import atomic_output

REQUIRED_KEYS = ('observations', 'actions', 'terminals')
OPTIONAL_KEYS = ('qpos', 'qvel')


class DatasetError(ValueError):
    """A dataset file is missing, corrupt, or does not fit what it is used for."""


@struct.dataclass
class Dataset:
    """A compact OGBench dataset, ready for jittable samplers (every sampler is a pure gather).

    Attributes:
      observations: (N, obs_dim) float32.
      actions: (N, act_dim) float32.
      valids: (N,) float32, 1 where row t has a successor t + 1 in its episode.
      terminals: (N,) float32, compact terminals (last valid row and final row of each episode).
      start_idx: (N,) int32, first row of the row's episode.
      final_idx: (N,) int32, last valid row of the row's episode (OGBench's `final_state_idxs`).
      valid_idx: (M,) int32, the rows with valids = 1 (for uniform sampling).
    """

    observations: jax.Array
    actions: jax.Array
    valids: jax.Array
    terminals: jax.Array
    start_idx: jax.Array
    final_idx: jax.Array
    valid_idx: jax.Array

    @property
    def size(self) -> int:
        return int(self.observations.shape[0])

    @property
    def obs_dim(self) -> int:
        return int(self.observations.shape[-1])

    @property
    def action_dim(self) -> int:
        return int(self.actions.shape[-1])


def validate_stored(arrays: dict[str, np.ndarray], source: str, obs_dim: int | None = None,
                    action_dim: int | None = None) -> None:
    """Check a stored-format dict; raise DatasetError naming `source` and the problem."""
    missing = [k for k in REQUIRED_KEYS if k not in arrays]
    if missing:
        raise DatasetError(f'{source}: missing keys {missing} (has {sorted(arrays)}); '
                           f'an OGBench dataset needs {list(REQUIRED_KEYS)}')
    obs, act, term = arrays['observations'], arrays['actions'], arrays['terminals']
    n = obs.shape[0]
    if obs.ndim != 2 or act.ndim != 2 or term.ndim != 1:
        raise DatasetError(f'{source}: expected observations (N, d), actions (N, a), terminals (N,); got '
                           f'{obs.shape}, {act.shape}, {term.shape}')
    for k in ('actions', 'terminals') + tuple(k for k in OPTIONAL_KEYS if k in arrays):
        if arrays[k].shape[0] != n:
            raise DatasetError(f'{source}: {k} has {arrays[k].shape[0]} rows but observations has {n}')
    if n < 2:
        raise DatasetError(f'{source}: {n} rows; a dataset needs at least one 2-row episode')
    if obs_dim is not None and obs.shape[1] != obs_dim:
        raise DatasetError(f'{source}: observations have dimension {obs.shape[1]}, the env expects {obs_dim}')
    if action_dim is not None and act.shape[1] != action_dim:
        raise DatasetError(f'{source}: actions have dimension {act.shape[1]}, the env expects {action_dim}')
    t = np.asarray(term).astype(bool)
    if not t[-1]:
        raise DatasetError(f'{source}: terminals pattern does not fit: the last row is not terminal '
                           f'(truncated file, or not an OGBench episode layout)')
    if np.any(t[1:] & t[:-1]) or t[0]:
        raise DatasetError(f'{source}: terminals pattern does not fit: an episode of a single row '
                           f'(two terminal rows in a row, or a terminal first row)')
    for k in ('observations', 'actions'):
        if not np.all(np.isfinite(arrays[k])):
            raise DatasetError(f'{source}: {k} contain NaN or inf')


def load_stored(path: str, obs_dim: int | None = None, action_dim: int | None = None) -> dict[str, np.ndarray]:
    """Read an OGBench `.npz` into a dict of NumPy arrays (stored format), validated."""
    if not os.path.exists(path):
        raise DatasetError(f'{path}: no such dataset file')
    try:
        with np.load(path) as f:
            arrays = {k: f[k][...] for k in f.files if k in REQUIRED_KEYS + OPTIONAL_KEYS}
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as e:
        raise DatasetError(f'{path}: not a readable .npz file (truncated or corrupt?): {e}') from e
    validate_stored(arrays, path, obs_dim, action_dim)
    return arrays


def save_stored(path: str, arrays: dict[str, np.ndarray], compress: bool = True) -> None:
    """Write the stored format with OGBench's dtypes, atomically (no partial file on failure).

    compress=True writes a compressed .npz as OGBench does; False a plain one (np.load reads
    both), which saves minutes on the ant's GB-sized explore sets at little cost in size.
    """
    validate_stored(arrays, path)
    out = {}
    for k, v in arrays.items():
        out[k] = np.asarray(v, dtype=bool if k == 'terminals' else np.float32)
    with atomic_output(path, suffix='.tmp.npz') as tmp:  # np.savez adds .npz to other names
        (np.savez_compressed if compress else np.savez)(tmp, **out)


def compact(arrays: dict[str, np.ndarray]) -> Dataset:
    """Stored format -> compact Dataset with start/final indices precomputed (on device)."""
    stored_terms = np.asarray(arrays['terminals']).astype(np.float32)
    n = stored_terms.shape[0]
    valids = 1.0 - stored_terms
    terminals = np.minimum(stored_terms + np.concatenate([stored_terms[1:], [1.0]]), 1.0).astype(np.float32)
    ends = np.nonzero(stored_terms)[0]  # final row of each episode
    starts = np.concatenate([[0], ends[:-1] + 1])
    lengths = ends - starts + 1
    start_idx = np.repeat(starts, lengths).astype(np.int32)
    final_idx = np.repeat(ends - 1, lengths).astype(np.int32)  # last valid row
    chex.assert_shape([start_idx, final_idx], (n,))
    return Dataset(
        observations=jnp.asarray(arrays['observations'], jnp.float32),
        actions=jnp.asarray(arrays['actions'], jnp.float32),
        valids=jnp.asarray(valids),
        terminals=jnp.asarray(terminals),
        start_idx=jnp.asarray(start_idx),
        final_idx=jnp.asarray(final_idx),
        valid_idx=jnp.asarray(np.nonzero(valids)[0].astype(np.int32)),
    )


def from_npz(path: str, obs_dim: int | None = None, action_dim: int | None = None) -> Dataset:
    """Load an OGBench (or hgr_mjx) `.npz` as a compact Dataset, checking dims against the env."""
    return compact(load_stored(path, obs_dim, action_dim))


def stand_in(num_episodes: int, episode_length: int, obs_dim: int, action_dim: int) -> Dataset:
    """Zeros with a recipe's shapes (episodes of `episode_length` rows, the last one terminal):
    a program compiled for it is the program for the recipe's real data, so runs can be compiled
    ahead of the data (`experiments/paper_runs.py --compile-only`)."""
    n = num_episodes * episode_length
    terminals = np.zeros(n, bool)
    terminals[episode_length - 1::episode_length] = True
    return compact(dict(observations=np.zeros((n, obs_dim), np.float32), actions=np.zeros((n, action_dim), np.float32),
                        terminals=terminals))


def to_stored(dataset: Dataset) -> dict[str, np.ndarray]:
    """Compact Dataset -> stored format (stored terminals = 1 - valids)."""
    return {
        'observations': np.asarray(dataset.observations, np.float32),
        'actions': np.asarray(dataset.actions, np.float32),
        'terminals': np.asarray(dataset.valids) == 0,
    }


def to_npz(path: str, dataset: Dataset) -> None:
    """Write a compact Dataset in OGBench's stored format (atomically)."""
    save_stored(path, to_stored(dataset))

"""The batching every collector shares: per-episode init and step functions, vmapped over episodes and
scanned over steps in equal chunks (so one compiled chunk serves a whole file and the host can show
progress between chunks)."""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np


def batched(init_one: Callable, step_one: Callable) -> tuple[Callable, Callable]:
    """(init_fn, chunk_fn) of a collector from its per-episode functions: init_one(key) -> carry,
    step_one(carry, t) -> (carry, row). chunk_fn(state, t0, num_steps) scans the vmapped step."""
    init_fn = jax.jit(jax.vmap(init_one))

    def chunk(state, t0, num_steps):
        def body(s, t):
            return jax.vmap(step_one, in_axes=(0, None))(s, t)

        return jax.lax.scan(body, state, t0 + jnp.arange(num_steps))

    return init_fn, jax.jit(chunk, static_argnums=2, donate_argnums=0)


def run(init_fn: Callable, chunk_fn: Callable, keys: jax.Array, length: int, chunk_steps: int = 100,
        progress: Callable[[int], None] | None = None) -> dict[str, np.ndarray]:
    """Every episode of `keys` (B, 2) for `length` steps: the rows (all but 'success') episode-major,
    (B * length, ...), and 'goals_reached' per episode. FloatingPointError for non-finite
    observations or actions. `progress(n)` is called after each chunk with its env steps."""
    num_episodes = keys.shape[0]
    state = init_fn(keys)
    # Equal chunks, so one compiled chunk serves the whole run; rows past L are dropped.
    num_chunks = -(-length // chunk_steps)
    n = -(-length // num_chunks)
    pieces: dict[str, list[np.ndarray]] = {}
    for c in range(num_chunks):
        state, rows = chunk_fn(state, jnp.int32(c * n), n)
        for k, v in rows.items():
            if k != 'success':
                pieces.setdefault(k, []).append(np.asarray(v))
        if progress is not None:
            progress(min(n, length - c * n) * num_episodes)
    out = {}
    for k, chunks in pieces.items():
        arr = np.concatenate(chunks, axis=0)[:length]  # (L, B, ...)
        arr = np.swapaxes(arr, 0, 1)  # (B, L, ...)
        out[k] = arr.reshape((num_episodes * length,) + arr.shape[2:])
    for k in ('observations', 'actions'):
        if not np.all(np.isfinite(out[k])):
            raise FloatingPointError(f'collection produced non-finite {k}')
    out['goals_reached'] = np.asarray(state.goals_reached)
    return out

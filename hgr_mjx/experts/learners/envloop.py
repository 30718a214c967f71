"""What the experts' learners (`ppo`, `sac`) share: batched Brax-style envs stepped with auto-reset, and the
env metrics they log.

An env ends an episode when it terminates (`done`), at `episode_length` steps, or where it ends one as a
time-out itself (Brax's `info['truncation']`); it then restarts from `fresh`, a batch of reset states drawn
once per iteration by the caller (the humanoid's reset, a rejection sampler over 16 poses, is too costly
to run for every env at every step).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


class Step(NamedTuple):
    reached: object  # the batched State each env reached (its obs is the next observation, before any reset)
    after: object  # the same, with the envs that ended replaced by their fresh reset state
    episode_t: jax.Array  # (n,) steps since each env's last reset, after the reset
    terminated: jax.Array  # (n,) bool: the env ended the episode (no bootstrap)
    truncated: jax.Array  # (n,) bool: a time-out (episode_length or the env's own), not a termination


def start(key: jax.Array, env, num_envs: int, episode_length: int, stagger: bool):
    """(batched reset states, (n,) int32 episode steps): with `stagger`, each env starts as if a random
    number of steps in [0, episode_length) into its episode, so that time-outs spread over iterations."""
    # jitted: eagerly, the humanoid's reset (16 candidate poses, each with a collision pass) runs op by op; a
    # GPU sitting that ran it so for 8192 envs spent about 2.5 min before its compile
    env_state = jax.jit(jax.vmap(env.reset))(jax.random.split(key, num_envs))
    episode_t = jnp.zeros(num_envs, jnp.int32)
    if stagger:
        episode_t = jax.random.randint(jax.random.fold_in(key, 1), (num_envs,), 0, episode_length)
    return env_state, episode_t


def step(env, state, episode_t: jax.Array, action: jax.Array, fresh, episode_length: int) -> Step:
    """One batched env step with auto-reset (see the module docstring)."""
    nxt = jax.vmap(env.step)(state, action)
    t = episode_t + 1
    terminated = nxt.done > 0
    env_truncated = nxt.info['truncation'] > 0 if 'truncation' in nxt.info else False
    truncated = ((t >= episode_length) | env_truncated) & ~terminated
    ended = terminated | truncated
    after = jax.tree_util.tree_map(
        lambda f, n: jnp.where(jnp.reshape(ended, ended.shape + (1,) * (n.ndim - 1)), f, n), fresh, nxt)
    return Step(nxt, after, jnp.where(ended, 0, t), terminated, truncated)


WEIGHT = '_weight'  # an env metric `x_weight` makes `env/x` the mean of x over the steps it weights


def env_metrics(metrics: dict) -> dict:
    """The env's per-step metrics averaged over a rollout as `env/<name>`; a metric `x` with a companion
    `x_weight` is averaged with those weights (a mean over some steps only: 0 where they have no weight)."""
    out = {}
    for k, v in metrics.items():
        if k.endswith(WEIGHT):
            continue
        w = metrics.get(k + WEIGHT)
        out[f'env/{k}'] = v.mean() if w is None else jnp.sum(v * w) / jnp.maximum(jnp.sum(w), 1e-9)
    return out

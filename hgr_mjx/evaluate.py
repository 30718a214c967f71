"""Batched evaluation: every (task, episode) pair as one vmapped, fixed-length rollout in one jit.

OGBench's protocol: reset with `task_id` k = 1..T (init and goal noise), deterministic actions
(temperature 0) clipped to [-1, 1], the goal observation as the goal, success judged after each
step, and the episode ends at the first success (the env freezes a finished episode, so the scan
has a fixed length with done masks). Per task, success is the mean over its episodes; the overall
success is the mean over tasks.
"""

from __future__ import annotations

from typing import Callable

import chex
import jax
import jax.numpy as jnp
from flax import struct

from hgr_mjx.envs.core import Env
from hgr_mjx.sharding import constrain_episodes


@struct.dataclass
class EvalResult:
    """success (T, E) bool, length (T, E) int, targets (T, E, k) what success was judged on (the goal
    point of a maze); trajectories (T, E, L + 1, obs) if recorded, else None; frames (T, L + 1, nq)
    the physics qpos of each task's first episode if recorded (pictures of episodes), else None."""

    success: jax.Array
    length: jax.Array
    targets: jax.Array
    trajectories: jax.Array | None = None
    frames: jax.Array | None = None

    @property
    def task_success(self) -> jax.Array:
        return self.success.mean(axis=-1)

    @property
    def overall_success(self) -> jax.Array:
        return self.task_success.mean(axis=-1)


def rollout(env: Env, state, act_fn: Callable, params, key: jax.Array, steps: int, record: bool = False,
            temperature: float = 0.0, frames_every: int = 1):
    """Step a batch of episodes `steps` times with act_fn; returns (final state, record or None), the
    record being (obs (steps, B, d), qpos (steps, B // frames_every, nq) of every frames_every-th episode)."""
    n = state.obs.shape[0]
    keys = jax.random.split(key, steps)

    def body(s, k):
        a = act_fn(params, s.obs, s.goal, k, temperature)
        chex.assert_shape(a, (n, env.action_size))
        s = jax.vmap(env.step)(s, jnp.clip(a, -1.0, 1.0))
        return s, ((s.obs, s.data.qpos[::frames_every]) if record else None)

    return jax.lax.scan(body, state, keys)


def evaluate(env: Env, act_fn: Callable, params, key: jax.Array, episodes_per_task: int,
             record_trajectories: bool = False, temperature: float = 0.0) -> EvalResult:
    """Roll out `episodes_per_task` episodes of each task at once; jittable (env, act_fn, sizes static).

    act_fn(params, obs (B, d), goal (B, d), key, temperature) -> actions (B, a).
    """
    num_tasks = env.num_tasks
    n = num_tasks * episodes_per_task
    task_ids = jnp.repeat(jnp.arange(1, num_tasks + 1), episodes_per_task)
    k_reset, k_act = jax.random.split(key)
    state = jax.vmap(env.reset)(jax.random.split(k_reset, n), task_ids)
    state = constrain_episodes(state)  # split over the mesh's episode axis when there is one
    final, rec = rollout(env, state, act_fn, params, k_act, env.max_episode_steps, record_trajectories, temperature,
                         frames_every=episodes_per_task)
    shape = (num_tasks, episodes_per_task)
    traj = frames = None
    if record_trajectories:
        obs, qpos = rec
        traj = jnp.concatenate([state.obs[None], obs], axis=0)  # (L + 1, n, d)
        traj = jnp.swapaxes(traj, 0, 1).reshape(shape + traj.shape[:1] + traj.shape[2:])
        frames = jnp.swapaxes(jnp.concatenate([state.data.qpos[None, ::episodes_per_task], qpos], axis=0), 0, 1)
    return EvalResult(success=final.success.reshape(shape), length=final.t.reshape(shape),
                      targets=state.target.reshape(shape + state.target.shape[1:]), trajectories=traj, frames=frames)

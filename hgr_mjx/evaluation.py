"""Batched evaluation: every (task, episode) pair as one vmapped, fixed-length rollout in one jit.

OGBench's protocol: reset with `task_id` k = 1..T (init and goal noise), deterministic actions
(temperature 0) clipped to [-1, 1], the goal observation as the goal, success judged after each
step, and the episode ends at the first success (the env freezes a finished episode, so the scan
has a fixed length with done masks). Per task, success is the mean over its episodes; the overall
success is the mean over tasks.
"""

from __future__ import annotations

import functools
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


@functools.lru_cache(maxsize=None)
def batched_step(env: Env) -> Callable:
    """jax.vmap(env.step) under a jit of its own, made once per env. Every program that evaluates the env
    (each point, each run, each test) then shares one trace of the batched MJX step per batch size,
    where it was traced and batched again inside each program (about 8 s of each pointmaze program's
    trace on one CPU core). XLA inlines a nested jit: the numbers are the plain `jax.vmap(env.step)`'s
    (tests/test_evaluate.py)."""
    return jax.jit(jax.vmap(env.step))


def rollout(env: Env, state, act_fn: Callable, params, key: jax.Array, steps: int, record: bool = False,
            temperature: float = 0.0, frames_every: int = 1, record_obs: bool = True):
    """Step a batch of episodes `steps` times with act_fn; returns (final state, record or None), the
    record being (obs (steps, B, d) or None without record_obs, qpos (steps, B // frames_every, nq) of
    every frames_every-th episode)."""
    n = state.obs.shape[0]
    keys = jax.random.split(key, steps)

    def body(s, k):
        a = act_fn(params, s.obs, s.goal, k, temperature)
        chex.assert_shape(a, (n, env.action_size))
        s = batched_step(env)(s, jnp.clip(a, -1.0, 1.0))
        return s, ((s.obs if record_obs else None, s.data.qpos[::frames_every]) if record else None)

    return jax.lax.scan(body, state, keys)


def episode_keys(key: jax.Array, task_ids: jax.Array, episodes_per_task: int, first_episode: int = 0) -> jax.Array:
    """Reset keys (T * E,) of episodes first_episode .. first_episode + E - 1 of each task id: episode e of
    task t gets fold_in(fold_in(key, t), e), whatever else is evaluated beside it. So a subset of the
    tasks, or more episodes, repeats the episodes an evaluation with fewer had."""
    def task_keys(t):
        k = jax.random.fold_in(key, t)
        return jax.vmap(lambda e: jax.random.fold_in(k, e))(first_episode + jnp.arange(episodes_per_task))

    return jax.vmap(task_keys)(task_ids).reshape(-1, *key.shape)


def check_task_ids(task_ids: tuple[int, ...] | None, num_tasks: int) -> tuple[int, ...]:
    """The task ids an evaluation runs: all of 1..num_tasks for None; else `task_ids`, checked."""
    if task_ids is None:
        return tuple(range(1, num_tasks + 1))
    bad = [t for t in task_ids if not 1 <= t <= num_tasks]
    if bad or not task_ids or len(set(task_ids)) != len(task_ids):
        raise ValueError(f'task ids must be distinct, in 1..{num_tasks}; got {list(task_ids)}')
    return tuple(task_ids)


def evaluate(env: Env, act_fn: Callable, params, key: jax.Array, episodes_per_task: int,
             record_trajectories: bool = False, temperature: float = 0.0, task_ids: tuple[int, ...] | None = None,
             first_episode: int | jax.Array = 0, record_frames: bool | None = None) -> EvalResult:
    """Roll out `episodes_per_task` episodes of each task at once; jittable (env, act_fn, sizes, task
    ids and the record flags static). Rows of the result follow `task_ids` (default: all tasks, in
    order); the episodes are first_episode .. first_episode + E - 1 of each task (`episode_keys`).
    record_trajectories keeps every episode's observations and each task's first episode's qpos;
    record_frames (default: as record_trajectories) keeps that qpos alone.

    act_fn(params, obs (B, d), goal (B, d), key, temperature) -> actions (B, a).
    """
    tasks = jnp.asarray(check_task_ids(task_ids, env.num_tasks))
    k_reset, k_act = jax.random.split(key)
    ids = jnp.repeat(tasks, episodes_per_task)
    state = jax.vmap(env.reset)(episode_keys(k_reset, tasks, episodes_per_task, first_episode), ids)
    state = constrain_episodes(state)  # split over the mesh's episode axis when there is one
    record_frames = record_trajectories if record_frames is None else record_frames
    final, rec = rollout(env, state, act_fn, params, k_act, env.max_episode_steps,
                         record_trajectories or record_frames, temperature, frames_every=episodes_per_task,
                         record_obs=record_trajectories)
    shape = (tasks.shape[0], episodes_per_task)
    traj = frames = None
    if record_trajectories:
        traj = jnp.concatenate([state.obs[None], rec[0]], axis=0)  # (L + 1, n, d)
        traj = jnp.swapaxes(traj, 0, 1).reshape(shape + traj.shape[:1] + traj.shape[2:])
    if record_trajectories or record_frames:
        frames = jnp.swapaxes(jnp.concatenate([state.data.qpos[None, ::episodes_per_task], rec[1]], axis=0), 0, 1)
    return EvalResult(success=final.success.reshape(shape), length=final.t.reshape(shape),
                      targets=state.target.reshape(shape + state.target.shape[1:]), trajectories=traj, frames=frames)

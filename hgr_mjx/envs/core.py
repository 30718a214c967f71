"""The Env protocol and the EnvState pytree that every environment family shares."""

from __future__ import annotations

from typing import Protocol

import chex
import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from mujoco import mjx


def random_unit_direction(key: jax.Array) -> jax.Array:
    """A uniformly random unit vector in the plane (normalised N(0, I)): the collectors' explore
    directions and the ant expert's commanded directions."""
    d = jax.random.normal(key, (2,))
    return d / (jnp.linalg.norm(d) + 1e-6)


@struct.dataclass
class EnvState:
    """One episode's state; every field is a device array (batched under vmap).

    Attributes:
      data: the MJX physics state.
      obs: the observation returned to the agent (for the teleport maze it predates a relocation,
        exactly as OGBench returns it).
      goal: the full goal observation (OGBench's `info['goal']`).
      target: what success is judged on (goal xy for mazes).
      t: steps taken in this episode.
      done: the episode has ended (success or time limit); later steps leave the state unchanged.
      success: the goal was reached at the last step taken.
      key: PRNG key for stochastic dynamics (teleports).
    """

    data: mjx.Data
    obs: jax.Array
    goal: jax.Array
    target: jax.Array
    t: jax.Array
    done: jax.Array
    success: jax.Array
    key: jax.Array


class Env(Protocol):
    """What every environment provides. Implementations are frozen and built once per task."""

    name: str
    max_episode_steps: int
    PICTURES: str | None  # which of `plots.EPISODE_PICTURES` a run draws of its episodes (None: none)

    @property
    def observation_size(self) -> int: ...

    @property
    def action_size(self) -> int: ...

    @property
    def num_tasks(self) -> int: ...

    def reset(self, key: jax.Array, task_id: jax.Array) -> EnvState: ...

    def step(self, state: EnvState, action: jax.Array) -> EnvState: ...

    def render_frames(self, qpos, target) -> tuple:
        """(images (F, H, W, 3) uint8, None) of an episode's qpos (F, nq) with its target (what success
        is judged on) marked, or (None, why) where no OpenGL backend starts (`envs/gl.py`)."""
        ...


def check_action(action: jax.Array, action_size: int) -> None:
    """Refuse a wrongly shaped action, and a NaN/inf action whenever the value is concrete.

    Inside a trace the values are unknown; there the shape is still checked, and callers that
    produce actions in-graph (evaluation, collectors) check their outputs at the boundary.
    """
    if action.shape[-1] != action_size:
        raise ValueError(f'action has trailing dimension {action.shape[-1]}, expected {action_size}')
    if not isinstance(action, jax.core.Tracer):
        if not np.all(np.isfinite(np.asarray(action))):
            raise ValueError('action contains NaN or inf; refusing to step the environment')


def freeze_done(old: EnvState, new: EnvState) -> EnvState:
    """Keep `old` wherever it had already ended: episode ends are masks, not early exits."""
    chex.assert_equal_shape([old.done, new.done])

    def pick(a, b):
        mask = jnp.reshape(old.done, old.done.shape + (1,) * (a.ndim - old.done.ndim))
        return jnp.where(mask, a, b)

    return jax.tree_util.tree_map(pick, old, new)

"""The direction-following ant that OGBench's locomotion expert is trained on, as a Brax `Env`.

OGBench's `online-ant-xy-v0` (`online_locomotion/ant.py` with `GymXYWrapper`):
  * the maze ant on an open floor, the same physics as `antmaze` (ctrl = a, 5 RK4 substeps);
  * a unit direction z ~ normalised N(0, I), redrawn every `resample_interval` (100) steps;
  * observation = the ant observation without xy (qpos[2:] || qvel, 27) || z = 29-D, the input
    contract of the expert that records the AntMaze datasets;
  * reward = (xy_{t+1} - xy_t) . z, the env's own reward replaced;
  * the episode ends when the torso height qpos[2] leaves [0.2, 1.0] (or the state is not finite).
Brax's training wrappers add the 1000-step limit and the auto-reset.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import State
from mujoco import mjx

from hgr_mjx.envs.locomaze import mjcf
from hgr_mjx.envs.locomaze.ant import ANT_LS_ITERATIONS, ANT_SOLVER_ITERATIONS, ant_physics_step, ant_reset_data
from hgr_mjx.envs.core import random_unit_direction
from hgr_mjx.experts.learners.online import OnlineEnv

HEALTHY_Z = (0.2, 1.0)


def expert_observation(obs29: jax.Array, direction: jax.Array) -> jax.Array:
    """The expert's input from an AntMaze observation (qpos || qvel) and a unit direction."""
    return jnp.concatenate([obs29[..., 2:], direction], axis=-1)


class AntDirection(OnlineEnv):
    """Open-floor ant rewarded for moving along a direction that changes every `resample_interval` steps."""

    def __init__(self, resample_interval: int = 100, max_geom_pairs: int | None = 16,
                 ls_iterations: int | None = ANT_LS_ITERATIONS, solver_iterations: int | None = ANT_SOLVER_ITERATIONS):
        self.resample_interval = resample_interval
        super().__init__(mjcf.ant_floor_model(max_geom_pairs, ls_iterations, solver_iterations))

    @property
    def observation_size(self) -> int:
        return int(self.mj_model.nq - 2 + self.mj_model.nv + 2)

    def _obs(self, data: mjx.Data, z: jax.Array) -> jax.Array:
        return expert_observation(jnp.concatenate([data.qpos, data.qvel]), z)

    def reset(self, rng: jax.Array) -> State:
        k_reset, k_dir, k_next = jax.random.split(rng, 3)
        data = ant_reset_data(self.model, self.mj_model, k_reset)
        z = random_unit_direction(k_dir)
        zero = jnp.zeros(())
        return State(pipeline_state=data, obs=self._obs(data, z), reward=zero, done=zero,
                     metrics=dict(speed_along_direction=zero, healthy=jnp.ones(())),
                     info=dict(direction=z, direction_steps=jnp.zeros((), jnp.int32), key=k_next))

    def step(self, state: State, action: jax.Array) -> State:
        data0 = state.pipeline_state
        data = ant_physics_step(self.model, data0, action)
        z = state.info['direction']
        reward = jnp.dot(data.qpos[:2] - data0.qpos[:2], z)
        height = data.qpos[2]
        finite = jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel))
        healthy = (height >= HEALTHY_Z[0]) & (height <= HEALTHY_Z[1]) & finite
        steps = state.info['direction_steps'] + 1
        key, k_dir = jax.random.split(state.info['key'])
        resample = steps % self.resample_interval == 0
        z_next = jnp.where(resample, random_unit_direction(k_dir), z)
        info = dict(state.info, direction=z_next, direction_steps=steps, key=key)
        metrics = dict(speed_along_direction=reward / 0.1, healthy=healthy.astype(jnp.float32))
        return state.replace(pipeline_state=data, obs=self._obs(data, z_next), reward=jnp.where(finite, reward, 0.0),
                             done=1.0 - healthy.astype(jnp.float32), metrics=metrics, info=info)

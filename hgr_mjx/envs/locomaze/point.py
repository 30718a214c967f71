"""OGBench's PointMaze in MJX: `pointmaze-{medium,large,giant,teleport}` (and `arena`).

Semantics (OGBench `locomaze/point.py` and `maze.py`):
  * step: qpos += 0.2 * a (no clipping inside the env), qvel = 0, then 5 RK4 substeps of 0.02 s
    with ctrl = 0 (the motors are never driven; walls push the sphere back out);
  * observation = qpos = xy; the goal observation is the goal xy;
  * success: ||xy - goal|| <= 1.0, judged after the physics step; the episode ends there
    (`terminate_at_goal`), or after `max_episode_steps` (1000);
  * reset: init and goal cell centres plus U(-1, 1) on x and y;
  * teleport maze: after the physics step and the success test, an agent within 1.5 of an
    in-pad is moved to a uniformly random out-pad; the returned observation predates the move.
"""

from __future__ import annotations

import dataclasses
import functools

import chex
import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

from hgr_mjx.envs.locomaze import mjcf
from hgr_mjx.envs.core import EnvState
from hgr_mjx.envs.locomaze.maze import MazeEnv

ACTION_SCALE = 0.2
SUBSTEPS = 5
GOAL_TOLERANCE = 1.0


@dataclasses.dataclass(frozen=True, eq=False)
class PointMaze(MazeEnv):
    """A point maze (see `MazeEnv` for the attributes). The solver caps default to values that
    leave the physics unchanged (`mjcf.pointmaze_xml`)."""

    max_geom_pairs: int | None = 4
    ls_iterations: int | None = 8
    solver_iterations: int | None = 4

    LOCO = 'pointmaze'
    GOAL_TOLERANCE = GOAL_TOLERANCE

    def build_model(self) -> mujoco.MjModel:
        return mjcf.pointmaze_model(self.maze_type, self.max_geom_pairs, self.ls_iterations, self.solver_iterations)

    @property
    def observation_size(self) -> int:
        return 2

    def observe(self, data: mjx.Data) -> jax.Array:
        return data.qpos

    def physics_step(self, data: mjx.Data, action: jax.Array) -> mjx.Data:
        """OGBench's PointEnv.step physics: teleport-free, no success logic."""
        data = data.replace(qpos=data.qpos + ACTION_SCALE * action, qvel=jnp.zeros_like(data.qvel))
        return jax.lax.fori_loop(0, SUBSTEPS, lambda _, d: mjx.step(self.model, d), data)

    def state_at(self, key: jax.Array, qpos: jax.Array, qvel: jax.Array, goal_xy: jax.Array) -> EnvState:
        """A fresh episode state at a given physics state and goal point."""
        chex.assert_shape([qpos, qvel, goal_xy], (2,))
        goal_xy = jnp.asarray(goal_xy, jnp.float32)
        return self.episode_state(key, self.make_data(qpos, qvel), goal_xy, goal_xy)

    def reset_to_cells(self, key: jax.Array, init_ij: jax.Array, goal_ij: jax.Array) -> EnvState:
        """OGBench's reset with `task_info` (init and goal cells), as the data generators use it."""
        k_init, k_goal, k_vel, k_next = jax.random.split(key, 4)
        init_xy, goal_xy = self.cell_targets(k_init, k_goal, init_ij, goal_ij)
        # reset_model draws qvel = 0.1 N(0, 1); set_xy keeps it. (It is zeroed by every step.)
        qvel = 0.1 * jax.random.normal(k_vel, (2,))
        return self.state_at(k_next, init_xy, qvel, goal_xy)


VARIANTS = ('medium', 'large', 'giant', 'teleport')  # OGBench's pointmaze-<variant>-v0


@functools.lru_cache(maxsize=None)
def make_pointmaze(maze_type: str, **kwargs) -> PointMaze:
    """Cached constructor, so every caller shares one instance (and its compiled functions)."""
    return PointMaze(maze_type=maze_type, **kwargs)

"""OGBench's AntMaze in MJX: `antmaze-{medium,large,giant,teleport}` (OGBench `locomaze/ant.py`, `maze.py`).

Semantics:
  * step: ctrl = a (MuJoCo clamps it to [-1, 1]), 5 RK4 substeps of 0.02 s (control at 10 Hz);
  * observation = qpos (15) || qvel (14) = 29-D; success: ||xy - goal xy|| <= 0.5 after the step;
  * reset_model: qpos = qpos0 + U(-0.1, 0.1) on all 15 entries (the quaternion is not
    renormalised), qvel = 0.1 N(0, 1);
  * goal observation: reset_model, 5 uniformly random actions, then xy := goal xy, observe;
  * episode start: reset_model again, then xy := init xy (no settling steps).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

from hgr_mjx.envs.locomaze import mjcf
from hgr_mjx.envs.locomaze.maze import WalkingMaze

SUBSTEPS = 5
ANT_LS_ITERATIONS, ANT_SOLVER_ITERATIONS = 4, 4  # solver caps, see `AntMaze`
RESET_NOISE = 0.1


def ant_physics_step(model: mjx.Model, data: mjx.Data, action: jax.Array) -> mjx.Data:
    """One ant env step: ctrl = a, then 5 RK4 substeps."""
    data = data.replace(ctrl=action.astype(jnp.float32))
    return jax.lax.fori_loop(0, SUBSTEPS, lambda _, d: mjx.step(model, d), data)


def ant_reset_data(model: mjx.Model, mj_model: mujoco.MjModel, key: jax.Array) -> mjx.Data:
    """OGBench's AntEnv.reset_model: qpos0 + U(-0.1, 0.1) on every entry, qvel = 0.1 N(0, 1)."""
    k_pos, k_vel = jax.random.split(key)
    qpos = jnp.asarray(mj_model.qpos0, jnp.float32) + jax.random.uniform(
        k_pos, (mj_model.nq,), minval=-RESET_NOISE, maxval=RESET_NOISE)
    qvel = RESET_NOISE * jax.random.normal(k_vel, (mj_model.nv,))
    return mjx.make_data(model).replace(qpos=qpos, qvel=qvel)


@dataclasses.dataclass(frozen=True, eq=False)
class AntMaze(WalkingMaze):
    """An ant maze (see `MazeEnv` for the attributes), with MJX's contact and solver caps.

    max_geom_pairs 16: MJX keeps the 16 nearest candidate pairs of each collision function per
    step; max_contact_points 8: of their contacts, the 8 most penetrating; the solver runs at most
    4 Newton iterations of at most 4 line-search steps (MuJoCo: 100 and 50). The evidence that these
    leave the physics as OGBench's is in docs/physics.md, and the parity tests cover wall contacts.
    """

    max_geom_pairs: int | None = 16
    max_contact_points: int | None = 8
    ls_iterations: int | None = ANT_LS_ITERATIONS
    solver_iterations: int | None = ANT_SOLVER_ITERATIONS

    LOCO = 'antmaze'
    GOAL_TOLERANCE = 0.5
    GOAL_RANDOM_STEPS = 5  # random actions before the goal observation is taken

    def build_model(self) -> mujoco.MjModel:
        return mjcf.antmaze_model(self.maze_type, self.max_geom_pairs, self.ls_iterations, self.solver_iterations,
                                  self.max_contact_points)

    @property
    def observation_size(self) -> int:
        return int(self.mj_model.nq + self.mj_model.nv)

    def observe(self, data: mjx.Data) -> jax.Array:
        return jnp.concatenate([data.qpos, data.qvel])

    def physics_step(self, data: mjx.Data, action: jax.Array) -> mjx.Data:
        return ant_physics_step(self.model, data, action)

    def reset_model(self, key: jax.Array) -> mjx.Data:
        """OGBench's AntEnv.reset_model: noisy qpos0, small random velocities."""
        return ant_reset_data(self.model, self.mj_model, key)


VARIANTS = ('medium', 'large', 'giant', 'teleport')  # OGBench's antmaze-<variant>-v0


@functools.lru_cache(maxsize=None)
def make_antmaze(maze_type: str, **kwargs) -> AntMaze:
    """Cached constructor, so every caller shares one instance (and its compiled functions)."""
    return AntMaze(maze_type=maze_type, **kwargs)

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

from hgr_mjx.envs import mjcf
from hgr_mjx.envs.core import EnvState
from hgr_mjx.envs.maze_env import MazeEnv

SUBSTEPS = 5
ANT_LS_ITERATIONS, ANT_SOLVER_ITERATIONS = 4, 4  # solver caps, see `AntMaze`
RESET_NOISE = 0.1
GOAL_RANDOM_STEPS = 5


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
class AntMaze(MazeEnv):
    """An ant maze (see `MazeEnv` for the attributes).

    max_geom_pairs defaults to 16: MJX then keeps the 16 nearest candidate pairs of each collision
    function per step instead of one slot for each of the ~500 (C MuJoCo replays needed at least
    14 for the ant). The parity tests cover wall contacts with it. MJX limits each collision
    function separately, so the 16 kept capsule-box pairs, 16 sphere-box pairs and 12
    capsule-plane pairs still make 73 contact slots (292 rows); max_contact_points = 8 keeps the
    8 most penetrating of them. The generated expert datasets have at most 6 contacts at once
    (C MuJoCo over 55k rows, `benchmarks/ant_contact_counts.py`). From 4.3k of those states, the
    most crowded included, the step under 8 points and 16 pairs is the step under 32 and 32 to
    float rounding (2.8e-5 at most in qpos and qvel; 4 points move it by up to 0.14). From the
    states of the wall-contact rollout its gaps to the uncapped step and to OGBench are those of
    32 and 32. On the CPU at batch 64 it steps 1.55x faster than 16 points with 32 pairs, the
    default until then (`ant_solver_caps_combined_cpu.json`), which ran 1.26x faster than 32
    points on the H100 (109.2k against 86.6k env steps/s at batch 8k).

    The solver is capped at 4 Newton iterations of at most 4 line-search steps (MuJoCo: 100 and
    50). Under vmap MJX's line search runs all its steps in every iteration, and the batch runs as
    many Newton iterations as its slowest member: on the CPU at batch 64 the caps step the ant
    5.2x faster (30.8 -> 159.1 env steps/s; 310.3 with the contact cap too; see
    `benchmarks/ant_solver_caps.py`). From the 150 states of the wall-contact parity rollout, the
    capped step is within 8e-4 of the uncapped one (MJX itself is ~1e-3 from C MuJoCo there) and
    its parity with OGBench is the same (median 1.1e-3, max 1.0e-2). A cap of 2 iterations doubles
    the median gap and triples the max, so 4 it is.
    """

    max_geom_pairs: int | None = 16
    max_contact_points: int | None = 8
    ls_iterations: int | None = ANT_LS_ITERATIONS
    solver_iterations: int | None = ANT_SOLVER_ITERATIONS

    LOCO = 'antmaze'
    GOAL_TOLERANCE = 0.5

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

    def goal_observation(self, key: jax.Array, goal_xy: jax.Array) -> jax.Array:
        """OGBench's goal observation: a reset ant after 5 random actions, moved to the goal xy."""
        k_reset, k_act = jax.random.split(key)
        data = self.reset_model(k_reset)
        actions = jax.random.uniform(k_act, (GOAL_RANDOM_STEPS, self.action_size), minval=-1.0, maxval=1.0)
        data, _ = jax.lax.scan(lambda d, a: (self.physics_step(d, a), None), data, actions)
        return self.observe(self.set_xy(data, goal_xy))

    def reset_to_cells(self, key: jax.Array, init_ij: jax.Array, goal_ij: jax.Array) -> EnvState:
        """OGBench's reset with `task_info` (init and goal cells), as the data generators use it."""
        k_cells, k_goal, k_reset, k_next = jax.random.split(key, 4)
        init_xy, goal_xy = self.cell_targets(*jax.random.split(k_cells), init_ij, goal_ij)
        goal_obs = self.goal_observation(k_goal, goal_xy)
        data = self.set_xy(self.reset_model(k_reset), init_xy)
        return self.episode_state(k_next, data, goal_obs, goal_xy)


@functools.lru_cache(maxsize=None)
def make_antmaze(maze_type: str, **kwargs) -> AntMaze:
    """Cached constructor, so every caller shares one instance (and its compiled functions)."""
    return AntMaze(maze_type=maze_type, **kwargs)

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
import numpy as np
from mujoco import mjx

from hgr_mjx.envs import mazes, mjcf
from hgr_mjx.envs.core import EnvState, check_action, freeze_done

ACTION_SCALE = 0.2
SUBSTEPS = 5
GOAL_TOLERANCE = 1.0
TELEPORT_TRIGGER = 1.5 * mazes.TELEPORT_RADIUS


@dataclasses.dataclass(frozen=True, eq=False)
class PointMaze:
    """A point maze. Frozen and hashed by identity, so jitted methods compile once per instance.

    Attributes:
      maze_type: 'arena', 'medium', 'large', 'giant' or 'teleport'.
      max_episode_steps: time limit (OGBench: 1000 for every point maze).
      terminate_at_goal: end the episode at the first success (True for evaluation; the data
        collectors use False, as OGBench's generators do).
      add_noise_to_goal: U(-1, 1) noise on the goal point (True for goal-conditioned tasks).
      max_geom_pairs: MJX contact-pair budget (see `mjcf.pointmaze_xml`); None = one slot per pair.
      ls_iterations: solver line-search cap (see `mjcf.pointmaze_xml`); None = MuJoCo's 50.
      solver_iterations: solver iteration cap (see `mjcf.pointmaze_xml`); None = MuJoCo's 100.
    """

    maze_type: str = 'medium'
    max_episode_steps: int = 1000
    terminate_at_goal: bool = True
    add_noise_to_goal: bool = True
    max_geom_pairs: int | None = 4
    ls_iterations: int | None = 8
    solver_iterations: int | None = 4

    def __post_init__(self):
        tables = mazes.maze_tables(self.maze_type)  # raises on an unknown maze type
        mj_model = mjcf.pointmaze_model(self.maze_type, self.max_geom_pairs, self.ls_iterations,
                                       self.solver_iterations)
        object.__setattr__(self, 'tables', tables)
        object.__setattr__(self, 'mj_model', mj_model)
        object.__setattr__(self, 'model', mjx.put_model(mj_model))

    # ---- sizes -------------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return f'pointmaze-{self.maze_type}-v0'

    @property
    def observation_size(self) -> int:
        return 2

    @property
    def action_size(self) -> int:
        return 2

    @property
    def num_tasks(self) -> int:
        return int(self.tables.tasks.shape[0])

    @property
    def is_teleport(self) -> bool:
        return self.maze_type == 'teleport'

    # ---- physics -----------------------------------------------------------------------------
    def make_data(self, qpos: jax.Array, qvel: jax.Array) -> mjx.Data:
        """An MJX state at (qpos, qvel)."""
        chex.assert_shape([qpos, qvel], (2,))
        return mjx.make_data(self.model).replace(qpos=qpos.astype(jnp.float32), qvel=qvel.astype(jnp.float32))

    def physics_step(self, data: mjx.Data, action: jax.Array) -> mjx.Data:
        """OGBench's PointEnv.step physics: teleport-free, no success logic."""
        data = data.replace(qpos=data.qpos + ACTION_SCALE * action, qvel=jnp.zeros_like(data.qvel))
        return jax.lax.fori_loop(0, SUBSTEPS, lambda _, d: mjx.step(self.model, d), data)

    def teleport(self, key: jax.Array, data: mjx.Data) -> mjx.Data:
        """Teleport maze relocation (identity for the other mazes); velocities are kept."""
        if not self.is_teleport:
            return data
        pads_in = mazes.ij_to_xy(np.array(mazes.TELEPORT_IN))
        pads_out = jnp.asarray(mazes.ij_to_xy(np.array(mazes.TELEPORT_OUT)))
        near = jnp.any(jnp.linalg.norm(data.qpos[None, :2] - pads_in, axis=-1) <= TELEPORT_TRIGGER)
        dest = pads_out[jax.random.randint(key, (), 0, pads_out.shape[0])]
        return data.replace(qpos=jnp.where(near, dest, data.qpos))

    def is_success(self, xy: jax.Array, target: jax.Array) -> jax.Array:
        return jnp.linalg.norm(xy - target, axis=-1) <= GOAL_TOLERANCE

    # ---- episodes ----------------------------------------------------------------------------
    def noisy_cell_xy(self, key: jax.Array, ij: jax.Array) -> jax.Array:
        """Cell centre plus OGBench's U(-1, 1) noise on x and on y."""
        noise = jax.random.uniform(key, (2,), minval=-mazes.CELL_NOISE, maxval=mazes.CELL_NOISE)
        return mazes.ij_to_xy(jnp.asarray(ij)) + noise * mazes.MAZE_UNIT / 4

    def state_at(self, key: jax.Array, qpos: jax.Array, qvel: jax.Array, goal_xy: jax.Array) -> EnvState:
        """A fresh episode state at a given physics state and goal point."""
        chex.assert_shape([qpos, qvel, goal_xy], (2,))
        data = self.make_data(qpos, qvel)
        goal_xy = jnp.asarray(goal_xy, jnp.float32)
        return EnvState(
            data=data,
            obs=data.qpos,
            goal=goal_xy,
            target=goal_xy,
            t=jnp.zeros((), jnp.int32),
            done=jnp.zeros((), bool),
            success=jnp.zeros((), bool),
            key=key,
        )

    def reset_to_cells(self, key: jax.Array, init_ij: jax.Array, goal_ij: jax.Array) -> EnvState:
        """OGBench's reset with `task_info` (init and goal cells), as the data generators use it."""
        k_init, k_goal, k_vel, k_next = jax.random.split(key, 4)
        init_xy = self.noisy_cell_xy(k_init, init_ij)
        goal_xy = mazes.ij_to_xy(jnp.asarray(goal_ij))
        if self.add_noise_to_goal:
            goal_xy = self.noisy_cell_xy(k_goal, goal_ij)
        # reset_model draws qvel = 0.1 N(0, 1); set_xy keeps it. (It is zeroed by every step.)
        qvel = 0.1 * jax.random.normal(k_vel, (2,))
        return self.state_at(k_next, init_xy, qvel, goal_xy)

    def reset(self, key: jax.Array, task_id: jax.Array) -> EnvState:
        """Evaluation reset for task `task_id` in 1..num_tasks (OGBench's `options['task_id']`)."""
        task = jnp.asarray(self.tables.tasks)[jnp.asarray(task_id) - 1]
        return self.reset_to_cells(key, task[0], task[1])

    def step(self, state: EnvState, action: jax.Array) -> EnvState:
        """One env step with OGBench's post-step success; a finished episode stays frozen."""
        check_action(action, self.action_size)
        key, k_tele = jax.random.split(state.key)
        data = self.physics_step(state.data, action)
        obs = data.qpos
        success = self.is_success(obs, state.target)
        data = self.teleport(k_tele, data)
        t = state.t + 1
        done = t >= self.max_episode_steps
        if self.terminate_at_goal:
            done = done | success
        new = state.replace(data=data, obs=obs, t=t, done=done, success=success, key=key)
        return freeze_done(state, new)


@functools.lru_cache(maxsize=None)
def make_pointmaze(maze_type: str, **kwargs) -> PointMaze:
    """Cached constructor, so every caller shares one instance (and its compiled functions)."""
    return PointMaze(maze_type=maze_type, **kwargs)

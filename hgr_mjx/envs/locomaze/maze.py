"""What OGBench's maze envs share (`locomaze/maze.py`), whatever walks in the maze.

A subclass builds its MuJoCo model (`build_model`), steps its physics (`physics_step`), reads its
observation (`observe`) and makes its episodes' start and goal states (`reset_to_cells`). The
base class gives the tasks, the cell noise, the post-step success test, OGBench's teleports and
the done masks. `WalkingMaze` adds what the walkers share (the ant, the humanoid, and the ant of
AntSoccer): OGBench's goal pose and reset, given a body's `reset_model`. Every method is a pure
function of its arguments, so it vmaps and jits.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from hgr_mjx.envs.locomaze import maps
from hgr_mjx.envs.core import EnvState, check_action, freeze_done

TELEPORT_TRIGGER = 1.5 * maps.TELEPORT_RADIUS


@dataclasses.dataclass(frozen=True, eq=False)
class MazeEnv:
    """Base of the maze envs. Frozen and hashed by identity, so jitted methods compile once per instance.

    Attributes:
      maze_type: 'arena', 'medium', 'large', 'giant' or 'teleport'.
      max_episode_steps: time limit (OGBench: 1000 for the point and the ant, giant included).
      terminate_at_goal: end the episode at the first success (True for evaluation; the data
        collectors use False, as OGBench's generators do).
      add_noise_to_goal: U(-1, 1) noise on the goal point (True for goal-conditioned tasks).
      max_geom_pairs: MJX contact-pair budget (see `mjcf`); None = one slot per candidate pair.
      ls_iterations: solver line-search cap; None = MuJoCo's 50.
      solver_iterations: solver iteration cap; None = MuJoCo's 100.
    """

    maze_type: str = 'medium'
    max_episode_steps: int = 1000
    terminate_at_goal: bool = True
    add_noise_to_goal: bool = True
    max_geom_pairs: int | None = None
    ls_iterations: int | None = None
    solver_iterations: int | None = None

    LOCO = 'maze'  # name prefix, set by subclasses
    GOAL_TOLERANCE = 0.5
    OBJECT_XY = None  # (start, stop) observation slice of a moved object's xy (AntSoccer: the ball)
    PICTURES = 'maze paths'  # a run's pictures of its episodes (plots.EPISODE_PICTURES)

    def __post_init__(self):
        tables = maps.maze_tables(self.maze_type)  # raises on an unknown maze type
        mj_model = self.build_model()
        object.__setattr__(self, 'tables', tables)
        object.__setattr__(self, 'mj_model', mj_model)
        object.__setattr__(self, 'model', mjx.put_model(mj_model))

    # ---- what a subclass provides -------------------------------------------------------------
    def build_model(self) -> mujoco.MjModel:
        raise NotImplementedError

    def physics_step(self, data: mjx.Data, action: jax.Array) -> mjx.Data:
        raise NotImplementedError

    def observe(self, data: mjx.Data) -> jax.Array:
        raise NotImplementedError

    def reset_to_cells(self, key: jax.Array, init_ij: jax.Array, goal_ij: jax.Array) -> EnvState:
        raise NotImplementedError

    @property
    def observation_size(self) -> int:
        raise NotImplementedError

    @property
    def action_size(self) -> int:
        return int(self.mj_model.nu)

    # ---- shared --------------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return f'{self.LOCO}-{self.maze_type}-v0'

    @property
    def num_tasks(self) -> int:
        return int(self.tables.tasks.shape[0])

    @property
    def is_teleport(self) -> bool:
        return self.maze_type == 'teleport'

    def make_data(self, qpos: jax.Array, qvel: jax.Array) -> mjx.Data:
        """An MJX state at (qpos, qvel)."""
        if qpos.shape != (self.mj_model.nq,) or qvel.shape != (self.mj_model.nv,):
            raise ValueError(f'{self.name}: qpos/qvel must have shapes ({self.mj_model.nq},), ({self.mj_model.nv},); '
                             f'got {qpos.shape}, {qvel.shape}')
        return mjx.make_data(self.model).replace(qpos=qpos.astype(jnp.float32), qvel=qvel.astype(jnp.float32))

    def xy(self, data: mjx.Data) -> jax.Array:
        return data.qpos[:2]

    def success_xy(self, data: mjx.Data) -> jax.Array:
        """The xy that success is judged on: the agent's (AntSoccer: the ball's)."""
        return self.xy(data)

    def set_xy(self, data: mjx.Data, xy: jax.Array) -> mjx.Data:
        """OGBench's `set_xy`: move the root in the plane, keep everything else."""
        return data.replace(qpos=data.qpos.at[:2].set(xy))

    def teleport(self, key: jax.Array, data: mjx.Data) -> mjx.Data:
        """Teleport maze relocation (identity for the other mazes); velocities are kept."""
        if not self.is_teleport:
            return data
        pads_in = maps.ij_to_xy(np.array(maps.TELEPORT_IN))
        pads_out = jnp.asarray(maps.ij_to_xy(np.array(maps.TELEPORT_OUT)))
        xy = self.xy(data)
        near = jnp.any(jnp.linalg.norm(xy[None] - pads_in, axis=-1) <= TELEPORT_TRIGGER)
        dest = pads_out[jax.random.randint(key, (), 0, pads_out.shape[0])]
        return self.set_xy(data, jnp.where(near, dest, xy))

    def render_frames(self, qpos, target):
        """(images (F, H, W, 3), None) from above of qpos (F, nq) with the goal disc at `target`, or
        (None, why) without an OpenGL backend (`locomaze/render.py`)."""
        from hgr_mjx.envs.locomaze import render as maze_render

        return maze_render.render(self.mj_model, self.maze_type, qpos, target, self.GOAL_TOLERANCE)

    def is_success(self, xy: jax.Array, target: jax.Array) -> jax.Array:
        return jnp.linalg.norm(xy - target, axis=-1) <= self.GOAL_TOLERANCE

    def noisy_cell_xy(self, key: jax.Array, ij: jax.Array) -> jax.Array:
        """Cell centre plus OGBench's U(-1, 1) noise on x and on y."""
        noise = jax.random.uniform(key, (2,), minval=-maps.CELL_NOISE, maxval=maps.CELL_NOISE)
        return maps.ij_to_xy(jnp.asarray(ij)) + noise * maps.MAZE_UNIT / 4

    def cell_targets(self, k_init: jax.Array, k_goal: jax.Array, init_ij: jax.Array, goal_ij: jax.Array):
        """(init xy, goal xy) of an episode, with OGBench's noise (on the goal if add_noise_to_goal)."""
        init_xy = self.noisy_cell_xy(k_init, init_ij)
        goal_xy = maps.ij_to_xy(jnp.asarray(goal_ij)).astype(jnp.float32)
        if self.add_noise_to_goal:
            goal_xy = self.noisy_cell_xy(k_goal, goal_ij)
        return init_xy, goal_xy

    def episode_state(self, key: jax.Array, data: mjx.Data, goal_obs: jax.Array, goal_xy: jax.Array) -> EnvState:
        """A fresh episode at physics state `data`."""
        return EnvState(data=data, obs=self.observe(data), goal=goal_obs, target=jnp.asarray(goal_xy, jnp.float32),
                        t=jnp.zeros((), jnp.int32), done=jnp.zeros((), bool), success=jnp.zeros((), bool), key=key)

    def reset(self, key: jax.Array, task_id: jax.Array) -> EnvState:
        """Evaluation reset for task `task_id` in 1..num_tasks (OGBench's `options['task_id']`)."""
        task = jnp.asarray(self.tables.tasks)[jnp.asarray(task_id) - 1]
        return self.reset_to_cells(key, task[0], task[1])

    def step(self, state: EnvState, action: jax.Array) -> EnvState:
        """One env step with OGBench's post-step success; a finished episode stays frozen."""
        check_action(action, self.action_size)
        key, k_tele = jax.random.split(state.key)
        data = self.physics_step(state.data, action)
        obs = self.observe(data)
        success = self.is_success(self.success_xy(data), state.target)
        data = self.teleport(k_tele, data)
        t = state.t + 1
        done = t >= self.max_episode_steps
        if self.terminate_at_goal:
            done = done | success
        new = state.replace(data=data, obs=obs, t=t, done=done, success=success, key=key)
        return freeze_done(state, new)


@dataclasses.dataclass(frozen=True, eq=False)
class WalkingMaze(MazeEnv):
    """A maze a body walks in (the ant's, the humanoid's): a subclass gives the body's model, step,
    observation and `reset_model` (OGBench's noisy reset), and `GOAL_RANDOM_STEPS`."""

    GOAL_RANDOM_STEPS = 0  # uniformly random actions before the goal observation is taken

    def reset_model(self, key: jax.Array) -> mjx.Data:
        raise NotImplementedError

    def goal_pose(self, key: jax.Array) -> mjx.Data:
        """A reset state after GOAL_RANDOM_STEPS uniformly random actions (OGBench's goal pose)."""
        k_reset, k_act = jax.random.split(key)
        data = self.reset_model(k_reset)
        actions = jax.random.uniform(k_act, (self.GOAL_RANDOM_STEPS, self.action_size), minval=-1.0, maxval=1.0)
        data, _ = jax.lax.scan(lambda d, a: (self.physics_step(d, a), None), data, actions)
        return data

    def goal_observation(self, key: jax.Array, goal_xy: jax.Array) -> jax.Array:
        """OGBench's goal observation: a reset state after GOAL_RANDOM_STEPS random actions, moved to the goal xy."""
        return self.observe(self.set_xy(self.goal_pose(key), goal_xy))

    def reset_to_cells(self, key: jax.Array, init_ij: jax.Array, goal_ij: jax.Array) -> EnvState:
        """OGBench's reset with `task_info` (init and goal cells), as the data generators use it."""
        k_cells, k_goal, k_reset, k_next = jax.random.split(key, 4)
        init_xy, goal_xy = self.cell_targets(*jax.random.split(k_cells), init_ij, goal_ij)
        goal_obs = self.goal_observation(k_goal, goal_xy)
        data = self.set_xy(self.reset_model(k_reset), init_xy)
        return self.episode_state(k_next, data, goal_obs, goal_xy)

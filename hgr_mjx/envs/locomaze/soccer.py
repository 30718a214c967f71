"""OGBench's AntSoccer in MJX: `antsoccer-{arena,medium}` (OGBench `locomaze/maze.py`, `BallEnv`).

The ant of `antmaze` plus a ball (a free sphere of radius 0.25, condim 6, priority 1, at z 0.5).
Semantics:
  * step: the ant's (ctrl = a, 5 RK4 substeps of 0.02 s);
  * observation = ant qpos (15) || ball qpos (7) || ant qvel (14) || ball qvel (6) = qpos || qvel,
    42-D; success: ||ball xy - goal xy|| <= 0.5 after the step (the ant's position does not count);
  * reset_model: the ant's, on all 22 qpos and 20 qvel entries, so the ball's pose and velocity are
    perturbed too;
  * goal observation: reset_model, 10 uniformly random actions, then ant xy := ball xy := goal xy;
  * episode start: reset_model again, then ant xy := init xy and ball xy := ball xy, each its cell
    centre plus U(-1, 1) noise.
The contact and solver caps are the ant's. The ball's condim-6 contacts are a separate contact
class under MJX's `max_contact_points`, so they get their own 8 slots (docs/physics.md).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from hgr_mjx.envs.locomaze import maps, mjcf
from hgr_mjx.envs.locomaze.ant import AntMaze
from hgr_mjx.envs.core import EnvState

BALL_QPOS = 15  # the ball's free joint: qpos[15:22] (xyz, quaternion), qvel[14:20]
BALL_XY_OBS = (15, 17)  # the ball's xy in the observation
VARIANTS = tuple(maps.SOCCER_TASKS)  # OGBench's antsoccer-<variant>-v0: 'arena', 'medium'


@dataclasses.dataclass(frozen=True, eq=False)
class AntSoccer(AntMaze):
    """An AntSoccer map ('arena' or 'medium'); the attributes are `AntMaze`'s."""

    LOCO = 'antsoccer'
    GOAL_TOLERANCE = 0.5
    GOAL_RANDOM_STEPS = 10
    OBJECT_XY = BALL_XY_OBS

    def __post_init__(self):
        if self.maze_type not in maps.SOCCER_TASKS:
            raise ValueError(f'unknown antsoccer map {self.maze_type!r}; valid: {", ".join(VARIANTS)}')
        super().__post_init__()
        object.__setattr__(self, 'soccer_tasks', np.array(maps.SOCCER_TASKS[self.maze_type], np.int32))

    def build_model(self) -> mujoco.MjModel:
        return mjcf.antsoccer_model(self.maze_type, self.max_geom_pairs, self.ls_iterations, self.solver_iterations,
                                    self.max_contact_points)

    @property
    def num_tasks(self) -> int:
        return int(self.soccer_tasks.shape[0])

    def ball_xy(self, data: mjx.Data) -> jax.Array:
        return data.qpos[BALL_QPOS:BALL_QPOS + 2]

    def success_xy(self, data: mjx.Data) -> jax.Array:
        return self.ball_xy(data)

    def set_agent_ball_xy(self, data: mjx.Data, agent_xy: jax.Array, ball_xy: jax.Array) -> mjx.Data:
        """OGBench's `set_agent_ball_xy`: move the ant and the ball in the plane, keep the rest."""
        return data.replace(qpos=data.qpos.at[:2].set(agent_xy).at[BALL_QPOS:BALL_QPOS + 2].set(ball_xy))

    def goal_observation(self, key: jax.Array, goal_xy: jax.Array) -> jax.Array:
        """OGBench's goal observation: a reset after 10 random actions, ant and ball moved to the goal."""
        return self.observe(self.set_agent_ball_xy(self.goal_pose(key), goal_xy, goal_xy))

    def reset_to_cells(self, key: jax.Array, init_ij: jax.Array, goal_ij: jax.Array,
                       ball_ij: jax.Array | None = None) -> EnvState:
        """OGBench's reset with `task_info` (agent, ball and goal cells; the ball defaults to the
        agent's cell, with its own noise)."""
        ball_ij = init_ij if ball_ij is None else ball_ij
        k_cells, k_ball, k_goal, k_reset, k_next = jax.random.split(key, 5)
        init_xy, goal_xy = self.cell_targets(*jax.random.split(k_cells), init_ij, goal_ij)
        ball_xy = self.noisy_cell_xy(k_ball, ball_ij)
        goal_obs = self.goal_observation(k_goal, goal_xy)
        data = self.set_agent_ball_xy(self.reset_model(k_reset), init_xy, ball_xy)
        return self.episode_state(k_next, data, goal_obs, goal_xy)

    def reset(self, key: jax.Array, task_id: jax.Array) -> EnvState:
        """Evaluation reset for task `task_id` in 1..5 (agent, ball and goal cells of BallEnv.set_tasks)."""
        agent_ij, ball_ij, goal_ij = jnp.asarray(self.soccer_tasks)[jnp.asarray(task_id) - 1]
        return self.reset_to_cells(key, agent_ij, goal_ij, ball_ij)


@functools.lru_cache(maxsize=None)
def make_antsoccer(maze_type: str, **kwargs) -> AntSoccer:
    """Cached constructor, so every caller shares one instance (and its compiled functions)."""
    return AntSoccer(maze_type=maze_type, **kwargs)

"""OGBench's HumanoidMaze in MJX: `humanoidmaze-{medium,large,giant}` (OGBench `locomaze/humanoid_body.py`, `maze.py`).

Semantics (the physics and the observation are `envs/locomaze/humanoid_body.py`'s):
  * step: ctrl = a, 5 Euler substeps of 0.005 s (control at 40 Hz);
  * observation: 69-D (xy, joint angles, head height, extremities in the torso frame, the torso's
    z axis, its subtree linear velocity, qvel); success: ||xy - goal xy|| <= 0.5 after the step;
  * reset_model: a random fallen pose without contacts (`humanoid_body.reset_data`);
  * goal observation: reset_model, 40 uniformly random actions, then xy := goal xy, observe;
  * episode start: reset_model again, then xy := init xy (no settling steps);
  * episodes of 2000 steps (4000 in the giant maze).
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import mujoco
from mujoco import mjx

from hgr_mjx.envs.locomaze import humanoid_body
from hgr_mjx.envs.locomaze.maze import WalkingMaze

VARIANTS = ('medium', 'large', 'giant')  # OGBench's humanoidmaze-<variant>-v0
EPISODE_STEPS = {'medium': 2000, 'large': 2000, 'giant': 4000}


@dataclasses.dataclass(frozen=True, eq=False)
class HumanoidMaze(WalkingMaze):
    """A humanoid maze. max_episode_steps None = OGBench's (2000; 4000 for giant).

    Solver caps: at most `humanoid_body.LS_ITERATIONS` line-search steps and `humanoid_body.SOLVER_ITERATIONS`
    iterations (None: MuJoCo's limits; the evidence is beside them). Contact caps: MJX keeps the 64
    candidate pairs of each collision function with the smallest bounding-sphere gap, and of their
    contacts the 16 most penetrating per condim class. In C MuJoCo replays of 96 flailing episodes
    (two in three beside walls, `benchmarks/contact_caps.py`) no state had more than 46 pairs with
    overlapping bounding spheres in any function (self-collisions; 18 capsule-wall) or more than 12
    contacts of one condim, so the caps drop no contact there; the walls' 608 + 114 limb pairs
    shrink to 64 each."""

    max_episode_steps: int | None = None
    max_geom_pairs: int | None = 64
    max_contact_points: int | None = 16
    ls_iterations: int | None = humanoid_body.LS_ITERATIONS
    solver_iterations: int | None = humanoid_body.SOLVER_ITERATIONS

    LOCO = 'humanoidmaze'
    GOAL_TOLERANCE = 0.5
    GOAL_RANDOM_STEPS = 40

    def __post_init__(self):
        if self.maze_type not in VARIANTS:
            raise ValueError(f'unknown humanoidmaze {self.maze_type!r}; valid: {", ".join(VARIANTS)}')
        if self.max_episode_steps is None:
            object.__setattr__(self, 'max_episode_steps', EPISODE_STEPS[self.maze_type])
        super().__post_init__()

    def build_model(self) -> mujoco.MjModel:
        return humanoid_body.humanoid_model(self.maze_type, self.max_geom_pairs, self.max_contact_points,
                                       self.ls_iterations, self.solver_iterations)

    @property
    def observation_size(self) -> int:
        return humanoid_body.OBS_SIZE

    def observe(self, data: mjx.Data) -> jax.Array:
        return humanoid_body.observe(data)

    def physics_step(self, data: mjx.Data, action: jax.Array) -> mjx.Data:
        return humanoid_body.physics_step(self.model, data, action)

    def reset_model(self, key: jax.Array) -> mjx.Data:
        return humanoid_body.reset_data(self.model, self.mj_model, key)

    def set_xy(self, data: mjx.Data, xy: jax.Array) -> mjx.Data:
        """OGBench's `set_xy` (set_state), then the pass the observation reads."""
        return humanoid_body.observed_pass(self.model, data.replace(qpos=data.qpos.at[:2].set(xy)))

    def make_data(self, qpos: jax.Array, qvel: jax.Array) -> mjx.Data:
        return humanoid_body.observed_pass(self.model, super().make_data(qpos, qvel))


@functools.lru_cache(maxsize=None)
def make_humanoidmaze(maze_type: str, **kwargs) -> HumanoidMaze:
    """Cached constructor, so every caller shares one instance (and its compiled functions)."""
    return HumanoidMaze(maze_type=maze_type, **kwargs)

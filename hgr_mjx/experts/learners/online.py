"""What the experts' online training envs share (`ant_direction`, `ant_ball`, `humanoid_direction`)."""

from __future__ import annotations

import mujoco
from brax.envs.base import Env
from mujoco import mjx


class OnlineEnv(Env):
    """A Brax `Env` on one MuJoCo model, stepped in MJX; subclasses give reset, step and observation_size."""

    def __init__(self, mj_model: mujoco.MjModel):
        self.mj_model = mj_model
        self.model = mjx.put_model(mj_model)

    @property
    def action_size(self) -> int:
        return int(self.mj_model.nu)

    @property
    def backend(self) -> str:
        return 'mjx'

"""Pictures of the humanoid: OGBench's humanoid_body.xml as it ships (lights and floor included), seen by a
camera that tracks the torso, rendered with `mujoco.Renderer` from stored qpos.

Rendering needs an OpenGL backend (MUJOCO_GL=egl on a GPU machine, osmesa on a CPU one); where
there is none, `render` returns None and the reason instead of images.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from hgr_mjx.envs import gl
from hgr_mjx.envs.locomaze import humanoid_body

CAMERA = dict(distance=4.5, azimuth=135.0, elevation=-15.0)  # behind the humanoid's left, slightly above


@functools.lru_cache(maxsize=None)
def visual_model() -> mujoco.MjModel:
    """OGBench's humanoid on the open floor, unmodified (the physics model drops lights and sensors)."""
    return mujoco.MjModel.from_xml_path(humanoid_body.asset_path())


def render(qpos: np.ndarray, width: int = 320, height: int = 240) -> tuple[np.ndarray | None, str | None]:
    """((F, height, width, 3) uint8 frames, None) of qpos (F, 28), or (None, why) where
    mujoco.Renderer cannot start."""
    model = visual_model()
    qpos = np.asarray(qpos)
    if qpos.ndim != 2 or qpos.shape[-1] != model.nq:
        raise ValueError(f'qpos must be (frames, {model.nq}) for the humanoid, got {qpos.shape}')
    cam = mujoco.MjvCamera()
    cam.type, cam.trackbodyid = mujoco.mjtCamera.mjCAMERA_TRACKING, humanoid_body.TORSO
    cam.distance, cam.azimuth, cam.elevation = CAMERA['distance'], CAMERA['azimuth'], CAMERA['elevation']
    return gl.render_qpos(model, mujoco.MjData(model), qpos, cam, height, width)

"""Pictures of cube episodes: OGBench's scene with its meshes (`cube_spec(visual=True)`), its 'front'
camera, translucent boxes at the targets, rendered with `mujoco.Renderer` from stored qpos.

Rendering needs an OpenGL backend (MUJOCO_GL=egl on a GPU machine, osmesa on a CPU one); where
there is none, `render` returns None and the reason instead of images.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from hgr_mjx.envs.manipspace import model as cube_model
from hgr_mjx.envs import gl

# OGBench's CubeEnv.add_objects camera 'front'.
FRONT_CAMERA = dict(pos=(1.287, 0.0, 0.509), xyaxes=(0.0, 1.0, 0.0, -0.342, 0.0, 0.940))
CUBE_RGBA = ((0.96, 0.26, 0.33, 1.0), (0.06, 0.74, 0.21, 1.0), (0.35, 0.55, 0.91, 1.0), (0.99, 0.85, 0.47, 1.0))
TARGET_ALPHA = 0.25


@functools.lru_cache(maxsize=None)
def visual_model(env_type: str) -> mujoco.MjModel:
    """The picture model of cube-<env_type>: coloured cubes, their targets as ghosts, the front camera."""
    spec = cube_model.cube_spec(env_type, visual=True)
    spec.worldbody.add_camera(name='front', pos=FRONT_CAMERA['pos'], xyaxes=FRONT_CAMERA['xyaxes'])
    for i in range(cube_model.NUM_CUBES[env_type]):
        rgba = CUBE_RGBA[i % len(CUBE_RGBA)]
        geom = spec.geom(f'object_{i}')
        geom.rgba = rgba
        spec.body(f'object_target_{i}').add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=geom.size, contype=0,
                                                  conaffinity=0, rgba=(*rgba[:3], TARGET_ALPHA))
    return spec.compile()


def render(env_type: str, qpos: np.ndarray, targets: np.ndarray, width: int = 320, height: int = 240
           ) -> tuple[np.ndarray | None, str | None]:
    """((F, height, width, 3) uint8 frames, None) of qpos (F, nq) with the targets (n, 3) shown, or
    (None, why) where mujoco.Renderer cannot start."""
    model = visual_model(env_type)
    if qpos.shape[-1] != model.nq:
        raise ValueError(f'qpos has {qpos.shape[-1]} entries per frame; cube-{env_type} has nq = {model.nq}')
    data = mujoco.MjData(model)
    data.mocap_pos[:] = np.asarray(targets).reshape(-1, 3)
    return gl.render_qpos(model, data, qpos, 'front', height, width)

"""Pictures of maze episodes from above: the env's own MuJoCo model (walls, floor, the walker, the
ball of AntSoccer), a top-down camera over the whole maze, and the goal as a translucent disc of
the success radius, rendered with `mujoco.Renderer` from stored qpos.

Rendering needs an OpenGL backend (MUJOCO_GL=egl on a GPU machine, osmesa on a CPU one); where
there is none, `render` returns None and the reason instead of images.
"""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np

from hgr_mjx.envs import gl
from hgr_mjx.envs.locomaze import maps, mjcf

GOAL_RGBA = (0.95, 0.25, 0.25, 0.55)
WALL_RGBA = (0.3, 0.26, 0.2, 1.0)  # OGBench's walls are white, which from above is lost on the white background
FOVY_DEG = 45.0  # MuJoCo's default free-camera field of view


def top_camera(maze_type: str) -> tuple[mujoco.MjvCamera, float]:
    """(a free camera straight down on the maze's centre that sees all of it, rows / cols)."""
    walls = maps.maze_map(maze_type)
    rows, cols = walls.shape
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = ((cols - 1) * maps.MAZE_UNIT / 2 - maps.OFFSET, (rows - 1) * maps.MAZE_UNIT / 2 - maps.OFFSET, 0.0)
    cam.elevation, cam.azimuth = -90.0, 90.0  # x to the right, y up, as in the maze plots
    half_height = rows * maps.MAZE_UNIT / 2 * 1.03
    cam.distance = half_height / math.tan(math.radians(FOVY_DEG / 2))
    return cam, rows / cols


def render(mj_model: mujoco.MjModel, maze_type: str, qpos: np.ndarray, goal_xy: np.ndarray, radius: float,
           width: int = 480) -> tuple[np.ndarray | None, str | None]:
    """((F, H, width, 3) uint8 frames, None) of qpos (F, nq) seen from above with the goal disc at
    goal_xy (2,), H following the maze's aspect (even, for video encoders); or (None, why)."""
    qpos = np.asarray(qpos)
    if qpos.ndim != 2 or qpos.shape[-1] != mj_model.nq:
        raise ValueError(f'qpos must be (frames, {mj_model.nq}), got {qpos.shape}')
    cam, aspect = top_camera(maze_type)
    height = max(2, 2 * round(width * aspect / 2))
    gx, gy = np.asarray(goal_xy, np.float64)[:2]
    disc = (mujoco.mjtGeom.mjGEOM_CYLINDER, (radius, 0.02, 0.0), (gx, gy, 0.03), GOAL_RGBA)
    model = copy.copy(mj_model)  # a picture copy: only the walls' colour changes
    walls = [i for i in range(model.ngeom) if model.geom(i).name.startswith(mjcf.WALL_GEOM_PREFIX)]
    model.geom_rgba[walls] = WALL_RGBA
    return gl.render_qpos(model, mujoco.MjData(model), qpos, cam, height, width, markers=(disc,))

"""Rendering stored qpos with `mujoco.Renderer`, opened only where an OpenGL backend can start.

MUJOCO_GL selects the backend when `mujoco` is imported: egl (GPU machines, and CPUs with Mesa's
EGL), osmesa, or glfw by default. GLFW without a display aborts the whole process instead of
raising, so with no display and no MUJOCO_GL nothing is tried (the CLIs set EGL before mujoco is
imported in that case: `runtime.use_headless_gl`).
"""

from __future__ import annotations

import os
import sys
import warnings

import mujoco
import numpy as np


def open_renderer(model: mujoco.MjModel, height: int, width: int) -> tuple[mujoco.Renderer | None, str | None]:
    """(renderer, None), or (None, why) where no OpenGL backend starts."""
    backend = os.environ.get('MUJOCO_GL', '').lower()
    if backend in ('', 'glfw') and sys.platform.startswith('linux') and not os.environ.get('DISPLAY'):
        return None, "no display for mujoco.Renderer's default GLFW backend; set MUJOCO_GL=egl or osmesa"
    try:
        with warnings.catch_warnings():  # glfw warns before it fails
            warnings.simplefilter('ignore')
            return mujoco.Renderer(model, height, width), None
    except Exception as e:  # noqa: BLE001 - each GL backend fails its own way
        return None, f'no OpenGL backend for mujoco.Renderer ({type(e).__name__}); set MUJOCO_GL=egl or osmesa'


# a marker drawn into the scene of every frame: (mjtGeom type, size (3,), pos (3,), rgba (4,))
Marker = tuple[int, tuple[float, float, float], tuple[float, float, float], tuple[float, float, float, float]]


def _add_marker(scene: mujoco.MjvScene, marker: Marker) -> None:
    kind, size, pos, rgba = marker
    if scene.ngeom >= scene.maxgeom:
        return
    mujoco.mjv_initGeom(scene.geoms[scene.ngeom], kind, np.asarray(size, np.float64), np.asarray(pos, np.float64),
                        np.eye(3).flatten(), np.asarray(rgba, np.float32))
    scene.ngeom += 1


def render_qpos(model: mujoco.MjModel, data: mujoco.MjData, qpos: np.ndarray, camera, height: int, width: int,
                markers: tuple[Marker, ...] = ()) -> tuple[np.ndarray | None, str | None]:
    """((F, height, width, 3) uint8 frames, None): each qpos (F, nq) set into `data` (whose other
    fields, e.g. mocap targets, stay as given), a forward pass, and a picture from `camera` (a
    camera name or an `mujoco.MjvCamera`) with `markers` drawn in; or (None, why) where no backend starts."""
    renderer, why = open_renderer(model, height, width)
    if renderer is None:
        return None, why
    frames = []
    try:
        for q in np.asarray(qpos):
            data.qpos[:] = q
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=camera)
            for m in markers:
                _add_marker(renderer.scene, m)
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    return np.stack(frames), None

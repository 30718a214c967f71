"""Opening a `mujoco.Renderer` only where an OpenGL backend can start.

MUJOCO_GL selects the backend when `mujoco` is imported: egl (GPU machines, and CPUs with Mesa's
EGL), osmesa, or glfw by default. GLFW without a display aborts the whole process instead of
raising, so with no display and no MUJOCO_GL nothing is tried.
"""

from __future__ import annotations

import os
import sys
import warnings

import mujoco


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

"""OGBench's environments in MuJoCo-MJX, one family per file, sharing `core.Env` and `core.EnvState`."""

import contextlib
import io

# mujoco-mjx 3.17 prints "Failed to import warp" at import when its optional Warp backend is
# missing; hgr_mjx never uses that backend, so the first import of MJX happens here, quietly.
with contextlib.redirect_stdout(io.StringIO()):
    from mujoco import mjx  # noqa: F401

"""Process-level JAX settings the entry points share (never applied at import time)."""

from __future__ import annotations

import os
import sys

import jax


# XLA_FLAGS for the CPU backend (they change how XLA emits and schedules CPU code, not the maths; GPU code
# ignores them). The fusion emitters make MJX's kinematics and the cube's step 2-3x slower to run and to
# compile on jaxlib 0.10 (docs/benchmarks.md): off everywhere.
CPU_XLA_FLAGS = ('--xla_cpu_use_fusion_emitters=false',)
# XLA of jaxlib 0.11 no longer has that flag and aborts the process on it (seen on the GPU machine's jax 0.11.2),
# so the flags apply up to jaxlib 0.10 only.
CPU_XLA_FLAGS_UP_TO_JAXLIB = (0, 10)
# With the concurrency-optimised scheduler, XLA's CPU runtime deadlocks on the humanoid's batched MJX step at
# 128 envs (every worker parked, the step never returns; 64 envs run), so a 128-episode humanoid measurement
# or SAC's 128 envs hung on a 2-core CPU. Off for the humanoid expert only: the test suite ran about 2x slower
# without that scheduler.
SERIAL_SCHEDULER = '--xla_cpu_enable_concurrency_optimized_scheduler=false'


def _jaxlib_version() -> tuple[int, ...]:
    """The installed jaxlib's version numbers, read without starting JAX."""
    from importlib.metadata import version

    return tuple(int(p) for p in version('jaxlib').split('.')[:3] if p.isdigit())


def use_cpu_xla_flags(serial_scheduler: bool = False) -> str:
    """Append the `CPU_XLA_FLAGS` (and, if asked, `SERIAL_SCHEDULER`) not yet in $XLA_FLAGS to it, and return
    it; a flag the user set stays as set. XLA reads it once, when JAX starts its backends (the first array),
    so entry points call this first."""
    flags = os.environ.get('XLA_FLAGS', '').split()
    known = _jaxlib_version()[:2] <= CPU_XLA_FLAGS_UP_TO_JAXLIB
    wanted = (CPU_XLA_FLAGS if known else ()) + ((SERIAL_SCHEDULER,) if serial_scheduler else ())
    os.environ['XLA_FLAGS'] = ' '.join(flags + [f for f in wanted if f.split('=')[0] not in
                                                {g.split('=')[0] for g in flags}])
    return os.environ['XLA_FLAGS']


def use_headless_gl() -> str | None:
    """Choose MuJoCo's EGL backend where no display is set and MUJOCO_GL is unset, before mujoco is
    imported (it reads MUJOCO_GL once; its default, GLFW, aborts the process without a display, while
    EGL, also Mesa's on a CPU, starts headless or fails with an error `envs/gl.py` reports). Returns
    the backend in effect (None: mujoco's default)."""
    if ('MUJOCO_GL' not in os.environ and sys.platform.startswith('linux') and not os.environ.get('DISPLAY')
            and 'mujoco' not in sys.modules):
        os.environ['MUJOCO_GL'] = 'egl'
    return os.environ.get('MUJOCO_GL')


def enable_compilation_cache(path: str | None = None) -> str:
    """Turn on JAX's persistent compilation cache ($HGR_MJX_JAX_CACHE or ~/.cache/hgr_mjx/jax)."""
    path = path or os.path.expanduser(os.environ.get('HGR_MJX_JAX_CACHE', os.path.join('~', '.cache', 'hgr_mjx', 'jax')))
    os.makedirs(path, exist_ok=True)
    jax.config.update('jax_compilation_cache_dir', path)
    jax.config.update('jax_persistent_cache_min_compile_time_secs', 1.0)
    jax.config.update('jax_persistent_cache_min_entry_size_bytes', -1)
    return path


MATMUL_PRECISIONS = ('default', 'float32', 'tensorfloat32', 'TF32_TF32_F32', 'BF16_BF16_F32')


def set_matmul_precision(name: str) -> None:
    """JAX's float32 matmul precision for the process: 'default' leaves JAX's choice (full float32
    on the measured H100), the others name a `jax_default_matmul_precision` value or dot algorithm."""
    if name not in MATMUL_PRECISIONS:
        raise ValueError(f'unknown matmul precision {name!r}; valid: {", ".join(MATMUL_PRECISIONS)}')
    jax.config.update('jax_default_matmul_precision', None if name == 'default' else name)


def add_precision_flags(parser) -> None:
    """--matmul-precision and --compute-dtype, as the training benchmarks and experiments take them."""
    parser.add_argument('--matmul-precision', default='default', choices=MATMUL_PRECISIONS,
                        help="JAX's float32 matmul precision (default %(default)s)")
    parser.add_argument('--compute-dtype', default='float32', choices=('float32', 'bfloat16'),
                        help="activations' dtype of every network, pre-training included (default %(default)s)")


def xla_flags() -> str:
    """The process's XLA_FLAGS, to record with every result: flags change kernels and timings, not the maths."""
    return os.environ.get('XLA_FLAGS', '').strip()


def versions() -> dict:
    """Versions and device to record with every result."""
    import mujoco

    import hgr_mjx

    return dict(
        hgr_mjx=hgr_mjx.__version__,
        jax=jax.__version__,
        mujoco=mujoco.__version__,
        device=jax.devices()[0].device_kind,
        platform=jax.devices()[0].platform,
    )

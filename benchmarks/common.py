"""Shared helpers for the benchmarks: timing, result records and the results table."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import jax

from hgr_mjx.agents.nets import COMPUTE_DTYPES
from hgr_mjx.files import write_json
from hgr_mjx.runtime import MATMUL_PRECISIONS, versions, xla_flags

RESULTS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'results')


def git_revision() -> str:
    """$HGR_MJX_GIT_REV when set (device copies carry it), else the repo's HEAD (with '+dirty' when
    the tree has changes), else 'unknown'."""
    if os.environ.get('HGR_MJX_GIT_REV'):
        return os.environ['HGR_MJX_GIT_REV']
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        rev = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=root, capture_output=True, text=True,
                             check=True).stdout.strip()
        dirty = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'], cwd=root,
                               capture_output=True, text=True).stdout.strip()
        return rev + ('+dirty' if dirty else '')
    except (OSError, subprocess.CalledProcessError):
        return 'unknown'


def add_numerics_flags(parser, dtype_help: str = "activations' dtype of every network") -> None:
    """--matmul-precision and --compute-dtype, as every training benchmark takes them."""
    parser.add_argument('--matmul-precision', default='default', choices=MATMUL_PRECISIONS,
                        help="JAX's default matmul precision (default %(default)s)")
    parser.add_argument('--compute-dtype', default='float32', choices=tuple(COMPUTE_DTYPES),
                        help=dtype_help + ' (default %(default)s)')


def int_pairs(parser, values: list[str], flag: str, form: str) -> list[tuple[int, int]]:
    """'A:B' strings as (A, B) integer pairs; anything else is `parser`'s error naming `flag` and `form`."""
    try:
        pairs = [tuple(int(x) for x in v.split(':')) for v in values]
    except ValueError:
        pairs = None
    if pairs is None or any(len(p) != 2 for p in pairs):
        parser.error(f'{flag} takes {form}, got {values}')
    return pairs


def command_line() -> str:
    """The command as a user would type it in the repo root: `python -m benchmarks.<name> ...`,
    with the device's $OUT folder written as $OUT and no machine paths."""
    script = os.path.splitext(os.path.basename(sys.argv[0]))[0]
    args = sys.argv[1:]
    out = os.environ.get('OUT')
    if out:
        args = [a.replace(out, '$OUT') for a in args]
    return ' '.join(['python', '-m', f'benchmarks.{script}'] + args)


def timed(fn, *args):
    """(result, seconds) of fn(*args), blocking on the result."""
    start = time.perf_counter()
    out = fn(*args)
    jax.block_until_ready(out)
    return out, time.perf_counter() - start


def lower_and_compile(jitted, *args) -> tuple[object, object, float]:
    """AOT-lower and compile `jitted` for these arguments; returns (lowered, compiled, seconds of
    lower + compile). The lowered program serves backend-independent cost analyses."""
    start = time.perf_counter()
    lowered = jitted.lower(*args)
    compiled = lowered.compile()
    return lowered, compiled, time.perf_counter() - start


def compile_seconds(jitted, *args) -> tuple[object, float]:
    """AOT-compile `jitted` for these arguments; returns (compiled, seconds of lower + compile)."""
    _, compiled, seconds = lower_and_compile(jitted, *args)
    return compiled, seconds


def write_result(name: str, rows: list[dict], extra: dict | None = None, out_dir: str | None = None) -> str:
    """Write benchmarks/results/{name}.json (or into out_dir) with device, command and revision."""
    record = dict(
        benchmark=name,
        command=command_line(),
        git_revision=git_revision(),
        time_utc=time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime()),
        versions=versions(),
        xla_flags=xla_flags(),
        rows=rows,
    )
    record.update(extra or {})
    out_dir = out_dir or RESULTS_DIR
    os.makedirs(out_dir, exist_ok=True)
    device = record['versions']['device'].replace(' ', '_')
    path = os.path.join(out_dir, f'{name}_{device}.json')
    write_json(path, record)
    return path


def print_table(rows: list[dict], columns: list[str]) -> None:
    """A plain fixed-width table of `columns` from `rows`."""
    widths = [max(len(c), *(len(_fmt(r.get(c))) for r in rows)) for c in columns]
    print('  '.join(c.ljust(w) for c, w in zip(columns, widths)))
    for r in rows:
        print('  '.join(_fmt(r.get(c)).ljust(w) for c, w in zip(columns, widths)))


def _fmt(v) -> str:
    if isinstance(v, float):
        return f'{v:,.1f}' if abs(v) >= 10 else f'{v:.3g}'
    if isinstance(v, int):
        return f'{v:,}'
    return str(v)

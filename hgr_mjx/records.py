"""Result records for `benchmarks/` and `experiments/`: timing, the JSON record with device, command
and revision, a printed table, and the label that says what protocol a success number used."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import jax

from hgr_mjx.files import write_json
from hgr_mjx.runtime import versions, xla_flags

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS_DIR = os.path.join(REPO_ROOT, 'benchmarks', 'results')  # in a checkout of the repository


def git_revision() -> str:
    """$HGR_MJX_GIT_REV when set (copies without .git carry it), else the checkout's HEAD (with
    '+dirty' when tracked files changed), else 'unknown'."""
    if os.environ.get('HGR_MJX_GIT_REV'):
        return os.environ['HGR_MJX_GIT_REV']
    try:
        rev = subprocess.run(['git', 'rev-parse', 'HEAD'], cwd=REPO_ROOT, capture_output=True, text=True,
                             check=True).stdout.strip()
        dirty = subprocess.run(['git', 'status', '--porcelain', '--untracked-files=no'], cwd=REPO_ROOT,
                               capture_output=True, text=True).stdout.strip()
        return rev + ('+dirty' if dirty else '')
    except (OSError, subprocess.CalledProcessError):
        return 'unknown'


def command_line() -> str:
    """The command as typed in the repo root, `python -m <package>.<script> ...`, with $OUT for the
    value of the OUT variable and no machine paths."""
    path = os.path.abspath(sys.argv[0])
    package = os.path.basename(os.path.dirname(path))
    script = os.path.splitext(os.path.basename(path))[0]
    args = sys.argv[1:]
    out = os.environ.get('OUT')
    if out:
        args = [a.replace(out, '$OUT') for a in args]
    return ' '.join(['python', '-m', f'{package}.{script}'] + args)


def timed(fn, *args):
    """(result, seconds) of fn(*args), blocking on the result."""
    start = time.perf_counter()
    out = fn(*args)
    jax.block_until_ready(out)
    return out, time.perf_counter() - start


def compile_seconds(jitted, *args) -> tuple[object, float]:
    """AOT-compile `jitted` for these arguments; returns (compiled, seconds of lower + compile)."""
    start = time.perf_counter()
    compiled = jitted.lower(*args).compile()
    return compiled, time.perf_counter() - start


def write_result(name: str, rows: list[dict], extra: dict | None = None, out_dir: str | None = None) -> str:
    """Write {out_dir or benchmarks/results}/{name}_{device}.json with the device, command and revision."""
    record = dict(benchmark=name, command=command_line(), git_revision=git_revision(),
                  time_utc=time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime()), versions=versions(),
                  xla_flags=xla_flags(), rows=rows)
    record.update(extra or {})
    device = record['versions']['device'].replace(' ', '_')
    path = os.path.join(out_dir or RESULTS_DIR, f'{name}_{device}.json')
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


def steps_label(n: int) -> str:
    """A step count as written in labels: 1M, 100k, 40."""
    return f'{n // 1_000_000}M' if n >= 1_000_000 and n % 1_000_000 == 0 else (
        f'{n // 1000}k' if n >= 1000 and n % 1000 == 0 else str(n))


def protocol_label(steps: int, seeds: int, report_steps, eval_episodes: int, compute_dtype: str) -> str:
    """What a success number is, e.g. '100k steps, 4 seeds, report at 100k, 50 ep./task, float32'.
    OGBench's protocol is '1M steps, 8 seeds, report at 800k/900k/1M, 50 ep./task, float32'."""
    report = '/'.join(steps_label(s) for s in report_steps)
    return (f'{steps_label(steps)} steps, {seeds} seed{"s" if seeds != 1 else ""}, report at {report}, '
            f'{eval_episodes} ep./task, {compute_dtype}')

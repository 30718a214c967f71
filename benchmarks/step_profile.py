"""Where a training step's device time goes: a profiler trace of one agent's fused scan, summed by kernel.

Runs `--scan-steps` updates (as in `train_throughput.py`, seeds vmapped) under `jax.profiler.trace`,
reads the trace back with `jax.profiler.ProfileData`, and sums the device events by name. Prints
the top kernels with their share of device time and calls per step, plus the device-busy
fraction of the wall time (low = launch-bound, high = kernel-bound), and the kernels binned by
duration: many short kernels in a row bound a step by their count, not their work. It also sums
them by the agent's named pass (`benchmarks/hlo_scopes.py`: forward and backward of each network
pass, sampling, the optimiser), through the compiled program's metadata.

  python -m benchmarks.step_profile --agent hiql --seeds 4
"""

from __future__ import annotations

import argparse
import collections
import glob
import os
import tempfile
import time

import jax

from benchmarks import hlo_scopes
from benchmarks.common import add_numerics_flags, write_result
from benchmarks.train_throughput import critical_path_ops, loop_body, random_walk_dataset
from hgr_mjx import pipeline
from hgr_mjx.agents import registry
from hgr_mjx.runtime import set_matmul_precision


DURATION_BINS_US = (3, 10, 30, 100, float('inf'))  # upper edges of the kernel-duration bins
# kernel kinds by name, first match wins: library GEMMs (cuBLAS's nvjet too) and Triton ones, XLA's
# reduction ("input") and elementwise ("loop") fusions, concatenations, copies and transposes
KINDS = (('gemm', ('gemm', 'xmma', 'cutlass', 'cublas', 'nvjet', 'dot')), ('reduction', ('input_', 'reduce')),
         ('concatenate', ('concatenate',)), ('copy_transpose', ('copy', 'transpose')),
         ('elementwise', ('loop_',)))


def kernel_kind(name: str) -> str:
    low = name.lower()
    return next((kind for kind, keys in KINDS if any(k in low for k in keys)), 'other')


def duration_bin(duration_ns: int) -> str:
    edge = next(e for e in DURATION_BINS_US if duration_ns < 1e3 * e)
    return f'under_{edge:g}us' if edge != float('inf') else f'over_{DURATION_BINS_US[-2]:g}us'


def grouped(events, group) -> tuple[collections.Counter, collections.Counter]:
    """(summed ns, event count) of each group(name, duration) of the (name, ns) events."""
    ns, count = collections.Counter(), collections.Counter()
    for name, dur in events:
        g = group(name, dur)
        ns[g] += dur
        count[g] += 1
    return ns, count


def per_step(events, group, steps: int) -> dict:
    """Kernels and microseconds per step of each group(name, duration) of the events, largest first."""
    ns, count = grouped(events, group)
    return {g: dict(kernels_per_step=round(count[g] / steps, 1), us_per_step=round(t / 1e3 / steps, 1))
            for g, t in ns.most_common()}


def device_events(trace_dir: str):
    """(kernel name, duration in ns, HLO instruction or None) of every kernel on a GPU stream of
    the trace in `trace_dir`; the instruction is the event's `hlo_op` stat, where XLA set one."""
    from jax.profiler import ProfileData

    paths = glob.glob(os.path.join(trace_dir, '**', '*.xplane.pb'), recursive=True)
    if not paths:
        raise FileNotFoundError(f'no .xplane.pb under {trace_dir}')
    data = ProfileData.from_file(paths[0])
    for plane in data.planes:
        if not plane.name.startswith('/device:GPU'):
            continue
        for line in plane.lines:
            events = [(ev.name, ev.duration_ns, dict(ev.stats).get('hlo_op')) for ev in line.events]
            print(f'  trace line {plane.name} / {line.name}: {len(events)} events, '
                  f'{sum(e[1] for e in events) / 1e6:.1f} ms')
            if 'stream' not in line.name.lower() or 'memcpy' in line.name.lower():
                continue
            yield from events


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--agent', default='hiql')
    p.add_argument('--seeds', type=int, default=4)
    p.add_argument('--scan-steps', type=int, default=100)
    p.add_argument('--top', type=int, default=25)
    add_numerics_flags(p)
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()
    set_matmul_precision(args.matmul_precision)

    ds = random_walk_dataset(1000, 1001, 2, 2)
    dtype = dict(compute_dtype=args.compute_dtype)
    spec = registry.make_agent(args.agent, dtype, dtype if args.agent == 'hiql-contrastive' else None)
    init = lambda k: spec.module.init(k, 2, 2, spec.config)  # noqa: E731
    cfg, train_ds = pipeline.training_inputs(spec, init(jax.random.PRNGKey(0)).params, ds)
    state = jax.vmap(init)(jax.random.split(jax.random.PRNGKey(0), args.seeds))
    fn = jax.jit(jax.vmap(lambda s, d: registry.train_steps(spec.module, cfg, s, d, args.scan_steps),
                          in_axes=(0, None)))
    compiled = fn.lower(state, train_ds).compile()
    hlo_text = compiled.as_text()
    scopes = hlo_scopes.instruction_scopes(hlo_text)
    jax.block_until_ready(compiled(state, train_ds))  # warm up
    trace_dir = tempfile.mkdtemp(prefix='hgr_mjx_trace_')
    with jax.profiler.trace(trace_dir):
        start = time.perf_counter()
        jax.block_until_ready(compiled(state, train_ds))
        wall = time.perf_counter() - start
    kernels = list(device_events(trace_dir))
    events = [(name, dur) for name, dur, _ in kernels]
    totals, counts = grouped(events, lambda name, dur: name)
    busy = sum(totals.values()) / 1e9
    rows = [dict(kernel=name[:90], share=round(ns / max(sum(totals.values()), 1), 4),
                 us_per_step=round(ns / 1e3 / args.scan_steps, 2), calls_per_step=round(counts[name] / args.scan_steps, 2))
            for name, ns in totals.most_common(args.top)]
    summary = dict(agent=args.agent, seeds=args.seeds, matmul_precision=args.matmul_precision,
                   compute_dtype=args.compute_dtype,
                   duration_bins=per_step(events, lambda name, dur: duration_bin(dur), args.scan_steps),
                   kinds=per_step(events, lambda name, dur: kernel_kind(name), args.scan_steps),
                   scopes=per_step([(op or name, dur) for name, dur, op in kernels],
                                   lambda inst, dur: hlo_scopes.scope_key(inst, scopes), args.scan_steps),
                   wall_ms_per_step=round(1e3 * wall / args.scan_steps, 3),
                   device_busy_ms_per_step=round(1e3 * busy / args.scan_steps, 3),
                   kernels_per_step=round(sum(counts.values()) / args.scan_steps, 1),
                   critical_path_ops=critical_path_ops(loop_body(hlo_text)))
    print(summary)
    for r in rows:
        print(f'{r["share"]:7.2%} {r["us_per_step"]:9.2f} us/step {r["calls_per_step"]:6.2f}x  {r["kernel"]}')
    print(f'{"scope/direction":28s} {"kernels":>8s} {"us/step":>8s}')
    for k, v in summary['scopes'].items():
        print(f'{k:28s} {v["kernels_per_step"]:8.1f} {v["us_per_step"]:8.1f}')
    suffix = '' if args.compute_dtype == 'float32' else f'_{args.compute_dtype}'
    write_result(f'step_profile_{args.agent}_s{args.seeds}{suffix}', rows, extra=summary, out_dir=args.out)


if __name__ == '__main__':
    main()

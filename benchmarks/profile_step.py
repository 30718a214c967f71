"""Where a training step's time goes (issue 56): one traced chunk of `pipeline.train_steps`, summarised.

Builds the step as `benchmarks.train_throughput` does (an agent at OGBench's sizes, `--seeds` vmapped
states, the synthetic random walk), compiles it, warms it up, then runs one chunk of `--scan-steps`
updates under `jax.profiler.trace` and reads the Perfetto trace it writes. Reported per update:
  * the device kernels, their count and time by kind (matmul, fusion/elementwise, reduction, copy,
    other), and the 15 costliest kernels;
  * the time the device streams are busy (the union of kernel intervals) against the chunk's wall
    time, and so the gaps between kernels;
  * XLA's FLOP and byte counts of the step against that time: the achieved TFLOP/s and GB/s, and
    the floors that `--peak-tflops` and `--peak-gbps` give (defaults: an H100's bf16 dense matmul rate
    as issue 56 takes it, and its HBM3 bandwidth).
On a CPU the trace holds no device kernels; the record says so (a check of the script, not a profile).

With `--env NAME` it profiles an env's step instead (issue 52): `--env-steps` vmapped steps of `--batch`
lanes under uniform random actions, from reset states (the reset is compiled and run apart, untraced),
reported per env step as above (`kernels_per_update` is then per env step). A count of kernels per step
that stays put while the batch grows, with the busy share of the wall time low, says the step is bound
by launches, not by the work of its lanes.

  python -m benchmarks.profile_step --agent hiql --seeds 4 --obs-dim 29 --act-dim 8 --compute-dtype bfloat16
  python -m benchmarks.profile_step --env cube-single-v0 --batch 1024 --env-steps 4
"""

from __future__ import annotations

import argparse
import glob
import gzip
import json
import os
import tempfile
import time

import jax
import jax.numpy as jnp

from benchmarks.train_throughput import gflops_per_step, random_walk_dataset, trainer
from hgr_mjx import pipeline
from hgr_mjx.envs.registry import contact_slots, make_env, solver_limits
from hgr_mjx.argtypes import positive_int
from hgr_mjx.records import print_table, write_result
from hgr_mjx.runtime import add_precision_flags, set_matmul_precision

# kernel-name fragments, first match wins (cuBLAS/cuDNN/CUTLASS GEMMs, XLA's own fusions, NCCL-free copies)
KINDS = (('matmul', ('gemm', 'cublas', 'cutlass', 'xmma', 'nvjet', 'wgmma', 'matmul', 'dot')),
         ('copy', ('memcpy', 'memset', 'copy')),
         ('reduction', ('reduce', 'reduction', 'scatter', 'sort')),
         ('fusion', ('fusion', 'loop_', 'input_', 'elementwise', 'transpose', 'concatenate', 'slice', 'broadcast')))


def kernel_kind(name: str) -> str:
    low = name.lower()
    for kind, marks in KINDS:
        if any(m in low for m in marks):
            return kind
    return 'other'


def device_kernels(trace: dict) -> list[dict]:
    """The complete ('X') events on GPU streams: processes named like '/device:GPU:0', threads named
    'Stream ...' where the trace names its threads (xprof's derived lanes, 'XLA Ops' and the like, repeat
    the kernels and are left out)."""
    events = trace.get('traceEvents', trace) if isinstance(trace, dict) else trace
    procs, threads = {}, {}
    for e in events:
        if e.get('ph') == 'M' and e.get('name') == 'process_name':
            procs[e['pid']] = e.get('args', {}).get('name', '')
        elif e.get('ph') == 'M' and e.get('name') == 'thread_name':
            threads[(e['pid'], e.get('tid'))] = e.get('args', {}).get('name', '')
    gpu = {pid for pid, name in procs.items() if 'gpu' in name.lower()}
    out = []
    for e in events:
        if e.get('ph') != 'X' or e.get('pid') not in gpu or 'dur' not in e:
            continue
        lane = threads.get((e['pid'], e.get('tid')))
        if lane is not None and not lane.lower().startswith('stream'):
            continue
        out.append(e)
    return out


def busy_us(kernels: list[dict]) -> float:
    """Microseconds during which at least one kernel runs (the union of their intervals)."""
    total, end = 0.0, None
    for start, stop in sorted((float(k['ts']), float(k['ts']) + float(k['dur'])) for k in kernels):
        if end is None or start > end:
            total += stop - start
            end = stop
        elif stop > end:
            total += stop - end
            end = stop
    return total


def summarize(kernels: list[dict], updates: int, wall_s: float) -> dict:
    """Per-update kernel counts and times by kind, busy time against wall time, the costliest kernels."""
    by_kind, by_name = {}, {}
    for k in kernels:
        kind = kernel_kind(k['name'])
        n, t = by_kind.get(kind, (0, 0.0))
        by_kind[kind] = (n + 1, t + float(k['dur']))
        n, t = by_name.get(k['name'], (0, 0.0))
        by_name[k['name']] = (n + 1, t + float(k['dur']))
    kernel_us = sum(t for _, t in by_kind.values())
    busy = busy_us(kernels)
    span_us = (max(float(k['ts']) + float(k['dur']) for k in kernels) - min(float(k['ts']) for k in kernels)
               if kernels else 0.0)
    wall_us = wall_s * 1e6
    return dict(
        kernels=len(kernels), kernels_per_update=round(len(kernels) / updates, 1),
        kernel_ms_per_update=round(kernel_us / updates / 1e3, 4), busy_ms_per_update=round(busy / updates / 1e3, 4),
        wall_ms_per_update=round(wall_us / updates / 1e3, 4),
        busy_share_of_wall=round(busy / wall_us, 3) if wall_us else None,
        gap_ms_per_update=round((span_us - busy) / updates / 1e3, 4),
        by_kind={kind: dict(kernels_per_update=round(n / updates, 1), ms_per_update=round(t / updates / 1e3, 4),
                            share=round(t / kernel_us, 3) if kernel_us else None)
                 for kind, (n, t) in sorted(by_kind.items(), key=lambda kv: -kv[1][1])},
        top_kernels=[dict(name=name[:120], kind=kernel_kind(name), calls_per_update=round(n / updates, 2),
                          ms_per_update=round(t / updates / 1e3, 4))
                     for name, (n, t) in sorted(by_name.items(), key=lambda kv: -kv[1][1])[:15]])


def read_trace(trace_dir: str) -> dict:
    """The newest perfetto_trace.json.gz under trace_dir (what jax.profiler.trace writes)."""
    found = sorted(glob.glob(os.path.join(trace_dir, '**', 'perfetto_trace.json.gz'), recursive=True),
                   key=os.path.getmtime)
    if not found:
        raise FileNotFoundError(f'no perfetto_trace.json.gz under {trace_dir}')
    with gzip.open(found[-1], 'rt') as f:
        return json.load(f)


def bytes_per_step(lowered) -> float | None:
    cost = lowered.cost_analysis()
    cost = cost[0] if isinstance(cost, (list, tuple)) and cost else cost
    b = (cost or {}).get('bytes accessed')
    return None if b is None else float(b)


def traced(compiled, args: tuple, trace_dir: str):
    """(result, wall seconds, device kernels) of one call of `compiled` under `jax.profiler.trace`."""
    with jax.profiler.trace(trace_dir, create_perfetto_trace=True):
        start = time.perf_counter()
        out = jax.block_until_ready(compiled(*args))
        wall = time.perf_counter() - start
    return out, wall, device_kernels(read_trace(trace_dir))


def profile_env(args) -> dict:
    """The `--env` mode (module docstring): one row."""
    env = make_env(args.env)
    lanes = jnp.arange(args.batch)
    state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), args.batch),
                                         lanes % env.num_tasks + 1)

    def run(state, key):
        def body(s, k):
            a = jax.random.uniform(k, (args.batch, env.action_size), minval=-1.0, maxval=1.0)
            return jax.vmap(env.step)(s, a), None

        return jax.lax.scan(body, state, jax.random.split(key, args.env_steps))[0]

    key = jax.random.PRNGKey(1)
    start = time.perf_counter()
    compiled = jax.jit(run).lower(state, key).compile()
    compile_s = time.perf_counter() - start
    jax.block_until_ready(compiled(state, key))  # warm-up, from the same states
    _, wall, kernels = traced(compiled, (state, key), args.trace_dir or tempfile.mkdtemp(prefix='hgr_mjx_trace_'))
    return dict(env=args.env, batch=args.batch, env_steps=args.env_steps, solver=solver_limits(env),
                contact_slots=contact_slots(env), compile_s=round(compile_s, 1),
                env_steps_per_s=round(args.batch * args.env_steps / wall, 1),
                **summarize(kernels, args.env_steps, wall),
                note=None if kernels else 'no device kernels in the trace (no GPU): a check of the script only')


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--agent', default='hiql', help='agent to profile (a registry name, or contrastive)')
    p.add_argument('--obs-dim', type=int, default=29, help='observation size (2 = PointMaze, 29 = AntMaze)')
    p.add_argument('--act-dim', type=int, default=8, help='action size')
    p.add_argument('--seeds', type=int, default=4, help='vmapped agent states')
    p.add_argument('--scan-steps', type=int, default=200, help='updates in the traced chunk')
    p.add_argument('--episodes', type=int, default=1000, help='episodes of 1001 rows in the synthetic dataset')
    p.add_argument('--small', action='store_true', help='tiny networks and batch (a CPU check, not a profile)')
    p.add_argument('--peak-tflops', type=float, default=600.0, help='the device\'s matmul rate for the FLOP floor')
    p.add_argument('--peak-gbps', type=float, default=3350.0, help='the device\'s memory bandwidth for the byte floor')
    p.add_argument('--trace-dir', default=None, help='where the trace goes (default: a temporary folder)')
    p.add_argument('--env', default=None,
                   help='profile this env\'s step instead of a training step (an env name, e.g. cube-single-v0)')
    p.add_argument('--batch', type=positive_int, default=1024, help='with --env: lanes (default %(default)s)')
    p.add_argument('--env-steps', type=positive_int, default=4,
                   help='with --env: env steps in the traced rollout (default %(default)s)')
    add_precision_flags(p)
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args(argv)
    set_matmul_precision(args.matmul_precision)
    if args.env:
        row = profile_env(args)
        write_result(f'profile_step_env_{args.env}', [row], out_dir=args.out)
        print_table([row], ['env', 'batch', 'env_steps_per_s', 'kernels_per_update', 'busy_ms_per_update',
                            'wall_ms_per_update', 'gap_ms_per_update', 'busy_share_of_wall'])
        return
    from benchmarks.train_throughput import SMALL

    overrides = {**(SMALL if args.small else {}), 'compute_dtype': args.compute_dtype}
    ds = random_walk_dataset(args.episodes, 1001, args.obs_dim, args.act_dim)
    module, cfg, init = trainer(args.agent, overrides, args.obs_dim, args.act_dim)
    state = jax.vmap(init)(jax.random.split(jax.random.PRNGKey(0), args.seeds))
    fn = jax.jit(jax.vmap(lambda s, d: pipeline.train_steps(module, cfg, s, d, args.scan_steps), in_axes=(0, None)),
                 donate_argnums=(0,))
    lowered = fn.lower(state, ds)
    compiled = lowered.compile()
    state, _ = jax.block_until_ready(compiled(state, ds))  # warm-up
    trace_dir = args.trace_dir or tempfile.mkdtemp(prefix='hgr_mjx_trace_')
    (state, _), wall, kernels = traced(compiled, (state, ds), trace_dir)
    summary = summarize(kernels, args.scan_steps, wall)
    gflops, nbytes = gflops_per_step(lowered), bytes_per_step(lowered)
    step_s = wall / args.scan_steps
    row = dict(agent=args.agent, seeds=args.seeds, batch=cfg.batch_size, compute_dtype=args.compute_dtype,
               matmul_precision=args.matmul_precision, steps_per_s=round(1 / step_s, 1),
               gflops_per_step=gflops, gbytes_per_step=None if nbytes is None else round(nbytes / 1e9, 3),
               achieved_tflops=None if gflops is None else round(gflops / step_s / 1e3, 2),
               achieved_gbps=None if nbytes is None else round(nbytes / step_s / 1e9, 1),
               flop_floor_ms=None if gflops is None else round(gflops / args.peak_tflops, 4),
               byte_floor_ms=None if nbytes is None else round(nbytes / args.peak_gbps / 1e6, 4),
               peak_tflops=args.peak_tflops, peak_gbps=args.peak_gbps, **summary,
               note=None if kernels else 'no device kernels in the trace (no GPU): a check of the script only')
    write_result(f'profile_step_{args.agent}', [row], out_dir=args.out)
    print_table([row], ['agent', 'seeds', 'steps_per_s', 'kernels_per_update', 'kernel_ms_per_update',
                        'busy_ms_per_update', 'wall_ms_per_update', 'gap_ms_per_update', 'achieved_tflops',
                        'flop_floor_ms', 'byte_floor_ms'])
    if kernels:
        print()
        print_table([dict(kind=k, **v) for k, v in row['by_kind'].items()],
                    ['kind', 'kernels_per_update', 'ms_per_update', 'share'])


if __name__ == '__main__':
    main()

"""Gradient steps/s of each agent at OGBench's sizes (512x3 networks, batch 1024), sampling on device.

Each timed call is one jitted `lax.scan` of `--scan-steps` updates (sample a batch from the
on-device Dataset, update), with the dataset passed as an argument. The dataset is a synthetic
random walk in OGBench's layout (1000 episodes x 1001 rows); its observation size is
`--obs-dim` (2 = PointMaze, 29 = AntMaze). Compile time is reported apart from steady state,
and so is the peak device memory where the backend reports it. `gflops_per_step` is XLA's
count of the step's floating-point work and `achieved_tflops` that work per second: set beside
the device's peak, they bound how fast the step could ever run. `--seeds 1 4 8` times the same
scan vmapped over independent agent states (seeds side by side, as the runs train them).

  python benchmarks/train_throughput.py --agents gcbc gcivl hiql hiql-contrastive contrastive
"""

from __future__ import annotations

import argparse
import re

import jax
import numpy as np
import optax

from benchmarks.common import add_numerics_flags, lower_and_compile, print_table, timed, write_result
from hgr_mjx import pipeline
from hgr_mjx.agents import common, contrastive, registry
from hgr_mjx.data.dataset import compact
from hgr_mjx.runtime import set_matmul_precision


def random_walk_dataset(episodes: int, length: int, obs_dim: int, act_dim: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    steps = rng.normal(size=(episodes, length, obs_dim)).astype(np.float32) * 0.1
    obs = np.cumsum(steps, axis=1).reshape(-1, obs_dim)
    terminals = np.zeros((episodes, length), bool)
    terminals[:, -1] = True
    return compact(dict(observations=obs, actions=rng.uniform(-1, 1, (episodes * length, act_dim)).astype(np.float32),
                        terminals=terminals.reshape(-1)))


LAUNCHED_OPS = (' fusion(', ' custom-call(', ' dot(', ' convolution(', ' sort(')


def hlo_computations(text: str) -> dict[str, str]:
    """Name -> body text of every computation in an HLO module's text."""
    comps, name, lines = {}, None, []
    for line in text.splitlines():
        head = re.match(r'^(?:ENTRY )?%?([\w.\-]+) .*\{$', line)
        if head and name is None:
            name, lines = head.group(1), []
        elif line == '}' and name is not None:
            comps[name], name = '\n'.join(lines), None
        elif name is not None:
            lines.append(line)
    return comps


def loop_body(text: str) -> str:
    """The body text of a compiled program's loop with the most launched ops (the scan over
    updates), or of its busiest computation where it has no loop; what `launched_ops` and
    `critical_path_ops` count."""
    comps = hlo_computations(text)
    bodies = [comps[b] for b in re.findall(r'body=%?([\w.\-]+)', '\n'.join(comps.values())) if b in comps]
    return max(bodies or list(comps.values()), key=launched_ops, default='')


def launched_ops(body: str) -> int:
    """Kernels per training step, roughly: fusions, library calls (GEMMs) and unfused ops in the
    compiled program's busiest loop body (`loop_body`: the scan over updates; with last-step
    metrics the final update runs outside it; XLA inlines a one-trip loop, so time at least 3 steps
    then). On a GPU every one is a kernel launch, so at small sizes this count, not FLOPs, sets the
    step time."""
    return sum(body.count(op) for op in LAUNCHED_OPS)


_BODY_INSTRUCTION = re.compile(r'^\s*(?:ROOT\s+)?%?([\w.\-]+)\s*=\s*.*?\s([\w\-]+)\((.*)$')


def critical_path_ops(body: str) -> int:
    """Launched ops on the longest chain of data dependencies through a loop body (`loop_body`).

    Beside `launched_ops` it bounds what running independent kernels side by side could gain
    (XLA's command buffers in CONCURRENT scheduling, say): a step of many small kernels that the
    GPU runs one after another takes about (launched ops) x (per-kernel latency); overlapped, it
    could approach (critical path) x (per-kernel latency).
    """
    depth = {}
    for line in body.splitlines():
        m = _BODY_INSTRUCTION.match(line)
        if not m:
            continue
        name, op, rest = m.groups()
        level, end = 1, 0
        while end < len(rest) and level:  # the operand list ends at the matching parenthesis
            level += {'(': 1, ')': -1}.get(rest[end], 0)
            end += 1
        operands = re.findall(r'%([\w.\-]+)', rest[:end])
        launched = f' {op}(' in LAUNCHED_OPS
        depth[name] = int(launched) + max((depth.get(o, 0) for o in operands), default=0)
    return max(depth.values(), default=0)


def gflops_per_step(lowered, steps_counted: int = 1) -> float | None:
    """Model GFLOPs of one training step (every seed): XLA's cost analysis of the lowered (not yet
    optimised) scan, which counts the loop body once, divided by `steps_counted` (2 with
    last-step metrics: the loop body and the final update after it). The lowered program is the
    same on every backend; a compiled GPU program hides GEMMs inside library calls and fusions
    that the count misses. None where no cost analysis is given."""
    cost = lowered.cost_analysis()
    cost = cost[0] if isinstance(cost, (list, tuple)) and cost else cost
    flops = (cost or {}).get('flops')
    return None if flops is None else round(flops / steps_counted / 1e9, 2)


def peak_memory_gb() -> float | None:
    stats = jax.devices()[0].memory_stats() or {}
    peak = stats.get('peak_bytes_in_use')
    return None if peak is None else round(peak / 2**30, 3)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--agents', nargs='+', default=['gcbc', 'gcivl', 'hiql', 'hiql-contrastive', 'contrastive'])
    p.add_argument('--obs-dim', type=int, default=2)
    p.add_argument('--act-dim', type=int, default=2)
    p.add_argument('--scan-steps', type=int, default=1000)
    p.add_argument('--seeds', nargs='+', type=int, default=[1], help='seed counts to time (vmapped states)')
    p.add_argument('--repeats', type=int, default=3)
    p.add_argument('--episodes', type=int, default=1000)
    p.add_argument('--small', action='store_true', help='tiny networks and batch (CPU smoke run)')
    p.add_argument('--metrics', default='last', choices=registry.METRICS_MODES,
                   help="'last': only each scan's last update computes metrics (the runs' default); "
                        "'mean': every update does, averaged")
    p.add_argument('--optimizer', default='adam', choices=('adam', 'flat-adam'),
                   help="'flat-adam' is an A/B experiment: Adam over the parameters concatenated into one "
                        "vector (optax.flatten), swapped in for this process before tracing; same arithmetic")
    add_numerics_flags(p)
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()
    set_matmul_precision(args.matmul_precision)
    if args.optimizer == 'flat-adam':
        common.OPTIMIZER = optax.flatten(common.OPTIMIZER)

    ds = random_walk_dataset(args.episodes, 1001, args.obs_dim, args.act_dim)
    dtype = dict(compute_dtype=args.compute_dtype)
    small = dict(actor_hidden_dims=(32, 32), value_hidden_dims=(32, 32), batch_size=64, **dtype)
    small_pre = dict(hidden_dims=(32, 32), batch_size=64, **dtype)
    rows = []
    for name in args.agents:
        if name == 'contrastive':
            module, cfg = contrastive, contrastive.Config(**(small_pre if args.small else dtype))
            init = lambda k: contrastive.init(k, args.obs_dim, cfg)  # noqa: E731
        else:
            over = small if args.small else dtype
            if name == 'gcbc':
                over = {k: v for k, v in over.items() if k != 'value_hidden_dims'}
            pre = (small_pre if args.small else dtype) if name == 'hiql-contrastive' else None
            spec = registry.make_agent(name, over, pre)
            module, cfg = spec.module, spec.config
            init = lambda k: module.init(k, args.obs_dim, args.act_dim, cfg)  # noqa: E731
            # what the runs train on (hiql-contrastive: the frozen encoders' precomputed codes)
            cfg, train_ds = pipeline.training_inputs(spec, init(jax.random.PRNGKey(0)).params, ds)
        for seeds in args.seeds:
            state = jax.vmap(init)(jax.random.split(jax.random.PRNGKey(0), seeds))
            data = ds if name == 'contrastive' else train_ds
            steps = jax.vmap(lambda s, d: registry.train_steps(module, cfg, s, d, args.scan_steps, args.metrics), in_axes=(0, None))
            fn = jax.jit(steps, donate_argnums=(0,))
            lowered, compiled, c_s = lower_and_compile(fn, state, data)
            gflops = gflops_per_step(lowered, 2 if args.metrics == 'last' and args.scan_steps > 1 else 1)
            (state, metrics), _ = timed(compiled, state, data)  # warm-up
            best = float('inf')
            for _ in range(args.repeats):
                (state, metrics), dt = timed(compiled, state, data)
                best = min(best, dt)
            body = loop_body(compiled.as_text())
            count = sum(x.size for x in jax.tree_util.tree_leaves(state.params)) // seeds
            row = dict(agent=name, metrics=args.metrics, optimizer=args.optimizer, matmul_precision=args.matmul_precision, compute_dtype=args.compute_dtype, obs_dim=args.obs_dim, batch=cfg.batch_size, seeds=seeds, params=int(count),
                       compile_s=round(c_s, 2), kernels=launched_ops(body),
                       critical_path=critical_path_ops(body), steps_per_s=round(args.scan_steps / best, 1),
                       seed_steps_per_s=round(seeds * args.scan_steps / best, 1),
                       minutes_per_1m_steps=round(1e6 * best / args.scan_steps / 60, 2), gflops_per_step=gflops,
                       achieved_tflops=None if gflops is None else round(gflops * args.scan_steps / best / 1e3, 1),
                       peak_mem_gb=peak_memory_gb(),
                       finite=bool(all(np.all(np.isfinite(np.asarray(v))) for v in metrics.values())))
            rows.append(row)
            print(row, flush=True)
            write_result('train_throughput', rows, out_dir=args.out)
    print()
    print_table(rows, ['agent', 'metrics', 'optimizer', 'matmul_precision', 'compute_dtype', 'seeds', 'params', 'compile_s', 'kernels', 'critical_path', 'steps_per_s', 'seed_steps_per_s', 'minutes_per_1m_steps',
                       'gflops_per_step', 'achieved_tflops', 'peak_mem_gb'])


if __name__ == '__main__':
    main()

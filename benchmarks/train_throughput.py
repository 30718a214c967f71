"""Gradient steps/s of each agent at OGBench's sizes (512x3 networks, batch 1024), sampling on device.

Each timed call is one jitted `pipeline.train_steps` scan of `--scan-steps` updates (sample a batch
from the on-device Dataset, update), with the dataset passed as an argument, vmapped over
`--seeds` independent agent states as the runs train them. The dataset is a synthetic random walk
in OGBench's layout (1000 episodes x 1001 rows) of observation size `--obs-dim` (2 = PointMaze,
29 = AntMaze). Compile time is reported apart from steady state (best of `--repeats`), with the
peak device memory where the backend reports it and XLA's count of the step's FLOPs.
`contrastive` is hiql-contrastive's pre-training step alone.

  python -m benchmarks.train_throughput --agents gcbc gcivl hiql hiql-contrastive contrastive --seeds 1 4
  python -m benchmarks.train_throughput --agents hiql gciql qrl crl --seeds 4 --obs-dim 29 --act-dim 8
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np

from hgr_mjx import pipeline
from hgr_mjx.agents import registry
from hgr_mjx.data.dataset import compact
from hgr_mjx.records import print_table, timed, write_result
from hgr_mjx.runtime import add_precision_flags, set_matmul_precision

SMALL = dict(actor_hidden_dims=(32, 32), value_hidden_dims=(32, 32), batch_size=64, rep_hidden_dims=(32, 32),
             pretrain_batch_size=64)


def random_walk_dataset(episodes: int, length: int, obs_dim: int, act_dim: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    steps = rng.normal(size=(episodes, length, obs_dim)).astype(np.float32) * 0.1
    obs = np.cumsum(steps, axis=1).reshape(-1, obs_dim)
    terminals = np.zeros((episodes, length), bool)
    terminals[:, -1] = True
    return compact(dict(observations=obs, actions=rng.uniform(-1, 1, (episodes * length, act_dim)).astype(np.float32),
                        terminals=terminals.reshape(-1)))


def gflops_per_step(lowered) -> float | None:
    """Model GFLOPs of one training step (every seed): XLA's cost analysis of the lowered scan, which
    counts the loop body once. None where the backend gives no cost analysis."""
    cost = lowered.cost_analysis()
    cost = cost[0] if isinstance(cost, (list, tuple)) and cost else cost
    flops = (cost or {}).get('flops')
    return None if flops is None else round(flops / 1e9, 2)


def peak_memory_gb() -> float | None:
    stats = jax.devices()[0].memory_stats() or {}
    peak = stats.get('peak_bytes_in_use')
    return None if peak is None else round(peak / 2**30, 3)


def trainer(name: str, overrides: dict, obs_dim: int, act_dim: int):
    """(module, config, per-seed init) of an agent, or of `contrastive` pre-training."""
    base = 'hiql-contrastive' if name == 'contrastive' else name
    fields = registry.config_fields(base)
    spec = registry.make_agent(base, {k: v for k, v in overrides.items() if k in fields})
    if name == 'contrastive':
        module, cfg = spec.pretrain
        return module, cfg, lambda k: module.init(k, obs_dim, cfg)
    return spec.module, spec.config, lambda k: spec.module.init(k, obs_dim, act_dim, spec.config)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--agents', nargs='+', default=['gcbc', 'gcivl', 'gciql', 'qrl', 'crl', 'hiql', 'hiql-contrastive', 'contrastive'],
                   help='agents to time (registry names, or contrastive for the pre-training step)')
    p.add_argument('--obs-dim', type=int, default=2, help='observation size (2 = PointMaze, 29 = AntMaze)')
    p.add_argument('--act-dim', type=int, default=2, help='action size')
    p.add_argument('--scan-steps', type=int, default=1000, help='updates per timed call')
    p.add_argument('--seeds', nargs='+', type=int, default=[1], help='seed counts to time (vmapped states)')
    p.add_argument('--repeats', type=int, default=3, help='timed calls after the warm-up; the best counts')
    p.add_argument('--episodes', type=int, default=1000, help='episodes of 1001 rows in the synthetic dataset')
    p.add_argument('--small', action='store_true', help='tiny networks and batch (a CPU check, not a timing)')
    p.add_argument('--agent', action='append', default=[], metavar='KEY=VALUE',
                   help='config override for every agent that has KEY (repeatable), e.g. inputs=drop-in')
    add_precision_flags(p)
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()
    set_matmul_precision(args.matmul_precision)
    import yaml

    overrides = {**(SMALL if args.small else {}), 'compute_dtype': args.compute_dtype,
                 **{k: yaml.safe_load(v) for k, v in (a.split('=', 1) for a in args.agent)}}
    ds = random_walk_dataset(args.episodes, 1001, args.obs_dim, args.act_dim)
    rows = []
    for name in args.agents:
        module, cfg, init = trainer(name, overrides, args.obs_dim, args.act_dim)
        for seeds in args.seeds:
            state = jax.vmap(init)(jax.random.split(jax.random.PRNGKey(0), seeds))
            fn = jax.jit(jax.vmap(lambda s, d: pipeline.train_steps(module, cfg, s, d, args.scan_steps),
                                  in_axes=(0, None)), donate_argnums=(0,))
            start = time.perf_counter()
            lowered = fn.lower(state, ds)
            compiled = lowered.compile()
            c_s = time.perf_counter() - start
            (state, metrics), _ = timed(compiled, state, ds)  # warm-up
            best = float('inf')
            for _ in range(args.repeats):
                (state, metrics), dt = timed(compiled, state, ds)
                best = min(best, dt)
            gflops = gflops_per_step(lowered)
            row = dict(agent=name, compute_dtype=args.compute_dtype, matmul_precision=args.matmul_precision,
                       obs_dim=args.obs_dim, batch=cfg.batch_size, seeds=seeds,
                       params=int(sum(x.size for x in jax.tree_util.tree_leaves(state.params)) // seeds),
                       compile_s=round(c_s, 2), steps_per_s=round(args.scan_steps / best, 1),
                       seed_steps_per_s=round(seeds * args.scan_steps / best, 1),
                       minutes_per_1m_steps=round(1e6 * best / args.scan_steps / 60, 2), gflops_per_step=gflops,
                       achieved_tflops=None if gflops is None else round(gflops * args.scan_steps / best / 1e3, 1),
                       peak_mem_gb=peak_memory_gb(),
                       finite=bool(all(np.all(np.isfinite(np.asarray(v))) for v in metrics.values())),
                       overrides={k: v for k, v in overrides.items() if k in registry.config_fields(
                           'hiql-contrastive' if name == 'contrastive' else name)})
            rows.append(row)
            print(row, flush=True)
            write_result('train_throughput', rows, out_dir=args.out)
    print()
    print_table(rows, ['agent', 'compute_dtype', 'seeds', 'params', 'compile_s', 'steps_per_s', 'seed_steps_per_s',
                       'minutes_per_1m_steps', 'gflops_per_step', 'achieved_tflops', 'peak_mem_gb'])


if __name__ == '__main__':
    main()

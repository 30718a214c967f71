"""Ablations of hiql-contrastive through the pure-function API, as vmapped sweeps.

Variants (each against `base`, hiql-contrastive's defaults, with the same seeds):
  H in {5, 10, 25, 50, 100}, rep_dim in {10, 32, 64}, same-trajectory or in-batch negatives,
  pre-training steps in {5k, 20k, 100k}, and the paper's two readings of HIQL's inputs (`inputs`:
  'drop-in', the default, or 'literal'; agents/hiql_contrastive.py) at rep_dim 10 and 64, and
  cross-trajectory positives (data/joins.py) on either. A variant named after a reading sets it,
  whatever the default; by default only the variants that differ from `base` run.
Variants whose training graphs are the same (they differ in pre-training only) form one group:
each variant is pre-trained on its own (its sampler and step count are static), and then the
whole group (variants x seeds, each lane with its own frozen encoders) trains and evaluates in one
vmapped graph through `pipeline.train_and_evaluate`. rep_dim changes shapes, so those variants are groups
of their own. Writes benchmarks/results/ablations_<dataset>[_<tag>]_<device>.json after every
group; `--variants` with `--tag` splits a study over several calls, and `experiments/report.py`
merges files of the same dataset, steps and seeds into one table.

  python -m experiments.ablations --seeds 4
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from hgr_mjx import pipeline, study
from hgr_mjx.records import print_table, write_result

# cross-trajectory positives joined on the agent's xy (obs[:2] in both mazes): on the ant's full
# 29-D state the median step (the radius) is set by the joint velocities, 7.5 against 0.08 m in xy,
# and joins would link far cells (docs/deviations.md)
CROSS = dict(cross_trajectory=True, join_dims=2)
# name -> hiql-contrastive overrides
VARIANTS = {
    'base': {},
    'H=5': dict(horizon=5),
    'H=10': dict(horizon=10),
    'H=50': dict(horizon=50),
    'H=100': dict(horizon=100),
    'rep_dim=32': dict(rep_dim=32),
    'rep_dim=64': dict(rep_dim=64),
    'drop-in': dict(inputs='drop-in'),
    'drop-in rep_dim=64': dict(inputs='drop-in', rep_dim=64),
    'literal': dict(inputs='literal'),
    'literal rep_dim=64': dict(inputs='literal', rep_dim=64),
    'drop-in cross-trajectory': dict(inputs='drop-in', **CROSS),
    'literal cross-trajectory': dict(inputs='literal', **CROSS),
    'in-batch negatives': dict(negatives='in_batch'),
    'pretrain 5k steps': dict(pretrain_steps=5_000),
    'pretrain 100k steps': dict(pretrain_steps=100_000),
}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--dataset', default='pointmaze-medium-navigate', help='task (default %(default)s)')
    p.add_argument('--variants', nargs='+', default=None, choices=list(VARIANTS),
                   help='variants to run (default: base and every variant whose config differs from it)')
    p.add_argument('--tag', default=None,
                   help='results file suffix, to split one study over several calls (the report merges them)')
    study.add_run_arguments(p, final_eval_episodes=0)
    args = p.parse_args()
    overrides = study.start(args)
    task, env, ds, source = study.load(args.dataset, args.max_episode_steps)
    rc = study.run_config(task, args)

    specs = {n: study.agent_spec(task, 'hiql-contrastive', {**overrides, **VARIANTS[n]})
             for n in args.variants or list(VARIANTS)}
    if args.variants is None:  # a variant that only names the default reading would rerun base
        specs = {n: s for n, s in specs.items() if n == 'base' or s.config != specs['base'].config}
    groups: dict[tuple, list[str]] = {}
    for name, spec in specs.items():
        groups.setdefault(study.training_key(spec), []).append(name)

    records, rows = [], []
    for names in groups.values():
        run = study.run_variants([specs[n] for n in names], env, ds, rc, args.seeds, args.seed, args.devices)
        c_s, wall = run.compile_s, run.wall_s
        for n, result in zip(names, run.results):
            reported = np.asarray(pipeline.reported_success(result.eval_success, rc))  # (S,)
            curves = np.asarray(result.eval_success, np.float64).mean(-1)  # (S, P, T)
            rec = dict(variant=n, overrides=VARIANTS[n], group=names, reported_per_seed=reported.tolist(),
                       reported_mean=float(reported.mean()), reported_std=float(reported.std()),
                       overall_success=curves.mean(-1).tolist(), task_success=curves.tolist(),
                       pretrain_metrics={k: np.asarray(x).tolist() for k, x in result.pretrain_metrics.items()},
                       diagnostic={k: np.asarray(x).tolist() for k, x in result.diagnostic.items()},
                       agent_config=dataclasses.asdict(specs[n].config), group_compile_s=round(c_s, 2),
                       group_wall_s=round(wall, 2), group_pretrain_s=round(run.pretrain_s, 2))
            if result.final_success is not None:
                fin = np.asarray(result.final_success, np.float64).mean(-1)  # (S, T)
                rec.update(final_per_seed=fin.mean(-1).tolist(), final_mean=float(fin.mean()),
                           final_std=float(fin.mean(-1).std()))
            records.append(rec)
        write_result(f'ablations_{args.dataset}' + (f'_{args.tag}' if args.tag else ''), records,
                     extra=dict(dataset=args.dataset, dataset_source=source, seeds=args.seeds, base_seed=args.seed,
                                run_config=dataclasses.asdict(rc), devices=args.devices,
                                matmul_precision=args.matmul_precision, compute_dtype=args.compute_dtype),
                     out_dir=args.out)
        print(f'group {names}: compile {c_s:.1f} s, wall {wall:.1f} s', flush=True)
    base = next((r for r in records if r['variant'] == 'base'), None)
    for r in records:
        delta = '' if base is None else f'{100 * (r["reported_mean"] - base["reported_mean"]):+.1f}'
        rows.append(dict(variant=r['variant'], success=f'{100 * r["reported_mean"]:.1f} ± {100 * r["reported_std"]:.1f}',
                         vs_base=delta, wall_s=r['group_wall_s']))
    print()
    print_table(rows, ['variant', 'success', 'vs_base', 'wall_s'])


if __name__ == '__main__':
    main()

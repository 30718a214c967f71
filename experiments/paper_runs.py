"""The paper's table rows: GCBC, HIQL and hiql-contrastive on OGBench datasets, seeds in one graph.

Each (dataset, agent) is one `pipeline.run`, vmapped over seeds and jitted whole: pre-training,
training, and the batched evaluation of every evaluation point (OGBench's protocol: every
`--eval-interval` steps, `--eval-episodes` per task, reported number = mean over the task
config's report steps that the run reaches, else its last point) plus `--final-eval-episodes`
per task for the final policy. Agent hyperparameters come from configs/<dataset>.yaml. One JSON
per run, written as soon as it ends:
benchmarks/results/paper_<dataset>_<agent>_<device>.json with per-seed, per-task success at every
point, the config, the device, the compile and wall times and the git revision. A run with
overrides (--agent KEY=VALUE) can be named with --variant: it then gets its own file,
paper_<dataset>_<agent>_<variant>_<device>.json, and its own row in the report. With
--compile-only each run is compiled into the persistent compilation cache ($HGR_MJX_JAX_CACHE) and
not run; a dataset not yet on disk is not generated, zeros of its recipe's shapes stand in. A later
process with the same flags on the same machine then loads the program instead of compiling it.

  python -m experiments.paper_runs --datasets pointmaze-medium-navigate pointmaze-large-stitch \\
      --agents gcbc hiql hiql-contrastive --seeds 4
"""

from __future__ import annotations

import argparse

from hgr_mjx import sharding, study
from hgr_mjx.records import print_table, write_result


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--datasets', nargs='+', default=['pointmaze-medium-navigate', 'pointmaze-large-stitch'],
                   help='tasks to run (configs/<task>.yaml)')
    p.add_argument('--agents', nargs='+', default=['gcbc', 'hiql', 'hiql-contrastive'], help='agents to run')
    p.add_argument('--variant', default=None, metavar='NAME',
                   help='name of a run with --agent overrides: it goes into the file name '
                        '(paper_<dataset>_<agent>_<NAME>_<device>.json) and the report shows it as its own row')
    p.add_argument('--compile-only', action='store_true',
                   help='compile every run into the persistent compilation cache ($HGR_MJX_JAX_CACHE, default '
                        '~/.cache/hgr_mjx/jax) and stop, writing no results (a missing dataset is not generated: '
                        "zeros of its recipe's shapes stand in)")
    study.add_run_arguments(p, final_eval_episodes=1000)
    args = p.parse_args()
    study.check_variant_name(p, args.variant)
    overrides = study.start(args)
    mesh = sharding.make_mesh(args.seeds, args.devices)

    rows = []
    for dataset in args.datasets:
        task, env, ds, source = study.load(dataset, args.max_episode_steps, args.compile_only)
        rc = study.run_config(task, args)
        for agent in args.agents:
            spec = study.agent_spec(task, agent, overrides)
            result, c_s, wall = study.run_seeds(spec, env, ds, rc, args.seeds, args.seed, mesh, args.compile_only)
            if args.compile_only:
                print(dict(dataset=dataset, agent=agent, compiled_into_cache_s=round(c_s, 1)), flush=True)
                continue
            record = study.paper_record(task, study.dataset_file(task, source), spec, args.variant, rc, args.seeds,
                                        args.seed, args.matmul_precision, env, mesh, result, c_s, wall)
            name = f'paper_{dataset}_{agent}' + (f'_{args.variant}' if args.variant else '')
            write_result(name, [], extra=record, out_dir=args.out)
            row = study.record_row(record)
            rows.append(row)
            print(row, flush=True)
    if rows:
        print()
        print_table(rows, study.ROW_COLUMNS)


if __name__ == '__main__':
    main()

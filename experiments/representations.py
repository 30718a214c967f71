"""What hiql-contrastive's pre-trained encoders learn about each maze, before any RL.

For each dataset and pre-training variant, pre-trains the encoders for every seed (vmapped, one
graph: `pipeline.pretrain` with the maze probe) and records the diagnostic of `hgr_mjx/diagnostics.py`:
Spearman's rank correlation between phi'(s) . psi'(g) and minus the maze distance between the
cells of s and g. Also the pre-training's time (with cross-trajectory positives, building the
joins is part of it), its final accuracy and, with joins, the measured join radius and the share
of anchors with a join within reach. `inputs` (literal or drop-in) does not change the
pre-training, so the variants here are those that do. Writes
benchmarks/results/representations_<dataset>[_<tag>]_<device>.json and, with --plots, seed 0's picture
per variant, representation_<dataset>_<variant>.png.

  python -m experiments.representations --datasets pointmaze-medium-navigate pointmaze-large-stitch
"""

from __future__ import annotations

import argparse
import dataclasses
import os

import jax
import numpy as np

from experiments.ablations import CROSS
from hgr_mjx import diagnostics, pipeline, plots, study
from hgr_mjx.records import compile_seconds, print_table, timed, write_result
from hgr_mjx.runtime import add_precision_flags

# name -> hiql-contrastive overrides that change its pre-training
VARIANTS = {
    'rep_dim=10': {},
    'rep_dim=64': dict(rep_dim=64),
    'cross-trajectory': CROSS,
    'cross-trajectory rep_dim=64': dict(rep_dim=64, **CROSS),
}


def pretrain_all(spec, env, rc):
    """keys, ds -> (pre-trained states, metrics with the diagnostic) of every seed, jitted."""
    def one(k, d):
        return pipeline.pretrain(k, spec, d, rc, diagnostics.maze_probe(env, d))

    return jax.jit(jax.vmap(one, in_axes=(0, None)))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--datasets', nargs='+', default=['pointmaze-medium-navigate'], help='tasks (configs/<task>.yaml)')
    p.add_argument('--variants', nargs='+', default=list(VARIANTS), choices=list(VARIANTS), help='variants to run')
    p.add_argument('--seeds', type=int, default=4, help='seeds side by side in one graph (default %(default)s)')
    p.add_argument('--seed', type=int, default=0, help='base PRNG seed (default %(default)s)')
    p.add_argument('--agent', action='append', default=[], metavar='KEY=VALUE',
                   help='hiql-contrastive override for every variant (repeatable), e.g. pretrain_steps=2000')
    p.add_argument('--dataset-file', default=None,
                   help="an .npz to use instead of the task's dataset (one dataset only), e.g. a part of it")
    p.add_argument('--tag', default=None, help='results file suffix')
    p.add_argument('--plots', default=None, help="directory for seed 0's pictures (default: none)")
    add_precision_flags(p)
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()
    if args.dataset_file and len(args.datasets) != 1:
        p.error('--dataset-file goes with one dataset')
    args.distributed = False
    overrides = study.start(args)
    keys = pipeline.seed_keys(args.seed, args.seeds)
    rows = []
    for dataset in args.datasets:
        task, env, ds, source = study.load(dataset, path=args.dataset_file)
        probe = jax.jit(lambda d: diagnostics.maze_probe(env, d))(ds) if args.plots else None
        records = []
        for name in args.variants:
            spec = study.agent_spec(task, 'hiql-contrastive', {**overrides, **VARIANTS[name]})
            pre_cfg = spec.pretrain[1]
            chunk = min(10_000, pre_cfg.steps)  # the pre-training's chunks, as a run's (only they are used)
            rc = pipeline.RunConfig(steps=chunk, eval_interval=chunk, chunk_steps=chunk, report_steps=())
            compiled, c_s = compile_seconds(pretrain_all(spec, env, rc), keys, ds)
            (states, metrics), wall = timed(compiled, keys, ds)
            metrics = {k: np.asarray(v) for k, v in metrics.items()}
            corr = metrics['diagnostic/rank_corr_code']
            rec = dict(variant=name, overrides=VARIANTS[name], rank_corr_code=corr.tolist(),
                       rank_corr_mean=float(corr.mean()), rank_corr_std=float(corr.std()),
                       accuracy=float(metrics['rep/accuracy'].mean()),
                       compile_s=round(c_s, 2), wall_s=round(wall, 2),
                       pretrain_config=dataclasses.asdict(pre_cfg),
                       metrics={k: v.tolist() for k, v in metrics.items()})
            if 'rep/join_radius' in metrics:
                rec.update(join_radius=float(metrics['rep/join_radius'].mean()),
                           cross_available=float(metrics['rep/cross_available'].mean()))
            records.append(rec)
            if args.plots:
                seed0 = jax.tree_util.tree_map(lambda a: a[0], states.params)
                module, cfg = spec.pretrain
                mats = jax.jit(lambda q, pr: diagnostics.score_matrices(
                    lambda a, o, g: module.scores(a, o, g, cfg), q, pr))(seed0, probe)
                plots.plot_representation(
                    os.path.join(args.plots, f'representation_{dataset}_{name.replace(" ", "_")}.png'), env.maze_type,
                    mats, diagnostics.picture_goals(env.maze_type), {'code': float(corr[0])},
                    f'{dataset}, hiql-contrastive pre-training ({name}), {pre_cfg.steps} steps, seed 0')
            rows.append(dict(dataset=dataset, variant=name, rank_corr=f'{corr.mean():.3f} ± {corr.std():.3f}',
                             accuracy=round(rec['accuracy'], 3), join_radius=rec.get('join_radius', '-'),
                             cross_available=rec.get('cross_available', '-'), wall_s=rec['wall_s']))
            print(rows[-1], flush=True)
        write_result(f'representations_{dataset}' + (f'_{args.tag}' if args.tag else ''), records,
                     extra=dict(dataset=dataset, dataset_source=source, seeds=args.seeds, base_seed=args.seed,
                                dataset_episodes=int(np.unique(np.asarray(ds.start_idx)).size),
                                dataset_transitions=int(ds.valid_idx.shape[0]),
                                agent_overrides=overrides, matmul_precision=args.matmul_precision,
                                compute_dtype=args.compute_dtype),
                     out_dir=args.out)
    print()
    print_table(rows, ['dataset', 'variant', 'rank_corr', 'accuracy', 'join_radius', 'cross_available', 'wall_s'])


if __name__ == '__main__':
    main()

"""Ablations of hiql-contrastive through the pure-function API, as vmapped sweeps.

Variants (each against `base`, hiql-contrastive's defaults, with the same seeds):
  H in {5, 10, 25, 50, 100}, rep_dim in {10, 32, 64}, same-trajectory or in-batch negatives,
  pre-training steps in {5k, 20k, 100k}, and the paper's two readings of HIQL's inputs (`inputs`:
  'literal', the default, or 'drop-in'; agents/hiql_contrastive.py) at rep_dim 10 and 64, and
  cross-trajectory positives (data/joins.py) on either.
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

import jax
import jax.numpy as jnp
import numpy as np

from hgr_mjx import diagnostics, pipeline, sharding, study
from hgr_mjx.records import compile_seconds, print_table, timed, write_result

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
    'cross-trajectory': CROSS,
    'drop-in cross-trajectory': dict(inputs='drop-in', **CROSS),
    'in-batch negatives': dict(negatives='in_batch'),
    'pretrain 5k steps': dict(pretrain_steps=5_000),
    'pretrain 100k steps': dict(pretrain_steps=100_000),
}
# fields that change only the pre-training, not the graph that trains and evaluates with its encoders
PRETRAIN_ONLY = ('horizon', 'temperature', 'negatives', 'no_negative', 'pretrain_steps', 'pretrain_lr',
                 'pretrain_batch_size', 'cross_trajectory', 'p_cross', 'join_stride', 'join_neighbours',
                 'join_radius_scale', 'join_dims')


def group_key(cfg) -> tuple:
    """Variants with equal keys share one training graph."""
    return tuple((f.name, getattr(cfg, f.name)) for f in dataclasses.fields(cfg) if f.name not in PRETRAIN_ONLY)


def prepare(spec, keys, env, ds, rc):
    """Pre-train and initialise one variant for every seed: (states, pre-training metrics with the
    encoders' diagnostic)."""

    def one(k, d):
        pretrained, metrics = pipeline.pretrain(k, spec, d, rc, diagnostics.maze_probe(env, d))
        return pipeline.agent_init(k, spec, d.obs_dim, d.action_dim, pretrained), metrics

    return jax.jit(jax.vmap(one, in_axes=(0, None)))(keys, ds)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--dataset', default='pointmaze-medium-navigate', help='task (default %(default)s)')
    p.add_argument('--variants', nargs='+', default=list(VARIANTS), choices=list(VARIANTS), help='variants to run')
    p.add_argument('--tag', default=None,
                   help='results file suffix, to split one study over several calls (the report merges them)')
    study.add_run_arguments(p, final_eval_episodes=0)
    args = p.parse_args()
    overrides = study.start(args)
    task, env, ds, source = study.load(args.dataset, args.max_episode_steps)
    rc = study.run_config(task, args)
    keys = pipeline.seed_keys(args.seed, args.seeds)

    specs = {n: study.agent_spec(task, 'hiql-contrastive', {**overrides, **VARIANTS[n]}) for n in args.variants}
    groups: dict[tuple, list[str]] = {}
    for name, spec in specs.items():
        groups.setdefault(group_key(spec.config), []).append(name)

    records, rows = [], []
    for names in groups.values():
        prepared = [prepare(specs[n], keys, env, ds, rc) for n in names]
        spec, v = specs[names[0]], len(names)
        # variants x seeds flattened into one lane axis, which the mesh splits over its devices
        flat = lambda t: jax.tree_util.tree_map(lambda *x: jnp.concatenate(x), *t)  # noqa: E731
        mesh = sharding.make_mesh(v * args.seeds, args.devices)
        with jax.set_mesh(mesh):
            lane_keys = sharding.shard_lanes(jnp.tile(keys, (v, 1)), mesh)
            lane_states = sharding.shard_lanes(flat([q[0] for q in prepared]), mesh)
            data = sharding.replicate(ds, mesh)
            fn = jax.jit(sharding.vmap_lanes(
                lambda k, s, d: pipeline.train_and_evaluate(k, s, spec, env, d, rc, diagnostics.maze_probe(env, d)),
                in_axes=(0, 0, None)))
            compiled, c_s = compile_seconds(fn, lane_keys, lane_states, data)
            result, wall = timed(compiled, lane_keys, lane_states, data)
        result = jax.tree_util.tree_map(lambda x: x.reshape((v, args.seeds) + x.shape[1:]), result)
        reported = np.asarray(pipeline.reported_success(result.eval_success, rc))  # (V, S)
        curves = np.asarray(result.eval_success, np.float64).mean(-1)  # (V, S, P, T)
        for i, n in enumerate(names):
            rec = dict(variant=n, overrides=VARIANTS[n], group=names, reported_per_seed=reported[i].tolist(),
                       reported_mean=float(reported[i].mean()), reported_std=float(reported[i].std()),
                       overall_success=curves[i].mean(-1).tolist(), task_success=curves[i].tolist(),
                       pretrain_metrics={k: np.asarray(x).tolist() for k, x in prepared[i][1].items()},
                       diagnostic={k: np.asarray(x)[i].tolist() for k, x in result.diagnostic.items()},
                       agent_config=dataclasses.asdict(specs[n].config), group_compile_s=round(c_s, 2),
                       group_wall_s=round(wall, 2))
            if result.final_success is not None:
                fin = np.asarray(result.final_success[i], np.float64).mean(-1)  # (S, T)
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

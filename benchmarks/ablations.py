"""Ablations of hiql-contrastive through the pure-function API, as vmapped sweeps.

Variants (each against `base`, the defaults of `agents/contrastive.py`, with the same seeds):
  H in {5, 10, 25, 50, 100}, rep_dim in {10, 32, 64}, encoders frozen or fine-tuned,
  same-trajectory or in-batch negatives, pre-training steps in {5k, 20k, 100k}.
Variants whose training graphs have the same shapes form one group: each variant is pre-trained
on its own (its sampler and step count are static), its frozen codes are computed, and then the
whole group (variants x seeds) trains and evaluates in one vmapped graph through
`pipeline.train_and_evaluate`. rep_dim changes shapes and fine-tuning changes the graph, so
those variants are groups of their own. Writes benchmarks/results/ablations_<dataset>[_<tag>]_<device>.json
after every group; `--variants` with `--tag` splits a study over several calls, and
`benchmarks/paper_report.py` merges files of the same dataset, steps and seeds into one table.

  python -m benchmarks.ablations --seeds 4
"""

from __future__ import annotations

import argparse
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from benchmarks.common import compile_seconds, print_table, timed, write_result
from benchmarks.paper_runs import add_run_arguments, load_task, run_config, start
from hgr_mjx import config as task_config
from hgr_mjx import pipeline, sharding

# name -> (pre-training overrides, agent overrides)
VARIANTS = {
    'base': ({}, {}),
    'H=5': (dict(horizon=5), {}),
    'H=10': (dict(horizon=10), {}),
    'H=50': (dict(horizon=50), {}),
    'H=100': (dict(horizon=100), {}),
    'rep_dim=32': (dict(rep_dim=32), {}),
    'rep_dim=64': (dict(rep_dim=64), {}),
    'fine-tuned encoders': ({}, dict(finetune_encoders=True)),
    'in-batch negatives': (dict(negatives='in_batch'), {}),
    'pretrain 5k steps': (dict(steps=5_000), {}),
    'pretrain 100k steps': (dict(steps=100_000), {}),
}


def group_key(spec) -> tuple:
    """Variants with equal keys share one training graph."""
    return dataclasses.replace(spec.config, inputs='observations'), spec.config.finetune_encoders


def prepare(spec, keys, ds, chunk_steps):
    """Pre-train and initialise one variant for every seed: (states, train config, per-seed codes
    when the config trains on them, else None, pre-training metrics)."""

    train_cfg = pipeline.training_config(spec)

    def one(k):
        state, metrics = pipeline.init_run(k, spec, ds, ds.obs_dim, ds.action_dim,
                                           min(chunk_steps, spec.pretrain.steps))
        codes = pipeline.training_inputs(spec, state.params, ds)[1].observations if train_cfg.inputs == 'codes' else None
        return state, codes, metrics

    states, obs, metrics = jax.jit(jax.vmap(one))(keys)
    return states, train_cfg, obs, metrics


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--dataset', default='pointmaze-medium-navigate')
    p.add_argument('--variants', nargs='+', default=list(VARIANTS), choices=list(VARIANTS))
    p.add_argument('--tag', default=None,
                   help='results file suffix, to split one study over several calls (paper_report merges them)')
    add_run_arguments(p, final_eval_episodes=0)
    args = p.parse_args()
    agent_over, pre_over = start(args)
    doc, _, env, ds, source = load_task(args.dataset, args.max_episode_steps)
    rc = run_config(doc, args)
    keys = jax.random.split(jax.random.PRNGKey(args.seed), args.seeds)

    specs = {}
    for name in args.variants:
        pre, agent = VARIANTS[name]
        specs[name] = task_config.resolve_agent(args.dataset, 'hiql-contrastive', {**agent_over, **agent},
                                                {**pre_over, **pre})
    groups: dict[tuple, list[str]] = {}
    for name, spec in specs.items():
        groups.setdefault(group_key(spec), []).append(name)

    records, rows = [], []
    for names in groups.values():
        prepared = [prepare(specs[n], keys, ds, rc.chunk_steps) for n in names]
        spec, train_cfg = specs[names[0]], prepared[0][1]
        states = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *[q[0] for q in prepared])  # (V, S, ...)
        per_lane = train_cfg.inputs == 'codes'  # frozen encoders: each lane trains on its own codes
        obs = jnp.stack([q[2] for q in prepared]) if per_lane else ds.observations

        def lane(k, s, o, d):
            d = d.replace(observations=o) if per_lane else d
            return pipeline.train_and_evaluate(k, s, spec, train_cfg, env, d, rc)

        # variants x seeds flattened into one lane axis, which the mesh splits over its devices
        v = len(names)
        flat = lambda t: jax.tree_util.tree_map(lambda x: x.reshape((v * args.seeds,) + x.shape[2:]), t)  # noqa: E731
        mesh = sharding.make_mesh(v * args.seeds, args.devices)
        with jax.set_mesh(mesh):
            lane_keys = sharding.shard_lanes(jnp.tile(keys, (v, 1)), mesh)
            lane_states = sharding.shard_lanes(flat(states), mesh)
            lane_obs = sharding.shard_lanes(flat(obs), mesh) if per_lane else sharding.replicate(obs, mesh)
            data = sharding.replicate(ds, mesh)
            fn = jax.jit(sharding.vmap_lanes(lane, in_axes=(0, 0, 0 if per_lane else None, None)))
            compiled, c_s = compile_seconds(fn, lane_keys, lane_states, lane_obs, data)
            result, wall = timed(compiled, lane_keys, lane_states, lane_obs, data)
        result = jax.tree_util.tree_map(lambda x: x.reshape((v, args.seeds) + x.shape[1:]), result)
        reported = np.asarray(pipeline.reported_success(result.eval_success, rc))  # (V, S)
        curves = np.asarray(result.eval_success, np.float64).mean(-1)  # (V, S, P, T)
        for i, n in enumerate(names):
            rec = dict(variant=n, overrides=dict(pretrain=VARIANTS[n][0], agent=VARIANTS[n][1]),
                       group=names, reported_per_seed=reported[i].tolist(), reported_mean=float(reported[i].mean()),
                       reported_std=float(reported[i].std()), overall_success=curves[i].mean(-1).tolist(),
                       task_success=curves[i].tolist(), pretrain_metrics={
                           k: np.asarray(v).tolist() for k, v in prepared[i][3].items()},
                       pretrain_config=dataclasses.asdict(specs[n].pretrain),
                       agent_config=dataclasses.asdict(specs[n].config), group_compile_s=round(c_s, 2),
                       group_wall_s=round(wall, 2))
            if result.final_success is not None:
                fin = np.asarray(result.final_success[i], np.float64).mean(-1)  # (S, T)
                rec.update(final_per_seed=fin.mean(-1).tolist(), final_mean=float(fin.mean()),
                           final_std=float(fin.mean(-1).std()))
            records.append(rec)
        write_result(f'ablations_{args.dataset}' + (f'_{args.tag}' if args.tag else ''), records,
                     extra=dict(dataset=args.dataset, dataset_source=source, seeds=args.seeds, base_seed=args.seed,
                                run_config=dataclasses.asdict(rc), devices=args.devices, matmul_precision=args.matmul_precision,
                                compute_dtype=args.compute_dtype),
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

"""The paper's table rows: GCBC, HIQL and hiql-contrastive on OGBench datasets, seeds in one graph.

Each (dataset, agent) is one `pipeline.run`, vmapped over seeds and jitted whole: pre-training,
training, and the batched evaluation of every evaluation point (OGBench's protocol: every
`--eval-interval` steps, `--eval-episodes` per task, reported number = mean over the task
config's report steps) plus `--final-eval-episodes` per task for the final policy. Agent
hyperparameters come from configs/<dataset>.yaml. One JSON per run, written as soon as it ends:
benchmarks/results/paper_<dataset>_<agent>_<device>.json with per-seed, per-task success at every
point, the config, the device, the compile and wall times and the git revision. A run with
overrides (--agent / --pretrain) can be named with --variant: it then gets its own file,
paper_<dataset>_<agent>_<variant>_<device>.json, and its own row in the report. With
--compile-only each run is compiled into the persistent compilation cache ($HGR_MJX_JAX_CACHE) and
not run; a dataset not yet on disk is not generated, zeros of its recipe's shapes stand in. A later
process with the same flags on the same machine then loads the program instead of compiling it
(the device scripts compile runs this way while their data are generated).

  python -m benchmarks.paper_runs --datasets pointmaze-medium-navigate pointmaze-large-stitch \\
      --agents gcbc hiql hiql-contrastive --seeds 4
"""

from __future__ import annotations

import argparse
import dataclasses
import re

import jax
import numpy as np

from benchmarks.common import add_numerics_flags, compile_seconds, print_table, timed, write_result
from hgr_mjx import config as task_config
from hgr_mjx import pipeline, sharding, tasks
from hgr_mjx.data import locate
from hgr_mjx.data.dataset import stand_in
from hgr_mjx.runtime import enable_compilation_cache, set_matmul_precision
from hgr_mjx.train import load_dataset


def run_config(doc: dict, args) -> pipeline.RunConfig:
    report = tuple(s for s in (doc.get('eval') or {}).get('report_steps', ()) if s <= args.steps) or (args.steps,)
    return pipeline.RunConfig(steps=args.steps, eval_interval=args.eval_interval, eval_episodes=args.eval_episodes,
                              report_steps=report, chunk_steps=args.eval_interval,
                              final_eval_episodes=args.final_eval_episodes)


def add_run_arguments(p: argparse.ArgumentParser, final_eval_episodes: int) -> None:
    """The flags paper_runs and ablations share: seeds, schedule, precision, overrides, output."""
    p.add_argument('--seeds', type=int, default=4, help='seeds side by side in one graph')
    p.add_argument('--seed', type=int, default=0, help='base PRNG seed')
    p.add_argument('--steps', type=int, default=1_000_000)
    p.add_argument('--eval-interval', type=int, default=100_000)
    p.add_argument('--eval-episodes', type=int, default=50, help='episodes per task at every point (OGBench: 50)')
    p.add_argument('--final-eval-episodes', type=int, default=final_eval_episodes,
                   help='episodes per task for the final policy (0 = none; default %(default)s)')
    add_numerics_flags(p, "activations' dtype of every network, pre-training included")
    p.add_argument('--agent', action='append', default=[], metavar='KEY=VALUE',
                   help='agent config override for every run (repeatable; for small CPU checks)')
    p.add_argument('--pretrain', action='append', default=[], metavar='KEY=VALUE',
                   help='pre-training override for hiql-contrastive (repeatable)')
    p.add_argument('--max-episode-steps', type=int, default=None, help='evaluation episode limit (CPU checks only)')
    p.add_argument('--devices', type=int, default=None, help='devices to spread the lanes over (default: all)')
    p.add_argument('--distributed', action='store_true', help='jax.distributed.initialize() first (several hosts)')
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')


def check_variant_name(parser: argparse.ArgumentParser, variant: str | None) -> None:
    """A --variant names a results file: letters, digits, '.', '=' and '-' only (parser.error otherwise)."""
    if variant is not None and not re.fullmatch(r'[A-Za-z0-9][A-Za-z0-9.=-]*', variant):
        parser.error(f'--variant {variant!r}: use letters, digits, ".", "=" and "-" only (it names a file)')


def key_values(items: list[str]) -> dict:
    """['KEY=VALUE', ...] -> {KEY: VALUE parsed as YAML}."""
    import yaml

    return {k: yaml.safe_load(v) for k, v in (a.split('=', 1) for a in items)}


def run_overrides(args) -> tuple[dict, dict]:
    """(agent, pre-training) overrides from --agent, --pretrain and --compute-dtype."""
    dtype = dict(compute_dtype=args.compute_dtype)
    return {**dtype, **key_values(args.agent)}, {**dtype, **key_values(args.pretrain)}


def start(args) -> tuple[dict, dict]:
    """The process set-up of the flags of `add_run_arguments` (distributed start, matmul precision,
    compilation cache); returns `run_overrides(args)`."""
    sharding.initialize_distributed(args.distributed)
    set_matmul_precision(args.matmul_precision)
    enable_compilation_cache()
    return run_overrides(args)


def run_seeds(spec, env, ds, rc: pipeline.RunConfig, seeds: int, base_seed: int, mesh, compile_only: bool = False):
    """`pipeline.run` for `seeds` seeds split from `base_seed`, the seeds spread over `mesh`, jitted
    whole; returns (RunResult, compile seconds, wall seconds), or (None, compile seconds, 0.0) with
    `compile_only`."""
    with jax.set_mesh(mesh):
        keys = sharding.shard_lanes(jax.random.split(jax.random.PRNGKey(base_seed), seeds), mesh)
        data = sharding.replicate(ds, mesh)
        fn = jax.jit(sharding.vmap_lanes(lambda k, d: pipeline.run(k, spec, env, d, rc), in_axes=(0, None)))
        compiled, c_s = compile_seconds(fn, keys, data)
        if compile_only:
            return None, c_s, 0.0
        result, wall = timed(compiled, keys, data)
    return result, c_s, wall


def load_task(dataset: str, max_episode_steps: int | None, stand_in_if_missing: bool = False):
    """(task config, recipe, eval env, dataset, dataset source) of a task. With
    `stand_in_if_missing`, a dataset not on disk is not generated: zeros of its recipe's shapes
    stand in (source 'stand-in'), which is all a compile needs."""
    doc = task_config.load_task_config(dataset)
    recipe = tasks.dataset_recipe(doc['dataset'])
    env = tasks.make_env(recipe.env_name, **({} if max_episode_steps is None
                                              else dict(max_episode_steps=max_episode_steps)))
    if stand_in_if_missing and locate.find_dataset(recipe.name)[0] is None:
        ds = stand_in(recipe.num_episodes, recipe.episode_length, env.observation_size, env.action_size)
        print(f'dataset: {recipe.name} not on disk; compiling for zeros of its recipe\'s shapes', flush=True)
        return doc, recipe, env, ds, 'stand-in'
    ds, _, source = load_dataset(recipe.name, None, env.observation_size, env.action_size)
    return doc, recipe, env, ds, source


def summarise(result: pipeline.RunResult, rc: pipeline.RunConfig) -> dict:
    """Per-seed success curves and reported numbers (as fractions) from a vmapped RunResult."""
    succ = np.asarray(result.eval_success, np.float64)  # (S, P, T, E)
    task_curves = succ.mean(-1)  # (S, P, T)
    reported = np.asarray(pipeline.reported_success(result.eval_success, rc))  # (S,)
    out = dict(eval_steps=list(rc.eval_steps), task_success=task_curves.tolist(),
               overall_success=task_curves.mean(-1).tolist(), reported_per_seed=reported.tolist(),
               reported_mean=float(reported.mean()), reported_std=float(reported.std()),
               mean_episode_length=np.asarray(result.eval_length).mean(axis=(-1, -2)).tolist())
    if result.final_success is not None:
        final = np.asarray(result.final_success, np.float64).mean(-1)  # (S, T)
        out.update(final_eval_episodes=rc.final_eval_episodes, final_task_success=final.tolist(),
                   final_per_seed=final.mean(-1).tolist(), final_mean=float(final.mean(-1).mean()),
                   final_std=float(final.mean(-1).std()))
    out['train_metrics_last'] = {k: np.asarray(v)[:, -1].tolist() for k, v in result.train_metrics.items()}
    out['pretrain_metrics'] = {k: np.asarray(v).tolist() for k, v in result.pretrain_metrics.items()}
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--datasets', nargs='+', default=['pointmaze-medium-navigate', 'pointmaze-large-stitch'])
    p.add_argument('--agents', nargs='+', default=['gcbc', 'hiql', 'hiql-contrastive'])
    p.add_argument('--variant', default=None, metavar='NAME',
                   help='name of a run with --agent / --pretrain overrides: it goes into the file name '
                        '(paper_<dataset>_<agent>_<NAME>_<device>.json) and the report shows it as its own row')
    p.add_argument('--compile-only', action='store_true',
                   help='compile every run into the persistent compilation cache ($HGR_MJX_JAX_CACHE, default '
                        '~/.cache/hgr_mjx/jax) and stop, writing no results (a missing dataset is not generated: '
                        "zeros of its recipe's shapes stand in); a later process with the same flags on the same "
                        'machine then skips the compile')
    add_run_arguments(p, final_eval_episodes=1000)
    args = p.parse_args()
    check_variant_name(p, args.variant)
    agent_over, pre_over = start(args)
    mesh = sharding.make_mesh(args.seeds, args.devices)

    rows = []
    for dataset in args.datasets:
        doc, recipe, env, ds, source = load_task(dataset, args.max_episode_steps, args.compile_only)
        rc = run_config(doc, args)
        for agent in args.agents:
            over = {k: v for k, v in agent_over.items() if not (agent == 'gcbc' and k.startswith('value'))}
            spec = task_config.resolve_agent(dataset, agent, over,
                                             pre_over if agent == 'hiql-contrastive' else None)
            result, c_s, wall = run_seeds(spec, env, ds, rc, args.seeds, args.seed, mesh, args.compile_only)
            if args.compile_only:
                print(dict(dataset=dataset, agent=agent, compiled_into_cache_s=round(c_s, 1)), flush=True)
                continue
            total_steps = rc.steps + (spec.pretrain.steps if spec.pretrain else 0)
            summary = summarise(result, rc)
            record = dict(dataset=dataset, dataset_file=dict(name=recipe.name, source=source), agent=agent,
                          variant=args.variant,
                          seeds=args.seeds, base_seed=args.seed, agent_config=dataclasses.asdict(spec.config),
                          pretrain_config=dataclasses.asdict(spec.pretrain) if spec.pretrain else None,
                          run_config=dataclasses.asdict(rc), env=dict(name=env.name,
                                                                      max_episode_steps=env.max_episode_steps),
                          matmul_precision=args.matmul_precision, devices=int(mesh.devices.size),
                          mesh=dict(mesh.shape), compile_s=round(c_s, 2), wall_s=round(wall, 2),
                          seed_steps_per_s=round(args.seeds * total_steps / wall, 1), **summary)
            name = f'paper_{dataset}_{agent}' + (f'_{args.variant}' if args.variant else '')
            write_result(name, [], extra=record, out_dir=args.out)
            row = dict(dataset=dataset, agent=agent + (f' ({args.variant})' if args.variant else ''),
                       seeds=args.seeds, steps=rc.steps,
                       reported=f'{100 * summary["reported_mean"]:.1f} ± {100 * summary["reported_std"]:.1f}',
                       final=(f'{100 * summary["final_mean"]:.1f} ± {100 * summary["final_std"]:.1f}'
                              if 'final_mean' in summary else '-'),
                       compile_s=round(c_s, 1), wall_s=round(wall, 1))
            rows.append(row)
            print(row, flush=True)
    if rows:
        print()
        print_table(rows, ['dataset', 'agent', 'seeds', 'steps', 'reported', 'final', 'compile_s', 'wall_s'])


if __name__ == '__main__':
    main()

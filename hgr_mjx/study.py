"""What the paper runs, the ablations, the campaign and the scaling benchmark share: a task's env and
data, the common flags, seeds run side by side as one compiled `pipeline.run` on a device mesh,
variants that share a training graph run as one vmapped sweep, and the paper-row record."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import re

import jax
import jax.numpy as jnp
import numpy as np
import yaml

from hgr_mjx import diagnostics, pipeline, sharding, tasks
from hgr_mjx.agents import registry
from hgr_mjx.data import generate, store
from hgr_mjx.data.dataset import Dataset, stand_in
from hgr_mjx.argtypes import non_negative_int, positive_int
from hgr_mjx.records import compile_seconds, protocol_label, timed
from hgr_mjx.runtime import add_precision_flags, enable_compilation_cache, set_matmul_precision


def add_run_arguments(p: argparse.ArgumentParser, final_eval_episodes: int) -> None:
    """The flags of a study: seeds, schedule, numerics, agent overrides, devices, output."""
    p.add_argument('--seeds', type=positive_int, default=4, help='seeds side by side in one graph (default %(default)s)')
    p.add_argument('--seed', type=int, default=0, help='base PRNG seed (default %(default)s)')
    p.add_argument('--steps', type=positive_int, default=1_000_000, help='training steps (default %(default)s)')
    p.add_argument('--eval-interval', type=positive_int, default=100_000, help='steps between evaluation points')
    p.add_argument('--eval-episodes', type=positive_int, default=50, help='episodes per task at every point (OGBench: 50)')
    p.add_argument('--final-eval-episodes', type=non_negative_int, default=final_eval_episodes,
                   help='episodes per task for the final policy (0 = none; default %(default)s)')
    add_precision_flags(p)
    p.add_argument('--agent', action='append', default=[], metavar='KEY=VALUE',
                   help='agent config override for every run whose agent has KEY (repeatable)')
    p.add_argument('--max-episode-steps', type=positive_int, default=None, help='evaluation episode limit (CPU checks only)')
    p.add_argument('--devices', type=positive_int, default=None, help='devices to spread the lanes over (default: all)')
    p.add_argument('--distributed', action='store_true', help='jax.distributed.initialize() first (several hosts)')
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')


def start(args) -> dict:
    """Process set-up for `add_run_arguments`' flags (distributed start, matmul precision,
    compilation cache); returns the agent overrides (--agent and --compute-dtype)."""
    sharding.initialize_distributed(args.distributed)
    set_matmul_precision(args.matmul_precision)
    enable_compilation_cache()
    return dict(compute_dtype=args.compute_dtype, **key_values(args.agent))


def key_values(items: list[str]) -> dict:
    """['KEY=VALUE', ...] -> {KEY: VALUE parsed as YAML}."""
    return {k: yaml.safe_load(v) for k, v in (a.split('=', 1) for a in items)}


def check_variant_name(parser: argparse.ArgumentParser, variant: str | None) -> None:
    """A --variant names a results file: letters, digits, '.', '=' and '-' only (parser.error otherwise)."""
    if variant is not None and not re.fullmatch(r'[A-Za-z0-9][A-Za-z0-9.=-]*', variant):
        parser.error(f'--variant {variant!r}: use letters, digits, ".", "=" and "-" only (it names a file)')


def agent_spec(task: tasks.Task, agent: str, overrides: dict) -> registry.AgentSpec:
    """The agent with the task's overrides, then those of `overrides` that its Config has."""
    fields = registry.config_fields(agent)
    return registry.make_agent(agent, {**task.overrides(agent), **{k: v for k, v in overrides.items() if k in fields}})


def run_config(task: tasks.Task, args) -> pipeline.RunConfig:
    """The schedule of `add_run_arguments`' flags, reported at the task's report steps that it reaches."""
    report = tuple(s for s in task.eval.report_steps if s <= args.steps and s % args.eval_interval == 0)
    return pipeline.RunConfig(steps=args.steps, eval_interval=args.eval_interval, eval_episodes=args.eval_episodes,
                              report_steps=report or (args.steps,), chunk_steps=math.gcd(args.eval_interval, 10_000),
                              final_eval_episodes=args.final_eval_episodes)


def load(task_name: str, max_episode_steps: int | None = None, stand_in_if_missing: bool = False,
         path: str | None = None) -> tuple[tasks.Task, object, Dataset, str]:
    """(task, eval env, dataset, its source): the task's dataset, or the .npz at `path` (e.g. a part
    of it). With `stand_in_if_missing`, a dataset not on disk is not generated: zeros of its recipe's
    shapes stand in (source 'stand-in'), which is all a compile needs."""
    task = tasks.get(task_name)
    env = task.make_env(**({} if max_episode_steps is None else dict(max_episode_steps=max_episode_steps)))
    recipe = task.dataset
    if stand_in_if_missing and path is None and store.find(recipe.name)[0] is None:
        print(f'dataset: {recipe.name} not on disk; compiling for zeros of its recipe\'s shapes', flush=True)
        ds = stand_in(recipe.num_episodes, recipe.episode_length, env.observation_size, env.action_size)
        return task, env, ds, 'stand-in'
    ds, _, source = generate.load(recipe.name, path, env.observation_size, env.action_size)
    return task, env, ds, source


def run_seeds(spec: registry.AgentSpec, env, ds: Dataset, rc: pipeline.RunConfig, seeds: int, base_seed: int, mesh,
              compile_only: bool = False):
    """`pipeline.run` for `seeds` seeds of `base_seed`, spread over `mesh`, jitted whole; returns
    (RunResult, compile seconds, wall seconds), or (None, compile seconds, 0.0) with `compile_only`."""
    with jax.set_mesh(mesh):
        keys = sharding.shard_lanes(pipeline.seed_keys(base_seed, seeds), mesh)
        data = sharding.replicate(ds, mesh)
        fn = jax.jit(sharding.vmap_lanes(lambda k, d: pipeline.run(k, spec, env, d, rc), in_axes=(0, None)))
        compiled, c_s = compile_seconds(fn, keys, data)
        if compile_only:
            return None, c_s, 0.0
        result, wall = timed(compiled, keys, data)
    return result, c_s, wall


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
    out['diagnostic'] = {k: np.asarray(v).tolist() for k, v in result.diagnostic.items()}
    return out


def training_key(spec: registry.AgentSpec) -> tuple:
    """Specs with equal keys train in the same graph: the same agent, with configs that differ only in
    the fields that change its pre-training alone (the module's `PRETRAIN_ONLY`)."""
    skip = getattr(spec.module, 'PRETRAIN_ONLY', ())
    return (spec.name,) + tuple((f.name, getattr(spec.config, f.name)) for f in dataclasses.fields(spec.config)
                                if f.name not in skip)


def pretrained_states(spec: registry.AgentSpec, keys: jax.Array, env, ds: Dataset, rc: pipeline.RunConfig):
    """Pre-train and initialise one variant for every seed key: (agent states, pre-training metrics with
    the encoders' diagnostic), as `pipeline.run` does before it trains."""

    def one(k, d):
        pretrained, metrics = pipeline.pretrain(k, spec, d, rc, diagnostics.maze_probe(env, d))
        return pipeline.agent_init(k, spec, d.obs_dim, d.action_dim, pretrained), metrics

    return jax.jit(jax.vmap(one, in_axes=(0, None)))(keys, ds)


@dataclasses.dataclass(frozen=True)
class GroupRun:
    """What `run_variants` returns: one RunResult per spec (leading axis: seeds), the seconds spent
    compiling and running the training graph, the seconds of the variants' pre-training (compile
    included; 0 where it ran inside the one graph), and the mesh it ran on."""

    results: list
    compile_s: float
    wall_s: float
    pretrain_s: float
    mesh: object


def run_variants(specs: list[registry.AgentSpec], env, ds: Dataset, rc: pipeline.RunConfig, seeds: int,
                 base_seed: int, devices: int | None = None) -> GroupRun:
    """`seeds` seeds of each spec, the same seed keys for every spec. One spec is one jitted
    `pipeline.run` (`run_seeds`). Several specs must share a training graph (`training_key`): each
    is pre-trained on its own (its sampler and step count are static), then all (specs x seeds lanes,
    each with its own frozen encoders) train and evaluate in one vmapped `train_and_evaluate`."""
    if len({training_key(s) for s in specs}) != 1:
        raise ValueError(f'variants {[s.name for s in specs]} differ in more than their pre-training, so they '
                         'cannot share one training graph; run them as separate groups')
    if len(specs) == 1:
        mesh = sharding.make_mesh(seeds, devices)
        result, c_s, wall = run_seeds(specs[0], env, ds, rc, seeds, base_seed, mesh)
        return GroupRun([result], c_s, wall, 0.0, mesh)
    keys = pipeline.seed_keys(base_seed, seeds)
    prepared, pre_s = timed(lambda: [pretrained_states(s, keys, env, ds, rc) for s in specs])
    v = len(specs)
    mesh = sharding.make_mesh(v * seeds, devices)
    flat = lambda t: jax.tree_util.tree_map(lambda *x: jnp.concatenate(x), *t)  # noqa: E731
    with jax.set_mesh(mesh):  # variants x seeds flattened into one lane axis, which the mesh splits
        lane_keys = sharding.shard_lanes(jnp.tile(keys, (v, 1)), mesh)
        lane_states = sharding.shard_lanes(flat([q[0] for q in prepared]), mesh)
        data = sharding.replicate(ds, mesh)
        fn = jax.jit(sharding.vmap_lanes(
            lambda k, s, d: pipeline.train_and_evaluate(k, s, specs[0], env, d, rc, diagnostics.maze_probe(env, d)),
            in_axes=(0, 0, None)))
        compiled, c_s = compile_seconds(fn, lane_keys, lane_states, data)
        result, wall = timed(compiled, lane_keys, lane_states, data)
    results = [jax.tree_util.tree_map(lambda x: x[i * seeds:(i + 1) * seeds], result).replace(
        pretrain_metrics=prepared[i][1]) for i in range(v)]
    return GroupRun(results, c_s, wall, pre_s, mesh)


def dataset_file(task: tasks.Task, source: str, path: str | None = None) -> dict:
    """What a record says of its dataset: the name, where it came from, and the statistics of its
    JSON sidecar (the recipe, the experts and their measured quality, goals per episode, the dribbling
    fraction; `data/generate.py`) where the file has one (OGBench's own files have none)."""
    out = dict(name=task.dataset.name, source=source)
    if source == 'stand-in':
        return out
    found, _ = store.find(task.dataset.name, path)
    sidecar = None if found is None else found[: -len('.npz')] + '.json'
    if sidecar is not None and os.path.exists(sidecar):
        with open(sidecar) as f:
            out['sidecar'] = {k: v for k, v in json.load(f).items() if k not in ('files', 'compressed')}
    return out


def recorded_config(spec: registry.AgentSpec) -> dict:
    """`spec`'s agent config as a JSON record holds it (tuples as lists), so that a record read back
    from its file and one just made compare equal."""
    return json.loads(json.dumps(dataclasses.asdict(spec.config)))


def paper_record(task: tasks.Task, data: dict, spec: registry.AgentSpec, variant: str | None,
                 rc: pipeline.RunConfig, seeds: int, base_seed: int, matmul_precision: str, env, mesh,
                 result: pipeline.RunResult, compile_s: float, wall_s: float, lanes: int | None = None) -> dict:
    """The paper-row record of one (dataset, agent[, variant]) run of `seeds` seeds (`write_result`'s
    extra): the protocol, the configs, the timings and `summarise`'s success numbers. `lanes`: the
    lanes that shared those timings (a vmapped group of variants x seeds; default `seeds`)."""
    total_steps = rc.steps + (spec.pretrain[1].steps if spec.pretrain else 0)
    return dict(dataset=task.name, dataset_file=data, agent=spec.name, variant=variant,
                protocol=protocol_label(rc.steps, seeds, rc.report_steps, rc.eval_episodes, spec.config.compute_dtype),
                seeds=seeds, base_seed=base_seed, agent_config=recorded_config(spec),
                run_config=dataclasses.asdict(rc), env=dict(name=env.name, max_episode_steps=env.max_episode_steps),
                matmul_precision=matmul_precision, devices=int(mesh.devices.size), mesh=dict(mesh.shape),
                compile_s=round(compile_s, 2), wall_s=round(wall_s, 2),
                seed_steps_per_s=round((lanes or seeds) * total_steps / wall_s, 1), **summarise(result, rc))


ROW_COLUMNS = ['dataset', 'agent', 'protocol', 'reported', 'final', 'compile_s', 'wall_s']


def record_row(record: dict) -> dict:
    """A paper record's line in a printed table (`ROW_COLUMNS`): success as mean ± std % over seeds."""
    pct = lambda m, s: f'{100 * m:.1f} ± {100 * s:.1f}'  # noqa: E731
    variant = record.get('variant')
    return dict(dataset=record['dataset'], agent=record['agent'] + (f' ({variant})' if variant else ''),
                protocol=record['protocol'], reported=pct(record['reported_mean'], record['reported_std']),
                final=pct(record['final_mean'], record['final_std']) if 'final_mean' in record else '-',
                compile_s=round(record['compile_s'], 1), wall_s=round(record['wall_s'], 1))

"""What the paper runs, the ablations and the scaling benchmark share: a task's env and data, the
common flags, and seeds run side by side as one compiled `pipeline.run` on a device mesh."""

from __future__ import annotations

import argparse
import math
import re

import jax
import numpy as np
import yaml

from hgr_mjx import pipeline, sharding, tasks
from hgr_mjx.agents import registry
from hgr_mjx.data import store
from hgr_mjx.data.dataset import Dataset, stand_in
from hgr_mjx.records import compile_seconds, timed
from hgr_mjx.runtime import add_precision_flags, enable_compilation_cache, set_matmul_precision


def add_run_arguments(p: argparse.ArgumentParser, final_eval_episodes: int) -> None:
    """The flags of a study: seeds, schedule, numerics, agent overrides, devices, output."""
    p.add_argument('--seeds', type=int, default=4, help='seeds side by side in one graph (default %(default)s)')
    p.add_argument('--seed', type=int, default=0, help='base PRNG seed (default %(default)s)')
    p.add_argument('--steps', type=int, default=1_000_000, help='training steps (default %(default)s)')
    p.add_argument('--eval-interval', type=int, default=100_000, help='steps between evaluation points')
    p.add_argument('--eval-episodes', type=int, default=50, help='episodes per task at every point (OGBench: 50)')
    p.add_argument('--final-eval-episodes', type=int, default=final_eval_episodes,
                   help='episodes per task for the final policy (0 = none; default %(default)s)')
    add_precision_flags(p)
    p.add_argument('--agent', action='append', default=[], metavar='KEY=VALUE',
                   help='agent config override for every run whose agent has KEY (repeatable)')
    p.add_argument('--max-episode-steps', type=int, default=None, help='evaluation episode limit (CPU checks only)')
    p.add_argument('--devices', type=int, default=None, help='devices to spread the lanes over (default: all)')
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
    ds, _, source = store.load(recipe.name, path, env.observation_size, env.action_size)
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

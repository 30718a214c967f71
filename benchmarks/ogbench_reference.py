"""OGBench's own training loop as an external reference for `benchmarks.train_throughput` (issue 56).

Runs the agents of an OGBench checkout's `impls/` folder (fetched separately: github.com/seohongpark/ogbench;
nothing of it is copied here) on the same synthetic random walk as `train_throughput`, at its own
defaults (HIQL: 512x3 networks, batch 1024), on the same device, and times two loops of `--steps`
updates each, best of `--repeats`:
  * `loop`: what its `main.py` does per step: `batch = dataset.sample(batch_size)` (numpy, on the host)
    then `agent, info = agent.update(batch)` (one jitted update);
  * `update_only`: the jitted update alone on one fixed batch, so the host sampling is left out.
OGBench trains one seed per process, so its seed-steps/s are its steps/s. Its `impls` need `distrax`,
`ml_collections` and TensorFlow Probability besides JAX, flax and optax; with jax 0.10 and later that is
`tfp-nightly` (tensorflow-probability 0.25 fails at import on `jax.interpreters.xla.pytype_aval_mappings`).

  python -m benchmarks.ogbench_reference --impls PATH/TO/ogbench/impls --agent hiql --obs-dim 29 --act-dim 8
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import time

import jax
import numpy as np

from benchmarks.train_throughput import random_walk_dataset
from hgr_mjx.records import print_table, write_result


def load_impls(impls: str, agent: str):
    """(agent class, its default config, Dataset, the dataset class its config names) from an impls folder."""
    if not os.path.isfile(os.path.join(impls, 'agents', '__init__.py')):
        raise FileNotFoundError(f'{impls}: not an OGBench impls folder (no agents/__init__.py)')
    sys.path.insert(0, os.path.abspath(impls))
    registry = importlib.import_module('agents').agents
    if agent not in registry:
        raise ValueError(f'unknown OGBench agent {agent!r}; its impls have {", ".join(sorted(registry))}')
    config = importlib.import_module(f'agents.{agent}').get_config()
    datasets = importlib.import_module('utils.datasets')
    return registry[agent], config, datasets.Dataset, getattr(datasets, config['dataset_class'])


def ogbench_rows(episodes: int, obs_dim: int, act_dim: int) -> dict:
    """The random walk of `train_throughput` in OGBench's uncompact layout (observations, actions,
    terminals, next_observations, masks)."""
    ds = random_walk_dataset(episodes, 1001, obs_dim, act_dim)
    obs, actions, terminals = (np.asarray(ds.observations), np.asarray(ds.actions), np.asarray(ds.terminals))
    nxt = np.concatenate([obs[1:], obs[-1:]], axis=0)
    return dict(observations=obs, actions=actions, terminals=terminals.astype(np.float32), next_observations=nxt,
                masks=np.ones(len(obs), np.float32))


def time_loop(agent, sample, steps: int, repeats: int, fixed_batch=None) -> tuple[object, float]:
    """(agent after, best seconds per `steps` updates): sampling each step unless `fixed_batch` is given."""
    best = float('inf')
    for round_ in range(repeats + 1):  # round 0 warms up (compiles)
        start = time.perf_counter()
        for _ in range(steps):
            agent, info = agent.update(sample() if fixed_batch is None else fixed_batch)
        jax.block_until_ready((agent, info))
        if round_:
            best = min(best, time.perf_counter() - start)
    return agent, best


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--impls', required=True, help="an OGBench checkout's impls/ folder")
    p.add_argument('--agent', default='hiql', help='OGBench agent name (default hiql)')
    p.add_argument('--obs-dim', type=int, default=29, help='observation size (2 = PointMaze, 29 = AntMaze)')
    p.add_argument('--act-dim', type=int, default=8, help='action size')
    p.add_argument('--batch-size', type=int, default=None, help="batch size (default: the agent config's, 1024)")
    p.add_argument('--steps', type=int, default=500, help='updates per timed loop')
    p.add_argument('--repeats', type=int, default=2, help='timed loops after the warm-up; the best counts')
    p.add_argument('--episodes', type=int, default=1000, help='episodes of 1001 rows in the synthetic dataset')
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args(argv)
    agent_class, config, dataset, dataset_class = load_impls(args.impls, args.agent)
    if args.batch_size:
        config['batch_size'] = args.batch_size
    data = dataset_class(dataset.create(**ogbench_rows(args.episodes, args.obs_dim, args.act_dim)), config)
    example = data.sample(1)
    agent = agent_class.create(0, example['observations'], example['actions'], config)
    rows = []
    for loop in ('loop', 'update_only'):
        fixed = data.sample(config['batch_size']) if loop == 'update_only' else None
        agent, seconds = time_loop(agent, lambda: data.sample(config['batch_size']), args.steps, args.repeats,
                                   fixed)
        rows.append(dict(impl='ogbench', agent=args.agent, loop=loop, obs_dim=args.obs_dim, batch=config['batch_size'],
                         seeds=1, steps_per_s=round(args.steps / seconds, 1),
                         seed_steps_per_s=round(args.steps / seconds, 1),
                         minutes_per_1m_steps=round(1e6 * seconds / args.steps / 60, 2)))
        print(rows[-1], flush=True)
        write_result(f'ogbench_reference_{args.agent}', rows, out_dir=args.out)
    print()
    print_table(rows, ['impl', 'agent', 'loop', 'batch', 'seeds', 'steps_per_s', 'seed_steps_per_s',
                       'minutes_per_1m_steps'])


if __name__ == '__main__':
    main()

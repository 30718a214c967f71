"""Batched MJX evaluation against OGBench's sequential evaluation, with the same policy.

hgr_mjx: all (task, episode) pairs of pointmaze-medium in one jitted, fixed-length rollout.
OGBench's way: its CPU gymnasium env, one episode at a time, the same policy jitted at batch 1,
each episode ending at its first success (`impls/utils/evaluation.py`). Both run here, on the
same machine, in the same process. The policy comes from a run directory of
`python -m hgr_mjx.train` (its latest checkpoint, seed 0), or is freshly initialised if none is
given (then the success rate, and so the sequential loop's episode lengths, differ).

  python -m benchmarks.eval_throughput --run runs/pointmaze-medium-navigate/hiql-s0 --episodes 1000
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

from hgr_mjx.records import compile_seconds, print_table, timed, write_result
from hgr_mjx import pipeline
from hgr_mjx.agents import registry
from hgr_mjx.rundir import load_run
from hgr_mjx.envs.registry import make_env


def load_policy(run_dir: str | None, agent: str):
    """(spec, params of seed 0) from a run directory, or a fresh `agent` at OGBench's sizes."""
    if run_dir is None:
        spec = registry.make_agent(agent)
        state = pipeline.initial_state(pipeline.seed_keys(0, 1), spec, 2, 2)
    else:
        spec, _, _, state = load_run(run_dir)
    return spec, jax.tree_util.tree_map(lambda x: x[0], state.params)


def sequential_ogbench(spec, params, episodes_per_task: int) -> tuple[float, float]:
    """(seconds, success) of OGBench's evaluation loop for `episodes_per_task` x 5 episodes."""
    import gymnasium
    import ogbench.locomaze  # noqa: F401

    env = gymnasium.make('pointmaze-medium-v0')
    act = jax.jit(lambda p, o, g, k: spec.module.act(p, o[None], g[None], k, 0.0, spec.config)[0])
    act(params, jnp.zeros(2), jnp.zeros(2), jax.random.PRNGKey(0)).block_until_ready()  # compile outside the timing
    key = jax.random.PRNGKey(1)
    wins, start = 0, time.perf_counter()
    for task in range(1, 6):
        for _ in range(episodes_per_task):
            ob, info = env.reset(options=dict(task_id=task))
            goal, done = info['goal'], False
            while not done:
                key, k = jax.random.split(key)
                a = np.asarray(act(params, jnp.asarray(ob, jnp.float32), jnp.asarray(goal, jnp.float32), k))
                ob, _, terminated, truncated, info = env.step(np.clip(a, -1, 1))
                done = terminated or truncated
            wins += info['success']
    return time.perf_counter() - start, wins / (5 * episodes_per_task)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--run', default=None, help='run directory of python -m hgr_mjx.train (default: fresh policy)')
    p.add_argument('--agent', default='hiql', help='agent of the fresh policy when --run is not given')
    p.add_argument('--episodes', nargs='+', type=int, default=[1000],
                   help='batched episodes per task; several values time several batch sizes')
    p.add_argument('--sequential-episodes', type=int, default=5, help='OGBench-loop episodes per task (0 = skip)')
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()

    spec, params = load_policy(args.run, args.agent)
    env = make_env('pointmaze-medium-v0')
    rows = []
    for episodes in args.episodes:
        fn = jax.jit(lambda prm, k, e=episodes: pipeline.evaluate_point(env, spec, prm, k, 0, e))
        compiled, c_s = compile_seconds(fn, params, jax.random.PRNGKey(0))
        res, secs = timed(compiled, params, jax.random.PRNGKey(0))
        n = 5 * episodes
        rows.append(dict(evaluator='hgr_mjx batched MJX', episodes=n, seconds=round(secs, 3), compile_s=round(c_s, 2),
                         episodes_per_s=round(n / secs, 1), success=round(float(res.overall_success), 4)))
        print(rows[-1], flush=True)
    if args.sequential_episodes:
        s_secs, s_succ = sequential_ogbench(spec, params, args.sequential_episodes)
        m = 5 * args.sequential_episodes
        rows.append(dict(evaluator='OGBench sequential (CPU env, batch-1 jitted policy)', episodes=m,
                         seconds=round(s_secs, 3), episodes_per_s=round(m / s_secs, 2), success=round(s_succ, 4)))
        rows.append(dict(evaluator='ratio (episodes/s)', episodes_per_s=round((n / secs) / (m / s_secs), 1)))
    path = write_result('eval_throughput', rows, extra=dict(policy_run=args.run, agent=spec.name), out_dir=args.out)
    print(f'\nwrote {path}\n')
    print_table(rows, ['evaluator', 'episodes', 'seconds', 'compile_s', 'episodes_per_s', 'success'])


if __name__ == '__main__':
    main()

"""The cube play oracle, MJX against OGBench's C MuJoCo: play statistics and evaluation-task success.

  python -m benchmarks.cube_play --env-type single --episodes 1000 --ogbench-episodes 100 \
      --task-episodes 200 --ogbench-task-episodes 20

1. Play: hgr_mjx's batched collector (`generate_dataset`, timed, into a temporary directory or the
   cache with --keep) and OGBench's own generator loop (`oracles.reference.ogbench_play`), with
   the same statistics (`play.play_stats`): pick-place cycles per episode, the oracle's success at
   plan ends, the gripper-closed fraction, cube coverage.
2. Tasks: the plan oracle on the five evaluation tasks (`play.task_oracle_rollout`, one batched
   rollout of --task-episodes per task) and the same oracle and cube choice on OGBench's env.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import jax
import jax.numpy as jnp
import numpy as np

from hgr_mjx.data import recipes, store
from hgr_mjx.data.collectors import play
from hgr_mjx.data.generate import generate_dataset
from hgr_mjx.data.oracles import reference
from hgr_mjx.envs.manipspace import cube
from hgr_mjx.records import print_table, write_result

STATS = ('pick_place_cycles_per_episode', 'oracle_success', 'gripper_closed_fraction', 'cube_coverage')


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--env-type', default='single', choices=recipes.CUBE_TYPES, help='which cube dataset')
    p.add_argument('--episodes', type=int, default=1000, help="hgr_mjx's play episodes (0 = skip)")
    p.add_argument('--ogbench-episodes', type=int, default=20, help="OGBench's play episodes (0 = skip)")
    p.add_argument('--task-episodes', type=int, default=200, help="hgr_mjx's oracle episodes per task (0 = skip)")
    p.add_argument('--ogbench-task-episodes', type=int, default=10, help="OGBench's oracle episodes per task (0 = skip)")
    p.add_argument('--keep', action='store_true', help="write the play files into the dataset cache (needs the "
                                                       "recipe's 1000 episodes), where training finds them")
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()

    recipe = recipes.get(f'cube-{args.env_type}-play')
    env = cube.CubeEnv(args.env_type)
    if args.keep and args.episodes != recipe.num_episodes:
        p.error(f"--keep needs the recipe's {recipe.num_episodes} episodes")
    rows = []
    name = f'cube_play_{args.env_type}'
    if args.episodes:
        with tempfile.TemporaryDirectory() as tmp:
            path = store.cache_path(recipe.name) if args.keep else os.path.join(tmp, f'{recipe.name}.npz')
            os.makedirs(os.path.dirname(path), exist_ok=True)
            start = time.perf_counter()
            info = generate_dataset(recipe.name, path, seed=0, num_episodes=args.episodes, chunk_steps=recipe.episode_length)
            total = time.perf_counter() - start
        steps = (args.episodes + max(args.episodes // 10, 1)) * recipe.episode_length
        rows.append(dict(part='play', generator='hgr_mjx (MJX, batched)', episodes=args.episodes,
                         seconds_total=round(total, 1), seconds_collect=info['generation_seconds'],
                         env_steps_per_s=round(steps / total, 1), **{k: info[k] for k in STATS}))
        write_result(name, rows, out_dir=args.out)
    if args.ogbench_episodes:
        start = time.perf_counter()
        ref = reference.ogbench_play(args.env_type, args.ogbench_episodes, recipe.episode_length, seed=0)
        total = time.perf_counter() - start
        stats = play.play_stats(ref['observations'], ref['plan_end'], ref['plan_success'], env.num_cubes,
                                recipe.episode_length)
        rows.append(dict(part='play', generator='OGBench (C MuJoCo, sequential)', episodes=args.ogbench_episodes,
                         seconds_total=round(total, 1),
                         env_steps_per_s=round(args.ogbench_episodes * recipe.episode_length / total, 1), **stats))
        write_result(name, rows, out_dir=args.out)
    if args.task_episodes:
        ids = jnp.repeat(jnp.arange(1, env.num_tasks + 1), args.task_episodes)
        start = time.perf_counter()
        _, final = jax.jit(lambda k: play.task_oracle_rollout(env, k, ids))(jax.random.PRNGKey(0))
        success = np.asarray(final.success).reshape(env.num_tasks, -1)
        rows.append(dict(part='tasks', generator='hgr_mjx (MJX, batched)', episodes=int(success.size),
                         seconds_total=round(time.perf_counter() - start, 1), success=round(float(success.mean()), 4),
                         task_success=[round(float(v), 3) for v in success.mean(1)]))
        write_result(name, rows, out_dir=args.out)
    if args.ogbench_task_episodes:
        start = time.perf_counter()
        success = np.stack([reference.ogbench_task_oracle(args.env_type, t, args.ogbench_task_episodes)
                            for t in range(1, env.num_tasks + 1)])
        rows.append(dict(part='tasks', generator='OGBench (C MuJoCo, sequential)', episodes=int(success.size),
                         seconds_total=round(time.perf_counter() - start, 1), success=round(float(success.mean()), 4),
                         task_success=[round(float(v), 3) for v in success.mean(1)]))
    path = write_result(name, rows, out_dir=args.out)
    print(f'\nwrote {path}\n')
    print_table(rows, ['part', 'generator', 'episodes', 'seconds_total', *STATS, 'success'])


if __name__ == '__main__':
    main()

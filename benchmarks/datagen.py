"""Time to generate a dataset pair (train + val) with the batched MJX collectors, compile included.

  python -m benchmarks.datagen --dataset pointmaze-medium-navigate-v0

`--keep` writes the files into the dataset cache instead of a temporary directory, so a run
that follows trains on them; when training would already find the dataset (cache or OGBench's
directory), it generates nothing.

`--ogbench-episodes K` also times OGBench's own generator loop (its CPU gymnasium env and BFS
oracle, one episode at a time, as `data_gen_scripts/generate_locomaze.py` runs it; for cube,
`generate_manipspace.py`'s loop with its plan oracle) for K episodes and extrapolates to the recipe's N + N // 10; it needs `pip install ogbench`.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time

import numpy as np

from hgr_mjx.records import print_table, write_result
from hgr_mjx.data import recipes, store
from hgr_mjx.data.generate import generate_dataset
from hgr_mjx.envs.locomaze.maps import maze_tables


def ogbench_loop_seconds(recipe: recipes.DatasetRecipe, episodes: int) -> float:
    """Seconds for `episodes` episodes of OGBench's generator loop (point mazes, navigate/stitch; cube play)."""
    if recipe.dataset_type == 'play':
        from hgr_mjx.data.oracles.reference import ogbench_play

        start = time.perf_counter()
        ogbench_play(recipe.env_name.split('-')[1], episodes, recipe.episode_length)
        return time.perf_counter() - start
    import gymnasium
    import ogbench.locomaze  # noqa: F401  (registers the envs)

    env = gymnasium.make(recipe.env_name, terminate_at_goal=False, max_episode_steps=recipe.episode_length)
    u = env.unwrapped
    tables = maze_tables(recipe.maze_type)
    free = [tuple(int(v) for v in c) for c in tables.free_cells]
    vertex = [tuple(int(v) for v in c) for c in tables.vertex_cells]
    start = time.perf_counter()
    for _ in range(episodes):
        init_ij = free[np.random.randint(len(free))]
        goal_ij = vertex[np.random.randint(len(vertex))]
        env.reset(options=dict(task_info=dict(init_ij=init_ij, goal_ij=goal_ij)))
        done = False
        while not done:
            sub, _ = u.get_oracle_subgoal(u.get_xy(), u.cur_goal_xy)
            d = sub - u.get_xy()
            d = d / (np.linalg.norm(d) + 1e-6)
            a = np.clip(d + np.random.normal(0, recipe.noise, 2), -1, 1)
            _, _, term, trunc, info = env.step(a)
            done = term or trunc
            if info['success'] and recipe.dataset_type == 'navigate':
                u.set_goal(vertex[np.random.randint(len(vertex))])
    return time.perf_counter() - start


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--dataset', default='pointmaze-medium-navigate-v0', help='dataset name (hgr_mjx/data/recipes.py)')
    p.add_argument('--episodes', type=int, default=None, help="training episodes (default: the recipe's N)")
    p.add_argument('--episode-length', type=int, default=None,
                   help="rows per episode (default: the recipe's L; a shorter one times a slow device briefly)")
    p.add_argument('--chunk-steps', type=int, default=1001, help='env steps per compiled collection chunk')
    p.add_argument('--ogbench-episodes', type=int, default=0,
                   help="also time OGBench's sequential generator for this many episodes (needs ogbench; 0 = skip)")
    p.add_argument('--expert', default=None,
                   help='ant, antsoccer, humanoid datasets: the ant (humanoid) expert directory (default: the package one)')
    p.add_argument('--ball-expert', default=None,
                   help='antsoccer datasets: the dribbling expert directory (default: the package one)')
    p.add_argument('--keep', action='store_true',
                   help="keep the files in the dataset cache ($HGR_MJX_CACHE), where training finds them; "
                        "generate nothing when training already finds the dataset")
    p.add_argument('--no-compress', action='store_true',
                   help='write plain .npz files instead of compressed ones (faster for GB-sized sets)')
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()

    recipe = recipes.get(args.dataset)
    n = recipe.num_episodes if args.episodes is None else args.episodes
    if args.keep and (n != recipe.num_episodes or args.episode_length):  # the cache holds whole datasets only
        p.error(f'--keep needs the recipe\'s {recipe.num_episodes} episodes of {recipe.episode_length} rows')
    length = args.episode_length or recipe.episode_length
    if args.keep:  # training would load a file found here (store's order), so there is nothing to add
        found, source = store.find(recipe.name)
        if found is not None:
            print(f'{recipe.name}: found ({source}: {found}); nothing generated')
            return
    with tempfile.TemporaryDirectory() as tmp:
        path = store.cache_path(recipe.name) if args.keep else os.path.join(tmp, f'{recipe.name}.npz')
        os.makedirs(os.path.dirname(path), exist_ok=True)
        start = time.perf_counter()
        info = generate_dataset(recipe.name, path, seed=0, num_episodes=n, chunk_steps=args.chunk_steps,
                                expert_dir=args.expert, compress=not args.no_compress, episode_length=length,
                                ball_expert_dir=args.ball_expert)
        total = time.perf_counter() - start
        size_mb = (os.path.getsize(path) + os.path.getsize(path[:-4] + '-val.npz')) / 2**20
    steps = (n + max(n // 10, 1)) * length
    rows = [dict(generator='hgr_mjx (MJX, batched)', dataset=recipe.name, episodes=n, episode_length=length,
                 env_steps=steps,
                 seconds_total=round(total, 2), seconds_collect=info['generation_seconds'],
                 env_steps_per_s=round(steps / total, 1), files_mb=round(size_mb, 1),
                 compressed=info['compressed'],
                 success_steps_per_episode=info['success_steps_per_episode'],
                 **{k: info[k] for k in ('goals_reached_per_episode_half', 'upright_fraction',
                                         'pick_place_cycles_per_episode', 'oracle_success', 'dribble_fraction',
                                         'unstick_fraction', 'stuck_events_per_episode') if k in info})]
    if args.ogbench_episodes:
        s = ogbench_loop_seconds(dataclasses.replace(recipe, episode_length=length), args.ogbench_episodes)
        per_ep = s / args.ogbench_episodes
        rows.append(dict(generator='OGBench loop (CPU, sequential), extrapolated', dataset=recipe.name,
                         episodes=n, episode_length=length, env_steps=steps,
                         seconds_total=round(per_ep * (n + n // 10), 1), measured_episodes=args.ogbench_episodes,
                         env_steps_per_s=round(length / per_ep, 1)))
    out = write_result(f"datagen_{recipe.name.removesuffix('-v0')}", rows, out_dir=args.out)
    print(f'\nwrote {out}\n')
    print_table(rows, ['generator', 'dataset', 'episodes', 'seconds_total', 'env_steps_per_s'])


if __name__ == '__main__':
    main()

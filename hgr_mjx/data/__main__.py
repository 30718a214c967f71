"""Dataset CLI: `python -m hgr_mjx.data generate --dataset pointmaze-medium-navigate-v0`."""

from __future__ import annotations

import argparse
import os
import sys

from hgr_mjx.data import recipes


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='python -m hgr_mjx.data', description=__doc__)
    sub = p.add_subparsers(dest='command', required=True)
    g = sub.add_parser('generate', help='collect a dataset with the batched MJX collectors and write the .npz pair')
    g.add_argument('--dataset', required=True,
                   help='dataset name, e.g. pointmaze-medium-navigate-v0 (see `list`)')
    g.add_argument('--out', default=None,
                   help='output directory (default: the cache, $HGR_MJX_CACHE or ~/.cache/hgr_mjx/datasets)')
    g.add_argument('--seed', type=int, default=0, help='PRNG seed of the collection (default 0)')
    g.add_argument('--episodes', type=int, default=None,
                   help="training episodes (default: the OGBench recipe's N); validation gets N // 10 more")
    g.add_argument('--episode-length', type=int, default=None,
                   help="rows per episode (default: the OGBench recipe's L); shorter ones make smoke-test files")
    g.add_argument('--chunk-steps', type=int, default=100,
                   help='env steps per compiled chunk; only sets how often the progress bar moves')
    g.add_argument('--force', action='store_true', help='overwrite existing files')
    g.add_argument('--expert', default=None,
                   help='ant, antsoccer and humanoid datasets: directory of the trained ant (humanoid) expert '
                        '(default: the one inside the package, written by `python -m hgr_mjx.experts.ant` '
                        '(`.humanoid`))')
    g.add_argument('--ball-expert', default=None,
                   help='antsoccer datasets: directory of the trained dribbling expert (default: the one inside the '
                        'package, written by `python -m hgr_mjx.experts.antball`)')
    sub.add_parser('list', help='list the dataset names and their recipes')
    return p


def main(argv: list[str] | None = None) -> int:
    from hgr_mjx.runtime import use_cpu_xla_flags

    use_cpu_xla_flags()  # before JAX starts its backends (runtime.CPU_XLA_FLAGS)
    args = _parser().parse_args(argv)
    if args.command == 'list':
        for r in recipes.DATASETS.values():
            tag = '' if r.in_ogbench else '  (hgr_mjx extension)'
            print(f'{r.name:36s} {r.num_episodes:6d} x {r.episode_length:5d} rows, noise {r.noise}{tag}')
        return 0

    from tqdm import tqdm

    from hgr_mjx.data import store
    from hgr_mjx.data.generate import generate_dataset
    from hgr_mjx.runtime import enable_compilation_cache

    try:
        recipe = recipes.get(args.dataset)
    except ValueError as e:
        print(f'error: {e}', file=sys.stderr)
        return 2
    out_dir = os.path.expanduser(args.out) if args.out else store.cache_dir()
    path = os.path.join(out_dir, f'{recipe.name}.npz')
    if os.path.exists(path) and not args.force:
        print(f'{path} exists; pass --force to overwrite', file=sys.stderr)
        return 1
    enable_compilation_cache()
    n = recipe.num_episodes if args.episodes is None else args.episodes
    total = (n + max(n // 10, 1)) * (args.episode_length or recipe.episode_length)
    try:
        with tqdm(total=total, unit='step', unit_scale=True, desc=recipe.name) as bar:
            info = generate_dataset(recipe.name, path, seed=args.seed, num_episodes=args.episodes,
                                    chunk_steps=args.chunk_steps, progress=bar.update, expert_dir=args.expert,
                                    episode_length=args.episode_length, ball_expert_dir=args.ball_expert)
    except FileNotFoundError as e:
        print(f'error: {e}', file=sys.stderr)
        return 2
    if 'pick_place_cycles_per_episode' in info:  # play
        what = (f'{info["pick_place_cycles_per_episode"]:.2f} pick-place cycles per episode, '
                f'{100 * info["oracle_success"]:.1f} % of them on target')
    elif 'dribble_fraction' in info:  # soccer
        what = (f'{info["success_steps_per_episode"]:.2f} goals per episode, dribbling in '
                f'{100 * info["dribble_fraction"]:.0f} % of the rows, {info["stuck_events_per_episode"]:.2f} stuck '
                f'events per episode')
    else:
        what = f'{info["success_steps_per_episode"]:.2f} success steps per episode'
    print(f'wrote {path} and {store.val_path(path)} in {info["generation_seconds"]:.1f} s ({what})')
    return 0


if __name__ == '__main__':
    sys.exit(main())

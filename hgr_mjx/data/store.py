"""Where dataset files live: a user path first, then OGBench's data directory, then hgr_mjx's cache;
a dataset found nowhere is generated into the cache (`load`)."""

from __future__ import annotations

import os
from typing import Callable

OGBENCH_DATA_DIR = os.path.join('~', '.ogbench', 'data')


def cache_dir() -> str:
    """hgr_mjx's dataset cache: $HGR_MJX_CACHE, else ~/.cache/hgr_mjx/datasets."""
    return os.path.expanduser(os.environ.get('HGR_MJX_CACHE', os.path.join('~', '.cache', 'hgr_mjx', 'datasets')))


def ogbench_dir() -> str:
    """OGBench's default `dataset_dir` (real files downloaded by `ogbench`): $OGBENCH_DATA_DIR or ~/.ogbench/data."""
    return os.path.expanduser(os.environ.get('OGBENCH_DATA_DIR', OGBENCH_DATA_DIR))


def val_path(train_path: str) -> str:
    """OGBench's validation file beside a training file: name.npz -> name-val.npz."""
    if not train_path.endswith('.npz'):
        raise ValueError(f'{train_path}: a dataset file must end in .npz')
    return train_path[: -len('.npz')] + '-val.npz'


def cache_path(name: str) -> str:
    return os.path.join(cache_dir(), f'{name}.npz')


def find(name: str, user_path: str | None = None) -> tuple[str | None, str]:
    """(path, source) of the first existing file for dataset `name` ('...-v0').

    `user_path` may be a file or a directory holding `{name}.npz`; it must exist (no silent fall
    back). source is 'user', 'ogbench' or 'cache'; path is None (source 'cache') if none exists.
    """
    if user_path is not None:
        p = os.path.expanduser(user_path)
        p = os.path.join(p, f'{name}.npz') if os.path.isdir(p) else p
        if not os.path.exists(p):
            raise FileNotFoundError(f'{p}: no such dataset file')
        return p, 'user'
    for path, source in ((os.path.join(ogbench_dir(), f'{name}.npz'), 'ogbench'), (cache_path(name), 'cache')):
        if os.path.exists(path):
            return path, source
    return None, 'cache'


def load(name: str, user_path: str | None, obs_dim: int, act_dim: int,
         progress: Callable[[int], Callable[[int], None]] | None = None):
    """(Dataset, path, source) of dataset `name`: the file `find` gives, else generated into the cache
    (source 'generated'). `progress(total_env_steps)` returns the generation's per-chunk callback (a
    progress bar's `update`). Raises DatasetError for a file that does not fit (obs_dim, act_dim)."""
    from hgr_mjx.data.dataset import from_npz

    path, source = find(name, user_path)
    if path is None:
        from hgr_mjx.data import recipes
        from hgr_mjx.data.generate import generate_dataset

        path, recipe = cache_path(name), recipes.get(name)
        total = (recipe.num_episodes + recipe.num_val_episodes) * recipe.episode_length
        print(f'dataset: no OGBench file for {name}; generating it with the batched MJX collector into {path}')
        generate_dataset(name, path, progress=progress(total) if progress else None)
        source = 'generated'
    print(f'dataset: {path} ({source})')
    return from_npz(path, obs_dim=obs_dim, action_dim=act_dim), path, source

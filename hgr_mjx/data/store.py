"""Where dataset files live: a user path first, then OGBench's data directory, then hgr_mjx's cache
(paths only; `generate.load` loads a dataset or generates it into the cache)."""

from __future__ import annotations

import os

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

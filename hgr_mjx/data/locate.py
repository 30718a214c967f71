"""Where dataset files live: a user path first, then OGBench's data directory, then the cache."""

from __future__ import annotations

import os

OGBENCH_DATA_DIR = os.path.join('~', '.ogbench', 'data')


def cache_dir() -> str:
    """hgr_mjx's dataset cache: $HGR_MJX_CACHE, else ~/.cache/hgr_mjx/datasets."""
    return os.path.expanduser(os.environ.get('HGR_MJX_CACHE', os.path.join('~', '.cache', 'hgr_mjx', 'datasets')))


def ogbench_dir() -> str:
    """OGBench's default `dataset_dir` (real files downloaded by `ogbench`)."""
    return os.path.expanduser(os.environ.get('OGBENCH_DATA_DIR', OGBENCH_DATA_DIR))


def val_path(train_path: str) -> str:
    """OGBench's validation file beside a training file: name.npz -> name-val.npz."""
    if not train_path.endswith('.npz'):
        raise ValueError(f'{train_path}: a dataset file must end in .npz')
    return train_path[: -len('.npz')] + '-val.npz'


def find_dataset(name: str, user_path: str | None = None) -> tuple[str | None, str]:
    """Return (path, source) of the first existing file for dataset `name`.

    `user_path` may be a file or a directory holding `{name}.npz`. source is 'user', 'ogbench'
    or 'cache'; path is None (source 'cache', the path it would be generated at) if none exists.
    """
    if user_path is not None:  # a path the user named must exist: never fall back silently
        p = os.path.expanduser(user_path)
        p = os.path.join(p, f'{name}.npz') if os.path.isdir(p) else p
        if not os.path.exists(p):
            raise FileNotFoundError(f'{p}: no such dataset file')
        return p, 'user'
    candidates = []
    candidates.append((os.path.join(ogbench_dir(), f'{name}.npz'), 'ogbench'))
    candidates.append((os.path.join(cache_dir(), f'{name}.npz'), 'cache'))
    for path, source in candidates:
        if os.path.exists(path):
            return path, source
    return None, 'cache'


def cache_path(name: str) -> str:
    return os.path.join(cache_dir(), f'{name}.npz')

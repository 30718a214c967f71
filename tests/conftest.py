"""Shared fixtures: one env instance and one compiled step per maze, small generated datasets."""

from __future__ import annotations

import os

from hgr_mjx.runtime import use_cpu_xla_flags

use_cpu_xla_flags()  # before JAX starts its backends (runtime.CPU_XLA_FLAGS says why; its test batches are
# too small for the deadlock that runtime.SERIAL_SCHEDULER avoids)

import jax  # noqa: E402
import pytest  # noqa: E402

from hgr_mjx.data.generate import generate_dataset
from hgr_mjx.runtime import enable_compilation_cache
from hgr_mjx.envs.registry import make_env

enable_compilation_cache(os.environ.get('HGR_MJX_JAX_CACHE'))

# Episodes per generated test dataset: small, but enough for the statistics below.
TEST_EPISODES = {'navigate': 10, 'stitch': 40, 'explore': 10}


@pytest.fixture(scope='session')
def jitted_env():
    """(env, jitted step, jitted physics_step) per maze type, compiled once per session."""
    cache = {}

    def get(maze_type: str):
        if maze_type not in cache:
            env = make_env(f'pointmaze-{maze_type}-v0')
            cache[maze_type] = (env, jax.jit(env.step), jax.jit(env.physics_step))
        return cache[maze_type]

    return get


@pytest.fixture(scope='session')
def generated(tmp_path_factory):
    """Generate small medium-maze datasets of each type once; returns {type: (path, sidecar)}."""
    out = {}
    root = tmp_path_factory.mktemp('datasets')

    def get(dataset_type: str):
        if dataset_type not in out:
            name = f'pointmaze-medium-{dataset_type}-v0'
            path = str(root / f'{name}.npz')
            info = generate_dataset(name, path, seed=1, num_episodes=TEST_EPISODES[dataset_type])
            out[dataset_type] = (path, info)
        return out[dataset_type]

    return get

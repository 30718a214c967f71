"""Generate an OGBench-format dataset pair (train + `-val`) with the batched collectors, and load a
dataset from where `store` finds it or generate it into the cache (`load`)."""

from __future__ import annotations

import dataclasses
import json
import os
import time
from typing import Callable

import jax
import numpy as np

import hgr_mjx
from hgr_mjx.data import collectors, recipes, store
from hgr_mjx.data.dataset import from_npz
from hgr_mjx.data.dataset import save_stored
from hgr_mjx.files import write_json
from hgr_mjx.envs.registry import make_env

STORED_KEYS = ('observations', 'actions', 'terminals', 'qpos', 'qvel')  # the rows of an OGBench file


def expert_records(recipe: recipes.DatasetRecipe, expert_dir: str | None = None,
                   ball_expert_dir: str | None = None) -> dict[str, dict]:
    """What a sidecar says of each expert that a recipe's collector drives (the package's, unless
    `expert_dir` / `ball_expert_dir` name others): whether it is the shipped one, and its measured
    quality, training steps, learner and revision from its expert.json. {} for the point's scripted
    direction."""
    package = {name: collectors.maze.expert_package(name).PACKAGE_DIR for name in recipe.experts}
    chosen = dict(ant=expert_dir, humanoid=expert_dir, antball=ball_expert_dir)  # the locomotion expert, the ball's
    out = {}
    for name in recipe.experts:
        path = chosen.get(name) or package[name]
        with open(os.path.join(path, 'expert.json')) as f:
            meta = json.load(f)
        out[name] = dict(shipped=os.path.abspath(path) == os.path.abspath(package[name]), quality=meta.get('quality'),
                         env_steps=meta.get('env_steps'), algorithm=meta.get('algorithm', 'ppo'),
                         git_revision=meta.get('git_revision'))
    return out


def generate_dataset(name: str, out_path: str, seed: int = 0, num_episodes: int | None = None,
                     chunk_steps: int = 100, progress: Callable[[int], None] | None = None,
                     expert_dir: str | None = None, compress: bool = True, episode_length: int | None = None,
                     ball_expert_dir: str | None = None) -> dict:
    """Collect `name`'s recipe, write `out_path` and its `-val` file plus a JSON sidecar.

    `num_episodes` and `episode_length` override the recipe's N and L (for tests and smoke runs; the
    sidecar's recipe records them).
    `expert_dir` / `ball_expert_dir`: the locomotion (ant or humanoid) and the dribbling expert
    (default: the package's).
    `compress` as in `save_stored`.
    Files appear only once complete: each is written to a temporary name and renamed.
    Returns the sidecar dict.
    """
    recipe = recipes.get(name)
    if episode_length is not None:
        recipe = dataclasses.replace(recipe, episode_length=int(episode_length))
    collector = collectors.get(recipe)
    policy = collector.policy(recipe, expert_dir, ball_expert_dir)
    experts = expert_records(recipe, expert_dir, ball_expert_dir)
    n_train = recipe.num_episodes if num_episodes is None else int(num_episodes)
    n_val = max(n_train // 10, 1)
    env = make_env(recipe.env_name, terminate_at_goal=False)
    start = time.time()
    rows = collectors.collect(env, recipe, jax.random.PRNGKey(seed), n_train + n_val, chunk_steps, progress, policy)
    seconds = time.time() - start
    goals = rows.pop('goals_reached')
    stats = collector.stats(recipe, rows, n_train)
    for k in set(rows) - set(STORED_KEYS):  # the collectors' extras
        rows.pop(k)
    split = n_train * recipe.episode_length
    train = {k: v[:split] for k, v in rows.items()}
    val = {k: v[split:] for k, v in rows.items()}
    vpath = store.val_path(out_path)
    try:
        save_stored(out_path, train, compress)
        save_stored(vpath, val, compress)
    except BaseException:
        for p in (out_path, vpath):
            if os.path.exists(p):
                os.remove(p)
        raise
    sidecar = dict(
        dataset=recipe.name,
        recipe={k: getattr(recipe, k) for k in recipe.__dataclass_fields__},
        num_train_episodes=n_train,
        num_val_episodes=n_val,
        seed=seed,
        hgr_mjx_version=hgr_mjx.__version__,
        jax_version=jax.__version__,
        device=str(jax.devices()[0].device_kind),
        generation_seconds=round(seconds, 2),
        # Steps that ended at the goal; for navigate, each one draws a new goal (= goals reached); for
        # play, plans that ended with their cube on target.
        success_steps_per_episode=float(np.mean(goals[:n_train])),
        **stats,
        experts=experts,
        files=[os.path.basename(out_path), os.path.basename(vpath)],
        compressed=compress,
    )
    write_json(out_path[: -len('.npz')] + '.json', sidecar)
    return sidecar


def load(name: str, user_path: str | None, obs_dim: int, act_dim: int,
         progress: Callable[[int], Callable[[int], None]] | None = None):
    """(Dataset, path, source) of dataset `name`: the file `store.find` gives, else generated into the
    cache (source 'generated'). `progress(total_env_steps)` returns the generation's per-chunk callback
    (a progress bar's `update`). Raises DatasetError for a file that does not fit (obs_dim, act_dim)."""
    path, source = store.find(name, user_path)
    if path is None:
        path, recipe = store.cache_path(name), recipes.get(name)
        total = (recipe.num_episodes + recipe.num_val_episodes) * recipe.episode_length
        print(f'dataset: no OGBench file for {name}; generating it with the batched MJX collector into {path}')
        generate_dataset(name, path, progress=progress(total) if progress else None)
        source = 'generated'
    print(f'dataset: {path} ({source})')
    return from_npz(path, obs_dim=obs_dim, action_dim=act_dim), path, source

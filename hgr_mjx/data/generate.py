"""Generate an OGBench-format dataset pair (train + `-val`) with the batched collectors."""

from __future__ import annotations

import dataclasses
import json
import os
import time
from typing import Callable

import jax
import numpy as np

import hgr_mjx
from hgr_mjx.data import collect, recipes, store
from hgr_mjx.data.dataset import save_stored
from hgr_mjx.files import write_json
from hgr_mjx.envs.registry import make_env

STORED_KEYS = ('observations', 'actions', 'terminals', 'qpos', 'qvel')  # the rows of an OGBench file


def collection_stats(recipe: recipes.DatasetRecipe, rows: dict[str, np.ndarray], n_train: int) -> dict:
    """How the training episodes went, beyond the mean goal count: for navigate, the goals reached
    in each half of an episode (a steady rate means equal halves); for the ant, the fraction of
    rows whose torso is upright (its z axis points up; a flipped ant cannot walk on); for soccer,
    also `soccer.soccer_stats`; for play, `play.play_stats`."""
    out = {}
    length = recipe.episode_length
    if recipe.collector == 'soccer':
        from hgr_mjx.data import soccer

        out.update(soccer.soccer_stats(rows, n_train, length))
    if recipe.collector == 'play':
        from hgr_mjx.data import play

        m = n_train * length
        num_cubes = (rows['observations'].shape[1] - 19) // 9
        return play.play_stats(rows['observations'][:m], rows['plan_end'][:m], rows['plan_success'][:m], num_cubes,
                               length)
    if recipe.dataset_type == 'navigate':
        goal = rows['goal'][: n_train * length].reshape(n_train, length, -1)
        new_goal = np.any(goal[:, 1:] != goal[:, :-1], axis=-1)  # row t + 1 aims at a new goal: t succeeded
        half = (length - 1) // 2
        out['goals_reached_per_episode_half'] = [round(float(new_goal[:, :half].sum(1).mean()), 3),
                                                 round(float(new_goal[:, half:].sum(1).mean()), 3)]
    if recipe.needs_expert:
        q = rows['qpos'][: n_train * length, 3:7]  # the torso quaternion (w, x, y, z)
        up_z = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)
        out['upright_fraction'] = round(float(np.mean(up_z > 0.0)), 4)
    return out


def expert_records(recipe: recipes.DatasetRecipe, expert_dir: str | None = None,
                   ball_expert_dir: str | None = None) -> dict[str, dict]:
    """What a sidecar says of each expert that a recipe's collector drives (the package's, unless
    `expert_dir` / `ball_expert_dir` name others): whether it is the shipped one, and its measured
    quality, training steps, learner and revision from its expert.json. {} for the point's scripted
    direction."""
    from hgr_mjx.experts import ant, antball, humanoid

    package = dict(ant=ant.PACKAGE_DIR, antball=antball.PACKAGE_DIR, humanoid=humanoid.PACKAGE_DIR)
    chosen = dict(ant=expert_dir, humanoid=expert_dir, antball=ball_expert_dir)
    out = {}
    for name in recipe.experts:
        path = chosen[name] or package[name]
        with open(os.path.join(path, 'expert.json')) as f:
            meta = json.load(f)
        out[name] = dict(shipped=os.path.abspath(path) == os.path.abspath(package[name]), quality=meta.get('quality'),
                         env_steps=meta.get('env_steps'), algorithm=meta.get('algorithm', 'ppo'),
                         git_revision=meta.get('git_revision'))
    return out


def load_experts(recipe: recipes.DatasetRecipe, expert_dir: str | None = None, ball_expert_dir: str | None = None):
    """The policy argument of `collect.collect` for a recipe: the point's direction, the ant or the
    humanoid expert (`expert_dir`), or the soccer pair (walk, dribble). FileNotFoundError, naming
    the command that trains it, for an expert that is not there."""
    if not recipe.experts:
        return collect.follow_direction
    if recipe.experts == ('humanoid',):
        from hgr_mjx.experts import humanoid

        return humanoid.load_policy(expert_dir or humanoid.PACKAGE_DIR)
    from hgr_mjx.experts import ant

    walk = ant.load_policy(expert_dir or ant.PACKAGE_DIR)
    if 'antball' not in recipe.experts:
        return walk
    from hgr_mjx.experts import antball

    return walk, antball.load_policy(ball_expert_dir or antball.PACKAGE_DIR)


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
    policy = load_experts(recipe, expert_dir, ball_expert_dir)
    experts = expert_records(recipe, expert_dir, ball_expert_dir)
    n_train = recipe.num_episodes if num_episodes is None else int(num_episodes)
    n_val = max(n_train // 10, 1)
    env = make_env(recipe.env_name, terminate_at_goal=False)
    start = time.time()
    rows = collect.collect(env, recipe, jax.random.PRNGKey(seed), n_train + n_val, chunk_steps, progress, policy)
    seconds = time.time() - start
    goals = rows.pop('goals_reached')
    stats = collection_stats(recipe, rows, n_train)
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

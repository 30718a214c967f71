"""The dataset collectors, by a recipe's `collector` name.

Each module gives `make_collector(env, recipe, policy) -> (init_fn, chunk_fn)` (built on
`rollout.batched`), `policy(recipe, expert_dir, ball_expert_dir)` (what its `make_collector` takes)
and `stats(recipe, rows, n_train)` (what the dataset's sidecar says of its episodes):
  maze    point, ant and humanoid mazes (`maze.py`);
  soccer  the ant and the ball (`soccer.py`);
  play    the cube's scripted play oracle (`play.py`).
Adding a collector is one module and one line in `COLLECTORS`.
"""

from __future__ import annotations

from types import ModuleType
from typing import Callable

import chex
import jax
import numpy as np

from hgr_mjx.data.collectors import maze, play, rollout, soccer
from hgr_mjx.data.recipes import DatasetRecipe

COLLECTORS: dict[str, ModuleType] = {'maze': maze, 'soccer': soccer, 'play': play}


def get(recipe: DatasetRecipe) -> ModuleType:
    """The collector module of a recipe (ValueError naming the valid ones for an unknown name)."""
    if recipe.collector not in COLLECTORS:
        raise ValueError(f'{recipe.name}: unknown collector {recipe.collector!r}; valid: {", ".join(COLLECTORS)}')
    return COLLECTORS[recipe.collector]


def collect(env, recipe: DatasetRecipe, key: jax.Array, num_episodes: int, chunk_steps: int = 100,
            progress: Callable[[int], None] | None = None, policy=None) -> dict[str, np.ndarray]:
    """Collect `num_episodes` episodes of `recipe.episode_length` rows (stored format + stats).

    Returns the stored-format arrays (episode-major rows), plus per row the collector's extras (mazes:
    the oracle 'direction' before noise and the 'goal' it aimed at; play: 'plan_end' and
    'plan_success'; soccer: 'mode', 'stuck' and 'goal'), and 'goals_reached' per episode.
    `policy`: what the collector's `make_collector` takes (None: its `policy(recipe)`, the shipped
    experts); the mazes' (observation, direction) -> action, soccer's pair (walk, dribble), nothing
    for play. `progress(n)` is called after each chunk with the number of env steps done in it.
    """
    chex.assert_shape(key, (2,))
    module = get(recipe)
    init_fn, chunk_fn = module.make_collector(env, recipe, module.policy(recipe) if policy is None else policy)
    return rollout.run(init_fn, chunk_fn, jax.random.split(key, num_episodes), recipe.episode_length, chunk_steps,
                       progress)

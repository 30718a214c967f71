"""How each dataset is generated: OGBench's `data_gen_scripts/commands.sh`, one recipe per dataset name.

Names follow OGBench: the dataset `pointmaze-medium-navigate-v0` is recorded in the env
`pointmaze-medium-v0` (the dataset name with its type word removed).
"""

from __future__ import annotations

import dataclasses

POINT_MAZES = ('medium', 'large', 'giant', 'teleport')
ANT_MAZES = ('medium', 'large', 'giant', 'teleport')
DATASET_TYPES = ('navigate', 'stitch', 'explore')


@dataclasses.dataclass(frozen=True)
class DatasetRecipe:
    """One dataset's recipe.

    Attributes:
      name: dataset name, e.g. 'pointmaze-medium-navigate-v0'.
      env_name: env it is recorded in, e.g. 'pointmaze-medium-v0'.
      maze_type: maze of the env.
      dataset_type: 'navigate', 'stitch' or 'explore'.
      num_episodes: training episodes N; the validation file holds N // 10 more.
      episode_length: rows per episode L (L - 1 transitions); OGBench's `max_episode_steps`.
      noise: std of the Gaussian action noise added before clipping.
      explore_period: steps between new random directions ('explore' only).
      in_ogbench: False for recipes hgr_mjx adds (OGBench ships no pointmaze explore data).
      needs_expert: recorded by a trained locomotion expert (the ant), not by the direction itself.
    """

    name: str
    env_name: str
    maze_type: str
    dataset_type: str
    num_episodes: int
    episode_length: int
    noise: float
    explore_period: int = 10
    in_ogbench: bool = True
    needs_expert: bool = False

    @property
    def num_val_episodes(self) -> int:
        return self.num_episodes // 10


def _point_recipes() -> dict[str, DatasetRecipe]:
    out = {}
    for maze in POINT_MAZES:
        sizes = {
            'navigate': (500, 2001) if maze == 'giant' else (1000, 1001),
            'stitch': (5000, 201),
            # Not an OGBench dataset: hgr_mjx's pointmaze explore uses AntMaze-explore's sizes.
            'explore': (10000, 501),
        }
        for dtype, (n, length) in sizes.items():
            name = f'pointmaze-{maze}-{dtype}-v0'
            out[name] = DatasetRecipe(name=name, env_name=f'pointmaze-{maze}-v0', maze_type=maze, dataset_type=dtype,
                                      num_episodes=n, episode_length=length, noise=0.5, in_ogbench=dtype != 'explore')
    return out


def _ant_recipes() -> dict[str, DatasetRecipe]:
    """OGBench's antmaze recipes: noise 0.2 (navigate, stitch) and 1.0 (explore)."""
    out = {}
    for maze in ANT_MAZES:
        sizes = {'navigate': ((500, 2001) if maze == 'giant' else (1000, 1001), 0.2), 'stitch': ((5000, 201), 0.2)}
        if maze != 'giant':
            sizes['explore'] = ((10000, 501), 1.0)
        for dtype, ((n, length), noise) in sizes.items():
            name = f'antmaze-{maze}-{dtype}-v0'
            out[name] = DatasetRecipe(name=name, env_name=f'antmaze-{maze}-v0', maze_type=maze, dataset_type=dtype,
                                      num_episodes=n, episode_length=length, noise=noise, needs_expert=True)
    return out


DATASETS: dict[str, DatasetRecipe] = {**_point_recipes(), **_ant_recipes()}


def canonical_name(name: str) -> str:
    """'pointmaze-medium-navigate' or '...-v0' -> 'pointmaze-medium-navigate-v0'; ValueError listing the
    valid names otherwise."""
    full = name if name.endswith('-v0') else f'{name}-v0'
    if full not in DATASETS:
        raise ValueError(f'Unknown dataset {name!r}. Valid datasets: {", ".join(sorted(DATASETS))}')
    return full


def get(name: str) -> DatasetRecipe:
    """The recipe of a dataset name (with or without '-v0')."""
    return DATASETS[canonical_name(name)]

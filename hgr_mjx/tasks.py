"""Registry: env names, dataset names and their generation recipes (OGBench `commands.sh`).

Names follow OGBench: an env is `pointmaze-medium-v0`, a dataset is
`pointmaze-medium-navigate-v0`; the training CLI also accepts a task without the version,
`pointmaze-medium-navigate`. The env of a dataset is its name with the type word removed.
"""

from __future__ import annotations

import dataclasses

from hgr_mjx.envs.antmaze import make_antmaze
from hgr_mjx.envs.maze_env import MazeEnv
from hgr_mjx.envs.pointmaze import make_pointmaze

POINT_MAZES = ('medium', 'large', 'giant', 'teleport')
ANT_MAZES = ('medium', 'large', 'giant', 'teleport')
_MAKERS = {'pointmaze': make_pointmaze, 'antmaze': make_antmaze}
DATASET_TYPES = ('navigate', 'stitch', 'explore')


@dataclasses.dataclass(frozen=True)
class DatasetRecipe:
    """How a dataset is generated (OGBench `data_gen_scripts/commands.sh`).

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
        env_name = f'pointmaze-{maze}-v0'
        sizes = {
            'navigate': (500, 2001) if maze == 'giant' else (1000, 1001),
            'stitch': (5000, 201),
            # Not an OGBench dataset: hgr_mjx's pointmaze explore uses AntMaze-explore's sizes.
            'explore': (10000, 501),
        }
        for dtype, (n, length) in sizes.items():
            name = f'pointmaze-{maze}-{dtype}-v0'
            out[name] = DatasetRecipe(
                name=name,
                env_name=env_name,
                maze_type=maze,
                dataset_type=dtype,
                num_episodes=n,
                episode_length=length,
                noise=0.5,
                in_ogbench=dtype != 'explore',
            )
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
ENVS: tuple[str, ...] = (tuple(f'pointmaze-{m}-v0' for m in POINT_MAZES)
                         + tuple(f'antmaze-{m}-v0' for m in ANT_MAZES))


def _unknown(kind: str, name: str, valid) -> ValueError:
    return ValueError(f'Unknown {kind} {name!r}. Valid {kind}s: {", ".join(sorted(valid))}')


def canonical_dataset_name(name: str) -> str:
    """Accept 'pointmaze-medium-navigate' or '...-v0'; raise with the valid names otherwise."""
    full = name if name.endswith('-v0') else f'{name}-v0'
    if full not in DATASETS:
        raise _unknown('dataset', name, DATASETS)
    return full


def dataset_recipe(name: str) -> DatasetRecipe:
    return DATASETS[canonical_dataset_name(name)]


def make_env(env_name: str, **kwargs) -> MazeEnv:
    """Build (cached) an env by OGBench name, e.g. 'pointmaze-medium-v0' or 'antmaze-large-v0'."""
    if env_name not in ENVS:
        raise _unknown('env', env_name, ENVS)
    loco, maze = env_name.split('-')[:2]
    return _MAKERS[loco](maze, **kwargs)


def env_for_dataset(name: str, **kwargs) -> MazeEnv:
    return make_env(dataset_recipe(name).env_name, **kwargs)

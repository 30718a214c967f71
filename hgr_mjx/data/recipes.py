"""How each dataset is generated: OGBench's `data_gen_scripts/commands.sh`, one recipe per dataset name.

Names follow OGBench: the dataset `pointmaze-medium-navigate-v0` is recorded in the env
`pointmaze-medium-v0` (the dataset name with its type word removed).
"""

from __future__ import annotations

import dataclasses

from hgr_mjx.envs.registry import FAMILIES

# each family's variants, declared once beside its factory (envs/registry.py)
POINT_MAZES = FAMILIES['pointmaze'].variants
ANT_MAZES = FAMILIES['antmaze'].variants
HUMANOID_MAZES = FAMILIES['humanoidmaze'].variants
CUBE_TYPES = FAMILIES['cube'].variants
DATASET_TYPES = ('navigate', 'stitch', 'explore', 'play')
# OGBench's generate_manipspace.py: each play episode's stacking probability is U(low, high).
P_STACK = {'single': (0.0, 0.0), 'double': (0.0, 0.25), 'triple': (0.05, 0.35), 'quadruple': (0.1, 0.5)}


@dataclasses.dataclass(frozen=True)
class DatasetRecipe:
    """One dataset's recipe.

    Attributes:
      name: dataset name, e.g. 'pointmaze-medium-navigate-v0'.
      env_name: env it is recorded in, e.g. 'pointmaze-medium-v0'.
      maze_type: maze of the env (None for cube).
      dataset_type: 'navigate', 'stitch', 'explore' or 'play' (cube).
      num_episodes: training episodes N; the validation file holds N // 10 more.
      episode_length: rows per episode L (L - 1 transitions); OGBench's `max_episode_steps`.
      noise: std of the Gaussian action noise added before clipping (mazes); play: the plan
        noise level (cube_plan.NOISE).
      explore_period: steps between new random directions ('explore' only).
      in_ogbench: False for recipes hgr_mjx adds (OGBench ships no pointmaze explore data).
      experts: the trained experts that record it ('ant': the locomotion expert, `experts.ant`;
        'antball': the dribbling expert, `experts.antball`; 'humanoid': `experts.humanoid`); none
        for the point and the cube.
      p_stack: play: each episode's stacking probability is U(p_stack[0], p_stack[1]).
      collector: which collector records it: 'maze' (`data/collectors/maze.py`), 'play' (`data/collectors/play.py`)
        or 'soccer' (`data/collectors/soccer.py`); `data/collectors/__init__.py` maps them.
    """

    name: str
    env_name: str
    maze_type: str | None
    dataset_type: str
    num_episodes: int
    episode_length: int
    noise: float
    explore_period: int = 10
    in_ogbench: bool = True
    experts: tuple[str, ...] = ()
    p_stack: tuple[float, float] = (0.0, 0.0)
    collector: str = 'maze'

    @property
    def needs_expert(self) -> bool:
        return bool(self.experts)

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
                                      num_episodes=n, episode_length=length, noise=noise, experts=('ant',))
    return out


def _cube_recipes() -> dict[str, DatasetRecipe]:
    """OGBench's cube play recipes: 1000 x 1001 rows, the plan oracle at noise 0.1."""
    out = {}
    for n_cubes in CUBE_TYPES:
        name = f'cube-{n_cubes}-play-v0'
        out[name] = DatasetRecipe(name=name, env_name=f'cube-{n_cubes}-v0', maze_type=None, dataset_type='play',
                                  num_episodes=1000, episode_length=1001, noise=0.1, p_stack=P_STACK[n_cubes],
                                  collector='play')
    return out


def _humanoid_recipes() -> dict[str, DatasetRecipe]:
    """OGBench's humanoidmaze recipes: the humanoid expert, action noise 0.2."""
    out = {}
    for maze in HUMANOID_MAZES:
        sizes = {'navigate': (1000, 4001 if maze == 'giant' else 2001),
                 'stitch': (10000 if maze == 'giant' else 5000, 401)}
        for dtype, (n, length) in sizes.items():
            name = f'humanoidmaze-{maze}-{dtype}-v0'
            out[name] = DatasetRecipe(name=name, env_name=f'humanoidmaze-{maze}-v0', maze_type=maze,
                                      dataset_type=dtype, num_episodes=n, episode_length=length, noise=0.2,
                                      experts=('humanoid',))
    return out


def _soccer_recipes() -> dict[str, DatasetRecipe]:
    """OGBench's antsoccer recipes (generate_antsoccer.py): both experts, action noise 0.2."""
    sizes = {('arena', 'navigate'): (1000, 1001), ('medium', 'navigate'): (4000, 1001),
             ('arena', 'stitch'): (5000, 201), ('medium', 'stitch'): (8000, 501)}
    out = {}
    for (maze, dtype), (n, length) in sizes.items():
        name = f'antsoccer-{maze}-{dtype}-v0'
        out[name] = DatasetRecipe(name=name, env_name=f'antsoccer-{maze}-v0', maze_type=maze, dataset_type=dtype,
                                  num_episodes=n, episode_length=length, noise=0.2, experts=('ant', 'antball'),
                                  collector='soccer')
    return out


DATASETS: dict[str, DatasetRecipe] = {**_point_recipes(), **_ant_recipes(), **_cube_recipes(), **_soccer_recipes(),
                                     **_humanoid_recipes()}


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

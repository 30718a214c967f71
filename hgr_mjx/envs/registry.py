"""The env families: each one's factory and the variants it builds, declared beside the factory.

An env is named as OGBench names it, `<family>-<variant>-v0` ('pointmaze-medium-v0', 'cube-single-v0').
Adding a family is its env module (a factory and `VARIANTS`) and one line in `FAMILIES`.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

from hgr_mjx.envs.locomaze import ant, humanoid, point, soccer
from hgr_mjx.envs.manipspace import cube


@dataclasses.dataclass(frozen=True)
class Family:
    """factory(variant, **env kwargs) -> env, and the variants it builds."""

    factory: Callable[..., Any]
    variants: tuple[str, ...]


FAMILIES: dict[str, Family] = {
    'pointmaze': Family(point.make_pointmaze, point.VARIANTS),
    'antmaze': Family(ant.make_antmaze, ant.VARIANTS),
    'antsoccer': Family(soccer.make_antsoccer, soccer.VARIANTS),
    'humanoidmaze': Family(humanoid.make_humanoidmaze, humanoid.VARIANTS),
    'cube': Family(cube.make_cube, cube.VARIANTS),
}


def family_of(env_name: str) -> str:
    """'pointmaze-medium-v0' -> 'pointmaze' (the first word)."""
    return env_name.split('-')[0]


def env_names() -> list[str]:
    """Every env the families build."""
    return sorted(f'{name}-{v}-v0' for name, f in FAMILIES.items() for v in f.variants)


def make_env(env_name: str, **kwargs):
    """An env by OGBench name, from its family's factory (cached per name and kwargs by the factory)."""
    if env_name not in env_names():
        raise ValueError(f'Unknown env {env_name!r}. Valid envs: {", ".join(env_names())}')
    family = family_of(env_name)
    return FAMILIES[family].factory(env_name[len(family) + 1: -len('-v0')], **kwargs)


def solver_limits(env) -> list[int]:
    """[Newton iterations, line-search steps] of the env's MJX model: the solver caps its speed depends on
    (an env_throughput row records them, and experiments/campaign.py prices runs only with rows of the
    caps the env has now)."""
    return [int(env.model.opt.iterations), int(env.model.opt.ls_iterations)]


def contact_slots(env) -> int:
    """The contacts MJX computes per step of the env's model, active or not: with the solver caps, what
    its speed depends on (recorded and matched like `solver_limits`)."""
    from mujoco import mjx

    return int(mjx.make_data(env.model)._impl.contact.dist.shape[0])

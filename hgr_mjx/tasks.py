"""The registry: a task name -> its env, dataset recipe, evaluation protocol and agent overrides.

A task is an OGBench dataset name without the version, e.g. 'pointmaze-medium-navigate'
('-v0' is accepted too). Its settings are `configs/<task>.yaml`:

  dataset: pointmaze-medium-navigate-v0    # the recipe (hgr_mjx/data/recipes.py)
  agents: {hiql: {low_alpha: 3.0, ...}}    # OGBench's per-dataset overrides, per agent
  eval: {episodes_per_task: 50, eval_interval: 100000, report_steps: [800000, 900000, 1000000]}

A task is listed, and can be loaded, only when its env family exists (`envs/registry.py`); adding a
family is one env file and one entry here. Every key is validated on load.
"""

from __future__ import annotations

import dataclasses
import functools
import os

import yaml

from hgr_mjx.data import recipes
from hgr_mjx.data.recipes import DatasetRecipe
from hgr_mjx.envs.registry import FAMILIES, family_of, make_env

CONFIGS_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'configs')

TOP_KEYS = ('dataset', 'agents', 'eval')


@dataclasses.dataclass(frozen=True)
class EvalProtocol:
    """OGBench's evaluation protocol (`impls/main.py`, `hyperparameters.sh`).

    Attributes:
      episodes_per_task: episodes of each of the env's tasks at every evaluation point.
      eval_interval: training steps between evaluation points (the first is before training).
      report_steps: the points whose mean overall success is the reported number.
    """

    episodes_per_task: int = 50
    eval_interval: int = 100_000
    report_steps: tuple[int, ...] = (800_000, 900_000, 1_000_000)


@dataclasses.dataclass(frozen=True)
class Task:
    """A resolved task. `agent_overrides[agent]` are the config values OGBench sets for this dataset."""

    name: str
    dataset: DatasetRecipe
    eval: EvalProtocol
    agent_overrides: dict = dataclasses.field(hash=False, compare=False)

    def make_env(self, **kwargs):
        """The task's env (cached per kwargs), e.g. `max_episode_steps=50` for a short smoke run."""
        return make_env(self.dataset.env_name, **kwargs)

    def overrides(self, agent: str) -> dict:
        """The task's overrides for `agent` ({} where the YAML names none)."""
        return dict(self.agent_overrides.get(agent) or {})


def canonical_name(task: str) -> str:
    """'pointmaze-medium-navigate-v0' or 'pointmaze-medium-navigate' -> 'pointmaze-medium-navigate'."""
    return task.removesuffix('-v0')


def names(configs_dir: str = CONFIGS_DIR) -> list[str]:
    """Every task with a config whose env family exists."""
    out = []
    for f in sorted(os.listdir(configs_dir)):
        if f.endswith('.yaml') and _has_env(_read(os.path.join(configs_dir, f))):
            out.append(f[: -len('.yaml')])
    return out


def _has_env(doc: dict) -> bool:
    """Whether the config's dataset has a recipe whose env family exists (a family still to come has neither)."""
    try:
        recipe = recipes.get(doc['dataset'])
    except ValueError:
        return False
    return family_of(recipe.env_name) in FAMILIES


def get(task: str, configs_dir: str = CONFIGS_DIR) -> Task:
    """The task `task`; ValueError naming the file and the problem for an unknown task or a bad config."""
    return _load(canonical_name(task), configs_dir)


@functools.lru_cache(maxsize=None)
def _load(name: str, configs_dir: str) -> Task:
    path = os.path.join(configs_dir, f'{name}.yaml')
    doc = _read(path) if os.path.exists(path) else None
    if doc is None or not _has_env(doc):
        raise ValueError(f'Unknown task {name!r}. Valid tasks: {", ".join(names(configs_dir))}')
    from hgr_mjx.agents import registry  # agents validate their own keys

    agents = doc.get('agents') or {}
    for agent, overrides in agents.items():
        try:
            registry.make_agent(agent, overrides)
        except ValueError as e:
            raise ValueError(f'{path}: {e}') from e
    ev = doc.get('eval') or {}
    unknown = sorted(set(ev) - {f.name for f in dataclasses.fields(EvalProtocol)})
    if unknown:
        raise ValueError(f'{path}: unknown eval keys {unknown}; valid: {[f.name for f in dataclasses.fields(EvalProtocol)]}')
    protocol = EvalProtocol(**{k: tuple(v) if isinstance(v, list) else int(v) for k, v in ev.items()})
    return Task(name=name, dataset=recipes.get(doc['dataset']), eval=protocol, agent_overrides=agents)


def _read(path: str) -> dict:
    with open(path) as f:
        doc = yaml.safe_load(f) or {}
    unknown = sorted(set(doc) - set(TOP_KEYS))
    if unknown:
        raise ValueError(f'{path}: unknown keys {unknown}; valid: {list(TOP_KEYS)}')
    if 'dataset' not in doc:
        raise ValueError(f'{path}: no dataset named')
    return doc

"""Per-task YAML configs (configs/*.yaml): OGBench's per-dataset overrides, validated on load."""

from __future__ import annotations

import os

import yaml

from hgr_mjx.agents import registry

CONFIGS_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'configs')
TOP_KEYS = ('dataset', 'agents', 'pretrain', 'eval')
EVAL_KEYS = ('episodes_per_task', 'eval_interval', 'report_steps')


def task_name(task: str) -> str:
    """'pointmaze-medium-navigate-v0' or 'pointmaze-medium-navigate' -> 'pointmaze-medium-navigate'."""
    return task[: -len('-v0')] if task.endswith('-v0') else task


def available_tasks(configs_dir: str = CONFIGS_DIR) -> list[str]:
    return sorted(f[: -len('.yaml')] for f in os.listdir(configs_dir) if f.endswith('.yaml'))


def load_task_config(task: str, configs_dir: str = CONFIGS_DIR) -> dict:
    """Read and validate `configs/{task}.yaml`; raise ValueError naming the file and the problem."""
    name = task_name(task)
    path = os.path.join(configs_dir, f'{name}.yaml')
    if not os.path.exists(path):
        raise ValueError(f'Unknown task {task!r}: no {path}. Valid tasks: {", ".join(available_tasks(configs_dir))}')
    with open(path) as f:
        doc = yaml.safe_load(f) or {}
    unknown = sorted(set(doc) - set(TOP_KEYS))
    if unknown:
        raise ValueError(f'{path}: unknown keys {unknown}; valid: {list(TOP_KEYS)}')
    agents = doc.get('agents') or {}
    for agent in agents:
        if agent not in registry.AGENT_NAMES:
            raise ValueError(f'{path}: unknown agent {agent!r}; valid: {list(registry.AGENT_NAMES)}')
    bad_eval = sorted(set(doc.get('eval') or {}) - set(EVAL_KEYS))
    if bad_eval:
        raise ValueError(f'{path}: unknown eval keys {bad_eval}; valid: {list(EVAL_KEYS)}')
    for agent, overrides in agents.items():  # resolving validates keys and goal probabilities
        try:
            registry.make_agent(agent, overrides, doc.get('pretrain') if agent == 'hiql-contrastive' else None)
        except ValueError as e:
            raise ValueError(f'{path}: {e}') from e
    return doc


def resolve_agent(task: str, agent: str, overrides: dict | None = None, pretrain_overrides: dict | None = None,
                  configs_dir: str = CONFIGS_DIR) -> registry.AgentSpec:
    """The agent's Config: its defaults, then the task's YAML, then `overrides` (e.g. from the CLI)."""
    doc = load_task_config(task, configs_dir)
    merged = dict((doc.get('agents') or {}).get(agent) or {})
    merged.update(overrides or {})
    pre = dict(doc.get('pretrain') or {}) if agent == 'hiql-contrastive' else {}
    pre.update(pretrain_overrides or {})
    return registry.make_agent(agent, merged, pre or None)

"""Agent names -> modules, and configs resolved from overrides (the one place that names agents)."""

from __future__ import annotations

import dataclasses
from types import ModuleType
from typing import Any

from hgr_mjx.agents import crl, gcbc, gciql, gcivl, hiql, hiql_contrastive, qrl

MODULES: dict[str, ModuleType] = {'gcbc': gcbc, 'gcivl': gcivl, 'gciql': gciql, 'qrl': qrl, 'crl': crl, 'hiql': hiql,
                                  'hiql-contrastive': hiql_contrastive}
AGENT_NAMES = tuple(MODULES)


@dataclasses.dataclass(frozen=True)
class AgentSpec:
    """A resolved agent: its name, module and Config.

    The module follows the agent contract (agents/__init__.py). `pretrain` is what its optional
    `pretraining(cfg)` names, (module, config), else None.
    """

    name: str
    module: ModuleType
    config: Any

    @property
    def pretrain(self) -> tuple[ModuleType, Any] | None:
        fn = getattr(self.module, 'pretraining', None)
        return None if fn is None else fn(self.config)


def config_fields(name: str) -> set[str]:
    """The Config field names of agent `name`."""
    return {f.name for f in dataclasses.fields(_module(name).Config)}


def _module(name: str) -> ModuleType:
    if name not in MODULES:
        raise ValueError(f'Unknown agent {name!r}. Valid agents: {", ".join(AGENT_NAMES)}')
    return MODULES[name]


def make_agent(name: str, overrides: dict | None = None) -> AgentSpec:
    """Agent `name` with its Config's defaults replaced by `overrides`; an unknown name or key, or a
    value its Config refuses, raises ValueError naming it."""
    module = _module(name)
    fields = {f.name: f for f in dataclasses.fields(module.Config)}
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - set(fields))
    if unknown:
        raise ValueError(f'unknown {name} config keys {unknown}; valid keys: {", ".join(sorted(fields))}')
    defaults = module.Config()
    coerced = {}
    for k, v in overrides.items():
        default = getattr(defaults, k)
        coerced[k] = tuple(v) if isinstance(default, tuple) else type(default)(v)
    try:
        cfg = dataclasses.replace(defaults, **coerced)
    except ValueError as e:
        raise ValueError(f'{name}: {e}') from e
    return AgentSpec(name=name, module=module, config=cfg)

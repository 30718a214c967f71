"""Agent names -> modules and resolved configs, and the fused training scan they all share."""

from __future__ import annotations

import dataclasses
from types import ModuleType
from typing import Any

import jax
import jax.numpy as jnp

from hgr_mjx.agents import contrastive, gcbc, gcivl, hiql
from hgr_mjx.data import sampling
from hgr_mjx.data.dataset import Dataset

MODULES: dict[str, ModuleType] = {'gcbc': gcbc, 'gcivl': gcivl, 'hiql': hiql, 'hiql-contrastive': hiql}
AGENT_NAMES = tuple(MODULES)


@dataclasses.dataclass(frozen=True)
class AgentSpec:
    """A resolved agent: its module, its Config and (hiql-contrastive) the pre-training Config."""

    name: str
    module: ModuleType
    config: Any
    pretrain: contrastive.Config | None = None


def _replace_checked(cfg, overrides: dict, what: str):
    fields = {f.name: f for f in dataclasses.fields(cfg)}
    unknown = sorted(set(overrides) - set(fields))
    if unknown:
        raise ValueError(f'unknown {what} keys {unknown}; valid keys: {", ".join(sorted(fields))}')
    coerced = {}
    for k, v in overrides.items():
        default = getattr(cfg, k)
        coerced[k] = tuple(v) if isinstance(default, tuple) else type(default)(v) if default is not None else v
    return dataclasses.replace(cfg, **coerced)


def make_agent(name: str, overrides: dict | None = None, pretrain_overrides: dict | None = None) -> AgentSpec:
    """Resolve an agent by name with config overrides; unknown names or keys raise ValueError."""
    if name not in MODULES:
        raise ValueError(f'Unknown agent {name!r}. Valid agents: {", ".join(AGENT_NAMES)}')
    module = MODULES[name]
    pretrain = None
    cfg = module.Config()
    if name == 'hiql-contrastive':
        pretrain = _replace_checked(contrastive.Config(), pretrain_overrides or {}, 'pretrain')
        cfg = dataclasses.replace(cfg, **contrastive.hiql_overrides(pretrain))
    elif pretrain_overrides:
        raise ValueError(f'agent {name!r} has no pre-training; pretrain overrides {sorted(pretrain_overrides)} '
                         f'apply only to hiql-contrastive')
    cfg = _replace_checked(cfg, overrides or {}, f'{name} config')
    if pretrain is not None:
        clash = {k: (getattr(cfg, k), v) for k, v in contrastive.hiql_overrides(pretrain).items() if getattr(cfg, k) != v}
        if clash:
            raise ValueError(f'hiql-contrastive: {sorted(clash)} must match the pre-training config; set them '
                             f'there (pretrain keys rep_dim, hidden_dims, normalize)')
    for prefix in ('value', 'actor'):  # HIQL reads only actor_p_randomgoal, as OGBench does
        if hasattr(cfg, f'{prefix}_p_curgoal') and not (name.startswith('hiql') and prefix == 'actor'):
            try:
                sampling.GoalMix.from_config(cfg, prefix)
            except ValueError as e:
                raise ValueError(f'{name}: {prefix}_p_curgoal/trajgoal/randomgoal: {e}') from e
    return AgentSpec(name=name, module=module, config=cfg, pretrain=pretrain)


METRICS_MODES = ('last', 'mean')


def train_steps(module: ModuleType, cfg, state, ds: Dataset, num_steps: int, metrics: str = 'last'):
    """`num_steps` updates in one `lax.scan`, sampling on device; returns (state, metrics).

    metrics 'last' (the default) returns the last update's metrics, which is what OGBench logs at
    each log step; the other updates then compute none, and XLA drops their reductions (154 of
    the 759 ops of a 4-seed HIQL step in the CPU program), at the price of compiling the update
    twice. 'mean' returns every update's metrics averaged over the scan. Both modes give the same
    states up to rounding (the final update of 'last' is compiled apart from the loop).
    Jit it with `static_argnums` for (module, cfg, num_steps, metrics) and the dataset as an
    argument, so the data is not baked into the program.
    """
    if metrics not in METRICS_MODES:
        raise ValueError(f'metrics must be one of {METRICS_MODES}, got {metrics!r}')
    if num_steps < 1:
        raise ValueError(f'num_steps must be >= 1, got {num_steps}')

    def step(s):
        key, k_batch = jax.random.split(s.key)
        with jax.named_scope('sample_batch'):  # named scopes: metadata for benchmarks/step_profile.py
            batch = module.sample_batch(k_batch, ds, cfg)
        return module.update(s.replace(key=key), batch, cfg)

    if metrics == 'mean':
        state, per_step = jax.lax.scan(lambda s, _: step(s), state, None, length=num_steps)
        return state, jax.tree_util.tree_map(jnp.mean, per_step)
    state, _ = jax.lax.scan(lambda s, _: (step(s)[0], None), state, None, length=num_steps - 1)
    return step(state)


train_steps_jit = jax.jit(train_steps, static_argnums=(0, 1, 4, 5), donate_argnums=(2,))

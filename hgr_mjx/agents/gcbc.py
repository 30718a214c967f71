"""GCBC: goal-conditioned behavioural cloning (OGBench `impls/agents/gcbc.py`).

L = -E log pi(a | s, g); g is uniform over the future of the same trajectory; pi sees [s, g].
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from hgr_mjx.agents import nets
from hgr_mjx.agents.common import AgentState, apply_gradients, check_batch, check_config, new_state
from hgr_mjx.data import sampling
from hgr_mjx.data.dataset import Dataset


@dataclasses.dataclass(frozen=True)
class Config:
    """Defaults are OGBench's `get_config()`. Traced: lr, discount."""

    lr: float = 3e-4  # Adam learning rate
    batch_size: int = 1024  # transitions per update
    actor_hidden_dims: tuple[int, ...] = (512, 512, 512)  # pi(a | s, g), no LayerNorm
    discount: float = 0.99  # gamma of geometric goal sampling (unused with the default uniform goals)
    actor_p_curgoal: float = 0.0  # actor goals: the current state ...
    actor_p_trajgoal: float = 1.0  # ... a future state of the same trajectory ...
    actor_p_randomgoal: float = 0.0  # ... or a random dataset state
    actor_geom_sample: bool = False  # trajectory goals geometric (else uniform) in the future
    compute_dtype: str = 'float32'  # 'bfloat16': activations and matmuls in bf16 (nets.py; a deviation)

    def __post_init__(self):
        check_config(self, ('actor',))


def actor_net(cfg: Config, act_dim: int) -> nets.GaussianActor:
    """pi(a | s, g) as a constant-std Gaussian on [s, g]."""
    return nets.GaussianActor(cfg.actor_hidden_dims, act_dim, dtype=nets.compute_dtype(cfg.compute_dtype))


def init(key: jax.Array, obs_dim: int, act_dim: int, cfg: Config = Config()) -> AgentState:
    """A fresh AgentState: the actor's parameters and Adam's state."""
    k_actor, k_state = jax.random.split(key)
    params = {'actor': actor_net(cfg, act_dim).init(k_actor, jnp.zeros((1, 2 * obs_dim)))}
    return new_state(k_state, params, dict(lr=cfg.lr, discount=cfg.discount))


def sample_batch(key: jax.Array, ds: Dataset, hp: dict, cfg: Config = Config()) -> dict:
    """A GC batch with the actor's goal mix for both goal keys; gamma from `hp`."""
    mix = sampling.GoalMix.from_config(cfg, 'actor')
    return sampling.gc_batch(key, ds, cfg.batch_size, mix, mix, hp['discount'])


def actor_loss(params: dict, batch: dict, hp: dict, key: jax.Array, cfg: Config, act_dim: int
               ) -> tuple[jax.Array, dict]:
    """(-E log pi(a | s, g), metrics)."""
    del hp, key
    mean = actor_net(cfg, act_dim).apply(params['actor'], jnp.concatenate([batch['observations'], batch['actor_goals']], -1))
    log_prob = nets.gaussian_log_prob(mean, batch['actions'])
    actor_loss = -log_prob.mean()
    return actor_loss, {'actor/loss': actor_loss, 'actor/bc_log_prob': log_prob.mean(),
                        'actor/mse': jnp.mean((mean - batch['actions']) ** 2)}


def update(state: AgentState, batch: dict, cfg: Config = Config()) -> tuple[AgentState, dict]:
    """One Adam step on the batch; returns (new state, metrics)."""
    check_batch(batch, batch['observations'].shape[-1], ('observations', 'actor_goals'))
    act_dim = batch['actions'].shape[-1]
    state, _, metrics = apply_gradients(state, lambda *a: actor_loss(*a, cfg=cfg, act_dim=act_dim), batch)
    return state, metrics


def act(params, obs: jax.Array, goal: jax.Array, key: jax.Array, temperature, cfg: Config = Config()) -> jax.Array:
    """Sample from pi(. | s, g) at `temperature` (0 = the mean), clipped to [-1, 1]."""
    mean = actor_net(cfg, nets.GaussianActor.output_dim(params['actor'])).apply(params['actor'], jnp.concatenate([obs, goal], -1))
    return jnp.clip(nets.gaussian_sample(key, mean, temperature), -1.0, 1.0)

"""GCIQL: goal-conditioned implicit Q-learning with a DDPG+BC actor (OGBench `impls/agents/gciql.py`).

  L_V = E[expectile_tau(min(Qbar_1, Qbar_2)(s, a, g) - V(s, g))]          (one V head, target Q)
  L_Q = E[sum_i (r + gamma m V(s', g) - Q_i(s, a, g))^2]                    (V online, no grad)
  L_pi = -E[Q(s, clip(mu(s, g_a)), g_a)] / sg(E|Q|) - alpha E[log pi(a | s, g_a)]   (Q = min of 2 heads)

Goals: g = value goals (0.2 current, 0.5 trajectory, geometric, 0.3 random), g_a = actor goals.
Only the critic has a target copy (Polyak, from the pre-update online critic, as OGBench).
"""

from __future__ import annotations

import dataclasses

import flax.linen as nn
import jax
import jax.numpy as jnp

from hgr_mjx.agents import gcbc, nets
from hgr_mjx.agents.common import (AgentState, apply_gradients, check_batch, check_config, ddpg_bc_actor_loss, expectile_loss, new_state,
                                   polyak)
from hgr_mjx.data import sampling
from hgr_mjx.data.dataset import Dataset


@dataclasses.dataclass(frozen=True)
class Config:
    """Defaults are OGBench's `get_config()`. Traced: lr, discount, tau, expectile, alpha."""

    lr: float = 3e-4  # Adam learning rate
    batch_size: int = 1024  # transitions per update
    actor_hidden_dims: tuple[int, ...] = (512, 512, 512)  # pi(a | s, g), no LayerNorm, constant std
    value_hidden_dims: tuple[int, ...] = (512, 512, 512)  # V(s, g) and each of the two Q(s, a, g) heads, LayerNorm
    discount: float = 0.99  # gamma of the TD target and of geometric goal sampling
    tau: float = 0.005  # target critic Polyak rate
    expectile: float = 0.9  # of the value loss
    alpha: float = 0.3  # BC coefficient of the DDPG+BC actor
    value_p_curgoal: float = 0.2  # value goals: the current state ...
    value_p_trajgoal: float = 0.5  # ... a future state of the same trajectory ...
    value_p_randomgoal: float = 0.3  # ... or a random dataset state
    value_geom_sample: bool = True  # trajectory value goals geometric (else uniform) in the future
    actor_p_curgoal: float = 0.0  # actor goals: the current state ...
    actor_p_trajgoal: float = 1.0  # ... a future state of the same trajectory ...
    actor_p_randomgoal: float = 0.0  # ... or a random dataset state
    actor_geom_sample: bool = False  # trajectory actor goals geometric (else uniform) in the future
    gc_negative: bool = True  # reward 0 at the goal, -1 elsewhere (else 1 and 0)
    compute_dtype: str = 'float32'  # 'bfloat16': activations and matmuls in bf16 (nets.py; a deviation)

    def __post_init__(self):
        check_config(self)


FROZEN = ('target_critic',)  # Polyak-averaged, never trained


@dataclasses.dataclass(frozen=True)
class Nets:
    value: nn.Module  # V(s, g): one head
    critic: nn.Module  # Q(s, a, g): two heads (critic and target_critic parameters)
    actor: nn.Module  # pi(a | s, g)


def networks(cfg: Config, act_dim: int) -> Nets:
    dtype = nets.compute_dtype(cfg.compute_dtype)
    return Nets(value=nets.ValueEnsemble(cfg.value_hidden_dims, num_heads=1, dtype=dtype),
                critic=nets.ValueEnsemble(cfg.value_hidden_dims, num_heads=2, dtype=dtype),
                actor=nets.GaussianActor(cfg.actor_hidden_dims, act_dim, dtype=dtype))


def init(key: jax.Array, obs_dim: int, act_dim: int, cfg: Config = Config()) -> AgentState:
    """A fresh AgentState: V, the twin critic and its target copy, the actor, Adam's state."""
    k_v, k_q, k_a, k_state = jax.random.split(key, 4)
    n = networks(cfg, act_dim)
    sg = jnp.zeros((1, 2 * obs_dim))
    q_params = n.critic.init(k_q, jnp.zeros((1, 2 * obs_dim + act_dim)))
    params = {'value': n.value.init(k_v, sg), 'critic': q_params,
              'target_critic': jax.tree_util.tree_map(jnp.copy, q_params), 'actor': n.actor.init(k_a, sg)}
    return new_state(k_state, params, dict(lr=cfg.lr, discount=cfg.discount, tau=cfg.tau, expectile=cfg.expectile,
                                           alpha=cfg.alpha), FROZEN)


def sample_batch(key: jax.Array, ds: Dataset, hp: dict, cfg: Config = Config()) -> dict:
    """A GC batch with the value and actor goal mixes of the config; gamma from `hp`."""
    vmix, amix = sampling.GoalMix.from_config(cfg, 'value'), sampling.GoalMix.from_config(cfg, 'actor')
    return sampling.gc_batch(key, ds, cfg.batch_size, vmix, amix, hp['discount'], cfg.gc_negative)


def _v(n: Nets, params, s, g) -> jax.Array:
    return n.value.apply(params, jnp.concatenate([s, g], -1))[0]


def _q(n: Nets, params, s, a, g) -> jax.Array:
    """(2, B): both critic heads on [s, g, a] (OGBench's input order)."""
    return n.critic.apply(params, jnp.concatenate([s, g, a], -1))


def value_loss(params: dict, batch: dict, hp: dict, n: Nets) -> tuple[jax.Array, dict]:
    """Expectile regression of V(s, g) toward the target critic's min over heads (no gradient)."""
    s, a, g = batch['observations'], batch['actions'], batch['value_goals']
    q = jnp.min(_q(n, jax.lax.stop_gradient(params['target_critic']), s, a, g), axis=0)
    v = _v(n, params['value'], s, g)
    loss = expectile_loss(q - v, q - v, hp['expectile']).mean()
    return loss, {'value/loss': loss, 'value/v_mean': v.mean(), 'value/v_max': v.max(), 'value/v_min': v.min()}


def critic_loss(params: dict, batch: dict, hp: dict, n: Nets) -> tuple[jax.Array, dict]:
    """Both Q heads regress r + gamma m V(s', g), V online without gradient."""
    s, s2, a, g = batch['observations'], batch['next_observations'], batch['actions'], batch['value_goals']
    target = batch['rewards'] + hp['discount'] * batch['masks'] * _v(n, jax.lax.stop_gradient(params['value']), s2, g)
    q = _q(n, params['critic'], s, a, g)
    loss = ((q - target) ** 2).sum(0).mean()
    return loss, {'critic/loss': loss, 'critic/q_mean': target.mean(), 'critic/q_max': target.max(),
                  'critic/q_min': target.min()}


def actor_loss(params: dict, batch: dict, hp: dict, n: Nets) -> tuple[jax.Array, dict]:
    """DDPG+BC: the critic (no gradient) at the actor's clipped mean action, plus alpha x BC."""
    frozen = jax.lax.stop_gradient(params['critic'])
    return ddpg_bc_actor_loss(n.actor, params['actor'], batch, hp['alpha'],
                              lambda s, a, g: jnp.min(_q(n, frozen, s, a, g), axis=0))


def total_loss(params: dict, batch: dict, hp: dict, key: jax.Array, cfg: Config, act_dim: int
               ) -> tuple[jax.Array, dict]:
    """value_loss + critic_loss + actor_loss, with the three terms' metrics."""
    del key
    n = networks(cfg, act_dim)
    (lv, mv), (lq, mq), (la, ma) = (f(params, batch, hp, n) for f in (value_loss, critic_loss, actor_loss))
    return lv + lq + la, {**mv, **mq, **ma}


def update(state: AgentState, batch: dict, cfg: Config = Config()) -> tuple[AgentState, dict]:
    """One Adam step, then the Polyak target-critic update; returns (new state, metrics)."""
    check_batch(batch, batch['observations'].shape[-1], ('observations', 'next_observations', 'value_goals', 'actor_goals'))
    act_dim = batch['actions'].shape[-1]
    state, old, metrics = apply_gradients(state, lambda *a: total_loss(*a, cfg=cfg, act_dim=act_dim), batch,
                                          frozen=FROZEN)
    target = polyak(old['critic'], old['target_critic'], state.hparams['tau'])  # OGBench: pre-update online params
    return state.replace(params={**state.params, 'target_critic': target}), metrics


def act(params, obs: jax.Array, goal: jax.Array, key: jax.Array, temperature, cfg: Config = Config()) -> jax.Array:
    """The same flat goal-conditioned actor as GCBC's (it reads only `actor_hidden_dims`)."""
    return gcbc.act(params, obs, goal, key, temperature, cfg)


def scores(params, obs: jax.Array, goals: jax.Array, cfg: Config = Config()) -> dict:
    """How near each goal looks from each state (larger = nearer): {'value': V(s, g)}."""
    return {'value': _v(networks(cfg, 1), params['value'], obs, goals)}

"""GCIVL: goal-conditioned implicit V-learning with AWR (OGBench `impls/agents/gcivl.py`).

  q = r + gamma m min(Vbar_1, Vbar_2)(s', g);  adv = q - mean(Vbar_1, Vbar_2)(s, g)
  L_V = sum_i E[w(adv) (r + gamma m Vbar_i(s', g) - V_i(s, g))^2],  w = tau_e if adv >= 0 else 1 - tau_e
  L_pi = -E[min(exp(alpha (V(s', g_a) - V(s, g_a))), 100) log pi(a | s, g_a)]  (V online, no grad)
"""

from __future__ import annotations

import dataclasses

import flax.linen as nn
import jax
import jax.numpy as jnp

from hgr_mjx.agents import gcbc, nets
from hgr_mjx.agents.common import AgentState, apply_gradients, awr_weights, check_batch, check_config, expectile_loss, new_state, polyak
from hgr_mjx.data import sampling
from hgr_mjx.data.dataset import Dataset


@dataclasses.dataclass(frozen=True)
class Config:
    """Defaults are OGBench's `get_config()`. Traced: lr, discount, tau, expectile, alpha."""

    lr: float = 3e-4  # Adam learning rate
    batch_size: int = 1024  # transitions per update
    actor_hidden_dims: tuple[int, ...] = (512, 512, 512)  # pi(a | s, g), no LayerNorm
    value_hidden_dims: tuple[int, ...] = (512, 512, 512)  # each of the two V heads
    discount: float = 0.99  # gamma of the TD target and of geometric goal sampling
    tau: float = 0.005  # target Polyak rate
    expectile: float = 0.9  # of the value loss
    alpha: float = 10.0  # AWR temperature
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


FROZEN = ('target_value',)  # Polyak-averaged, never trained


def _nets(cfg: Config, act_dim: int):
    dtype = nets.compute_dtype(cfg.compute_dtype)
    return (nets.ValueEnsemble(cfg.value_hidden_dims, dtype=dtype),
            nets.GaussianActor(cfg.actor_hidden_dims, act_dim, dtype=dtype))


def init(key: jax.Array, obs_dim: int, act_dim: int, cfg: Config = Config()) -> AgentState:
    """A fresh AgentState: value heads, their target copy, the actor, Adam's state."""
    k_v, k_a, k_state = jax.random.split(key, 3)
    value, actor = _nets(cfg, act_dim)
    x = jnp.zeros((1, 2 * obs_dim))
    v_params = value.init(k_v, x)
    params = {'value': v_params, 'target_value': jax.tree_util.tree_map(jnp.copy, v_params), 'actor': actor.init(k_a, x)}
    return new_state(k_state, params, dict(lr=cfg.lr, discount=cfg.discount, tau=cfg.tau, expectile=cfg.expectile,
                                           alpha=cfg.alpha), FROZEN)


def sample_batch(key: jax.Array, ds: Dataset, hp: dict, cfg: Config = Config()) -> dict:
    """A GC batch with the value and actor goal mixes of the config; gamma from `hp`."""
    vmix, amix = sampling.GoalMix.from_config(cfg, 'value'), sampling.GoalMix.from_config(cfg, 'actor')
    return sampling.gc_batch(key, ds, cfg.batch_size, vmix, amix, hp['discount'], cfg.gc_negative)


def ivl_value_loss(v, next_v_t, v_t, rewards, masks, discount, expectile):
    """GCIVL/HIQL value loss from online heads v (2, B) and target heads next_v_t, v_t (2, B)."""
    q = rewards + discount * masks * jnp.min(next_v_t, axis=0)
    adv = q - v_t.mean(0)
    qs = rewards + discount * masks * next_v_t
    loss = expectile_loss(adv, qs - v, expectile).mean(axis=-1).sum()
    return loss, adv


def _v(value: nn.Module, value_params, s: jax.Array, g: jax.Array) -> jax.Array:
    return value.apply(value_params, jnp.concatenate([s, g], -1))


def value_loss(params: dict, batch: dict, hp: dict, value: nn.Module) -> tuple[jax.Array, dict]:
    """The expectile loss of the online heads at (s, g) against the target heads (no gradient)."""
    s, s2, g = batch['observations'], batch['next_observations'], batch['value_goals']
    target = jax.lax.stop_gradient(params['target_value'])
    v = _v(value, params['value'], s, g)
    loss, _ = ivl_value_loss(v, _v(value, target, s2, g), _v(value, target, s, g), batch['rewards'], batch['masks'],
                             hp['discount'], hp['expectile'])
    return loss, {'value/loss': loss, 'value/v_mean': v.mean(), 'value/v_max': v.max(), 'value/v_min': v.min()}


def actor_loss(params: dict, batch: dict, hp: dict, value: nn.Module, actor: nn.Module) -> tuple[jax.Array, dict]:
    """AWR with A = V(s', g_a) - V(s, g_a) from the online value's mean head, without gradient."""
    s, s2, ga = batch['observations'], batch['next_observations'], batch['actor_goals']
    v_params = jax.lax.stop_gradient(params['value'])
    adv = _v(value, v_params, s2, ga).mean(0) - _v(value, v_params, s, ga).mean(0)
    w = awr_weights(adv, hp['alpha'])
    mean = actor.apply(params['actor'], jnp.concatenate([s, ga], -1))
    log_prob = nets.gaussian_log_prob(mean, batch['actions'])
    loss = -(w * log_prob).mean()
    return loss, {'actor/loss': loss, 'actor/adv': adv.mean(), 'actor/bc_log_prob': log_prob.mean(),
                  'actor/weight_mean': w.mean(), 'actor/mse': jnp.mean((mean - batch['actions']) ** 2)}


def total_loss(params: dict, batch: dict, hp: dict, key: jax.Array, cfg: Config, act_dim: int
               ) -> tuple[jax.Array, dict]:
    """value_loss + actor_loss, with both terms' metrics."""
    del key
    value, actor = _nets(cfg, act_dim)
    lv, mv = value_loss(params, batch, hp, value)
    la, ma = actor_loss(params, batch, hp, value, actor)
    return lv + la, {**mv, **ma}


def update(state: AgentState, batch: dict, cfg: Config = Config()) -> tuple[AgentState, dict]:
    """One Adam step, then the Polyak target update; returns (new state, metrics)."""
    check_batch(batch, batch['observations'].shape[-1], ('observations', 'next_observations', 'value_goals', 'actor_goals'))
    act_dim = batch['actions'].shape[-1]
    state, old, metrics = apply_gradients(state, lambda *a: total_loss(*a, cfg=cfg, act_dim=act_dim), batch,
                                          frozen=FROZEN)
    target = polyak(old['value'], old['target_value'], state.hparams['tau'])  # OGBench: pre-update online params
    return state.replace(params={**state.params, 'target_value': target}), metrics


def act(params, obs: jax.Array, goal: jax.Array, key: jax.Array, temperature, cfg: Config = Config()) -> jax.Array:
    """The same flat goal-conditioned actor as GCBC's (it reads only `actor_hidden_dims`)."""
    return gcbc.act(params, obs, goal, key, temperature, cfg)


def scores(params, obs: jax.Array, goals: jax.Array, cfg: Config = Config()) -> dict:
    """How near each goal looks from each state (larger = nearer): {'value': V(s, g)}, the heads' mean."""
    value, _ = _nets(cfg, 1)
    return {'value': _v(value, params['value'], obs, goals).mean(0)}

"""GCIVL: goal-conditioned implicit V-learning with AWR (OGBench `impls/agents/gcivl.py`).

  q = r + gamma m min(Vbar_1, Vbar_2)(s', g);  adv = q - mean(Vbar_1, Vbar_2)(s, g)
  L_V = sum_i E[w(adv) (r + gamma m Vbar_i(s', g) - V_i(s, g))^2],  w = tau_e if adv >= 0 else 1 - tau_e
  L_pi = -E[min(exp(alpha (V(s', g_a) - V(s, g_a))), 100) log pi(a | s, g_a)]  (V online, no grad)
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from hgr_mjx.agents import gcbc, nets
from hgr_mjx.agents.common import AgentState, apply_gradients, awr_weights, check_batch, expectile_loss, new_state, polyak
from hgr_mjx.data import sampling
from hgr_mjx.data.dataset import Dataset


@dataclasses.dataclass(frozen=True)
class Config:
    """Defaults are OGBench's `get_config()`."""

    lr: float = 3e-4
    batch_size: int = 1024
    actor_hidden_dims: tuple[int, ...] = (512, 512, 512)
    value_hidden_dims: tuple[int, ...] = (512, 512, 512)
    discount: float = 0.99
    tau: float = 0.005  # target Polyak rate
    expectile: float = 0.9
    alpha: float = 10.0  # AWR temperature
    value_p_curgoal: float = 0.2
    value_p_trajgoal: float = 0.5
    value_p_randomgoal: float = 0.3
    value_geom_sample: bool = True
    actor_p_curgoal: float = 0.0
    actor_p_trajgoal: float = 1.0
    actor_p_randomgoal: float = 0.0
    actor_geom_sample: bool = False
    gc_negative: bool = True  # reward 0 at the goal, -1 elsewhere
    compute_dtype: str = 'float32'  # 'bfloat16': activations and matmuls in bf16 (nets.py)

    def __post_init__(self):
        nets.compute_dtype(self.compute_dtype)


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


def sample_batch(key: jax.Array, ds: Dataset, cfg: Config = Config()) -> dict:
    """A GC batch with the value and actor goal mixes of the config."""
    vmix, amix = sampling.GoalMix.from_config(cfg, 'value'), sampling.GoalMix.from_config(cfg, 'actor')
    return sampling.gc_batch(key, ds, cfg.batch_size, vmix, amix, cfg.discount, cfg.gc_negative)


def ivl_value_loss(v, next_v_t, v_t, rewards, masks, discount, expectile):
    """GCIVL/HIQL value loss from online heads v (2, B) and target heads next_v_t, v_t (2, B)."""
    q = rewards + discount * masks * jnp.min(next_v_t, axis=0)
    adv = q - v_t.mean(0)
    qs = rewards + discount * masks * next_v_t
    loss = expectile_loss(adv, qs - v, expectile).mean(axis=-1).sum()
    return loss, adv


def loss(params: dict, batch: dict, hparams: dict, key: jax.Array, cfg: Config, act_dim: int
         ) -> tuple[jax.Array, dict]:
    """(expectile value loss + AWR actor loss, metrics)."""
    del key
    value, actor = _nets(cfg, act_dim)
    s, s2, g, ga = batch['observations'], batch['next_observations'], batch['value_goals'], batch['actor_goals']
    b = s.shape[0]
    # Target heads at (s', g) and (s, g) in one forward pass.
    tv = value.apply(params['target_value'], jnp.concatenate([jnp.concatenate([s2, g], -1), jnp.concatenate([s, g], -1)]))
    tv = jax.lax.stop_gradient(tv)
    v = value.apply(params['value'], jnp.concatenate([s, g], -1))
    v_loss, _ = ivl_value_loss(v, tv[:, :b], tv[:, b:], batch['rewards'], batch['masks'], hparams['discount'],
                               hparams['expectile'])
    # Actor advantage from the online value without gradient, (s, g_a) and (s', g_a) in one pass.
    av = value.apply(jax.lax.stop_gradient(params['value']),
                     jnp.concatenate([jnp.concatenate([s, ga], -1), jnp.concatenate([s2, ga], -1)])).mean(0)
    adv = av[b:] - av[:b]
    w = awr_weights(adv, hparams['alpha'])
    mean = actor.apply(params['actor'], jnp.concatenate([s, ga], -1))
    log_prob = nets.gaussian_log_prob(mean, batch['actions'])
    a_loss = -(w * log_prob).mean()
    metrics = {'value/loss': v_loss, 'value/v_mean': v.mean(), 'value/v_max': v.max(), 'value/v_min': v.min(),
               'actor/loss': a_loss, 'actor/adv': adv.mean(), 'actor/bc_log_prob': log_prob.mean(),
               'actor/weight_mean': w.mean(), 'actor/mse': jnp.mean((mean - batch['actions']) ** 2)}
    return v_loss + a_loss, metrics


def update(state: AgentState, batch: dict, cfg: Config = Config()) -> tuple[AgentState, dict]:
    """One Adam step, then the Polyak target update; returns (new state, metrics)."""
    check_batch(batch, batch['observations'].shape[-1], ('observations', 'next_observations', 'value_goals', 'actor_goals'))
    act_dim = batch['actions'].shape[-1]
    state, old, metrics = apply_gradients(state, lambda *a: loss(*a, cfg=cfg, act_dim=act_dim), batch, frozen=FROZEN)
    target = polyak(old['value'], old['target_value'], state.hparams['tau'])  # OGBench: pre-update online params
    return state.replace(params={**state.params, 'target_value': target}), metrics


def act(params, obs: jax.Array, goal: jax.Array, key: jax.Array, temperature, cfg: Config = Config()) -> jax.Array:
    """The same flat goal-conditioned actor as GCBC's (it reads only `actor_hidden_dims`)."""
    return gcbc.act(params, obs, goal, key, temperature, cfg)

"""HIQL: hierarchical implicit Q-learning (OGBench `impls/agents/hiql.py`).

  phi(x) = LengthNormalize(MLP(512, 512, 512, rep_dim; LN)(x)) on x = [s; g] (one instance, `goal_rep`);
  V(s, g) = twin-head MLP(512, 512, 512, 1; LN) on [s, phi([s; g])], trained with GCIVL's value loss
    (expectile 0.7); the target V has the target MLP weights and the online phi, without gradient;
    phi is trained by the online value loss only (and the low actor's with `low_actor_rep_grad`);
  pi_l(a | s, phi([s; w])), w = s_{min(t+k, final)}: AWR with A_l = V(s', w) - V(s, w);
  pi_h(z | s, g): a Gaussian over rep_dim regressed onto phi([s; s_tgt]), AWR with A_h = V(s_tgt, g) - V(s, g).
One Adam over value_loss + low_actor_loss + high_actor_loss; target <- tau * (pre-update online) +
(1 - tau) * target. Acting re-plans every step: z = mean of pi_h, length-normalised; a = mean of pi_l(z).

The losses see states and goals through an `Encoding`, so the paper's method
(`agents/hiql_contrastive.py`) is these losses with its frozen encoders in place of phi.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp

from hgr_mjx.agents import nets
from hgr_mjx.agents.common import AgentState, apply_gradients, awr_weights, check_batch, check_config, new_state, polyak
from hgr_mjx.agents.gcivl import ivl_value_loss
from hgr_mjx.data import sampling
from hgr_mjx.data.dataset import Dataset


@dataclasses.dataclass(frozen=True)
class Config:
    """Defaults are OGBench's HIQL `get_config()`. Traced: lr, discount, tau, expectile, the alphas."""

    lr: float = 3e-4  # Adam learning rate
    batch_size: int = 1024  # transitions per update
    actor_hidden_dims: tuple[int, ...] = (512, 512, 512)  # pi_l and pi_h, each
    value_hidden_dims: tuple[int, ...] = (512, 512, 512)  # V heads, and phi's hidden layers
    discount: float = 0.99  # gamma of the TD target and of geometric goal sampling
    tau: float = 0.005  # target Polyak rate
    expectile: float = 0.7  # of the value loss
    low_alpha: float = 3.0  # AWR temperature of pi_l
    high_alpha: float = 3.0  # AWR temperature of pi_h
    subgoal_steps: int = 25  # k: the low actor's subgoal is k steps ahead
    rep_dim: int = 10  # size of the goal code phi([s; g])
    low_actor_rep_grad: bool = False  # True: the low actor's loss trains phi too (OGBench: pixel runs only)
    value_p_curgoal: float = 0.2  # value goals: the current state ...
    value_p_trajgoal: float = 0.5  # ... a future state of the same trajectory ...
    value_p_randomgoal: float = 0.3  # ... or a random dataset state
    value_geom_sample: bool = True  # trajectory value goals geometric (else uniform) in the future
    actor_p_curgoal: float = 0.0  # high-actor goals: ignored by HIQL's sampler, as in OGBench
    actor_p_trajgoal: float = 1.0  # high-actor goals from the same trajectory ...
    actor_p_randomgoal: float = 0.0  # ... or random
    actor_geom_sample: bool = False  # trajectory high-actor goals geometric (else uniform) in the future
    gc_negative: bool = True  # reward 0 at the goal, -1 elsewhere (else 1 and 0)
    compute_dtype: str = 'float32'  # 'bfloat16': activations and matmuls in bf16 (nets.py; a deviation)

    def __post_init__(self):
        check_config(self, ('value',))  # the actor's mix is ignored by HIQL's sampler, as in OGBench


class Networks(NamedTuple):
    """HIQL's flax modules; `goal_rep` is None where an `Encoding` brings its own codes."""

    value: nn.Module
    low_actor: nn.Module
    high_actor: nn.Module
    goal_rep: nn.Module | None


@dataclasses.dataclass(frozen=True)
class Encoding:
    """How the networks see states and goals; each function takes the full parameter tree.

    Attributes:
      state: (params, s) -> what V and pi_l see of the state.
      goal: (params, s, g) -> the goal code: V's and pi_l's goal input, and pi_h's output space.
      high: (params, s, g) -> pi_h's input.
      normalize: whether pi_h's output is length-normalised when acting (as the codes are).
    """

    state: Callable
    goal: Callable
    high: Callable
    normalize: bool = True

    def pair(self, params: dict, s: jax.Array, g: jax.Array) -> jax.Array:
        """[state(s), goal(s, g)]: the input of V and pi_l."""
        return jnp.concatenate([self.state(params, s), self.goal(params, s, g)], -1)


def _goal_rep(cfg: Config) -> nn.Module:
    return nets.Encoder(cfg.value_hidden_dims, cfg.rep_dim, dtype=nets.compute_dtype(cfg.compute_dtype))


def networks(cfg: Config, act_dim: int, with_goal_rep: bool = True) -> Networks:
    dtype = nets.compute_dtype(cfg.compute_dtype)
    return Networks(value=nets.ValueEnsemble(cfg.value_hidden_dims, dtype=dtype),
                    low_actor=nets.GaussianActor(cfg.actor_hidden_dims, act_dim, dtype=dtype),
                    high_actor=nets.GaussianActor(cfg.actor_hidden_dims, cfg.rep_dim, dtype=dtype),
                    goal_rep=_goal_rep(cfg) if with_goal_rep else None)


def encoding(cfg: Config) -> Encoding:
    """HIQL's own: V and pi_l see [s, phi([s; g])], pi_h sees [s, g]."""
    goal_rep = _goal_rep(cfg)
    return Encoding(state=lambda p, s: s,
                    goal=lambda p, s, g: goal_rep.apply(p['goal_rep'], jnp.concatenate([s, g], -1)),
                    high=lambda p, s, g: jnp.concatenate([s, g], -1))


FROZEN = ('target_value',)  # Polyak-averaged, never trained


def init_params(key: jax.Array, nn_: Networks, state_dim: int, high_in_dim: int, rep_dim: int) -> dict:
    """Value (and its target copy), low and high actors for inputs of these sizes."""
    k_v, k_low, k_high = jax.random.split(key, 3)
    code = jnp.zeros((1, state_dim + rep_dim))
    value = nn_.value.init(k_v, code)
    return dict(value=value, target_value=jax.tree_util.tree_map(jnp.copy, value),  # own buffers (donation)
                low_actor=nn_.low_actor.init(k_low, code), high_actor=nn_.high_actor.init(k_high, jnp.zeros((1, high_in_dim))))


def hparams(cfg: Config) -> dict:
    """The traced hyperparameters (AgentState.hparams)."""
    return dict(lr=cfg.lr, discount=cfg.discount, tau=cfg.tau, expectile=cfg.expectile, low_alpha=cfg.low_alpha,
                high_alpha=cfg.high_alpha)


def init(key: jax.Array, obs_dim: int, act_dim: int, cfg: Config = Config()) -> AgentState:
    """A fresh AgentState: phi (goal_rep), the value heads and their target, both actors, Adam's state."""
    k_rep, k_rest, k_state = jax.random.split(key, 3)
    nn_ = networks(cfg, act_dim)
    params = init_params(k_rest, nn_, obs_dim, 2 * obs_dim, cfg.rep_dim)
    params['goal_rep'] = nn_.goal_rep.init(k_rep, jnp.zeros((1, 2 * obs_dim)))
    return new_state(k_state, params, hparams(cfg), FROZEN)


def sample_batch(key: jax.Array, ds: Dataset, hp: dict, cfg: Config = Config()) -> dict:
    """A hierarchical batch (value goals, low-actor subgoals, high-actor goals and targets); gamma from `hp`."""
    return sampling.hierarchical_batch(key, ds, cfg.batch_size, sampling.GoalMix.from_config(cfg, 'value'),
                                       cfg.actor_p_randomgoal, cfg.actor_geom_sample, cfg.subgoal_steps,
                                       hp['discount'], cfg.gc_negative)


def _value(nn_: Networks, value_params, enc: Encoding, params, s, g) -> jax.Array:
    """V heads (2, B) at (s, g), the codes computed with `params`."""
    return nn_.value.apply(value_params, enc.pair(params, s, g))


def advantage(params: dict, nn_: Networks, enc: Encoding, s: jax.Array, s_next: jax.Array, g: jax.Array) -> jax.Array:
    """V(s', g) - V(s, g) from the online value's mean head, without gradient."""
    p = jax.lax.stop_gradient(params)
    return _value(nn_, p['value'], enc, p, s_next, g).mean(0) - _value(nn_, p['value'], enc, p, s, g).mean(0)


def value_loss(params: dict, batch: dict, hp: dict, nn_: Networks, enc: Encoding) -> tuple[jax.Array, dict]:
    """GCIVL's expectile loss on V(s, g); the target heads (target weights, online codes) without gradient."""
    s, s2, g = batch['observations'], batch['next_observations'], batch['value_goals']
    frozen = jax.lax.stop_gradient(params)
    v = _value(nn_, params['value'], enc, params, s, g)
    next_v = _value(nn_, frozen['target_value'], enc, frozen, s2, g)
    v_t = _value(nn_, frozen['target_value'], enc, frozen, s, g)
    loss, _ = ivl_value_loss(v, next_v, v_t, batch['rewards'], batch['masks'], hp['discount'], hp['expectile'])
    return loss, {'value/loss': loss, 'value/v_mean': v.mean(), 'value/v_max': v.max(), 'value/v_min': v.min()}


def _awr(mean: jax.Array, target: jax.Array, adv: jax.Array, alpha, prefix: str) -> tuple[jax.Array, dict]:
    log_prob = nets.gaussian_log_prob(mean, target)
    w = awr_weights(adv, alpha)
    loss = -(w * log_prob).mean()
    return loss, {f'{prefix}/loss': loss, f'{prefix}/adv': adv.mean(), f'{prefix}/bc_log_prob': log_prob.mean(),
                  f'{prefix}/weight_mean': w.mean(), f'{prefix}/mse': jnp.mean((mean - target) ** 2)}


def low_actor_loss(params: dict, batch: dict, hp: dict, nn_: Networks, enc: Encoding,
                   rep_grad: bool = False) -> tuple[jax.Array, dict]:
    """AWR of pi_l(a | s, code(s, w)) with A_l = V(s', w) - V(s, w); the code without gradient unless `rep_grad`."""
    s, s2, w = batch['observations'], batch['next_observations'], batch['low_actor_goals']
    adv = advantage(params, nn_, enc, s, s2, w)
    code_params = params if rep_grad else jax.lax.stop_gradient(params)
    mean = nn_.low_actor.apply(params['low_actor'], enc.pair(code_params, s, w))
    return _awr(mean, batch['actions'], adv, hp['low_alpha'], 'actor/low')


def high_actor_loss(params: dict, batch: dict, hp: dict, nn_: Networks, enc: Encoding) -> tuple[jax.Array, dict]:
    """AWR of pi_h(code(s, s_tgt) | s, g) with A_h = V(s_tgt, g) - V(s, g); the target code without gradient."""
    s, g, s_tgt = batch['observations'], batch['high_actor_goals'], batch['high_actor_targets']
    adv = advantage(params, nn_, enc, s, s_tgt, g)
    frozen = jax.lax.stop_gradient(params)
    mean = nn_.high_actor.apply(params['high_actor'], enc.high(frozen, s, g))
    return _awr(mean, enc.goal(frozen, s, s_tgt), adv, hp['high_alpha'], 'actor/high')


def total_loss(params: dict, batch: dict, hp: dict, nn_: Networks, enc: Encoding,
               rep_grad: bool = False) -> tuple[jax.Array, dict]:
    """value_loss + low_actor_loss + high_actor_loss, with every term's metrics."""
    lv, mv = value_loss(params, batch, hp, nn_, enc)
    ll, ml = low_actor_loss(params, batch, hp, nn_, enc, rep_grad)
    lh, mh = high_actor_loss(params, batch, hp, nn_, enc)
    return lv + ll + lh, {**mv, **ml, **mh}


BATCH_KEYS = ('observations', 'next_observations', 'value_goals', 'low_actor_goals', 'high_actor_goals',
              'high_actor_targets')


def update_with(state: AgentState, batch: dict, nn_: Networks, enc: Encoding, frozen: tuple[str, ...],
                rep_grad: bool = False) -> tuple[AgentState, dict]:
    """One Adam step on `total_loss` (entries in `frozen` untouched), then the Polyak target update."""
    check_batch(batch, batch['observations'].shape[-1], BATCH_KEYS)
    state, old, metrics = apply_gradients(state, lambda p, b, hp, k: total_loss(p, b, hp, nn_, enc, rep_grad), batch,
                                          frozen=frozen)
    target = polyak(old['value'], old['target_value'], state.hparams['tau'])  # OGBench: pre-update online params
    return state.replace(params={**state.params, 'target_value': target}), metrics


def update(state: AgentState, batch: dict, cfg: Config = Config()) -> tuple[AgentState, dict]:
    """One HIQL update; returns (new state, metrics)."""
    return update_with(state, batch, networks(cfg, batch['actions'].shape[-1]), encoding(cfg), FROZEN,
                       cfg.low_actor_rep_grad)


def act_with(params: dict, obs: jax.Array, goal: jax.Array, key: jax.Array, temperature, nn_: Networks,
             enc: Encoding) -> jax.Array:
    """pi_h proposes a subgoal code z (normalised as the codes are), pi_l acts on [state(s), z]; clipped."""
    k_high, k_low = jax.random.split(key)
    z = nets.gaussian_sample(k_high, nn_.high_actor.apply(params['high_actor'], enc.high(params, obs, goal)),
                             temperature)
    if enc.normalize:
        z = nets.length_normalize(z)
    low_in = jnp.concatenate([enc.state(params, obs), z], -1)
    a = nets.gaussian_sample(k_low, nn_.low_actor.apply(params['low_actor'], low_in), temperature)
    return jnp.clip(a, -1.0, 1.0)


def act(params, obs: jax.Array, goal: jax.Array, key: jax.Array, temperature, cfg: Config = Config()) -> jax.Array:
    """HIQL's action at `temperature` (0: the means)."""
    act_dim = nets.GaussianActor.output_dim(params['low_actor'])
    return act_with(params, obs, goal, key, temperature, networks(cfg, act_dim), encoding(cfg))


def scores_with(params: dict, obs: jax.Array, goals: jax.Array, nn_: Networks, enc: Encoding) -> dict:
    """{'value': V(s, g)}, the mean of the heads, for states and goals of the same leading shape."""
    return {'value': _value(nn_, params['value'], enc, params, obs, goals).mean(0)}


def scores(params, obs: jax.Array, goals: jax.Array, cfg: Config = Config()) -> dict:
    """How near each goal looks from each state (larger = nearer). phi([s; g]) has no scalar of its
    own; its scalar is the value over it, V(s, phi([s; g])) ('value')."""
    act_dim = nets.GaussianActor.output_dim(params['low_actor'])
    return scores_with(params, obs, goals, networks(cfg, act_dim), encoding(cfg))

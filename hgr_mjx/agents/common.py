"""What every agent shares: the AgentState pytree, the optimiser, losses, Polyak averaging.

Static hyperparameters (shapes, widths, batch size, subgoal steps, goal-mixing probabilities) live
in each agent's frozen `Config`. Traced ones (alpha, expectile, discount, tau, learning rate) are
copied into `AgentState.hparams` as arrays at `init`, and everything that uses one (losses and
goal samplers alike) reads it from there, so a sweep over them is a `vmap`, like seeds.
"""

from __future__ import annotations

from typing import Any, Callable

import chex
import jax
import jax.numpy as jnp
import optax
from flax import struct

from hgr_mjx.agents import nets
from hgr_mjx.agents.nets import gaussian_log_prob
from hgr_mjx.data import sampling

AWR_CLIP = 100.0


@struct.dataclass
class AgentState:
    """Parameters (targets included), optimiser state, step, RNG and traced hyperparameters."""

    params: Any
    opt_state: Any
    step: jax.Array
    key: jax.Array
    hparams: dict


def check_config(cfg, mixes: tuple[str, ...] = ('value', 'actor')) -> None:
    """The checks every agent's `Config.__post_init__` shares: a known compute dtype, and each goal mix
    `<prefix>_p_curgoal/_p_trajgoal/_p_randomgoal` named in `mixes` summing to 1 (ValueError names it)."""
    nets.compute_dtype(cfg.compute_dtype)
    for prefix in mixes:
        sampling.GoalMix.from_config(cfg, prefix)


OPTIMIZER = optax.scale_by_adam()  # Adam's direction with default betas and eps; the lr is traced


def trainable(params: dict, frozen: tuple[str, ...] = ()) -> dict:
    """The top-level entries of `params` the optimiser updates: all but those named in `frozen`."""
    unknown = sorted(set(frozen) - set(params))
    if unknown:
        raise KeyError(f'frozen entries {unknown} are not in the parameters (entries: {sorted(params)})')
    return {k: v for k, v in params.items() if k not in frozen}


def new_state(key: jax.Array, params, hparams: dict, frozen: tuple[str, ...] = ()) -> AgentState:
    """A fresh AgentState; `hparams` must hold 'lr' and whatever the agent's losses read.

    Adam's moments cover only the trainable entries (`trainable(params, frozen)`): target networks
    and frozen encoders carry no optimiser state, and the updates spend no work on them. Pass the
    same `frozen` to `apply_gradients`.
    """
    hparams = {k: jnp.asarray(v, jnp.float32) for k, v in hparams.items()}
    return AgentState(params=params, opt_state=OPTIMIZER.init(trainable(params, frozen)),
                      step=jnp.zeros((), jnp.int32), key=key, hparams=hparams)


def apply_gradients(state: AgentState, loss_fn: Callable, batch, frozen: tuple[str, ...] = ()
                    ) -> tuple[AgentState, Any, dict]:
    """One Adam step on loss_fn(params, batch, hparams, key) -> (loss, metrics).

    This is `optax.adam(lr)` with lr read from `state.hparams`, over the trainable entries only:
    the top-level entries named in `frozen` (target networks, frozen encoders; the same tuple as
    at `new_state`) are neither differentiated nor updated, so they stay bit-identical.
    Returns (state with new params, the pre-update params, metrics).
    """
    key, k_loss = jax.random.split(state.key)
    fixed = {k: state.params[k] for k in frozen}
    train = trainable(state.params, frozen)
    grads, metrics = jax.grad(lambda p, *a: loss_fn({**p, **fixed}, *a), has_aux=True)(train, batch, state.hparams,
                                                                                       k_loss)
    direction, opt_state = OPTIMIZER.update(grads, state.opt_state, train)
    lr = state.hparams['lr']
    params = {**state.params, **jax.tree_util.tree_map(lambda p, d: p - lr * d, train, direction)}
    metrics['grad_norm'] = jnp.sqrt(sum(jnp.sum(g**2) for g in jax.tree_util.tree_leaves(grads)))
    new = state.replace(params=params, opt_state=opt_state, step=state.step + 1, key=key)
    return new, state.params, metrics


def polyak(online, target, tau):
    """target <- tau * online + (1 - tau) * target."""
    return jax.tree_util.tree_map(lambda p, t: p * tau + t * (1 - tau), online, target)


def expectile_loss(adv: jax.Array, diff: jax.Array, expectile) -> jax.Array:
    """IQL's asymmetric square: weight tau where adv >= 0 and 1 - tau elsewhere, times diff^2."""
    return jnp.where(adv >= 0, expectile, 1 - expectile) * diff**2


def awr_weights(adv: jax.Array, alpha) -> jax.Array:
    """min(exp(alpha * adv), 100): OGBench's advantage weights."""
    return jnp.minimum(jnp.exp(adv * alpha), AWR_CLIP)


def ddpg_bc_loss(q: jax.Array, log_prob: jax.Array, alpha) -> tuple[jax.Array, dict]:
    """OGBench's DDPG+BC actor objective: -E[q] / sg(E|q| + 1e-6) - alpha E[log pi(a | s, g)].

    q is the critic's value of the actor's own (clipped, mean) action, differentiable in the actor
    only; dividing by the stopped mean |q| makes the first term scale-free, so alpha alone sets the
    balance with behaviour cloning. Returns (loss, the actor's metrics).
    """
    q_loss = -q.mean() / jax.lax.stop_gradient(jnp.abs(q).mean() + 1e-6)
    bc_loss = -(alpha * log_prob).mean()
    loss = q_loss + bc_loss
    return loss, {'actor/loss': loss, 'actor/q_loss': q_loss, 'actor/bc_loss': bc_loss, 'actor/q_mean': q.mean(),
                  'actor/q_abs_mean': jnp.abs(q).mean(), 'actor/bc_log_prob': log_prob.mean()}


def ddpg_bc_actor_loss(actor, actor_params, batch: dict, alpha, q_fn: Callable) -> tuple[jax.Array, dict]:
    """The DDPG+BC term of GCIQL, QRL and CRL: the flat actor's mean mu(s, g_a) on [s, g_a], the
    agent's critic q_fn(s, clip(mu, -1, 1), g_a) (which must stop its own gradient), and
    `ddpg_bc_loss` with log pi(a | s, g_a) of the constant-std Gaussian; metrics add the mean's MSE."""
    s, g = batch['observations'], batch['actor_goals']
    mean = actor.apply(actor_params, jnp.concatenate([s, g], -1))
    q = q_fn(s, jnp.clip(mean, -1.0, 1.0), g)
    loss, metrics = ddpg_bc_loss(q, gaussian_log_prob(mean, batch['actions']), alpha)
    return loss, {**metrics, 'actor/mse': jnp.mean((mean - batch['actions']) ** 2)}


def check_batch(batch: dict, obs_dim: int, keys: tuple[str, ...]) -> None:
    """Shapes at the module boundary, and NaNs wherever the batch is concrete (eager calls)."""
    assert_finite_batch(batch)
    for k in keys:
        chex.assert_axis_dimension(batch[k], -1, obs_dim)
    chex.assert_equal_shape_prefix([batch[k] for k in keys] + [batch['actions']], 1)


def assert_finite_batch(batch: dict) -> None:
    """Raise on NaN/inf in a concrete (host-visible) batch, naming the key."""
    for k, v in batch.items():
        if isinstance(v, jax.core.Tracer) or not jnp.issubdtype(jnp.asarray(v).dtype, jnp.floating):
            continue
        if not bool(jnp.all(jnp.isfinite(v))):
            raise FloatingPointError(f'batch[{k!r}] contains NaN or inf')

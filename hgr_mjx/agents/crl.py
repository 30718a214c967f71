"""CRL: contrastive RL with a DDPG+BC actor (OGBench `impls/agents/crl.py`).

Critic: two ensemble members e, each a pair of MLPs (512, 512, 512 -> 512; LayerNorm),
phi_e on [s, a] and psi_e on g, with Q_e(s, a, g) = phi_e(s, a) . psi_e(g) / sqrt(512).

  L_c  = mean over (i, j, e) of BCE(sigmoid(logit_e[i, j]), [i == j]),  logit_e[i, j] = Q_e(s_i, a_i, g_j)
         (g_j: value goals, geometric in the future of s_j's trajectory; the other rows are negatives)
  L_pi = DDPG+BC on q = min_e Q_e(s, clip(mu(s, g_a)), g_a)   (the critic without gradient)

There is no target network and no reward: the critic's logit is the log of the discounted
occupancy ratio that CRL learns.
"""

from __future__ import annotations

import dataclasses

import flax.linen as nn
import jax
import jax.numpy as jnp
import optax

from hgr_mjx.agents import gcbc, nets
from hgr_mjx.agents.common import AgentState, apply_gradients, check_batch, check_config, ddpg_bc_actor_loss, new_state
from hgr_mjx.data import sampling
from hgr_mjx.data.dataset import Dataset


@dataclasses.dataclass(frozen=True)
class Config:
    """Defaults are OGBench's `get_config()`. Traced: lr, discount, alpha."""

    lr: float = 3e-4  # Adam learning rate
    batch_size: int = 1024  # transitions per update; each row's value goal is a negative for the others
    actor_hidden_dims: tuple[int, ...] = (512, 512, 512)  # pi(a | s, g), no LayerNorm, constant std
    value_hidden_dims: tuple[int, ...] = (512, 512, 512)  # phi_e and psi_e hidden layers, LayerNorm
    latent_dim: int = 512  # phi_e and psi_e output size
    discount: float = 0.99  # gamma of geometric value-goal sampling
    alpha: float = 0.1  # BC coefficient of the DDPG+BC actor
    value_p_curgoal: float = 0.0  # value goals: the current state ...
    value_p_trajgoal: float = 1.0  # ... a future state of the same trajectory ...
    value_p_randomgoal: float = 0.0  # ... or a random dataset state
    value_geom_sample: bool = True  # trajectory value goals geometric (else uniform) in the future
    actor_p_curgoal: float = 0.0  # actor goals: the current state ...
    actor_p_trajgoal: float = 1.0  # ... a future state of the same trajectory ...
    actor_p_randomgoal: float = 0.0  # ... or a random dataset state
    actor_geom_sample: bool = False  # trajectory actor goals geometric (else uniform) in the future
    compute_dtype: str = 'float32'  # 'bfloat16': activations and matmuls in bf16 (nets.py; a deviation)

    def __post_init__(self):
        check_config(self)


ENSEMBLE = 2  # OGBench's critic ensemble size


@dataclasses.dataclass(frozen=True)
class Nets:
    phi: nn.Module  # (e, B, d) codes of [s, a]
    psi: nn.Module  # (e, B, d) codes of g
    actor: nn.Module  # pi(a | s, g)


def networks(cfg: Config, act_dim: int) -> Nets:
    dtype = nets.compute_dtype(cfg.compute_dtype)
    code = lambda: nets.MLPEnsemble(cfg.value_hidden_dims, cfg.latent_dim, ENSEMBLE, dtype=dtype)  # noqa: E731
    return Nets(phi=code(), psi=code(), actor=nets.GaussianActor(cfg.actor_hidden_dims, act_dim, dtype=dtype))


def init(key: jax.Array, obs_dim: int, act_dim: int, cfg: Config = Config()) -> AgentState:
    """A fresh AgentState: the critic's phi and psi ensembles, the actor, Adam's state."""
    k_phi, k_psi, k_a, k_state = jax.random.split(key, 4)
    n = networks(cfg, act_dim)
    params = {'phi': n.phi.init(k_phi, jnp.zeros((1, obs_dim + act_dim))), 'psi': n.psi.init(k_psi, jnp.zeros((1, obs_dim))),
              'actor': n.actor.init(k_a, jnp.zeros((1, 2 * obs_dim)))}
    return new_state(k_state, params, dict(lr=cfg.lr, discount=cfg.discount, alpha=cfg.alpha))


def sample_batch(key: jax.Array, ds: Dataset, hp: dict, cfg: Config = Config()) -> dict:
    """A GC batch with the value and actor goal mixes of the config; gamma from `hp`."""
    vmix, amix = sampling.GoalMix.from_config(cfg, 'value'), sampling.GoalMix.from_config(cfg, 'actor')
    return sampling.gc_batch(key, ds, cfg.batch_size, vmix, amix, hp['discount'], gc_negative=False)


def _codes(n: Nets, params, s, a, g) -> tuple[jax.Array, jax.Array]:
    return n.phi.apply(params['phi'], jnp.concatenate([s, a], -1)), n.psi.apply(params['psi'], g)


def critic(n: Nets, params, s, a, g) -> jax.Array:
    """(e, B): Q_e(s, a, g) for matched rows."""
    phi, psi = _codes(n, params, s, a, g)
    return (phi * psi).sum(-1) / jnp.sqrt(phi.shape[-1])


def contrastive_loss(params: dict, batch: dict, hp: dict, n: Nets) -> tuple[jax.Array, dict]:
    """Binary NCE over the batch: row i's own value goal is the positive, every other row's a negative."""
    del hp
    phi, psi = _codes(n, params, batch['observations'], batch['actions'], batch['value_goals'])
    logits = jnp.einsum('eik,ejk->eij', phi, psi) / jnp.sqrt(phi.shape[-1])
    labels = jnp.broadcast_to(jnp.eye(logits.shape[-1]), logits.shape)
    loss = optax.sigmoid_binary_cross_entropy(logits, labels).mean()
    mean = logits.mean(0)
    eye = jnp.eye(mean.shape[-1], dtype=bool)
    return loss, {'critic/loss': loss, 'critic/logits_pos': jnp.where(eye, mean, 0).sum() / eye.sum(),
                  'critic/logits_neg': jnp.where(eye, 0, mean).sum() / (~eye).sum(),
                  'critic/binary_accuracy': jnp.mean((mean > 0) == eye),
                  'critic/categorical_accuracy': jnp.mean(jnp.argmax(mean, axis=1) == jnp.arange(mean.shape[0]))}


def actor_loss(params: dict, batch: dict, hp: dict, n: Nets) -> tuple[jax.Array, dict]:
    """DDPG+BC on the critic's min over members (no gradient) at the actor's clipped mean action."""
    frozen = jax.lax.stop_gradient({'phi': params['phi'], 'psi': params['psi']})
    return ddpg_bc_actor_loss(n.actor, params['actor'], batch, hp['alpha'],
                              lambda s, a, g: jnp.min(critic(n, frozen, s, a, g), axis=0))


def total_loss(params: dict, batch: dict, hp: dict, key: jax.Array, cfg: Config, act_dim: int
               ) -> tuple[jax.Array, dict]:
    """contrastive_loss + actor_loss, with both terms' metrics."""
    del key
    n = networks(cfg, act_dim)
    (lc, mc), (la, ma) = contrastive_loss(params, batch, hp, n), actor_loss(params, batch, hp, n)
    return lc + la, {**mc, **ma}


def update(state: AgentState, batch: dict, cfg: Config = Config()) -> tuple[AgentState, dict]:
    """One Adam step on both terms; returns (new state, metrics)."""
    check_batch(batch, batch['observations'].shape[-1], ('observations', 'next_observations', 'value_goals', 'actor_goals'))
    act_dim = batch['actions'].shape[-1]
    state, _, metrics = apply_gradients(state, lambda *a: total_loss(*a, cfg=cfg, act_dim=act_dim), batch)
    return state, metrics


def act(params, obs: jax.Array, goal: jax.Array, key: jax.Array, temperature, cfg: Config = Config()) -> jax.Array:
    """The same flat goal-conditioned actor as GCBC's (it reads only `actor_hidden_dims`)."""
    return gcbc.act(params, obs, goal, key, temperature, cfg)


def scores(params, obs: jax.Array, goals: jax.Array, cfg: Config = Config()) -> dict:
    """How near each goal looks from each state (larger = nearer): {'value': min_e Q_e(s, mu(s, g), g)},
    the critic at the actor's own action."""
    n = networks(cfg, nets.GaussianActor.output_dim(params['actor']))
    a = jnp.clip(n.actor.apply(params['actor'], jnp.concatenate([obs, goals], -1)), -1.0, 1.0)
    return {'value': jnp.min(critic(n, params, obs, a, goals), axis=0)}

"""QRL: quasimetric RL with an IQE value and a latent-dynamics DDPG+BC actor (OGBench `impls/agents/qrl.py`).

d(s, g) = IQE(phi(s), phi(g)): phi = MLP(512, 512, 512 -> 512; LayerNorm), its 512 outputs read as 64
components of 8 intervals [phi(s)_j, phi(g)_j]; each component's distance is the length of the union
of its intervals that are non-empty (phi(s)_j < phi(g)_j), and d = a mean + (1 - a) max over the
components, a = sigmoid(a learned scalar, 0 at init).

  L_d   = E[100 softplus(5 - d(s, g_rand) / 100)] + sg(lam) E[relu(d(s, s') - 1)^2]  (push apart, keep steps <= 1)
  L_lam = lam (eps - sg(E[relu(d(s, s') - 1)^2])),  lam = exp(log_lam), log_lam learned (0 at init)
  L_dyn = E[d(phi(s'), z') + d(z', phi(s'))] / 2,  z' = phi(s) + f([phi(s), a])          (f: 512x3 -> 512, LN)
  L_pi  = DDPG+BC on q = -d(phi(s) + f([phi(s), clip(mu)]), phi(g_a))            (phi, f without gradient)

Value goals are random dataset states (QRL's default mix 0 / 0 / 1); there is no target network.
"""

from __future__ import annotations

import dataclasses

import flax.linen as nn
import jax
import jax.numpy as jnp

from hgr_mjx.agents import gcbc, nets
from hgr_mjx.agents.common import AgentState, apply_gradients, check_batch, check_config, ddpg_bc_actor_loss, new_state
from hgr_mjx.data import sampling
from hgr_mjx.data.dataset import Dataset


@dataclasses.dataclass(frozen=True)
class Config:
    """Defaults are OGBench's `get_config()`. Traced: lr, discount, eps, alpha."""

    lr: float = 3e-4  # Adam learning rate
    batch_size: int = 1024  # transitions per update
    actor_hidden_dims: tuple[int, ...] = (512, 512, 512)  # pi(a | s, g), no LayerNorm, constant std
    value_hidden_dims: tuple[int, ...] = (512, 512, 512)  # phi's and the latent dynamics' hidden layers, LayerNorm
    latent_dim: int = 512  # phi's output: components x dim_per_component
    dim_per_component: int = 8  # intervals per IQE component
    discount: float = 0.99  # gamma of geometric goal sampling (unused by the default random value goals)
    eps: float = 0.05  # the constraint's margin: E[relu(d(s, s') - 1)^2] <= eps
    alpha: float = 0.003  # BC coefficient of the DDPG+BC actor
    value_p_curgoal: float = 0.0  # value goals: the current state ...
    value_p_trajgoal: float = 0.0  # ... a future state of the same trajectory ...
    value_p_randomgoal: float = 1.0  # ... or a random dataset state
    value_geom_sample: bool = True  # trajectory value goals geometric (else uniform) in the future
    actor_p_curgoal: float = 0.0  # actor goals: the current state ...
    actor_p_trajgoal: float = 1.0  # ... a future state of the same trajectory ...
    actor_p_randomgoal: float = 0.0  # ... or a random dataset state
    actor_geom_sample: bool = False  # trajectory actor goals geometric (else uniform) in the future
    compute_dtype: str = 'float32'  # 'bfloat16': activations and matmuls in bf16 (nets.py; a deviation)

    def __post_init__(self):
        check_config(self)
        if self.latent_dim % self.dim_per_component:
            raise ValueError(f'latent_dim {self.latent_dim} must be a multiple of dim_per_component '
                             f'{self.dim_per_component}')


def iqe_components(x: jax.Array, y: jax.Array, dim_per_component: int) -> jax.Array:
    """(..., C): per component, the length of the union of the intervals [x_j, y_j] with x_j < y_j.

    Interval j adds the part of it that reaches past every interval that starts before it:
    max(0, end_j - max(start_j, max_{i before j} end_i)), with end = max(x, y) (an empty interval
    adds 0) and "before" the order of starts, ties broken by index. The earlier intervals' reach is
    a masked max over all pairs (k^2 per component, k = dim_per_component), with no sort.
    """
    x = x.reshape(*x.shape[:-1], -1, dim_per_component)
    y = y.reshape(*y.shape[:-1], -1, dim_per_component)
    x, y = jnp.broadcast_arrays(x, y)
    end = jnp.maximum(x, y)
    idx = jnp.arange(dim_per_component)
    xi, xj = x[..., :, None], x[..., None, :]  # [..., i, j]: does interval i start before j?
    before = (xi < xj) | ((xi == xj) & (idx[:, None] < idx[None, :]))
    reach = jnp.max(jnp.where(before, end[..., :, None], -jnp.inf), axis=-2)
    return jnp.maximum(end - jnp.maximum(x, reach), 0.0).sum(-1)


class IQEValue(nn.Module):
    """phi and the mean/max mix of the IQE quasimetric. `__call__(x, y)` is d(x, y) on raw inputs;
    `distance` takes codes; `encode` is phi."""

    hidden_dims: tuple[int, ...]
    latent_dim: int
    dim_per_component: int
    dtype: object = jnp.float32

    def setup(self):
        self.phi = nets.MLP((*self.hidden_dims, self.latent_dim), activate_final=False, layer_norm=True,
                            dtype=self.dtype)
        self.mix = self.param('mix', nn.initializers.zeros, ())  # a = sigmoid(mix)

    def encode(self, x: jax.Array) -> jax.Array:
        return self.phi(x).astype(jnp.float32)

    def distance(self, zx: jax.Array, zy: jax.Array) -> jax.Array:
        comps = iqe_components(zx, zy, self.dim_per_component)
        a = jax.nn.sigmoid(self.mix)
        return a * comps.mean(-1) + (1 - a) * comps.max(-1)

    def __call__(self, x: jax.Array, y: jax.Array) -> jax.Array:
        return self.distance(self.encode(x), self.encode(y))


@dataclasses.dataclass(frozen=True)
class Nets:
    value: IQEValue  # d(s, g) = IQE(phi(s), phi(g))
    dynamics: nn.Module  # f([phi(s), a]) -> phi(s') - phi(s)
    actor: nn.Module  # pi(a | s, g)


def networks(cfg: Config, act_dim: int) -> Nets:
    dtype = nets.compute_dtype(cfg.compute_dtype)
    return Nets(value=IQEValue(cfg.value_hidden_dims, cfg.latent_dim, cfg.dim_per_component, dtype=dtype),
                dynamics=nets.MLP((*cfg.value_hidden_dims, cfg.latent_dim), layer_norm=True, dtype=dtype),
                actor=nets.GaussianActor(cfg.actor_hidden_dims, act_dim, dtype=dtype))


def init(key: jax.Array, obs_dim: int, act_dim: int, cfg: Config = Config()) -> AgentState:
    """A fresh AgentState: phi and the IQE mix, the latent dynamics, log lambda (0), the actor, Adam's state."""
    k_v, k_f, k_a, k_state = jax.random.split(key, 4)
    n = networks(cfg, act_dim)
    s = jnp.zeros((1, obs_dim))
    params = {'value': n.value.init(k_v, s, s), 'dynamics': n.dynamics.init(k_f, jnp.zeros((1, cfg.latent_dim + act_dim))),
              'log_lam': jnp.zeros(()), 'actor': n.actor.init(k_a, jnp.zeros((1, 2 * obs_dim)))}
    return new_state(k_state, params, dict(lr=cfg.lr, discount=cfg.discount, eps=cfg.eps, alpha=cfg.alpha))


def sample_batch(key: jax.Array, ds: Dataset, hp: dict, cfg: Config = Config()) -> dict:
    """A GC batch with the value and actor goal mixes of the config; gamma from `hp`."""
    vmix, amix = sampling.GoalMix.from_config(cfg, 'value'), sampling.GoalMix.from_config(cfg, 'actor')
    return sampling.gc_batch(key, ds, cfg.batch_size, vmix, amix, hp['discount'])


def _encode(n: Nets, value_params, x):
    return n.value.apply(value_params, x, method=IQEValue.encode)


def _distance(n: Nets, value_params, zx, zy):
    return n.value.apply(value_params, zx, zy, method=IQEValue.distance)


def codes(params: dict, batch: dict, n: Nets) -> dict:
    """phi of the batch's observations, next observations, value goals and actor goals, in one call
    of phi on the four stacked (every loss reads them from here, so phi runs once per update)."""
    keys = ('observations', 'next_observations', 'value_goals', 'actor_goals')
    z = _encode(n, params['value'], jnp.concatenate([batch[k] for k in keys], 0))
    return dict(zip(keys, jnp.split(z, len(keys), axis=0)))


def _step_violation(params: dict, z: dict, n: Nets) -> jax.Array:
    """E[relu(d(s, s') - 1)^2]: how far one-step distances exceed 1."""
    d_pos = _distance(n, params['value'], z['observations'], z['next_observations'])
    return (jax.nn.relu(d_pos - 1) ** 2).mean()


def value_loss(params: dict, batch: dict, hp: dict, n: Nets, z: dict | None = None) -> tuple[jax.Array, dict]:
    """Push d(s, g_rand) up (softplus-shaped) subject to one-step distances <= 1, weighted by sg(lam).
    `z`: the batch's `codes` under these params (computed here when not given)."""
    z = codes(params, batch, n) if z is None else z
    d_neg = _distance(n, params['value'], z['observations'], z['value_goals'])
    d_neg_loss = (100 * jax.nn.softplus(5 - d_neg / 100)).mean()
    d_pos_loss = _step_violation(params, z, n)
    lam = jax.lax.stop_gradient(jnp.exp(params['log_lam']))
    loss = d_neg_loss + lam * d_pos_loss
    return loss, {'value/loss': loss, 'value/d_neg_loss': d_neg_loss, 'value/d_pos_loss': d_pos_loss,
                  'value/d_neg_mean': d_neg.mean(), 'value/d_neg_max': d_neg.max(), 'value/d_neg_min': d_neg.min()}


def lambda_loss(params: dict, batch: dict, hp: dict, n: Nets, z: dict | None = None) -> tuple[jax.Array, dict]:
    """The dual step: lam (eps - sg(E[relu(d(s, s') - 1)^2])), lam = exp(log_lam); lam grows while
    the constraint is violated."""
    z = codes(params, batch, n) if z is None else z
    violation = jax.lax.stop_gradient(_step_violation(params, z, n))
    lam = jnp.exp(params['log_lam'])
    loss = lam * (hp['eps'] - violation)
    return loss, {'lambda/loss': loss, 'lambda/lam': lam}


def _predict(n: Nets, dynamics_params, z: jax.Array, a: jax.Array) -> jax.Array:
    """The latent model's next code: z + f([z, a])."""
    return z + n.dynamics.apply(dynamics_params, jnp.concatenate([z, a], -1)).astype(jnp.float32)


def dynamics_loss(params: dict, batch: dict, hp: dict, n: Nets, z: dict | None = None) -> tuple[jax.Array, dict]:
    """The latent model z' = phi(s) + f([phi(s), a]) against phi(s'), in both directions of d (trains phi too)."""
    del hp
    z = codes(params, batch, n) if z is None else z
    pred, z2 = _predict(n, params['dynamics'], z['observations'], batch['actions']), z['next_observations']
    loss = (_distance(n, params['value'], z2, pred) + _distance(n, params['value'], pred, z2)).mean() / 2
    return loss, {'dynamics/loss': loss}


def actor_loss(params: dict, batch: dict, hp: dict, n: Nets, z: dict | None = None) -> tuple[jax.Array, dict]:
    """DDPG+BC on q = -d(predicted next code, goal code), the value and dynamics without gradient."""
    z = codes(params, batch, n) if z is None else z
    value, dynamics = jax.lax.stop_gradient((params['value'], params['dynamics']))
    zs, zg = jax.lax.stop_gradient((z['observations'], z['actor_goals']))

    def q(s, a, g):  # s and g enter as their codes above
        del s, g
        return -_distance(n, value, _predict(n, dynamics, zs, a), zg)

    return ddpg_bc_actor_loss(n.actor, params['actor'], batch, hp['alpha'], q)


LOSSES = (value_loss, lambda_loss, dynamics_loss, actor_loss)


def total_loss(params: dict, batch: dict, hp: dict, key: jax.Array, cfg: Config, act_dim: int
               ) -> tuple[jax.Array, dict]:
    """The sum of LOSSES, with their metrics."""
    del key
    n = networks(cfg, act_dim)
    z = codes(params, batch, n)
    terms = [f(params, batch, hp, n, z) for f in LOSSES]
    return sum(t[0] for t in terms), {k: v for _, m in terms for k, v in m.items()}


def update(state: AgentState, batch: dict, cfg: Config = Config()) -> tuple[AgentState, dict]:
    """One Adam step on all four terms; returns (new state, metrics)."""
    check_batch(batch, batch['observations'].shape[-1], ('observations', 'next_observations', 'value_goals', 'actor_goals'))
    act_dim = batch['actions'].shape[-1]
    state, _, metrics = apply_gradients(state, lambda *a: total_loss(*a, cfg=cfg, act_dim=act_dim), batch)
    return state, metrics


def act(params, obs: jax.Array, goal: jax.Array, key: jax.Array, temperature, cfg: Config = Config()) -> jax.Array:
    """The same flat goal-conditioned actor as GCBC's (it reads only `actor_hidden_dims`)."""
    return gcbc.act(params, obs, goal, key, temperature, cfg)


def scores(params, obs: jax.Array, goals: jax.Array, cfg: Config = Config()) -> dict:
    """How near each goal looks from each state (larger = nearer): {'value': -d(s, g)}."""
    return {'value': -networks(cfg, 1).value.apply(params['value'], obs, goals)}

"""HIQL (OGBench `impls/agents/hiql.py`), and hiql-contrastive (the paper's method).

rep_mode 'joint' is HIQL:
  phi(x) = LengthNormalize(MLP(512, 512, 512, rep_dim; LN)(x)) on x = [s; g], one instance;
  V(s, g) = twin-head MLP on [s, phi([s; g])], trained with the GCIVL value loss (expectile 0.7);
    the target V uses the target MLP weights with the *online* phi; phi is trained only by the
    online value loss (the low actor's gradient is cut unless `low_actor_rep_grad`);
  pi_l(a | [s, phi([s; w])]), w = s_{min(t+k, final)}, AWR with A = V(s', w) - V(s, w);
  pi_h(z | [s, g]), a Gaussian over rep_dim regressed onto phi([s; s_tgt]), A = V(s_tgt, g) - V(s, g).
rep_mode 'contrastive' is hiql-contrastive: pre-trained phi'(s) and psi'(g) (agents/contrastive.py)
  replace phi: V(phi'(s), psi'(g)); pi_h predicts psi'(s_{t+k}) from (phi'(s), psi'(g));
  pi_l(a | phi'(s), psi'(s_{t+k})). The encoders are frozen unless `finetune_encoders`, in which
  case, like HIQL's phi, only the online value loss trains them. `concat_raw_state` appends the
  raw s to phi'(s) everywhere.
One Adam over the summed losses; target <- tau * (pre-update online) + (1 - tau) * target.
With frozen encoders, `training_inputs` replaces every dataset row s by its codes
[state_code(s), psi'(s)] once, before training (inputs 'codes'): the updates then read the codes
instead of re-encoding each batch, which gives the same losses at about 60% of the compute.
Acting re-plans every step: z = mean of pi_h, length-normalised; a = mean of pi_l(., z).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from hgr_mjx.agents import nets
from hgr_mjx.agents.common import AgentState, apply_gradients, awr_weights, check_batch, new_state, polyak
from hgr_mjx.agents.gcivl import ivl_value_loss
from hgr_mjx.data import sampling
from hgr_mjx.data.dataset import Dataset

REP_MODES = ('joint', 'contrastive')


@dataclasses.dataclass(frozen=True)
class Config:
    """Defaults are OGBench's HIQL `get_config()`; the last block configures hiql-contrastive."""

    lr: float = 3e-4
    batch_size: int = 1024
    actor_hidden_dims: tuple[int, ...] = (512, 512, 512)
    value_hidden_dims: tuple[int, ...] = (512, 512, 512)
    discount: float = 0.99
    tau: float = 0.005
    expectile: float = 0.7
    low_alpha: float = 3.0
    high_alpha: float = 3.0
    subgoal_steps: int = 25  # k
    rep_dim: int = 10
    low_actor_rep_grad: bool = False
    value_p_curgoal: float = 0.2
    value_p_trajgoal: float = 0.5
    value_p_randomgoal: float = 0.3
    value_geom_sample: bool = True
    actor_p_curgoal: float = 0.0  # ignored by the hierarchical sampler, as in OGBench
    actor_p_trajgoal: float = 1.0
    actor_p_randomgoal: float = 0.0
    actor_geom_sample: bool = False
    gc_negative: bool = True
    # hiql-contrastive
    rep_mode: str = 'joint'  # 'joint' (HIQL) or 'contrastive' (pre-trained phi', psi')
    rep_hidden_dims: tuple[int, ...] = (512, 512, 512)  # phi', psi' widths (contrastive mode)
    rep_normalize: bool = True  # phi', psi' length-normalised, like HIQL's phi
    finetune_encoders: bool = False  # False: phi', psi' frozen (the paper's setting)
    concat_raw_state: bool = False  # True: state code is [phi'(s), s]
    inputs: str = 'observations'  # 'codes': dataset rows are [state_code(s), psi'(s)] (training_inputs)
    compute_dtype: str = 'float32'  # 'bfloat16': activations and matmuls in bf16 (nets.py)

    def __post_init__(self):
        nets.compute_dtype(self.compute_dtype)
        if self.rep_mode not in REP_MODES:
            raise ValueError(f'rep_mode must be one of {REP_MODES}, got {self.rep_mode!r}')
        if self.inputs not in ('observations', 'codes'):
            raise ValueError(f"inputs must be 'observations' or 'codes', got {self.inputs!r}")
        if self.inputs == 'codes' and (self.rep_mode != 'contrastive' or self.finetune_encoders):
            raise ValueError("inputs='codes' needs rep_mode='contrastive' with frozen encoders")


def _modules(cfg: Config, act_dim: int) -> dict:
    dtype = nets.compute_dtype(cfg.compute_dtype)
    m = dict(value=nets.ValueEnsemble(cfg.value_hidden_dims, dtype=dtype),
             low_actor=nets.GaussianActor(cfg.actor_hidden_dims, act_dim, dtype=dtype),
             high_actor=nets.GaussianActor(cfg.actor_hidden_dims, cfg.rep_dim, dtype=dtype))
    if cfg.rep_mode == 'joint':
        m['goal_rep'] = nets.Encoder(cfg.value_hidden_dims, cfg.rep_dim, normalize=True, dtype=dtype)
    else:
        m['phi'] = nets.Encoder(cfg.rep_hidden_dims, cfg.rep_dim, normalize=cfg.rep_normalize, dtype=dtype)
        m['psi'] = nets.Encoder(cfg.rep_hidden_dims, cfg.rep_dim, normalize=cfg.rep_normalize, dtype=dtype)
    return m


def frozen_keys(cfg: Config) -> tuple[str, ...]:
    """Parameter entries the optimiser leaves alone: the target value, and frozen encoders."""
    if cfg.rep_mode == 'contrastive' and not cfg.finetune_encoders:
        return ('target_value', 'phi', 'psi')
    return ('target_value',)


def init(key: jax.Array, obs_dim: int, act_dim: int, cfg: Config = Config(), encoders: dict | None = None) -> AgentState:
    """Fresh HIQL state. In contrastive mode pass the pre-trained `encoders` {'phi', 'psi'}."""
    m = _modules(cfg, act_dim)
    ks = jax.random.split(key, 6)
    s = jnp.zeros((1, obs_dim))
    params = {}
    if cfg.rep_mode == 'joint':
        params['goal_rep'] = m['goal_rep'].init(ks[0], jnp.zeros((1, 2 * obs_dim)))
        state_dim = obs_dim
    else:
        if encoders is None:
            encoders = {'phi': m['phi'].init(ks[0], s), 'psi': m['psi'].init(ks[1], s)}
        params['phi'], params['psi'] = encoders['phi'], encoders['psi']
        state_dim = cfg.rep_dim + (obs_dim if cfg.concat_raw_state else 0)
    code = jnp.zeros((1, state_dim + cfg.rep_dim))
    params['value'] = m['value'].init(ks[2], code)
    params['target_value'] = jax.tree_util.tree_map(jnp.copy, params['value'])  # own buffers (donation)
    params['low_actor'] = m['low_actor'].init(ks[3], code)
    high_in = jnp.zeros((1, 2 * obs_dim)) if cfg.rep_mode == 'joint' else code
    params['high_actor'] = m['high_actor'].init(ks[4], high_in)
    hp = dict(lr=cfg.lr, discount=cfg.discount, tau=cfg.tau, expectile=cfg.expectile, low_alpha=cfg.low_alpha,
              high_alpha=cfg.high_alpha, actor_p_randomgoal=cfg.actor_p_randomgoal)
    return new_state(ks[5], params, hp, frozen_keys(cfg))


def sample_batch(key: jax.Array, ds: Dataset, cfg: Config = Config()) -> dict:
    """A hierarchical batch: value goals, low-actor subgoals, high-actor goals and targets."""
    vmix = sampling.GoalMix.from_config(cfg, 'value')
    return sampling.hierarchical_batch(key, ds, cfg.batch_size, vmix, cfg.actor_p_randomgoal, cfg.actor_geom_sample,
                                       cfg.subgoal_steps, cfg.discount, cfg.gc_negative)


class _Codes:
    """State and goal codes for a rep mode: value / low-actor input = [state_code(s), goal_code(s, g)]."""

    def __init__(self, params, cfg: Config, m: dict):
        self.params, self.cfg, self.m = params, cfg, m

    def state_code(self, s):
        if self.cfg.rep_mode == 'joint':
            return s
        if self.cfg.inputs == 'codes':
            return s[..., :-self.cfg.rep_dim]
        z = self.m['phi'].apply(self.params['phi'], s)
        return jnp.concatenate([z, s], -1) if self.cfg.concat_raw_state else z

    def goal_code(self, s, g):
        if self.cfg.rep_mode == 'joint':
            return self.m['goal_rep'].apply(self.params['goal_rep'], jnp.concatenate([s, g], -1))
        if self.cfg.inputs == 'codes':
            return g[..., -self.cfg.rep_dim:]
        return self.m['psi'].apply(self.params['psi'], g)

    def pair(self, s, g):
        return jnp.concatenate([self.state_code(s), self.goal_code(s, g)], -1)

    def high_input(self, s, g):
        return jnp.concatenate([s, g], -1) if self.cfg.rep_mode == 'joint' else self.pair(s, g)


def training_config(cfg: Config) -> Config:
    """The config the updates use: inputs 'codes' for frozen contrastive encoders, else `cfg`."""
    if cfg.rep_mode != 'contrastive' or cfg.finetune_encoders:
        return cfg
    return dataclasses.replace(cfg, inputs='codes')


def training_inputs(params, ds: Dataset, cfg: Config, chunk_rows: int = 65536) -> tuple[Config, Dataset]:
    """(config, dataset) the updates read. With frozen contrastive encoders every observation is
    replaced by its codes [state_code(s), psi'(s)], computed once in chunks of `chunk_rows`, and the
    config reads codes; otherwise both are returned unchanged."""
    train_cfg = training_config(cfg)
    if train_cfg is cfg or cfg.inputs == 'codes':
        return cfg, ds
    act_dim = params['low_actor']['params']['Dense_0']['kernel'].shape[-1]
    codes = _Codes(params, cfg, _modules(cfg, act_dim))
    rows = jax.lax.map(lambda s: jnp.concatenate([codes.state_code(s), codes.goal_code(s, s)], -1),
                       ds.observations, batch_size=chunk_rows)
    return train_cfg, ds.replace(observations=rows)


def _rep_keys(cfg: Config) -> tuple[str, ...]:
    return ('goal_rep',) if cfg.rep_mode == 'joint' else ('phi', 'psi')


def loss(params: dict, batch: dict, hparams: dict, key: jax.Array, cfg: Config, act_dim: int
         ) -> tuple[jax.Array, dict]:
    """(value loss + low-actor + high-actor AWR losses, metrics)."""
    del key
    m = _modules(cfg, act_dim)
    b = batch['observations'].shape[0]
    s, s2, gv = batch['observations'], batch['next_observations'], batch['value_goals']
    w, gh, st = batch['low_actor_goals'], batch['high_actor_goals'], batch['high_actor_targets']
    sg = jax.lax.stop_gradient
    online = _Codes(params, cfg, m)  # gradient reaches the representation only through this pass
    nograd = _Codes(sg(params), cfg, m)

    # One no-gradient representation pass for the target value's (s', g), both actors' advantages,
    # (s, w), (s', w), (s, g_h), (s_tgt, g_h), and the high actor's target code of (s, s_tgt).
    adv_states = jnp.concatenate([s, s2, s, st])
    with jax.named_scope('goal_codes'):
        goal_codes = nograd.goal_code(jnp.concatenate([adv_states, s, s2]), jnp.concatenate([w, w, gh, gh, st, gv]))

    # Value: online heads at (s, g) with gradient; target heads at (s', g) and (s, g), the latter
    # reusing the online code of (s, g) (the same values, one representation pass fewer).
    with jax.named_scope('value_online'):
        sv_code = online.pair(s, gv)
        v = m['value'].apply(params['value'], sv_code)
    with jax.named_scope('value_target'):
        next_code = jnp.concatenate([nograd.state_code(s2), goal_codes[5 * b:]], -1)
        tv = m['value'].apply(sg(params['target_value']), jnp.concatenate([next_code, sg(sv_code)]))
    v_loss, _ = ivl_value_loss(v, tv[:, :b], tv[:, b:], batch['rewards'], batch['masks'], hparams['discount'],
                               hparams['expectile'])

    # Advantages from one online-V pass without gradient.
    with jax.named_scope('value_advantage'):
        adv_in = jnp.concatenate([nograd.state_code(adv_states), goal_codes[:4 * b]], -1)
        av = m['value'].apply(sg(params['value']), adv_in).mean(0)
    low_adv, high_adv = av[b:2 * b] - av[:b], av[3 * b:] - av[2 * b:3 * b]

    low_in = online.pair(s, w) if cfg.low_actor_rep_grad else adv_in[:b]
    with jax.named_scope('low_actor'):
        low_mean = m['low_actor'].apply(params['low_actor'], low_in)
    low_logp = nets.gaussian_log_prob(low_mean, batch['actions'])
    low_w = awr_weights(low_adv, hparams['low_alpha'])
    low_loss = -(low_w * low_logp).mean()

    target = goal_codes[4 * b:5 * b]
    with jax.named_scope('high_actor'):
        high_mean = m['high_actor'].apply(params['high_actor'], nograd.high_input(s, gh))
    high_logp = nets.gaussian_log_prob(high_mean, target)
    high_w = awr_weights(high_adv, hparams['high_alpha'])
    high_loss = -(high_w * high_logp).mean()

    metrics = {
        'value/loss': v_loss, 'value/v_mean': v.mean(), 'value/v_max': v.max(), 'value/v_min': v.min(),
        'actor/low/loss': low_loss, 'actor/low/adv': low_adv.mean(), 'actor/low/bc_log_prob': low_logp.mean(),
        'actor/low/weight_mean': low_w.mean(), 'actor/low/mse': jnp.mean((low_mean - batch['actions']) ** 2),
        'actor/high/loss': high_loss, 'actor/high/adv': high_adv.mean(), 'actor/high/bc_log_prob': high_logp.mean(),
        'actor/high/weight_mean': high_w.mean(), 'actor/high/mse': jnp.mean((high_mean - target) ** 2),
    }
    return v_loss + low_loss + high_loss, metrics


def update(state: AgentState, batch: dict, cfg: Config = Config()) -> tuple[AgentState, dict]:
    """One Adam step, then the Polyak target update; returns (new state, metrics)."""
    keys = ('observations', 'next_observations', 'value_goals', 'low_actor_goals', 'high_actor_goals',
            'high_actor_targets')
    check_batch(batch, batch['observations'].shape[-1], keys)
    act_dim = batch['actions'].shape[-1]
    state, old, metrics = apply_gradients(state, lambda *a: loss(*a, cfg=cfg, act_dim=act_dim), batch,
                                          frozen=frozen_keys(cfg))
    target = polyak(old['value'], old['target_value'], state.hparams['tau'])
    return state.replace(params={**state.params, 'target_value': target}), metrics


def act(params, obs: jax.Array, goal: jax.Array, key: jax.Array, temperature, cfg: Config = Config()) -> jax.Array:
    """High level proposes a subgoal code (normalised as the codes are), low level acts on it."""
    act_dim = params['low_actor']['params']['Dense_0']['kernel'].shape[-1]
    m = _modules(cfg, act_dim)
    codes = _Codes(params, cfg, m)
    k_high, k_low = jax.random.split(key)
    z = nets.gaussian_sample(k_high, m['high_actor'].apply(params['high_actor'], codes.high_input(obs, goal)), temperature)
    if cfg.rep_mode == 'joint' or cfg.rep_normalize:
        z = nets.length_normalize(z)
    low_in = jnp.concatenate([codes.state_code(obs), z], -1)
    a = nets.gaussian_sample(k_low, m['low_actor'].apply(params['low_actor'], low_in), temperature)
    return jnp.clip(a, -1.0, 1.0)

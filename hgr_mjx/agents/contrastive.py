"""Contrastive pre-training of the state encoder phi'(s) and goal encoder psi'(g) (the paper, section 3.2).

Binary NCE on triples (u, v+, v-) from the same trajectory (`data.sampling.contrastive_triples`):
  maximise  log sigma(phi'(u) . psi'(v+) / T) + log(1 - sigma(phi'(u) . psi'(v-) / T)),
v+ within H steps after u, v- more than H steps after u. With `negatives = 'in_batch'` (an
ablation, CRL-style) the negatives of anchor i are the positives of every other anchor j != i,
each pair weighted so that positives and negatives count equally, as in the same-trajectory loss.
The encoders are then frozen inside HIQL (`agents/hiql.py`, rep_mode 'contrastive').
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from hgr_mjx.agents import nets
from hgr_mjx.agents.common import AgentState, apply_gradients, new_state
from hgr_mjx.data import sampling
from hgr_mjx.data.dataset import Dataset

NEGATIVES = ('same_traj', 'in_batch')


@dataclasses.dataclass(frozen=True)
class Config:
    """Pre-training settings. The paper gives the objective and 20k steps; the rest is chosen here:

    rep_dim 10 and length normalisation match HIQL's phi, so the high-level policy predicts the
    same kind of code and acting normalises it the same way. H = 25 equals HIQL's subgoal_steps on
    the mazes: "reachable within H" then means "within one subgoal", the scale at which the
    codes are used. T = 1: codes have norm sqrt(10), so logits lie in [-10, 10], enough to
    saturate the sigmoid without a learned temperature. Negatives come from the same trajectory,
    as the paper states; when a trajectory has no state beyond H the anchor is re-drawn.
    """

    lr: float = 3e-4
    batch_size: int = 1024
    steps: int = 20_000  # the paper's pre-training length
    hidden_dims: tuple[int, ...] = (512, 512, 512)
    rep_dim: int = 10
    normalize: bool = True
    horizon: int = 25  # H
    temperature: float = 1.0  # T
    negatives: str = 'same_traj'  # or 'in_batch'
    no_negative: str = 'resample'  # or 'other' (v- from the whole dataset)
    compute_dtype: str = 'float32'  # 'bfloat16': activations and matmuls in bf16 (nets.py)

    def __post_init__(self):
        nets.compute_dtype(self.compute_dtype)
        if self.negatives not in NEGATIVES:
            raise ValueError(f'negatives must be one of {NEGATIVES}, got {self.negatives!r}')


def _encoders(cfg: Config):
    enc = nets.Encoder(cfg.hidden_dims, cfg.rep_dim, normalize=cfg.normalize, dtype=nets.compute_dtype(cfg.compute_dtype))
    return enc, enc  # same architecture, separate parameters


def init(key: jax.Array, obs_dim: int, cfg: Config = Config()) -> AgentState:
    """A fresh AgentState: the encoders phi', psi' and Adam's state."""
    k_phi, k_psi, k_state = jax.random.split(key, 3)
    phi, psi = _encoders(cfg)
    x = jnp.zeros((1, obs_dim))
    params = {'phi': phi.init(k_phi, x), 'psi': psi.init(k_psi, x)}
    return new_state(k_state, params, dict(lr=cfg.lr, temperature=cfg.temperature))


def sample_batch(key: jax.Array, ds: Dataset, cfg: Config = Config()) -> dict:
    """Triples (anchor, positive <= H ahead, negative > H ahead)."""
    return sampling.contrastive_triples(key, ds, cfg.batch_size, cfg.horizon, cfg.no_negative)


def binary_nce(pos_logits: jax.Array, neg_logits: jax.Array, neg_weights: jax.Array | None = None) -> jax.Array:
    """-(mean log sigma(pos) + mean log(1 - sigma(neg))), log(1 - sigma(x)) = log sigma(-x). The
    negatives' mean is weighted by `neg_weights` (summing to 1) when given, else uniform."""
    neg_term = jax.nn.log_sigmoid(-neg_logits)
    neg_term = neg_term.mean() if neg_weights is None else jnp.sum(neg_weights * neg_term)
    return -(jax.nn.log_sigmoid(pos_logits).mean() + neg_term)


def in_batch_weights(n: int, dtype=jnp.float32) -> jax.Array:
    """(n, n) weights of the in-batch negatives: uniform over the off-diagonal pairs (i != j)."""
    return (1.0 - jnp.eye(n, dtype=dtype)) / (n * (n - 1))


def loss(params: dict, batch: dict, hparams: dict, key: jax.Array, cfg: Config) -> tuple[jax.Array, dict]:
    """(binary NCE over the batch's positives and negatives, metrics)."""
    del key
    phi, psi = _encoders(cfg)
    t = hparams['temperature']
    u = phi.apply(params['phi'], batch['anchors'])
    vp = psi.apply(params['psi'], batch['positives'])
    pos = jnp.sum(u * vp, -1) / t
    if cfg.negatives == 'same_traj':
        vn = psi.apply(params['psi'], batch['negatives'])
        neg = jnp.sum(u * vn, -1) / t
        w = jnp.full_like(neg, 1.0 / neg.size)
    else:  # row i pairs anchor i with every positive; the off-diagonal pairs are the negatives
        neg = u @ vp.T / t
        w = in_batch_weights(neg.shape[0], neg.dtype)
    nce = binary_nce(pos, neg, w)
    metrics = {'rep/loss': nce, 'rep/logit_pos': pos.mean(), 'rep/logit_neg': jnp.sum(w * neg),
               'rep/accuracy': 0.5 * ((pos > 0).mean() + jnp.sum(w * (neg < 0))),
               'rep/neg_same_traj': batch['neg_same_traj'].mean()}
    return nce, metrics


def update(state: AgentState, batch: dict, cfg: Config = Config()) -> tuple[AgentState, dict]:
    """One Adam step on the batch; returns (new state, metrics)."""
    state, _, metrics = apply_gradients(state, lambda *a: loss(*a, cfg=cfg), batch)
    return state, metrics


def encode(params, obs: jax.Array, goals: jax.Array, cfg: Config = Config()) -> tuple[jax.Array, jax.Array]:
    """(phi'(obs), psi'(goals))."""
    phi, psi = _encoders(cfg)
    return phi.apply(params['phi'], obs), psi.apply(params['psi'], goals)


def hiql_overrides(cfg: Config) -> dict:
    """The HIQL Config fields that must agree with the pre-trained encoders."""
    return dict(rep_mode='contrastive', rep_dim=cfg.rep_dim, rep_hidden_dims=cfg.hidden_dims,
                rep_normalize=cfg.normalize)

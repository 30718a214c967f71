"""Contrastive pre-training of the state encoder phi'(s) and goal encoder psi'(g) (the paper, section 3.2).

Binary NCE on triples (u, v+, v-) from the same trajectory (`data.sampling.contrastive_triples`):
  maximise  log sigma(phi'(u) . psi'(v+) / T) + log(1 - sigma(phi'(u) . psi'(v-) / T)),
v+ within H steps after u, v- more than H steps after u. With `negatives = 'in_batch'` (an
ablation, CRL-style) the negatives of anchor i are the positives of every other anchor j != i,
each pair weighted so that positives and negatives count equally, as in the same-trajectory loss.
With `cross_trajectory` (hgr_mjx's extension, `data/joins.py`) some positives lie on other
trajectories, within H transitions along the dataset's trajectories joined where states coincide;
`prepare` builds the joins once per run, on device.
`agents/hiql_contrastive.py` pre-trains with this module and freezes the encoders inside HIQL.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from hgr_mjx.agents import nets
from hgr_mjx.agents.common import AgentState, apply_gradients, new_state
from hgr_mjx.data import joins, sampling
from hgr_mjx.data.dataset import Dataset

NEGATIVES = ('same_traj', 'in_batch')


@dataclasses.dataclass(frozen=True)
class Config:
    """Pre-training settings. The paper gives the objective and 20k steps; the rest is chosen here.

    rep_dim 10 and length normalisation match HIQL's phi, so the high-level policy predicts the
    same kind of code and acting normalises it the same way. H = 25 equals HIQL's subgoal_steps on
    the mazes: "reachable within H" then means "within one subgoal". T = 1: codes have norm
    sqrt(10), so logits lie in [-10, 10], enough to saturate the sigmoid.
    """

    lr: float = 3e-4  # Adam learning rate (traced)
    batch_size: int = 1024  # triples per update
    steps: int = 20_000  # the paper's pre-training length
    hidden_dims: tuple[int, ...] = (512, 512, 512)  # phi' and psi', each
    rep_dim: int = 10  # code size
    normalize: bool = True  # codes length-normalised to sqrt(rep_dim), like HIQL's phi
    horizon: int = 25  # H: positives at most H steps ahead, negatives more than H
    temperature: float = 1.0  # T of the logits (traced)
    negatives: str = 'same_traj'  # 'same_traj' (the paper) or 'in_batch' (an ablation)
    no_negative: str = 'resample'  # anchor with no state beyond H: 'resample' it, or take v- from 'other' rows
    compute_dtype: str = 'float32'  # 'bfloat16': activations and matmuls in bf16 (nets.py; a deviation)
    cross_trajectory: bool = False  # positives across joined trajectories too (data/joins.py; not the paper)
    p_cross: float = 0.5  # share of the anchors with a join within reach that take a cross positive
    join_stride: int = 4  # every join_stride-th valid row is a node of the kNN graph
    join_neighbours: int = 4  # k of the kNN graph
    join_radius_scale: float = 1.0  # join radius = this x the median one-step displacement
    join_dims: int = 0  # leading observation dims the join distance uses (0 = all)

    def __post_init__(self):
        nets.compute_dtype(self.compute_dtype)
        if self.negatives not in NEGATIVES:
            raise ValueError(f'negatives must be one of {NEGATIVES}, got {self.negatives!r}')
        if not 0.0 <= self.p_cross <= 1.0:
            raise ValueError(f'p_cross must lie in [0, 1], got {self.p_cross}')


def encoder(cfg: Config) -> nets.Encoder:
    """The architecture of phi' and of psi' (separate parameters)."""
    return nets.Encoder(cfg.hidden_dims, cfg.rep_dim, normalize=cfg.normalize, dtype=nets.compute_dtype(cfg.compute_dtype))


def init(key: jax.Array, obs_dim: int, cfg: Config = Config()) -> AgentState:
    """A fresh AgentState: the encoders phi', psi' and Adam's state."""
    k_phi, k_psi, k_state = jax.random.split(key, 3)
    x = jnp.zeros((1, obs_dim))
    params = {'phi': encoder(cfg).init(k_phi, x), 'psi': encoder(cfg).init(k_psi, x)}
    return new_state(k_state, params, dict(lr=cfg.lr, temperature=cfg.temperature))


def prepare(ds: Dataset, cfg: Config = Config()) -> Dataset | joins.JoinedData:
    """What `sample_batch` reads: the dataset, with its joins when `cross_trajectory`."""
    if not cfg.cross_trajectory:
        return ds
    return joins.JoinedData(ds=ds, joins=joins.build(ds, cfg.join_stride, cfg.join_neighbours, cfg.join_radius_scale,
                                                     cfg.join_dims))


def sample_batch(key: jax.Array, data: Dataset | joins.JoinedData, hp: dict, cfg: Config = Config()) -> dict:
    """Triples (anchor, positive <= H ahead, negative > H ahead) from `prepare`'s data."""
    del hp
    ds, js = (data.ds, data.joins) if isinstance(data, joins.JoinedData) else (data, None)
    return sampling.contrastive_triples(key, ds, cfg.batch_size, cfg.horizon, cfg.no_negative, joins=js,
                                        p_cross=cfg.p_cross)


def binary_nce(pos_logits: jax.Array, neg_logits: jax.Array, neg_weights: jax.Array | None = None) -> jax.Array:
    """-(mean log sigma(pos) + mean log(1 - sigma(neg))), log(1 - sigma(x)) = log sigma(-x). The
    negatives' mean is weighted by `neg_weights` (summing to 1) when given, else uniform."""
    neg_term = jax.nn.log_sigmoid(-neg_logits)
    neg_term = neg_term.mean() if neg_weights is None else jnp.sum(neg_weights * neg_term)
    return -(jax.nn.log_sigmoid(pos_logits).mean() + neg_term)


def in_batch_weights(n: int, dtype=jnp.float32) -> jax.Array:
    """(n, n) weights of the in-batch negatives: uniform over the off-diagonal pairs (i != j)."""
    return (1.0 - jnp.eye(n, dtype=dtype)) / (n * (n - 1))


def nce_loss(params: dict, batch: dict, hp: dict, key: jax.Array, cfg: Config) -> tuple[jax.Array, dict]:
    """(binary NCE over the batch's positives and negatives, metrics)."""
    del key
    u, vp = encode(params, batch['anchors'], batch['positives'], cfg)
    t = hp['temperature']
    pos = jnp.sum(u * vp, -1) / t
    if cfg.negatives == 'same_traj':
        vn = encoder(cfg).apply(params['psi'], batch['negatives'])
        neg = jnp.sum(u * vn, -1) / t
        w = jnp.full_like(neg, 1.0 / neg.size)
    else:  # row i pairs anchor i with every positive; the off-diagonal pairs are the negatives
        neg = u @ vp.T / t
        w = in_batch_weights(neg.shape[0], neg.dtype)
    loss = binary_nce(pos, neg, w)
    metrics = {'rep/loss': loss, 'rep/logit_pos': pos.mean(), 'rep/logit_neg': jnp.sum(w * neg),
               'rep/accuracy': 0.5 * ((pos > 0).mean() + jnp.sum(w * (neg < 0))),
               'rep/neg_same_traj': batch['neg_same_traj'].mean()}
    if 'join_radius' in batch:  # cross-trajectory positives
        metrics.update({'rep/pos_cross': batch['pos_cross'].mean(), 'rep/join_radius': batch['join_radius'],
                        'rep/cross_available': batch['cross_available'].mean()})
    return loss, metrics


def update(state: AgentState, batch: dict, cfg: Config = Config()) -> tuple[AgentState, dict]:
    """One Adam step on `nce_loss`; returns (new state, metrics)."""
    state, _, metrics = apply_gradients(state, lambda *a: nce_loss(*a, cfg=cfg), batch)
    return state, metrics


def encode(params, obs: jax.Array, goals: jax.Array, cfg: Config = Config()) -> tuple[jax.Array, jax.Array]:
    """(phi'(obs), psi'(goals))."""
    enc = encoder(cfg)
    return enc.apply(params['phi'], obs), enc.apply(params['psi'], goals)


def scores(params, obs: jax.Array, goals: jax.Array, cfg: Config = Config()) -> dict:
    """How near each goal looks from each state (larger = nearer): {'code': phi'(s) . psi'(g)}."""
    u, v = encode(params, obs, goals, cfg)
    return {'code': jnp.sum(u * v, -1)}

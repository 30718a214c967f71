"""hiql-contrastive, the paper's method: HIQL on frozen, contrastively pre-trained encoders.

1. Pre-train phi'(s) and psi'(g) with `agents/contrastive.py` (binary NCE, horizon H).
2. Freeze them and train HIQL's losses (`agents/hiql.py`) with the codes in place of phi.
The paper can be read two ways (docs/deviations.md); `inputs` picks one:
  'drop-in'  (the default) its text, the encoders "replace the original encoder in HIQL": OGBench's
             input structure with psi'(g) where HIQL has phi([s; g]):
               V(s, psi'(g));  pi_l(a | s, psi'(w));  pi_h(psi'(w) | s, g);
  'literal'  its formulas, phi'(s) in place of s everywhere:
               V(phi'(s), psi'(g));  pi_l(a | phi'(s), psi'(w));  pi_h(psi'(w) | phi'(s), psi'(g)).
The default was chosen by the campaign's readings cells (docs/results.md, "hiql-contrastive's
readings"): drop-in beat literal by the mean over three stitch and explore datasets, seeds paired.
Every update and every action encodes its states and goals with the frozen encoders.
"""

from __future__ import annotations

import dataclasses
from types import ModuleType

import jax
import jax.numpy as jnp

from hgr_mjx.agents import contrastive, hiql, nets
from hgr_mjx.agents.common import AgentState, new_state
from hgr_mjx.data.dataset import Dataset

_PRE = contrastive.Config()


@dataclasses.dataclass(frozen=True)
class Config(hiql.Config):
    """HIQL's fields and OGBench's defaults (agents/hiql.py; `rep_dim` is the size of both codes), then
    the pre-training's (agents/contrastive.py) and the method's own."""

    rep_hidden_dims: tuple[int, ...] = _PRE.hidden_dims  # phi' and psi' widths
    rep_normalize: bool = _PRE.normalize  # codes length-normalised, like HIQL's phi
    horizon: int = _PRE.horizon  # H of the pre-training's positives and negatives
    temperature: float = _PRE.temperature  # T of the pre-training's logits
    negatives: str = _PRE.negatives  # 'same_traj' (the paper) or 'in_batch' (an ablation)
    no_negative: str = _PRE.no_negative  # see contrastive.Config
    pretrain_steps: int = _PRE.steps  # the paper's 20k
    pretrain_lr: float = _PRE.lr  # the pre-training's Adam learning rate
    pretrain_batch_size: int = _PRE.batch_size  # triples per pre-training update
    inputs: str = 'drop-in'  # 'drop-in' (the paper's text) or 'literal' (its formulas); module docstring
    cross_trajectory: bool = _PRE.cross_trajectory  # positives across joined trajectories (data/joins.py)
    p_cross: float = _PRE.p_cross  # see contrastive.Config
    join_stride: int = _PRE.join_stride  # see contrastive.Config
    join_neighbours: int = _PRE.join_neighbours  # see contrastive.Config
    join_radius_scale: float = _PRE.join_radius_scale  # see contrastive.Config
    join_dims: int = _PRE.join_dims  # see contrastive.Config

    def __post_init__(self):
        super().__post_init__()
        if self.inputs not in INPUTS:
            raise ValueError(f'hiql-contrastive: inputs must be one of {INPUTS}, got {self.inputs!r}')
        if self.low_actor_rep_grad:
            raise ValueError('hiql-contrastive: low_actor_rep_grad must be False (the encoders are frozen)')
        pretraining(self)  # validates the pre-training fields


INPUTS = ('drop-in', 'literal')
FROZEN = ('target_value', 'phi', 'psi')
# Config fields that change only the pre-training, not the graph that trains and evaluates with its
# encoders: variants that differ in these alone share one vmapped training graph (study.training_key)
PRETRAIN_ONLY = ('horizon', 'temperature', 'negatives', 'no_negative', 'pretrain_steps', 'pretrain_lr',
                 'pretrain_batch_size', 'cross_trajectory', 'p_cross', 'join_stride', 'join_neighbours',
                 'join_radius_scale', 'join_dims')


def pretraining(cfg: Config) -> tuple[ModuleType, contrastive.Config]:
    """The pre-training this agent needs: (module, its config)."""
    return contrastive, contrastive.Config(
        lr=cfg.pretrain_lr, batch_size=cfg.pretrain_batch_size, steps=cfg.pretrain_steps, hidden_dims=cfg.rep_hidden_dims,
        rep_dim=cfg.rep_dim, normalize=cfg.rep_normalize, horizon=cfg.horizon, temperature=cfg.temperature,
        negatives=cfg.negatives, no_negative=cfg.no_negative, compute_dtype=cfg.compute_dtype,
        cross_trajectory=cfg.cross_trajectory, p_cross=cfg.p_cross, join_stride=cfg.join_stride,
        join_neighbours=cfg.join_neighbours, join_radius_scale=cfg.join_radius_scale, join_dims=cfg.join_dims)


def encoding(cfg: Config) -> hiql.Encoding:
    """The method's inputs (`cfg.inputs`): the goal is always psi'(g); the state phi'(s) ('literal')
    or s ('drop-in'); pi_h sees [phi'(s), psi'(g)] ('literal') or [s, g] ('drop-in')."""
    enc = contrastive.encoder(pretraining(cfg)[1])

    def goal(p, s, g):
        return enc.apply(p['psi'], g)

    if cfg.inputs == 'drop-in':
        return hiql.Encoding(state=lambda p, s: s, goal=goal, high=lambda p, s, g: jnp.concatenate([s, g], -1),
                             normalize=cfg.rep_normalize)
    return hiql.Encoding(state=lambda p, s: enc.apply(p['phi'], s), goal=goal,
                         high=lambda p, s, g: jnp.concatenate([enc.apply(p['phi'], s), goal(p, s, g)], -1),
                         normalize=cfg.rep_normalize)


def _input_dims(cfg: Config, obs_dim: int) -> tuple[int, int]:
    """(what V and pi_l see of the state, the size of pi_h's input)."""
    if cfg.inputs == 'drop-in':
        return obs_dim, 2 * obs_dim
    return cfg.rep_dim, 2 * cfg.rep_dim


def init(key: jax.Array, obs_dim: int, act_dim: int, cfg: Config = Config(),
         pretrained: AgentState | None = None) -> AgentState:
    """HIQL's value and actors over the codes, with the `pretrained` encoders (fresh ones, for shapes, if None)."""
    k_enc, k_rest, k_state = jax.random.split(key, 3)
    if pretrained is None:
        pretrained = contrastive.init(k_enc, obs_dim, pretraining(cfg)[1])
    state_dim, high_dim = _input_dims(cfg, obs_dim)
    params = hiql.init_params(k_rest, hiql.networks(cfg, act_dim, with_goal_rep=False), state_dim, high_dim,
                              cfg.rep_dim)
    params.update(phi=pretrained.params['phi'], psi=pretrained.params['psi'])
    return new_state(k_state, params, hiql.hparams(cfg), FROZEN)


def sample_batch(key: jax.Array, ds: Dataset, hp: dict, cfg: Config = Config()) -> dict:
    """HIQL's hierarchical batch."""
    return hiql.sample_batch(key, ds, hp, cfg)


def update(state: AgentState, batch: dict, cfg: Config = Config()) -> tuple[AgentState, dict]:
    """One HIQL update with the encoders frozen; returns (new state, metrics)."""
    nn_ = hiql.networks(cfg, batch['actions'].shape[-1], with_goal_rep=False)
    return hiql.update_with(state, batch, nn_, encoding(cfg), FROZEN)


def act(params, obs: jax.Array, goal: jax.Array, key: jax.Array, temperature, cfg: Config = Config()) -> jax.Array:
    """HIQL's hierarchical action on the `cfg.inputs` encoding of obs and goal."""
    return hiql.act_with(params, obs, goal, key, temperature, _networks(cfg, params), encoding(cfg))


def scores(params, obs: jax.Array, goals: jax.Array, cfg: Config = Config()) -> dict:
    """How near each goal looks from each state (larger = nearer): the pre-trained code similarity
    phi'(s) . psi'(g) ('code') and the learned value V ('value')."""
    return {**contrastive.scores(params, obs, goals, pretraining(cfg)[1]),
            **hiql.scores_with(params, obs, goals, _networks(cfg, params), encoding(cfg))}


def _networks(cfg: Config, params: dict) -> hiql.Networks:
    return hiql.networks(cfg, nets.GaussianActor.output_dim(params['low_actor']), with_goal_rep=False)

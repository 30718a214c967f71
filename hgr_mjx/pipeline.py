"""The whole run as pure functions: pre-training -> training with in-graph evaluation points.

`run(key, ...)` is one jittable function (vmap it over keys for seeds). The CLI drives the same
pieces in chunks (`init_run`, `train_chunk`, `evaluate_policy`) only to show progress and write
checkpoints; both use the same key derivation, so they give the same numbers for the same seed.

Key derivation per seed key: (k_pretrain, k_agent, k_eval) = split(key, 3); the i-th evaluation
uses fold_in(k_eval, i), so evaluation never perturbs the training RNG stream.

`run` trains first, keeping the policy parameters of every evaluation point, and then evaluates
all points in one batched rollout: MJX stepping costs nearly the same per step at batch 250 as at
batch 10,000, so one rollout of every point (and, under vmap, every seed) side by side costs about
what one evaluation point costs in the loop.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
from flax import struct

from hgr_mjx.agents import contrastive, registry
from hgr_mjx.agents.common import AgentState
from hgr_mjx.data.dataset import Dataset
from hgr_mjx.evaluate import EvalResult, evaluate


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """Schedule of a run (OGBench's protocol by default).

    Attributes:
      steps: training steps after pre-training (OGBench: 1M).
      eval_interval: steps between evaluation points; the first point is before training
        (OGBench evaluates at step 1 and every 100k).
      eval_episodes: episodes per task at each point (OGBench: 50).
      report_steps: the points averaged into the reported number (OGBench: 800k, 900k, 1M).
      chunk_steps: updates per compiled call when driven by the CLI (divides eval_interval).
      final_eval_episodes: if > 0, the final policy is evaluated again with this many episodes
        per task (a multiple of eval_episodes; the last point's episodes are among them), for
        tighter error bars than OGBench's 50 (`RunResult.final_success`).
    """

    steps: int = 1_000_000
    eval_interval: int = 100_000
    eval_episodes: int = 50
    report_steps: tuple[int, ...] = (800_000, 900_000, 1_000_000)
    chunk_steps: int = 10_000
    final_eval_episodes: int = 0

    def __post_init__(self):
        if self.steps % self.eval_interval or self.eval_interval % self.chunk_steps:
            raise ValueError(f'need chunk_steps | eval_interval | steps, got {self.chunk_steps}, '
                             f'{self.eval_interval}, {self.steps}')
        if self.final_eval_episodes % self.eval_episodes:
            raise ValueError(f'final_eval_episodes {self.final_eval_episodes} must be a multiple of eval_episodes '
                             f'{self.eval_episodes}')

    @property
    def eval_steps(self) -> tuple[int, ...]:
        return tuple(range(0, self.steps + 1, self.eval_interval))

    @property
    def final_extra_points(self) -> int:
        """Evaluation keys past the last point that the final policy's extra episodes use."""
        return self.final_eval_episodes // self.eval_episodes - 1 if self.final_eval_episodes else 0


@struct.dataclass
class RunResult:
    """Final agent state and, per evaluation point, per-task success and episode lengths."""

    state: AgentState
    eval_success: jax.Array  # (num_points, T, E)
    eval_length: jax.Array  # (num_points, T, E)
    pretrain_metrics: dict
    train_metrics: dict  # per evaluation period, the mean of its chunks' last-update metrics, (num_points - 1,)
    final_success: jax.Array | None = None  # (T, final_eval_episodes) when asked for


def pretrain_init(key: jax.Array, spec: registry.AgentSpec, obs_dim: int) -> AgentState | None:
    """The contrastive pre-training state of a run (None for agents without pre-training)."""
    if spec.pretrain is None:
        return None
    return contrastive.init(jax.random.split(key, 3)[0], obs_dim, spec.pretrain)


def agent_init(key: jax.Array, spec: registry.AgentSpec, obs_dim: int, act_dim: int,
               pretrained: AgentState | None = None) -> AgentState:
    """The agent's initial state; hiql-contrastive takes the (trained) pre-training state's encoders."""
    k_agent = jax.random.split(key, 3)[1]
    if spec.pretrain is None:
        return spec.module.init(k_agent, obs_dim, act_dim, spec.config)
    encoders = {'phi': pretrained.params['phi'], 'psi': pretrained.params['psi']}
    return spec.module.init(k_agent, obs_dim, act_dim, spec.config, encoders=encoders)


def init_run(key: jax.Array, spec: registry.AgentSpec, ds: Dataset, obs_dim: int, act_dim: int,
             chunk_steps: int) -> tuple[AgentState, dict]:
    """Pre-train (in chunks of `chunk_steps`, as the CLI does) when needed, then initialise the agent."""
    pstate, metrics = pretrain_init(key, spec, obs_dim), {}
    if pstate is not None:
        steps = spec.pretrain.steps
        if steps % chunk_steps:
            raise ValueError(f'pre-training steps {steps} must be a multiple of chunk_steps {chunk_steps}')

        def chunk(s, _):
            return registry.train_steps(contrastive, spec.pretrain, s, ds, chunk_steps)

        pstate, metrics = jax.lax.scan(chunk, pstate, None, length=steps // chunk_steps)
        metrics = jax.tree_util.tree_map(lambda m: m[-1], metrics)
    return agent_init(key, spec, obs_dim, act_dim, pstate), metrics


def policy_fn(spec: registry.AgentSpec):
    """act_fn(params, obs, goal, key, temperature) for `evaluate`."""
    return functools.partial(_act, spec.module, spec.config)


def _act(module, cfg, params, obs, goal, key, temperature):
    return module.act(params, obs, goal, key, temperature, cfg)


def evaluate_policy(env, spec: registry.AgentSpec, params, key: jax.Array, point: int, episodes: int,
                    record: bool = False) -> EvalResult:
    """Evaluation point `point` of a run whose evaluation key is `key` (k_eval)."""
    return evaluate(env, policy_fn(spec), params, jax.random.fold_in(key, point), episodes, record_trajectories=record)


def eval_key(key: jax.Array) -> jax.Array:
    return jax.random.split(key, 3)[2]


def run(key: jax.Array, spec: registry.AgentSpec, env, ds: Dataset, rc: RunConfig) -> RunResult:
    """The whole run in one graph: pre-train, train with a policy snapshot every eval_interval steps,
    then evaluate every snapshot (and the final policy's extra episodes) in one batched rollout.

    `spec`, `env` and `rc` are static; jit with them bound (functools.partial) and `ds` as an argument.
    The numbers equal those of evaluating inside the training loop with the same keys.
    """
    state, pre_metrics = init_run(key, spec, ds, ds.obs_dim, ds.action_dim, min(rc.chunk_steps, spec.pretrain.steps)
                                  if spec.pretrain is not None else rc.chunk_steps)
    cfg, train_ds = training_inputs(spec, state.params, ds)
    return train_and_evaluate(key, state, spec, cfg, env, train_ds, rc).replace(pretrain_metrics=pre_metrics)


def train_and_evaluate(key: jax.Array, state: AgentState, spec: registry.AgentSpec, train_cfg, env,
                       train_ds: Dataset, rc: RunConfig) -> RunResult:
    """`run` after initialisation: train `state` on `train_ds` with `train_cfg` (see `training_inputs`),
    then evaluate the snapshots. A sweep over pre-training variants vmaps this over (state, train_ds)."""
    k_eval = eval_key(key)
    chunks = rc.eval_interval // rc.chunk_steps

    def period(s, _):
        def chunk(s, _):
            return registry.train_steps(spec.module, train_cfg, s, train_ds, rc.chunk_steps)

        s, metrics = jax.lax.scan(chunk, s, None, length=chunks)
        return s, (policy_params(s.params), jax.tree_util.tree_map(jnp.mean, metrics))

    first = policy_params(state.params)
    state, (snapshots, metrics) = jax.lax.scan(period, state, None, length=len(rc.eval_steps) - 1)
    snapshots = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[None], b]), first, snapshots)
    points = jnp.arange(len(rc.eval_steps))
    extra = rc.final_extra_points
    if extra > 0:  # the final policy again under evaluation keys past the last point
        last = jax.tree_util.tree_map(lambda a: jnp.repeat(a[-1:], extra, axis=0), snapshots)
        snapshots = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), snapshots, last)
        points = jnp.arange(len(rc.eval_steps) + extra)
    res = jax.vmap(lambda p, i: evaluate_policy(env, spec, p, k_eval, i, rc.eval_episodes))(snapshots, points)
    n = len(rc.eval_steps)
    final = None
    if rc.final_eval_episodes:
        final = jnp.concatenate(list(res.success[n - 1:]), axis=-1)  # (T, final_eval_episodes)
    return RunResult(state=state, eval_success=res.success[:n], eval_length=res.length[:n],
                     pretrain_metrics={}, train_metrics=metrics, final_success=final)


def training_inputs(spec: registry.AgentSpec, params, ds: Dataset):
    """(config, dataset) the training updates read: the agent's own `training_inputs` where it has
    one (hiql-contrastive with frozen encoders trains on precomputed codes), else unchanged."""
    fn = getattr(spec.module, 'training_inputs', None)
    return (spec.config, ds) if fn is None else fn(params, ds, spec.config)


def training_config(spec: registry.AgentSpec):
    """The config of `training_inputs` alone (static; no parameters needed)."""
    fn = getattr(spec.module, 'training_config', None)
    return spec.config if fn is None else fn(spec.config)


def policy_params(params: dict) -> dict:
    """The parameters acting reads: everything but target networks."""
    return {k: v for k, v in params.items() if not k.startswith('target')}


def reported_success(eval_success: jax.Array, rc: RunConfig) -> jax.Array:
    """OGBench's number per seed: the mean overall success over `report_steps` (last axes (T, E))."""
    idx = [rc.eval_steps.index(s) for s in rc.report_steps if s in rc.eval_steps]
    if not idx:
        idx = [len(rc.eval_steps) - 1]
    return eval_success[..., jnp.asarray(idx), :, :].mean(axis=(-1, -2, -3))

"""The only driver of a run: its keys, pre-training, training in chunks, evaluation points, final evaluation.

`run(key, spec, env, ds, rc)` is the whole run of one seed as one jittable function; vmap it over
keys for seeds. `drive(...)` runs the same pieces from the host, one compiled chunk of updates at
a time, and yields after every chunk and evaluation, so that the CLI can show progress and write
checkpoints; it evaluates each point as it is reached. Both split keys the same way and chunk the
updates alike, so for the same key they give the same numbers (tests/test_train.py).

Keys per seed: (k_pretrain, k_agent, k_eval) = split(key, 3); evaluation point i uses
fold_in(k_eval, i), so evaluation never perturbs the training RNG stream. The final policy's extra
episodes are the last point's next episodes (`final_offsets`; `evaluation.episode_keys`), so
`python -m hgr_mjx.evaluate RUN --episodes F` repeats them.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Callable, Iterator, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from hgr_mjx import diagnostics
from hgr_mjx.agents.common import AgentState
from hgr_mjx.agents.registry import AgentSpec
from hgr_mjx.data.dataset import Dataset
from hgr_mjx.evaluation import EvalResult, evaluate


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """Schedule of a run (OGBench's protocol by default).

    Attributes:
      steps: training steps after pre-training (OGBench: 1M).
      eval_interval: steps between evaluation points; the first point is before training
        (OGBench evaluates at step 1 and every 100k).
      eval_episodes: episodes per task at each point (OGBench: 50).
      report_steps: the points averaged into the reported number (OGBench: 800k, 900k, 1M).
      chunk_steps: updates per compiled call (divides eval_interval and the pre-training steps).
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
        for name in ('steps', 'eval_interval', 'eval_episodes', 'chunk_steps'):
            if getattr(self, name) <= 0:
                raise ValueError(f'{name} must be positive, got {getattr(self, name)}')
        if self.final_eval_episodes < 0:
            raise ValueError(f'final_eval_episodes must be 0 or positive, got {self.final_eval_episodes}')
        if self.steps % self.eval_interval or self.eval_interval % self.chunk_steps:
            raise ValueError(f'need chunk_steps | eval_interval | steps, got {self.chunk_steps}, '
                             f'{self.eval_interval}, {self.steps}')
        if self.final_eval_episodes % self.eval_episodes:
            raise ValueError(f'final_eval_episodes {self.final_eval_episodes} must be a multiple of eval_episodes '
                             f'{self.eval_episodes}')
        missing = [s for s in self.report_steps if s not in self.eval_steps]
        if missing:
            raise ValueError(f'report_steps {missing} are not evaluation points {self.eval_steps}')

    @property
    def eval_steps(self) -> tuple[int, ...]:
        return tuple(range(0, self.steps + 1, self.eval_interval))

    def pretrain_chunk(self, pretrain_steps: int) -> int:
        """Updates per compiled pre-training call: chunk_steps, or all of them if fewer."""
        chunk = min(self.chunk_steps, pretrain_steps)
        if pretrain_steps % chunk:
            raise ValueError(f'pre-training steps {pretrain_steps} must be a multiple of chunk_steps {chunk}')
        return chunk


@struct.dataclass
class RunResult:
    """Final agent state and, per evaluation point, per-task success and episode lengths."""

    state: AgentState
    eval_success: jax.Array  # (num_points, T, E)
    eval_length: jax.Array  # (num_points, T, E)
    pretrain_metrics: dict  # the last pre-training chunk's mean metrics and the encoders' diagnostic
    train_metrics: dict  # per evaluation period, the mean over its updates, (num_points - 1,)
    diagnostic: dict  # the final agent's `diagnostics.diagnose` ({} without a maze or scores)
    final_success: jax.Array | None = None  # (T, final_eval_episodes) when asked for


def seed_keys(seed: int, seeds: int) -> jax.Array:
    """The run keys of `seeds` seeds from one base seed (leading axis: the seeds)."""
    return jax.random.split(jax.random.PRNGKey(seed), seeds)


class RunKeys(NamedTuple):
    pretrain: jax.Array
    agent: jax.Array
    eval: jax.Array


def run_keys(key: jax.Array) -> RunKeys:
    return RunKeys(*jax.random.split(key, 3))


class NonFiniteLoss(FloatingPointError):
    """A training or pre-training chunk ended with non-finite metrics."""


# ---- the pieces -------------------------------------------------------------------------------

def train_steps(module, cfg, state: AgentState, ds: Dataset, num_steps: int) -> tuple[AgentState, dict]:
    """`num_steps` updates of `module` in one `lax.scan`, sampling on device; returns (state, the mean
    of every update's metrics). Jit with (module, cfg, num_steps) static and the dataset as an argument."""
    if num_steps < 1:
        raise ValueError(f'num_steps must be >= 1, got {num_steps}')

    def step(s, _):
        key, k_batch = jax.random.split(s.key)
        batch = module.sample_batch(k_batch, ds, s.hparams, cfg)
        return module.update(s.replace(key=key), batch, cfg)

    state, metrics = jax.lax.scan(step, state, None, length=num_steps)
    return state, jax.tree_util.tree_map(jnp.mean, metrics)


def prepared(module, cfg, ds: Dataset):
    """What `module.sample_batch` reads: `module.prepare(ds, cfg)` where the module has one, else `ds`."""
    fn = getattr(module, 'prepare', None)
    return ds if fn is None else fn(ds, cfg)


def pretrain_init(key: jax.Array, spec: AgentSpec, obs_dim: int) -> AgentState | None:
    """The pre-training state of a run (None for agents without pre-training)."""
    if spec.pretrain is None:
        return None
    module, cfg = spec.pretrain
    return module.init(run_keys(key).pretrain, obs_dim, cfg)


def agent_init(key: jax.Array, spec: AgentSpec, obs_dim: int, act_dim: int,
               pretrained: AgentState | None = None) -> AgentState:
    """The agent's initial state; an agent with pre-training takes the (trained) pre-training state."""
    k = run_keys(key).agent
    if spec.pretrain is None:
        return spec.module.init(k, obs_dim, act_dim, spec.config)
    return spec.module.init(k, obs_dim, act_dim, spec.config, pretrained)


def policy_params(params: dict) -> dict:
    """The parameters acting reads: everything but target networks."""
    return {k: v for k, v in params.items() if not k.startswith('target')}


def evaluate_point(env, spec: AgentSpec, params: dict, k_eval: jax.Array, point: int | jax.Array, episodes: int,
                   record: bool | str = False, task_ids: tuple[int, ...] | None = None,
                   first_episode: int | jax.Array = 0) -> EvalResult:
    """Evaluation point `point` of a run whose evaluation key is `k_eval`: episodes first_episode ..
    first_episode + episodes - 1 of each task in `task_ids` (default all). record: True keeps the
    trajectories and frames, 'frames' the first episodes' qpos alone (`evaluation.evaluate`)."""
    def act(p, obs, goal, key, temperature):
        return spec.module.act(p, obs, goal, key, temperature, spec.config)

    return evaluate(env, act, policy_params(params), jax.random.fold_in(k_eval, point), episodes,
                    record_trajectories=record is True, task_ids=task_ids, first_episode=first_episode,
                    record_frames=bool(record))


def final_offsets(rc: RunConfig) -> tuple[int, ...]:
    """The first episodes of the final policy's extra batches of eval_episodes each: the last point's
    episodes E, 2E, .., up to final_eval_episodes (none without final_eval_episodes)."""
    return tuple(range(rc.eval_episodes, rc.final_eval_episodes, rc.eval_episodes))


def checkpoint_point(rc: RunConfig, step: int) -> int:
    """The evaluation point whose key evaluates a checkpoint at `step`: its own on the grid of
    evaluation points; one past every point the run uses for a step off the grid (a checkpoint of
    --stop-after), so that such an evaluation shares no episodes with the run's."""
    return rc.eval_steps.index(step) if step in rc.eval_steps else len(rc.eval_steps) + step


def final_success(last: jax.Array, extra: jax.Array) -> jax.Array:
    """The final policy's success (..., T, final_eval_episodes): the last point's (..., T, E) and the
    extra batches' (..., X, T, E) episodes, per task in episode order."""
    parts = [last] + [extra[..., i, :, :] for i in range(extra.shape[-3])]
    return jnp.concatenate(parts, axis=-1)


def reported_success(eval_success: jax.Array, rc: RunConfig) -> jax.Array:
    """OGBench's number per seed: the mean overall success over `report_steps` (last axes (P, T, E))."""
    idx = jnp.asarray([rc.eval_steps.index(s) for s in rc.report_steps] or [len(rc.eval_steps) - 1])
    return eval_success[..., idx, :, :].mean(axis=(-1, -2, -3))


# ---- the whole run in one graph ----------------------------------------------------------------

def pretrain(key: jax.Array, spec: AgentSpec, ds: Dataset, rc: RunConfig,
             probe: diagnostics.Probe | None = None) -> tuple[AgentState | None, dict]:
    """The whole pre-training of one seed in one graph, in chunks as `drive` runs it; its metrics are
    the last chunk's means and, with a `probe`, the trained encoders' diagnostic."""
    state = pretrain_init(key, spec, ds.obs_dim)
    if state is None:
        return None, {}
    module, cfg = spec.pretrain
    chunk = rc.pretrain_chunk(cfg.steps)
    data = prepared(module, cfg, ds)
    state, metrics = jax.lax.scan(lambda s, _: train_steps(module, cfg, s, data, chunk), state, None,
                                  length=cfg.steps // chunk)
    metrics = jax.tree_util.tree_map(lambda m: m[-1], metrics)
    return state, {**metrics, **diagnostics.diagnose(module, cfg, state.params, probe)}


def run(key: jax.Array, spec: AgentSpec, env, ds: Dataset, rc: RunConfig) -> RunResult:
    """The whole run of one seed in one graph: pre-train, train, evaluate every point, diagnose.

    `spec`, `env` and `rc` are static; jit with them bound and `ds` as an argument.
    """
    probe = diagnostics.maze_probe(env, ds)
    pretrained, pre_metrics = pretrain(key, spec, ds, rc, probe)
    state = agent_init(key, spec, ds.obs_dim, ds.action_dim, pretrained)
    result = train_and_evaluate(key, state, spec, env, ds, rc, probe)
    return result.replace(pretrain_metrics=pre_metrics)


def train_and_evaluate(key: jax.Array, state: AgentState, spec: AgentSpec, env, ds: Dataset,
                       rc: RunConfig, probe: diagnostics.Probe | None = None) -> RunResult:
    """`run` after initialisation: train `state` on `ds`, keeping the policy at every evaluation
    point, then evaluate all points (and the final policy's extra episodes) in one batched rollout,
    which on a GPU costs about what one point costs alone; with a `probe`, diagnose the final
    agent. A sweep over pre-training variants vmaps this over their initial states."""
    chunks = rc.eval_interval // rc.chunk_steps
    data = prepared(spec.module, spec.config, ds)

    def period(s, _):
        s, metrics = jax.lax.scan(lambda s, _: train_steps(spec.module, spec.config, s, data, rc.chunk_steps),
                                  s, None, length=chunks)
        return s, (policy_params(s.params), jax.tree_util.tree_map(jnp.mean, metrics))

    first = policy_params(state.params)
    state, (snapshots, metrics) = jax.lax.scan(period, state, None, length=len(rc.eval_steps) - 1)
    snapshots = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[None], b]), first, snapshots)
    extra = final_offsets(rc)
    n = len(rc.eval_steps)
    points = jnp.asarray(list(range(n)) + [n - 1] * len(extra))
    firsts = jnp.asarray([0] * n + list(extra))
    snapshots = jax.tree_util.tree_map(lambda a: jnp.concatenate([a, jnp.repeat(a[-1:], len(extra), axis=0)]),
                                       snapshots)
    k_eval = run_keys(key).eval
    res = jax.vmap(lambda p, i, f: evaluate_point(env, spec, p, k_eval, i, rc.eval_episodes, first_episode=f))(
        snapshots, points, firsts)
    final = final_success(res.success[n - 1], res.success[n:]) if rc.final_eval_episodes else None
    return RunResult(state=state, eval_success=res.success[:n], eval_length=res.length[:n], pretrain_metrics={},
                     train_metrics=metrics, diagnostic=diagnostics.diagnose(spec.module, spec.config, state.params, probe),
                     final_success=final)


# ---- the same run, driven chunk by chunk from the host -------------------------------------------

@dataclasses.dataclass
class Event:
    """What `drive` yields. kind: 'pretrain' (after a pre-training chunk; `step` counts pre-training
    steps; the last one's metrics hold the encoders' diagnostic), 'train' (after a training chunk),
    'eval' (an evaluation point: `result`), or 'final' (the run is done: `result` is the last
    point's, `final` the final policy's success (S, T, F) when asked for, `metrics` the final
    agent's diagnostic and `scores` seed 0's score matrices, for a maze). `state` and `metrics`
    are per seed (leading axis S)."""

    kind: str
    step: int
    state: Any = None
    metrics: dict | None = None
    result: EvalResult | None = None
    final: jax.Array | None = None
    scores: dict | None = None


def check_finite(metrics: dict, what: str) -> None:
    """Raise NonFiniteLoss naming the metrics that are NaN or inf (any seed)."""
    bad = sorted(k for k, v in metrics.items() if not np.all(np.isfinite(np.asarray(v))))
    if bad:
        raise NonFiniteLoss(f'non-finite {bad} {what}')


class Programs(NamedTuple):
    """The jitted, seed-vmapped pieces `drive` calls (see `programs`)."""

    eval_keys: Callable  # keys -> per-seed evaluation keys
    pretrain_init: Callable  # keys -> pre-training states (None without pre-training)
    pretrain_data: Callable | None  # ds -> what the pre-training samples from (None: ds itself)
    pretrain_chunk: Callable | None  # (states, data) -> (states, metrics): one chunk of pre-training updates
    agent_init: Callable  # (keys, pre-training states) -> agent states
    train_data: Callable | None  # ds -> what the agent samples from (None: ds itself)
    train_chunk: Callable  # (states, data) -> (states, metrics): one chunk of updates
    evaluate: Callable  # (params, eval keys, point) -> EvalResult with trajectories (`evaluation_program`)
    final_extra: Callable | None  # (params, eval keys) -> success (S, X, T, E) of the final policy's extra batches
    probe: Callable  # ds -> the env's diagnostics.Probe (None without a maze)
    pretrain_diagnostic: Callable | None  # (pre-training states, probe) -> per-seed diagnostic
    diagnostic: Callable  # (params, probe) -> per-seed diagnostic of the agent
    scores: Callable  # (one seed's params, probe) -> {name: (C, C)} score matrices


def _data_fn(module, cfg) -> Callable | None:
    """`prepared` jitted, for a module with `prepare`; None for one without (no copy of the data)."""
    return None if getattr(module, 'prepare', None) is None else jax.jit(lambda d: prepared(module, cfg, d))


@functools.lru_cache(maxsize=8)
def evaluation_program(spec: AgentSpec, env, episodes: int, task_ids: tuple[int, ...] | None = None,
                       lanes: Callable = jax.vmap, record: bool | str = True) -> Callable:
    """(params, eval keys, point) -> per-seed EvalResult: an evaluation point as a run evaluates it
    (with trajectories; `record` as `evaluate_point`), jitted once per (agent, env, episodes, tasks,
    lanes, record); the program of a run and of `evaluate_checkpoint` alike."""
    return jax.jit(lanes(lambda p, k, i: evaluate_point(env, spec, p, k, i, episodes, record=record,
                                                        task_ids=task_ids), in_axes=(0, 0, None)))


@functools.lru_cache(maxsize=8)
def programs(spec: AgentSpec, env, rc: RunConfig, obs_dim: int, act_dim: int, lanes: Callable = jax.vmap) -> Programs:
    """The compiled pieces of a run, built once per (agent, env, schedule, dims, lanes) in a process,
    so that repeated drives (a resumed run, a notebook, the tests) trace and compile nothing again."""
    pre = spec.pretrain
    pre_data = pre_chunk = pre_diag = None
    if pre is not None:
        module, cfg = pre
        chunk = rc.pretrain_chunk(cfg.steps)
        pre_chunk = jax.jit(lanes(lambda s, d: train_steps(module, cfg, s, d, chunk), in_axes=(0, None)),
                            donate_argnums=0)
        pre_diag = jax.jit(lanes(lambda s, pr: diagnostics.diagnose(module, cfg, s.params, pr), in_axes=(0, None)))
        pre_data = _data_fn(module, cfg)
    score_fn = getattr(spec.module, 'scores', None)
    extra, last = jnp.asarray(final_offsets(rc)), len(rc.eval_steps) - 1
    return Programs(
        eval_keys=jax.jit(lanes(lambda k: run_keys(k).eval)),
        pretrain_init=jax.jit(lanes(lambda k: pretrain_init(k, spec, obs_dim))),
        pretrain_data=pre_data,
        pretrain_chunk=pre_chunk,
        agent_init=jax.jit(lanes(lambda k, p: agent_init(k, spec, obs_dim, act_dim, p))),
        train_data=_data_fn(spec.module, spec.config),
        train_chunk=jax.jit(lanes(lambda s, d: train_steps(spec.module, spec.config, s, d, rc.chunk_steps),
                                  in_axes=(0, None)), donate_argnums=0),
        evaluate=evaluation_program(spec, env, rc.eval_episodes, None, lanes),
        final_extra=jax.jit(lanes(lambda p, k: jax.vmap(
            lambda f: evaluate_point(env, spec, p, k, last, rc.eval_episodes, first_episode=f).success)(extra)))
        if rc.final_eval_episodes else None,
        probe=jax.jit(lambda d: diagnostics.maze_probe(env, d)),
        pretrain_diagnostic=pre_diag,
        diagnostic=jax.jit(lanes(lambda p, pr: diagnostics.diagnose(spec.module, spec.config, p, pr), in_axes=(0, None))),
        scores=jax.jit(lambda p, pr: diagnostics.score_matrices(lambda q, o, g: score_fn(q, o, g, spec.config), p, pr)
                       if score_fn is not None else {}))


def initial_state(keys: jax.Array, spec: AgentSpec, obs_dim: int, act_dim: int,
                  lanes: Callable = jax.vmap) -> AgentState:
    """Per-seed agent states shaped as a run's (untrained pre-training): what a checkpoint restores into."""
    return jax.jit(lanes(lambda k: agent_init(k, spec, obs_dim, act_dim, pretrain_init(k, spec, obs_dim))))(keys)


def drive(keys: jax.Array, spec: AgentSpec, env, ds: Dataset, rc: RunConfig,
          start: tuple[int, AgentState] | None = None, lanes: Callable = jax.vmap) -> Iterator[Event]:
    """Run `keys`' seeds (leading axis S) chunk by chunk, yielding an Event after each piece.

    `start` = (step, state) continues a run from a checkpoint (no pre-training: the state holds it).
    `lanes` vmaps a per-seed function over seeds (`sharding.vmap_lanes` under a device mesh).
    Evaluation records trajectories. A chunk whose metrics are not finite raises NonFiniteLoss
    before its state is yielded, so the last state a caller saved stays the last good one.
    """
    fns = programs(spec, env, rc, ds.obs_dim, ds.action_dim, lanes)
    k_eval = fns.eval_keys(keys)
    probe = fns.probe(ds)
    if start is None:
        pstate = fns.pretrain_init(keys)
        if pstate is not None:
            chunk = rc.pretrain_chunk(spec.pretrain[1].steps)
            n = spec.pretrain[1].steps // chunk
            pdata = ds if fns.pretrain_data is None else fns.pretrain_data(ds)
            for i in range(n):
                pstate, metrics = fns.pretrain_chunk(pstate, pdata)
                check_finite(metrics, f'after pre-training step {(i + 1) * chunk}')
                if i == n - 1 and probe is not None:
                    metrics = {**metrics, **fns.pretrain_diagnostic(pstate, probe)}
                yield Event('pretrain', (i + 1) * chunk, pstate, metrics)
        state, step = fns.agent_init(keys, pstate), 0
    else:
        step, state = start
    data = ds if fns.train_data is None else fns.train_data(ds)
    last = None
    if start is None:
        last = fns.evaluate(state.params, k_eval, 0)
        yield Event('eval', 0, state, result=last)
    while step < rc.steps:
        state, metrics = fns.train_chunk(state, data)
        step += rc.chunk_steps
        check_finite(metrics, f'after training step {step}')
        yield Event('train', step, state, metrics)
        if step in rc.eval_steps:
            last = fns.evaluate(state.params, k_eval, rc.eval_steps.index(step))
            yield Event('eval', step, state, result=last)
    if last is None:  # resumed after the last point: the same key gives the same result
        last = fns.evaluate(state.params, k_eval, len(rc.eval_steps) - 1)
    final = final_success(last.success, fns.final_extra(state.params, k_eval)) if rc.final_eval_episodes else None
    diag = scores = None
    if probe is not None:
        diag = fns.diagnostic(state.params, probe)
        scores = fns.scores(jax.tree_util.tree_map(lambda a: a[0], state.params), probe)
    yield Event('final', step, state, metrics=diag, result=last, final=final, scores=scores)


def evaluate_checkpoint(keys: jax.Array, spec: AgentSpec, env, params: dict, point: int, episodes: int,
                        task_ids: tuple[int, ...] | None = None, lanes: Callable = jax.vmap,
                        record: bool | str = False) -> EvalResult:
    """Evaluate a saved run's per-seed `params` (leading axis S) at evaluation point `point`
    (`checkpoint_point`) with `episodes` per task of `task_ids` (default all): with the run's keys,
    episode count and all its tasks, the numbers the run recorded at that point; each task's
    episodes are the run's first ones plus new ones (`evaluation.episode_keys`)."""
    k_eval = jax.jit(lanes(lambda k: run_keys(k).eval))(keys)
    return evaluation_program(spec, env, episodes, task_ids, lanes, record)(params, k_eval, point)

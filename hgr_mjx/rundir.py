"""A run directory and everything in it, each file written atomically:

  config.json     the resolved run: task, agent config, schedule, dataset, versions, command
  metrics.jsonl   one line per training chunk: step, steps/s and the chunk's mean metrics
  pretrain.json   the last pre-training chunk's metrics (agents with pre-training)
  eval.json       per evaluation point, per seed and task success; the reported number; the final policy's
  segments.json   one entry per sitting (a first start or a --resume): steps, wall time, device, revision
  checkpoints/    orbax checkpoints of the full state (parameters and targets, optimiser, RNG, step)
  success.png, trajectories.png   plots (hgr_mjx/plots.py)
  tensorboard/    TensorBoard event files: mean/ and seed_<i>/ (hgr_mjx/tensorboard.py)
  videos/         one video per task of its first episode, with --video (hgr_mjx/videos.py)
  eval_<step>.json   a later evaluation of checkpoint <step> (python -m hgr_mjx.evaluate)

Orbax writes each checkpoint to a temporary directory and renames it when complete, so a kill
leaves the last finished checkpoint intact, and `--resume` goes on from it with nothing lost.
"""

from __future__ import annotations

import json
import os
import time

import numpy as np
import orbax.checkpoint as ocp

from hgr_mjx.files import atomic_output, write_json

# The layout of config.json and the checkpoints this version writes and reads; raised whenever either changes.
RUN_FORMAT = 1


class RunDirError(ValueError):
    """A run directory that cannot be loaded: not a run, from another version, or a bad checkpoint."""


class RunDir:
    """The files of one run directory, with its orbax checkpoint manager."""

    def __init__(self, path: str, max_checkpoints: int = 2):
        self.path, self.max_checkpoints = path, max_checkpoints
        os.makedirs(path, exist_ok=True)
        self.checkpoints = ocp.CheckpointManager(os.path.abspath(os.path.join(path, 'checkpoints')),
                                                 options=ocp.CheckpointManagerOptions(max_to_keep=max_checkpoints,
                                                                                      create=True))

    def file(self, name: str) -> str:
        return os.path.join(self.path, name)

    # ---- checkpoints ---------------------------------------------------------------------------
    def latest_step(self) -> int | None:
        return self.checkpoints.latest_step()

    def save(self, step: int, state) -> None:
        self.checkpoints.save(step, args=ocp.args.StandardSave(state))
        self.checkpoints.wait_until_finished()

    def steps(self) -> list[int]:
        """The steps of the finished checkpoints, oldest first."""
        return sorted(self.checkpoints.all_steps())

    def restore(self, like, step: int | None = None) -> tuple[int | None, object]:
        """(step, state) of checkpoint `step` (default the latest), shaped like `like`; (None, like) if
        there is none. RunDirError names a missing step, a state of another shape, or unreadable files."""
        steps = self.steps()
        if step is None:
            if not steps:
                return None, like
            step = steps[-1]
        elif step not in steps:
            raise RunDirError(f'{self.path}: no checkpoint at step {step}; it holds {steps or "none"} '
                              f'(a run keeps its last {self.max_checkpoints})')
        try:
            return step, self.checkpoints.restore(step, args=ocp.args.StandardRestore(like))
        except Exception as e:  # noqa: BLE001 - a damaged checkpoint fails inside orbax or tensorstore, each its own way
            if isinstance(e, ValueError) and not isinstance(e, json.JSONDecodeError) and _is_mismatch(e):
                raise RunDirError(f"checkpoint {step} in {self.checkpoints.directory} does not match this run's "
                                  f"state: another agent, config or seed count, or an older hgr_mjx. Resume with the "
                                  f"run's own settings, or start a new run directory. ({e})") from e
            raise RunDirError(f'checkpoint {step} in {self.checkpoints.directory} cannot be read; it is corrupt or '
                              f'incomplete ({type(e).__name__}: {str(e)[:300]})') from e

    # ---- JSON files ------------------------------------------------------------------------------
    def write(self, name: str, obj) -> None:
        write_json(self.file(name), obj)

    def read(self, name: str, default=None):
        if not os.path.exists(self.file(name)):
            return default
        with open(self.file(name)) as f:
            return json.load(f)

    def eval_points(self, resume_step: int | None) -> list[dict]:
        """The evaluation points an earlier sitting recorded up to `resume_step` ([] for a new run)."""
        if resume_step is None:
            return []
        return [p for p in self.read('eval.json', {}).get('points', []) if p['step'] <= resume_step]


def _is_mismatch(e: ValueError) -> bool:
    """Whether orbax refused a restore because the saved tree's structure or shapes differ from the
    requested one (rather than because the files are damaged)."""
    text = str(e).lower()
    return any(w in text for w in ('structure', 'shape', 'do not match', 'does not match', 'mismatch'))


def read_config(path: str) -> dict:
    """config.json of a `hgr_mjx.train` run directory written by this version's RUN_FORMAT; RunDirError
    if there is none, it is not JSON, or another version wrote it."""
    file = os.path.join(path, 'config.json')
    if not os.path.isdir(path):
        raise RunDirError(f'{path}: no such run directory')
    if not os.path.exists(file):
        raise RunDirError(f'{path}: no config.json; not a hgr_mjx.train run directory')
    try:
        with open(file) as f:
            cfg = json.load(f)
    except json.JSONDecodeError as e:
        raise RunDirError(f'{file} is not valid JSON ({e}); the run directory is damaged') from e
    found = cfg.get('run_format') if isinstance(cfg, dict) else None
    if found != RUN_FORMAT:
        raise RunDirError(f'{path} was written by another version of hgr_mjx (run format {found}; this version '
                          f'reads {RUN_FORMAT}); evaluate it with the version that trained it, or train it again')
    return cfg


def run_config(cfg: dict):
    """The `pipeline.RunConfig` a config.json records (its lists back to tuples); RunDirError if this
    version cannot read it."""
    from hgr_mjx.pipeline import RunConfig

    try:
        return RunConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in cfg['run_config'].items()})
    except (KeyError, TypeError, ValueError) as e:
        raise RunDirError(f"config.json's run_config cannot be read by this version of hgr_mjx ({e})") from e


def load_run(path: str, step: int | None = None):
    """(agent spec, config.json, step, per-seed AgentState) of checkpoint `step` (default the latest) of a
    `hgr_mjx.train` run directory; RunDirError (a ValueError) if it has no such checkpoint or cannot
    be read."""
    from hgr_mjx import pipeline
    from hgr_mjx.agents import registry

    cfg = read_config(path)
    run_dir = RunDir(path)
    spec = registry.make_agent(cfg['agent'], cfg['agent_config'])
    keys = pipeline.seed_keys(cfg['seed'], cfg['seeds'])
    dims = cfg['env']['observation_size'], cfg['env']['action_size']
    like = pipeline.initial_state(keys, spec, *dims)
    step, state = run_dir.restore(like, step)
    if step is None:
        raise RunDirError(f'{path}: no checkpoint to load (a run writes its first at its first evaluation point '
                          f'after step 0)')
    return spec, cfg, step, state


class MetricsWriter:
    """metrics.jsonl: one JSON object per line. A new run starts the file afresh; a resumed one keeps
    the lines up to its checkpoint's step."""

    def __init__(self, path: str, resume_step: int | None = None):
        self.path = path
        keep = []
        if resume_step is not None and os.path.exists(path):
            with open(path) as f:
                keep = [line for line in f if json.loads(line).get('step', 0) <= resume_step]
        with atomic_output(path) as tmp, open(tmp, 'w') as f:
            f.writelines(keep)

    def write(self, record: dict) -> None:
        with open(self.path, 'a') as f:
            f.write(json.dumps({k: np.asarray(v).tolist() if hasattr(v, 'tolist') else v
                                for k, v in record.items()}) + '\n')


class Segments:
    """segments.json: one entry per sitting, rewritten at every checkpoint. A sitting that was killed
    counts up to its last checkpoint, as a resume goes on from there."""

    def __init__(self, path: str, start: int, resume: bool, device: str, git_revision: str | None):
        self.path, self.done = path, []
        if resume and os.path.exists(path):
            with open(path) as f:
                self.done = [s for s in json.load(f) if s['end_step'] <= start]
        self.current = dict(start_step=start, end_step=start, wall_s=0.0, train_s=0.0, steps_per_s=None,
                            device=device, git_revision=git_revision,
                            time_utc=time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime()), finished=False)

    def update(self, step: int, wall_s: float, timed_steps: int, timed_secs: float, done: bool = False) -> None:
        rate = timed_steps / timed_secs if timed_secs else None
        self.current.update(end_step=step, wall_s=round(wall_s, 1), train_s=round(timed_secs, 2),
                            steps_per_s=None if rate is None else round(rate, 1), finished=done)
        write_json(self.path, self.done + [self.current])


def eval_point(step: int, result) -> dict:
    """eval.json's record of one point from a per-seed EvalResult (leading axis S)."""
    task = np.asarray(result.success).mean(-1)  # (S, T)
    length = np.asarray(result.length)
    return dict(step=step, task_success=task.tolist(), overall=task.mean(-1).tolist(),
                mean_length=float(length.mean()), mean_length_per_seed=length.mean(axis=(-1, -2)).tolist())


def eval_summary(points: list[dict], eval_episodes: int, report_steps: tuple[int, ...], protocol: dict,
                 final=None) -> dict:
    """eval.json: the points, OGBench's reported number (mean over `report_steps`, per seed), the
    protocol that number follows, and the final policy's success (S, T, F) when there is one."""
    steps = [p['step'] for p in points]
    overall = np.array([p['overall'] for p in points])  # (P, S)
    idx = [steps.index(s) for s in report_steps if s in steps] or [len(steps) - 1]
    reported = overall[idx].mean(0)
    out = dict(points=points, eval_episodes=eval_episodes, report_steps=[steps[i] for i in idx], protocol=protocol,
               reported_per_seed=reported.tolist(), reported_mean=float(reported.mean()),
               reported_std=float(reported.std()))
    if final is not None:
        task = np.asarray(final, np.float64).mean(-1)  # (S, T)
        out['final'] = dict(episodes=int(np.asarray(final).shape[-1]), task_success=task.tolist(),
                            per_seed=task.mean(-1).tolist(), mean=float(task.mean(-1).mean()),
                            std=float(task.mean(-1).std()))
    return out



class Recorder:
    """Everything a run writes from `pipeline.drive`'s events: pretrain.json at the pre-training's
    end, a metrics.jsonl line per training chunk, eval.json and a checkpoint at every evaluation point
    (none at step 0), segments.json at each checkpoint and at the end, and the final summary. It times
    the training chunks too (the first chunk of a sitting, which includes the compile, is left out).

    With `tensorboard`, every metric and evaluation also goes to TensorBoard event files
    (hgr_mjx/tensorboard.py; a resumed run's purge step hides what followed its checkpoint).

    `record(event, now)` takes each event with the `time.perf_counter()` of its arrival; `stop(event)`
    checkpoints a sitting cut short (unless this step's checkpoint is written); `close()` ends it."""

    def __init__(self, run_dir: RunDir, rc, protocol: dict, pretrain_steps: int, step0: int, resumed: bool,
                 device: str, git_revision: str | None, t_start: float, tensorboard: bool = True):
        from hgr_mjx.tensorboard import EventLog

        self.run_dir, self.rc, self.protocol, self.pretrain_steps = run_dir, rc, protocol, pretrain_steps
        self.step0, self.t_start = step0, t_start
        self.events = (EventLog(run_dir.file('tensorboard'), protocol['seeds'], step0 + 1 if resumed else None)
                       if tensorboard else None)
        self.points = run_dir.eval_points(step0 if resumed else None)
        self.metrics = MetricsWriter(run_dir.file('metrics.jsonl'), step0 if resumed else None)
        self.segments = Segments(run_dir.file('segments.json'), step0, resumed, device, git_revision)
        self.timed_steps, self.timed_secs, self.last_chunk_s, self.eval_s = 0, 0.0, 0.0, 0.0
        self.chunk_t0 = time.perf_counter()
        self.summary: dict | None = None
        self.saved_step: int | None = None

    @property
    def steps_per_s(self) -> float | None:
        return self.timed_steps / self.timed_secs if self.timed_secs else None

    def record(self, ev, now: float) -> dict:
        """Write what event `ev` brings; returns what the CLI shows of it (chunk means, a point)."""
        shown: dict = {}
        if ev.kind == 'pretrain':
            if ev.step == self.pretrain_steps:
                self.run_dir.write('pretrain.json', {k: np.asarray(v).tolist() for k, v in ev.metrics.items()})
            self._log(ev.step - self.pretrain_steps, {f'pretrain/{k}': v for k, v in ev.metrics.items()})
        elif ev.kind == 'train':
            dt = now - self.chunk_t0
            if ev.step - self.rc.chunk_steps > self.step0:  # the first chunk of a sitting includes the compile
                self.timed_steps, self.timed_secs = self.timed_steps + self.rc.chunk_steps, self.timed_secs + dt
            self.last_chunk_s = dt
            shown = {k: float(np.mean(v)) for k, v in ev.metrics.items()}
            rate = self.steps_per_s or self.rc.chunk_steps / dt
            self.metrics.write(dict(step=ev.step, steps_per_s=rate, **shown))
            self._log(ev.step, {**ev.metrics, 'steps_per_s': rate})
        elif ev.kind == 'eval':
            self.eval_s = now - self.chunk_t0
            self.points.append(eval_point(ev.step, ev.result))
            self.run_dir.write('eval.json', eval_summary(self.points, self.rc.eval_episodes, self.rc.report_steps,
                                                         self.protocol))
            if ev.step > 0:
                self.run_dir.save(ev.step, ev.state)
                self.saved_step = ev.step
                self.segments.update(ev.step, now - self.t_start, self.timed_steps, self.timed_secs)
            shown = self.points[-1]
            task = np.asarray(shown['task_success'])  # (S, T)
            self._log(ev.step, {'eval/success': task.mean(-1), 'eval/mean_length': shown['mean_length_per_seed'],
                                **{f'eval/task_{t + 1}': task[:, t] for t in range(task.shape[1])}})
            if self.events is not None:
                self.events.flush()
        else:  # 'final'
            self.summary = eval_summary(self.points, self.rc.eval_episodes, self.rc.report_steps, self.protocol,
                                        ev.final)
            if ev.metrics:
                self.summary['diagnostic'] = {k: np.asarray(v).tolist() for k, v in ev.metrics.items()}
            self.run_dir.write('eval.json', self.summary)
            self.segments.update(ev.step, now - self.t_start, self.timed_steps, self.timed_secs, done=True)
            if 'final' in self.summary:
                self._log(ev.step, {'eval/final_success': self.summary['final']['per_seed']})
            self.close()
        self.chunk_t0 = time.perf_counter()
        return shown

    def stop(self, ev) -> None:
        """A sitting cut short at `ev`: its checkpoint (unless written at this step) and segments.json."""
        if self.saved_step != ev.step:
            self.run_dir.save(ev.step, ev.state)
        self.segments.update(ev.step, time.perf_counter() - self.t_start, self.timed_steps, self.timed_secs)
        self.close()

    def close(self) -> None:
        """Flush and close the TensorBoard writers (idempotent)."""
        if self.events is not None:
            self.events.close()
            self.events = None

    def _log(self, step: int, values: dict) -> None:
        """TensorBoard scalars: per-seed arrays (S,) and plain scalars; anything else is not a curve."""
        if self.events is None:
            return
        seeds = self.events.seeds
        self.events.scalars(step, {k: v for k, v in values.items() if np.ndim(v) == 0 or np.shape(v) == (seeds,)})

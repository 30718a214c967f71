"""Train and evaluate an agent on an OGBench task: `python -m hgr_mjx.train --task pointmaze-medium-navigate`.

The run is `hgr_mjx.pipeline.drive`: seeds side by side under vmap, compiled chunks of updates,
evaluation points as they come. This file turns its events into a progress bar, metrics,
checkpoints and plots in the run directory (hgr_mjx/rundir.py). Agent hyperparameters are
overridden with --agent.KEY=VALUE (values parsed as YAML, keys those of the agent's Config,
e.g. --agent.high_alpha=3 or --agent.horizon=10 for hiql-contrastive's pre-training).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
import time

import numpy as np
import yaml

from hgr_mjx.argtypes import non_negative_int, positive_int

STOPPED = 3  # exit status of a run stopped by --stop-after (its checkpoint continues it)

# preset -> (agent overrides, where the agent's Config has the key; run schedule; eval episode limit)
PRESETS = {
    # OGBench's sizes and protocol: 512x3 networks, batch 1024, 1M steps (20k pre-training steps),
    # evaluation every 100k steps with 50 episodes per task (the task's config). Meant for a GPU.
    'ogbench': ({}, {}, None),
    # Small enough for a 2-core CPU in under 10 minutes, data generation included.
    'cpu': (dict(actor_hidden_dims=(64, 64), value_hidden_dims=(64, 64), batch_size=128, rep_hidden_dims=(64, 64),
                 pretrain_batch_size=128, pretrain_steps=2_000),
            dict(steps=75_000, eval_interval=25_000, eval_episodes=10, chunk_steps=5_000), None),
    # Seconds-long plumbing check (tests): tiny networks, 50-step episodes (not OGBench's protocol).
    'smoke': (dict(actor_hidden_dims=(16, 16), value_hidden_dims=(16, 16), batch_size=32, rep_hidden_dims=(16, 16),
                   pretrain_batch_size=32, pretrain_steps=20),
              dict(steps=40, eval_interval=20, eval_episodes=2, chunk_steps=10), 50),
}


def build_parser() -> argparse.ArgumentParser:
    from hgr_mjx import tasks
    from hgr_mjx.agents.registry import AGENT_NAMES

    p = argparse.ArgumentParser(prog='python -m hgr_mjx.train', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog='tasks: ' + ', '.join(tasks.names()))
    p.add_argument('--task', default='pointmaze-medium-navigate',
                   help='OGBench dataset name without -v0 (configs/<task>.yaml; list below); default %(default)s')
    p.add_argument('--agent', default='hiql-contrastive', choices=AGENT_NAMES, help='agent to train (default %(default)s)')
    p.add_argument('--preset', default='ogbench', choices=sorted(PRESETS),
                   help="'ogbench' = OGBench's sizes and protocol (GPU); 'cpu' = a small run that fits a 2-core CPU "
                        "in minutes; 'smoke' = a seconds-long plumbing check (default %(default)s)")
    p.add_argument('--seeds', type=positive_int, default=1, help='seeds trained side by side in one graph (vmap); default 1')
    p.add_argument('--seed', type=int, default=0, help='base PRNG seed; the seeds are split from it (default 0)')
    p.add_argument('--steps', type=positive_int, default=None, help='training steps after pre-training (preset: 1M / 75k / 40)')
    p.add_argument('--eval-interval', type=positive_int, default=None,
                   help="steps between evaluation points (preset: the task's 100k / 25k / 20)")
    p.add_argument('--eval-episodes', type=positive_int, default=None,
                   help="evaluation episodes per task at each point (preset: the task's 50 / 10 / 2)")
    p.add_argument('--report-steps', type=positive_int, nargs='+', default=None,
                   help="evaluation points averaged into the reported number (default: the task's, e.g. 800k 900k "
                        "1M, kept where <= --steps; else the last point)")
    p.add_argument('--chunk-steps', type=positive_int, default=None,
                   help='updates per compiled call, i.e. how often progress, metrics and --stop-after are checked '
                        '(default: the greatest common divisor of the preset\'s 10k / 5k / 10 and --eval-interval)')
    p.add_argument('--final-eval-episodes', type=non_negative_int, default=0,
                   help='if > 0, evaluate the final policy again with this many episodes per task (a multiple of the '
                        'eval episodes; the last point\'s are among them) for tighter error bars; eval.json "final"')
    p.add_argument('--dataset', default=None,
                   help="an OGBench .npz, or a directory holding <dataset>.npz; default: OGBench's data directory "
                        "($OGBENCH_DATA_DIR or ~/.ogbench/data), else the hgr_mjx cache ($HGR_MJX_CACHE or "
                        "~/.cache/hgr_mjx/datasets), else generate it into the cache")
    p.add_argument('--out', default=None, help='run directory (default runs/<task>/<agent>-s<seed>)')
    p.add_argument('--resume', action='store_true',
                   help='continue from the latest checkpoint in --out (pre-training is not redone); a new run when '
                        '--out holds none')
    p.add_argument('--stop-after', type=float, default=None, metavar='SECONDS',
                   help='stop cleanly before this much wall time is spent: checkpoint and exit with status 3, so '
                        'that --resume continues (for time-limited jobs)')
    p.add_argument('--matmul-precision', default='default',
                   choices=('default', 'float32', 'tensorfloat32', 'TF32_TF32_F32', 'BF16_BF16_F32'),
                   help="JAX's float32 matmul precision (default: JAX's own)")
    p.add_argument('--devices', type=positive_int, default=None,
                   help='devices to spread the seeds and evaluation episodes over (default: all; hgr_mjx/sharding.py)')
    p.add_argument('--distributed', action='store_true',
                   help='call jax.distributed.initialize() first, for one run over several hosts')
    p.add_argument('--video', action='store_true',
                   help="write videos/task_<k>.mp4 (or .gif) of seed 0's first episode of each task at the final "
                        "evaluation point; needs OpenGL (without a display, MUJOCO_GL=egl is chosen), skipped "
                        "with the reason where none starts")
    p.add_argument('--no-tensorboard', dest='tensorboard', action='store_false',
                   help='do not write TensorBoard event files (default: <out>/tensorboard/, one run per seed and '
                        'the mean; view with: tensorboard --logdir runs/)')
    return p


def parse_overrides(extra: list[str]) -> dict:
    """--agent.KEY=VALUE tokens -> {KEY: VALUE parsed as YAML}; anything else is an error."""
    out = {}
    for tok in extra:
        if not (tok.startswith('--agent.') and '=' in tok):
            raise ValueError(f'unrecognised argument {tok!r}; agent hyperparameters are --agent.KEY=VALUE (see --help)')
        k, v = tok[len('--agent.'):].split('=', 1)
        out[k] = yaml.safe_load(v)
    return out


def resolve(args, extra: list[str]):
    """(task, agent spec, run config, env kwargs): everything static about the run."""
    from hgr_mjx import tasks
    from hgr_mjx.agents import registry
    from hgr_mjx.pipeline import RunConfig

    task = tasks.get(args.task)
    preset_agent, preset_run, episode_limit = PRESETS[args.preset]
    fields = registry.config_fields(args.agent)
    overrides = {**{k: v for k, v in preset_agent.items() if k in fields}, **task.overrides(args.agent),
                 **parse_overrides(extra)}
    spec = registry.make_agent(args.agent, overrides)
    run = {**dict(steps=1_000_000, eval_interval=task.eval.eval_interval, eval_episodes=task.eval.episodes_per_task,
                  chunk_steps=10_000), **preset_run}
    for flag in ('steps', 'eval_interval', 'eval_episodes', 'chunk_steps'):
        if getattr(args, flag) is not None:
            run[flag] = getattr(args, flag)
    if args.chunk_steps is None:  # the default chunk divides whatever --eval-interval asks for
        run['chunk_steps'] = math.gcd(run['chunk_steps'], run['eval_interval'])
    report = args.report_steps or (task.eval.report_steps if args.preset == 'ogbench' else ())
    report = tuple(s for s in report if s <= run['steps']) or (run['steps'],)
    rc = RunConfig(**run, report_steps=report, final_eval_episodes=args.final_eval_episodes)
    if spec.pretrain is not None:
        rc.pretrain_chunk(spec.pretrain[1].steps)  # raises if the chunks do not divide it
    env_kw = {} if episode_limit is None else dict(max_episode_steps=episode_limit)
    return task, spec, rc, env_kw


def main(argv: list[str] | None = None) -> int:
    from hgr_mjx.runtime import use_cpu_xla_flags, use_headless_gl

    use_cpu_xla_flags()  # before JAX starts its backends (runtime.CPU_XLA_FLAGS)
    use_headless_gl()  # videos and pictures on a machine without a display (runtime.use_headless_gl)
    t_start = time.perf_counter()  # --stop-after counts from here
    args, extra = build_parser().parse_known_args(argv)
    try:
        task, spec, rc, env_kw = resolve(args, extra)
    except ValueError as e:
        print(f'error: {e}', file=sys.stderr)
        return 2

    import jax

    from hgr_mjx import sharding
    from hgr_mjx.data import generate
    from hgr_mjx.data.dataset import DatasetError
    from hgr_mjx.records import git_revision
    from hgr_mjx.rundir import RUN_FORMAT, RunDir
    from hgr_mjx.runtime import enable_compilation_cache, set_matmul_precision, versions, xla_flags

    sharding.initialize_distributed(args.distributed)
    enable_compilation_cache()
    set_matmul_precision(args.matmul_precision)
    try:
        mesh = sharding.make_mesh(args.seeds, args.devices)
        env = task.make_env(**env_kw)
        ds, ds_path, ds_source = generate.load(task.dataset.name, args.dataset, env.observation_size, env.action_size,
                                            progress=_generation_bar)
    except (ValueError, DatasetError, FileNotFoundError) as e:
        print(f'error: {e}', file=sys.stderr)
        return 2
    run_dir = RunDir(args.out or os.path.join('runs', task.name, f'{args.agent}-s{args.seed}'))
    if run_dir.latest_step() is not None and not args.resume:
        print(f'error: {run_dir.path} already holds checkpoints; pass --resume to continue or choose another --out',
              file=sys.stderr)
        return 2
    run_dir.write('config.json', dict(
        run_format=RUN_FORMAT, task=task.name, agent=args.agent, preset=args.preset, seeds=args.seeds, seed=args.seed,
        dataset=dict(name=task.dataset.name, path=os.path.abspath(ds_path), source=ds_source),
        devices=int(mesh.devices.size), mesh=dict(mesh.shape), agent_config=dataclasses.asdict(spec.config),
        run_config=dataclasses.asdict(rc), env=dict(name=env.name, max_episode_steps=env.max_episode_steps,
                                                    observation_size=env.observation_size, action_size=env.action_size),
        versions=versions(), matmul_precision=args.matmul_precision, xla_flags=xla_flags(),
        git_revision=git_revision(),
        command=' '.join(['python -m hgr_mjx.train'] + (argv if argv is not None else sys.argv[1:]))))
    with jax.set_mesh(mesh):
        try:
            return _train(args, task, spec, rc, env, sharding.replicate(ds, mesh), run_dir, mesh, t_start)
        except FloatingPointError as e:
            print(f'error: {e}; the last checkpoint in {run_dir.path} is the last good state', file=sys.stderr)
            return 1


def _generation_bar(total: int):
    from tqdm import tqdm

    return tqdm(total=total, unit='step', unit_scale=True, desc='generate').update


def _train(args, task, spec, rc, env, ds, run_dir, mesh, t_start: float) -> int:
    """The run proper, inside the device mesh: the progress bars, --stop-after and the printed
    summary (the files are `rundir.Recorder`'s); returns the exit status."""
    from tqdm import tqdm

    from hgr_mjx import pipeline, sharding
    from hgr_mjx.records import git_revision, protocol_label
    from hgr_mjx.rundir import Recorder
    from hgr_mjx.runtime import versions

    keys = sharding.shard_lanes(pipeline.seed_keys(args.seed, args.seeds), mesh)
    start = None
    if args.resume and run_dir.latest_step() is not None:
        like = pipeline.initial_state(keys, spec, ds.obs_dim, ds.action_dim, sharding.vmap_lanes)
        start = run_dir.restore(like)
        print(f'resume: continuing from step {start[0]} (pre-training skipped: the checkpoint holds it)')
    step0 = 0 if start is None else start[0]
    protocol = dict(steps=rc.steps, seeds=args.seeds, report_steps=list(rc.report_steps),
                    eval_episodes=rc.eval_episodes, compute_dtype=spec.config.compute_dtype)
    pretrain_steps = spec.pretrain[1].steps if spec.pretrain else 0
    rec = Recorder(run_dir, rc, protocol, pretrain_steps, step0, start is not None, versions()['device'],
                   git_revision(), t_start, tensorboard=args.tensorboard)
    pre_bar = bar = None

    def stop_now(next_step: int) -> bool:
        if args.stop_after is None:
            return False
        need = 1.5 * rec.last_chunk_s + (rec.eval_s if next_step in rc.eval_steps else 0.0)
        return time.perf_counter() - t_start + need > args.stop_after

    def stop(ev) -> int:
        rec.stop(ev)
        bar.close()
        print(f'stop: checkpoint at step {ev.step}; continue with --resume', flush=True)
        return STOPPED

    try:
        for ev in pipeline.drive(keys, spec, env, ds, rc, start, sharding.vmap_lanes):
            shown = rec.record(ev, time.perf_counter())
            if ev.kind != 'pretrain' and bar is None:
                bar = tqdm(total=rc.steps, initial=step0, desc=args.agent, unit='step', dynamic_ncols=True)
            if ev.kind == 'pretrain':
                pre_bar = pre_bar or tqdm(total=pretrain_steps, desc='pretrain', unit='step', dynamic_ncols=True)
                pre_bar.update(ev.step - pre_bar.n)
                pre_bar.set_postfix(loss=f'{float(ev.metrics["rep/loss"].mean()):.3f}',
                                    acc=f'{float(ev.metrics["rep/accuracy"].mean()):.2f}')
                if ev.step == pretrain_steps:
                    pre_bar.close()
            elif ev.kind == 'train':
                bar.update(rc.chunk_steps)
                bar.set_postfix({k: f'{v:.3f}' for k, v in shown.items() if k.endswith('/loss')})
                if ev.step not in rc.eval_steps and stop_now(ev.step + rc.chunk_steps):
                    return stop(ev)
            elif ev.kind == 'eval':
                bar.write(f'step {ev.step}: success {100 * float(np.mean(shown["overall"])):.1f}%')
                if step0 < ev.step < rc.steps and stop_now(ev.step + rc.chunk_steps):  # after progress in this sitting
                    return stop(ev)
            else:  # 'final'
                bar.close()
                _outputs(run_dir, task, args, env, rec.points, rec.summary, ev, protocol_label(**protocol))
    finally:
        rec.close()  # the TensorBoard writers, also when the run stops on an error
    return 0


def _outputs(run_dir, task, args, env, points, summary, final, label: str) -> None:
    """Plots and the printed summary of a finished run (`final`: drive's last Event)."""
    from hgr_mjx import diagnostics, plots

    last = final.result
    steps = [p['step'] for p in points]
    overall = np.array([p['overall'] for p in points])  # (P, S)
    title = f'{task.name}, {args.agent}, {label}'
    plots.plot_success(run_dir.file('success.png'), steps, overall, title)
    plots.episode_pictures(env, last, run_dir.file, title + ', seed 0')
    if args.video:
        from hgr_mjx.videos import seed_videos

        paths, why = seed_videos(env, last, range(1, env.num_tasks + 1), run_dir.file('videos'))
        print(f'videos: {", ".join(paths)}' if paths else f'videos: skipped: {why}')
    if final.scores:
        corr = {k.rsplit('_', 1)[-1]: float(np.asarray(v)[0]) for k, v in final.metrics.items()}
        plots.plot_representation(run_dir.file('representation.png'), env.maze_type, final.scores,
                                  diagnostics.picture_goals(env.maze_type), corr, title + ', seed 0')
    task_success = np.array(points[-1]['task_success'])  # (S, T)
    print(f'\n{"task":>6}  ' + '  '.join(f'task{t + 1:d}' for t in range(task_success.shape[1])) + '  overall')
    print(f'{"final":>6}  ' + '  '.join(f'{100 * v:5.1f}' for v in task_success.mean(0))
          + f'  {100 * task_success.mean():6.1f}')
    print(f'reported ({label}): {100 * summary["reported_mean"]:.1f} +- {100 * summary["reported_std"]:.1f} %')
    for k, v in (final.metrics or {}).items():
        print(f'{k} (Spearman with -maze distance): {float(np.mean(v)):.3f}')
    if 'final' in summary:
        f = summary['final']
        print(f'final policy, {f["episodes"]} episodes per task: {100 * f["mean"]:.1f} +- {100 * f["std"]:.1f} %')
    print(f'run directory: {run_dir.path}')


if __name__ == '__main__':
    sys.exit(main())

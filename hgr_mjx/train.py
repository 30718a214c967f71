"""Train and evaluate an agent on an OGBench task: `python -m hgr_mjx.train --task pointmaze-medium-navigate`.

The run is the pipeline of `hgr_mjx/pipeline.py`, driven in compiled chunks (seeds side by side
under `vmap`) so it can show progress and write checkpoints. It writes to the run directory:
config.json, metrics.jsonl, eval.json, checkpoints/, success.png and trajectories.png.
Agent hyperparameters can be overridden as --agent.KEY=VALUE, pre-training ones as
--pretrain.KEY=VALUE (hiql-contrastive only).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

import numpy as np
import yaml

from hgr_mjx import config as task_config
from hgr_mjx.agents import registry

STOPPED = 3  # exit status of a run stopped by --stop-after (its checkpoint continues it)

# Presets: (agent overrides, pretrain overrides, run schedule, eval episode limit override).
PRESETS = {
    # OGBench's sizes and protocol: 512x3 networks, batch 1024, 1M steps, 20k pre-training steps,
    # evaluation every 100k steps with 50 episodes per task. Meant for a GPU.
    'ogbench': ({}, {}, dict(steps=1_000_000, eval_interval=100_000, eval_episodes=50, chunk_steps=10_000), None),
    # Small enough for a 2-core CPU in under 10 minutes, data generation included.
    'cpu': (dict(actor_hidden_dims=(64, 64), value_hidden_dims=(64, 64), batch_size=128),
            dict(hidden_dims=(64, 64), batch_size=128, steps=2_000),
            dict(steps=75_000, eval_interval=25_000, eval_episodes=10, chunk_steps=5_000), None),
    # Seconds-long plumbing check (tests): tiny networks, short episodes (not OGBench's protocol).
    'smoke': (dict(actor_hidden_dims=(16, 16), value_hidden_dims=(16, 16), batch_size=32),
              dict(hidden_dims=(16, 16), batch_size=32, steps=20),
              dict(steps=40, eval_interval=20, eval_episodes=2, chunk_steps=10, report_steps=(40,)), 50),
}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='python -m hgr_mjx.train', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--task', default='pointmaze-medium-navigate',
                   help='task = OGBench dataset name without -v0 (configs/<task>.yaml), default %(default)s')
    p.add_argument('--agent', default='hiql-contrastive', choices=registry.AGENT_NAMES,
                   help='agent to train (default %(default)s)')
    p.add_argument('--preset', default='ogbench', choices=sorted(PRESETS),
                   help="'ogbench' = OGBench's sizes and protocol (GPU); 'cpu' = a small run that fits a "
                        "2-core CPU in minutes; 'smoke' = a seconds-long plumbing check (default %(default)s)")
    p.add_argument('--seeds', type=int, default=1, help='seeds trained side by side in one graph (vmap)')
    p.add_argument('--seed', type=int, default=0, help='base PRNG seed; the seeds are split from it')
    p.add_argument('--steps', type=int, default=None, help='training steps after pre-training (preset default)')
    p.add_argument('--eval-interval', type=int, default=None, help='steps between evaluation points (preset default)')
    p.add_argument('--eval-episodes', type=int, default=None, help='evaluation episodes per task (preset default)')
    p.add_argument('--chunk-steps', type=int, default=None,
                   help='updates per compiled call; sets how often progress and metrics update (preset default)')
    p.add_argument('--dataset', default=None,
                   help='path to an OGBench .npz (or a directory holding <dataset>.npz); default: OGBench\'s '
                        'data directory, else the hgr_mjx cache, else generate it into the cache')
    p.add_argument('--out', default=None, help='run directory (default runs/<task>/<agent>-s<seed>)')
    p.add_argument('--resume', action='store_true',
                   help='continue from the latest checkpoint in --out (pre-training is not redone); starts '
                        'afresh when --out holds none')
    p.add_argument('--stop-after', type=float, default=None, metavar='SECONDS',
                   help='stop cleanly once this much wall time is spent: checkpoint at the end of the chunk '
                        'in progress and exit with status 3, so that --resume continues (a run longer than '
                        'one sitting, e.g. a time-limited job)')
    p.add_argument('--final-eval-episodes', type=int, default=0,
                   help='if > 0, evaluate the final policy again with this many episodes per task (a multiple '
                        'of the eval episodes; the last point\'s are among them) for tighter error bars; '
                        'written to eval.json as "final" (default 0: none)')
    p.add_argument('--devices', type=int, default=None,
                   help='devices to spread the seeds and evaluation episodes over (default: all); a mesh of '
                        'gcd(seeds, devices) seed groups x the rest splitting episodes (hgr_mjx/sharding.py)')
    p.add_argument('--distributed', action='store_true',
                   help='call jax.distributed.initialize() first, for one run over several hosts')
    return p


def parse_overrides(extra: list[str]) -> tuple[dict, dict]:
    """--agent.KEY=VALUE and --pretrain.KEY=VALUE (values parsed as YAML); anything else is an error."""
    agent, pretrain = {}, {}
    for tok in extra:
        for prefix, target in (('--agent.', agent), ('--pretrain.', pretrain)):
            if tok.startswith(prefix) and '=' in tok:
                k, v = tok[len(prefix):].split('=', 1)
                target[k] = yaml.safe_load(v)
                break
        else:
            raise ValueError(f'unrecognised argument {tok!r}; use --agent.KEY=VALUE or --pretrain.KEY=VALUE '
                             f'for hyperparameters (see --help)')
    return agent, pretrain


def resolve(args, extra: list[str]):
    """Everything static about the run: task config, agent spec, run config, env kwargs."""
    from hgr_mjx.pipeline import RunConfig

    agent_over, pre_over = parse_overrides(extra)
    p_agent, p_pre, p_run, ep_limit = PRESETS[args.preset]
    agent_over = {**(p_agent if args.agent != 'gcbc' else
                     {k: v for k, v in p_agent.items() if k != 'value_hidden_dims'}), **agent_over}
    pre_over = {**p_pre, **pre_over} if args.agent == 'hiql-contrastive' else pre_over
    doc = task_config.load_task_config(args.task)
    spec = task_config.resolve_agent(args.task, args.agent, agent_over, pre_over or None)
    run_kw = dict(p_run)
    for flag, key in (('steps', 'steps'), ('eval_interval', 'eval_interval'), ('eval_episodes', 'eval_episodes'),
                      ('chunk_steps', 'chunk_steps')):
        if getattr(args, flag) is not None:
            run_kw[key] = getattr(args, flag)
    ev = doc.get('eval') or {}
    if args.preset == 'ogbench':
        run_kw.setdefault('report_steps', tuple(ev.get('report_steps', (800_000, 900_000, 1_000_000))))
    run_kw.setdefault('report_steps', (run_kw['steps'],))
    run_kw['report_steps'] = tuple(s for s in run_kw['report_steps'] if s <= run_kw['steps']) or (run_kw['steps'],)
    rc = RunConfig(**run_kw, final_eval_episodes=args.final_eval_episodes)
    if spec.pretrain is not None and spec.pretrain.steps % min(rc.chunk_steps, spec.pretrain.steps):
        raise ValueError(f'pre-training steps {spec.pretrain.steps} must be a multiple of chunk steps {rc.chunk_steps}')
    env_kw = {} if ep_limit is None else dict(max_episode_steps=ep_limit)
    return doc, spec, rc, env_kw


def load_dataset(name: str, user_path: str | None, obs_dim: int, act_dim: int):
    """Real file if present, else the cache, else generate into the cache; says which."""
    from hgr_mjx.data import locate
    from hgr_mjx.data.dataset import from_npz

    path, source = locate.find_dataset(name, user_path)
    if path is None:
        from tqdm import tqdm

        from hgr_mjx import tasks
        from hgr_mjx.data.generate import generate_dataset

        path = locate.cache_path(name)
        recipe = tasks.dataset_recipe(name)
        total = (recipe.num_episodes + recipe.num_val_episodes) * recipe.episode_length
        print(f'dataset: no OGBench file for {name}; generating it with the batched MJX collector into {path}')
        with tqdm(total=total, unit='step', unit_scale=True, desc='generate') as bar:
            generate_dataset(name, path, progress=bar.update)
        source = 'generated'
    print(f'dataset: {path} ({source})')
    return from_npz(path, obs_dim=obs_dim, action_dim=act_dim), path, source


def main(argv: list[str] | None = None) -> int:
    t_start = time.perf_counter()  # --stop-after counts from here
    args, extra = build_parser().parse_known_args(argv)
    try:
        doc, spec, rc, env_kw = resolve(args, extra)
    except ValueError as e:
        print(f'error: {e}', file=sys.stderr)
        return 2

    import jax

    from hgr_mjx import checkpoint, sharding, tasks
    from hgr_mjx.data.dataset import DatasetError
    from hgr_mjx.files import write_json
    from hgr_mjx.runtime import enable_compilation_cache, versions, xla_flags

    sharding.initialize_distributed(args.distributed)
    enable_compilation_cache()
    try:
        mesh = sharding.make_mesh(args.seeds, args.devices)
    except ValueError as e:
        print(f'error: {e}', file=sys.stderr)
        return 2
    name = task_config.task_name(args.task)
    recipe = tasks.dataset_recipe(doc['dataset'])
    env = tasks.make_env(recipe.env_name, **env_kw)
    try:
        ds, ds_path, ds_source = load_dataset(recipe.name, args.dataset, env.observation_size, env.action_size)
    except (DatasetError, FileNotFoundError) as e:
        print(f'error: {e}', file=sys.stderr)
        return 2
    out = args.out or os.path.join('runs', name, f'{args.agent}-s{args.seed}')
    os.makedirs(out, exist_ok=True)
    mgr = checkpoint.manager(out)
    if mgr.latest_step() is not None and not args.resume:
        print(f'error: {out} already holds checkpoints; pass --resume to continue or choose another --out',
              file=sys.stderr)
        return 2

    resolved = dict(task=name, agent=args.agent, preset=args.preset, seeds=args.seeds, seed=args.seed,
                    dataset=dict(name=recipe.name, path=os.path.abspath(ds_path), source=ds_source),
                    devices=int(mesh.devices.size), mesh=dict(mesh.shape), agent_config=dataclasses.asdict(spec.config),
                    pretrain_config=dataclasses.asdict(spec.pretrain) if spec.pretrain else None,
                    run_config=dataclasses.asdict(rc), env=dict(name=env.name, max_episode_steps=env.max_episode_steps),
                    versions=versions(), matmul_precision=str(jax.config.jax_default_matmul_precision),
                    xla_flags=xla_flags(),
                    command=' '.join(['python -m hgr_mjx.train'] + (argv if argv is not None else sys.argv[1:])))
    write_json(os.path.join(out, 'config.json'), resolved)
    with jax.set_mesh(mesh):
        return _train(args, spec, rc, env, recipe, name, sharding.replicate(ds, mesh), out, mgr, mesh, t_start)


def _train(args, spec, rc, env, recipe, name, ds, out, mgr, mesh, t_start: float) -> int:
    """The run proper, traced inside the device mesh: seeds split over its seed axis. `t_start`:
    the process's start (perf_counter), from which --stop-after counts."""
    import jax
    import jax.numpy as jnp
    from tqdm import tqdm

    from hgr_mjx import checkpoint, pipeline, sharding
    from hgr_mjx.agents import contrastive
    from hgr_mjx.files import write_json
    from hgr_mjx.logging import MetricsWriter, plot_success, plot_trajectories

    keys = sharding.shard_lanes(jax.random.split(jax.random.PRNGKey(args.seed), args.seeds), mesh)
    k_evals = sharding.vmap_lanes(pipeline.eval_key)(keys)
    obs_dim, act_dim = env.observation_size, env.action_size
    # One compiled evaluation serves every point; it records trajectories (kept for the last plot).
    eval_fn = jax.jit(sharding.vmap_lanes(lambda p, k, i: pipeline.evaluate_policy(env, spec, p, k, i, rc.eval_episodes,
                                                                        record=True), in_axes=(0, 0, None)))
    last_eval = {}

    # ---- pre-training (hiql-contrastive) and initialisation ----------------------------------
    # A resumed run takes its encoders from the checkpoint: the untrained ones only shape the state.
    resuming = args.resume and mgr.latest_step() is not None
    pstate = None
    if spec.pretrain is not None:
        pstate = jax.jit(sharding.vmap_lanes(lambda k: pipeline.pretrain_init(k, spec, obs_dim)))(keys)
    if spec.pretrain is not None and resuming:
        print('resume: pre-training skipped (the checkpoint holds the trained encoders)')
    elif spec.pretrain is not None:
        per = min(rc.chunk_steps, spec.pretrain.steps)
        pre_chunk = jax.jit(sharding.vmap_lanes(lambda s, d: registry.train_steps(contrastive, spec.pretrain, s, d, per),
                                     in_axes=(0, None)), donate_argnums=0)
        with tqdm(total=spec.pretrain.steps, desc='pretrain', unit='step') as bar:
            for _ in range(spec.pretrain.steps // per):
                pstate, pm = pre_chunk(pstate, ds)
                bar.update(per)
                bar.set_postfix(loss=f'{float(pm["rep/loss"].mean()):.3f}', acc=f'{float(pm["rep/accuracy"].mean()):.2f}')
        print('pretrain: ' + ', '.join(f'{k} {float(v.mean()):.3f}' for k, v in pm.items()))
        write_json(os.path.join(out, 'pretrain.json'), {k: np.asarray(v).tolist() for k, v in pm.items()})
    state = jax.jit(sharding.vmap_lanes(lambda k, p: pipeline.agent_init(k, spec, obs_dim, act_dim, p)))(keys, pstate)

    start, evals = 0, []
    if args.resume:
        step, state = checkpoint.restore(mgr, state)
        if step is not None:
            start = step
            if os.path.exists(os.path.join(out, 'eval.json')):
                with open(os.path.join(out, 'eval.json')) as f:
                    evals = [e for e in json.load(f)['points'] if e['step'] <= start]
            print(f'resume: continuing from step {start}')
    writer = MetricsWriter(os.path.join(out, 'metrics.jsonl'), resume_step=start if args.resume else None)
    segments = Segments(os.path.join(out, 'segments.json'), start, resume=args.resume)
    # The (config, dataset) the updates read; with frozen encoders, each seed's precomputed codes.
    train_cfg = pipeline.training_config(spec)
    per_seed = train_cfg is not spec.config
    train_ds = (jax.jit(sharding.vmap_lanes(lambda p: pipeline.training_inputs(spec, p, ds)[1]))(state.params)
                if per_seed else ds)
    train_chunk = jax.jit(sharding.vmap_lanes(lambda s, d: registry.train_steps(spec.module, train_cfg, s, d, rc.chunk_steps),
                                   in_axes=(0, 0 if per_seed else None)), donate_argnums=0)

    def record_eval(step: int, params):
        res = eval_fn(params, k_evals, rc.eval_steps.index(step))
        last_eval['result'] = res
        if not np.all(np.isfinite(np.asarray(res.trajectories[..., -1, :]))):
            raise FloatingPointError(f'evaluation at step {step}: the policy drove the env to non-finite states '
                                     f'(NaN actions); the last checkpoint is intact')
        task = np.asarray(res.success.mean(-1))  # (seeds, T)
        evals.append(dict(step=step, task_success=task.tolist(), overall=task.mean(-1).tolist(),
                          mean_length=float(np.asarray(res.length).mean()),
                          mean_length_per_seed=np.asarray(res.length).mean(axis=(-1, -2)).tolist()))
        write_json(os.path.join(out, 'eval.json'), dict(points=evals, eval_episodes=rc.eval_episodes))
        return task.mean()

    if start == 0 and not any(e['step'] == 0 for e in evals):
        record_eval(0, state.params)
    bar = tqdm(total=rc.steps, initial=start, desc=f'{args.agent}', unit='step', dynamic_ncols=True)
    step, timed_steps, timed_secs, eval_secs = start, 0, 0.0, 0.0
    while step < rc.steps:
        if args.stop_after is not None and step > start:
            next_eval = (step + rc.chunk_steps) in rc.eval_steps
            need = 1.5 * (timed_secs / max(timed_steps, 1) * rc.chunk_steps or dt) + (eval_secs if next_eval else 0)
            if time.perf_counter() - t_start + need > args.stop_after:
                if step not in rc.eval_steps:  # an evaluation point saved already
                    checkpoint.save(mgr, step, state)
                segments.update(step, time.perf_counter() - t_start, timed_steps, timed_secs)
                bar.close()
                print(f'stop: {time.perf_counter() - t_start:.0f} s spent of --stop-after {args.stop_after:.0f}; '
                      f'checkpoint at step {step}; continue with --resume', flush=True)
                return STOPPED
        t0 = time.perf_counter()
        state, m = train_chunk(state, train_ds)
        jax.block_until_ready(state.step)
        dt = time.perf_counter() - t0
        first = step == start
        step += rc.chunk_steps
        if not first:
            timed_steps, timed_secs = timed_steps + rc.chunk_steps, timed_secs + dt
        rate = timed_steps / timed_secs if timed_secs else rc.chunk_steps / dt
        if step == start + 2 * rc.chunk_steps or (first and step == rc.steps):
            print(f'\nETA: {rate:,.0f} steps/s after compilation -> about {(rc.steps - step) / rate / 60:.1f} min '
                  f'of training left (evaluations extra)', flush=True)
        means = {k: float(jnp.mean(v)) for k, v in m.items()}
        bad = sorted(k for k, v in means.items() if not np.isfinite(v))
        if bad:
            raise FloatingPointError(f'non-finite training metrics {bad} at step {step}; the last checkpoint is intact')
        writer.write(dict(step=step, steps_per_s=rate, **means))
        bar.update(rc.chunk_steps)
        keys_shown = [k for k in ('value/loss', 'actor/loss', 'actor/low/loss') if k in m]
        bar.set_postfix({k.split('/')[-2] if k.count('/') == 2 else k.split('/')[0]: f'{float(jnp.mean(m[k])):.3f}'
                         for k in keys_shown})
        if step in rc.eval_steps:
            t_eval = time.perf_counter()
            overall = record_eval(step, state.params)
            eval_secs = time.perf_counter() - t_eval
            bar.write(f'step {step}: success {100 * overall:.1f}%')
            checkpoint.save(mgr, step, state)
            segments.update(step, time.perf_counter() - t_start, timed_steps, timed_secs)
    bar.close()

    # ---- final outputs -----------------------------------------------------------------------
    final = last_eval.get('result')
    if final is None:  # resumed after the last point was evaluated: evaluate it again (same key, same result)
        final = eval_fn(state.params, k_evals, len(rc.eval_steps) - 1)
    steps_done = [e['step'] for e in evals]
    overall = np.array([e['overall'] for e in evals])  # (points, seeds)
    report_idx = [steps_done.index(s) for s in rc.report_steps if s in steps_done]
    reported = overall[report_idx].mean(0) if report_idx else overall[-1]
    summary = dict(points=evals, eval_episodes=rc.eval_episodes, report_steps=list(rc.report_steps),
                   reported_per_seed=reported.tolist(), reported_mean=float(reported.mean()),
                   reported_std=float(reported.std()))
    if rc.final_eval_episodes:
        summary['final'] = _final_eval(env, spec, rc, state.params, k_evals, final.success)
    write_json(os.path.join(out, 'eval.json'), summary)
    segments.update(step, time.perf_counter() - t_start, timed_steps, timed_secs, done=True)
    title = f'{name}, {args.agent}, {args.seeds} seed(s), preset {args.preset}'
    plot_success(os.path.join(out, 'success.png'), steps_done, overall, title)
    goals = np.asarray(jax.jit(sharding.vmap_lanes(lambda k: _eval_goals(env, k, len(rc.eval_steps) - 1,
                                                                         rc.eval_episodes)))(k_evals))
    plot_trajectories(os.path.join(out, 'trajectories.png'), recipe.maze_type, np.asarray(final.trajectories[0]),
                      goals[0], np.asarray(final.success[0]), np.asarray(final.length[0]), title + ', seed 0')
    last = np.array(evals[-1]['task_success'])  # (seeds, T)
    print(f'\n{"task":>6}  ' + '  '.join(f'task{t + 1:d}' for t in range(last.shape[1])) + '  overall')
    print(f'{"final":>6}  ' + '  '.join(f'{100 * v:5.1f}' for v in last.mean(0)) + f'  {100 * last.mean():6.1f}')
    print(f'reported (mean over steps {list(rc.report_steps)}, {args.seeds} seed(s)): '
          f'{100 * reported.mean():.1f} +- {100 * reported.std():.1f} %')
    if rc.final_eval_episodes:
        f = summary['final']
        print(f'final policy, {rc.final_eval_episodes} episodes per task: {100 * f["mean"]:.1f} +- {100 * f["std"]:.1f} %')
    print(f'run directory: {out}')
    return 0


def _final_eval(env, spec, rc, params, k_evals, last_success) -> dict:
    """The final policy's `rc.final_eval_episodes` per task, as `pipeline.run` draws them: the last
    point's episodes and those of the evaluation keys past it, all in one batched rollout."""
    import jax
    import jax.numpy as jnp

    from hgr_mjx import pipeline, sharding

    n = len(rc.eval_steps)
    success = np.asarray(last_success)[:, None]  # (S, points, T, E)
    if rc.final_extra_points:
        extra = jnp.arange(n, n + rc.final_extra_points)
        more = jax.jit(sharding.vmap_lanes(lambda p, k: jax.vmap(
            lambda i: pipeline.evaluate_policy(env, spec, p, k, i, rc.eval_episodes).success)(extra)))(params, k_evals)
        success = np.concatenate([success, np.asarray(more)], 1)
    task = success.transpose(0, 2, 1, 3).reshape(success.shape[0], success.shape[2], -1).mean(-1)  # (S, T)
    return dict(episodes=rc.final_eval_episodes, task_success=task.tolist(), per_seed=task.mean(-1).tolist(),
                mean=float(task.mean(-1).mean()), std=float(task.mean(-1).std()))


class Segments:
    """segments.json: one entry per sitting of a run (a first start or a --resume), with its steps,
    wall time, training rate, device and revision, rewritten atomically at every checkpoint. A
    sitting that was killed counts up to its last checkpoint, as a resume goes on from there."""

    def __init__(self, path: str, start: int, resume: bool):
        from hgr_mjx.runtime import versions

        self.path, self.done = path, []
        if resume and os.path.exists(path):
            with open(path) as f:
                self.done = [s for s in json.load(f) if s['end_step'] <= start]
        self.current = dict(start_step=start, end_step=start, wall_s=0.0, train_s=0.0, steps_per_s=None,
                            device=versions()['device'], git_revision=os.environ.get('HGR_MJX_GIT_REV'),
                            time_utc=time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime()), finished=False)

    def update(self, step: int, wall_s: float, timed_steps: int, timed_secs: float, done: bool = False) -> None:
        from hgr_mjx.files import write_json

        rate = timed_steps / timed_secs if timed_secs else None
        self.current.update(end_step=step, wall_s=round(wall_s, 1), train_s=round(timed_secs, 2),
                            steps_per_s=None if rate is None else round(rate, 1), finished=done)
        write_json(self.path, self.done + [self.current])


def _eval_goals(env, k_eval, point, episodes):
    """The goal points of an evaluation point's episodes (the same resets `evaluate` makes)."""
    import jax
    import jax.numpy as jnp

    key = jax.random.fold_in(k_eval, point)
    k_reset, _ = jax.random.split(key)
    n = env.num_tasks * episodes
    ids = jnp.repeat(jnp.arange(1, env.num_tasks + 1), episodes)
    st = jax.vmap(env.reset)(jax.random.split(k_reset, n), ids)
    return st.target.reshape(env.num_tasks, episodes, -1)


if __name__ == '__main__':
    sys.exit(main())

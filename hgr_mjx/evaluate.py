"""Evaluate a saved run again: `python -m hgr_mjx.evaluate RUN_DIR [--episodes 200] [--tasks 1 3 5]`.

Loads the run's config.json and its latest (or --step) orbax checkpoint, then runs OGBench's
batched evaluation for every seed of the run (hgr_mjx/pipeline.py, `evaluate_checkpoint`), prints
the per-task table and writes eval_<step>.json beside eval.json. With the run's own episode count
and all tasks it gives exactly the numbers the run recorded at that step: the keys are the run's,
and episode e of task t has its own key, so a subset of the tasks repeats those tasks' episodes
and more episodes add new ones after the run's. --video writes one video per task of seed 0's
first episode (hgr_mjx/videos.py). A checkpoint off the evaluation grid (one --stop-after wrote)
is evaluated under a key the run never used.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from hgr_mjx.argtypes import positive_int


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='python -m hgr_mjx.evaluate', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('run_dir', metavar='RUN_DIR', help='a run directory written by python -m hgr_mjx.train')
    p.add_argument('--step', type=positive_int, default=None,
                   help="the checkpoint to evaluate (default: the latest; a run keeps its last two)")
    p.add_argument('--episodes', type=positive_int, default=None,
                   help="episodes per task (default: the run's own, e.g. 50, which repeats its recorded numbers)")
    p.add_argument('--tasks', type=positive_int, nargs='+', default=None, metavar='K',
                   help='the task ids to evaluate, e.g. --tasks 1 3 5 (default: all of the env\'s tasks)')
    p.add_argument('--devices', type=positive_int, default=None,
                   help='devices to spread the seeds and episodes over, as training does (default: all)')
    p.add_argument('--video', action='store_true',
                   help='also write videos/task_<k>.mp4 (or .gif) of seed 0\'s first episode of each task; needs '
                        'OpenGL (without a display, MUJOCO_GL=egl is chosen), skipped with the reason where none starts')
    return p


def _env(task, cfg: dict):
    """The run's env, with its episode limit when the run changed it (the smoke preset's)."""
    from hgr_mjx.rundir import RunDirError

    env = task.make_env()
    limit = cfg['env']['max_episode_steps']
    if env.max_episode_steps != limit:
        env = task.make_env(max_episode_steps=limit)
    if (env.observation_size, env.action_size) != (cfg['env']['observation_size'], cfg['env']['action_size']):
        raise RunDirError(f"{task.name}'s env has observation and action sizes {env.observation_size}, "
                          f"{env.action_size}; the run recorded {cfg['env']['observation_size']}, "
                          f"{cfg['env']['action_size']}: it was trained by another version of hgr_mjx")
    return env


def table(task_ids, success: np.ndarray) -> str:
    """The printed table: per task and overall, the mean over seeds (%), then each seed's overall."""
    head = '  '.join(f'task{t:d}' for t in task_ids)
    task = success.mean(-1)  # (S, T)
    rows = [f'{"":>8}  {head}  overall',
            f'{"mean":>8}  ' + '  '.join(f'{100 * v:5.1f}' for v in task.mean(0)) + f'  {100 * task.mean():6.1f}']
    rows += [f'{"seed " + str(i):>8}  ' + '  '.join(f'{100 * v:5.1f}' for v in task[i]) + f'  {100 * task[i].mean():6.1f}'
             for i in range(task.shape[0])]
    return '\n'.join(rows)


def main(argv: list[str] | None = None) -> int:
    from hgr_mjx.runtime import use_cpu_xla_flags, use_headless_gl

    use_cpu_xla_flags()
    use_headless_gl()  # videos and pictures on a machine without a display (runtime.use_headless_gl)
    args = build_parser().parse_args(argv)

    import jax

    from hgr_mjx import pipeline, sharding, tasks
    from hgr_mjx.evaluation import check_task_ids
    from hgr_mjx.files import write_json
    from hgr_mjx.records import git_revision
    from hgr_mjx.rundir import RunDir, RunDirError, load_run, run_config
    from hgr_mjx.runtime import enable_compilation_cache, versions

    enable_compilation_cache()
    t0 = time.perf_counter()
    try:
        spec, cfg, step, state = load_run(args.run_dir, args.step)
        task = tasks.get(cfg['task'])
        env = _env(task, cfg)
        rc = run_config(cfg)
        task_ids = check_task_ids(tuple(args.tasks) if args.tasks else None, env.num_tasks)
        mesh = sharding.make_mesh(cfg['seeds'], args.devices)
    except (RunDirError, ValueError, KeyError) as e:
        msg = f'config.json lacks {e}: written by another version of hgr_mjx' if isinstance(e, KeyError) else e
        print(f'error: {msg}', file=sys.stderr)
        return 2
    episodes = args.episodes or rc.eval_episodes
    point = pipeline.checkpoint_point(rc, step)
    print(f'{cfg["task"]}, {cfg["agent"]}: step {step} of {args.run_dir}, {cfg["seeds"]} seed(s), {episodes} '
          f'episodes per task, tasks {list(task_ids)}')
    with jax.set_mesh(mesh):
        keys = sharding.shard_lanes(pipeline.seed_keys(cfg['seed'], cfg['seeds']), mesh)
        params = sharding.shard_lanes(state.params, mesh)
        res = pipeline.evaluate_checkpoint(keys, spec, env, params, point, episodes, task_ids, sharding.vmap_lanes,
                                           record='frames' if args.video else False)
        success, length = np.asarray(res.success), np.asarray(res.length)
    print(table(task_ids, success))
    task_success = success.mean(-1)  # (S, T)
    per_seed = task_success.mean(-1)
    out = dict(step=step, point=point, on_grid=step in rc.eval_steps, episodes=episodes, task_ids=list(task_ids),
               seeds=cfg['seeds'], seed=cfg['seed'], task_success=task_success.tolist(), per_seed=per_seed.tolist(),
               mean=float(per_seed.mean()), std=float(per_seed.std()), mean_length=float(length.mean()),
               protocol=f'checkpoint at {step} steps, {cfg["seeds"]} seed(s), {episodes} ep./task, '
                        f'tasks {"/".join(map(str, task_ids))}, {spec.config.compute_dtype}',
               run_git_revision=cfg.get('git_revision'), git_revision=git_revision(), device=versions()['device'],
               wall_s=round(time.perf_counter() - t0, 1), versions=versions(),
               command=' '.join(['python -m hgr_mjx.evaluate'] + (argv if argv is not None else sys.argv[1:])),
               time_utc=time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime()))
    recorded = [p for p in RunDir(args.run_dir).read('eval.json', {}).get('points', []) if p['step'] == step]
    if recorded and episodes == rc.eval_episodes:
        rec = np.asarray(recorded[0]['task_success'])[:, [t - 1 for t in task_ids]]
        out['recorded_task_success'] = rec.tolist()
        same = bool(np.allclose(rec, task_success))
        print(f'the run recorded {100 * rec.mean():.1f} % at this step with the same episodes: '
              f'{"the same" if same else "DIFFERENT"}')
    if args.video:
        from hgr_mjx.videos import seed_videos

        paths, why = seed_videos(env, res, task_ids, os.path.join(args.run_dir, 'videos'))
        out['videos'] = [os.path.relpath(p, args.run_dir) for p in paths]
        print(f'videos: {", ".join(paths)}' if paths else f'videos: skipped: {why}')
    path = os.path.join(args.run_dir, f'eval_{step}.json')
    write_json(path, out)
    print(f'overall: {100 * out["mean"]:.1f} +- {100 * out["std"]:.1f} % over seeds; {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""A paper-row result from a finished `hgr_mjx.train` run directory (a run of several sittings).

A 4-seed 1M-step run may outlast a time-limited job, so it can run as `python -m hgr_mjx.train ...
--seeds 4 --final-eval-episodes 1000 --stop-after S --resume`, in as many sittings as it needs. Once it
has finished, this writes its record in paper_runs' format, paper_<dataset>_<agent>[_<variant>]_<device>.json,
so that the report treats it like any other paper row. The training and evaluation are the same
functions and keys as paper_runs' single graph (tests/test_train.py checks the two agree); the wall
time is the sum of the sittings' (segments.json, which also names each sitting's device and revision).

  python -m experiments.from_run runs/pointmaze-medium-navigate/hiql-s0 [--variant NAME]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from hgr_mjx.records import command_line, protocol_label, write_result
from hgr_mjx.study import check_variant_name


def _read(run_dir: str, name: str):
    path = os.path.join(run_dir, name)
    if not os.path.exists(path):
        raise FileNotFoundError(f'{path} is missing: {run_dir} is not a hgr_mjx.train run directory, or the run '
                                f'has not started')
    with open(path) as f:
        return json.load(f)


def record(run_dir: str, variant: str | None = None) -> dict:
    """The paper_runs-format record of the finished run in `run_dir`; ValueError if it has not finished."""
    cfg, ev, segments = (_read(run_dir, n) for n in ('config.json', 'eval.json', 'segments.json'))
    rc = cfg['run_config']
    if not (segments and segments[-1]['finished']) or 'final' not in ev and rc['final_eval_episodes']:
        done = segments[-1]['end_step'] if segments else 0
        raise ValueError(f'{run_dir}: the run has not finished (step {done:,} of {rc["steps"]:,}); '
                         f'continue it with --resume')
    points = ev['points']
    steps = [p['step'] for p in points]
    if steps != list(range(0, rc['steps'] + 1, rc['eval_interval'])):
        raise ValueError(f'{run_dir}: evaluation points {steps} are not the run config\'s schedule')
    task = np.asarray([p['task_success'] for p in points]).transpose(1, 0, 2)  # (S, P, T)
    pretrain = _read(run_dir, 'pretrain.json') if os.path.exists(os.path.join(run_dir, 'pretrain.json')) else {}
    with open(os.path.join(run_dir, 'metrics.jsonl')) as f:
        last = json.loads(f.read().splitlines()[-1])
    devices = list(dict.fromkeys(s['device'] for s in segments))
    wall = sum(s['wall_s'] for s in segments)
    total_steps = rc['steps'] + cfg['agent_config'].get('pretrain_steps', 0)
    out = dict(
        benchmark=f'paper_{cfg["task"]}_{cfg["agent"]}' + (f'_{variant}' if variant else ''),
        command=cfg['command'], converted_by=command_line(),
        git_revision=' + '.join(dict.fromkeys(str(s['git_revision']) for s in segments)),
        time_utc=time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime()),
        versions=dict(cfg['versions'], device=' + '.join(devices)), rows=[],
        dataset=cfg['task'], dataset_file=dict(name=cfg['dataset']['name'], source=cfg['dataset']['source']),
        agent=cfg['agent'], variant=variant, seeds=cfg['seeds'], base_seed=cfg['seed'],
        protocol=protocol_label(rc['steps'], cfg['seeds'], rc['report_steps'], rc['eval_episodes'],
                                cfg['agent_config']['compute_dtype']),
        agent_config=cfg['agent_config'], run_config=rc, env=cfg['env'],
        matmul_precision=cfg['matmul_precision'], xla_flags=cfg.get('xla_flags', ''), devices=cfg['devices'], mesh=cfg['mesh'], compile_s=None,
        wall_s=round(wall, 1), seed_steps_per_s=round(cfg['seeds'] * total_steps / wall, 1),
        sittings=segments, eval_steps=steps, task_success=task.tolist(), overall_success=task.mean(-1).tolist(),
        reported_per_seed=ev['reported_per_seed'], reported_mean=ev['reported_mean'], reported_std=ev['reported_std'],
        mean_episode_length=np.asarray([p['mean_length_per_seed'] for p in points]).T.tolist(),
        train_metrics_last_seed_mean={k: v for k, v in last.items() if k not in ('step', 'steps_per_s')},
        pretrain_metrics=pretrain, diagnostic=ev.get('diagnostic', {}))
    if 'final' in ev:
        f = ev['final']
        out.update(final_eval_episodes=f['episodes'], final_task_success=f['task_success'], final_per_seed=f['per_seed'],
                   final_mean=f['mean'], final_std=f['std'])
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('run_dir', help='a finished hgr_mjx.train run directory')
    p.add_argument('--variant', default=None, metavar='NAME',
                   help='the row name of a run with overrides, as paper_runs --variant')
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()
    check_variant_name(p, args.variant)
    try:
        rec = record(args.run_dir, args.variant)
    except (ValueError, FileNotFoundError) as e:
        p.exit(2, f'error: {e}\n')
    path = write_result(rec['benchmark'], [], extra=rec, out_dir=args.out)  # the run's device, revision, command
    final = f', final {100 * rec["final_mean"]:.1f} ± {100 * rec["final_std"]:.1f}' if 'final_mean' in rec else ''
    print(f'{rec["dataset"]} {rec["agent"]}: {100 * rec["reported_mean"]:.1f} ± {100 * rec["reported_std"]:.1f} '
          f'({rec["protocol"]}){final}; {len(rec["sittings"])} sitting(s), {rec["wall_s"]:.0f} s -> {path}')


if __name__ == '__main__':
    main()

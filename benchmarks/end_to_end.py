"""Wall time of whole `python -m hgr_mjx.train` runs: data generation, pre-training, training, evaluation.

Each configuration runs as its own process from an empty compilation cache, so compile time is
included as a new user would see it (the dataset is generated first if no file is found: make
sure it exists when comparing configurations).
With several `--seeds` values it also gives the seed-scaling ratio (N seeds in one graph against
one seed), from runs made side by side in this one call.

  python -m benchmarks.end_to_end --seeds 1 8            # OGBench's sizes and protocol (GPU)
  python -m benchmarks.end_to_end --preset cpu --seeds 1  # the README's CPU command
  python -m benchmarks.end_to_end --preset cpu --variants drop-in= literal=--agent.inputs=literal

`--variants NAME=FLAGS ...` runs one configuration per variant (FLAGS: extra train flags joined by
commas) and reports each one's wall time against the first's, in this one call.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time

from hgr_mjx.records import print_table, write_result


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--task', default='pointmaze-medium-navigate', help='task (default %(default)s)')
    p.add_argument('--agent', default='hiql-contrastive', help='agent (default %(default)s)')
    p.add_argument('--preset', default='ogbench', help='train preset (default %(default)s)')
    p.add_argument('--seeds', nargs='+', type=int, default=[1], help='seed counts, one run each')
    p.add_argument('--variants', nargs='+', default=['default='], metavar='NAME=FLAGS',
                   help='configurations to run, FLAGS comma-separated train flags (default: one, no flags)')
    p.add_argument('--extra', default='', help="more train flags for every run, one string, e.g. --extra='--steps 100000'")
    p.add_argument('--warm-cache', action='store_true',
                   help="use the user's JAX compilation cache (default: each run starts from an empty one, so that "
                        'no run reuses another\'s compiles)')
    p.add_argument('--name', default='end_to_end', help='results file name (default %(default)s)')
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()

    rows = []
    variants = [v.split('=', 1) for v in args.variants]
    with tempfile.TemporaryDirectory() as tmp:
        for (variant, flags), n in ((v, n) for v in variants for n in args.seeds):
            run_dir = os.path.join(tmp, f'{variant}-seeds{n}')
            cmd = [sys.executable, '-m', 'hgr_mjx.train', '--task', args.task, '--agent', args.agent,
                   '--preset', args.preset, '--seeds', str(n), '--out', run_dir, *shlex.split(args.extra),
                   *[f for f in flags.split(',') if f]]
            env = dict(os.environ)
            if not args.warm_cache:
                env['HGR_MJX_JAX_CACHE'] = os.path.join(tmp, f'{variant}-seeds{n}-jax-cache')
            start = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
            wall = time.perf_counter() - start
            if proc.returncode != 0:
                print(proc.stdout[-3000:], proc.stderr[-3000:], file=sys.stderr)
                raise SystemExit(f'run with {n} seeds failed ({proc.returncode})')
            with open(os.path.join(run_dir, 'eval.json')) as f:
                ev = json.load(f)
            rows.append(dict(variant=variant, seeds=n, wall_s=round(wall, 1), reported_mean=ev['reported_mean'],
                             reported_std=ev['reported_std'], command='python ' + ' '.join(cmd[1:]).replace(tmp, '$TMP')))
            print(rows[-1], flush=True)
    if len(rows) > 1:
        base = rows[0]['wall_s']
        for r in rows:
            r['wall_vs_first'] = round(r['wall_s'] / base, 2)
    path = write_result(args.name, rows, out_dir=args.out)
    print(f'\nwrote {path}\n')
    print_table(rows, ['variant', 'seeds', 'wall_s', 'wall_vs_first', 'reported_mean', 'reported_std'])


if __name__ == '__main__':
    main()

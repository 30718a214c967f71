"""Wall time of whole `python -m hgr_mjx.train` runs: data generation, pre-training, training, evaluation.

Each configuration runs as its own process, so compile time is included as a user would see it.
With several `--seeds` values it also gives the seed-scaling ratio (N seeds in one graph against
one seed), from runs made side by side in this one call.

  python benchmarks/end_to_end.py --seeds 1 8            # OGBench's sizes and protocol (GPU)
  python benchmarks/end_to_end.py --preset cpu --seeds 1  # the README's CPU command
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

from benchmarks.common import print_table, write_result


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--task', default='pointmaze-medium-navigate')
    p.add_argument('--agent', default='hiql-contrastive')
    p.add_argument('--preset', default='ogbench')
    p.add_argument('--seeds', nargs='+', type=int, default=[1])
    p.add_argument('--extra', nargs='*', default=[], help='more train flags, e.g. --eval-episodes=1000')
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.seeds:
            run_dir = os.path.join(tmp, f'seeds{n}')
            cmd = [sys.executable, '-m', 'hgr_mjx.train', '--task', args.task, '--agent', args.agent,
                   '--preset', args.preset, '--seeds', str(n), '--out', run_dir, *args.extra]
            start = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True)
            wall = time.perf_counter() - start
            if proc.returncode != 0:
                print(proc.stdout[-3000:], proc.stderr[-3000:], file=sys.stderr)
                raise SystemExit(f'run with {n} seeds failed ({proc.returncode})')
            with open(os.path.join(run_dir, 'eval.json')) as f:
                ev = json.load(f)
            rows.append(dict(seeds=n, wall_s=round(wall, 1), reported_mean=ev['reported_mean'],
                             reported_std=ev['reported_std'], command=' '.join(cmd[1:])))
            print(rows[-1], flush=True)
    if len(rows) > 1:
        base = rows[0]['wall_s']
        for r in rows:
            r['wall_vs_first'] = round(r['wall_s'] / base, 2)
    path = write_result('end_to_end', rows, out_dir=args.out)
    print(f'\nwrote {path}\n')
    print_table(rows, ['seeds', 'wall_s', 'wall_vs_first', 'reported_mean', 'reported_std'])


if __name__ == '__main__':
    main()

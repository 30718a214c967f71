"""The cube's solver limits (Newton `iterations`, `ls_iterations`) against C MuJoCo over whole plans.

Under `vmap`, MJX's Newton loop runs as long as the batch's slowest lane, and its line search is a
scan of `ls_iterations` steps whose per-step `cond` becomes a select: every lane pays every
line-search step of every Newton iteration. At OGBench's limits (100, 50) that is up to 5,000
line-search steps per substep. This measures what the cube needs:

- C MuJoCo (float64) on OGBench's own model with each cap of `--caps`, replaying OGBench's play
  oracle's controls: the Newton iterations each substep takes and the line-search cost
  evaluations of its costliest iteration (mjData.solver's `neval`), as percentiles, and how far
  the cubes end up from OGBench's recording (0 at OGBench's limits: the same physics);
- the MJX env (float32, `cube_step.step`) with MJX's caps at each (iterations, ls_iterations) of
  `--caps`, replaying the same controls: how far the cubes end up from C MuJoCo's (largest and
  mean distance, largest cube speed, env steps with a cube off the table, as
  `benchmarks/cube_replay.py` measures it) and from the first cap's replay; with `--batch N`, the
  speed of the vmapped replay of the recording's first `--batch-steps` env steps at batch N on
  this machine.

  python -m benchmarks.cube_solver_caps --env-types single double --steps 300 --caps 100,50 8,8 4,8 --batch 8
"""

from __future__ import annotations

import argparse
import time

import jax
import mujoco
import numpy as np

from hgr_mjx.data.oracles.reference import c_mujoco_replay, mjx_replay_measures, ogbench_model, ogbench_play_controls
from hgr_mjx.envs.manipspace import cube
from hgr_mjx.envs.manipspace import model as cube_model
from hgr_mjx.records import print_table, write_result
from hgr_mjx.runtime import use_cpu_xla_flags


def c_mujoco_solver_replay(mj: mujoco.MjModel, ref: dict, substeps: int) -> dict:
    """`reference.c_mujoco_replay` of `ref` on `mj`: the qpos after every env step (T, nq),
    percentiles of the Newton iterations per substep (largest island) and of the line-search
    evaluations of each substep's costliest iteration."""
    niter, neval = [], []

    def count(d):
        counts = d.solver_niter[:max(d.nisland, 1)]
        niter.append(int(counts.max()))
        evals = [d.solver[k * mujoco.mjNSOLVER + i].neval for k, n in enumerate(counts) for i in range(int(n))]
        neval.append(max(evals, default=0))

    qpos, _ = c_mujoco_replay(mj, ref, substeps, count)
    pct = lambda x: {f'p{q}': float(np.percentile(x, q)) for q in (50, 99, 99.9)} | {'max': int(np.max(x))}  # noqa: E731
    return dict(qpos=qpos, niter=pct(niter), ls_evals=pct(neval))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--env-types', nargs='+', default=['single', 'double'], help='cube envs (default %(default)s)')
    p.add_argument('--steps', type=int, default=300, help='env steps of the recorded episode (default %(default)s)')
    p.add_argument('--seeds', nargs='+', type=int, default=[0], help="OGBench's env and oracle seeds (default 0)")
    p.add_argument('--caps', nargs='+', default=['100,50', '8,8', '4,8'],
                   help='ITERATIONS,LS_ITERATIONS pairs to replay (default %(default)s; 100,50 is OGBench\'s)')
    p.add_argument('--batch', type=int, default=0, help='also time the vmapped env step at this batch (0: no)')
    p.add_argument('--batch-steps', type=int, default=20,
                   help="env steps of each timed batched call: the recording's first (default %(default)s)")
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()
    use_cpu_xla_flags()
    caps = [tuple(int(x) for x in c.split(',')) for c in args.caps]
    rows = []
    for env_type in args.env_types:
        for seed in args.seeds:
            ref = ogbench_play_controls(env_type, args.steps, seed)
            first = None
            for iterations, ls_iterations in caps:
                env = cube.make_cube(env_type, options=cube_model.Options(mjx_iterations=iterations,
                                                                          mjx_ls_iterations=ls_iterations))
                ref_pos, _ = env.cube_rows(ref['qpos'], ref['qvel'])
                # C MuJoCo on OGBench's model with the same caps (its own line search).
                mj = ogbench_model(env_type)
                mj.opt.iterations, mj.opt.ls_iterations = iterations, ls_iterations
                start = time.perf_counter()
                c = c_mujoco_solver_replay(mj, ref, cube_model.Options().substeps)
                c_pos, _ = env.cube_rows(c['qpos'], ref['qvel'])
                c_err = np.linalg.norm(c_pos - ref_pos, axis=-1)
                rows.append(dict(env_type=env_type, seed=seed, steps=args.steps,
                                 variant=f'C MuJoCo ({iterations}, {ls_iterations})', iterations=iterations,
                                 ls_iterations=ls_iterations, c_niter=c['niter'], c_ls_evals=c['ls_evals'],
                                 max_cube_err_m=round(float(np.nan_to_num(c_err, nan=np.inf).max()), 5),
                                 wall_s=round(time.perf_counter() - start, 1)))
                print(rows[-1], flush=True)
                measured, r = mjx_replay_measures(env, ref, first, args.batch, args.batch_steps)
                # the first cap's replay: the reference for the others
                first = r['cube_pos'] if first is None else first
                off = ~np.asarray(jax.vmap(lambda q: env.on_table(env.reset_data().replace(qpos=q)))(r['qpos']))
                row = dict(env_type=env_type, seed=seed, steps=args.steps, variant=f'MJX ({iterations}, {ls_iterations})',
                           iterations=iterations, ls_iterations=ls_iterations, **measured,
                           steps_off_table=int(off.any(1).sum()))
                rows.append(row)
                print(row, flush=True)
                write_result('cube_solver_caps', rows, out_dir=args.out)  # keep what is done if killed
    print()
    print_table(rows, ['env_type', 'seed', 'variant', 'c_niter', 'c_ls_evals',
                       'max_cube_err_m', 'mean_cube_err_m', 'max_cube_diff_from_first_m', 'max_cube_qvel', 'ogbench_max_cube_qvel',
                       'steps_off_table', 'env_steps_per_s'])


if __name__ == '__main__':
    main()

"""The cube physics against C MuJoCo over whole plans: OGBench's play oracle recorded on its own env
(`data/oracles/reference.py:ogbench_play_controls`), its actuator controls replayed through the MJX
env (`CubeEnv.replay`) with each substep variant, and how far the cubes end up from C MuJoCo's.

Variants: `all` (cube_step.step as the env runs it), `mjx.step` (MJX's own step), and `all` less
one change (`no-unique`, `no-solver-acc`, `no-clamp`: cube_step.Fixes), to measure what each one
does. Per (env type, seed, variant): the largest and mean distance of a cube from C MuJoCo's, the
largest cube speed (qvel) against C MuJoCo's, and the steps with a cube off the table. The test
suite runs the same replay at 300 steps (tests/test_cube_replay.py).

  python -m benchmarks.cube_replay --env-types single double --steps 500 --seeds 0 1
"""

from __future__ import annotations

import argparse

import jax
import numpy as np
from mujoco import mjx

from hgr_mjx.data.oracles.reference import ogbench_play_controls
from hgr_mjx.envs.manipspace import cube, cube_step
from hgr_mjx.records import compile_seconds, print_table, timed, write_result
from hgr_mjx.runtime import use_cpu_xla_flags

VARIANTS = {
    'all': cube_step.step,
    'mjx.step': mjx.step,
    'no-unique': lambda m, d: cube_step.step(m, d, cube_step.Fixes(unique_contacts=False)),
    'no-solver-acc': lambda m, d: cube_step.step(m, d, cube_step.Fixes(solver_acceleration=False)),
    'no-clamp': lambda m, d: cube_step.step(m, d, cube_step.Fixes(clamped_actuators=False)),
}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--env-types', nargs='+', default=['single', 'double'], help='cube envs (default %(default)s)')
    p.add_argument('--steps', type=int, default=500, help='env steps of each recorded episode (default %(default)s)')
    p.add_argument('--seeds', nargs='+', type=int, default=[0, 1], help="OGBench's env and oracle seeds")
    p.add_argument('--variants', nargs='+', default=list(VARIANTS), choices=list(VARIANTS), help='substeps to compare')
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()
    use_cpu_xla_flags()
    rows = []
    for env_type in args.env_types:
        env = cube.make_cube(env_type)
        for seed in args.seeds:
            ref = ogbench_play_controls(env_type, args.steps, seed)
            ref_pos, ref_vel = env.cube_rows(ref['qpos'], ref['qvel'])
            for name in args.variants:
                fn = jax.jit(lambda q, v, c, s=VARIANTS[name]: env.replay(q, v, c, substep=s))
                compiled, c_s = compile_seconds(fn, ref['qpos0'], ref['qvel0'], ref['ctrl'])
                (qpos, qvel), wall = timed(compiled, ref['qpos0'], ref['qvel0'], ref['ctrl'])
                pos, vel = env.cube_rows(np.asarray(qpos), np.asarray(qvel))
                err = np.linalg.norm(pos - ref_pos, axis=-1)
                off = ~np.asarray(jax.vmap(lambda q: env.on_table(env.reset_data().replace(qpos=q)))(qpos))
                rows.append(dict(env_type=env_type, seed=seed, variant=name, steps=args.steps,
                                 plans=int(ref['plan_end'].sum()), max_cube_err_m=round(float(err.max()), 5),
                                 mean_cube_err_m=round(float(err.mean()), 5),
                                 first_step_over_2cm=int(np.argmax(err.max(1) > 0.02)) if (err > 0.02).any() else None,
                                 max_cube_qvel=round(float(np.abs(vel).max()), 3),
                                 ogbench_max_cube_qvel=round(float(np.abs(ref_vel).max()), 3),
                                 steps_off_table=int(off.any(1).sum()), compile_s=round(c_s, 1), wall_s=round(wall, 1)))
                print(rows[-1], flush=True)
                write_result('cube_replay', rows, out_dir=args.out)  # keep what is done if killed
    print()
    print_table(rows, ['env_type', 'seed', 'variant', 'max_cube_err_m', 'mean_cube_err_m', 'first_step_over_2cm',
                       'max_cube_qvel', 'ogbench_max_cube_qvel', 'steps_off_table', 'wall_s'])


if __name__ == '__main__':
    main()

"""Where the cube's MJX substep spends its time, and how many contacts it carries against C MuJoCo.

- C MuJoCo on hgr_mjx's cube model, replaying OGBench's play oracle's controls (seed 0): the
  contacts per substep (largest, 99th percentile) and the geom pairs that ever touch;
- the MJX model: its contact slots (every candidate pair's collider output, active or not) and
  constraint rows, which size every solver iteration;
- each stage of `cube_step.step`, vmapped at `--batch` from the replay's state at `--at-step`
  (a grasp), compiled apart and timed after a warm-up.

  python -m benchmarks.cube_step_costs --env-types single double --batch 64
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from hgr_mjx.data.oracles.reference import c_contact_census, ogbench_play_controls
from hgr_mjx.envs.manipspace import cube, cube_step
from hgr_mjx.envs.registry import solver_limits
from hgr_mjx.records import compile_seconds, print_table, timed, write_result
from hgr_mjx.runtime import use_cpu_xla_flags


def stages(m: mjx.Model) -> dict:
    """`cube_step.step`'s parts, each Data -> Data, in order."""
    def smooth(d):
        for f in (mjx.kinematics, mjx.com_pos, mjx.camlight, mjx.tendon, mjx.crb, mjx.tendon_armature, mjx.factor_m):
            d = f(m, d)
        return d

    def drive(d):
        for f in (mjx.transmission, mjx.fwd_velocity, mjx.fwd_actuation, mjx.fwd_acceleration):
            d = f(m, d)
        return d

    return {'kinematics to factor_m': smooth, 'collision': lambda d: mjx.collision(m, d),
            'make_constraint': lambda d: mjx.make_constraint(m, d), 'velocity, actuation, smooth acceleration': drive,
            'solve': lambda d: mjx.solve(m, d), 'whole substep (cube_step.step)': lambda d: cube_step.step(m, d)}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--env-types', nargs='+', default=['single', 'double'], help='cube envs (default %(default)s)')
    p.add_argument('--steps', type=int, default=300, help='env steps of the recorded play (default %(default)s)')
    p.add_argument('--at-step', type=int, default=60, help='the replay step whose state is timed (default %(default)s)')
    p.add_argument('--batch', type=int, default=64, help='lanes of the vmapped stages (default %(default)s)')
    p.add_argument('--repeats', type=int, default=5, help='timed calls of each stage (best taken)')
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()
    use_cpu_xla_flags()
    rows = []
    for env_type in args.env_types:
        env = cube.make_cube(env_type)
        ref = ogbench_play_controls(env_type, args.steps, seed=0)
        counts, pairs, qpos, qvel = c_contact_census(env.mj_model, ref, env.options.substeps)
        census = dict(c_max_contacts=int(counts.max()), c_p99_contacts=float(np.percentile(counts, 99)),
                      c_touching_pairs=sorted(pairs))
        d = cube_step.forward(env.model, env.reset_data().replace(qpos=jnp.asarray(qpos[args.at_step], jnp.float32),
                                                                    qvel=jnp.asarray(qvel[args.at_step], jnp.float32)))
        d = d.replace(ctrl=jnp.asarray(ref['ctrl'][args.at_step], jnp.float32))
        active = int((np.asarray(d._impl.contact.dist) < np.asarray(d._impl.contact.includemargin)).sum())
        rows.append(dict(env_type=env_type, stage='model', mjx_contact_slots=int(d._impl.contact.dist.shape[0]),
                         mjx_active_contacts=active, mjx_constraint_rows=int(d._impl.efc_J.shape[0]), nv=env.model.nv,
                         solver=solver_limits(env), **census))
        print(rows[-1], flush=True)
        batch = jax.tree.map(lambda x: jnp.broadcast_to(x, (args.batch,) + x.shape), d)
        for name, fn in stages(env.model).items():
            compiled, c_s = compile_seconds(jax.jit(jax.vmap(fn)), batch)
            timed(compiled, batch)
            best = min(timed(compiled, batch)[1] for _ in range(args.repeats))
            rows.append(dict(env_type=env_type, stage=name, batch=args.batch, ms=round(best * 1e3, 2),
                             compile_s=round(c_s, 1)))
            print(rows[-1], flush=True)
            write_result('cube_step_costs', rows, out_dir=args.out)
    print()
    print_table(rows, ['env_type', 'stage', 'mjx_contact_slots', 'mjx_active_contacts', 'mjx_constraint_rows',
                       'c_max_contacts', 'c_p99_contacts', 'batch', 'ms'])


if __name__ == '__main__':
    main()

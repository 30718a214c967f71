"""Where one MJX forward pass of the ant goes, stage by stage (antmaze-medium, vmapped, jitted).

An env step is 5 RK4 substeps of 4 forward passes each, so the forward pass is what the ant's
throughput is made of. Each stage of `mjx.forward` (kinematics ... collision, make_constraint ...
solve) is jitted alone over a batch of states from the wall-contact rollout and timed (best of
--repeats) on the output of the stages before it; the whole forward pass is timed too. Stages
timed alone lose the fusion across their borders, so their sum exceeds the whole.

  python -m benchmarks.ant_stage_costs --batch 256 --caps 8:16 16:32
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np
from mujoco.mjx._src import collision_driver, constraint, forward, smooth, solver

from benchmarks.ant_solver_caps import wall_rollout
from benchmarks.common import int_pairs, print_table, timed, write_result
from hgr_mjx.envs.antmaze import AntMaze

STAGES = (('kinematics', smooth.kinematics), ('com_pos', smooth.com_pos), ('crb', smooth.crb),
          ('factor_m', smooth.factor_m), ('collision', collision_driver.collision),
          ('make_constraint', constraint.make_constraint), ('transmission', smooth.transmission),
          ('fwd_velocity', forward.fwd_velocity), ('fwd_actuation', forward.fwd_actuation),
          ('fwd_acceleration', forward.fwd_acceleration), ('solve', solver.solve))


def best_ms(fn, x, repeats: int) -> tuple[float, object]:
    """(best wall time in ms over `repeats` calls after a warm-up, the output)."""
    out = jax.block_until_ready(fn(x))
    return 1e3 * min(timed(fn, x)[1] for _ in range(repeats)), out


def stage_costs(points: int, pairs: int, batch: int, repeats: int, states) -> dict:
    env = AntMaze('medium', max_geom_pairs=pairs, max_contact_points=points)
    m = env.model
    qpos, qvel, actions = states
    idx = np.arange(batch) % len(qpos)
    data = jax.vmap(lambda q, v, a: env.make_data(q, v).replace(ctrl=a))(
        *(jnp.asarray(x[idx], jnp.float32) for x in (qpos, qvel, actions)))
    row, d = dict(max_contact_points=points, max_geom_pairs=pairs, batch=batch), data
    for name, stage in STAGES:
        row[f'{name}_ms'], d = best_ms(jax.jit(jax.vmap(lambda x, f=stage: f(m, x))), d, repeats)
    row['stages_sum_ms'] = sum(row[f'{n}_ms'] for n, _ in STAGES)
    row['forward_ms'], _ = best_ms(jax.jit(jax.vmap(lambda x: forward.forward(m, x))), data, repeats)
    return {k: round(v, 3) if k.endswith('_ms') else v for k, v in row.items()}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--batch', type=int, default=256)
    p.add_argument('--caps', nargs='+', default=['8:16', '16:32'], metavar='POINTS:PAIRS',
                   help='contact points : candidate pairs per collision function, the order of '
                        'ant_contact_counts --combined (the default is 8:16)')
    p.add_argument('--repeats', type=int, default=5)
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()
    caps = int_pairs(p, args.caps, '--caps', 'POINTS:PAIRS')
    qpos, qvel, actions, _, _ = wall_rollout()
    rows = []
    for points, pairs in caps:
        rows.append(stage_costs(points, pairs, args.batch, args.repeats, (qpos, qvel, actions)))
        print(rows[-1], flush=True)
        write_result('ant_stage_costs', rows, out_dir=args.out)
    print_table(rows, ['max_contact_points', 'max_geom_pairs', 'batch', *(f'{n}_ms' for n, _ in STAGES),
                       'stages_sum_ms', 'forward_ms'])


if __name__ == '__main__':
    main()

"""Which of the cube MJX model's contact slots ever hold a contact in OGBench's play.

MJX gives every geom pair that can collide its collider's full set of contact slots (4 for a box
pair), and the solver pays for each slot in every lane whether it touches or not. This replays
`--episodes` of OGBench's play oracle (`reference.ogbench_play_controls`, seeds 0, 1, ...) on C
MuJoCo with OGBench's own model (`reference.c_contact_census`) and, per slot-holding pair of the MJX
model, counts the substeps in which that pair touches. A pair that never touches is a candidate
for the next cut of slots (as the arm's capsules were, docs/physics.md "Arm capsules: C MuJoCo
only"); one that touches rarely says how often the cut would change the physics.

  python -m benchmarks.cube_contact_census --env-types single double --episodes 4 --steps 1000
"""

from __future__ import annotations

import argparse
import collections

import jax
import numpy as np
from mujoco import mjx

from hgr_mjx.data.oracles.reference import c_contact_census, geom_pair_name, ogbench_model, ogbench_play_controls
from hgr_mjx.envs.manipspace import cube
from hgr_mjx.records import print_table, write_result
from hgr_mjx.runtime import use_cpu_xla_flags


def slot_pairs(env: cube.CubeEnv) -> dict[str, int]:
    """Per geom pair of the MJX model ('a-b' by name, sorted), its contact slots."""
    d = jax.jit(lambda: mjx.collision(env.model, env.reset_data()))()
    return dict(collections.Counter(geom_pair_name(env.mj_model, a, b) for a, b in np.asarray(d._impl.contact.geom)))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--env-types', nargs='+', default=['single', 'double'], help='cube envs (default %(default)s)')
    p.add_argument('--episodes', type=int, default=4,
                   help="OGBench play episodes per env, seeds 0, 1, ... (default %(default)s)")
    p.add_argument('--steps', type=int, default=1000,
                   help="env steps per episode (default %(default)s, OGBench's play episode length)")
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()
    use_cpu_xla_flags()
    rows = []
    for env_type in args.env_types:
        env = cube.make_cube(env_type)
        slots = slot_pairs(env)
        mj = ogbench_model(env_type)
        touched, substeps = collections.Counter(), 0
        for seed in range(args.episodes):
            ref = ogbench_play_controls(env_type, args.steps, seed=seed)
            counts, pairs, _, _ = c_contact_census(mj, ref, env.options.substeps)
            touched.update(pairs)
            substeps += len(counts)
            print(f'{env_type} episode {seed}: {dict(pairs)}', flush=True)
        for pair, n in slots.items():
            rows.append(dict(env_type=env_type, pair=pair, slots=n, substeps=substeps,
                             substeps_touching=int(touched.get(pair, 0)),
                             fraction_touching=round(touched.get(pair, 0) / substeps, 6)))
        for pair in sorted(set(touched) - set(slots)):  # C MuJoCo contacts of geoms MJX leaves without slots
            rows.append(dict(env_type=env_type, pair=pair, slots=0, substeps=substeps,
                             substeps_touching=int(touched[pair]), fraction_touching=round(touched[pair] / substeps, 6)))
        write_result('cube_contact_census', rows, extra=dict(episodes=args.episodes, steps=args.steps),
                     out_dir=args.out)  # keep what is done if killed
    print()
    print_table(rows, ['env_type', 'pair', 'slots', 'substeps_touching', 'fraction_touching'])
    for env_type in args.env_types:
        idle = sum(r['slots'] for r in rows if r['env_type'] == env_type and not r['substeps_touching'])
        total = sum(r['slots'] for r in rows if r['env_type'] == env_type)
        print(f'{env_type}: {idle} of {total} contact slots never hold a contact')


if __name__ == '__main__':
    main()

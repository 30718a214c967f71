"""Whether the UR5e's collision capsules can touch anything in the cube tasks, and what leaving them out
of the MJX model (`cube_model.Options.mjx_arm_contacts`, off by default) changes.

- Clearance: over a grid of OGBench's workspace (the box the action pipeline clips the pinch target
  to) and of yaws, the arm angles IK gives from home (OGBench's reset pose) for the pinch pointing
  down, on C MuJoCo: each capsule's least distance to the floor, to the finger pads and to the other
  capsules MJX pairs it with (`mj_geomDistance`), and its lowest point above a stack of two cubes
  (0.08 m) and above the top of a cube held at the pinch (pinch z + the cube's half diagonal). The
  gripper is open; its pads move 4 cm when it closes, all below the last link.
- Census: C MuJoCo on hgr_mjx's cube model (the capsules collide) replaying OGBench's play oracle's
  controls (`--census-steps`, seed 0): the substeps in which a capsule has a contact.
- Replay: the MJX env replaying the first `--steps` of those controls with the capsules' contacts on and off: the contact
  slots, how far the cubes end up from C MuJoCo's and from each other, and with `--batch N` the speed
  of the vmapped replay of the first `--batch-steps` env steps on this machine.

  python -m benchmarks.cube_arm_clearance --env-types single double --census-steps 3000 --steps 300 --batch 8
"""

from __future__ import annotations

import argparse
import itertools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from hgr_mjx.data.oracles.reference import c_contact_census, mjx_replay_measures, ogbench_play_controls
from hgr_mjx.envs.manipspace import arm_control, arm_ik, cube
from hgr_mjx.envs.manipspace import model as cube_model
from hgr_mjx.envs.registry import contact_slots
from hgr_mjx.records import print_table, write_result
from hgr_mjx.runtime import use_cpu_xla_flags

STACK_TOP = 0.08  # m: the top of two stacked cubes (4 cm each)
CUBE_HALF_DIAGONAL = 0.02 * np.sqrt(3)
IK_ROUNDS = 5  # IK solves (of OGBench's 20 iterations each) from home per grid pose


def grid_arms(env: cube.CubeEnv, points: int, yaws: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(pinch targets (N, 3), arm angles (N, 6), reached (N,)): IK from home for every pinch target of a
    `points`-per-axis grid of the workspace and `yaws` yaws in [-pi, pi), pointing down."""
    lo, hi = (np.asarray(b) for b in arm_control.WORKSPACE)
    axes = [np.linspace(lo[i], hi[i], points) for i in range(3)]
    poses = np.asarray([(x, y, z, yaw) for x, y, z in itertools.product(*axes)
                        for yaw in np.linspace(-np.pi, np.pi, yaws, endpoint=False)], np.float32)

    def solve(pose):
        attach_pos, attach_quat = arm_control.attachment_pose(env.control, pose[:3], pose[3])
        q = jnp.asarray(cube.HOME_QPOS, jnp.float32)
        for _ in range(IK_ROUNDS):
            q = arm_ik.solve(env.control.arm, attach_pos, attach_quat, q, env.control.ik)
        p, r, _, _ = arm_ik.site_pose(env.control.arm, q)
        turn = arm_ik.quat_to_vel(arm_ik.quat_mul(attach_quat, arm_ik.quat_conj(r)))
        return q, jnp.linalg.norm(p - attach_pos) + jnp.linalg.norm(turn)

    arms, err = jax.jit(jax.vmap(solve))(jnp.asarray(poses))
    return poses[:, :3], np.asarray(arms), np.asarray(err) < 1e-3


def probe_model() -> mujoco.MjModel:
    """cube-single's C MuJoCo model with two probe geoms that collide with nothing: a box over the
    region the cubes can occupy (inside the walls, up to the top of a two-cube stack) and a sphere of
    a cube's half diagonal at the pinch (a held cube, whatever its orientation)."""
    spec = cube_model.cube_spec('single')
    mj = spec.compile()
    pos, size = mj.geom_pos, mj.geom_size
    inner = lambda near, far, axis: sorted((pos[near][axis] + size[near][axis], pos[far][axis] - size[far][axis]))  # noqa: E731
    walls = [mj.geom(f'wall_{i}').id for i in range(4)]
    x0, x1 = inner(walls[0], walls[2], 0)  # the walls' inner faces
    y0, y1 = inner(walls[1], walls[3], 1)
    spec.worldbody.add_geom(name='cube_region', type=mujoco.mjtGeom.mjGEOM_BOX, contype=0, conaffinity=0,
                            pos=((x0 + x1) / 2, (y0 + y1) / 2, STACK_TOP / 2),
                            size=((x1 - x0) / 2, (y1 - y0) / 2, STACK_TOP / 2))
    pinch = spec.site('ur5e/robotiq/pinch')
    pinch.parent.add_geom(name='held_cube', type=mujoco.mjtGeom.mjGEOM_SPHERE, contype=0, conaffinity=0,
                          pos=pinch.pos, size=(CUBE_HALF_DIAGONAL, 0, 0))
    return spec.compile()


def clearance(env: cube.CubeEnv, arms: np.ndarray) -> dict:
    """Per target, the least distance (m) of any arm capsule over the arm poses `arms` (C MuJoCo's
    `mj_geomDistance`, open gripper), and the capsule's body that came closest. The probe model's
    geom ids are its own (the probe box is a world geom: the arm's ids move up by one)."""
    m = probe_model()
    d = mujoco.MjData(m)
    capsules = cube_model.arm_capsules(m)
    name = lambda g: m.body(m.geom_bodyid[g]).name  # noqa: E731
    targets = {'floor': [m.geom('floor').id],
               'pads': [g for g in range(m.ngeom) if 'pad' in m.geom(g).name
                        and (m.geom_contype[g] or m.geom_conaffinity[g])],
               'cube region (two-cube stacks inside the walls)': [m.geom('cube_region').id],
               'a cube held at the pinch': [m.geom('held_cube').id]}
    from mujoco.mjx._src.collision_driver import geom_pairs  # the capsule pairs MJX collides, as it forms them
    pairs = [(a, b) for a, b, _ in geom_pairs(mjx.put_model(m)) if a in capsules and b in capsules]
    fromto = np.zeros(6)
    best = {k: (np.inf, '') for k in [*targets, 'other capsules (MJX pairs)']}
    for q in arms:
        d.qpos[:] = m.qpos0
        d.qpos[env.arm_qpos] = q
        mujoco.mj_kinematics(m, d)
        found = [(k, g, h) for k, hs in targets.items() for g in capsules for h in hs]
        found += [('other capsules (MJX pairs)', a, b) for a, b in pairs]
        for k, g, h in found:
            dist = mujoco.mj_geomDistance(m, d, g, h, 10.0, fromto)
            if dist < best[k][0]:
                best[k] = (dist, name(g))
    return {k: dict(min_m=round(float(v), 4), closest=who) for k, (v, who) in best.items()}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--env-types', nargs='+', default=['single', 'double'], help='cube envs (default %(default)s)')
    p.add_argument('--census-steps', type=int, default=3000,
                   help="env steps of OGBench's play that C MuJoCo replays for the census (default %(default)s)")
    p.add_argument('--steps', type=int, default=300, help='of those, the env steps MJX replays (default %(default)s)')
    p.add_argument('--grid', type=int, default=6, help='workspace grid points per axis (default %(default)s)')
    p.add_argument('--yaws', type=int, default=8, help='yaws per grid point (default %(default)s)')
    p.add_argument('--batch', type=int, default=0, help='also time the vmapped replay at this batch (0: no)')
    p.add_argument('--batch-steps', type=int, default=20,
                   help="env steps of each timed batched call: the recording's first (default %(default)s)")
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()
    use_cpu_xla_flags()
    rows = []
    with_arm = cube_model.Options(mjx_arm_contacts=True)
    env = cube.CubeEnv('single', options=with_arm)
    _, arms, reached = grid_arms(env, args.grid, args.yaws)
    rows.append(dict(check='clearance over the workspace', poses=int(reached.sum()), unreached=int((~reached).sum()),
                     clearance=clearance(env, arms[reached])))
    print(rows[-1], flush=True)
    write_result('cube_arm_clearance', rows, out_dir=args.out)
    for env_type in args.env_types:
        ref = ogbench_play_controls(env_type, args.census_steps, 0)
        envs = {'arm contacts': cube.CubeEnv(env_type, options=with_arm), 'no arm contacts': cube.CubeEnv(env_type)}
        e = envs['arm contacts']
        counts, pairs, _, _ = c_contact_census(e.mj_model, ref, e.options.substeps, cube_model.arm_capsules(e.mj_model))
        rows.append(dict(check='C MuJoCo census', env_type=env_type, steps=args.census_steps, substeps=len(counts),
                         substeps_with_capsule_contacts=int((counts > 0).sum()), capsule_pairs_touched=sorted(pairs)))
        print(rows[-1], flush=True)
        ref = {k: v[:args.steps] if k in ('ctrl', 'qpos', 'qvel', 'plan_end') else v for k, v in ref.items()}
        first = None
        for name, e in envs.items():
            measured, r = mjx_replay_measures(e, ref, first, args.batch, args.batch_steps)
            first = r['cube_pos'] if first is None else first  # the replay with the capsules' contacts
            measured['max_cube_diff_from_arm_contacts_m'] = measured.pop('max_cube_diff_from_first_m')
            row = dict(check='MJX replay', env_type=env_type, steps=args.steps, variant=name,
                       contact_slots=contact_slots(e), **measured)
            rows.append(row)
            print(row, flush=True)
            write_result('cube_arm_clearance', rows, out_dir=args.out)  # keep what is done if killed
    print()
    clear = rows[0]['clearance']
    print_table([dict(target=k, min_m=v['min_m'], closest=v['closest']) for k, v in clear.items()],
                ['target', 'min_m', 'closest'])
    print()
    print_table(rows[1:], ['check', 'env_type', 'variant', 'substeps_with_capsule_contacts', 'contact_slots',
                           'max_cube_err_m', 'max_cube_diff_from_arm_contacts_m', 'wall_s', 'env_steps_per_s'])


if __name__ == '__main__':
    main()

"""Env steps/s and compile time of PointMaze in MJX against batch size.

Variants (each a full env step: qpos += 0.2 a, qvel = 0, 5 RK4 substeps, success, masks):
  naive      substeps unrolled in Python, one contact slot per candidate pair (MJX default);
  scan       substeps in `lax.fori_loop`, default contact slots;
  scan+pairs substeps in `fori_loop` and `max_geom_pairs = 4` (exact, see `hgr_mjx/envs/locomaze/mjcf.py`);
  scan+pairs+ls  as scan+pairs, with the solver's line search capped at 8 iterations instead of 50
             (hgr_mjx's default; exact, see `hgr_mjx/envs/locomaze/mjcf.py`);
  scan+pairs+ls+it4  as scan+pairs+ls, with the solver's iterations capped at 4 instead of 100.
A rollout is one jitted `lax.scan` of `--steps` env steps over a vmapped batch with uniform
random actions drawn in-graph. The max |qpos| difference of each variant from `naive` after the
same rollout is reported as a parity check of the contact budget and the solver caps (against
the first variant listed that ran at that batch, `naive` by default; `--naive-batches` with no
value skips the slow variants).

  python benchmarks/env_throughput.py --mazes medium giant --batches 1024 8192 32768 65536
  python benchmarks/env_throughput.py --mazes --ant-mazes medium --batches 1024 8192 --naive-batches 1024

Ant variants: `ant-uncapped` (32 candidate pairs per collision function, all their 121 contacts,
MuJoCo's solver limits of 100 iterations and 50 line-search steps), `ant` (hgr_mjx's default:
16 candidate pairs, at most 8 contact points, and the solver capped at 4 and 4, see
`hgr_mjx/envs/locomaze/ant.py`)
and `ant-full` (the solver caps, one contact slot per candidate pair). Only `ant` runs at
--batches, the others at --naive-batches.

AntSoccer (`--soccer-mazes arena medium`): `soccer` (hgr_mjx's default, the ant's caps; the ball's
condim-6 contacts get their own 8 points) at --batches and `soccer-uncapped` (as `ant-uncapped`)
at --naive-batches, with the parity line between them.

HumanoidMaze (`--humanoid-mazes medium giant`): `humanoid`, hgr_mjx's HumanoidMaze (64 pairs per
collision function, 16 contact points per condim class, MuJoCo's solver limits) at --batches, and
`humanoid-uncapped` (every candidate pair, 883 in the medium maze) at --naive-batches. Each
`--humanoid-solver LS:ITERS` adds `humanoid-lsLS-itITERS` at --batches: the caps with the solver's
line search and iterations capped too (their error: `contact_caps --solver LS ITERS`).

Cube (`--cube-types single double`, at --cube-batches): variant `cube`, hgr_mjx's CubeEnv (MJX's
solver capped at 8 Newton iterations of 8 line-search steps); each env step is the action pipeline
(IK included) and 25 substeps. `cube-uncapped` (OGBench's 100 iterations of 50 steps) runs at
--cube-uncapped-batches. The caps' error over OGBench's play: benchmarks/cube_solver_caps.py.

  python -m benchmarks.env_throughput --mazes --cube-types single --cube-batches 1024 8192
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
from mujoco import mjx

from hgr_mjx.records import compile_seconds, print_table, timed, write_result
from hgr_mjx.envs.locomaze.ant import AntMaze
from hgr_mjx.envs.locomaze.soccer import AntSoccer
from hgr_mjx.envs.core import EnvState
from hgr_mjx.envs.manipspace import model as cube_model
from hgr_mjx.envs.manipspace.cube import CubeEnv
from hgr_mjx.envs.registry import contact_slots, solver_limits
from hgr_mjx.envs.locomaze.humanoid import HumanoidMaze
from hgr_mjx.envs.locomaze.point import ACTION_SCALE, SUBSTEPS, PointMaze


class NaivePointMaze(PointMaze):
    """The faithful but naive stepping: five `mjx.step` calls unrolled in the graph."""

    def physics_step(self, data, action):
        data = data.replace(qpos=data.qpos + ACTION_SCALE * action, qvel=jnp.zeros_like(data.qvel))
        for _ in range(SUBSTEPS):
            data = mjx.step(self.model, data)
        return data


def make_rollout(env, batch: int, steps: int):
    def rollout(key):
        k_reset, k_act = jax.random.split(key)
        tasks = jnp.arange(batch) % env.num_tasks + 1
        state: EnvState = jax.vmap(env.reset)(jax.random.split(k_reset, batch), tasks)

        def body(s, k):
            a = jax.random.uniform(k, (batch, env.action_size), minval=-1.0, maxval=1.0)
            return jax.vmap(env.step)(s, a), None

        state, _ = jax.lax.scan(body, state, jax.random.split(k_act, steps))
        return state.data.qpos

    return jax.jit(rollout)


def substeps(env) -> int:
    """Physics substeps per env step."""
    return env.options.substeps if isinstance(env, CubeEnv) else SUBSTEPS


def time_variants(maze: str, variants: dict, fast: tuple[str, ...], args, rows: list[dict],
                  env_name: str, default: str) -> None:
    """Time every variant at its batches (`fast` ones at --batches, the others at --naive-batches),
    appending rows (each names the OGBench env; `default: true` on those of `default`, the env as
    hgr_mjx builds it, whose speed experiments/campaign.py prices runs with) and writing the record
    after each; then the max |qpos| difference of each variant from the first one after the same
    rollout."""
    finals = {}
    for name, env in variants.items():
        for batch in args.batches if name in fast else args.naive_batches:
            print(f'{maze} {name} batch {batch}: compiling {args.steps} steps', flush=True)
            fn = make_rollout(env, batch, args.steps)
            key = jax.random.PRNGKey(0)
            compiled, c_s = compile_seconds(fn, key)
            print(f'{maze} {name} batch {batch}: compiled in {c_s:.1f} s; timing', flush=True)
            finals[(name, batch)], _ = timed(compiled, key)  # warm-up
            best = min(timed(compiled, jax.random.PRNGKey(r + 1))[1] for r in range(args.repeats))
            rows.append(dict(maze=maze, env=env_name, variant=name, batch=batch, compile_s=round(c_s, 2),
                             env_steps_per_s=round(batch * args.steps / best, 1),
                             physics_substeps_per_s=round(batch * args.steps * substeps(env) / best, 1),
                             solver=solver_limits(env), contact_slots=contact_slots(env), default=name == default))
            print(rows[-1], flush=True)
            write_result('env_throughput', rows, out_dir=args.out)  # keep what is done if killed
    for (name, batch), qpos in finals.items():  # parity reference: the first variant timed at this batch
        ref = next(n for n in variants if (n, batch) in finals)
        if name != ref:
            diff = float(jnp.max(jnp.abs(finals[(ref, batch)] - qpos)))
            rows.append(dict(maze=maze, variant=f'parity {ref} vs {name}', batch=batch, max_abs_qpos_diff=diff))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--mazes', nargs='*', default=['medium', 'giant'], help='point mazes (none: skip)')
    p.add_argument('--batches', nargs='+', type=int, default=[1024, 8192, 32768, 65536])
    p.add_argument('--naive-batches', nargs='*', type=int, default=[1024, 8192],
                   help='batches for the slow variants (naive, scan, the uncapped ones; none: skip them)')
    p.add_argument('--steps', type=int, default=100, help='env steps per timed rollout')
    p.add_argument('--repeats', type=int, default=3)
    p.add_argument('--variants', nargs='+', default=['naive', 'scan', 'scan+pairs', 'scan+pairs+ls'],
                   choices=['naive', 'scan', 'scan+pairs', 'scan+pairs+ls', 'scan+pairs+ls+it4'])
    p.add_argument('--ant-mazes', nargs='*', default=[],
                   help="antmaze mazes to time as well: variant 'ant' (the default contact and solver caps) and, at "
                        "--naive-batches, 'ant-full' (one slot per candidate pair; their free rollouts drift "
                        "apart from rounding alone, the ant being chaotic)")
    p.add_argument('--humanoid-mazes', nargs='*', default=[],
                   help="humanoid mazes to time ('medium', 'giant'): 'humanoid' (the default caps), "
                        "'humanoid-mujoco-solver' (the contact caps, MuJoCo's solver limits) and, at "
                        "--naive-batches, 'humanoid-uncapped'")
    p.add_argument('--humanoid-solver', nargs='*', default=[], metavar='LS:ITERS',
                   help='humanoid variants with other solver caps, e.g. 8:8 4:4 (at --batches)')
    p.add_argument('--soccer-mazes', nargs='*', default=[], help="antsoccer maps to time ('arena', 'medium')")
    p.add_argument('--cube-types', nargs='*', default=[], help="cube envs to time ('single', 'double', ...)")
    p.add_argument('--cube-batches', nargs='+', type=int, default=[1024, 8192], help='batches for the cube')
    p.add_argument('--cube-uncapped-batches', nargs='*', type=int, default=[],
                   help="batches for the cube with OGBench's solver limits in MJX (default: none)")
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()

    rows = []
    for env_type in args.cube_types:
        uncapped = cube_model.Options(mjx_iterations=cube_model.Options.iterations,
                                      mjx_ls_iterations=cube_model.Options.ls_iterations)
        variants = {'cube': CubeEnv(env_type, terminate_at_goal=False),
                    'cube-uncapped': CubeEnv(env_type, terminate_at_goal=False, options=uncapped)}
        time_variants(f'cube-{env_type}', variants, ('cube',),
                      argparse.Namespace(**{**vars(args), 'batches': args.cube_batches,
                                            'naive_batches': args.cube_uncapped_batches}), rows,
                      env_name=f'cube-{env_type}-v0', default='cube')
    for maze in args.ant_mazes:
        variants = {'ant-uncapped': AntMaze(maze, terminate_at_goal=False, ls_iterations=None, solver_iterations=None,
                                            max_geom_pairs=32, max_contact_points=None),
                    'ant': AntMaze(maze, terminate_at_goal=False),
                    'ant-full': AntMaze(maze, terminate_at_goal=False, max_geom_pairs=None, max_contact_points=None)}
        time_variants(f'ant-{maze}', variants, ('ant',), args, rows, env_name=f'antmaze-{maze}-v0', default='ant')
    for maze in args.humanoid_mazes:
        no_solver_caps = dict(ls_iterations=None, solver_iterations=None)  # MuJoCo's limits
        variants = {'humanoid-uncapped': HumanoidMaze(maze, terminate_at_goal=False, max_geom_pairs=None,
                                                      max_contact_points=None, **no_solver_caps),
                    'humanoid': HumanoidMaze(maze, terminate_at_goal=False)}
        for spec in args.humanoid_solver:  # timed before MuJoCo's limits, the slowest
            ls, iters = (int(x) for x in spec.split(':'))
            variants[f'humanoid-ls{ls}-it{iters}'] = HumanoidMaze(maze, terminate_at_goal=False, ls_iterations=ls,
                                                                 solver_iterations=iters)
        variants['humanoid-mujoco-solver'] = HumanoidMaze(maze, terminate_at_goal=False, **no_solver_caps)
        time_variants(f'humanoidmaze-{maze}', variants, tuple(n for n in variants if n != 'humanoid-uncapped'),
                      args, rows, env_name=f'humanoidmaze-{maze}-v0', default='humanoid')
    for maze in args.soccer_mazes:
        variants = {'soccer-uncapped': AntSoccer(maze, terminate_at_goal=False, ls_iterations=None,
                                                 solver_iterations=None, max_geom_pairs=32, max_contact_points=None),
                    'soccer': AntSoccer(maze, terminate_at_goal=False)}
        time_variants(f'antsoccer-{maze}', variants, ('soccer',), args, rows, env_name=f'antsoccer-{maze}-v0',
                      default='soccer')
    for maze in args.mazes:
        exact = dict(terminate_at_goal=False, solver_iterations=None)
        variants = {
            'naive': NaivePointMaze(maze, max_geom_pairs=None, ls_iterations=None, **exact),
            'scan': PointMaze(maze, max_geom_pairs=None, ls_iterations=None, **exact),
            'scan+pairs': PointMaze(maze, max_geom_pairs=4, ls_iterations=None, **exact),
            'scan+pairs+ls': PointMaze(maze, max_geom_pairs=4, ls_iterations=8, **exact),
            'scan+pairs+ls+it4': PointMaze(maze, terminate_at_goal=False, max_geom_pairs=4, ls_iterations=8,
                                           solver_iterations=4),
        }
        time_variants(maze, {n: variants[n] for n in args.variants}, ('scan+pairs', 'scan+pairs+ls',
                                                                        'scan+pairs+ls+it4'), args, rows,
                      env_name=f'pointmaze-{maze}-v0', default='scan+pairs+ls')
    path = write_result('env_throughput', rows, out_dir=args.out)
    print(f'\nwrote {path}\n')
    print_table(rows, ['maze', 'variant', 'batch', 'compile_s', 'env_steps_per_s', 'max_abs_qpos_diff'])


if __name__ == '__main__':
    main()

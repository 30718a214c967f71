"""Are MJX's contact caps exact on an ant env's states? Contact counts in C MuJoCo, and the step with and without caps.

MJX keeps, per collision function, the `max_geom_pairs` nearest candidate pairs (planes exempt)
and, per condim class, the `max_contact_points` most penetrating contacts. Where a state has fewer
contacts than the cap, the cap changes nothing. For each state (a dataset's rows):
  1. C MuJoCo on the uncapped model (`mj_forward`) counts its contacts: all, the ball's condim-6
     ones (AntSoccer), ant-ball and ball-wall ones;
  2. from --mjx-rows of the states (evenly spaced, plus the most crowded), one MJX env step at
     hgr_mjx's caps is compared with one at 32 pairs and no point cap (the env's own solver caps), and
     both with C MuJoCo's step on OGBench's model, solver limits included (max |qpos difference|).

States come from a dataset file (--data, OGBench's format) or, for AntSoccer before its dribbling
expert exists, from pushed-ball episodes (--pushed-episodes): the collector's navigate recipe with
the packaged ant expert walking to the ball and then *through* it toward the goal (the direction
to a point 0.5 m behind the ball), which drives it along the floor and into walls. That pusher is
a stand-in for states with contacts, not a dataset recipe.

HumanoidMaze states come from flailing episodes in C MuJoCo (--flail-episodes): OGBench's random
pose (a random root orientation, hinges uniform in their ranges), two in three of them placed
0.2-1.2 m from a wall face, then uniform random actions, so the humanoid falls, lies and kicks
next to walls. For every env the record also has, per MJX collision function (geom types,
condim), the most geom pairs whose bounding spheres overlap in one state: MJX's pair cap keeps the
max_geom_pairs pairs with the smallest bounding-sphere gap, so a cap at or above that count keeps
every pair that can touch; and, per condim, the most C MuJoCo contacts in one state, which the
point cap must not cut. The reference step then uses --reference-pairs pairs (at or above every
group's count) and no point cap. With --solver LS ITERS the checked step also caps the solver's
line-search steps and iterations (the reference then runs to MuJoCo's limits), so one record
measures contact and solver caps together; and, on every state in C MuJoCo (islands off, as MJX
has none), the record gets `c_solver`: the most solver iterations and line-search evaluations a
substep needs under MuJoCo's limits, and how far one env step with the solver capped lands from
one without (max |qpos difference|). That part runs with --mjx-rows 0 too.

  python -m benchmarks.contact_caps --env antsoccer-arena-v0 --pushed-episodes 8 --steps 500
  python -m benchmarks.contact_caps --env antsoccer-medium-v0 --data runs/datasets/antsoccer-medium-navigate-v0.npz
  python -m benchmarks.contact_caps --env humanoidmaze-medium-v0 --flail-episodes 48 --steps 150 --reference-pairs 64
  python -m benchmarks.contact_caps --env humanoidmaze-medium-v0 --flail-episodes 96 --steps 150 --reference-pairs 64 --solver 16 16
"""

from __future__ import annotations

import argparse
import copy
import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco.mjx._src import collision_driver  # MJX's own grouping of candidate pairs (geom types, condim)

from hgr_mjx.data import collectors, dataset, recipes
from hgr_mjx.data.collectors import soccer
from hgr_mjx.envs.locomaze import maps, mjcf
from hgr_mjx.envs.locomaze.soccer import BALL_QPOS
from hgr_mjx.records import print_table, write_result
from hgr_mjx.envs.registry import make_env


def contact_counts(model: mujoco.MjModel, qpos: np.ndarray, qvel: np.ndarray) -> dict[str, np.ndarray]:
    """Per state: all contacts, the ball's, ant-ball and ball-wall ones (C MuJoCo, uncapped)."""
    data = mujoco.MjData(model)
    names = [model.geom(g).name for g in range(model.ngeom)]
    ball = np.array([n == 'ball' for n in names])
    wall = np.array([n.startswith(mjcf.WALL_GEOM_PREFIX) for n in names])
    floor = np.array([n == 'floor' for n in names])
    out = {k: np.zeros(len(qpos), int) for k in ('all', 'ball', 'ant_ball', 'ball_wall')}
    for i in range(len(qpos)):
        data.qpos[:], data.qvel[:] = qpos[i], qvel[i]
        mujoco.mj_forward(model, data)
        geoms = np.array([c.geom for c in data.contact[:data.ncon]], int).reshape(-1, 2)
        has_ball = ball[geoms].any(1)
        out['all'][i] = data.ncon
        out['ball'][i] = has_ball.sum()
        out['ant_ball'][i] = (has_ball & ~wall[geoms].any(1) & ~floor[geoms].any(1)).sum()
        out['ball_wall'][i] = (has_ball & wall[geoms].any(1)).sum()
    return out


def group_census(model: mujoco.MjModel, qpos: np.ndarray, qvel: np.ndarray) -> dict[str, np.ndarray]:
    """Per state: for each MJX collision function 'types/condim', the candidate pairs whose bounding
    spheres overlap (what the pair cap must keep); for each condim 'contacts/condim', C MuJoCo's contacts."""
    data = mujoco.MjData(model)
    groups = {f'pairs/{"-".join(mujoco.mjtGeom(int(t)).name[len("mjGEOM_"):].lower() for t in key.types)}/{int(key.condim)}':
              np.array([(g1, g2) for g1, g2, _ in pairs]) for key, pairs in collision_driver._geom_groups(model).items()}
    groups = {k: v for k, v in groups.items() if 'plane' not in k}  # planes are exempt from the pair cap
    condims = sorted({int(c) for c in model.geom_condim})
    out = {k: np.zeros(len(qpos), int) for k in [*groups, *(f'contacts/{c}' for c in condims)]}
    for i in range(len(qpos)):
        data.qpos[:], data.qvel[:] = qpos[i], qvel[i]
        mujoco.mj_forward(model, data)
        for k, pairs in groups.items():
            gap = (np.linalg.norm(data.geom_xpos[pairs[:, 1]] - data.geom_xpos[pairs[:, 0]], axis=1)
                   - model.geom_rbound[pairs[:, 0]] - model.geom_rbound[pairs[:, 1]])
            out[k][i] = int((gap < 0).sum())
        for c in condims:
            out[f'contacts/{c}'][i] = sum(int(con.dim) == c for con in data.contact[:data.ncon])
    return out


def flail_rows(env, episodes: int, steps: int, seed: int) -> dict[str, np.ndarray]:
    """C MuJoCo humanoid episodes of uniform random actions from OGBench's random poses, two in
    three of them 0.2-1.2 m from a wall face: (state, action) rows with falls and wall contacts."""
    model = dataclasses.replace(env, max_geom_pairs=None, max_contact_points=None, ls_iterations=None,
                                solver_iterations=None).mj_model  # OGBench's physics
    data, rng = mujoco.MjData(model), np.random.default_rng(seed)
    walls = maps.maze_map(env.maze_type)
    free = [(i, j) for i in range(walls.shape[0]) for j in range(walls.shape[1]) if walls[i, j] == 0]
    faces = [(c, (di, dj)) for c in free for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)) if walls[c[0] + di, c[1] + dj]]
    lo, hi = model.jnt_range[1:, 0], model.jnt_range[1:, 1]
    rows = {k: [] for k in ('qpos', 'qvel', 'actions')}
    for ep in range(episodes):
        near = ep % 3 != 0
        (i, j), (di, dj) = faces[rng.integers(len(faces))] if near else (free[rng.integers(len(free))], (0, 0))
        gap = rng.uniform(0.2, 1.2)
        xy = np.array([j * maps.MAZE_UNIT - maps.OFFSET, i * maps.MAZE_UNIT - maps.OFFSET])
        xy += near * np.array([dj, di]) * (maps.MAZE_UNIT / 2 - gap)
        quat = rng.uniform(0, 1, 4)
        data.qpos[:] = np.concatenate([xy, [1.5], quat / np.linalg.norm(quat), rng.uniform(lo, hi)])
        data.qvel[:] = 0.1 * rng.normal(size=model.nv)
        for _ in range(steps):
            a = rng.uniform(-1, 1, model.nu)
            rows['qpos'].append(data.qpos.copy()), rows['qvel'].append(data.qvel.copy()), rows['actions'].append(a)
            data.ctrl[:] = a
            mujoco.mj_step(model, data, nstep=5)
    return {k: np.asarray(v) for k, v in rows.items()}


def c_mujoco_steps(model: mujoco.MjModel, qpos, qvel, actions, substeps: int = 5) -> np.ndarray:
    """qpos after one env step (ctrl = a, `substeps` mj_step) from each state, in C MuJoCo."""
    data = mujoco.MjData(model)
    out = np.zeros_like(qpos)
    for i in range(len(qpos)):
        data.qpos[:], data.qvel[:], data.ctrl[:] = qpos[i], qvel[i], actions[i]
        mujoco.mj_step(model, data, nstep=substeps)
        out[i] = data.qpos
    return out


def islands_off(model: mujoco.MjModel, ls_iterations: int | None = None,
                iterations: int | None = None) -> mujoco.MjModel:
    """A copy of model with constraint islands off (MJX solves the whole system at once), and the
    solver's line search and iterations capped where given."""
    model = copy.copy(model)
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_ISLAND
    if ls_iterations is not None:
        model.opt.ls_iterations = ls_iterations
    if iterations is not None:
        model.opt.iterations = iterations
    return model


def solver_census(model: mujoco.MjModel, qpos, qvel, actions, substeps: int = 5) -> dict[str, np.ndarray]:
    """Per state, over one env step in C MuJoCo with islands off: the most solver iterations of a
    substep (`iterations`), the most line-search evaluations of one iteration (`ls_evals`) and the
    qpos the step reaches (`qpos`). Under `vmap` MJX runs every lane for the slowest lane's count,
    so a cap at or above these counts cuts no iteration of these states."""
    model = islands_off(model)
    data, n_solver = mujoco.MjData(model), mujoco.mjNSOLVER
    out = {'iterations': np.zeros(len(qpos), int), 'ls_evals': np.zeros(len(qpos), int), 'qpos': np.zeros_like(qpos)}
    for i in range(len(qpos)):
        data.qpos[:], data.qvel[:], data.ctrl[:] = qpos[i], qvel[i], actions[i]
        for _ in range(substeps):
            mujoco.mj_step(model, data)
            it = int(data.solver_niter[0])
            out['iterations'][i] = max(out['iterations'][i], it)
            if it:
                out['ls_evals'][i] = max(out['ls_evals'][i], int(data.solver.neval[:min(it, n_solver)].max()))
        out['qpos'][i] = data.qpos
    return out


def mjx_steps(env, qpos, qvel, actions, chunk: int = 256) -> np.ndarray:
    """qpos after one MJX env step from each state (one compile: rows padded to whole chunks)."""
    def one(q, v, a):
        return env.physics_step(env.make_data(q, v), a).qpos

    step, n = jax.jit(jax.vmap(one)), len(qpos)
    pad = -n % chunk
    arrays = [np.concatenate([x, np.repeat(x[-1:], pad, 0)]).astype(np.float32) for x in (qpos, qvel, actions)]
    return np.concatenate([np.asarray(step(*(x[i:i + chunk] for x in arrays))) for i in range(0, n + pad, chunk)])[:n]


def pushed_ball_rows(env_name: str, episodes: int, steps: int, seed: int) -> dict[str, np.ndarray]:
    """Navigate-recipe episodes whose 'dribbler' walks the packaged ant expert through the ball."""
    from hgr_mjx.experts import ant

    maze = env_name.split('-')[1]
    recipe = dataclasses.replace(recipes.get(f'antsoccer-{maze}-navigate'), episode_length=steps)
    env = make_env(recipe.env_name, terminate_at_goal=False)
    walk = ant.load_policy()

    def push(obs42, goal_xy):
        agent, ball = obs42[..., :2], obs42[..., BALL_QPOS:BALL_QPOS + 2]
        to_goal = soccer.dribble_goal(env, ball, goal_xy) - ball
        behind = ball + 0.5 * to_goal / (jnp.linalg.norm(to_goal, axis=-1, keepdims=True) + 1e-6)
        return walk(soccer.ant_observation(obs42), soccer.walk_direction(env, agent, behind))

    return collectors.collect(env, recipe, jax.random.PRNGKey(seed), episodes, chunk_steps=steps, policy=(walk, push))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--env', default='antsoccer-arena-v0', help='an antmaze or antsoccer env name')
    p.add_argument('--data', default=None, help="a dataset file of that env (OGBench's format)")
    p.add_argument('--pushed-episodes', type=int, default=8, help='antsoccer without --data: pushed-ball episodes')
    p.add_argument('--steps', type=int, default=500, help='rows per pushed-ball episode')
    p.add_argument('--flail-episodes', type=int, default=48, help='humanoidmaze without --data: flailing episodes')
    p.add_argument('--caps', type=int, nargs=2, default=None, metavar=('PAIRS', 'POINTS'),
                   help="the max_geom_pairs and max_contact_points to check (default: the env's own)")
    p.add_argument('--solver', type=int, nargs=2, default=None, metavar=('LS', 'ITERS'),
                   help="also cap the checked step's line-search steps and solver iterations (default: the env's own)")
    p.add_argument('--reference-pairs', type=int, default=32,
                   help='max_geom_pairs of the reference step (no point cap); at or above every pairs/ count')
    p.add_argument('--mjx-rows', type=int, default=1024,
                   help='states (evenly spaced, plus the most crowded) for the steps; 0: the C MuJoCo census only')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()

    env = make_env(args.env, terminate_at_goal=False)
    # the reference's solver: the env's own, or with --solver MuJoCo's limits (the checked step caps it)
    ref_solver = (dict(ls_iterations=None, solver_iterations=None) if args.solver else
                  dict(ls_iterations=env.ls_iterations, solver_iterations=env.solver_iterations))
    if args.caps:
        env = dataclasses.replace(env, max_geom_pairs=args.caps[0], max_contact_points=args.caps[1])
    if args.solver:
        env = dataclasses.replace(env, ls_iterations=args.solver[0], solver_iterations=args.solver[1])
    if args.data:
        stored = dataset.load_stored(args.data, obs_dim=env.observation_size)
        source = args.data
    elif args.env.startswith('antsoccer-'):
        stored = pushed_ball_rows(args.env, args.pushed_episodes, args.steps, args.seed)
        source = f'pushed-ball episodes ({args.pushed_episodes} x {args.steps})'
    elif args.env.startswith('humanoidmaze-'):
        stored = flail_rows(env, args.flail_episodes, args.steps, args.seed)
        source = f'flailing episodes ({args.flail_episodes} x {args.steps}, 2/3 next to walls)'
    else:
        p.error('--data is needed for this env')
    qpos, qvel, actions = (np.asarray(stored[k], np.float64) for k in ('qpos', 'qvel', 'actions'))
    uncapped = dataclasses.replace(env, max_geom_pairs=args.reference_pairs, max_contact_points=None, **ref_solver)
    counts = contact_counts(uncapped.mj_model, qpos, qvel)
    census = group_census(uncapped.mj_model, qpos, qvel)
    caps = dict(max_geom_pairs=env.max_geom_pairs, max_contact_points=env.max_contact_points,
                ls_iterations=env.ls_iterations, solver_iterations=env.solver_iterations)
    census_row = dict(env=args.env, source=source, rows=len(qpos), caps=caps,
                      contacts_max=int(counts['all'].max()), contacts_p99=int(np.percentile(counts['all'], 99)),
                      census_max={k: int(v.max()) for k, v in census.items()},
                      census_p99={k: float(np.percentile(v, 99)) for k, v in census.items()},
                      histogram={int(k): int(v) for k, v in zip(*np.unique(counts['all'], return_counts=True))})
    ogbench = dataclasses.replace(env, max_geom_pairs=None, max_contact_points=None, ls_iterations=None,
                                  solver_iterations=None).mj_model  # MuJoCo's own solver limits, as OGBench's
    if args.solver:  # in C MuJoCo, islands off: how many iterations the states need, and the caps' error
        need = solver_census(ogbench, qpos, qvel, actions)
        gap_c = np.abs(c_mujoco_steps(islands_off(ogbench, *args.solver), qpos, qvel, actions) - need['qpos']).max(1)
        census_row['c_solver'] = dict(
            iterations_max=int(need['iterations'].max()), iterations_p99=float(np.percentile(need['iterations'], 99)),
            iterations_median=float(np.median(need['iterations'])), ls_evals_max=int(need['ls_evals'].max()),
            ls_evals_p99=float(np.percentile(need['ls_evals'], 99)),
            capped_vs_full_max=float(gap_c.max()), capped_vs_full_p99=float(np.percentile(gap_c, 99)),
            capped_vs_full_median=float(np.median(gap_c)))
    if args.mjx_rows == 0:
        return _write(args, census_row, ['env', 'rows', 'contacts_max', 'contacts_p99'])
    pick = np.linspace(0, len(qpos) - 1, min(args.mjx_rows, len(qpos))).astype(int)
    for k in ('all', 'ball', 'ball_wall'):  # the most crowded states of each kind too
        pick = np.union1d(pick, np.flatnonzero(counts[k] == counts[k].max())[:128])
    for v in census.values():
        pick = np.union1d(pick, np.flatnonzero(v == v.max())[:32])
    ref = c_mujoco_steps(ogbench, qpos[pick], qvel[pick], actions[pick])
    capped = mjx_steps(env, qpos[pick], qvel[pick], actions[pick])
    full = mjx_steps(uncapped, qpos[pick], qvel[pick], actions[pick])
    touching = (counts['ant_ball'][pick] + counts['ball_wall'][pick]) > 0  # the ball's contacts (antsoccer)
    gap = np.abs(capped - full).max(1)
    row = dict(census_row, ball_contacts_max=int(counts['ball'].max()),
               rows_ant_ball=int((counts['ant_ball'] > 0).sum()), rows_ball_wall=int((counts['ball_wall'] > 0).sum()),
               reference=dict(max_geom_pairs=args.reference_pairs, max_contact_points=None, **ref_solver),
               mjx_rows=len(pick), mjx_rows_touching_ball=int(touching.sum()),
               caps_vs_uncapped_max=float(gap.max()),
               caps_vs_uncapped_max_touching_ball=float(gap[touching].max()) if touching.any() else None,
               capped_vs_c_mujoco_median=float(np.median(np.abs(capped - ref).max(1))),
               uncapped_vs_c_mujoco_median=float(np.median(np.abs(full - ref).max(1))),
               capped_vs_c_mujoco_max=float(np.abs(capped - ref).max()),
               uncapped_vs_c_mujoco_max=float(np.abs(full - ref).max()))
    _write(args, row, ['env', 'rows', 'contacts_max', 'ball_contacts_max', 'rows_ant_ball', 'rows_ball_wall',
                       'caps_vs_uncapped_max', 'capped_vs_c_mujoco_median', 'uncapped_vs_c_mujoco_median'])


def _write(args, row: dict, columns: list[str]) -> None:
    print(row, flush=True)
    tag = f'_ls{args.solver[0]}_it{args.solver[1]}' if args.solver else ''
    path = write_result(f'contact_caps_{args.env.removesuffix("-v0")}{tag}', [row], out_dir=args.out)
    print(f'\nwrote {path}\n')
    print_table([row], columns)


if __name__ == '__main__':
    main()

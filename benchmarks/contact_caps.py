"""Are MJX's contact caps exact on an ant env's states? Contact counts in C MuJoCo, and the step with and without caps.

MJX keeps, per collision function, the `max_geom_pairs` nearest candidate pairs (planes exempt)
and, per condim class, the `max_contact_points` most penetrating contacts. Where a state has fewer
contacts than the cap, the cap changes nothing. For each state (a dataset's rows):
  1. C MuJoCo on the uncapped model (`mj_forward`) counts its contacts: all, the ball's condim-6
     ones (AntSoccer), ant-ball and ball-wall ones;
  2. from --mjx-rows of the states (evenly spaced, plus the most crowded), one MJX env step at
     hgr_mjx's caps is compared with one at 32 pairs and no point cap (the same solver caps), and
     both with C MuJoCo's step on OGBench's model, solver limits included (max |qpos difference|).

States come from a dataset file (--data, OGBench's format) or, for AntSoccer before its dribbling
expert exists, from pushed-ball episodes (--pushed-episodes): the collector's navigate recipe with
the packaged ant expert walking to the ball and then *through* it toward the goal (the direction
to a point 0.5 m behind the ball), which drives it along the floor and into walls. That pusher is
a stand-in for states with contacts, not a dataset recipe.

  python -m benchmarks.contact_caps --env antsoccer-arena-v0 --pushed-episodes 8 --steps 500
  python -m benchmarks.contact_caps --env antsoccer-medium-v0 --data runs/datasets/antsoccer-medium-navigate-v0.npz
"""

from __future__ import annotations

import argparse
import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from hgr_mjx import tasks
from hgr_mjx.data import collect, dataset, recipes, soccer
from hgr_mjx.envs import mjcf
from hgr_mjx.envs.antsoccer import BALL_QPOS
from hgr_mjx.records import print_table, write_result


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


def c_mujoco_steps(model: mujoco.MjModel, qpos, qvel, actions, substeps: int = 5) -> np.ndarray:
    """qpos after one env step (ctrl = a, `substeps` mj_step) from each state, in C MuJoCo."""
    data = mujoco.MjData(model)
    out = np.zeros_like(qpos)
    for i in range(len(qpos)):
        data.qpos[:], data.qvel[:], data.ctrl[:] = qpos[i], qvel[i], actions[i]
        mujoco.mj_step(model, data, nstep=substeps)
        out[i] = data.qpos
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
    env = tasks.make_env(recipe.env_name, terminate_at_goal=False)
    walk = ant.load_policy()

    def push(obs42, goal_xy):
        agent, ball = obs42[..., :2], obs42[..., BALL_QPOS:BALL_QPOS + 2]
        to_goal = soccer.dribble_goal(env, ball, goal_xy) - ball
        behind = ball + 0.5 * to_goal / (jnp.linalg.norm(to_goal, axis=-1, keepdims=True) + 1e-6)
        return walk(soccer.ant_observation(obs42), soccer.walk_direction(env, agent, behind))

    return collect.collect(env, recipe, jax.random.PRNGKey(seed), episodes, chunk_steps=steps, policy=(walk, push))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--env', default='antsoccer-arena-v0', help='an antmaze or antsoccer env name')
    p.add_argument('--data', default=None, help="a dataset file of that env (OGBench's format)")
    p.add_argument('--pushed-episodes', type=int, default=8, help='antsoccer without --data: pushed-ball episodes')
    p.add_argument('--steps', type=int, default=500, help='rows per pushed-ball episode')
    p.add_argument('--mjx-rows', type=int, default=1024, help='states (evenly spaced, plus the most crowded) for the steps')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()

    env = tasks.make_env(args.env, terminate_at_goal=False)
    if args.data:
        stored = dataset.load_stored(args.data, obs_dim=env.observation_size)
        source = args.data
    elif args.env.startswith('antsoccer-'):
        stored = pushed_ball_rows(args.env, args.pushed_episodes, args.steps, args.seed)
        source = f'pushed-ball episodes ({args.pushed_episodes} x {args.steps})'
    else:
        p.error('--data is needed for this env')
    qpos, qvel, actions = (np.asarray(stored[k], np.float64) for k in ('qpos', 'qvel', 'actions'))
    uncapped = dataclasses.replace(env, max_geom_pairs=32, max_contact_points=None)
    counts = contact_counts(uncapped.mj_model, qpos, qvel)
    pick = np.linspace(0, len(qpos) - 1, min(args.mjx_rows, len(qpos))).astype(int)
    for k in ('all', 'ball', 'ball_wall'):  # the most crowded states of each kind too
        pick = np.union1d(pick, np.flatnonzero(counts[k] == counts[k].max())[:128])
    ogbench = dataclasses.replace(env, max_geom_pairs=None, max_contact_points=None, ls_iterations=None,
                                  solver_iterations=None).mj_model  # MuJoCo's own solver limits, as OGBench's
    ref = c_mujoco_steps(ogbench, qpos[pick], qvel[pick], actions[pick])
    capped = mjx_steps(env, qpos[pick], qvel[pick], actions[pick])
    full = mjx_steps(uncapped, qpos[pick], qvel[pick], actions[pick])
    touching = (counts['ant_ball'][pick] + counts['ball_wall'][pick]) > 0
    gap = np.abs(capped - full).max(1)
    row = dict(env=args.env, source=source, rows=len(qpos),
               caps=dict(max_geom_pairs=env.max_geom_pairs, max_contact_points=env.max_contact_points,
                         ls_iterations=env.ls_iterations, solver_iterations=env.solver_iterations),
               contacts_max=int(counts['all'].max()), contacts_p99=int(np.percentile(counts['all'], 99)),
               ball_contacts_max=int(counts['ball'].max()),
               rows_ant_ball=int((counts['ant_ball'] > 0).sum()), rows_ball_wall=int((counts['ball_wall'] > 0).sum()),
               histogram={int(k): int(v) for k, v in zip(*np.unique(counts['all'], return_counts=True))},
               mjx_rows=len(pick), mjx_rows_touching_ball=int(touching.sum()),
               caps_vs_uncapped_max=float(gap.max()),
               caps_vs_uncapped_max_touching_ball=float(gap[touching].max()) if touching.any() else None,
               capped_vs_c_mujoco_median=float(np.median(np.abs(capped - ref).max(1))),
               uncapped_vs_c_mujoco_median=float(np.median(np.abs(full - ref).max(1))),
               capped_vs_c_mujoco_max=float(np.abs(capped - ref).max()),
               uncapped_vs_c_mujoco_max=float(np.abs(full - ref).max()))
    print(row, flush=True)
    name = f'contact_caps_{args.env.removesuffix("-v0")}'
    path = write_result(name, [row], out_dir=args.out)
    print(f'\nwrote {path}\n')
    print_table([row], ['env', 'rows', 'contacts_max', 'ball_contacts_max', 'rows_ant_ball', 'rows_ball_wall',
                        'caps_vs_uncapped_max', 'capped_vs_c_mujoco_median', 'uncapped_vs_c_mujoco_median'])


if __name__ == '__main__':
    main()

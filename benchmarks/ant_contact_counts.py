"""How many contacts the ant has at once in a dataset's states (C MuJoCo, no caps).

MJX's `max_contact_points` keeps the K most penetrating contacts of a step. When a state has at
most K contacts, the cap changes nothing, so the largest count over a dataset's states says which
K is exact for that data. Each row of the dataset is put into C MuJoCo's uncapped antmaze model
(`mj_forward`) and its `ncon` (contacts within the geoms' margin) is counted, walls apart. Then,
from --mjx-rows of those states and their actions, one MJX env step under each --points cap, and
under 16 points with each --pairs budget of candidate pairs per collision function, and under
each --combined points:pairs cap, is compared with the step under 32 points and 32 pairs
(max |Δ(qpos, qvel)|).

  python -m benchmarks.ant_contact_counts --data runs/datasets/antmaze-large-navigate-v0.npz --points 16 8 --pairs 16 \
      --combined 8:16 8:12
"""

from __future__ import annotations

import argparse
import json
import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from benchmarks.common import int_pairs, print_table, write_result
from hgr_mjx import tasks
from hgr_mjx.data import dataset
from hgr_mjx.envs import mjcf
from hgr_mjx.envs.antmaze import AntMaze


def contact_counts(model: mujoco.MjModel, observations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(contacts, contacts with a maze wall) for each (qpos ‖ qvel) row."""
    data = mujoco.MjData(model)
    wall = np.array([model.geom(g).name.startswith(mjcf.WALL_GEOM_PREFIX) for g in range(model.ngeom)])
    total, walls = np.zeros(len(observations), int), np.zeros(len(observations), int)
    for i, row in enumerate(observations):
        data.qpos[:], data.qvel[:] = row[:model.nq], row[model.nq:model.nq + model.nv]
        mujoco.mj_forward(model, data)
        geoms = np.array([c.geom for c in data.contact[:data.ncon]], int).reshape(-1, 2)
        total[i], walls[i] = data.ncon, int(wall[geoms].any(1).sum())
    return total, walls


def mjx_steps(maze: str, points: int, obs: np.ndarray, actions: np.ndarray, pairs: int = 32,
              chunk: int = 512) -> np.ndarray:
    """(qpos ‖ qvel) after one MJX env step capped at `points` contacts and `pairs` candidate pairs
    from each row (one compile: the rows are padded to whole chunks)."""
    env = AntMaze(maze, max_contact_points=points, max_geom_pairs=pairs)
    nq = env.mj_model.nq

    def one(o, a):
        data = env.physics_step(env.make_data(o[:nq], o[nq:]), a)
        return jnp.concatenate([data.qpos, data.qvel])

    step, n = jax.jit(jax.vmap(one)), len(obs)
    pad = -n % chunk
    obs, actions = (np.concatenate([x, np.repeat(x[-1:], pad, 0)]).astype(np.float32) for x in (obs, actions))
    return np.concatenate([np.asarray(step(obs[i:i + chunk], actions[i:i + chunk]))
                           for i in range(0, n + pad, chunk)])[:n]


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--data', nargs='+', required=True, help='antmaze dataset .npz files (OGBench format)')
    p.add_argument('--max-rows', type=int, default=None, help='count only the first N rows of each file')
    p.add_argument('--points', type=int, nargs='*', default=[16], help='contact-point caps to compare with 32')
    p.add_argument('--pairs', type=int, nargs='*', default=[],
                   help='candidate-pair budgets (at 16 points) to compare with 32 pairs and 32 points')
    p.add_argument('--combined', nargs='*', default=[], metavar='POINTS:PAIRS',
                   help='contact-point caps with candidate-pair budgets, compared with 32 points and 32 pairs')
    p.add_argument('--mjx-rows', type=int, default=2048, help='rows (evenly spaced) for the MJX step comparison')
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()
    # Twice on the CPU (jax 0.10.2) a run hung at its second file: the main thread waited on a
    # step's result while every XLA thread sat idle. XLA reads this when its backend starts.
    os.environ['XLA_FLAGS'] = (os.environ.get('XLA_FLAGS', '') + ' --xla_cpu_multi_thread_eigen=false').strip()
    combined = int_pairs(p, args.combined, '--combined', 'POINTS:PAIRS')
    caps = ([(k, 32, f'step_gap_{k}_vs_32') for k in args.points]  # (points, pairs, result key)
            + [(16, k, f'step_gap_16pts_{k}pairs_vs_32') for k in args.pairs]
            + [(k, n, f'step_gap_{k}pts_{n}pairs_vs_32') for k, n in combined])

    rows = []
    for path in args.data:
        name = os.path.basename(path).removesuffix('.npz')
        try:
            recipe = tasks.dataset_recipe(name.removesuffix('-val'))
        except ValueError as e:
            p.error(f'{path}: {e}')
        if not recipe.env_name.startswith('antmaze-'):
            p.error(f'{path}: not an antmaze dataset ({recipe.env_name})')
        maze = recipe.maze_type
        model = mjcf.antmaze_model(maze)
        stored = dataset.load_stored(path, obs_dim=model.nq + model.nv)
        obs, actions = stored['observations'][:args.max_rows], stored['actions'][:args.max_rows]
        total, walls = contact_counts(model, obs)
        pick = np.linspace(0, len(obs) - 1, min(args.mjx_rows, len(obs))).astype(int)
        pick = np.union1d(pick, np.flatnonzero(total == total.max())[:256])  # the most crowded states too
        ref = mjx_steps(maze, 32, obs[pick], actions[pick])
        gaps = {key: float(np.abs(mjx_steps(maze, k, obs[pick], actions[pick], pairs=n) - ref).max())
                for k, n, key in caps}
        sidecar = path.removesuffix('.npz') + '.json'  # written by `python -m hgr_mjx.data generate`
        made = json.load(open(sidecar)) if os.path.exists(sidecar) else {}
        rows.append(dict(dataset=name, generated={k: made.get(k) for k in ('num_train_episodes', 'seed', 'device')},
                         rows=len(obs), mean=round(float(total.mean()), 2),
                         p99=int(np.percentile(total, 99)), max=int(total.max()),
                         max_wall_contacts=int(walls.max()), rows_touching_walls=round(float((walls > 0).mean()), 4),
                         histogram={int(k): int(v) for k, v in zip(*np.unique(total, return_counts=True))},
                         mjx_rows=len(pick), **gaps))
        print(rows[-1], flush=True)
    write_result('ant_contact_counts', rows, out_dir=args.out)
    print_table(rows, ['dataset', 'rows', 'mean', 'p99', 'max', 'max_wall_contacts', 'rows_touching_walls', 'mjx_rows',
                       *(key for _, _, key in caps)])


if __name__ == '__main__':
    main()

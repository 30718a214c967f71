"""What the ant's solver caps and contact-point cap cost in accuracy and buy in speed (antmaze-medium).

For each (line-search steps, Newton iterations, contact points[, candidate pairs per collision
function, 32 unless given]) cap: from the 150 states of a C
MuJoCo rollout beside a wall (OGBench's own env when `ogbench` is installed, else C MuJoCo on
hgr_mjx's model, which is OGBench's), one MJX env step is compared with the rollout's next state
(parity) and with the uncapped MJX step (what the cap changes); then env steps/s of
`env_throughput`'s rollout (random actions, vmapped, jitted) at --batch. Uncapped is MuJoCo's
50 and 100 and all 121 contacts of the 32 kept pairs per collision function ("none");
hgr_mjx's default is 4:4:8:16.

  python -m benchmarks.ant_solver_caps --batch 64 --caps 50:100:none 8:100:none 4:4:none 4:4:32 4:4:16 4:4:16:16
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from benchmarks.common import compile_seconds, print_table, timed, write_result
from benchmarks.env_throughput import make_rollout
from hgr_mjx.envs import mjcf
from hgr_mjx.envs.antmaze import SUBSTEPS, AntMaze

UNCAPPED = '50:100:none'


def wall_rollout(steps: int = 150, seed: int = 0) -> tuple[np.ndarray, ...]:
    """(qpos, qvel, action, next qpos, wall contact after the step) of a C MuJoCo rollout that
    starts 0.8 m from a wall face (the legs reach it); tests/test_antmaze_parity.py replays it too."""
    try:
        import gymnasium
        import ogbench.locomaze  # noqa: F401

        ref = gymnasium.make('antmaze-medium-v0').unwrapped
        ref.reset(seed=0)
        model, data, source = ref.model, ref.data, 'ogbench'
        step = ref.step
    except ImportError:
        model = mjcf.antmaze_model('medium')
        data, source = mujoco.MjData(model), 'mujoco'

        def step(a):
            data.ctrl[:] = a
            mujoco.mj_step(model, data, nstep=SUBSTEPS)
    q = np.array(model.qpos0, float)
    q[:2] = [0.0, -1.2]
    data.qpos[:], data.qvel[:] = q, 0.0
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(steps):
        a = rng.uniform(-1, 1, 8)
        qp, qv = data.qpos.copy(), data.qvel.copy()
        step(a)
        names = {model.geom(g).name for c in data.contact[:data.ncon] for g in c.geom}
        rows.append((qp, qv, a, data.qpos.copy(), any(n.startswith(mjcf.WALL_GEOM_PREFIX) for n in names)))
    print(f'wall rollout from {source}')
    return tuple(np.stack(x) for x in zip(*rows))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--batch', type=int, default=64)
    p.add_argument('--steps', type=int, default=20, help='env steps per timed rollout')
    p.add_argument('--caps', nargs='+',
                   default=['8:100:none', '8:4:none', '4:4:none', '4:2:none', '2:2:none', '4:4:32', '4:4:16'],
                   help='line-search steps:Newton iterations:contact points[:candidate pairs] (none: all; pairs '
                        'default to 32); 50:100:none runs first')
    p.add_argument('--untimed-reference', action='store_true',
                   help='compute the uncapped reference step but do not time it (it is slow at large batches)')
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()

    qpos, qvel, actions, nxt, _ = wall_rollout()
    states = tuple(jnp.asarray(x, jnp.float32) for x in (qpos, qvel, actions))
    rows, uncapped = [], None
    for cap in [UNCAPPED] + [c for c in args.caps if c != UNCAPPED]:
        ls, it, points, pairs = (None if x == 'none' else int(x) for x in (cap + ':32').split(':')[:4])
        env = AntMaze('medium', terminate_at_goal=False, ls_iterations=ls, solver_iterations=it,
                      max_contact_points=points, max_geom_pairs=pairs)
        one_step = jax.jit(jax.vmap(lambda q, v, a, e=env: e.physics_step(e.make_data(q, v), a).qpos))
        got = np.asarray(one_step(*states))
        uncapped = got if uncapped is None else uncapped
        err, moved = np.abs(got - nxt).max(1), np.abs(got - uncapped).max(1)
        if cap == UNCAPPED and args.untimed_reference:
            continue
        compiled, c_s = compile_seconds(make_rollout(env, args.batch, args.steps), jax.random.PRNGKey(0))
        timed(compiled, jax.random.PRNGKey(0))  # warm-up
        _, seconds = timed(compiled, jax.random.PRNGKey(1))
        rows.append(dict(ls_iterations=ls, solver_iterations=it, max_contact_points=points, max_geom_pairs=pairs,
                         batch=args.batch, parity_median=float(np.median(err)), parity_max=float(err.max()),
                         vs_uncapped_median=float(np.median(moved)), vs_uncapped_max=float(moved.max()),
                         env_steps_per_s=round(args.batch * args.steps / seconds, 1), compile_s=round(c_s, 1)))
        print(rows[-1], flush=True)
        write_result('ant_solver_caps', rows, out_dir=args.out)  # keep what is done if killed
    print_table(rows, ['ls_iterations', 'solver_iterations', 'max_contact_points', 'max_geom_pairs', 'batch',
                       'parity_median', 'parity_max', 'vs_uncapped_max', 'env_steps_per_s', 'compile_s'])


if __name__ == '__main__':
    main()

"""Scaling over the devices of one host (or several, with --distributed): seeds and episodes.

For each device count n in --device-counts, in the same process on the same machine:
  * train: `pipeline.run` vmapped over --seeds seeds (training, then the batched evaluation of
    every point), the seeds split over a (seed, episode) mesh of n devices;
  * eval: one policy, 5 tasks x --episodes episodes, the episodes split over n devices.
Scaling efficiency = (t_1 / t_n) / n against the first count (1 by default). Compile times are
reported apart. Writes benchmarks/results/scaling_<device>.json.

  python -m benchmarks.scaling --device-counts 1 4 --seeds 8 --steps 1000000 --episodes 10000
"""

from __future__ import annotations

import argparse

import jax

from hgr_mjx import pipeline, sharding, study
from hgr_mjx.records import compile_seconds, print_table, timed, write_result
from hgr_mjx.runtime import enable_compilation_cache


def time_train(spec, env, ds, rc, seeds: int, n: int) -> tuple[float, float]:
    """(compile s, wall s) of `seeds` full runs on an n-device mesh."""
    _, c_s, wall = study.run_seeds(spec, env, ds, rc, seeds, 0, sharding.make_mesh(seeds, n))
    return c_s, wall


def time_eval(spec, env, params, episodes: int, n: int) -> tuple[float, float, float]:
    """(compile s, wall s, success) of 5 tasks x `episodes` with the episodes split over n devices."""
    mesh = sharding.make_mesh(1, n)
    with jax.set_mesh(mesh):
        p = sharding.replicate(params, mesh)
        fn = jax.jit(lambda q, k: pipeline.evaluate_point(env, spec, q, k, 0, episodes))
        compiled, c_s = compile_seconds(fn, p, jax.random.PRNGKey(1))
        res, wall = timed(compiled, p, jax.random.PRNGKey(1))
    return c_s, wall, float(res.success.mean())


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--task', default='pointmaze-medium-navigate', help='task (default %(default)s)')
    p.add_argument('--agent', default='hiql', help='agent (default %(default)s)')
    p.add_argument('--device-counts', nargs='+', type=int, default=[1, jax.device_count()],
                   help='device counts to time; the first is the baseline (default: 1 and all)')
    p.add_argument('--seeds', type=int, default=8, help='seeds of the training timing')
    p.add_argument('--steps', type=int, default=1_000_000, help='training steps of the training timing')
    p.add_argument('--eval-interval', type=int, default=100_000, help='steps between evaluation points')
    p.add_argument('--episodes', type=int, default=10_000, help='evaluation episodes per task (eval timing)')
    p.add_argument('--compute-dtype', default='bfloat16', choices=('float32', 'bfloat16'),
                   help="activations' dtype (default %(default)s)")
    p.add_argument('--agent-override', action='append', default=[], metavar='KEY=VALUE',
                   help='agent config override (repeatable; small CPU checks)')
    p.add_argument('--max-episode-steps', type=int, default=None, help='evaluation episode limit (CPU checks only)')
    p.add_argument('--skip-train', action='store_true', help='time the evaluation only')
    p.add_argument('--distributed', action='store_true', help='jax.distributed.initialize() first (several hosts)')
    p.add_argument('--out', default=None, help='results directory (default benchmarks/results)')
    args = p.parse_args()
    sharding.initialize_distributed(args.distributed)
    enable_compilation_cache()
    task, env, ds, _ = study.load(args.task, args.max_episode_steps)
    spec = study.agent_spec(task, args.agent, dict(compute_dtype=args.compute_dtype,
                                                   **study.key_values(args.agent_override)))
    rc = pipeline.RunConfig(steps=args.steps, eval_interval=args.eval_interval,
                            chunk_steps=min(args.eval_interval, 10_000), report_steps=(args.steps,))
    state = pipeline.initial_state(pipeline.seed_keys(0, 1), spec, ds.obs_dim, ds.action_dim)
    params = jax.tree_util.tree_map(lambda x: x[0], state.params)
    rows = []
    for n in args.device_counts:
        row = dict(devices=n, seeds=args.seeds, steps=args.steps, episodes_per_task=args.episodes)
        if not args.skip_train:
            row['train_compile_s'], row['train_wall_s'] = (round(x, 2) for x in time_train(spec, env, ds, rc,
                                                                                          args.seeds, n))
        c_s, wall, success = time_eval(spec, env, params, args.episodes, n)
        row.update(eval_compile_s=round(c_s, 2), eval_wall_s=round(wall, 2), eval_success=success)
        base = rows[0] if rows else row
        for what in ('train', 'eval'):
            if f'{what}_wall_s' in row:
                speedup = base[f'{what}_wall_s'] / row[f'{what}_wall_s']
                row[f'{what}_efficiency'] = round(speedup * base['devices'] / n, 3)
        rows.append(row)
        print(row, flush=True)
        write_result('scaling', rows, extra=dict(task=args.task, agent=args.agent, compute_dtype=args.compute_dtype,
                                                 device_count=jax.device_count()), out_dir=args.out)
    print()
    print_table(rows, [k for k in rows[0]])


if __name__ == '__main__':
    main()

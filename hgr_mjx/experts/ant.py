"""The ant locomotion expert: train (`python -m hgr_mjx.experts.ant`), save, load, measure.

OGBench records its AntMaze datasets with a direction-following ant whose checkpoint cannot be
downloaded here, so hgr_mjx trains its own with `experts.ppo` on `envs.ant_direction.AntDirection`
(OGBench's online-ant-xy recipe), thousands of MJX ants side by side. The policy is saved with
orbax into `--out` (default: `hgr_mjx/experts/ant/` inside the package) beside `expert.json`:
the config, the training curve, the wall time and the measured quality (mean speed along the
commanded direction, healthy fraction). `--max-minutes` ends training at a time budget (then it
measures and saves as usual). `--keep-train-state` also saves what `--resume DIR` needs to
continue training (both networks and the optimiser state, 2.5 MB; the package ships the policy only).

Contract (OGBench's ant expert): input = the AntMaze observation without xy (27) || a unit
direction (2), output = 8 actions in [-1, 1], deterministic. `load_policy()` returns
act(obs_29, direction) for AntMaze observations (qpos || qvel), batched over leading axes.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

import jax
import jax.numpy as jnp

from hgr_mjx.envs.ant_direction import AntDirection, expert_observation
from hgr_mjx.experts import ppo
from hgr_mjx.files import write_json

PACKAGE_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'ant')
OBS_SIZE, ACTION_SIZE = 29, 8


def save(out_dir: str, params, obs_norm: ppo.ObsNorm, meta: dict, train_state: ppo.TrainState | None = None) -> None:
    """The policy (orbax) and `expert.json` (config, curve, quality) into out_dir; with train_state,
    also what `--resume` needs (both networks, the optimiser state, the step count) under train_state/."""
    import orbax.checkpoint as ocp

    os.makedirs(out_dir, exist_ok=True)
    root = os.path.abspath(out_dir)
    ckpt = ocp.StandardCheckpointer()
    ckpt.save(os.path.join(root, 'policy'), dict(policy=params['policy'], obs_norm=obs_norm), force=True)
    if train_state is not None:
        ckpt.save(os.path.join(root, 'train_state'), _resumable(train_state), force=True)
    ckpt.wait_until_finished()
    write_json(os.path.join(out_dir, 'expert.json'), meta)


def _resumable(state: ppo.TrainState) -> dict:
    return dict(params=state.params, opt_state=state.opt_state, obs_norm=state.obs_norm, env_steps=state.env_steps)


def _restore_train_state(path: str, fresh: ppo.TrainState) -> ppo.TrainState:
    """`fresh` (new environments and key) with the networks, optimiser and statistics saved in path."""
    import orbax.checkpoint as ocp

    where = os.path.join(os.path.abspath(path), 'train_state')
    if not os.path.isdir(where):
        raise FileNotFoundError(f'no train state to resume at {where} (saved by `python -m hgr_mjx.experts.ant '
                                f'--keep-train-state`; the package ships the policy only)')
    saved = ocp.StandardCheckpointer().restore(where, _resumable(fresh))
    return fresh.replace(**saved)


def _load_config(path: str) -> tuple[ppo.Config, dict]:
    meta_path = os.path.join(path, 'expert.json')
    if not os.path.exists(meta_path):
        raise FileNotFoundError(f'no ant expert at {path}: train one with `python -m hgr_mjx.experts.ant`')
    with open(meta_path) as f:
        meta = json.load(f)
    return ppo.Config(**{k: tuple(v) if isinstance(v, list) else v for k, v in meta['config'].items()}), meta


def load_policy(path: str = PACKAGE_DIR):
    """act(obs_29, direction) -> action of a saved expert; FileNotFoundError if none is saved there."""
    import orbax.checkpoint as ocp

    cfg, _ = _load_config(path)
    policy = ppo.Policy(cfg.policy_hidden, ACTION_SIZE)
    like = dict(policy=policy.init(jax.random.PRNGKey(0), jnp.zeros((1, OBS_SIZE))), obs_norm=ppo.ObsNorm.init(OBS_SIZE))
    saved = ocp.StandardCheckpointer().restore(os.path.join(os.path.abspath(path), 'policy'), like)

    def act(obs29: jax.Array, direction: jax.Array) -> jax.Array:
        x = expert_observation(obs29, direction)
        return ppo.deterministic_action(dict(policy=saved['policy']), saved['obs_norm'], x, cfg, ACTION_SIZE)

    return act


def measure(env: AntDirection, act_fn, key: jax.Array, num_envs: int = 128, steps: int = 1000) -> dict:
    """Deterministic rollouts on the training env: mean speed along the commanded direction (m/s)
    over healthy steps, and the fraction of the `steps` the torso stays healthy."""

    @jax.jit
    def rollout(k):
        state = jax.vmap(env.reset)(jax.random.split(k, num_envs))

        def body(carry, _):
            s, alive = carry
            s = jax.vmap(env.step)(s, act_fn(s.obs))
            alive = alive * (1.0 - s.done)
            return (s, alive), (s.metrics['speed_along_direction'] * alive, alive)

        _, (speed, alive) = jax.lax.scan(body, (state, jnp.ones(num_envs)), None, length=steps)
        return speed.sum() / jnp.maximum(alive.sum(), 1.0), alive.mean()

    speed, healthy = rollout(key)
    return dict(mean_speed_along_direction=float(speed), healthy_fraction=float(healthy), episodes=num_envs,
                steps=steps)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='python -m hgr_mjx.experts.ant', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--env-steps', type=int, default=100_000_000, help='environment steps to train for')
    for f in dataclasses.fields(ppo.Config):
        if f.type in ('int', 'float', int, float):
            p.add_argument(f'--{f.name.replace("_", "-")}', type=type(f.default), default=f.default,
                           help=f'PPO {f.name} (default %(default)s)')
    p.add_argument('--max-minutes', type=float, default=None,
                   help='end training after this much wall time (compile excluded), then measure and save')
    p.add_argument('--resume', default=None,
                   help='a saved expert directory to continue training from; its PPO config replaces the flags')
    p.add_argument('--log-every', type=int, default=20, help='iterations between progress lines')
    p.add_argument('--measure-envs', type=int, default=128, help='episodes of the final quality measurement')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--out', default=PACKAGE_DIR, help='where the expert is saved (default: inside the package)')
    p.add_argument('--keep-train-state', action='store_true',
                   help='also save the train state (both networks, the optimiser) under OUT/train_state, for --resume')
    return p


def main(argv: list[str] | None = None) -> int:
    from hgr_mjx.records import git_revision
    from hgr_mjx.runtime import enable_compilation_cache, versions

    args = build_parser().parse_args(argv)
    enable_compilation_cache()
    env, key, curve = AntDirection(), jax.random.PRNGKey(args.seed), []
    if args.resume:
        cfg, prior = _load_config(args.resume)
        curve = list(prior.get('curve', []))
        key = jax.random.fold_in(key, int(prior.get('env_steps', 0)))  # new envs and noise, not a replay
        state = _restore_train_state(args.resume, ppo.init(key, env, cfg))
    else:
        cfg = ppo.Config(**{f.name: getattr(args, f.name) for f in dataclasses.fields(ppo.Config)
                            if hasattr(args, f.name)})
        state = ppo.init(key, env, cfg)
    t0 = time.time()
    step = jax.jit(lambda s: ppo.iteration(s, env, cfg), donate_argnums=0).lower(state).compile()
    compile_seconds = time.time() - t0
    per_iter = cfg.num_envs * cfg.unroll_length
    iters = max(1, args.env_steps // per_iter)
    steps_before, start = int(state.env_steps), time.time()
    budget = float('inf') if args.max_minutes is None else 60.0 * args.max_minutes
    for i in range(iters):
        state, m = step(state)
        env_steps = int(state.env_steps)  # waits for the iteration
        seconds = time.time() - start
        out_of_time = seconds >= budget
        if (i + 1) % args.log_every == 0 or i + 1 == iters or out_of_time:
            row = dict(iteration=i + 1, env_steps=env_steps, seconds=round(seconds, 1),
                       env_steps_per_second=round((env_steps - steps_before) / seconds),
                       **{k: round(float(v), 4) for k, v in m.items()})
            curve.append(row)
            print(row, flush=True)
        if out_of_time:
            print(f'stopping at the {args.max_minutes} min budget after {i + 1} of {iters} iterations', flush=True)
            break
    seconds = time.time() - start
    act = lambda obs: ppo.deterministic_action(state.params, state.obs_norm, obs, cfg, ACTION_SIZE)  # noqa: E731
    quality = measure(env, act, jax.random.PRNGKey(args.seed + 1), num_envs=args.measure_envs,
                      steps=cfg.episode_length)
    run_steps = int(state.env_steps) - steps_before
    rate = run_steps / max(seconds, 1e-9)
    save(args.out, state.params, state.obs_norm,
         dict(config=dataclasses.asdict(cfg), curve=curve, train_seconds=round(seconds, 1),
              compile_seconds=round(compile_seconds, 1), env_steps_this_run=run_steps,
              env_steps_per_second=round(rate), quality=quality,
              env_steps=int(state.env_steps), resumed_from_env_steps=steps_before if args.resume else None,
              git_revision=git_revision(), versions=versions(),
              command=' '.join(['python -m hgr_mjx.experts.ant'] + (argv if argv is not None else sys.argv[1:]))),
         train_state=state if args.keep_train_state else None)
    print(json.dumps(quality))
    print(f'saved the ant expert to {args.out} after {seconds / 60:.1f} min of training '
          f'({rate:,.0f} env steps/s, compile {compile_seconds:.0f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())

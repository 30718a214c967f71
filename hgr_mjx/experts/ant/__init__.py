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

import os

import jax
import jax.numpy as jnp

from hgr_mjx.experts.ant.env import AntDirection, expert_observation
from hgr_mjx.experts.learners import ppo
from hgr_mjx.experts import trainer
from hgr_mjx.runtime import use_cpu_xla_flags

PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))  # its policy/ and expert.json live here
OBS_SIZE, ACTION_SIZE = 29, 8
PROG = 'python -m hgr_mjx.experts.ant'
save = trainer.save


def load_policy(path: str = PACKAGE_DIR):
    """act(obs_29, direction) -> action of a saved expert; FileNotFoundError if none is saved there."""
    act = trainer.load_policy(path, OBS_SIZE, ACTION_SIZE, PROG, 'ant')
    return lambda obs29, direction: act(expert_observation(obs29, direction))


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


def build_parser():
    return trainer.build_parser(PROG, __doc__, PACKAGE_DIR, ppo.Config(), env_steps=100_000_000)


def main(argv: list[str] | None = None) -> int:
    use_cpu_xla_flags()  # before JAX starts its backends (runtime.CPU_XLA_FLAGS)
    return trainer.main(build_parser(), AntDirection(), measure, argv)


"""The AntSoccer dribbling expert: train (`python -m hgr_mjx.experts.antball`), save, load, measure.

OGBench records its AntSoccer datasets with two experts: the ant's locomotion expert
(`experts.ant`) to walk to the ball, and a dribbling expert, whose checkpoint cannot be
downloaded here. hgr_mjx trains its own with `experts.ppo` on `envs.ant_ball.AntBall` (OGBench's
online-antball recipe: 200-step episodes whose time-out is terminal, so PPO does not bootstrap
it). Files, sittings and flags are `experts.trainer`'s; the policy goes into `--out` (default:
`hgr_mjx/experts/antball/` inside the package).

Contract (OGBench's antball expert): input = [ob[2:15], ob[17:42], ball - agent xy, goal - ball xy]
(42) of an AntSoccer observation, output = 8 actions in [-1, 1], deterministic. `load_policy()`
returns act(obs_42, goal_xy) for AntSoccer observations (qpos || qvel), batched over leading axes.
Quality (`measure`): the fraction of 200-step deterministic episodes that bring the ball within
0.5 m of the goal, the ball's mean speed toward the goal, and the healthy fraction; `rollouts.png`
beside the policy draws a few of those episodes.
"""

from __future__ import annotations

import os

import jax
import jax.numpy as jnp
import numpy as np

from hgr_mjx.experts.antball.env import EPISODE_LENGTH, AntBall, expert_observation
from hgr_mjx.envs.locomaze.soccer import BALL_QPOS
from hgr_mjx.experts.learners import ppo
from hgr_mjx.experts import trainer
from hgr_mjx.runtime import use_cpu_xla_flags

PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))  # its policy/ and expert.json live here
OBS_SIZE, ACTION_SIZE = 42, 8
PROG = 'python -m hgr_mjx.experts.antball'
# OGBench's recipe: 200-step episodes, the time-out terminal. The rest are the ant expert's PPO settings.
DEFAULTS = ppo.Config(episode_length=EPISODE_LENGTH, bootstrap_timeouts=False)
save = trainer.save


def load_policy(path: str = PACKAGE_DIR):
    """act(obs_42, goal_xy) -> action of a saved expert; FileNotFoundError if none is saved there."""
    act = trainer.load_policy(path, OBS_SIZE, ACTION_SIZE, PROG, 'dribbling')
    return lambda obs42, goal_xy: act(expert_observation(obs42, goal_xy))


def measure(env: AntBall, act_fn, key: jax.Array, num_envs: int = 128, steps: int = EPISODE_LENGTH) -> dict:
    """Deterministic episodes on the training env: the fraction that bring the ball within 0.5 m of
    the goal at some step while healthy, the ball's mean speed toward the goal (m/s) over healthy
    steps, and the healthy fraction of the steps."""

    @jax.jit
    def rollout(k):
        state = jax.vmap(env.reset)(jax.random.split(k, num_envs))

        def body(carry, _):
            s, alive, reached = carry
            s = jax.vmap(env.step)(s, act_fn(s.obs))
            alive = alive * (1.0 - s.done)
            reached = jnp.maximum(reached, s.metrics['success'] * alive)
            return (s, alive, reached), (s.metrics['ball_speed_to_goal'] * alive, alive)

        ones = jnp.ones(num_envs)
        (_, _, reached), (speed, alive) = jax.lax.scan(body, (state, ones, 0 * ones), None, length=steps)
        return reached.mean(), speed.sum() / jnp.maximum(alive.sum(), 1.0), alive.mean()

    success, speed, healthy = rollout(key)
    return dict(success_fraction=float(success), mean_ball_speed_to_goal=float(speed), healthy_fraction=float(healthy),
                episodes=num_envs, steps=steps)


def picture(env: AntBall, act_fn, key: jax.Array, path: str, num_envs: int = 6) -> None:
    """`rollouts.png`: the ant's and the ball's paths in deterministic episodes, and their goals."""
    from hgr_mjx import plots

    @jax.jit
    def rollout(k):
        state = jax.vmap(env.reset)(jax.random.split(k, num_envs))

        def body(s, _):
            s = jax.vmap(env.step)(s, act_fn(s.obs))
            return s, s.pipeline_state.qpos

        _, qpos = jax.lax.scan(body, state, None, length=EPISODE_LENGTH)
        return jnp.concatenate([state.pipeline_state.qpos[None], qpos]), state.info['goal']

    qpos, goals = (np.asarray(x) for x in rollout(key))
    plots.plot_dribbles(path, qpos[..., :2], qpos[..., BALL_QPOS:BALL_QPOS + 2], goals,
                        f'dribbling expert, {num_envs} deterministic episodes of {EPISODE_LENGTH} steps')


def build_parser():
    return trainer.build_parser(PROG, __doc__, PACKAGE_DIR, DEFAULTS, env_steps=200_000_000)


def main(argv: list[str] | None = None) -> int:
    use_cpu_xla_flags()  # before JAX starts its backends (runtime.CPU_XLA_FLAGS)
    return trainer.main(build_parser(), AntBall(), measure, argv, picture=picture)


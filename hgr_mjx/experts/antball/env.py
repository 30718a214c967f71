"""The dribbling ant that OGBench's AntSoccer ball expert is trained on, as a Brax `Env`.

OGBench's `online-antball-v0` (`online_locomotion/ant_ball.py`):
  * the maze ant on an open floor plus the AntSoccer ball, dropped from 3 m; the same physics as
    `antsoccer` (ctrl = a, 5 RK4 substeps);
  * reset: the ant's reset noise on every qpos and qvel entry (the ball's too), then agent xy
    U(-1, 1)^2, ball xy U(-2, 2)^2, goal xy U(-12, 12)^2;
  * observation (42) = qpos[2:15] || ball z and quaternion || qvel (20) || ball - agent xy ||
    goal - ball xy: the input contract of the expert that dribbles in the AntSoccer datasets
    (`expert_observation`);
  * reward = 10 * (2.5 * decrease of the ball-goal distance + decrease of the agent-ball distance);
  * the episode ends when the torso height leaves [0.2, 1.0] (or the state is not finite).
Brax-style training adds the 200-step limit, which the recipe treats as terminal
(`ppo.Config.bootstrap_timeouts = False`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.envs.base import State
from mujoco import mjx

from hgr_mjx.envs.locomaze import mjcf
from hgr_mjx.experts.ant.env import HEALTHY_Z
from hgr_mjx.envs.locomaze.ant import ANT_LS_ITERATIONS, ANT_SOLVER_ITERATIONS, ant_physics_step, ant_reset_data
from hgr_mjx.envs.locomaze.soccer import BALL_QPOS
from hgr_mjx.experts.learners.online import OnlineEnv

AGENT_RANGE, BALL_RANGE, GOAL_RANGE = 1.0, 2.0, 12.0
SUCCESS_RADIUS = 0.5
EPISODE_LENGTH = 200


def expert_observation(obs42: jax.Array, goal_xy: jax.Array) -> jax.Array:
    """The dribbling expert's input from an AntSoccer observation (qpos || qvel) and the xy to
    dribble the ball to: [ob[2:15], ob[17:42], ball - agent, goal - ball] (OGBench's contract)."""
    agent, ball = obs42[..., :2], obs42[..., BALL_QPOS:BALL_QPOS + 2]
    return jnp.concatenate([obs42[..., 2:BALL_QPOS], obs42[..., BALL_QPOS + 2:], ball - agent, goal_xy - ball], axis=-1)


class AntBall(OnlineEnv):
    """Open-floor ant rewarded for dribbling the ball to a random goal."""

    def __init__(self, max_geom_pairs: int | None = 16, max_contact_points: int | None = 8,
                 ls_iterations: int | None = ANT_LS_ITERATIONS, solver_iterations: int | None = ANT_SOLVER_ITERATIONS):
        super().__init__(mjcf.ant_floor_model(max_geom_pairs, ls_iterations, solver_iterations, max_contact_points,
                                              ball=True))

    @property
    def observation_size(self) -> int:
        return 42

    def _obs(self, data: mjx.Data, goal: jax.Array) -> jax.Array:
        return expert_observation(jnp.concatenate([data.qpos, data.qvel]), goal)

    def reset(self, rng: jax.Array) -> State:
        k_reset, k_agent, k_ball, k_goal, k_next = jax.random.split(rng, 5)
        data = ant_reset_data(self.model, self.mj_model, k_reset)
        agent = jax.random.uniform(k_agent, (2,), minval=-AGENT_RANGE, maxval=AGENT_RANGE)
        ball = jax.random.uniform(k_ball, (2,), minval=-BALL_RANGE, maxval=BALL_RANGE)
        goal = jax.random.uniform(k_goal, (2,), minval=-GOAL_RANGE, maxval=GOAL_RANGE)
        data = data.replace(qpos=data.qpos.at[:2].set(agent).at[BALL_QPOS:BALL_QPOS + 2].set(ball))
        zero = jnp.zeros(())
        return State(pipeline_state=data, obs=self._obs(data, goal), reward=zero, done=zero,
                     metrics=dict(success=zero, ball_speed_to_goal=zero, healthy=jnp.ones(())),
                     info=dict(goal=goal, key=k_next))

    def step(self, state: State, action: jax.Array) -> State:
        data0, goal = state.pipeline_state, state.info['goal']
        data = ant_physics_step(self.model, data0, action)

        def distances(d):
            agent, ball = d.qpos[:2], d.qpos[BALL_QPOS:BALL_QPOS + 2]
            return jnp.linalg.norm(agent - ball), jnp.linalg.norm(ball - goal)

        (agent_ball0, ball_goal0), (agent_ball, ball_goal) = distances(data0), distances(data)
        reward = 10.0 * (2.5 * (ball_goal0 - ball_goal) + (agent_ball0 - agent_ball))
        height = data.qpos[2]
        finite = jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel))
        healthy = (height >= HEALTHY_Z[0]) & (height <= HEALTHY_Z[1]) & finite
        metrics = dict(success=(ball_goal <= SUCCESS_RADIUS).astype(jnp.float32),
                       ball_speed_to_goal=(ball_goal0 - ball_goal) / 0.1, healthy=healthy.astype(jnp.float32))
        return state.replace(pipeline_state=data, obs=self._obs(data, goal), reward=jnp.where(finite, reward, 0.0),
                             done=1.0 - healthy.astype(jnp.float32), metrics=metrics)

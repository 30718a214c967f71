"""The direction-following humanoid that OGBench's humanoid expert is trained on, as a Brax `Env`.

OGBench's `online-humanoid-xy-v0` (`online_locomotion/humanoid_body.py` with `DMCHumanoidXYWrapper`):
  * the maze humanoid on an open floor (the same physics; its XML differs in visuals only);
  * reset: a random fallen pose without contacts and qvel = 0 (its `reset_model` draws no
    velocities), so the expert learns to get up;
  * a unit direction z ~ normalised N(0, I), redrawn every `resample_interval` (200) steps;
  * observation = the humanoid observation without xy (67) || z = 69-D, the input contract of the
    expert that records the HumanoidMaze datasets;
  * reward = stand * (1 + 100 (xy_{t+1} - xy_t) . z), stand = DMC's
    tolerance(head z >= 1.4, margin 0.35) * tolerance(torso zz >= 0.9, margin 1.9, linear);
  * no termination (a non-finite state ends the episode); Brax-style training adds the 1000-step limit.

Two training aids for PPO, off by default (OGBench trains its expert with SAC and neither):
  * `height_bonus` c > 0 adds c * min(head z, 1.4) / 1.4 to every step's reward, a dense signal to get up
    where the stand term is ~0 (the humanoid lying); it grows monotonically to standing, where it is c;
  * `standing_starts` f > 0 starts a fraction f of episodes upright (the model's pose, lowered onto its
    feet, with hinges jittered by U(-0.05, 0.05) rad) instead of fallen, so that standing and walking,
    where the stand term pays, are seen from the first iteration.
A third, `fall_restart_height` h > 0, changes only which states are seen: an episode that started upright
ends as a time-out (Brax's `info['truncation']`, so PPO bootstraps from the state reached) once its head
drops below h, and a new one starts. Unlike the first second of a 1000-step episode, most of whose steps
are spent on the floor once the policy falls, the upright starts then keep their share of the samples.
`metrics['task_reward']` is the reward without the bonus; `metrics['upright_from_fallen']` and
`metrics['head_height_from_fallen']` are the upright fraction and the head height weighted by the
fallen-start indicator (`*_weight`, which PPO's logged means honour): those of the episodes that started
fallen, which the plain averages, over upright starts too, do not show.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from brax.envs.base import State
from mujoco import mjx

from hgr_mjx.envs.locomaze import humanoid_body
from hgr_mjx.envs.core import random_unit_direction
from hgr_mjx.experts.learners.online import OnlineEnv

STAND_HEIGHT, UPRIGHT = 1.4, 0.9
GAUSSIAN_AT_MARGIN = 0.1  # DMC's default value_at_margin


def expert_observation(obs69: jax.Array, direction: jax.Array) -> jax.Array:
    """The expert's input from a HumanoidMaze observation and a unit direction."""
    return jnp.concatenate([obs69[..., 2:], direction], axis=-1)


def stand_reward(head_z: jax.Array, torso_zz: jax.Array) -> jax.Array:
    """DMC's stand term: a Gaussian tolerance on the head height times a linear one on the torso's uprightness."""
    d_head = jnp.maximum(STAND_HEIGHT - head_z, 0.0) / (STAND_HEIGHT / 4)
    standing = jnp.exp(-0.5 * (d_head * jnp.sqrt(-2.0 * jnp.log(GAUSSIAN_AT_MARGIN))) ** 2)
    d_up = jnp.maximum(UPRIGHT - torso_zz, 0.0) / 1.9
    upright = jnp.where(d_up < 1.0, 1.0 - d_up, 0.0)
    return standing * upright


def standing_pose(mj_model: mujoco.MjModel, clearance: float = 0.02) -> np.ndarray:
    """The model's qpos0 (upright, arms out), its root lowered in 1 mm steps while no geoms touch (C MuJoCo),
    then raised by `clearance` (more than the hinge jitter lowers a foot), so that it drops onto its feet."""
    data = mujoco.MjData(mj_model)
    qpos = mj_model.qpos0.copy()
    for _ in range(int(qpos[2] / 1e-3)):
        data.qpos[:] = qpos
        data.qpos[2] -= 1e-3
        mujoco.mj_forward(mj_model, data)
        if data.ncon:
            break
        qpos[2] -= 1e-3
    qpos[2] += clearance
    return qpos


class HumanoidDirection(OnlineEnv):
    """Open-floor humanoid rewarded for standing and moving along a direction redrawn every 200 steps."""

    def __init__(self, resample_interval: int = 200, max_geom_pairs: int | None = None,
                 max_contact_points: int | None = None, ls_iterations: int | None = humanoid_body.LS_ITERATIONS,
                 solver_iterations: int | None = humanoid_body.SOLVER_ITERATIONS, height_bonus: float = 0.0,
                 standing_starts: float = 0.0, fall_restart_height: float = 0.0):
        if height_bonus < 0 or not 0 <= standing_starts <= 1 or fall_restart_height < 0:
            raise ValueError(f'height_bonus and fall_restart_height must be >= 0 and standing_starts in [0, 1], got '
                             f'{height_bonus}, {fall_restart_height}, {standing_starts}')
        self.resample_interval = resample_interval
        self.height_bonus, self.standing_starts = height_bonus, standing_starts
        self.fall_restart_height = fall_restart_height
        super().__init__(humanoid_body.humanoid_model(None, max_geom_pairs, max_contact_points, ls_iterations,
                                                 solver_iterations))
        self.standing_qpos = jnp.asarray(standing_pose(self.mj_model), jnp.float32)

    @property
    def observation_size(self) -> int:
        return humanoid_body.OBS_SIZE

    def _obs(self, data: mjx.Data, z: jax.Array) -> jax.Array:
        return expert_observation(humanoid_body.observe(data), z)

    def reset(self, rng: jax.Array) -> State:
        k_reset, k_dir, k_next, k_stand, k_jitter = jax.random.split(rng, 5)
        data = humanoid_body.reset_data(self.model, self.mj_model, k_reset, velocity_noise=False)
        if self.standing_starts > 0:
            jitter = jax.random.uniform(k_jitter, (self.mj_model.nq - 7,), minval=-0.05, maxval=0.05)
            upright = humanoid_body.state_pass(self.model, self.standing_qpos.at[7:].add(jitter),
                                          jnp.zeros(self.mj_model.nv))
            stand = jax.random.uniform(k_stand) < self.standing_starts
            data = jax.tree_util.tree_map(lambda u, f: jnp.where(stand, u, f), upright, data)
            fallen = 1.0 - stand.astype(jnp.float32)
        else:
            fallen = jnp.ones(())
        z = random_unit_direction(k_dir)
        zero = jnp.zeros(())
        return State(pipeline_state=data, obs=self._obs(data, z), reward=zero, done=zero,
                     metrics=dict(speed_along_direction=zero, stand=zero, upright=zero, head_height=zero,
                                  task_reward=zero, upright_from_fallen=zero, head_height_from_fallen=zero,
                                  upright_from_fallen_weight=zero, head_height_from_fallen_weight=zero),
                     info=dict(direction=z, direction_steps=jnp.zeros((), jnp.int32), key=k_next, fallen_start=fallen,
                               truncation=zero))

    def step(self, state: State, action: jax.Array) -> State:
        data0 = state.pipeline_state
        data = humanoid_body.physics_step(self.model, data0, action)
        z = state.info['direction']
        moved = jnp.dot(data.qpos[:2] - data0.qpos[:2], z)
        head_z, fallen = data.xpos[humanoid_body.HEAD, 2], state.info['fallen_start']
        stand = stand_reward(head_z, data.xmat[humanoid_body.TORSO, 2, 2])
        finite = jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel))
        steps = state.info['direction_steps'] + 1
        key, k_dir = jax.random.split(state.info['key'])
        z_next = jnp.where(steps % self.resample_interval == 0, random_unit_direction(k_dir), z)
        # fall_restart_height: an upright start that has fallen ends as a time-out (the module docstring)
        fell = (fallen == 0) & (head_z < self.fall_restart_height)
        info = dict(state.info, direction=z_next, direction_steps=steps, key=key, truncation=fell.astype(jnp.float32))
        dt = humanoid_body.SUBSTEPS * float(self.mj_model.opt.timestep)
        task = jnp.where(finite, stand * (1.0 + 100.0 * moved), 0.0)
        # OGBench trains its expert with the task reward alone (SAC); the bonus is a training aid for PPO, in
        # whose updates the task reward held no signal to get up (see the module docstring)
        bonus = self.height_bonus * jnp.minimum(head_z, STAND_HEIGHT) / STAND_HEIGHT
        upright = (data.xmat[humanoid_body.TORSO, 2, 2] > UPRIGHT).astype(jnp.float32)
        # head_height: the progress of getting up, which the stand term (below 1e-6 under 0.5 m) hides
        metrics = dict(speed_along_direction=moved / dt, stand=stand, head_height=head_z, upright=upright,
                       task_reward=task, upright_from_fallen=upright, head_height_from_fallen=head_z,
                       upright_from_fallen_weight=fallen, head_height_from_fallen_weight=fallen)
        reward = jnp.where(finite, task + bonus, 0.0)
        return state.replace(pipeline_state=data, obs=self._obs(data, z_next), reward=reward,
                             done=1.0 - finite.astype(jnp.float32), metrics=metrics, info=info)

"""OGBench's cube-{single,double,triple,quadruple}-v0 in MJX (manipspace/envs/cube_env.py).

A UR5e with a 2F-85 gripper moves 1-4 cubes to their targets. The model is `cube_model`'s; the
5-D action goes through `arm_control` (IK included) to the arm's position servos and the gripper;
each env step is 25 substeps of 2 ms, then the contact forces (`rne_postconstraint`), as
OGBench's `step` runs `mj_step` 25 times and `mj_rnePostConstraint`. A substep is
`cube_step.step`, not `mjx.step`: in float32, `mjx.step` throws a grasped cube (docs/physics.md).

Observation (19 + 9 per cube): arm angles (6), arm velocities (6), (pinch - c) * 10, cos and sin
of the pinch yaw, 3 * opening, clip(|cfrc_ext(right_pad)| / 50, 0, 1); per cube (pos - c) * 10,
its quaternion, cos and sin of its yaw; c = (0.425, 0, 0). As in OGBench, the pinch pose and the
pad force are those MuJoCo leaves after the last substep (kinematics of the state before its
integration), the angles those after it. Success: every cube within 0.04 m of its target, tested
after the step; the episode ends there.

Evaluation reset for task k (OGBench's `initialize_episode` in 'task' mode): the cubes' (init,
goal) pairs of the task, permuted; from the reset state (arm at home), a random arm pose (IK from
home to a pinch pose uniform in the sampling box, pointing down, uniform yaw), the cubes on their
goals with identity orientation, two steps of uniform random actions, and the goal observation;
then the reset state's qpos and qvel again, a new random arm pose, and the cubes at their init
positions with U(+-0.01) xy noise and a uniform yaw. What the goal steps leave in the rest of the
physics state (controls, warm start, pad force) stays, as in OGBench.
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Callable

import chex
import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from hgr_mjx.envs.manipspace import arm_control, arm_ik, model as cube_model, cube_step
from hgr_mjx.envs.core import EnvState, check_action, freeze_done

XYZ_CENTER = (0.425, 0.0, 0.0)
XYZ_SCALE = 10.0
GRIPPER_SCALE = 3.0
CONTACT_FORCE_SCALE = 50.0
SUCCESS_RADIUS = 0.04
HOME_QPOS = (-np.pi / 2, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0)
ARM_SAMPLING = ((0.25, -0.35, 0.20), (0.6, 0.35, 0.35))  # pinch positions of a random arm pose
OBJECT_SAMPLING = ((0.3, -0.3), (0.55, 0.3))  # cube xy at a data-collection reset
TARGET_SAMPLING = ((0.3, -0.3), (0.55, 0.3))  # target xy of `new_target`
STACK_Z = 0.04  # a stacked cube's height above the one below
TOP_RADIUS = 0.02  # a cube with another within this xy distance above it is not on top
HIDDEN_TARGET = (0.0, 0.0, -0.3)  # where `new_target` puts the other cubes' targets
COLLECTION_P_STACK = 0.5  # `new_target`'s p_stack at a data-collection reset (OGBench's default argument)
INIT_NOISE = 0.01  # U(+-) on each cube's init xy
TABLE = ((0.22, -0.38), (0.63, 0.38))  # xy inside the arena's walls (floor_wall.xml)
GOAL_STEPS = 2  # random steps before the goal observation
VARIANTS = ('single', 'double')  # OGBench's cube-<variant>-v0 that hgr_mjx builds
MAX_EPISODE_STEPS = {'single': 200, 'double': 500, 'triple': 1000, 'quadruple': 1000}
ARM_JOINTS = ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint', 'wrist_2_joint',
              'wrist_3_joint')

# OGBench's five tasks per env (CubeEnv.set_tasks): per task, the cubes' init and goal xyz.
TASKS = {
    'single': [
        ([[0.425, 0.1, 0.02]], [[0.425, -0.1, 0.02]]),
        ([[0.35, 0.0, 0.02]], [[0.50, 0.0, 0.02]]),
        ([[0.50, 0.0, 0.02]], [[0.35, 0.0, 0.02]]),
        ([[0.35, -0.2, 0.02]], [[0.50, 0.2, 0.02]]),
        ([[0.35, 0.2, 0.02]], [[0.50, -0.2, 0.02]]),
    ],
    'double': [
        ([[0.425, 0.0, 0.02], [0.425, -0.1, 0.02]], [[0.425, 0.0, 0.02], [0.425, 0.1, 0.02]]),
        ([[0.35, -0.1, 0.02], [0.50, -0.1, 0.02]], [[0.35, 0.1, 0.02], [0.50, 0.1, 0.02]]),
        ([[0.35, 0.0, 0.02], [0.50, 0.0, 0.02]], [[0.425, -0.2, 0.02], [0.425, 0.2, 0.02]]),
        ([[0.425, -0.1, 0.02], [0.425, 0.1, 0.02]], [[0.425, 0.1, 0.02], [0.425, -0.1, 0.02]]),
        ([[0.425, -0.2, 0.02], [0.425, 0.2, 0.02]], [[0.425, 0.0, 0.02], [0.425, 0.0, 0.06]]),
    ],
    'triple': [
        ([[0.35, -0.1, 0.02], [0.35, 0.1, 0.02], [0.50, -0.1, 0.02]],
         [[0.35, -0.1, 0.02], [0.35, 0.1, 0.02], [0.50, 0.1, 0.02]]),
        ([[0.35, -0.2, 0.02], [0.35, 0.0, 0.02], [0.35, 0.2, 0.02]],
         [[0.50, 0.0, 0.02], [0.50, 0.2, 0.02], [0.50, -0.2, 0.02]]),
        ([[0.425, 0.2, 0.02], [0.425, 0.2, 0.06], [0.425, 0.2, 0.10]],
         [[0.35, -0.1, 0.02], [0.50, -0.2, 0.02], [0.50, 0.0, 0.02]]),
        ([[0.35, 0.0, 0.02], [0.50, -0.1, 0.02], [0.50, 0.1, 0.02]],
         [[0.50, -0.1, 0.02], [0.50, 0.1, 0.02], [0.35, 0.0, 0.02]]),
        ([[0.35, -0.1, 0.02], [0.50, -0.2, 0.02], [0.50, 0.0, 0.02]],
         [[0.425, 0.2, 0.02], [0.425, 0.2, 0.06], [0.425, 0.2, 0.10]]),
    ],
    'quadruple': [
        ([[0.35, -0.1, 0.02], [0.35, 0.1, 0.02], [0.50, -0.1, 0.02], [0.50, 0.1, 0.02]],
         [[0.35, -0.25, 0.02], [0.35, 0.1, 0.02], [0.50, -0.1, 0.02], [0.50, 0.25, 0.02]]),
        ([[0.325, -0.2, 0.02], [0.325, 0.2, 0.02], [0.525, -0.2, 0.02], [0.525, 0.2, 0.02]],
         [[0.375, 0.1, 0.02], [0.475, 0.1, 0.02], [0.375, -0.1, 0.02], [0.475, -0.1, 0.02]]),
        ([[0.425, -0.02, 0.02], [0.425, 0.02, 0.02], [0.425, -0.02, 0.06], [0.425, 0.02, 0.06]],
         [[0.525, -0.2, 0.02], [0.325, 0.2, 0.02], [0.325, -0.2, 0.02], [0.525, 0.2, 0.02]]),
        ([[0.525, -0.1, 0.02], [0.525, 0.1, 0.02], [0.325, 0.1, 0.02], [0.325, -0.1, 0.02]],
         [[0.525, 0.1, 0.02], [0.325, 0.1, 0.02], [0.325, -0.1, 0.02], [0.525, -0.1, 0.02]]),
        ([[0.50, -0.05, 0.02], [0.50, -0.2, 0.02], [0.35, -0.2, 0.02], [0.35, -0.05, 0.02]],
         [[0.425, 0.2, 0.02], [0.425, 0.2, 0.06], [0.425, 0.2, 0.10], [0.425, 0.2, 0.14]]),
    ],
}


def yaw_of_quat(q: jax.Array) -> jax.Array:
    """OGBench's SO3.compute_yaw_radians of a wxyz quaternion."""
    return jnp.arctan2(2 * (q[..., 0] * q[..., 3] + q[..., 1] * q[..., 2]), 1 - 2 * (q[..., 2] ** 2 + q[..., 3] ** 2))


@dataclasses.dataclass(frozen=True, eq=False)
class CubeEnv:
    """cube-<env_type>-v0. Frozen and hashed by identity, so jitted methods compile once per instance.

    Attributes:
      env_type: 'single', 'double', 'triple' or 'quadruple'.
      max_episode_steps: time limit (None: OGBench's 200 / 500 / 1000 / 1000).
      terminate_at_goal: end the episode at the first success (OGBench's default, True).
      permute_blocks: shuffle which cube takes which (init, goal) pair at a reset (OGBench: True).
      options: the physics options (cube_model.Options: OGBench's, and MJX's solver caps).
    """

    env_type: str = 'single'
    max_episode_steps: int | None = None
    PICTURES = 'filmstrip'  # a run's pictures of its episodes (plots.EPISODE_PICTURES)
    terminate_at_goal: bool = True
    permute_blocks: bool = True
    options: cube_model.Options = cube_model.Options()

    def __post_init__(self):
        mj = cube_model.cube_model(self.env_type, self.options)  # raises on an unknown env type
        if self.max_episode_steps is None:
            object.__setattr__(self, 'max_episode_steps', MAX_EPISODE_STEPS[self.env_type])
        n = cube_model.NUM_CUBES[self.env_type]
        joint = lambda name: int(mj.jnt_qposadr[mj.joint(name).id])  # noqa: E731
        object.__setattr__(self, 'mj_model', mj)
        no_contacts = () if self.options.mjx_arm_contacts else tuple(cube_model.arm_capsules(mj))
        object.__setattr__(self, 'model', cube_step.advance_model(mj, self.options.mjx_iterations,
                                                                   self.options.mjx_ls_iterations, no_contacts))
        object.__setattr__(self, 'control', arm_control.make_control(mj, cube_model.arm_ik_model()))
        object.__setattr__(self, 'num_cubes', n)
        object.__setattr__(self, 'arm_qpos', np.asarray([joint(f'ur5e/{j}') for j in ARM_JOINTS]))
        object.__setattr__(self, 'arm_qvel', np.asarray([int(mj.jnt_dofadr[mj.joint(f'ur5e/{j}').id])
                                                         for j in ARM_JOINTS]))
        object.__setattr__(self, 'driver_qpos', joint('ur5e/robotiq/right_driver_joint'))
        object.__setattr__(self, 'cube_qpos', np.asarray([joint(f'object_joint_{i}') for i in range(n)]))
        object.__setattr__(self, 'cube_qvel', np.asarray([int(mj.jnt_dofadr[mj.joint(f'object_joint_{i}').id])
                                                          for i in range(n)]))
        object.__setattr__(self, 'arm_actuators', np.arange(6))
        object.__setattr__(self, 'gripper_actuator', int(mj.actuator('ur5e/robotiq/fingers_actuator').id))
        object.__setattr__(self, 'pinch', int(mj.site('ur5e/robotiq/pinch').id))
        object.__setattr__(self, 'right_pad', int(mj.body('ur5e/robotiq/right_pad').id))
        object.__setattr__(self, 'mocap', np.asarray([int(mj.body_mocapid[mj.body(f'object_target_{i}').id])
                                                      for i in range(n)]))
        init, goal = zip(*TASKS[self.env_type])
        object.__setattr__(self, 'task_init', np.asarray(init, np.float32))  # (5, n, 3)
        object.__setattr__(self, 'task_goal', np.asarray(goal, np.float32))

    @property
    def name(self) -> str:
        return f'cube-{self.env_type}-v0'

    @property
    def observation_size(self) -> int:
        return 19 + 9 * self.num_cubes

    @property
    def action_size(self) -> int:
        return 5

    @property
    def num_tasks(self) -> int:
        return 5

    # ---- state -----------------------------------------------------------------------------------
    def cube_pos(self, data: mjx.Data) -> jax.Array:
        """(n, 3) cube positions."""
        return data.qpos[self.cube_qpos[:, None] + np.arange(3)]

    def cube_rows(self, qpos, qvel) -> tuple[np.ndarray, np.ndarray]:
        """Per row of qpos (T, nq) and qvel (T, nv): the (T, n, 3) cube positions and (T, n, 6) cube
        velocities (linear, then angular)."""
        qpos, qvel = np.asarray(qpos), np.asarray(qvel)
        return qpos[:, self.cube_qpos[:, None] + np.arange(3)], qvel[:, self.cube_qvel[:, None] + np.arange(6)]

    def cube_quat(self, data: mjx.Data) -> jax.Array:
        """(n, 4) cube orientations (wxyz)."""
        return data.qpos[self.cube_qpos[:, None] + 3 + np.arange(4)]

    def observe(self, data: mjx.Data) -> jax.Array:
        """OGBench's `compute_observation` (module docstring)."""
        c = jnp.asarray(XYZ_CENTER)
        yaw = arm_control.yaw_of(data.site_xmat[self.pinch].reshape(3, 3))
        opening = arm_control.opening_of(data.qpos[self.driver_qpos])
        contact = jnp.clip(jnp.linalg.norm(data.cfrc_ext[self.right_pad]) / CONTACT_FORCE_SCALE, 0.0, 1.0)
        quat = self.cube_quat(data)
        cube_yaw = yaw_of_quat(quat)
        cubes = jnp.concatenate([(self.cube_pos(data) - c) * XYZ_SCALE, quat, jnp.cos(cube_yaw)[:, None],
                                 jnp.sin(cube_yaw)[:, None]], -1)
        return jnp.concatenate([data.qpos[self.arm_qpos], data.qvel[self.arm_qvel],
                                (data.site_xpos[self.pinch] - c) * XYZ_SCALE, jnp.cos(yaw)[None], jnp.sin(yaw)[None],
                                GRIPPER_SCALE * opening[None], contact[None], cubes.reshape(-1)])

    def cube_successes(self, data: mjx.Data) -> jax.Array:
        """(n,) each cube within 0.04 m of its target (OGBench's `_compute_successes`)."""
        return jnp.linalg.norm(self.cube_pos(data) - data.mocap_pos[self.mocap], axis=-1) <= SUCCESS_RADIUS

    def effector(self, data: mjx.Data) -> tuple[jax.Array, jax.Array, jax.Array]:
        """(pinch xyz, pinch yaw, gripper opening): OGBench's `proprio/effector_pos`, `_yaw`, `gripper_opening`."""
        return (data.site_xpos[self.pinch], arm_control.yaw_of(data.site_xmat[self.pinch].reshape(3, 3)),
                arm_control.opening_of(data.qpos[self.driver_qpos]))

    # ---- dynamics --------------------------------------------------------------------------------
    def physics_step(self, data: mjx.Data, action: jax.Array) -> mjx.Data:
        """set_control, 25 substeps, then the contact forces."""
        arm, gripper = arm_control.controls(self.control, action.astype(jnp.float32), data.site_xpos[self.pinch],
                                            data.site_xmat[self.pinch].reshape(3, 3), data.qpos[self.arm_qpos],
                                            data.qpos[self.driver_qpos])
        ctrl = data.ctrl.at[self.arm_actuators].set(arm).at[self.gripper_actuator].set(gripper)
        return self.advance(data.replace(ctrl=ctrl))

    def advance(self, data: mjx.Data, substep: Callable = cube_step.step) -> mjx.Data:
        """The physics of one env step under the controls in `data`: 25 substeps (`cube_step.step`;
        `substep(model, data)` replaces it in comparisons), then the contact forces."""
        data = jax.lax.fori_loop(0, self.options.substeps, lambda _, d: substep(self.model, d), data)
        return mjx.rne_postconstraint(self.model, data)

    def replay(self, qpos: jax.Array, qvel: jax.Array, ctrls: jax.Array,
               substep: Callable = cube_step.step) -> tuple[jax.Array, jax.Array]:
        """The physics from state (qpos, qvel) under recorded actuator controls (T, nu), one env step
        each: the qpos (T, nq) and qvel (T, nv) after every step. Jittable (substep static)."""
        chex.assert_shape(ctrls, (None, self.mj_model.nu))
        data = cube_step.forward(self.model, self.reset_data().replace(qpos=jnp.asarray(qpos, jnp.float32),
                                                                        qvel=jnp.asarray(qvel, jnp.float32)))

        def one(d, ctrl):
            d = self.advance(d.replace(ctrl=ctrl.astype(d.ctrl.dtype)), substep)
            return d, (d.qpos, d.qvel)

        return jax.lax.scan(one, data, jnp.asarray(ctrls))[1]

    def on_table(self, data: mjx.Data) -> jax.Array:
        """(n,) bool: each cube's centre inside the arena's walls and above the floor (a cube pressed
        into the floor under a gripper sinks by millimetres, in OGBench's C MuJoCo too; one thrown
        off or through the floor fails)."""
        pos = self.cube_pos(data)
        (x0, y0), (x1, y1) = TABLE
        return (pos[:, 0] >= x0) & (pos[:, 0] <= x1) & (pos[:, 1] >= y0) & (pos[:, 1] <= y1) & (pos[:, 2] > 0.0)

    def step(self, state: EnvState, action: jax.Array) -> EnvState:
        """One env step with OGBench's post-step success; a finished episode stays frozen."""
        check_action(action, self.action_size)
        data = self.physics_step(state.data, action)
        success = jnp.all(self.cube_successes(data))
        t = state.t + 1
        done = t >= self.max_episode_steps
        if self.terminate_at_goal:
            done = done | success
        new = state.replace(data=data, obs=self.observe(data), t=t, done=done, success=success)
        return freeze_done(state, new)

    def render_frames(self, qpos: np.ndarray, target: np.ndarray):
        """(images (F, H, W, 3), None) of qpos (F, nq) with the targets (n * 3,) shown, or (None, why)
        without an OpenGL backend (`cube_render`)."""
        from hgr_mjx.envs.manipspace import render as cube_render

        return cube_render.render(self.env_type, qpos, np.asarray(target).reshape(-1, 3))

    # ---- resets ----------------------------------------------------------------------------------
    def reset_data(self) -> mjx.Data:
        """The state after OGBench's mj_resetData with the arm at home, kinematics done."""
        qpos = jnp.asarray(self.mj_model.qpos0, jnp.float32).at[self.arm_qpos].set(jnp.asarray(HOME_QPOS))
        return mjx.kinematics(self.model, mjx.make_data(self.model).replace(qpos=qpos))

    def random_arm(self, key: jax.Array) -> jax.Array:
        """OGBench's `initialize_arm`: arm angles, by IK from home, of a random downward pinch pose."""
        k_pos, k_yaw = jax.random.split(key)
        pos = jax.random.uniform(k_pos, (3,), minval=jnp.asarray(ARM_SAMPLING[0]), maxval=jnp.asarray(ARM_SAMPLING[1]))
        yaw = jax.random.uniform(k_yaw, (), minval=-jnp.pi, maxval=jnp.pi)
        attach_pos, attach_quat = arm_control.attachment_pose(self.control, pos, yaw)
        return arm_ik.solve(self.control.arm, attach_pos, attach_quat, jnp.asarray(HOME_QPOS, jnp.float32),
                            self.control.ik)

    def place(self, data: mjx.Data, arm: jax.Array, cube_pos: jax.Array, cube_quat: jax.Array,
              goal: jax.Array) -> mjx.Data:
        """Arm angles, cube poses and targets set, then MuJoCo's forward pass."""
        qpos = data.qpos.at[self.arm_qpos].set(arm)
        qpos = qpos.at[self.cube_qpos[:, None] + np.arange(3)].set(cube_pos)
        qpos = qpos.at[self.cube_qpos[:, None] + 3 + np.arange(4)].set(cube_quat)
        ident = jnp.broadcast_to(jnp.asarray([1.0, 0.0, 0.0, 0.0]), (self.num_cubes, 4))
        data = data.replace(qpos=qpos, mocap_pos=data.mocap_pos.at[self.mocap].set(goal),
                            mocap_quat=data.mocap_quat.at[self.mocap].set(ident))
        return cube_step.forward(self.model, data)

    def top_cubes(self, data: mjx.Data) -> jax.Array:
        """(n,) bool: no other cube higher up within TOP_RADIUS in xy (OGBench's `set_new_target`)."""
        pos = self.cube_pos(data)
        near = jnp.linalg.norm(pos[:, None, :2] - pos[None, :, :2], axis=-1) < TOP_RADIUS
        above = (pos[None, :, 2] > pos[:, None, 2]) & near & ~jnp.eye(self.num_cubes, dtype=bool)
        return ~jnp.any(above, axis=1)

    def new_target(self, key: jax.Array, data: mjx.Data, p_stack: jax.Array) -> tuple[mjx.Data, jax.Array]:
        """OGBench's `set_new_target` (data collection): (data with the targets set, target cube).

        A uniform top cube gets the target; with probability p_stack, if there are >= 2 top cubes, on
        top of another uniform top cube (+0.04 z), else at a uniform xy on the table; its yaw is
        U(0, 2 pi). The other cubes' targets go to (0, 0, -0.3). Kinematics are not recomputed (the
        targets are mocap bodies that touch nothing), as in OGBench.
        """
        k_cube, k_stack, k_other, k_xy, k_yaw = jax.random.split(key, 5)
        top = self.top_cubes(data)
        target = jax.random.categorical(k_cube, jnp.where(top, 0.0, -jnp.inf))
        others = top & (jnp.arange(self.num_cubes) != target)
        stack = (jnp.sum(top) >= 2) & (jax.random.uniform(k_stack) < p_stack)
        below = jax.random.categorical(k_other, jnp.where(others, 0.0, -jnp.inf))
        xy = jax.random.uniform(k_xy, (2,), minval=jnp.asarray(TARGET_SAMPLING[0]), maxval=jnp.asarray(TARGET_SAMPLING[1]))
        pos = jnp.where(stack, self.cube_pos(data)[below] + jnp.asarray([0.0, 0.0, STACK_Z]),
                        jnp.concatenate([xy, jnp.asarray([cube_model.CUBE_Z])]))
        quat = arm_control.z_quat(jax.random.uniform(k_yaw, (), maxval=2 * jnp.pi))
        mine = (jnp.arange(self.num_cubes) == target)[:, None]
        goal_pos = jnp.where(mine, pos, jnp.asarray(HIDDEN_TARGET))
        goal_quat = jnp.where(mine, quat, jnp.asarray([1.0, 0.0, 0.0, 0.0]))
        data = data.replace(mocap_pos=data.mocap_pos.at[self.mocap].set(goal_pos),
                            mocap_quat=data.mocap_quat.at[self.mocap].set(goal_quat))
        return data, target

    def collection_reset(self, key: jax.Array) -> tuple[mjx.Data, jax.Array]:
        """OGBench's reset in 'data_collection' mode: (data, target cube). A random arm pose, the
        cubes at uniform xy on the table with uniform yaw, then `new_target` with p_stack 0.5."""
        k_arm, k_xy, k_yaw, k_target = jax.random.split(key, 4)
        n = self.num_cubes
        xy = jax.random.uniform(k_xy, (n, 2), minval=jnp.asarray(OBJECT_SAMPLING[0]), maxval=jnp.asarray(OBJECT_SAMPLING[1]))
        pos = jnp.concatenate([xy, jnp.full((n, 1), cube_model.CUBE_Z)], -1)
        quat = arm_control.z_quat(jax.random.uniform(k_yaw, (n,), maxval=2 * jnp.pi))
        base = self.reset_data()
        qpos = base.qpos.at[self.arm_qpos].set(self.random_arm(k_arm))
        qpos = qpos.at[self.cube_qpos[:, None] + np.arange(3)].set(pos)
        qpos = qpos.at[self.cube_qpos[:, None] + 3 + np.arange(4)].set(quat)
        data, target = self.new_target(k_target, base.replace(qpos=qpos), COLLECTION_P_STACK)
        return cube_step.forward(self.model, data), target

    def reset(self, key: jax.Array, task_id: jax.Array) -> EnvState:
        """Evaluation reset for task `task_id` in 1..5 (module docstring)."""
        k_perm, k_arm0, k_act, k_arm, k_xy, k_yaw = jax.random.split(key, 6)
        n = self.num_cubes
        perm = jax.random.permutation(k_perm, n) if self.permute_blocks else jnp.arange(n)
        init = jnp.asarray(self.task_init)[jnp.asarray(task_id) - 1][perm]
        goal = jnp.asarray(self.task_goal)[jnp.asarray(task_id) - 1][perm]
        base = self.reset_data()
        ident = jnp.broadcast_to(jnp.asarray([1.0, 0.0, 0.0, 0.0]), (n, 4))
        data = self.place(base, self.random_arm(k_arm0), goal, ident, goal)
        actions = jax.random.uniform(k_act, (GOAL_STEPS, 5), minval=-1.0, maxval=1.0)
        data = jax.lax.fori_loop(0, GOAL_STEPS, lambda i, d: self.physics_step(d, actions[i]), data)
        goal_obs = self.observe(data)
        data = data.replace(qpos=base.qpos, qvel=base.qvel)
        xy = init[:, :2] + jax.random.uniform(k_xy, (n, 2), minval=-INIT_NOISE, maxval=INIT_NOISE)
        yaw = jax.random.uniform(k_yaw, (n,), minval=0.0, maxval=2 * jnp.pi)
        data = self.place(data, self.random_arm(k_arm), jnp.concatenate([xy, init[:, 2:]], -1), arm_control.z_quat(yaw), goal)
        return EnvState(data=data, obs=self.observe(data), goal=goal_obs, target=goal.reshape(-1),
                        t=jnp.zeros((), jnp.int32), done=jnp.zeros((), bool), success=jnp.zeros((), bool),
                        key=jax.random.fold_in(key, 1))


@functools.lru_cache(maxsize=None)
def make_cube(env_type: str, **kwargs) -> CubeEnv:
    """Cached constructor, so every caller shares one instance (and its compiled functions)."""
    return CubeEnv(env_type=env_type, **kwargs)

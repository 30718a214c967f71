"""OGBench's relative end-effector control of the UR5e + 2F-85 (ManipSpaceEnv.set_control), in JAX.

The 5-D action a in [-1, 1] (not clipped here, as OGBench's env does not clip it) becomes
  1. deltas a * [0.05, 0.05, 0.05, 0.3, 1.0]: dx, dy, dz (m), dyaw (rad), d-opening;
  2. a target pinch pose: position = clip(pinch position + (dx, dy, dz), workspace), yaw =
     wrap(dyaw + pinch yaw) (OGBench composes Rz(dyaw) Rz(yaw) down^-1 and reads its yaw back,
     which is this wrap; its clip to [-pi, pi] then changes nothing), pointing down;
  3. the attachment-site pose T_wa = T_wp T_pa, with T_pa the fixed pinch -> attachment
     transform, which IK (`arm_ik.solve`, from the current arm angles) turns into the 6 arm
     position targets;
  4. gripper ctrl = 255 * clip(opening + d-opening, 0, 1), opening = clip(q_right_driver / 0.8, 0, 1).
"""

from __future__ import annotations

import chex
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct

from hgr_mjx.envs.manipspace import arm_ik

ACTION_SCALE = (0.05, 0.05, 0.05, 0.3, 1.0)
WORKSPACE = ((0.25, -0.35, 0.02), (0.6, 0.35, 0.35))  # the target pinch position's box (m)
DOWN = (0.0, 1.0, 0.0, 0.0)  # wxyz: the pinch frame pointing down (pi about x)
DRIVER_RANGE = 0.8  # rad of right_driver_joint at a fully closed gripper: opening = q / 0.8
GRIPPER_CTRL = 255.0  # ctrl of a fully closed gripper


@struct.dataclass
class ArmControl:
    """What the action pipeline needs besides the state: the IK arm and T_pa."""

    arm: arm_ik.Arm
    pa_pos: jax.Array  # (3,) T_pa's translation, in the pinch frame
    pa_quat: jax.Array  # (4,) T_pa's rotation, wxyz
    ik: arm_ik.IKConfig = struct.field(pytree_node=False, default=arm_ik.IKConfig())


def pinch_to_attachment(model: mujoco.MjModel, pinch: str, attachment: str) -> tuple[np.ndarray, np.ndarray]:
    """T_pa = T_wp^-1 T_wa at the model's reference pose (both sites are fixed to the last link)."""
    d = mujoco.MjData(model)
    mujoco.mj_kinematics(model, d)
    p, a = model.site(pinch).id, model.site(attachment).id
    rp, ra = d.site_xmat[p].reshape(3, 3), d.site_xmat[a].reshape(3, 3)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, (rp.T @ ra).ravel())
    return rp.T @ (d.site_xpos[a] - d.site_xpos[p]), quat


def make_control(model: mujoco.MjModel, ik_model: mujoco.MjModel, pinch: str = 'ur5e/robotiq/pinch',
                 attachment: str = 'ur5e/attachment_site') -> ArmControl:
    """The control of the full cube `model`, solved on the arm-only `ik_model`."""
    pa_pos, pa_quat = pinch_to_attachment(model, pinch, attachment)
    return ArmControl(arm=arm_ik.make_arm(ik_model), pa_pos=jnp.asarray(pa_pos, jnp.float32),
                      pa_quat=jnp.asarray(pa_quat, jnp.float32))


def yaw_of(xmat: jax.Array) -> jax.Array:
    """The yaw of a rotation matrix (3, 3), as OGBench's SO3.compute_yaw_radians of its quaternion."""
    return jnp.arctan2(xmat[1, 0], xmat[0, 0])


def opening_of(driver_qpos: jax.Array) -> jax.Array:
    """The gripper opening in [0, 1] (0 open, 1 closed) from right_driver_joint's angle."""
    return jnp.clip(driver_qpos / DRIVER_RANGE, 0.0, 1.0)


def z_quat(yaw: jax.Array) -> jax.Array:
    """The wxyz quaternion of a rotation by `yaw` about z (OGBench's SO3.from_z_radians)."""
    return jnp.stack([jnp.cos(yaw / 2), jnp.zeros_like(yaw), jnp.zeros_like(yaw), jnp.sin(yaw / 2)], -1)


def _rotate(q: jax.Array, v: jax.Array) -> jax.Array:
    """v rotated by the unit quaternion q."""
    w, u = q[0], q[1:]
    return v + 2.0 * jnp.cross(u, jnp.cross(u, v) + w * v)


def attachment_pose(ctl: ArmControl, pinch_pos: jax.Array, yaw: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(position, wxyz) of the attachment site, T_wp T_pa, for the pinch at `pinch_pos` pointing
    down at `yaw`: what IK is asked to reach."""
    pinch_quat = arm_ik.quat_mul(z_quat(yaw), jnp.asarray(DOWN, pinch_pos.dtype))
    return pinch_pos + _rotate(pinch_quat, ctl.pa_pos), arm_ik.quat_mul(pinch_quat, ctl.pa_quat)


def controls(ctl: ArmControl, action: jax.Array, pinch_pos: jax.Array, pinch_xmat: jax.Array,
             arm_qpos: jax.Array, driver_qpos: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(arm position targets (6,), gripper ctrl ()) for `action` (5,) from the current pinch
    pose, arm angles and right driver angle."""
    chex.assert_shape([action, pinch_pos, pinch_xmat, arm_qpos], [(5,), (3,), (3, 3), (6,)])
    delta = action * jnp.asarray(ACTION_SCALE, action.dtype)
    lo, hi = jnp.asarray(WORKSPACE[0]), jnp.asarray(WORKSPACE[1])
    target_pos = jnp.clip(pinch_pos + delta[:3], lo, hi)
    turned = delta[3] + yaw_of(pinch_xmat)
    yaw = jnp.clip(jnp.arctan2(jnp.sin(turned), jnp.cos(turned)), -jnp.pi, jnp.pi)
    attach_pos, attach_quat = attachment_pose(ctl, target_pos, yaw)
    arm = arm_ik.solve(ctl.arm, attach_pos, attach_quat, arm_qpos, ctl.ik)
    gripper = GRIPPER_CTRL * jnp.clip(opening_of(driver_qpos) + delta[4], 0.0, 1.0)
    return arm, gripper

"""Damped least-squares inverse kinematics of the UR5e arm, in JAX.

OGBench's `DiffIKController` (manipspace/controllers/diff_ik.py) as a pure function: from the
current arm angles, at most `iterations` steps, each
  1. forward kinematics of the arm-only model (`cube_model.arm_ik_model`);
  2. the error e = [p* - p, quat2vel(q* (x) conj(q))] of the site's pose;
  3. stop (here: freeze, since a scan cannot break) once ||e_pos|| <= pos_tol and ||e_rot|| <= ori_tol;
  4. dq = J^T (J J^T + damping I)^-1 e, scaled down so that max |dq_i| <= max_step;
  5. q += dq (every arm joint is a hinge).
J is the site's 6 x 6 spatial Jacobian, [axis_j x (p - anchor_j); axis_j], which equals
MuJoCo's `mj_jacSite` for a chain of hinges that are all the site's ancestors.
"""

from __future__ import annotations

import dataclasses

import chex
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from mujoco import mjx


@dataclasses.dataclass(frozen=True)
class IKConfig:
    """OGBench's DiffIKController defaults, as ManipSpaceEnv calls it."""

    iterations: int = 20  # max_iters
    damping: float = 1e-12  # damping_coeff
    max_step: float = float(np.radians(45))  # max_angle_change per iteration
    pos_tol: float = 1e-4  # pos_thresh (m)
    ori_tol: float = 1e-4  # ori_thresh (rad)


@struct.dataclass
class Arm:
    """The arm-only model and the site that IK places."""

    model: mjx.Model
    site: int = struct.field(pytree_node=False)
    site_body: int = struct.field(pytree_node=False)


def make_arm(model: mujoco.MjModel, site: str = 'attachment_site') -> Arm:
    """The IK arm of an arm-only C MuJoCo model whose joints are all hinges above `site`."""
    if not np.all(model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE) or model.nq != model.nv:
        raise ValueError('arm IK expects a chain of hinge joints only')
    sid = model.site(site).id
    return Arm(model=mjx.put_model(model), site=int(sid), site_body=int(model.site_bodyid[sid]))


def quat_mul(a: jax.Array, b: jax.Array) -> jax.Array:
    """Hamilton product of wxyz quaternions."""
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return jnp.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                      aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], -1)


def quat_conj(q: jax.Array) -> jax.Array:
    return q * jnp.array([1.0, -1.0, -1.0, -1.0], q.dtype)


def quat_to_vel(q: jax.Array) -> jax.Array:
    """MuJoCo's mju_quat2Vel with dt = 1: the rotation vector of q, angle wrapped to (-pi, pi]."""
    axis = q[..., 1:]
    s = jnp.linalg.norm(axis, axis=-1, keepdims=True)
    angle = 2.0 * jnp.arctan2(s, q[..., :1])
    angle = jnp.where(angle > jnp.pi, angle - 2.0 * jnp.pi, angle)
    return jnp.where(s > 0, axis * angle / jnp.where(s > 0, s, 1.0), 0.0)


def site_pose(arm: Arm, qpos: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """(site position, site wxyz quaternion, joint anchors (nq, 3), joint axes (nq, 3)) at `qpos`."""
    d = mjx.kinematics(arm.model, mjx.make_data(arm.model).replace(qpos=qpos))
    quat = quat_mul(d.xquat[arm.site_body], arm.model.site_quat[arm.site])
    return d.site_xpos[arm.site], quat, d.xanchor, d.xaxis


def solve(arm: Arm, pos: jax.Array, quat: jax.Array, qpos: jax.Array, cfg: IKConfig = IKConfig()) -> jax.Array:
    """Arm angles that put the site at `pos` (3,) with orientation `quat` (wxyz, 4,), from `qpos`."""
    chex.assert_shape([pos, quat, qpos], [(3,), (4,), (arm.model.nq,)])
    eye = jnp.eye(6, dtype=qpos.dtype)

    def step(carry, _):
        q, done = carry
        p, r, anchor, axis = site_pose(arm, q)
        err = jnp.concatenate([pos - p, quat_to_vel(quat_mul(quat, quat_conj(r)))])
        done = done | ((jnp.linalg.norm(err[:3]) <= cfg.pos_tol) & (jnp.linalg.norm(err[3:]) <= cfg.ori_tol))
        jac = jnp.concatenate([jnp.cross(axis, p - anchor).T, axis.T])  # (6, nq)
        dq = jac.T @ jnp.linalg.solve(jac @ jac.T + cfg.damping * eye, err)
        biggest = jnp.max(jnp.abs(dq))
        dq = jnp.where(biggest > cfg.max_step, dq * (cfg.max_step / biggest), dq)
        return (jnp.where(done, q, q + dq), done), None

    (q, _), _ = jax.lax.scan(step, (qpos, jnp.zeros((), bool)), None, length=cfg.iterations)
    return q

"""The cube's MJX substep: `mjx.step` with three changes that keep a grasp as C MuJoCo has it
(docs/physics.md, "Cube"; `tests/test_cube_replay.py` replays OGBench's controls through it).

1. Unique contacts. MJX's box-box collider always returns 4 contacts per pair; where the
   clipped face has fewer points (a pad meeting a cube corner or edge), the same point comes
   back up to 4 times, each an active contact: that pair pushes 4 times as stiffly as in C
   MuJoCo, which makes each point once. `unique_contacts` turns a repeat of a contact of the
   same pair into an inactive one, as MJX's own plane-box collider already does.
2. Implicitfast on the solver's acceleration. `mjx.step` solves (M - h D) a' = qfrc_smooth +
   qfrc_constraint, D = d qfrc / d qvel of actuators and dampers, as C MuJoCo does. That equals
   the solver's acceleration a, moved by the implicit damping, only where the solver converged
   (M a = qfrc_smooth + qfrc_constraint). In float32 the Newton solver of a grasp can stop where
   its cost stops decreasing with that residual far from 0 (153 N on a cube's rows whose
   constraint force reads 152 N where float64 finds 1.5 N): the forces, not the acceleration, are
   off, and integrating them throws the cube. `step` solves (M - h D) a' = M a instead, i.e.
   a' = a + (M - h D)^-1 h D a: the same a' wherever the solver converged.
3. Clamped actuators. D follows C MuJoCo 3.17's `mjd_actuator_vel`: an actuator whose force is
   clamped at its force range adds no velocity derivative. `mjx.deriv_smooth_vel` keeps it.

The code reads fields of MJX's JAX implementation (`Data._impl`: contact, efc_J, M,
actuator_moment, ten_J), as mujoco-mjx 3.17.0 (pinned) lays them out.
"""

from __future__ import annotations

import copy
import dataclasses

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

REPEAT_WINDOW = 4  # a collider's contacts of one pair are adjacent slots, at most 4 (box-box)
# A repeat's point and distance within this many metres of the original's: the collider's copies of one
# point differ in their last bits where XLA's CPU code uses FMA (an AVX2 CPU: a cube-single replay's speed
# spike 3.24 against C MuJoCo's 1.59 with exact equality, 1.44 with XLA limited to AVX); distinct points of
# a pair lie millimetres apart.
REPEAT_TOLERANCE = 1e-6


@dataclasses.dataclass(frozen=True)
class Fixes:
    """Which of the three changes `step` makes (all by default; the others are for measuring each
    one's effect, `benchmarks/cube_replay.py`). All False is `mjx.step`'s physics.

    Attributes:
      unique_contacts: repeated contacts of a pair made inactive (1.).
      solver_acceleration: implicitfast on the solver's acceleration, not on its forces (2.).
      clamped_actuators: no velocity derivative from a force-clamped actuator (3.).
    """

    unique_contacts: bool = True
    solver_acceleration: bool = True
    clamped_actuators: bool = True


def advance_model(mj: mujoco.MjModel, iterations: int | None = None, ls_iterations: int | None = None,
                  no_contacts: tuple[int, ...] = ()) -> mjx.Model:
    """The MJX model `step` needs: `mj` with Euler's implicit damping off, so that `mjx.euler`
    advances the state with the acceleration `step` gives it (the flag changes nothing else, in
    MJX or in C MuJoCo's implicitfast), the solver's Newton `iterations` and `ls_iterations`
    capped where given (None: `mj`'s), and the geoms `no_contacts` colliding with nothing (MJX then
    gives their pairs no contact slots). The model must have a dense mass matrix."""
    if mj.opt.integrator != mujoco.mjtIntegrator.mjINT_IMPLICITFAST:
        raise ValueError('cube_step integrates implicitfast; the model has another integrator')
    if mj.opt.jacobian == mujoco.mjtJacobian.mjJAC_SPARSE or (
            mj.opt.jacobian == mujoco.mjtJacobian.mjJAC_AUTO and mj.nv >= 60):
        raise ValueError(f'cube_step needs a dense mass matrix (nv {mj.nv}, jacobian {mj.opt.jacobian})')
    m = copy.copy(mj)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    if iterations is not None:
        m.opt.iterations = iterations
    if ls_iterations is not None:
        m.opt.ls_iterations = ls_iterations
    for g in no_contacts:
        m.geom_contype[g] = m.geom_conaffinity[g] = 0
    return mjx.put_model(m)


def repeated_contacts(geom: jax.Array, pos: jax.Array, dist: jax.Array) -> jax.Array:
    """(ncon,) bool: the contact repeats one of the `REPEAT_WINDOW - 1` slots before it (the same geom
    pair, point and distance, to `REPEAT_TOLERANCE`)."""
    n = dist.shape[0]
    repeat = jnp.zeros(n, bool)
    for k in range(1, min(REPEAT_WINDOW, n)):
        same = (jnp.all(geom[k:] == geom[:-k], -1) & jnp.all(jnp.abs(pos[k:] - pos[:-k]) <= REPEAT_TOLERANCE, -1)
                & (jnp.abs(dist[k:] - dist[:-k]) <= REPEAT_TOLERANCE))
        repeat = repeat.at[k:].set(repeat[k:] | same)
    return repeat


def unique_contacts(d: mjx.Data) -> mjx.Data:
    """Each repeated contact (`repeated_contacts`) made inactive: its distance beyond its margin."""
    c = d._impl.contact
    repeat = repeated_contacts(c.geom, c.pos, c.dist)
    return d.tree_replace({'_impl.contact.dist': jnp.where(repeat, c.includemargin + 1.0, c.dist)})


def forward(m: mjx.Model, d: mjx.Data, unique: bool = True) -> mjx.Data:
    """`mjx.forward` with `unique_contacts` (if `unique`) between the collision and the constraints."""
    d = mjx.kinematics(m, d)
    d = mjx.com_pos(m, d)
    d = mjx.camlight(m, d)
    d = mjx.tendon(m, d)
    d = mjx.crb(m, d)
    d = mjx.tendon_armature(m, d)
    d = mjx.factor_m(m, d)
    d = mjx.collision(m, d)
    d = unique_contacts(d) if unique else d
    d = mjx.make_constraint(m, d)
    d = mjx.transmission(m, d)
    d = mjx.sensor_pos(m, d)
    d = mjx.fwd_velocity(m, d)
    d = mjx.sensor_vel(m, d)
    d = mjx.fwd_actuation(m, d)
    d = mjx.fwd_acceleration(m, d)
    if d._impl.efc_J.size == 0:
        return d.replace(qacc=d.qacc_smooth)
    return mjx.sensor_acc(m, mjx.solve(m, d))


def velocity_derivative(m: mjx.Model, d: mjx.Data, clamped_rule: bool = True) -> jax.Array:
    """D = d (qfrc_actuator + qfrc_passive) / d qvel (nv, nv), as C MuJoCo 3.17's implicitfast takes
    it: the affine bias and gain velocity terms of every actuator (with `clamped_rule`, none of one
    clamped at its force range), dof damping and tendon damping."""
    affine_bias = m.actuator_biastype == mjx.BiasType.AFFINE
    affine_gain = m.actuator_gaintype == mjx.GainType.AFFINE
    ctrl = d.ctrl.at[m.actuator_dyntype != mjx.DynType.NONE].set(d.act)  # an activation stands in for its ctrl
    vel = m.actuator_biasprm[:, 2] * affine_bias + m.actuator_gainprm[:, 2] * affine_gain * ctrl
    force, limits = d.actuator_force, m.actuator_forcerange
    clamped = m.actuator_forcelimited & ((force <= limits[:, 0]) | (force >= limits[:, 1]))
    vel = jnp.where(clamped & clamped_rule, 0.0, vel)
    moment = d._impl.actuator_moment  # (nu, nv)
    qderiv = moment.T @ (vel[:, None] * moment) - jnp.diag(m.dof_damping)
    if m.ntendon:
        qderiv -= d._impl.ten_J.T @ (m.tendon_damping[:, None] * d._impl.ten_J)
    return qderiv


def step(m: mjx.Model, d: mjx.Data, fixes: Fixes = Fixes()) -> mjx.Data:
    """One substep (module docstring); `m` is `advance_model`'s. The returned qacc and
    qacc_warmstart are the solver's, as `mjx.step` leaves them."""
    d = forward(m, d, fixes.unique_contacts)
    h = m.opt.timestep
    qderiv = velocity_derivative(m, d, fixes.clamped_actuators)
    factor = jax.scipy.linalg.cho_factor(d._impl.M - h * qderiv)
    if fixes.solver_acceleration:
        qacc = d.qacc + jax.scipy.linalg.cho_solve(factor, h * (qderiv @ d.qacc))
    else:  # mjx.step's: the solver's forces
        qacc = jax.scipy.linalg.cho_solve(factor, d.qfrc_smooth + d.qfrc_constraint)
    out = mjx.euler(m, d.replace(qacc=qacc))
    return out.replace(qacc=d.qacc, qacc_warmstart=d.qacc)

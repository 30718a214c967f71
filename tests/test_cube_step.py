"""hgr_mjx/envs/manipspace/cube_step.py on toy models against C MuJoCo: repeated box-box contacts made
inactive, a force-clamped actuator without its velocity derivative, and `mjx.step`'s result
wherever neither applies."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from hgr_mjx.envs.manipspace import cube_step

# a position servo on a hinge (kp 100, kv 10 as biasprm[2] = -kv), its force clamped at +-1
SERVO = """
<mujoco>
  <option timestep="0.002" integrator="implicitfast"/>
  <worldbody>
    <body>
      <joint name="hinge" type="hinge" axis="0 0 1" damping="0.5"/>
      <geom type="capsule" size="0.02" fromto="0 0 0 0.3 0 0" mass="1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <general joint="hinge" gainprm="100" biastype="affine" biasprm="0 -100 -10" forcerange="-1 1"/>
  </actuator>
</mujoco>"""

# a small box tipped onto one corner over a fixed big box: one point touches
CORNER = """
<mujoco>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <worldbody>
    <geom name="table" type="box" size="0.2 0.2 0.02" pos="0 0 -0.02"/>
    <body pos="0 0 0.02622" euler="35 35 0">
      <freejoint/>
      <geom name="pad" type="box" size="0.01 0.015 0.02" mass="0.05"/>
    </body>
  </worldbody>
</mujoco>"""


def _substep(xml: str, qvel: float, ctrl: float):
    """(C MuJoCo's qvel, cube_step's, mjx.step's) after one step of the servo from qpos 0."""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.qvel[:], d.ctrl[:] = qvel, ctrl
    mujoco.mj_forward(m, d)
    mx = cube_step.advance_model(m)
    dx = mjx.put_data(m, d)
    ours = jax.jit(lambda x: cube_step.step(mx, x))(dx)
    plain = jax.jit(lambda x: mjx.step(mx, x))(dx)
    mujoco.mj_step(m, d)
    return d.qvel.copy(), np.asarray(ours.qvel), np.asarray(plain.qvel)


def test_a_clamped_actuator_adds_no_velocity_derivative_as_in_c_mujoco():
    """Target 1 rad away: the servo asks for 100 N m and gets 1. C MuJoCo leaves the clamped force's
    -kv term out of the implicit step, cube_step too; mjx.step keeps it."""
    c, ours, plain = _substep(SERVO, qvel=3.0, ctrl=1.0)
    np.testing.assert_allclose(ours, c, rtol=1e-5)
    assert abs(plain[0] - c[0]) > 1e-3, (plain, c)


def test_an_unclamped_step_is_mjx_steps():
    """Near its target the servo is not clamped and no contact exists: the same step as mjx.step and
    as C MuJoCo (the solver's acceleration equals the forces' where nothing is solved)."""
    c, ours, plain = _substep(SERVO, qvel=0.01, ctrl=0.001)
    np.testing.assert_allclose(ours, plain, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(ours, c, rtol=1e-5, atol=1e-7)


def test_repeated_box_box_contacts_become_inactive():
    """MJX's box-box collider returns the one touching corner 4 times, all active; after
    `unique_contacts` one is, as C MuJoCo makes it once."""
    m = mujoco.MjModel.from_xml_string(CORNER)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert d.ncon == 1
    mx = cube_step.advance_model(m)
    dx = jax.jit(lambda x: mjx.collision(mx, mjx.kinematics(mx, x)))(mjx.put_data(m, d))
    active = lambda x: int(jnp.sum(x._impl.contact.dist < x._impl.contact.includemargin))  # noqa: E731
    assert active(dx) == 4
    assert active(cube_step.unique_contacts(dx)) == 1


def test_repeats_are_found_within_a_pair_only():
    """The same point and distance in another pair's slot is not a repeat; a repeat two slots on is; a point
    within `REPEAT_TOLERANCE` is one, a point 0.1 mm away is not."""
    geom = jnp.asarray([[0, 1], [0, 1], [0, 2], [0, 1], [3, 4]])
    pos = jnp.zeros((5, 3))
    dist = jnp.asarray([-0.1, -0.1, -0.1, -0.1, -0.1])
    np.testing.assert_array_equal(np.asarray(cube_step.repeated_contacts(geom, pos, dist)),
                                  [False, True, False, True, False])
    moved = pos.at[1, 0].set(1e-4)  # a tenth of a millimetre away: another point
    np.testing.assert_array_equal(np.asarray(cube_step.repeated_contacts(geom, moved, dist)),
                                  [False, False, False, True, False])
    nudged = pos.at[1, 0].set(1e-7)  # the last bits of a copy (FMA rounding): still a repeat
    np.testing.assert_array_equal(np.asarray(cube_step.repeated_contacts(geom, nudged, dist)),
                                  [False, True, False, True, False])


def test_with_every_fix_off_a_step_is_mjx_steps():
    """Fixes(False, False, False) is the plain reference: mjx.step's physics, on the clamped servo and
    on the box resting on one corner (its repeated contacts active)."""
    off = cube_step.Fixes(unique_contacts=False, solver_acceleration=False, clamped_actuators=False)
    for xml, qvel, ctrl in ((SERVO, 3.0, 1.0), (CORNER, 0.0, None)):
        m = mujoco.MjModel.from_xml_string(xml)
        d = mujoco.MjData(m)
        d.qvel[:] = qvel
        if ctrl is not None:
            d.ctrl[:] = ctrl
        mujoco.mj_forward(m, d)
        mx, dx = cube_step.advance_model(m), mjx.put_data(m, d)
        ours = jax.jit(lambda x: cube_step.step(mx, x, off))(dx)
        plain = jax.jit(lambda x: mjx.step(mx, x))(dx)
        np.testing.assert_allclose(np.asarray(ours.qvel), np.asarray(plain.qvel), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(np.asarray(ours.qpos), np.asarray(plain.qpos), rtol=1e-6, atol=1e-7)

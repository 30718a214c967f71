"""The cube model against OGBench's compiled one (`pip install ogbench`): every physical field equal
by name, the same world poses from the same state, and exactly the stated changes
(hgr_mjx/envs/manipspace/model.py) left out, and how often OGBench's play touches what was left out."""

from __future__ import annotations

import gymnasium
import mujoco
import numpy as np
import ogbench.manipspace  # noqa: F401  (registers cube-*-v0)
import pytest

from hgr_mjx.data.oracles.reference import ogbench_play_touches
from hgr_mjx.envs import registry as env_registry
from hgr_mjx.envs.manipspace import cube
from hgr_mjx.envs.manipspace import model as cube_model


@pytest.fixture(scope='module', params=['single', 'double'])
def models(request):
    ref = gymnasium.make(f'cube-{request.param}-v0').unwrapped
    ref.reset(seed=0)
    return cube_model.cube_model(request.param), ref


def _names(m, kind: str, n: int) -> list[str]:
    return [getattr(m, kind)(i).name for i in range(n)]


def test_dimensions_options_and_names_equal_ogbench(models):
    m, ref = models
    r = ref.model
    for f in ('nq', 'nv', 'nu', 'njnt', 'neq', 'ntendon', 'nexclude', 'nmocap'):
        assert getattr(m, f) == getattr(r, f), f
    assert _names(m, 'joint', m.njnt) == _names(r, 'joint', r.njnt)
    assert _names(m, 'actuator', m.nu) == _names(r, 'actuator', r.nu)
    for f in ('timestep', 'integrator', 'cone', 'impratio', 'iterations', 'ls_iterations', 'solver', 'tolerance',
              'ls_tolerance', 'noslip_iterations', 'gravity', 'jacobian'):
        np.testing.assert_array_equal(getattr(m.opt, f), getattr(r.opt, f), err_msg=f)
    assert ref._n_steps == cube_model.Options().substeps
    assert m.nmesh == 0  # nothing to read from mesh files


def test_mjx_solver_caps_and_arm_contacts_reach_the_mjx_model_only():
    """The C MuJoCo model keeps OGBench's 100 iterations of 50 line-search steps (its line search capped
    at 8 throws the cubes, docs/physics.md) and the arm's 8 colliding capsules; the MJX model the env
    steps has Options' MJX caps and no capsule contacts (68 contact slots of 179), and both can be
    set back to OGBench's."""
    env = cube.make_cube('single')
    opts = cube_model.Options()
    assert (env.mj_model.opt.iterations, env.mj_model.opt.ls_iterations) == (opts.iterations, opts.ls_iterations)
    assert (env.model.opt.iterations, env.model.opt.ls_iterations) == (opts.mjx_iterations, opts.mjx_ls_iterations)
    assert opts.mjx_iterations < opts.iterations and opts.mjx_ls_iterations < opts.ls_iterations
    capsules = cube_model.arm_capsules(env.mj_model)
    assert len(capsules) == 8 and {env.mj_model.body(env.mj_model.geom_bodyid[g]).name for g in capsules} == {
        f'ur5e/{b}_link' for b in ('shoulder', 'upper_arm', 'forearm', 'wrist_1', 'wrist_2')}
    assert np.all(env.mj_model.geom_contype[capsules] == 1) and np.all(env.mj_model.geom_conaffinity[capsules] == 1)
    assert not np.any(np.asarray(env.model.geom_contype)[capsules])
    assert not np.any(np.asarray(env.model.geom_conaffinity)[capsules])
    assert env_registry.contact_slots(env) == 68
    as_ogbench = cube.CubeEnv('single', options=cube_model.Options(mjx_iterations=100, mjx_ls_iterations=50,
                                                                mjx_arm_contacts=True))
    assert (as_ogbench.model.opt.iterations, as_ogbench.model.opt.ls_iterations) == (100, 50)
    assert env_registry.contact_slots(as_ogbench) == 179


def test_joints_actuators_tendon_and_equalities_equal_ogbench(models):
    m, ref = models
    r = ref.model
    for f in ('jnt_type', 'jnt_axis', 'jnt_range', 'jnt_limited', 'jnt_solref', 'jnt_solimp', 'jnt_stiffness',
              'dof_armature', 'dof_damping', 'dof_frictionloss', 'qpos_spring', 'qpos0', 'jnt_qposadr'):
        np.testing.assert_array_equal(getattr(m, f), getattr(r, f), err_msg=f)
    for f in ('actuator_trntype', 'actuator_trnid', 'actuator_gaintype', 'actuator_gainprm', 'actuator_biastype',
              'actuator_biasprm', 'actuator_ctrlrange', 'actuator_forcerange', 'actuator_gear', 'actuator_dyntype'):
        np.testing.assert_array_equal(getattr(m, f), getattr(r, f), err_msg=f)
    np.testing.assert_array_equal(m.actuator_gainprm[:6, 0], cube_model.ARM_KP)
    np.testing.assert_array_equal(-m.actuator_biasprm[:6, 2], [400, 400, 400, 100, 100, 100])  # effective kd
    for f in ('tendon_num', 'wrap_objid', 'wrap_prm', 'eq_type', 'eq_data', 'eq_solref', 'eq_solimp', 'eq_active0'):
        np.testing.assert_array_equal(getattr(m, f), getattr(r, f), err_msg=f)

    def eq_bodies(mm):  # connect constraints name bodies, whose ids differ by OGBench's two frame bodies
        return [(mm.body(a).name, mm.body(b).name) if t == mujoco.mjtEq.mjEQ_CONNECT else (a, b)
                for t, a, b in zip(mm.eq_type, mm.eq_obj1id, mm.eq_obj2id)]

    assert eq_bodies(m) == eq_bodies(r)
    def excluded(mm):  # body pairs, by name (signature = body1 << 16 | body2)
        return sorted(tuple(sorted((mm.body(int(sig) >> 16).name, mm.body(int(sig) & 0xFFFF).name)))
                      for sig in mm.exclude_signature)

    assert excluded(m) == excluded(r)


def test_inertials_and_world_poses_equal_ogbench(models):
    """Every moving body's mass and inertia (explicit here where OGBench's come from meshes), and
    every body's world pose from OGBench's reset state."""
    m, ref = models
    r = ref.model
    for i in range(1, m.nbody):
        name = m.body(i).name
        j = r.body(name).id
        if m.body_mocapid[i] >= 0:
            continue  # mocap targets: their ghost geoms' mass is left out with them, and moves nothing
        for f in ('body_mass', 'body_ipos', 'body_iquat', 'body_inertia'):
            np.testing.assert_allclose(getattr(m, f)[i], getattr(r, f)[j], rtol=1e-12, atol=1e-15, err_msg=(name, f))
    d = mujoco.MjData(m)
    d.qpos[:] = ref.data.qpos
    d.mocap_pos[:], d.mocap_quat[:] = ref.data.mocap_pos, ref.data.mocap_quat
    mujoco.mj_kinematics(m, d)
    for i in range(1, m.nbody):
        j = r.body(m.body(i).name).id
        np.testing.assert_allclose(d.xpos[i], ref.data.xpos[j], atol=1e-12)
        np.testing.assert_allclose(d.xquat[i], ref.data.xquat[j], atol=1e-12)
    for name in ('ur5e/robotiq/pinch', 'ur5e/attachment_site'):
        np.testing.assert_allclose(d.site_xpos[m.site(name).id], ref.data.site_xpos[r.site(name).id], atol=1e-12)


def _colliding(mm, d):
    """(body name, geom name or '', type, size, world pos) of every geom that can collide."""
    out = []
    for i in range(mm.ngeom):
        if mm.geom_contype[i] or mm.geom_conaffinity[i]:
            out.append((mm.body(mm.geom_bodyid[i]).name, mm.geom(i).name if not mm.geom(i).name.startswith(
                ('ur5e//', 'ur5e/robotiq//')) else '', int(mm.geom_type[i]), tuple(np.round(mm.geom_size[i], 9)),
                tuple(np.round(d.geom_xpos[i], 9)), int(mm.geom_contype[i]), int(mm.geom_conaffinity[i]),
                tuple(mm.geom_friction[i]), tuple(mm.geom_solref[i]), tuple(mm.geom_solimp[i]),
                int(mm.geom_priority[i]), int(mm.geom_condim[i])))
    return out


def test_colliding_geoms_are_ogbenchs_less_the_gripper_meshes_and_the_wrist_cylinder(models):
    m, ref = models
    r = ref.model
    d = mujoco.MjData(m)
    d.qpos[:] = ref.data.qpos
    mujoco.mj_kinematics(m, d)
    ours, theirs = _colliding(m, d), _colliding(r, ref.data)
    assert len(set(ours)) == len(ours) and set(ours) <= set(theirs)
    left_out = [g for g in theirs if g not in ours]
    meshes = [g for g in left_out if g[2] == mujoco.mjtGeom.mjGEOM_MESH]
    assert len(meshes) == 10 and all(g[0].startswith('ur5e/robotiq/') for g in meshes)
    (cylinder,) = [g for g in left_out if g[2] != mujoco.mjtGeom.mjGEOM_MESH]
    assert cylinder[:3] == ('ur5e/wrist_3_link', '', mujoco.mjtGeom.mjGEOM_CYLINDER)
    assert mujoco.mjtGeom.mjGEOM_CYLINDER not in m.geom_type and mujoco.mjtGeom.mjGEOM_MESH not in m.geom_type


def test_the_left_out_links_touch_the_cubes_of_double_play_only():
    """What leaving the links out costs, counted on OGBench's play (C MuJoCo, its full model; p_stack at
    the top of the recipe's range): no link touches the cube in cube-single, and in cube-double a
    finger link touches a cube (measured: 119 of 20,020 steps, the spring links, followers and the
    base; 26 of those states in the 3 episodes here), and no arm capsule (the MJX model leaves their
    contacts out) touches a cube in either. Counting the boxes the same way finds the pads' touches,
    so the count sees contacts. docs/physics.md says what these touches do."""
    left_out = ('mesh', 'cylinder', 'capsule')
    assert ogbench_play_touches('single', 2, 1001, seed=0, geom_types=left_out) == []
    double = ogbench_play_touches('double', 3, 1001, seed=0, geom_types=left_out)
    bodies = {b for _, touches in double for b, _ in touches}
    assert double and bodies <= {f'ur5e/robotiq/{s}_{link}' for s in ('right', 'left')
                                 for link in ('driver', 'coupler', 'spring_link', 'follower')} | {'ur5e/robotiq/base'}
    pads = ogbench_play_touches('double', 1, 200, seed=0, geom_types=('box',), max_states=5)
    assert len(pads) == 5 and any(b.endswith('_pad') for _, t in pads for b, _ in t)


def test_unknown_env_type_is_an_error():
    with pytest.raises(ValueError, match='unknown cube env type'):
        cube_model.cube_spec('octagonal')


def _fk(m: mujoco.MjModel, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = mujoco.MjData(m)
    pos, quat = [], []
    for q in qs:
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        wxyz = np.zeros(4)
        mujoco.mju_mat2Quat(wxyz, d.site_xmat[0])
        pos.append(d.site_xpos[0].copy())
        quat.append(wxyz)
    return np.asarray(pos), np.asarray(quat)


def _reset_targets(ref, rng, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Attachment-site targets as OGBench's initialize_arm draws them: the pinch site uniform in the
    arm's sampling box, pointing down, at a uniform yaw."""
    from ogbench.manipspace import lie

    pos, quat = [], []
    for _ in range(n):
        yaw = rng.uniform(-np.pi, np.pi)
        pinch = lie.SE3.from_rotation_and_translation(lie.SO3.from_z_radians(yaw) @ ref._effector_down_rotation,
                                                      rng.uniform(*ref._arm_sampling_bounds))
        attach = pinch @ ref._T_pa
        pos.append(attach.translation())
        quat.append(attach.rotation().wxyz)
    return np.asarray(pos), np.asarray(quat)


@pytest.mark.parametrize('case', ['near', 'reset'])
def test_ik_equals_ogbench_diff_ik_controller(case):
    """From the same arm angles and target poses, the JAX IK (float32) gives OGBench's
    DiffIKController's angles (float64): targets a small move away ('near', converged within the
    tolerances), and the evaluation reset's random poses solved from home ('reset'). Measured on
    256 of each: max |dq| 1.2e-6 / 1.0e-6 rad. (Far targets through near-singular poses diverge
    between float32 and float64 under damping 1e-12; the env never asks for those.)"""
    import jax
    import jax.numpy as jnp

    from hgr_mjx.envs.manipspace import arm_ik

    ref = gymnasium.make('cube-single-v0').unwrapped
    ref.reset(seed=0)
    rng = np.random.default_rng(1)
    home = ref._home_qpos
    if case == 'near':
        start = home + rng.uniform(-0.3, 0.3, (32, 6))
        pos, quat = _fk(ref._ik._model, home + rng.uniform(-0.6, 0.6, (32, 6)))
    else:
        start = np.tile(home, (32, 1))
        pos, quat = _reset_targets(ref, rng, 32)
    expected = np.asarray([ref._ik.solve(pos=p, quat=q, curr_qpos=s) for p, q, s in zip(pos, quat, start)])
    arm = arm_ik.make_arm(cube_model.arm_ik_model())
    got = jax.jit(jax.vmap(lambda p, q, s: arm_ik.solve(arm, p, q, s)))(
        jnp.asarray(pos, jnp.float32), jnp.asarray(quat, jnp.float32), jnp.asarray(start, jnp.float32))
    np.testing.assert_allclose(np.asarray(got), expected, atol=1e-5)


def test_action_pipeline_equals_ogbench_set_control():
    """From OGBench's own states (reset, then random actions), the JAX pipeline gives the arm
    targets and gripper ctrl that OGBench's set_control writes; T_pa equals OGBench's."""
    import jax
    import jax.numpy as jnp

    from hgr_mjx.envs.manipspace import arm_control

    ref = gymnasium.make('cube-single-v0').unwrapped
    ref.reset(seed=3)
    ctl = arm_control.make_control(cube_model.cube_model('single'), cube_model.arm_ik_model())
    np.testing.assert_allclose(np.asarray(ctl.pa_pos), ref._T_pa.translation(), atol=1e-7)
    np.testing.assert_allclose(np.abs(np.asarray(ctl.pa_quat) @ ref._T_pa.rotation().wxyz), 1.0, atol=1e-6)
    fn = jax.jit(lambda *x: arm_control.controls(ctl, *x))
    pinch, driver = ref._pinch_site_id, ref._gripper_opening_joint_id
    rng = np.random.default_rng(0)
    for t in range(12):
        action = rng.uniform(-1, 1, 5) * (1.0 if t % 3 else 3.0)  # some beyond [-1, 1]: clipped targets
        d = ref.data
        inputs = (action, d.site_xpos[pinch], d.site_xmat[pinch].reshape(3, 3), d.qpos[ref._arm_joint_ids],
                  d.qpos[driver])
        arm, gripper = fn(*(jnp.asarray(x, jnp.float32) for x in inputs))
        ref.step(action)  # set_control (OGBench does not clip the action), then physics
        np.testing.assert_allclose(np.asarray(arm), d.ctrl[ref._arm_actuator_ids], atol=2e-5)
        np.testing.assert_allclose(float(gripper), d.ctrl[ref._gripper_actuator_ids][0], atol=1e-3)

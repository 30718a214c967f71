"""Builds the MuJoCo model of OGBench's cube tasks (UR5e arm, Robotiq 2F-85 gripper, N cubes).

OGBench assembles its scene with dm_control's mjcf from XML files that ship in the `ogbench`
package (`ogbench/manipspace/descriptions/`). Here the same files are read at run time and
assembled with `mujoco.MjSpec`: the gripper attached at the arm's `attachment_site` (names
prefixed `ur5e/robotiq/`), the arm attached to the floor-and-walls arena (`ur5e/`), then the
cubes of `cube_outer.xml`/`cube_inner.xml`, as OGBench's `CubeEnv.add_objects` places them.

Changes for MJX, each checked by `tests/test_cube_model.py` against OGBench's compiled model:
  * visual geoms (contype = conaffinity = 0: the meshes, the cube targets' ghosts) are left out,
    as for the mazes; lights and cameras too;
  * the 10 gripper collision meshes and the wrist_3 collision cylinder are left out, i.e. their
    collisions are off: MJX has no cylinder-mesh or cylinder-box collision, and with them off
    OGBench's play oracle succeeds as often as with them (spec/mjx-notes.md). The finger pads
    (boxes) and the arm's capsules still collide;
  * the three bodies whose inertia OGBench derives from meshes (base_mount, both silicone pads)
    get those derived inertials explicitly (`_MESH_INERTIALS`), so that no mesh file is read;
  * the physics options are set explicitly instead of inherited through attachment.
The arm gains are OGBench's effective ones (kp set by `post_compilation`, kd left at the XML's).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import os

import mujoco

NUM_CUBES = {'single': 1, 'double': 2, 'triple': 3, 'quadruple': 4}

# OGBench's ManipSpaceEnv.post_compilation: kp = gainprm[0] = -biasprm[1]. It also writes -kp / 10
# into gainprm[2], which a fixed-gain actuator ignores (kept, so the fields equal OGBench's), so kd
# stays the XML's biasprm[2]: 400, 400, 400, 100, 100, 100.
ARM_KP = (4500.0, 4500.0, 4500.0, 2000.0, 2000.0, 500.0)

# (mass, ipos, iquat, diaginertia) of the bodies whose inertia OGBench's MuJoCo computes from
# mesh geoms, as its compiled model has them (mujoco 3.17).
_MESH_INERTIALS = {
    'robotiq/base_mount': (0.15000285516377976, (-3.6058359582141568e-04, 8.5362748009374276e-05, -5.9199141450506514e-05),
                           (-5.129174394465363e-04, 7.060997624936067e-01, 5.329903636925315e-04, 7.081119814291021e-01),
                           (1.0234548905162206e-04, 5.3599687185309639e-05, 5.2171763105066827e-05)),
    'robotiq/right_silicone_pad': (0.00130281183947965, (0.0, -5.7999999523162798e-03, 1.8517375274782567e-02),
                                   (0.707106781186548, 0.0, 0.0, 0.707106781186548),
                                   (2.0080432113253109e-07, 1.4953600644593616e-07, 5.1824181005175149e-08)),
}
_MESH_INERTIALS['robotiq/left_silicone_pad'] = _MESH_INERTIALS['robotiq/right_silicone_pad']

# the initial layout of cube_inner.xml and CubeEnv.add_objects: cubes at x 0.3, their targets at x 0.45
CUBE_SPACING, CUBE_X, TARGET_X, CUBE_Z = 0.1, 0.3, 0.45, 0.02


@dataclasses.dataclass(frozen=True)
class Options:
    """The physics options: OGBench's compiled model's, and the solver caps of the MJX model alone."""

    timestep: float = 0.002
    substeps: int = 25  # per control step of 0.05 s
    iterations: int = 100  # Newton iterations (MuJoCo's default, which OGBench keeps)
    ls_iterations: int = 50  # line-search iterations (C MuJoCo's line search capped at 8 throws the cubes)
    # MJX's caps (cube_step.advance_model; the C MuJoCo model keeps the two above). Under vmap MJX
    # runs every line-search step of every Newton iteration, as long as the batch's slowest lane:
    # up to 100 x 50 per substep. Over OGBench's play replayed in float32 the capped MJX replay stays
    # within 3.1e-6 m of the uncapped one (docs/physics.md, "Solver caps: MJX only";
    # benchmarks/results/cube_solver_caps_cpu.json).
    mjx_iterations: int = 8
    mjx_ls_iterations: int = 8
    # Whether the UR5e's 8 collision capsules collide in the MJX model (OGBench's, and the C MuJoCo
    # model here: yes). Off, they free 111 of cube-single's 179 contact slots (127 of cube-double's 235)
    # and their constraint rows, which the solver pays for in every lane: with the gripper held pointing
    # down inside OGBench's workspace the capsules stay clear of the floor, the pads, each other and a
    # stack of two cubes, and over OGBench's play they touch nothing in C MuJoCo (docs/physics.md,
    # "Arm capsules: C MuJoCo only"; benchmarks/cube_arm_clearance.py).
    mjx_arm_contacts: bool = False


def arm_capsules(mj: mujoco.MjModel) -> list[int]:
    """The ids of the UR5e's colliding capsules (on the arm's bodies, not the gripper's)."""
    return [g for g in range(mj.ngeom) if mj.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE
            and (mj.geom_contype[g] or mj.geom_conaffinity[g]) and mj.body(mj.geom_bodyid[g]).name.startswith('ur5e/')
            and not mj.body(mj.geom_bodyid[g]).name.startswith('ur5e/robotiq/')]


def descriptions_dir() -> str:
    """Where the installed `ogbench` package keeps its manipulation assets."""
    spec = importlib.util.find_spec('ogbench')  # found, not imported: importing it would load dm_control
    if spec is None or not spec.submodule_search_locations:  # pragma: no cover - ogbench is a dependency
        raise ImportError("cube tasks read OGBench's arm, gripper and cube assets from the `ogbench` package: "
                          "pip install ogbench==1.2.2")
    path = os.path.join(spec.submodule_search_locations[0], 'manipspace', 'descriptions')
    if not os.path.isdir(path):
        raise FileNotFoundError(f"the ogbench package has no manipulation assets at {path}")
    return path


def _strip(spec: mujoco.MjSpec, geom_types) -> None:
    """Delete the geoms of `geom_types` and every mesh asset."""
    for geom in list(spec.geoms):
        if geom.type in geom_types:
            spec.delete(geom)
    for mesh in list(spec.meshes):
        spec.delete(mesh)


def cube_spec(env_type: str, opts: Options = Options(), visual: bool = False) -> mujoco.MjSpec:
    """The MjSpec of cube-<env_type> (single, double, triple, quadruple), ready to compile.

    visual=True keeps OGBench's meshes and the arena's lights, for pictures only (`cube_render`):
    the same bodies and joints, so its qpos is the physics model's.
    """
    if env_type not in NUM_CUBES:
        raise ValueError(f'unknown cube env type {env_type!r}; expected one of {sorted(NUM_CUBES)}')
    d = descriptions_dir()
    arena = mujoco.MjSpec.from_file(os.path.join(d, 'floor_wall.xml'))
    arm = mujoco.MjSpec.from_file(os.path.join(d, 'universal_robots_ur5e', 'ur5e.xml'))
    gripper = mujoco.MjSpec.from_file(os.path.join(d, 'robotiq_2f85', '2f85.xml'))

    # Before attaching: every mesh geom goes (visual meshes, and the gripper's collision meshes),
    # and so does the arm's only cylinder, the wrist_3 collision geom.
    if not visual:
        _strip(gripper, (mujoco.mjtGeom.mjGEOM_MESH,))
        _strip(arm, (mujoco.mjtGeom.mjGEOM_MESH, mujoco.mjtGeom.mjGEOM_CYLINDER))
    for light in list(arm.lights):  # OGBench removes the arm's lights
        arm.delete(light)
    for s in (arena, arm, gripper):  # the same options everywhere: attaching then has no conflicts
        _set_options(s, opts)
    arm.attach(gripper, prefix='robotiq/', site=arm.site('attachment_site'))
    arena.attach(arm, prefix='ur5e/', frame=arena.worldbody.add_frame())
    if not visual:  # the arena's and the gripper's lights (pictures only)
        for light in list(arena.lights):
            arena.delete(light)

    for name, (mass, ipos, iquat, inertia) in _MESH_INERTIALS.items():
        body = arena.body('ur5e/' + name)
        body.explicitinertial = True
        body.mass, body.ipos, body.iquat, body.inertia = mass, ipos, iquat, inertia

    # Effective arm gains (module docstring).
    arm_acts = [a for a in arena.actuators if not a.name.startswith('ur5e/robotiq/')]
    for act, kp in zip(arm_acts, ARM_KP, strict=True):
        act.gainprm[0], act.gainprm[2], act.biasprm[1] = kp, -kp / 10, -kp

    _add_cubes(arena, d, NUM_CUBES[env_type])
    return arena


def _set_options(spec: mujoco.MjSpec, opts: Options) -> None:
    o = spec.option
    o.timestep = opts.timestep
    o.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    o.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    o.impratio = 10.0
    o.iterations = opts.iterations
    o.ls_iterations = opts.ls_iterations


def _add_cubes(arena: mujoco.MjSpec, d: str, n: int) -> None:
    """CubeEnv.add_objects: cube i at y = -0.05 (n - 1) + 0.1 i (x, z of `cube_inner.xml`), its
    mocap target beside it; the geom and site of `cube_outer.xml`'s class `cube`. The targets'
    ghost geoms are visual and left out."""
    cls = mujoco.MjSpec.from_file(os.path.join(d, 'cube_outer.xml')).find_default('cube')
    for i in range(n):
        y = -CUBE_SPACING / 2 * (n - 1) + CUBE_SPACING * i
        cube = arena.worldbody.add_body(name=f'object_{i}', pos=(CUBE_X, y, CUBE_Z))
        cube.add_freejoint(name=f'object_joint_{i}')
        cube.add_geom(name=f'object_{i}', type=cls.geom.type, size=cls.geom.size, density=cls.geom.density,
                      solref=cls.geom.solref, contype=cls.geom.contype, conaffinity=cls.geom.conaffinity,
                      group=cls.geom.group, rgba=cls.geom.rgba)
        cube.add_site(name=f'com_{i}', type=cls.site.type, size=cls.site.size, group=cls.site.group)
        arena.worldbody.add_body(name=f'object_target_{i}', pos=(TARGET_X, y, CUBE_Z), mocap=True)


def cube_model(env_type: str, opts: Options = Options()) -> mujoco.MjModel:
    """The compiled C MuJoCo model of cube-<env_type>."""
    return cube_spec(env_type, opts).compile()


def arm_ik_model() -> mujoco.MjModel:
    """OGBench's IK model: the bare UR5e arm (its own file, no gripper), as `DiffIKController` uses it."""
    spec = mujoco.MjSpec.from_file(os.path.join(descriptions_dir(), 'universal_robots_ur5e', 'ur5e.xml'))
    _strip(spec, (mujoco.mjtGeom.mjGEOM_MESH,))
    return spec.compile()

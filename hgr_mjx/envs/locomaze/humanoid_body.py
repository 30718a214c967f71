"""OGBench's humanoid (the DMC humanoid) in MJX: its model, reset, step and observation.

The model is OGBench's `locomaze/assets/humanoid.xml`, read from the installed `ogbench` package
at run time and edited with `mujoco.MjSpec`: the maze's walls and floor are added as OGBench's
`update_tree` adds them (`maze_type`; None = the open floor of the online env), and
  * the 34 sensors are removed. OGBench observes only `torso_subtreelinvel`, and the touch,
    force/torque and accelerometer sensors would make MJX compute contact forces in every
    substep; the subtree velocity is computed directly (`mjx.subtree_vel`), which equals the
    sensor (tests/test_humanoid_parity.py). This is a stated deviation (docs/deviations.md);
  * lights and cameras are removed (pictures only), as for the other envs.
Step: ctrl = a, 5 Euler substeps of 0.005 s (DMC-style stepping in OGBench, which equals 5 plain
steps followed by a position/velocity pass at the new state, from which the observation is read).
"""

from __future__ import annotations

import importlib.util
import os

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from hgr_mjx.envs.locomaze.maps import MAZE_HEIGHT, MAZE_UNIT, OFFSET, maze_map
from hgr_mjx.envs.locomaze.mjcf import WALL_GEOM_PREFIX

SUBSTEPS = 5
TORSO, HEAD = 1, 2  # body ids
EXTREMITIES = (16, 10, 13, 7)  # left_hand, left_foot, right_hand, right_foot
ROOT_Z = 1.5
RESET_CANDIDATES = 16  # random poses drawn per reset; the first without contacts is taken
OBS_SIZE = 69


def asset_path() -> str:
    """OGBench's humanoid.xml inside the installed `ogbench` package."""
    spec = importlib.util.find_spec('ogbench')
    if spec is None or not spec.submodule_search_locations:  # pragma: no cover - ogbench is a dependency
        raise ImportError("humanoid tasks read OGBench's humanoid.xml from the `ogbench` package: pip install ogbench")
    path = os.path.join(spec.submodule_search_locations[0], 'locomaze', 'assets', 'humanoid.xml')
    if not os.path.exists(path):
        raise FileNotFoundError(f'the ogbench package has no humanoid model at {path}')
    return path


# Solver caps of HumanoidMaze and HumanoidDirection (line-search steps, Newton iterations), against MuJoCo's
# 50 and 100. In C MuJoCo no state of a census of 14,400 flailing steps beside walls needed more than 11
# iterations or 10 line-search evaluations, and capping at 16:16 moved none; in MJX one env step from 1223 of
# them moves by at most 3.9e-3 (the median gap to C MuJoCo is unchanged), and the env steps 2.2x faster at
# batch 8192 on an H200 (`docs/physics.md`).
LS_ITERATIONS, SOLVER_ITERATIONS = 16, 16


def humanoid_model(maze_type: str | None = None, max_geom_pairs: int | None = None,
                   max_contact_points: int | None = None, ls_iterations: int | None = None,
                   solver_iterations: int | None = None) -> mujoco.MjModel:
    """OGBench's humanoid in a maze (None: on the open floor), without sensors, lights and cameras.
    The caps are as in `mjcf` (MJX's numerics, the solver options)."""
    spec = mujoco.MjSpec.from_file(asset_path())
    for s in list(spec.sensors):
        spec.delete(s)
    for light in list(spec.lights):
        spec.delete(light)
    for cam in list(spec.cameras):
        spec.delete(cam)
    if maze_type is not None:
        walls = maze_map(maze_type)
        rows, cols = walls.shape
        half, z = MAZE_UNIT / 2, MAZE_HEIGHT / 2 * MAZE_UNIT
        for i in range(rows):
            for j in range(cols):
                if walls[i, j] == 1:
                    spec.worldbody.add_geom(name=f'{WALL_GEOM_PREFIX}_{i}_{j}', type=mujoco.mjtGeom.mjGEOM_BOX,
                                            pos=[j * MAZE_UNIT - OFFSET, i * MAZE_UNIT - OFFSET, z],
                                            size=[half, half, z], contype=1, conaffinity=1)
        floor = spec.geom('floor')
        floor.pos = [2 * (cols - 3), 2 * (rows - 3), 0]
        floor.size = [2 * cols, 2 * rows, 0.2]
    if max_geom_pairs is not None:
        spec.add_numeric(name='max_geom_pairs', data=[int(max_geom_pairs)])
    if max_contact_points is not None:
        spec.add_numeric(name='max_contact_points', data=[int(max_contact_points)])
    if ls_iterations is not None:
        spec.option.ls_iterations = int(ls_iterations)
    if solver_iterations is not None:
        spec.option.iterations = int(solver_iterations)
    return spec.compile()


def physics_step(model: mjx.Model, data: mjx.Data, action: jax.Array) -> mjx.Data:
    """One env step: ctrl = a, 5 Euler substeps, then the position and velocity pass at the new
    state that the observation reads (xpos, xmat, subtree_linvel)."""
    data = data.replace(ctrl=action.astype(jnp.float32))
    data = jax.lax.fori_loop(0, SUBSTEPS, lambda _, d: mjx.step(model, d), data)
    return observed_pass(model, data)


def observed_pass(model: mjx.Model, data: mjx.Data) -> mjx.Data:
    """Kinematics, centres of mass, com velocities and subtree velocities at (qpos, qvel)."""
    data = mjx.kinematics(model, data)
    data = mjx.com_pos(model, data)
    data = mjx.com_vel(model, data)
    return mjx.subtree_vel(model, data)


def observe(data: mjx.Data) -> jax.Array:
    """OGBench's 69-D observation (`HumanoidEnv.get_ob`) of a state after `observed_pass`."""
    torso_pos, torso_frame = data.xpos[TORSO], data.xmat[TORSO]
    limbs = jnp.concatenate([(data.xpos[b] - torso_pos) @ torso_frame for b in EXTREMITIES])
    return jnp.concatenate([data.qpos[:2], data.qpos[7:], data.xpos[HEAD, 2:3], limbs, torso_frame[2],
                            data._impl.subtree_linvel[TORSO], data.qvel])  # mujoco-mjx 3.17: in the JAX impl


def random_pose(mj_model: mujoco.MjModel, key: jax.Array) -> tuple[jax.Array, jax.Array]:
    """One draw of OGBench's (maze) `reset_model`: root at (0, 0, 1.5) with a normalised U[0, 1]^4
    quaternion, hinges uniform in their ranges, qvel = 0.1 N(0, 1)."""
    k_quat, k_joint, k_vel = jax.random.split(key, 3)
    quat = jax.random.uniform(k_quat, (4,))
    quat = quat / jnp.linalg.norm(quat)
    lo, hi = (jnp.asarray(mj_model.jnt_range[1:, i], jnp.float32) for i in (0, 1))
    hinges = jax.random.uniform(k_joint, lo.shape, minval=lo, maxval=hi)
    qpos = jnp.concatenate([jnp.array([0.0, 0.0, ROOT_Z]), quat, hinges])
    return qpos, 0.1 * jax.random.normal(k_vel, (mj_model.nv,))


def has_contact(model: mjx.Model, data: mjx.Data) -> jax.Array:
    """Whether any geoms touch at (qpos) (C MuJoCo's ncon > 0; the humanoid's margins are 0)."""
    data = mjx.collision(model, mjx.kinematics(model, data))
    return jnp.any(data._impl.contact.dist < 0.0)  # mujoco-mjx 3.17 keeps the contacts in the JAX impl


def reset_data(model: mjx.Model, mj_model: mujoco.MjModel, key: jax.Array, velocity_noise: bool = True) -> mjx.Data:
    """OGBench's `reset_model` on device: its rejection loop (redraw while any geoms touch) as
    RESET_CANDIDATES draws of which the first without contacts is taken (the last if all touch,
    which with 75 % of draws clean happens once in 4e9 resets). velocity_noise=False: qvel = 0, as
    the online env's `reset_model` leaves it."""
    qpos, qvel = jax.vmap(lambda k: random_pose(mj_model, k))(jax.random.split(key, RESET_CANDIDATES))
    qvel = qvel if velocity_noise else jnp.zeros_like(qvel)
    base = mjx.make_data(model)
    touching = jax.vmap(lambda q: has_contact(model, base.replace(qpos=q)))(qpos)
    pick = jnp.where(jnp.any(~touching), jnp.argmax(~touching), RESET_CANDIDATES - 1)
    return observed_pass(model, base.replace(qpos=qpos[pick], qvel=qvel[pick]))


def state_pass(model: mjx.Model, qpos: jax.Array, qvel: jax.Array) -> mjx.Data:
    """An MJX state at (qpos, qvel), with the pass the observation reads."""
    return observed_pass(model, mjx.make_data(model).replace(qpos=qpos.astype(jnp.float32),
                                                             qvel=qvel.astype(jnp.float32)))


def c_observation(mj_model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """The same observation from a C MuJoCo state after mj_forward (for tests and benchmarks)."""
    mujoco.mj_subtreeVel(mj_model, data)
    frame = data.xmat[TORSO].reshape(3, 3)
    limbs = np.concatenate([(data.xpos[b] - data.xpos[TORSO]) @ frame for b in EXTREMITIES])
    return np.concatenate([data.qpos[:2], data.qpos[7:], data.xpos[HEAD, 2:3], limbs, frame[2],
                           data.subtree_linvel[TORSO], data.qvel])

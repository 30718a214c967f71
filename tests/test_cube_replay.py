"""The cube physics over whole episodes: OGBench's play oracle recorded on C MuJoCo (the `ogbench`
package), its actuator controls replayed through the MJX env (`CubeEnv.replay`, float32). Every
cube must stay within 2 cm of C MuJoCo's, below twice C MuJoCo's largest cube speed, and on the
table. `mjx.step` in place of `cube_step.step` throws the first grasped cube of cube-double, which
this replay catches (docs/physics.md, "Cube")."""

from __future__ import annotations

import jax
import numpy as np
import pytest
from mujoco import mjx

from hgr_mjx.data.oracles.reference import c_contact_census, mjx_replay, ogbench_model, ogbench_play_controls
from hgr_mjx.envs.manipspace import cube
from hgr_mjx.envs.manipspace import model as cube_model

STEPS = 300  # three pick-and-place plans of OGBench's oracle
POS_BOUND = 0.02  # m
LIFTED = 0.05  # m: a cube this high is in the gripper


@pytest.fixture(scope='module', params=['single', 'double'])
def replayed(request):
    env = cube.make_cube(request.param)
    ref = ogbench_play_controls(request.param, STEPS, seed=0)
    return env, ref, mjx_replay(env, ref)


def test_replayed_cubes_follow_c_mujoco_over_whole_plans(replayed):
    """Measured (2-core CPU): at most 1.3 mm apart (single) and 1.5 mm (double) over the 300 steps,
    against 17 mm and 0.41 m with `mjx.step`."""
    env, ref, r = replayed
    qpos, pos, vel = r['qpos'], r['cube_pos'], r['cube_vel']
    ref_pos, ref_vel = env.cube_rows(ref['qpos'], ref['qvel'])
    assert ref['plan_end'].sum() >= 3 and ref_pos[:, :, 2].max() > LIFTED, 'the recording never lifted a cube'
    err = np.linalg.norm(pos - ref_pos, axis=-1)
    assert err.max() < POS_BOUND, (err.max(), np.unravel_index(err.argmax(), err.shape))
    assert np.abs(vel).max() < 2 * np.abs(ref_vel).max(), (np.abs(vel).max(), np.abs(ref_vel).max())
    on_table = jax.vmap(lambda q: env.on_table(env.reset_data().replace(qpos=q)))(qpos)
    assert np.all(np.asarray(on_table))


def test_c_contact_census_replays_the_recording_and_names_the_touching_pairs():
    """`reference.c_contact_census` on OGBench's model: its replay is the recording, bit for bit; the
    contacts of the cube's geoms are some of all contacts, each naming the cube, and a grasp shows as
    the cube touching the floor and all four pads."""
    ref = ogbench_play_controls('single', 60, seed=0)
    mj = ogbench_model('single')
    substeps = cube_model.Options().substeps
    counts, pairs, qpos, qvel = c_contact_census(mj, ref, substeps)
    np.testing.assert_array_equal(qpos, ref['qpos'])
    np.testing.assert_array_equal(qvel, ref['qvel'])
    cube_geom = [g for g in range(mj.ngeom) if mj.body(mj.geom_bodyid[g]).name == 'object_0']
    mine, my_pairs, _, _ = c_contact_census(mj, ref, substeps, cube_geom)
    assert len(counts) == len(mine) == 60 * substeps and np.all(mine <= counts) and mine.max() > 0
    assert set(my_pairs) < set(pairs) and all('object_0' in p.split('-') for p in my_pairs)
    assert all(0 < n <= pairs[p] for p, n in my_pairs.items()) and max(my_pairs.values()) <= len(counts)
    assert {f'object_0-ur5e/robotiq/{side}_pad{k}' for side in ('left', 'right') for k in (1, 2)} | {
        'floor-object_0'} <= set(my_pairs)


def test_mjx_step_throws_the_grasped_cube_of_cube_double():
    """The negative control: the same replay with `mjx.step` substeps leaves C MuJoCo's cube by tens
    of centimetres within the first grasp (step ~30), so the bounds above can fail."""
    env = cube.make_cube('double')
    ref = ogbench_play_controls('double', 50, seed=0)
    qpos, qvel = jax.jit(lambda q, v, c: env.replay(q, v, c, substep=mjx.step))(ref['qpos0'], ref['qvel0'], ref['ctrl'])
    pos, vel = env.cube_rows(np.asarray(qpos), np.asarray(qvel))
    ref_pos, ref_vel = env.cube_rows(ref['qpos'], ref['qvel'])
    assert np.linalg.norm(pos - ref_pos, axis=-1).max() > 0.1
    assert np.abs(vel).max() > 2 * np.abs(ref_vel).max()

"""The batched cube play collector (data/collectors/play.py) against OGBench's own generator on C MuJoCo: a short
run of each (3 episodes of 200 steps: two plans each), its file and its statistics; and the closed
loop on both envs: the play oracle in the MJX env puts its cube on target in at least 90 % of its
plans (OGBench's generator: 96 % on cube-double). The collector's chunk compiles once per env, in
the module fixtures; a long comparison, enough plans to tell 0.9 from 0.96, is
`benchmarks/cube_play.py` on a GPU."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from hgr_mjx.data import collectors, recipes
from hgr_mjx.data.collectors import play
from hgr_mjx.data.dataset import from_npz, load_stored
from hgr_mjx.data.generate import generate_dataset
from hgr_mjx.data.oracles.reference import ogbench_play
from hgr_mjx.envs.manipspace import cube
from hgr_mjx.envs.registry import make_env

LENGTH = 200  # two plans of 87-90 steps, never three
EPISODES = 2  # training episodes; the validation file holds one more


@pytest.fixture(scope='module')
def generated(tmp_path_factory):
    path = str(tmp_path_factory.mktemp('cube') / 'cube-single-play-v0.npz')
    info = generate_dataset('cube-single-play-v0', path, seed=0, num_episodes=EPISODES, episode_length=LENGTH,
                            chunk_steps=LENGTH)
    return path, info


@pytest.fixture(scope='module')
def generated_double():
    """cube-double's statistics over 2 episodes of 300 steps (three plans each, both cubes handled),
    collected without a file: no validation episode to step beside them (the closed loop needs the plans
    only, and the batched step costs in proportion to the episodes on a CPU)."""
    recipe = dataclasses.replace(recipes.get('cube-double-play-v0'), episode_length=300)
    env = make_env(recipe.env_name, terminate_at_goal=False)
    rows = collectors.collect(env, recipe, jax.random.PRNGKey(0), 2, chunk_steps=300)
    return dict(play.stats(recipe, rows, 2), num_train_episodes=2)


@pytest.fixture(scope='module')
def reference():
    rows = ogbench_play('single', EPISODES + 1, LENGTH, seed=0)
    return rows, play.play_stats(rows['observations'], rows['plan_end'], rows['plan_success'], 1, LENGTH)


def test_play_file_is_in_ogbenchs_format(generated):
    path, info = generated
    rows = load_stored(path)
    assert sorted(rows) == ['actions', 'observations', 'qpos', 'qvel', 'terminals']
    assert rows['observations'].shape == (EPISODES * LENGTH, 28) and rows['actions'].shape == (EPISODES * LENGTH, 5)
    env = cube.CubeEnv('single')
    assert rows['qpos'].shape[1] == env.mj_model.nq and rows['qvel'].shape[1] == env.mj_model.nv
    assert np.flatnonzero(rows['terminals']).tolist() == [LENGTH - 1, 2 * LENGTH - 1]
    assert np.all(np.abs(rows['actions']) <= 1.0)
    # The stored physics state is the one the observation was made from.
    q = rows['qpos'][:, env.cube_qpos[0]: env.cube_qpos[0] + 3]
    np.testing.assert_allclose((q - np.asarray(cube.XYZ_CENTER)) * cube.XYZ_SCALE, rows['observations'][:, 19:22],
                               atol=1e-5)
    np.testing.assert_allclose(rows['qpos'][:, env.arm_qpos], rows['observations'][:, :6], atol=1e-6)
    assert from_npz(path, obs_dim=28, action_dim=5).observations.shape[0] == EPISODES * LENGTH
    assert info['recipe']['episode_length'] == LENGTH and info['num_train_episodes'] == EPISODES


def test_play_statistics_match_ogbenchs_generator(generated, reference):
    """Two pick-place cycles per episode on both; the oracle's cube on target at most plan ends; the
    gripper closed for a similar share of rows; the cubes visit a similar share of the table. The
    bounds allow for 2-3 episodes a side; `benchmarks/cube_play.py` compares long runs."""
    _, ours = generated
    _, ref = reference
    assert ours['pick_place_cycles_per_episode'] == ref['pick_place_cycles_per_episode'] == 2.0
    assert ours['oracle_success'] >= 0.75 and ref['oracle_success'] >= 0.75, (ours, ref)
    assert abs(ours['gripper_closed_fraction'] - ref['gripper_closed_fraction']) < 0.1, (ours, ref)
    assert 0.2 < ours['gripper_closed_fraction'] < 0.6
    assert ours['cube_coverage'] > 0.0 and abs(ours['cube_coverage'] - ref['cube_coverage']) < 0.1, (ours, ref)


def test_play_actions_follow_ogbenchs_action_statistics(generated, reference):
    """Per action dimension, the mean |a| and the saturated share of the two generators agree."""
    rows = load_stored(generated[0])
    ref = reference[0]['actions']
    for d in range(5):
        a, b = np.abs(rows['actions'][:, d]), np.abs(ref[:, d])
        assert abs(a.mean() - b.mean()) < 0.12, (d, a.mean(), b.mean())
        assert abs(np.mean(a > 0.999) - np.mean(b > 0.999)) < 0.12, d


def test_the_play_oracle_succeeds_in_the_mjx_env_on_both_cube_envs(generated, generated_double):
    """The closed loop at CPU size: every plan of cube-single's 4 succeeds, at most one of
    cube-double's 6 fails (measured: 5 of 6; 11 of 12 over 4 episodes). Six plans cannot tell 0.9
    from 0.96: at OGBench's 0.96 two or more failures in six have a 2 % chance, and with mjx.step
    substeps float32 MJX solved 0 of 25. The 90 % bar over hundreds of plans is
    `benchmarks/cube_play.py`'s, on a GPU."""
    single, double = generated[1], generated_double
    assert single['pick_place_cycles_per_episode'] * single['num_train_episodes'] == 2 * EPISODES
    assert single['oracle_success'] == 1.0, single
    assert double['pick_place_cycles_per_episode'] * double['num_train_episodes'] == 6, double
    assert double['oracle_success'] >= 5 / 6 - 1e-3, double

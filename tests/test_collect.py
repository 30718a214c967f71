"""The batched collectors follow OGBench's recipe: layout, oracle, noise, goals, coverage, CLI."""

from __future__ import annotations

import dataclasses
import json
import os

import gymnasium
import jax
import numpy as np
import ogbench.locomaze  # noqa: F401
import pytest

from hgr_mjx.data import collectors, generate, recipes, store
from hgr_mjx.data.__main__ import main as data_cli
from hgr_mjx.envs.locomaze import maps
from hgr_mjx.envs.registry import make_env
from tests.conftest import TEST_EPISODES

MEDIUM = maps.maze_tables('medium')


@pytest.fixture(scope='module')
def collected():
    """Raw collector output (with directions and goals), same shapes as the `generated` files."""
    out = {}

    def get(dataset_type):
        if dataset_type not in out:
            recipe = recipes.get(f'pointmaze-medium-{dataset_type}-v0')
            env = make_env(recipe.env_name, terminate_at_goal=False)
            n = TEST_EPISODES[dataset_type]
            out[dataset_type] = (recipe, collectors.collect(env, recipe, jax.random.PRNGKey(7), n + max(n // 10, 1)))
        return out[dataset_type]

    return get


@pytest.mark.parametrize('dataset_type', ['navigate', 'stitch', 'explore'])
def test_layout_matches_recipe(generated, dataset_type):
    path, info = generated(dataset_type)
    recipe = recipes.get(f'pointmaze-medium-{dataset_type}-v0')
    n = TEST_EPISODES[dataset_type]
    for p, episodes in ((path, n), (store.val_path(path), max(n // 10, 1))):
        with np.load(p) as f:
            assert sorted(f.files) == ['actions', 'observations', 'qpos', 'qvel', 'terminals']
            term = f['terminals']
            assert term.dtype == bool and f['observations'].dtype == np.float32
            assert term.shape == (episodes * recipe.episode_length,)
            expected = np.zeros(recipe.episode_length, bool)
            expected[-1] = True
            np.testing.assert_array_equal(term, np.tile(expected, episodes))
            assert np.all(np.abs(f['actions']) <= 1.0)
    with open(path[:-4] + '.json') as f:
        sidecar = json.load(f)
    assert sidecar['seed'] == 1 and sidecar['recipe']['dataset_type'] == dataset_type
    assert sidecar['num_train_episodes'] == n and 'hgr_mjx_version' in sidecar


@pytest.mark.parametrize('dataset_type', ['navigate', 'explore'])
def test_action_noise_statistics(collected, dataset_type):
    recipe, rows = collected(dataset_type)
    d = rows['direction']
    norms = np.linalg.norm(d, axis=1)  # d / (|d| + 1e-6): just below 1 when the subgoal is very close
    assert np.all(norms <= 1 + 1e-5) and np.mean(norms > 1 - 1e-4) > 0.99
    residual = rows['actions'] - d
    rng = np.random.default_rng(0)
    reference = np.clip(d + rng.normal(0, recipe.noise, d.shape), -1, 1) - d  # same censoring
    np.testing.assert_allclose(residual.mean(0), reference.mean(0), atol=0.02)
    np.testing.assert_allclose(residual.std(0), reference.std(0), atol=0.02)
    clipped = np.mean(np.abs(rows['actions']) == 1.0)
    assert abs(clipped - np.mean(np.abs(reference + d) == 1.0)) < 0.02


@pytest.mark.parametrize('dataset_type', ['navigate', 'stitch'])
def test_directions_are_ogbench_oracle(collected, dataset_type):
    _, rows = collected(dataset_type)
    ref = gymnasium.make('pointmaze-medium-v0').unwrapped
    idx = np.random.default_rng(0).choice(len(rows['qpos']), 400, replace=False)
    for i in idx:
        xy, goal = rows['qpos'][i].astype(np.float64), rows['goal'][i].astype(np.float64)
        sub, _ = ref.get_oracle_subgoal(xy, goal)
        d = (sub - xy) / (np.linalg.norm(sub - xy) + 1e-6)
        np.testing.assert_allclose(rows['direction'][i], d, atol=1e-4)


def test_replay_in_ogbench_env(collected):
    recipe, rows = collected('navigate')
    length = recipe.episode_length
    ref = gymnasium.make('pointmaze-medium-v0').unwrapped
    ref.reset(seed=0)
    ref.set_state(rows['qpos'][0].astype(np.float64), rows['qvel'][0].astype(np.float64))
    np.testing.assert_array_equal(rows['observations'][:length], rows['qpos'][:length])  # no teleport here
    err = 0.0
    for t in range(length - 1):
        ref.step(rows['actions'][t].astype(np.float64))
        err = max(err, np.abs(ref.data.qpos - rows['observations'][t + 1]).max())
    assert err < 1e-4


def _ogbench_navigate_goals(episodes, seed=0):
    """Goals reached per 1001-row episode by OGBench's own generator loop (its env and oracle)."""
    np.random.seed(seed)
    env = gymnasium.make('pointmaze-medium-v0', terminate_at_goal=False, max_episode_steps=1001)
    u = env.unwrapped
    free, vertex = [tuple(c) for c in MEDIUM.free_cells], [tuple(c) for c in MEDIUM.vertex_cells]
    counts = []
    for _ in range(episodes):
        env.reset(options=dict(task_info=dict(init_ij=free[np.random.randint(len(free))],
                                              goal_ij=vertex[np.random.randint(len(vertex))])))
        done, n = False, 0
        while not done:
            sub, _ = u.get_oracle_subgoal(u.get_xy(), u.cur_goal_xy)
            d = (sub - u.get_xy()) / (np.linalg.norm(sub - u.get_xy()) + 1e-6)
            _, _, term, trunc, info = env.step(np.clip(d + np.random.normal(0, 0.5, 2), -1, 1))
            done = term or trunc
            if info['success']:
                n += 1
                u.set_goal(vertex[np.random.randint(len(vertex))])
        counts.append(n)
    return np.array(counts)


def test_navigate_goals_reached_like_ogbench(collected):
    _, rows = collected('navigate')
    ours = rows['goals_reached'].astype(float)
    theirs = _ogbench_navigate_goals(len(ours)).astype(float)
    spread = np.sqrt(ours.var() / len(ours) + theirs.var() / len(theirs))
    assert ours.mean() > 4, 'navigate data keeps reaching new goals through each episode'
    assert abs(ours.mean() - theirs.mean()) < 4 * spread + 0.5, (ours.mean(), theirs.mean())
    # Every goal is a vertex-cell centre plus U(-1, 1) noise.
    goal_cells = maps.xy_to_ij(rows['goal'])
    vertex = {tuple(c) for c in MEDIUM.vertex_cells}
    assert {tuple(c) for c in goal_cells} <= vertex
    assert np.all(np.abs(rows['goal'] - maps.ij_to_xy(goal_cells)) <= 1.0)


def test_navigate_covers_every_free_cell(collected):
    _, rows = collected('navigate')
    visited = {tuple(c) for c in maps.xy_to_ij(rows['observations'])}
    assert visited == {tuple(c) for c in MEDIUM.free_cells}


def test_stitch_goals_are_four_cells_away(collected):
    recipe, rows = collected('stitch')
    length = recipe.episode_length
    starts = maps.xy_to_ij(rows['observations'][::length])
    goals = maps.xy_to_ij(rows['goal'][::length])
    np.testing.assert_array_equal(rows['goal'][::length], rows['goal'][length - 1::length])  # fixed goal
    free = {tuple(c) for c in MEDIUM.free_cells}
    for s, g in zip(starts, goals):
        assert tuple(s) in free
        assert MEDIUM.dist[MEDIUM.flat(g), MEDIUM.flat(s)] == 4


def test_explore_redraws_direction_every_ten_steps(collected):
    recipe, rows = collected('explore')
    d = rows['direction'].reshape(-1, recipe.episode_length, 2)
    same = np.all(d[:, 1:] == d[:, :-1], axis=-1)  # same[:, t] compares t + 1 with t
    t = np.arange(1, recipe.episode_length)
    assert np.all(same[:, t % 10 != 0])
    assert not np.any(same[:, t % 10 == 0])


def test_cli_generate_and_errors(tmp_path, capsys):
    n = TEST_EPISODES['stitch']
    args = ['generate', '--dataset', 'pointmaze-medium-stitch', '--episodes', str(n), '--out', str(tmp_path)]
    assert data_cli(args) == 0
    path = tmp_path / 'pointmaze-medium-stitch-v0.npz'
    assert path.exists() and (tmp_path / 'pointmaze-medium-stitch-v0-val.npz').exists()
    assert (tmp_path / 'pointmaze-medium-stitch-v0.json').exists()
    assert data_cli(args) == 1  # exists, no --force
    assert data_cli(['generate', '--dataset', 'pointmaze-tiny-navigate']) == 2
    err = capsys.readouterr().err
    assert 'Unknown dataset' in err and 'pointmaze-medium-navigate-v0' in err
    assert data_cli(['list']) == 0


def test_failed_generation_leaves_no_file(tmp_path, monkeypatch):
    calls = []
    real = generate.save_stored

    def fail_on_val(path, arrays, compress=True):
        calls.append(path)
        if path.endswith('-val.npz'):
            raise OSError('disk full')
        real(path, arrays)

    monkeypatch.setattr(generate, 'save_stored', fail_on_val)
    path = str(tmp_path / 'pointmaze-medium-stitch-v0.npz')
    with pytest.raises(OSError):
        generate.generate_dataset('pointmaze-medium-stitch-v0', path, num_episodes=TEST_EPISODES['stitch'])
    assert len(calls) == 2 and os.listdir(tmp_path) == []


def test_collection_stats_count_goals_per_half_and_upright_ants():
    """The sidecar's goal rate per episode half (navigate) and the ant's upright fraction."""
    recipe = dataclasses.replace(recipes.get('antmaze-medium-navigate'), episode_length=11)
    goal = np.zeros((2, 11, 2))
    goal[0, 3:] = 1.0  # episode 0: goals reached at t = 2 (first half) and t = 7 (second half)
    goal[0, 8:] = 2.0
    goal[1, 9:] = 1.0  # episode 1: one goal, at t = 8
    qpos = np.zeros((22, 15))
    qpos[:, 3] = 1.0  # upright: identity quaternion
    qpos[:5, 3:7] = [0.0, 1.0, 0.0, 0.0]  # flipped: rotated by pi about x
    stats = collectors.get(recipe).stats(recipe, dict(goal=goal.reshape(22, 2), qpos=qpos), n_train=2)
    assert stats == dict(goals_reached_per_episode_half=[0.5, 1.0], upright_fraction=round(17 / 22, 4))
    point = dataclasses.replace(recipes.get('pointmaze-medium-stitch'), episode_length=11)
    assert collectors.get(point).stats(point, dict(goal=goal.reshape(22, 2), qpos=qpos[:, :2]), n_train=2) == {}

"""The product benchmarks on tiny inputs: they run, time, and write records with device, command and revision."""

from __future__ import annotations

import json
import sys

import pytest

from benchmarks import datagen, train_throughput


def test_datagen_keeps_only_whole_recipes(monkeypatch, tmp_path, capsys):
    """--keep writes into the dataset cache that training reads, so a partial dataset
    (--episodes below the recipe's N, or --episode-length below its L) is refused before anything is
    collected."""
    monkeypatch.setenv('HGR_MJX_CACHE', str(tmp_path / 'cache'))
    monkeypatch.setattr(sys, 'argv', ['datagen', '--dataset', 'pointmaze-medium-navigate-v0', '--keep',
                                      '--episodes', '2', '--out', str(tmp_path / 'results')])
    with pytest.raises(SystemExit):
        datagen.main()
    assert "--keep needs the recipe's 1000 episodes of 1001 rows" in capsys.readouterr().err
    assert not (tmp_path / 'cache').exists()


def test_datagen_keep_skips_a_dataset_training_already_finds(monkeypatch, tmp_path, capsys):
    """--keep generates only what is missing: a file where training would load it is left alone."""
    cache = tmp_path / 'cache'
    cache.mkdir()
    (cache / 'pointmaze-medium-navigate-v0.npz').write_bytes(b'kept')
    monkeypatch.setenv('HGR_MJX_CACHE', str(cache))
    monkeypatch.setenv('OGBENCH_DATA_DIR', str(tmp_path / 'no-ogbench'))
    monkeypatch.setattr(sys, 'argv', ['datagen', '--dataset', 'pointmaze-medium-navigate-v0', '--keep',
                                      '--out', str(tmp_path / 'results')])
    datagen.main()
    assert 'nothing generated' in capsys.readouterr().out
    assert (cache / 'pointmaze-medium-navigate-v0.npz').read_bytes() == b'kept'
    assert not (tmp_path / 'results').exists()


def test_train_throughput_times_every_agent_and_records_it(monkeypatch, tmp_path, capsys):
    """Tiny networks on the CPU (a check of the script, not a timing): one row per agent and seed
    count, finite metrics, and a record naming the device, the command and the revision."""
    monkeypatch.setattr(sys, 'argv', [train_throughput.__file__, '--small', '--scan-steps', '3', '--repeats', '1',
                                      '--episodes', '5', '--seeds', '2', '--agents', 'gcbc', 'hiql-contrastive',
                                      'contrastive', '--agent', 'inputs=drop-in', '--out', str(tmp_path)])
    train_throughput.main()
    (path,) = tmp_path.glob('train_throughput_*.json')
    rec = json.loads(path.read_text())
    assert [(r['agent'], r['seeds']) for r in rec['rows']] == [('gcbc', 2), ('hiql-contrastive', 2), ('contrastive', 2)]
    assert all(r['finite'] and r['steps_per_s'] > 0 for r in rec['rows'])
    assert rec['rows'][1]['overrides']['inputs'] == 'drop-in'
    assert 'inputs' not in rec['rows'][0]['overrides']
    assert rec['command'].startswith('python -m benchmarks.train_throughput --small')
    assert rec['git_revision'] and rec['versions']['device']


def test_contact_census_counts_what_the_caps_must_keep():
    """contact_caps' humanoid census: flailing C MuJoCo episodes reach the walls, every C MuJoCo
    contact of a collision function lies among its pairs with overlapping bounding spheres (so a pair
    cap at that count keeps it), and the per-condim counts add up to all contacts."""
    import mujoco
    import numpy as np

    from benchmarks import contact_caps
    from hgr_mjx.envs.locomaze.humanoid import HumanoidMaze

    env = HumanoidMaze('medium', terminate_at_goal=False, ls_iterations=None, solver_iterations=None)  # MuJoCo's limits
    rows = contact_caps.flail_rows(env, 3, 40, seed=0)
    assert rows['qpos'].shape == (120, 28) and rows['actions'].shape == (120, 21)
    model = env.mj_model
    census = contact_caps.group_census(model, rows['qpos'], rows['qvel'])
    assert census['pairs/capsule-box/3'].max() > 0 and not any('plane' in k for k in census)
    data, checked = mujoco.MjData(model), 0
    names = {int(t): mujoco.mjtGeom(int(t)).name[len('mjGEOM_'):].lower() for t in set(model.geom_type)}
    for i in range(len(rows['qpos'])):
        data.qpos[:], data.qvel[:] = rows['qpos'][i], rows['qvel'][i]
        mujoco.mj_forward(model, data)
        touching = {}
        for c in data.contact[:data.ncon]:
            types = sorted(int(model.geom_type[g]) for g in c.geom)  # MJX's groups order the types
            key = f'pairs/{"-".join(names[t] for t in types)}/{int(c.dim)}'
            touching.setdefault(key, set()).add(tuple(c.geom))
        for key, pairs in touching.items():
            if 'plane' not in key:
                assert len(pairs) <= census[key][i], (i, key)
                checked += 1
        assert sum(census[f'contacts/{c}'][i] for c in (1, 3)) == data.ncon
    assert checked > 10 and np.all(census['pairs/capsule-capsule/1'] <= 100)
    # the solver census: the Newton iterations and line-search evaluations C MuJoCo needs per substep,
    # each within MuJoCo's limits; stepping leaves the env's model as it was
    need = contact_caps.solver_census(model, rows['qpos'], rows['qvel'], rows['actions'])
    assert np.all(need['iterations'] >= 1) and need['iterations'].max() <= model.opt.iterations
    assert np.all(need['ls_evals'] >= 1) and need['ls_evals'].max() <= model.opt.ls_iterations
    np.testing.assert_array_equal(need['qpos'][:8], contact_caps.c_mujoco_steps(
        contact_caps.islands_off(model), rows['qpos'][:8], rows['qvel'][:8], rows['actions'][:8]))
    assert not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_ISLAND

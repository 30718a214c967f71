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

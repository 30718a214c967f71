"""The paper study's scripts end to end on a tiny dataset: the ablation sweep trains and evaluates
its vmapped variants, paper_runs compiles ahead without running, and the report labels every
number with its protocol, merges studies and rows variants apart."""

from __future__ import annotations

import json
import shutil
import sys

import jax
import numpy as np

from experiments import ablations, paper_runs, report, representations
from hgr_mjx import study, tasks
from hgr_mjx.data import recipes
from hgr_mjx.data.dataset import from_npz, stand_in


def test_ablation_sweep_and_report(monkeypatch, tmp_path, generated):
    """base and in-batch negatives share one vmapped graph (2 variants x 2 seeds); the report tables
    them with paired differences into docs/results.md and draws the ablation plot."""
    path, _ = generated('navigate')
    cache = tmp_path / 'cache'
    cache.mkdir()
    shutil.copy(path, cache / 'pointmaze-medium-navigate-v0.npz')
    monkeypatch.setenv('HGR_MJX_CACHE', str(cache))
    monkeypatch.setenv('OGBENCH_DATA_DIR', str(tmp_path / 'no-ogbench'))
    tiny = [f'--agent={kv}' for kv in ('actor_hidden_dims=[16]', 'value_hidden_dims=[16]', 'batch_size=32',
                                       'rep_hidden_dims=[16]', 'pretrain_batch_size=32', 'pretrain_steps=40')]
    results = tmp_path / 'results'
    monkeypatch.setattr(sys, 'argv', ['ablations', '--seeds', '2', '--steps', '40', '--eval-interval', '20',
                                      '--eval-episodes', '2', '--max-episode-steps', '20', '--tag', 'sweep',
                                      '--out', str(results), '--variants', 'base', 'in-batch negatives', *tiny])
    ablations.main()
    (path,) = results.glob('ablations_pointmaze-medium-navigate_sweep_*.json')
    rec = json.loads(path.read_text())
    assert [r['variant'] for r in rec['rows']] == ['base', 'in-batch negatives']
    for r in rec['rows']:
        assert len(r['reported_per_seed']) == 2
        assert np.asarray(r['overall_success']).shape == (2, 3)  # seeds x eval points (0, 20, 40)
        assert r['group'] == ['base', 'in-batch negatives']
        assert all(np.isfinite(np.asarray(v)).all() for v in r['pretrain_metrics'].values())
    assert rec['rows'][1]['agent_config']['negatives'] == 'in_batch'

    docs = tmp_path / 'docs'
    monkeypatch.setattr(sys, 'argv', ['report', '--results', str(results), '--docs', str(docs)])
    report.main()
    text = (docs / 'results.md').read_text()
    assert '| base |' in text and '| in-batch negatives |' in text
    assert 'pointmaze-medium-navigate: 40 steps, 2 seeds, report at 40, 2 ep./task, float32' in text
    assert (docs / 'plots' / 'ablations_pointmaze-medium-navigate.png').exists()


def test_representations_record_the_diagnostic_joins_and_pictures(monkeypatch, tmp_path, generated):
    """Two pre-training variants x 2 seeds on a dataset file: each records a rank correlation per
    seed; the cross-trajectory one its measured join radius and reach; the pictures are drawn and
    the report tables both rows."""
    path, _ = generated('navigate')
    results, pictures = tmp_path / 'results', tmp_path / 'pictures'
    monkeypatch.setattr(sys, 'argv', ['representations', '--datasets', 'pointmaze-medium-navigate', '--dataset-file',
                                      path, '--seeds', '2', '--variants', 'rep_dim=10', 'cross-trajectory',
                                      '--agent=rep_hidden_dims=[16]', '--agent=pretrain_batch_size=32',
                                      '--agent=pretrain_steps=40', '--tag', 'tiny', '--plots', str(pictures),
                                      '--out', str(results)])
    representations.main()
    (rec_path,) = results.glob('representations_pointmaze-medium-navigate_tiny_*.json')
    rec = json.loads(rec_path.read_text())
    plain, cross = rec['rows']
    for r in (plain, cross):
        corr = np.asarray(r['rank_corr_code'])
        assert corr.shape == (2,) and np.all(np.abs(corr) <= 1) and corr[0] != corr[1]
        assert r['pretrain_config']['steps'] == 40 and r['pretrain_config']['hidden_dims'] == [16]
    assert 'join_radius' not in plain and cross['pretrain_config']['cross_trajectory']
    assert cross['join_radius'] > 0 and 0 < cross['cross_available'] <= 1
    assert {p.name for p in pictures.iterdir()} == {
        'representation_pointmaze-medium-navigate_rep_dim=10.png',
        'representation_pointmaze-medium-navigate_cross-trajectory.png'}

    docs = tmp_path / 'docs'
    monkeypatch.setattr(sys, 'argv', ['report', '--results', str(results), '--docs', str(docs)])
    report.main()
    text = (docs / 'results.md').read_text()
    assert f'| pointmaze-medium-navigate | cross-trajectory | {cross["rank_corr_mean"]:.2f} ± ' in text
    assert '40 steps, batch 32, hidden [16], 2 seeds' in text


def test_paper_runs_compile_only_compiles_and_runs_nothing(monkeypatch, tmp_path, capsys):
    """--compile-only compiles each run and stops: nothing is executed, no result file is written, and
    a dataset not on disk is not generated (zeros of its recipe's shapes stand in)."""
    from hgr_mjx import study

    monkeypatch.setenv('HGR_MJX_CACHE', str(tmp_path / 'empty-cache'))
    monkeypatch.setenv('OGBENCH_DATA_DIR', str(tmp_path / 'no-ogbench'))

    def never(*_):
        raise AssertionError('--compile-only ran the compiled program')

    monkeypatch.setattr(study, 'timed', never)
    out = tmp_path / 'results'
    monkeypatch.setattr(sys, 'argv', ['paper_runs', '--datasets', 'pointmaze-medium-navigate', '--agents', 'gcbc',
                                      '--seeds', '2', '--steps', '20', '--eval-interval', '20', '--eval-episodes', '2',
                                      '--final-eval-episodes', '0', '--max-episode-steps', '10',
                                      '--agent', 'actor_hidden_dims=[16]', '--agent', 'batch_size=32',
                                      '--out', str(out), '--compile-only'])
    paper_runs.main()
    printed = capsys.readouterr().out
    assert "recipe's shapes" in printed and "'compiled_into_cache_s'" in printed
    assert not out.exists() or not list(out.iterdir())
    assert not (tmp_path / 'empty-cache' / 'pointmaze-medium-navigate-v0.npz').exists()


def test_stand_in_has_the_shapes_of_generated_data(generated):
    """A program compiled for the stand-in serves the real data only if every array's shape and dtype
    match: checked against a generated dataset of the same episode count."""
    path, _ = generated('navigate')
    real = from_npz(path)
    recipe = recipes.get('pointmaze-medium-navigate-v0')
    n_episodes = real.observations.shape[0] // recipe.episode_length
    fake = stand_in(n_episodes, recipe.episode_length, real.observations.shape[1], real.actions.shape[1])
    shapes = lambda ds: jax.tree.map(lambda x: (x.shape, x.dtype), ds)  # noqa: E731
    assert shapes(fake) == shapes(real)
    np.testing.assert_array_equal(fake.start_idx, real.start_idx)
    np.testing.assert_array_equal(fake.valid_idx, real.valid_idx)


def _study(variants: dict[str, list[float]], steps: int = 100, device: str = 'cpu') -> dict:
    rows = [dict(variant=v, reported_per_seed=s, reported_mean=float(np.mean(s)), reported_std=float(np.std(s)),
                 pretrain_metrics={'rep/accuracy': [0.8, 0.9]}) for v, s in variants.items()]
    return dict(dataset='d', run_config=dict(steps=steps, eval_interval=50, report_steps=[steps], eval_episodes=50),
                seeds=2, base_seed=0, compute_dtype='bfloat16', versions=dict(device=device), rows=rows,
                git_revision='abcdef123', _file='f.json')


def test_ablation_table_merges_files_and_pairs_seeds():
    """Two files of one study (here from two devices) make one table, rows in the sweep's order, each
    against the base as the mean ± std of the per-seed difference and naming its device; another
    step count is another study, with its own protocol line."""
    table = report.ablation_table([_study({'H=5': [0.5, 0.9]}, device='gpu'), _study({'base': [0.6, 0.7]}),
                                   _study({'base': [0.1, 0.1]}, steps=200)])
    first, second = table.split('\nd: 200 steps, 2 seeds, report at 200, 50 ep./task, bfloat16')
    assert 'd: 100 steps, 2 seeds, report at 100, 50 ep./task, bfloat16' in first
    lines = [ln for ln in first.splitlines() if ln.startswith('| base') or ln.startswith('| H=5')]
    assert [ln.split(' | ')[0] for ln in lines] == ['| base', '| H=5']
    assert '| +5.0 ± 15.0 |' in lines[1]  # differences -10 and +20 points
    assert '| 0.850 | gpu | abcdef1 |' in lines[1] and '| cpu |' in lines[0]
    assert '| base |' in second and 'H=5' not in second


def _paper_run(agent: str, mean: float, variant: str | None = None, steps: int = 100, precision: str = 'default'):
    return dict(dataset='antmaze-medium-explore', agent=agent, variant=variant, seeds=4, reported_mean=mean,
                reported_std=0.0, run_config=dict(steps=steps, report_steps=[steps], eval_episodes=50),
                agent_config=dict(compute_dtype='bfloat16'), matmul_precision=precision, versions=dict(device='gpu'),
                git_revision='0123456789', _file=f'{agent}-{variant}-{steps}.json')


def test_paper_table_labels_each_number_with_its_protocol_and_rows_variants_apart():
    """Each row says how its number was made; OGBench's published number sits beside the plain rows
    only, a variant run follows the agents under its own name, and an agent's longer run comes first."""
    table = report.paper_table([_paper_run('hiql-contrastive', 0.1, 'raw-state'), _paper_run('hiql', 0.3),
                                _paper_run('hiql-contrastive', 0.0), _paper_run('gcbc', 0.2, steps=1_000_000),
                                _paper_run('gcbc', 0.1, precision='BF16_BF16_F32')])
    cells = [[c.strip() for c in ln.split('|')[1:-1]] for ln in table.splitlines()[2:]]
    assert [(c[1], c[2], c[3], c[5]) for c in cells] == [
        ('gcbc', '20.0 ± 0.0', '1M steps, 4 seeds, report at 1M, 50 ep./task, bfloat16', '2 ± 1'),
        ('gcbc', '10.0 ± 0.0', '100 steps, 4 seeds, report at 100, 50 ep./task, bfloat16, matmul BF16_BF16_F32',
         '2 ± 1'),
        ('hiql', '30.0 ± 0.0', '100 steps, 4 seeds, report at 100, 50 ep./task, bfloat16', '37 ± 10'),
        ('hiql-contrastive', '0.0 ± 0.0', '100 steps, 4 seeds, report at 100, 50 ep./task, bfloat16', '47'),
        ('hiql-contrastive (raw-state)', '10.0 ± 0.0', '100 steps, 4 seeds, report at 100, 50 ep./task, bfloat16',
         '-')]
    assert 'OGBench protocol' not in table
    assert [c[6] for c in cells] == ['-'] * 5


def _method_record(tmp_path, name: str | None, per_seed: list[float], recorded_name: str | None = None,
                   **config_changes) -> dict:
    """A paper record of hiql-contrastive on pointmaze-large-stitch made as `name` (a VARIANTS entry,
    None: today's defaults) with `config_changes`, written and loaded as the report loads it."""
    task = tasks.get('pointmaze-large-stitch')
    spec = study.agent_spec(task, 'hiql-contrastive', {'compute_dtype': 'bfloat16', **ablations.VARIANTS.get(name, {})})
    config = {**study.recorded_config(spec), **config_changes}
    rec = dict(_paper_run('hiql-contrastive', float(np.mean(per_seed))), benchmark='paper_x',
               dataset='pointmaze-large-stitch', variant=recorded_name, agent_config=config,
               reported_per_seed=per_seed)
    path = tmp_path / f'paper_{len(list(tmp_path.iterdir()))}.json'
    path.write_text(json.dumps(rec))
    return path


def test_records_are_labelled_by_the_config_they_ran_and_readings_paired(tmp_path):
    """The report names a record by its config under today's code: a 'drop-in' record is the plain row
    (drop-in is the default); an older record whose `inputs` said 'observations' and that lacks the
    cross-trajectory fields is 'literal', not 'literal cross-trajectory'; a retired name is kept. The
    readings table pairs each reading with the literal run seed by seed."""
    _method_record(tmp_path, 'drop-in', [0.1, 0.3], recorded_name='drop-in')
    older = _method_record(tmp_path, 'literal', [0.0, 0.1])
    rec = json.loads(older.read_text())
    rec['agent_config'] = {k: v for k, v in rec['agent_config'].items() if k not in ('cross_trajectory', 'join_dims')}
    rec['agent_config']['inputs'] = 'observations'
    older.write_text(json.dumps(rec))
    _method_record(tmp_path, 'literal cross-trajectory', [0.2, 0.2], recorded_name='cross-trajectory')
    _method_record(tmp_path, None, [0.5, 0.5], recorded_name='raw-state', rep_dim=7)
    runs = report.load(str(tmp_path), 'paper')
    assert [(r['recorded_variant'], r['variant']) for r in runs] == [
        ('drop-in', None), (None, 'literal'), ('cross-trajectory', 'literal cross-trajectory'), ('raw-state', 'raw-state')]
    table = report.readings_table(runs).splitlines()
    cells = [c.strip() for c in table[2].split('|')[1:-1]]
    assert cells[2:6] == ['5.0 ± 0.0', '20.0 ± 0.0 (+15.0 ± 5.0)', '–', '20.0 ± 0.0 (+15.0 ± 5.0)']
    assert '+15.0 ± 5.0 (1 of 3)' in table[-1]


def test_six_agents_table_puts_ours_beside_ogbench_per_protocol():
    """One row per (dataset, protocol): the six OGBench agents' cells are ours / published, '–' where a
    run is missing; hiql-contrastive and variant runs stay out of it."""
    table = report.six_agents_table([_paper_run('qrl', 0.25), _paper_run('gcbc', 0.1), _paper_run('crl', 0.5, 'x'),
                                     _paper_run('hiql-contrastive', 0.0), _paper_run('gciql', 0.3, steps=200)])
    rows = [[c.strip() for c in ln.split('|')[1:-1]] for ln in table.splitlines()]
    assert rows[0] == ['dataset', 'protocol (ours)', 'GCBC', 'GCIVL', 'GCIQL', 'QRL', 'CRL', 'HIQL']
    assert rows[2] == ['antmaze-medium-explore', '100 steps, 4 seeds, report at 100, 50 ep./task, bfloat16',
                       '10.0 ± 0.0 / 2 ± 1', '– / 19 ± 3', '– / 13 ± 2', '25.0 ± 0.0 / 1 ± 1', '– / 3 ± 2',
                       '– / 37 ± 10']
    assert rows[3][1].startswith('200 steps') and rows[3][4] == '30.0 ± 0.0 / 13 ± 2' and len(rows) == 4


def test_tables_show_the_diagnostic_of_code_and_value():
    run = dict(_paper_run('hiql-contrastive', 0.5), pretrain_metrics={'diagnostic/rank_corr_code': [0.5, 0.7]},
               diagnostic={'diagnostic/rank_corr_value': [0.2, 0.4], 'diagnostic/rank_corr_code': [0.5, 0.7]})
    hiql = dict(_paper_run('hiql', 0.5), diagnostic={'diagnostic/rank_corr_value': [0.9, 0.9]})
    assert report.diagnostic(run) == '0.60 / 0.30' and report.diagnostic(hiql) == '- / 0.90'
    assert '| 0.60 / 0.30 |' in report.paper_table([run])


def test_run_config_chunks_divide_any_eval_interval():
    """The studies' schedule: updates per compiled call divide the evaluation interval (25k is not a
    multiple of the default 10k chunk), and the report is at the task's report steps it reaches."""
    from types import SimpleNamespace

    from hgr_mjx import study, tasks

    task = tasks.get('pointmaze-medium-navigate')
    for interval, chunk in ((25_000, 5_000), (50_000, 10_000), (30, 10)):
        args = SimpleNamespace(steps=4 * interval, eval_interval=interval, eval_episodes=50, final_eval_episodes=200)
        rc = study.run_config(task, args)
        assert rc.chunk_steps == chunk and rc.eval_interval % rc.chunk_steps == 0 and rc.steps == 4 * interval
    assert study.run_config(task, SimpleNamespace(steps=100_000, eval_interval=25_000, eval_episodes=50,
                                                  final_eval_episodes=0)).report_steps == (100_000,)


def test_data_table_groups_rows_by_the_file_they_trained_on():
    """Rows whose sidecars agree on the recipe, seed and measured statistics share a line, with the
    experts' recorded quality; a regenerated file with other statistics gets its own line; data without
    experts (pointmaze's scripted oracle) is left out."""
    sidecar = dict(recipe={'name': 'antsoccer-arena-stitch-v0'}, seed=0, num_train_episodes=5000,
                   num_val_episodes=500, success_steps_per_episode=4.2252, dribble_fraction=0.5026,
                   upright_fraction=0.9953, generation_seconds=118.0, device='gpu',
                   experts={'ant': dict(algorithm='ppo', env_steps=12_042_240,
                                        quality=dict(mean_speed_along_direction=2.087, healthy_fraction=0.954)),
                            'antball': dict(algorithm='ppo', quality=dict(success_fraction=0.477))})

    def run(agent, **changes):
        return dict(_paper_run(agent, 0.2), dataset='antsoccer-arena-stitch',
                    dataset_file=dict(source='generated', sidecar={**sidecar, **changes}))

    table = report.data_table([run('gcbc'), run('hiql', generation_seconds=55.0), run('crl', seed=1),
                               dict(_paper_run('qrl', 0.1), dataset_file=dict(sidecar=dict(experts={})))])
    rows = [[c.strip() for c in ln.split('|')[1:-1]] for ln in table.splitlines()[2:]]
    assert [r[1] for r in rows] == ['gcbc, hiql', 'crl']
    assert rows[0][2] == ('ant (ppo, 12.0M env steps): speed 2.09 m/s, healthy 0.95; antball (ppo): success 0.48')
    assert rows[0][3] == '5000 episodes, 4.23 goals/episode, dribbling 0.50, upright 1.00'
    assert report.data_table([_paper_run('gcbc', 0.1)]) == ''

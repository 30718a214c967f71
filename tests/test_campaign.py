"""experiments/campaign.py: the cells file, which cells are done, the estimates, the budget rule, and
a smoke campaign end to end (a training cell and a command cell, kept at once, skipped when rerun)."""

from __future__ import annotations

import dataclasses
import json
import shutil

import pytest

from experiments import campaign, report
from experiments.report import READING_DATASETS
from hgr_mjx import study, tasks
from hgr_mjx.data import recipes
from hgr_mjx.data.generate import expert_records
from hgr_mjx.envs import registry as env_registry

TINY = {'actor_hidden_dims': [16], 'batch_size': 32}  # GCBC's networks and batch, tiny


def _cells(tmp_path, body: str, defaults: str = 'seeds: 4') -> list[campaign.Cell]:
    path = tmp_path / 'cells.yaml'
    path.write_text(f'defaults: {{{defaults}}}\ncells:\n{body}')
    return campaign.load_cells(str(path))


def _record(cell: campaign.Cell, variant=None, compile_s=50.0, wall_s=100.0, device='NVIDIA H100 80GB HBM3',
            **changes) -> dict:
    """A paper record of `cell` (or of its variant) as study.paper_record writes it, with `changes`."""
    p = dataclasses.replace(cell.protocol, **{k: v for k, v in changes.items() if k in campaign.PROTOCOL_KEYS})
    spec = dict(campaign.cell_specs(cell, tasks.get(cell.dataset)))[variant]
    config = study.recorded_config(spec)
    config.update(changes.get('agent_config', {}), compute_dtype=p.compute_dtype)
    return dict(benchmark='paper_x', dataset=cell.dataset, agent=cell.agent, variant=variant, seeds=p.seeds,
                base_seed=p.base_seed, matmul_precision=p.matmul_precision, agent_config=config,
                run_config=dict(steps=p.steps, eval_interval=p.eval_interval, eval_episodes=p.eval_episodes,
                                final_eval_episodes=p.final_eval_episodes),
                compile_s=compile_s, wall_s=wall_s, versions=dict(device=device, platform='gpu'), _file='r.json')


def test_the_campaign_file_holds_the_issue_cells_in_order():
    """The shipped file loads (every task, agent and variant valid); stage 1 is HIQL on
    pointmaze-medium-navigate in float32; stage 2 runs the two drop-in variants as one group first,
    on the ant mazes before any other variant, and ends with the method's plain rows under its
    default reading; the cube cells may run, the humanoid ones wait for a shipped expert."""
    cells = campaign.load_cells()
    assert [c.stage for c in cells] == sorted(c.stage for c in cells)
    first = cells[0]
    assert (first.stage, first.dataset, first.agent, first.protocol.compute_dtype) == (
        1, 'pointmaze-medium-navigate', 'hiql', 'float32')
    stage2 = [c for c in cells if c.stage == 2]
    pair = ('drop-in', 'drop-in cross-trajectory')  # the default reading is chosen from this pair
    for dataset in ['pointmaze-large-stitch', 'antmaze-medium-explore', 'antmaze-large-explore']:
        mine = [c.variants for c in stage2 if c.dataset == dataset]
        assert mine == [pair, ('literal cross-trajectory',), ('drop-in rep_dim=64',), ()]  # (): the plain row
    assert [c.variants for c in stage2][3:5] == [pair, pair]  # both ant mazes' pairs before the rest
    assert {c.dataset for c in stage2 if not c.variants} == {'pointmaze-medium-navigate', *READING_DATASETS}
    cube = [c for c in cells if c.dataset and c.dataset.startswith('cube')]
    assert len(cube) == 8 and not any(c.waiting() for c in cube)  # the cube physics holds (test_cube_replay)
    humanoid = [c for c in cells if c.dataset and c.dataset.startswith('humanoidmaze')]
    assert humanoid and all(c.requires == 'hgr_mjx/experts/humanoid/expert.json' for c in humanoid)
    for c in cells:
        assert c.protocol.steps == 100_000 and c.protocol.seeds == 4 and c.protocol.eval_interval == 50_000
        if c.dataset:  # a group's variants share one training graph
            assert len({study.training_key(s) for _, s in campaign.cell_specs(c, tasks.get(c.dataset))}) == 1


@pytest.mark.parametrize('body, message', [
    ('  - {stage: 1, dataset: pointmaze-medium-navigate, agent: hiql, seed: 3}', "unknown keys ['seed']"),
    ('  - {stage: 1, dataset: pointmaze-tiny-navigate, agent: hiql}', 'pointmaze-tiny-navigate'),
    ('  - {stage: 1, dataset: pointmaze-medium-navigate, agent: hiql2}', "Unknown agent 'hiql2'"),
    ('  - {stage: 1, dataset: pointmaze-medium-navigate, agent: hiql-contrastive, variants: [H=7]}',
     "unknown variants ['H=7']"),
    ('  - {stage: 1, command: benchmarks.env_throughput --mazes, result: x}', 'needs result and estimate_s'),
    ('  - {dataset: pointmaze-medium-navigate, agent: hiql}', 'needs a stage'),
    ('  - {stage: 1, dataset: pointmaze-medium-navigate, agent: hiql, overrides: {alhpa: 1}}', "alhpa"),
])
def test_a_bad_cell_is_an_error_that_names_it(tmp_path, body, message):
    with pytest.raises(ValueError, match=message.replace('[', r'\[').replace(']', r'\]')):
        _cells(tmp_path, body)


def test_a_cell_is_done_only_by_a_record_of_its_protocol_and_config(tmp_path):
    """Same dataset, agent, protocol and agent config: done, whatever the revision, device or the
    variant's name (a complete record is judged by its config); another final episode count, dtype,
    seed, precision or alpha: still pending; a group with one variant recorded has only the other
    pending; the method's plain row is done by a record of the default reading under any name, not by
    one of the other reading; an older record lacking fields must also carry the variant's name."""
    hiql, group = _cells(tmp_path, '  - {stage: 1, dataset: pointmaze-medium-navigate, agent: hiql}\n'
                                   '  - {stage: 2, dataset: pointmaze-large-stitch, agent: hiql-contrastive, '
                                   'variants: [drop-in, drop-in cross-trajectory]}')
    assert campaign.pending_variants(hiql, []) == [None]
    assert campaign.pending_variants(hiql, [_record(hiql)]) == []
    assert campaign.pending_variants(hiql, [_record(hiql, device='cpu')]) == []
    for other in (dict(final_eval_episodes=1000), dict(compute_dtype='float32'), dict(base_seed=1),
                  dict(matmul_precision='BF16_BF16_F32'), dict(agent_config=dict(high_alpha=10.0))):
        assert campaign.pending_variants(hiql, [_record(hiql, **other)]) == [None], other
    assert campaign.pending_variants(hiql, [dict(_record(hiql), variant='rep_dim=64')]) == []
    older = _record(hiql)
    older['agent_config'] = {k: v for k, v in older['agent_config'].items() if k != 'expectile'}
    assert campaign.pending_variants(hiql, [older]) == []
    assert campaign.pending_variants(hiql, [dict(older, variant='rep_dim=64')]) == [None]
    assert campaign.pending_variants(group, [_record(group, 'drop-in')]) == ['drop-in cross-trajectory']
    # the method's plain row: drop-in is the default reading, so a 'drop-in' record is that row
    plain = dataclasses.replace(group, variants=())
    assert campaign.pending_variants(plain, [_record(plain)]) == []
    assert campaign.pending_variants(plain, [_record(group, 'drop-in')]) == []
    assert campaign.pending_variants(plain, [_record(group, 'drop-in cross-trajectory')]) == [None]
    assert campaign.pending_variants(plain, [_record(plain, agent_config=dict(inputs='literal'))]) == [None]


def test_estimates_scale_records_by_lanes_and_steps_and_add_missing_datasets(tmp_path, monkeypatch):
    """From the same dataset and agent's record: margin x (compile + wall x work ratio); this device's
    record first; the family default without one; dataset generation only when it is on no disk and
    no earlier cell generates it."""
    monkeypatch.setenv('HGR_MJX_CACHE', str(tmp_path / 'empty-cache'))
    monkeypatch.setenv('OGBENCH_DATA_DIR', str(tmp_path / 'no-ogbench'))
    hiql, group = _cells(tmp_path, '  - {stage: 1, dataset: pointmaze-medium-navigate, agent: hiql}\n'
                                   '  - {stage: 2, dataset: pointmaze-medium-navigate, agent: hiql-contrastive, '
                                   'variants: [base, in-batch negatives]}')
    recs = [_record(hiql), _record(hiql, compile_s=10.0, wall_s=10.0, device='NVIDIA H200')]
    s, source = campaign.run_estimate(hiql, 1, recs, 'NVIDIA H100 80GB HBM3')
    assert s == pytest.approx(campaign.MARGIN * 150.0) and source == 'r.json'
    s, _ = campaign.run_estimate(hiql, 1, recs, 'NVIDIA H200')
    assert s == pytest.approx(campaign.MARGIN * 20.0)
    # no hiql-contrastive record: the same dataset's hiql record, for twice the lanes
    s, _ = campaign.run_estimate(group, 2, recs, 'NVIDIA H100 80GB HBM3')
    assert s == pytest.approx(campaign.MARGIN * (50.0 + 200.0))
    d = campaign.FAMILY_DEFAULTS['pointmaze']
    s, source = campaign.run_estimate(hiql, 1, [], None)
    assert s == pytest.approx(campaign.MARGIN * (d['compile_s'] + d['run_s'])) and source == 'pointmaze default'
    datagen = dict(benchmark='datagen', versions=dict(platform='gpu'),
                   rows=[dict(dataset='pointmaze-medium-navigate-v0', seconds_total=40.0)])
    s, source = campaign.estimate(hiql, 1, recs + [datagen], 'NVIDIA H100 80GB HBM3', set())
    assert s == pytest.approx(campaign.MARGIN * (150.0 + 40.0)) and source.endswith('dataset generation')
    s, _ = campaign.estimate(hiql, 1, recs, 'NVIDIA H100 80GB HBM3', {'pointmaze-medium-navigate'})
    assert s == pytest.approx(campaign.MARGIN * 150.0)


def test_an_env_without_records_is_priced_by_its_measured_speed(tmp_path, monkeypatch):
    """No record of the dataset or its family: the agent's least time per lane-step on another dataset
    plus the cell's evaluation episodes (3 points x 4 lanes x 5 tasks x 50 episodes of 1000 steps, and
    the final 200 per task) at the speed of the largest measured batch not above theirs; the
    dataset's 1100 episodes of 1001 rows likewise. Only GPU rows of the env's default settings, its
    solver caps and its contact slots now count (a row of other caps or slots, or of none recorded, does
    not); none: the family default."""
    monkeypatch.setenv('HGR_MJX_CACHE', str(tmp_path / 'empty-cache'))
    monkeypatch.setenv('OGBENCH_DATA_DIR', str(tmp_path / 'no-ogbench'))
    point, ant = _cells(tmp_path, '  - {stage: 1, dataset: pointmaze-medium-navigate, agent: gcbc}\n'
                                  '  - {stage: 1, dataset: antmaze-large-navigate, agent: gcbc}')
    slow = dict(_record(ant, compile_s=50.0, wall_s=100.0), _file='ant.json')
    fast = dict(_record(ant, compile_s=80.0, wall_s=60.0), _file='ant-fast.json')
    made = env_registry.make_env('pointmaze-medium-v0')
    solver, slots = env_registry.solver_limits(made), env_registry.contact_slots(made)
    row = dict(env='pointmaze-medium-v0', default=True, compile_s=20.0, solver=solver, contact_slots=slots)
    stale = {k: v for k, v in row.items() if k != 'solver'}
    unslotted = {k: v for k, v in row.items() if k != 'contact_slots'}
    speed = dict(benchmark='env_throughput', versions=dict(platform='gpu', device='NVIDIA H100 80GB HBM3'), rows=[
        dict(row, batch=512, env_steps_per_s=5e5, compile_s=10.0), dict(row, batch=1024, env_steps_per_s=1e6),
        dict(row, batch=256, env_steps_per_s=1e9, default=False), dict(row, batch=128, env_steps_per_s=1e9, env='x'),
        dict(row, batch=700, env_steps_per_s=1e9, solver=[s + 1 for s in solver]),
        dict(row, batch=600, env_steps_per_s=1e9, contact_slots=slots + 1),
        dict(stale, batch=800, env_steps_per_s=1e9), dict(unslotted, batch=900, env_steps_per_s=1e9)])
    on_cpu = dict(speed, versions=dict(platform='cpu', device='cpu'),
                  rows=[dict(row, batch=1000, env_steps_per_s=1e9)])
    records = [slow, fast, speed, on_cpu]
    s, source = campaign.run_estimate(point, 1, records, 'NVIDIA H100 80GB HBM3')
    # training: the record of least time per lane-step, with its compile; evaluation: 3 x 1000 episodes
    # and the 4 x 5 x 200 final ones, 1000 steps each, at batch 512's speed, with its compile
    assert s == pytest.approx(campaign.MARGIN * ((80.0 + 60.0) + (10.0 + (3 * 1000 + 4000) * 1000 / 5e5)))
    assert source == 'ant-fast.json + env_throughput'
    generation = campaign.data_estimate('pointmaze-medium-navigate', records, 'NVIDIA H100 80GB HBM3')
    assert generation == pytest.approx(campaign.MARGIN * (20.0 + 1100 * 1001 / 1e6))
    d = campaign.FAMILY_DEFAULTS['pointmaze']
    s, source = campaign.run_estimate(point, 1, [slow, fast, on_cpu], None)
    assert source == 'pointmaze default'
    assert campaign.data_estimate('pointmaze-medium-navigate', [on_cpu]) == pytest.approx(
        campaign.MARGIN * d['data_s'])


def test_a_killed_command_keeps_its_partial_record_and_stays_pending(tmp_path, monkeypatch):
    """A command killed at its time limit after writing a record: the record is kept with partial and
    killed_after_s, its rows are there for the estimates, and the cell is still pending; the child
    runs without GPU preallocation; killed before any record: an error that says so."""
    (cell,) = _cells(tmp_path, '  - {stage: 3, command: benchmarks.env_throughput --mazes, result: probe, '
                               'estimate_s: 60}')
    seen, real_run = {}, campaign.subprocess.run

    def killed_run(cmd, env=None, timeout=None, **kw):
        if '--out' not in cmd:  # git, asked for the record's revision
            return real_run(cmd, env=env, timeout=timeout, **kw)
        seen.update(cmd=cmd, env=env)
        out = cmd[cmd.index('--out') + 1]
        if seen.get('write', True):
            campaign.write_result('env_throughput', [dict(env='cube-single-v0', batch=1024)], out_dir=out)
        raise campaign.subprocess.TimeoutExpired(cmd, timeout)

    monkeypatch.setattr(campaign.subprocess, 'run', killed_run)
    (rec,) = campaign.run_command_cell(cell, str(tmp_path / 'out'), timeout_s=5)
    assert seen['env']['XLA_PYTHON_CLIENT_PREALLOCATE'] == 'false'
    kept = json.loads(open(rec['_file']).read())
    assert kept['partial'] and kept['killed_after_s'] >= 0 and kept['rows'] == [dict(env='cube-single-v0', batch=1024)]
    assert kept['command'] == 'python -m benchmarks.env_throughput --mazes' and rec['rows'] == kept['rows']
    assert campaign.pending_variants(cell, [kept]) == [None]
    assert campaign.pending_variants(cell, [dict(kept, partial=False)]) == []
    assert 'killed after' in campaign.summary(rec)
    seen['write'] = False
    with pytest.raises(RuntimeError, match='killed after .* before it wrote a record'):
        campaign.run_command_cell(cell, str(tmp_path / 'out2'), timeout_s=5)


def test_the_budget_rule_never_starts_a_cell_that_does_not_fit(tmp_path, monkeypatch):
    """Cells run in order while each estimate fits what is left; the first that does not fit, and
    every cell after it, stay pending (the order holds); a waiting cell is listed, never run; a
    failed cell is reported and the campaign goes on."""
    cells = _cells(tmp_path, '\n'.join([
        '  - {stage: 1, command: a, result: ra, estimate_s: 100}',
        '  - {stage: 1, command: b, result: rb, estimate_s: 100, waits_for: issue 1}',
        '  - {stage: 1, command: c, result: rc, estimate_s: 300}',
        '  - {stage: 2, command: d, result: rd, estimate_s: 100}',
        '  - {stage: 2, command: e, result: re, estimate_s: 500}',
        '  - {stage: 2, command: f, result: rf, estimate_s: 10}']))
    now, ran = [0.0], []

    def fake_run(cell, out_dir, timeout_s):
        ran.append(cell.command)
        now[0] += cell.estimate_s * 0.9  # each cell takes a little less than its estimate
        if cell.command == 'c':
            raise RuntimeError('out of memory')
        return [dict(benchmark=cell.result, _file=f'{cell.result}_cpu.json')]

    monkeypatch.setattr(campaign, 'run_command_cell', fake_run)
    monkeypatch.setattr(campaign, '_device', lambda: 'cpu')
    lines = campaign.run_campaign(cells, 600, str(tmp_path / 'out'), [], clock=lambda: now[0])
    assert ran == ['a', 'c', 'd']  # 90 + 270 + 90 = 450 s used; e (500 s) does not fit, nor f after it
    status = [ln.status.split(':')[0] for ln in lines]
    assert status == ['ran', 'waiting', 'failed', 'ran', 'pending', 'pending']
    assert 'out of memory' in lines[2].status and 'did not fit' in lines[4].status
    assert 'did not fit' in lines[5].status
    # --fill passes over e and runs f, which fits the 150 s left
    now[0], ran[:] = 0.0, []
    lines = campaign.run_campaign(cells, 600, str(tmp_path / 'fill'), [], clock=lambda: now[0], fill=True)
    assert ran == ['a', 'c', 'd', 'f']
    assert [ln.status.split(':')[0] for ln in lines] == ['ran', 'waiting', 'failed', 'ran', 'pending', 'ran']


def test_records_carry_the_dataset_sidecar_and_the_experts_quality(generated, tmp_path):
    """A generated dataset's record names its source and keeps its sidecar statistics; an ant recipe's
    sidecar names the shipped ant expert and its measured quality, soccer's the dribbler's too."""
    path, info = generated('navigate')
    task = tasks.get('pointmaze-medium-navigate')
    data = study.dataset_file(task, 'user', path)
    assert data['source'] == 'user' and data['sidecar']['success_steps_per_episode'] == info[
        'success_steps_per_episode']
    assert data['sidecar']['experts'] == {} and 'files' not in data['sidecar']
    ant = expert_records(recipes.get('antmaze-large-navigate-v0'))
    assert set(ant) == {'ant'} and ant['ant']['shipped'] and ant['ant']['quality']
    soccer = expert_records(recipes.get('antsoccer-arena-stitch-v0'))
    assert set(soccer) == {'ant', 'antball'} and 'success_fraction' in soccer['antball']['quality']


def test_a_smoke_campaign_runs_keeps_and_then_skips_its_cells(generated, tmp_path, monkeypatch, capsys):
    """One training cell (tiny GCBC, 2 seeds) and one command cell: each record is written as its cell
    ends, with the protocol, the sidecar and the campaign's note; --plan then lists nothing pending,
    a second sitting runs nothing, and the report tables the row."""
    path, _ = generated('navigate')
    cache = tmp_path / 'cache'
    cache.mkdir()
    for suffix in ('.npz', '-val.npz', '.json'):
        shutil.copy(path[: -len('.npz')] + suffix, cache / f'pointmaze-medium-navigate-v0{suffix}')
    monkeypatch.setenv('HGR_MJX_CACHE', str(cache))
    monkeypatch.setenv('OGBENCH_DATA_DIR', str(tmp_path / 'no-ogbench'))
    cells = tmp_path / 'cells.yaml'
    cells.write_text(
        'defaults: {seeds: 2, steps: 40, eval_interval: 20, eval_episodes: 2, final_eval_episodes: 4, '
        'compute_dtype: float32, max_episode_steps: 20}\n'
        'cells:\n'
        f'  - {{stage: 1, dataset: pointmaze-medium-navigate, agent: gcbc, overrides: {json.dumps(TINY)}}}\n'
        '  - {stage: 2, command: benchmarks.train_throughput --small --agents gcbc --seeds 1 --scan-steps 5 '
        '--repeats 1 --episodes 4, result: train_throughput_smoke, estimate_s: 120}\n')
    out = tmp_path / 'out'
    argv = ['--cells', str(cells), '--out', str(out), '--results', str(tmp_path / 'none'), '--budget-s', '3600']
    campaign.main(argv)
    (rec_path,) = out.glob('paper_pointmaze-medium-navigate_gcbc_40-2s-e20-f4-float32-2ep-T20_*.json')
    rec = json.loads(rec_path.read_text())
    assert rec['campaign']['stage'] == 1 and rec['campaign']['max_episode_steps'] == 20
    assert rec['protocol'] == '40 steps, 2 seeds, report at 40, 2 ep./task, float32'
    assert len(rec['reported_per_seed']) == 2 and len(rec['final_per_seed']) == 2
    assert rec['dataset_file']['source'] == 'cache' and 'success_steps_per_episode' in rec['dataset_file']['sidecar']
    (bench,) = out.glob('train_throughput_smoke_*.json')
    bench = json.loads(bench.read_text())
    assert bench['command'].startswith('python -m benchmarks.train_throughput --small') and bench['rows']
    (sitting,) = out.glob('campaign_sitting_*_cpu.json')
    assert [c['status'] for c in json.loads(sitting.read_text())['rows']] == ['ran', 'ran']

    capsys.readouterr()
    campaign.main(argv + ['--plan'])
    assert 'every cell is done' in capsys.readouterr().out

    def never(*_, **__):
        raise AssertionError('a finished cell ran again')

    monkeypatch.setattr(campaign, 'run_training_cell', never)
    monkeypatch.setattr(campaign, 'run_command_cell', never)
    assert [ln.status for ln in campaign.run_campaign(campaign.load_cells(str(cells)), 3600, str(out), [])] == [
        'done', 'done']

    docs = tmp_path / 'docs'
    monkeypatch.setattr('sys.argv', ['report', '--results', str(out), '--docs', str(docs)])
    report.main()
    assert '| pointmaze-medium-navigate | gcbc | ' in (docs / 'results.md').read_text()

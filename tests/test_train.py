"""End-to-end CLI runs on the CPU (smoke preset): outputs, kill/resume, single-graph equality, errors."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hgr_mjx import pipeline, train
from hgr_mjx.rundir import RunDir, load_run, run_config
from hgr_mjx.envs.registry import make_env

BASE = ['--preset', 'smoke', '--agent', 'hiql-contrastive', '--seed', '3', '--final-eval-episodes', '6']
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope='module')
def dataset_path(generated):
    return generated('stitch')[0]


@pytest.fixture(scope='module')
def full_run(tmp_path_factory, dataset_path):
    out = tmp_path_factory.mktemp('full')
    assert train.main(BASE + ['--dataset', dataset_path, '--out', str(out)]) == 0
    return out


def test_run_directory_contents(full_run):
    cfg = json.loads((full_run / 'config.json').read_text())
    assert cfg['agent'] == 'hiql-contrastive' and cfg['agent_config']['pretrain_steps'] == 20
    assert cfg['run_config']['steps'] == 40 and cfg['env']['observation_size'] == 2
    assert {'jax', 'mujoco', 'device'} <= set(cfg['versions'])
    assert cfg['xla_flags'] == os.environ.get('XLA_FLAGS', '').strip()
    lines = [json.loads(line) for line in (full_run / 'metrics.jsonl').read_text().splitlines()]
    assert [line['step'] for line in lines] == [10, 20, 30, 40]
    assert all(np.isfinite(line['value/loss']) and line['steps_per_s'] > 0 for line in lines)
    ev = json.loads((full_run / 'eval.json').read_text())
    assert [p['step'] for p in ev['points']] == [0, 20, 40]
    assert np.array(ev['points'][-1]['task_success']).shape == (1, 5)
    assert 0.0 <= ev['reported_mean'] <= 1.0 and ev['report_steps'] == [40]
    assert ev['protocol'] == dict(steps=40, seeds=1, report_steps=[40], eval_episodes=2, compute_dtype='float32')
    assert ev['final']['episodes'] == 6
    assert set(json.loads((full_run / 'pretrain.json').read_text())) >= {'rep/loss', 'rep/accuracy',
                                                                         'diagnostic/rank_corr_code'}
    assert set(ev['diagnostic']) == {'diagnostic/rank_corr_code', 'diagnostic/rank_corr_value'}
    assert all(-1 <= v[0] <= 1 for v in ev['diagnostic'].values())
    for png in ('success.png', 'trajectories.png', 'representation.png'):
        assert (full_run / png).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert RunDir(str(full_run)).latest_step() == 40


def test_mismatched_checkpoint_is_refused_clearly(full_run):
    _, _, _, state = load_run(str(full_run))
    wrong = {**state.params, 'extra': jnp.zeros(3)}  # another agent's or version's layout
    with pytest.raises(ValueError, match="does not match this run's state"):
        RunDir(str(full_run)).restore(state.replace(params=wrong))


def test_stop_resume_and_extend_equals_uninterrupted(full_run, dataset_path, tmp_path, capsys):
    """A run in three sittings ends where the uninterrupted one did, bit for bit: --stop-after 0 stops
    after the first chunk (step 10, between evaluation points) with status 3; --resume finishes its
    20 steps without redoing the pre-training (the checkpoint holds the encoders); a second --resume
    with the full 40 steps extends it, as after a kill past its last checkpoint."""
    argv = BASE + ['--dataset', dataset_path, '--out', str(tmp_path)]
    assert train.main(argv + ['--steps', '20', '--stop-after', '0']) == train.STOPPED
    assert 'checkpoint at step 10' in capsys.readouterr().out
    assert train.main(argv + ['--steps', '20']) == 2  # refuses to overwrite without --resume
    assert train.main(argv + ['--steps', '20', '--resume']) == 0
    assert 'pre-training skipped' in capsys.readouterr().out
    assert train.main(argv + ['--resume']) == 0
    _, _, a_step, a = load_run(str(full_run))
    _, _, b_step, b = load_run(str(tmp_path))
    assert a_step == b_step == 40
    chex.assert_trees_all_equal(a, b)
    ea, eb = (json.loads((d / 'eval.json').read_text()) for d in (full_run, tmp_path))
    assert ea['points'] == eb['points'] and ea['final'] == eb['final']
    steps = [json.loads(line)['step'] for line in (tmp_path / 'metrics.jsonl').read_text().splitlines()]
    assert steps == [10, 20, 30, 40]
    segments = json.loads((tmp_path / 'segments.json').read_text())
    assert [(s['start_step'], s['end_step'], s['finished']) for s in segments] == [
        (0, 10, False), (10, 20, True), (20, 40, True)]
    assert all(s['wall_s'] > 0 and s['device'] for s in segments)


def test_single_graph_run_equals_chunked_cli(full_run, dataset_path):
    """pipeline.run (one jit, vmapped over seeds, every point evaluated in one batched rollout at the
    end) gives the parameters and evaluations of the CLI's drive (each point evaluated when reached)."""
    spec, cfg, _, cli_state = load_run(str(full_run))
    from hgr_mjx.data.dataset import from_npz

    ds = from_npz(dataset_path)
    env = make_env('pointmaze-medium-v0', max_episode_steps=50)
    rc = run_config(cfg)
    keys = pipeline.seed_keys(3, 1)
    result = jax.jit(jax.vmap(lambda k, d: pipeline.run(k, spec, env, d, rc), in_axes=(0, None)))(keys, ds)
    chex.assert_trees_all_close(result.state.params, cli_state.params, rtol=1e-5, atol=1e-6)
    ev = json.loads((full_run / 'eval.json').read_text())
    np.testing.assert_allclose(np.asarray(result.eval_success).mean(-1)[0], [p['task_success'][0] for p in ev['points']])
    final = np.asarray(result.final_success[0])
    assert final.shape == (5, 6)  # the last point's 2 episodes per task, then 4 more under new keys
    np.testing.assert_array_equal(final[:, :2], np.asarray(result.eval_success[0, -1]))
    np.testing.assert_allclose(ev['final']['task_success'][0], final.mean(-1))
    pre = json.loads((full_run / 'pretrain.json').read_text())
    for k, v in result.diagnostic.items():  # the diagnostic of both paths, pre-training's and the agent's
        np.testing.assert_allclose(v, ev['diagnostic'][k], rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(result.pretrain_metrics['diagnostic/rank_corr_code'], pre['diagnostic/rank_corr_code'],
                               rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(ev['diagnostic']['diagnostic/rank_corr_code'], pre['diagnostic/rank_corr_code'],
                               rtol=1e-4, atol=1e-5)  # the encoders stay frozen


def test_non_finite_loss_stops_the_run_and_keeps_the_last_good_checkpoint(dataset_path, tmp_path, monkeypatch,
                                                                           capsys):
    """A loss that turns NaN inside the compiled training scan (here from step 25 on) is caught at the
    chunk's end: the run stops with a named error, and the latest checkpoint is the step-20 one."""
    from hgr_mjx.agents import gcbc

    real = gcbc.update

    def nan_after_24(state, batch, cfg):
        new, metrics = real(state, batch, cfg)
        return new, {**metrics, 'actor/loss': jnp.where(state.step >= 24, jnp.nan, metrics['actor/loss'])}

    monkeypatch.setattr(gcbc, 'update', nan_after_24)
    pipeline.programs.cache_clear()  # compiled programs of the real update must not be reused, nor these kept
    try:
        argv = ['--preset', 'smoke', '--agent', 'gcbc', '--dataset', dataset_path, '--out', str(tmp_path)]
        assert train.main(argv) == 1
    finally:
        pipeline.programs.cache_clear()
    err = capsys.readouterr().err
    assert "non-finite ['actor/loss'] after training step 30" in err and 'last good state' in err
    assert RunDir(str(tmp_path)).latest_step() == 20


@pytest.mark.parametrize('argv, message', [
    (['--task', 'pointmaze-tiny-navigate'], 'Valid tasks: antmaze'),
    (['--task', 'puzzle-3x3-play'], 'Unknown task .puzzle-3x3-play.'),
    (['--agent.high_alpah=3'], 'unknown hiql-contrastive config keys .*high_alpah'),
    (['--bogus'], 'unrecognised argument'),
    (['--agent', 'hiql', '--agent.horizon=5'], 'unknown hiql config keys .*horizon'),
    (['--steps', '45'], 'chunk_steps . eval_interval . steps'),
])
def test_bad_arguments_get_clear_errors(argv, message, capsys):
    assert train.main(['--preset', 'smoke'] + argv) == 2
    assert re.search(message, capsys.readouterr().err)


@pytest.mark.parametrize('argv, message', [
    (['--steps', '-5'], 'argument --steps: must be a positive integer, got -5'),
    (['--seeds', '0'], 'argument --seeds: must be a positive integer, got 0'),
    (['--final-eval-episodes', '-1'], 'argument --final-eval-episodes: must be 0 or a positive integer, got -1'),
])
def test_non_positive_counts_are_refused_by_name(argv, message, capsys):
    with pytest.raises(SystemExit) as e:
        train.main(['--preset', 'smoke'] + argv)
    assert e.value.code == 2 and message in capsys.readouterr().err


def test_unknown_agent_is_refused(capsys):
    with pytest.raises(SystemExit):
        train.main(['--agent', 'sac'])
    assert 'invalid choice' in capsys.readouterr().err


def test_help_explains_every_flag_and_lists_the_tasks():
    out = subprocess.run([sys.executable, '-m', 'hgr_mjx.train', '--help'], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout
    flags = [a.option_strings[-1] for a in train.build_parser()._actions if a.option_strings]
    for flag in flags:
        assert flag in out
    assert 'pointmaze-medium-navigate' in out and '--agent.KEY=VALUE' in out
    assert 'warp' not in out  # mujoco-mjx's "Failed to import warp" is silenced


def test_dataset_that_does_not_fit_the_task(tmp_path, capsys):
    bad = tmp_path / 'ant.npz'
    n = 20
    terminals = np.zeros(n, bool)
    terminals[9::10] = True
    np.savez_compressed(bad, observations=np.zeros((n, 29), np.float32), actions=np.zeros((n, 8), np.float32),
                        terminals=terminals)
    assert train.main(['--preset', 'smoke', '--dataset', str(bad), '--out', str(tmp_path / 'run')]) == 2
    assert 'dimension 29, the env expects 2' in capsys.readouterr().err


def test_antmaze_without_data_or_expert_says_how_to_get_one(tmp_path, monkeypatch, capsys):
    """AntMaze data is generated with the package's ant expert; with neither a dataset nor an
    expert (here the shipped one is hidden) the CLI says how to get one."""
    from hgr_mjx.experts import ant

    monkeypatch.setenv('OGBENCH_DATA_DIR', str(tmp_path / 'ogbench'))
    monkeypatch.setenv('HGR_MJX_CACHE', str(tmp_path / 'cache'))
    monkeypatch.setattr(ant, 'PACKAGE_DIR', str(tmp_path / 'no_expert'))
    assert train.main(['--task', 'antmaze-large-explore', '--agent', 'gcbc', '--preset', 'smoke',
                       '--out', str(tmp_path / 'run')]) == 2
    assert 'no ant expert' in capsys.readouterr().err


def test_a_finished_run_becomes_a_paper_row(full_run, tmp_path):
    """experiments/from_run: a CLI run directory gives paper_runs' record, which the report reads."""
    from experiments import from_run, report

    rec = from_run.record(str(full_run))
    assert (rec['dataset'], rec['agent'], rec['seeds'], rec['eval_steps']) == (
        'pointmaze-medium-navigate', 'hiql-contrastive', 1, [0, 20, 40])
    ev = json.loads((full_run / 'eval.json').read_text())
    assert np.asarray(rec['task_success']).shape == (1, 3, 5)
    np.testing.assert_allclose(np.asarray(rec['overall_success'])[0], [p['overall'][0] for p in ev['points']])
    assert rec['reported_mean'] == ev['reported_mean'] and rec['final_mean'] == ev['final']['mean']
    assert rec['final_eval_episodes'] == 6 and len(rec['sittings']) == 1 and rec['wall_s'] > 0
    assert rec['protocol'] == '40 steps, 1 seed, report at 40, 2 ep./task, float32'
    assert rec['diagnostic'] == ev['diagnostic'] and 'diagnostic/rank_corr_code' in rec['pretrain_metrics']
    rec.update(_file='paper_x.json', versions=dict(rec['versions'], device='cpu'))
    table = report.paper_table([rec])
    assert '| pointmaze-medium-navigate | hiql-contrastive |' in table
    assert '| 40 steps, 1 seed, report at 40, 2 ep./task, float32 |' in table and '| 98 |' in table
    assert f'| {report.diagnostic(rec)} |' in table and '-' not in report.diagnostic(rec).split(' / ')


def test_an_unfinished_run_is_not_a_paper_row(full_run, tmp_path):
    from experiments import from_run

    for name in ('config.json', 'eval.json', 'metrics.jsonl'):
        (tmp_path / name).write_text((full_run / name).read_text())
    segments = json.loads((full_run / 'segments.json').read_text())
    (tmp_path / 'segments.json').write_text(json.dumps([dict(segments[0], end_step=20, finished=False)]))
    with pytest.raises(ValueError, match='has not finished .step 20 of 40'):
        from_run.record(str(tmp_path))
    with pytest.raises(FileNotFoundError, match='not a hgr_mjx.train run directory'):
        from_run.record(str(tmp_path / 'nowhere'))


def test_default_chunk_divides_the_eval_interval():
    """--eval-interval 25000 alone (not a multiple of the 10k chunk) gets 5k-update chunks; an
    explicit --chunk-steps that does not divide it is an error that names both."""
    args, extra = train.build_parser().parse_known_args(['--task', 'pointmaze-medium-navigate', '--agent', 'gcbc',
                                                         '--steps', '100000', '--eval-interval', '25000'])
    _, _, rc, _ = train.resolve(args, extra)
    assert (rc.chunk_steps, rc.eval_interval, rc.eval_steps[-1]) == (5_000, 25_000, 100_000)
    args, extra = train.build_parser().parse_known_args(['--task', 'pointmaze-medium-navigate', '--agent', 'gcbc',
                                                         '--eval-interval', '25000', '--chunk-steps', '10000'])
    with pytest.raises(ValueError, match='10000, 25000'):
        train.resolve(args, extra)


def test_cpu_xla_flags_are_added_once_and_yield_to_the_users(monkeypatch):
    from hgr_mjx import runtime
    from hgr_mjx.runtime import CPU_XLA_FLAGS, SERIAL_SCHEDULER, use_cpu_xla_flags

    monkeypatch.setattr(runtime, '_jaxlib_version', lambda: (0, 10, 2))
    monkeypatch.setenv('XLA_FLAGS', '--xla_cpu_use_fusion_emitters=true --xla_force_host_platform_device_count=2')
    once = use_cpu_xla_flags(serial_scheduler=True)
    assert use_cpu_xla_flags(serial_scheduler=True) == once == os.environ['XLA_FLAGS']
    assert once.split() == ['--xla_cpu_use_fusion_emitters=true', '--xla_force_host_platform_device_count=2',
                            SERIAL_SCHEDULER]  # the user's own setting of a flag stays
    monkeypatch.delenv('XLA_FLAGS')
    assert use_cpu_xla_flags().split() == list(CPU_XLA_FLAGS)
    # jaxlib 0.11's XLA aborts on the fusion-emitter flag: only the scheduler flag, when asked, is added there
    monkeypatch.setattr(runtime, '_jaxlib_version', lambda: (0, 11, 2))
    monkeypatch.delenv('XLA_FLAGS')
    assert use_cpu_xla_flags() == '' and use_cpu_xla_flags(serial_scheduler=True) == SERIAL_SCHEDULER
    monkeypatch.undo()
    import jaxlib

    assert runtime._jaxlib_version() == tuple(int(p) for p in jaxlib.__version__.split('.')[:3])


# ---- python -m hgr_mjx.evaluate: a saved run evaluated again ---------------------------------------

def test_evaluate_repeats_the_recorded_numbers_and_writes_videos(full_run, capsys):
    """With the run's episode count and all tasks, the latest checkpoint's numbers are the run's last
    point's, bit for bit; --tasks 2 4 --episodes 6 repeats those tasks' episodes of the run's final
    evaluation (its 2 episodes per task, then 4 more). --video writes a video per task, or says why not."""
    from hgr_mjx import evaluate

    ev = json.loads((full_run / 'eval.json').read_text())
    assert evaluate.main([str(full_run), '--video']) == 0
    shown = capsys.readouterr().out
    assert 'the same' in shown
    out = json.loads((full_run / 'eval_40.json').read_text())
    assert (out['step'], out['episodes'], out['task_ids'], out['on_grid']) == (40, 2, [1, 2, 3, 4, 5], True)
    assert out['task_success'] == ev['points'][-1]['task_success'] == out['recorded_task_success']
    assert out['protocol'] == 'checkpoint at 40 steps, 1 seed(s), 2 ep./task, tasks 1/2/3/4/5, float32'
    if 'videos: skipped' in shown:
        assert 'MUJOCO_GL' in shown and out['videos'] == []
    else:
        assert len(out['videos']) == 5 and all((full_run / v).stat().st_size > 0 for v in out['videos'])
    assert evaluate.main([str(full_run), '--tasks', '2', '4', '--episodes', '6', '--step', '40']) == 0
    sub = json.loads((full_run / 'eval_40.json').read_text())
    assert sub['task_ids'] == [2, 4] and sub['episodes'] == 6
    np.testing.assert_allclose(sub['task_success'][0], np.asarray(ev['final']['task_success'][0])[[1, 3]])


def _copy_run(src, dst):
    import shutil

    shutil.copytree(src, dst, ignore=shutil.ignore_patterns('tensorboard', '*.png'))
    return dst


@pytest.mark.parametrize('case, message', [
    ('missing', 'no such run directory'),
    ('not a run', 'no config.json; not a hgr_mjx.train run directory'),
    ('bad json', 'is not valid JSON'),
    ('old version', 'written by another version of hgr_mjx .run format None'),
    ('no step', r'no checkpoint at step 30; it holds \[20, 40\]'),
    ('corrupt', 'checkpoint 40 in .* cannot be read; it is corrupt or incomplete'),
    ('task ids', r'task ids must be distinct, in 1..5; got \[2, 9\]'),
])
def test_evaluate_errors_name_the_problem(full_run, tmp_path, case, message, capsys):
    from hgr_mjx import evaluate

    run, extra = tmp_path / 'run', []
    if case == 'not a run':
        run.mkdir()
    elif case != 'missing':
        _copy_run(full_run, run)
    cfg = run / 'config.json'
    if case == 'bad json':
        cfg.write_text(cfg.read_text()[:-20])
    elif case == 'old version':
        cfg.write_text(json.dumps({k: v for k, v in json.loads(cfg.read_text()).items() if k != 'run_format'}))
    elif case == 'no step':
        extra = ['--step', '30']
    elif case == 'corrupt':
        files = [p for p in (run / 'checkpoints' / '40').rglob('*') if p.is_file() and p.stat().st_size > 64]
        assert files
        for p in files:
            p.write_bytes(b'\0' * 16)
    elif case == 'task ids':
        extra = ['--tasks', '2', '9']
    assert evaluate.main([str(run)] + extra) == 2
    assert re.search(message, capsys.readouterr().err)


def test_evaluate_help_explains_every_flag():
    from hgr_mjx import evaluate

    out = subprocess.run([sys.executable, '-m', 'hgr_mjx.evaluate', '--help'], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout
    for a in evaluate.build_parser()._actions:
        assert (a.option_strings[-1] if a.option_strings else a.metavar) in out


# ---- TensorBoard event files --------------------------------------------------------------------

def test_tensorboard_files_hold_every_metric_and_evaluation(full_run):
    from hgr_mjx.tensorboard import read_scalars

    mean = read_scalars(str(full_run / 'tensorboard' / 'mean'))
    seed = read_scalars(str(full_run / 'tensorboard' / 'seed_0'))
    lines = [json.loads(line) for line in (full_run / 'metrics.jsonl').read_text().splitlines()]
    for key in lines[0]:
        if key == 'step':
            continue
        np.testing.assert_allclose([v for _, v in mean[key]], [line[key] for line in lines], rtol=1e-5)
        assert [s for s, _ in mean[key]] == [line['step'] for line in lines]
        if key != 'steps_per_s':  # one seed: its curve is the mean
            np.testing.assert_allclose([v for _, v in seed[key]], [line[key] for line in lines], rtol=1e-5)
    ev = json.loads((full_run / 'eval.json').read_text())
    assert [s for s, _ in mean['eval/success']] == [0, 20, 40]
    np.testing.assert_allclose([v for _, v in mean['eval/success']], [p['overall'][0] for p in ev['points']])
    np.testing.assert_allclose([v for _, v in seed['eval/task_3']], [p['task_success'][0][2] for p in ev['points']])
    np.testing.assert_allclose(mean['eval/final_success'][0][1], ev['final']['mean'])
    pre = json.loads((full_run / 'pretrain.json').read_text())
    assert mean['pretrain/rep/loss'][-1][0] == 0 and all(s <= 0 for s, _ in mean['pretrain/rep/loss'])
    np.testing.assert_allclose(mean['pretrain/rep/loss'][-1][1], pre['rep/loss'][0], rtol=1e-5)

"""End-to-end CLI runs on the CPU (smoke preset): outputs, kill/resume, single-graph equality, errors."""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess

import jax
import numpy as np
import pytest

from hgr_mjx import checkpoint, pipeline, tasks, train

SHIP_RUN = pathlib.Path(__file__).resolve().parents[1] / 'benchmarks' / 'ship_run.sh'
BASE = ['--preset', 'smoke', '--agent', 'hiql-contrastive', '--seed', '3', '--final-eval-episodes', '6']


@pytest.fixture(scope='module')
def dataset_path(generated):
    return generated('stitch')[0]


@pytest.fixture(scope='module')
def full_run(tmp_path_factory, dataset_path):
    out = tmp_path_factory.mktemp('full')
    assert train.main(BASE + ['--dataset', dataset_path, '--out', str(out)]) == 0
    return out


def _final_params(out):
    args = train.build_parser().parse_args(BASE)
    _, spec, _, _ = train.resolve(args, [])
    env = tasks.make_env('pointmaze-medium-v0', max_episode_steps=50)
    keys = jax.random.split(jax.random.PRNGKey(3), 1)
    like = jax.vmap(lambda k: pipeline.agent_init(k, spec, 2, 2, pipeline.pretrain_init(k, spec, 2)))(keys)
    step, state = checkpoint.restore(checkpoint.manager(str(out)), like)
    return step, state, spec, env


def test_run_directory_contents(full_run):
    cfg = json.loads((full_run / 'config.json').read_text())
    assert cfg['agent'] == 'hiql-contrastive' and cfg['agent_config']['rep_mode'] == 'contrastive'
    assert cfg['pretrain_config']['steps'] == 20 and cfg['run_config']['steps'] == 40
    assert {'jax', 'mujoco', 'device'} <= set(cfg['versions'])
    assert cfg['xla_flags'] == os.environ.get('XLA_FLAGS', '').strip()  # the paper rows carry it on
    lines = [json.loads(l) for l in (full_run / 'metrics.jsonl').read_text().splitlines()]
    assert [l['step'] for l in lines] == [10, 20, 30, 40]
    assert all(np.isfinite(l['value/loss']) and l['steps_per_s'] > 0 for l in lines)
    ev = json.loads((full_run / 'eval.json').read_text())
    assert [p['step'] for p in ev['points']] == [0, 20, 40]
    assert np.array(ev['points'][-1]['task_success']).shape == (1, 5)
    assert 0.0 <= ev['reported_mean'] <= 1.0
    for png in ('success.png', 'trajectories.png'):
        assert (full_run / png).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert (full_run / 'checkpoints').is_dir()


def test_mismatched_checkpoint_is_refused_clearly(full_run):
    _, state, _, _ = _final_params(full_run)
    wrong = {**state.params, 'extra': jax.numpy.zeros(3)}  # another agent's or version's layout
    with pytest.raises(ValueError, match="does not match this run's state"):
        checkpoint.restore(checkpoint.manager(str(full_run)), state.replace(params=wrong))


def test_kill_and_resume_equals_uninterrupted(full_run, dataset_path, tmp_path):
    # The "killed" run stops after its step-20 checkpoint; --resume then continues to step 40.
    assert train.main(BASE + ['--dataset', dataset_path, '--out', str(tmp_path), '--steps', '20']) == 0
    assert train.main(BASE + ['--dataset', dataset_path, '--out', str(tmp_path)]) == 2  # refuses without --resume
    assert train.main(BASE + ['--dataset', dataset_path, '--out', str(tmp_path), '--resume']) == 0
    a_step, a, _, _ = _final_params(full_run)
    b_step, b, _, _ = _final_params(tmp_path)
    assert a_step == b_step == 40
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        np.testing.assert_array_equal(x, y)
    ea = json.loads((full_run / 'eval.json').read_text())['points']
    eb = json.loads((tmp_path / 'eval.json').read_text())['points']
    assert ea == eb
    steps = [json.loads(l)['step'] for l in (tmp_path / 'metrics.jsonl').read_text().splitlines()]
    assert steps == [10, 20, 30, 40]


def _ship(script_args, cwd):
    env = {**os.environ, 'OUT': str(cwd / 'out')}
    return subprocess.run(['bash', str(SHIP_RUN), *script_args], cwd=cwd, env=env, capture_output=True, text=True)


def test_stop_after_ship_and_resume_equals_uninterrupted(full_run, dataset_path, tmp_path, capsys):
    # --stop-after 0 stops after the first chunk (step 10, between evaluation points) with status 3.
    # benchmarks/ship_run.sh moves the stopped run and its data, in parts, to another directory (a
    # later device machine), refusing a missing or corrupt part; --resume there skips pre-training
    # (the checkpoint holds the encoders) and ends where the uninterrupted run did.
    here, there = tmp_path / 'here', tmp_path / 'there'
    run = here / 'runs' / 'long' / 'pm'
    assert train.main(BASE + ['--dataset', dataset_path, '--out', str(run), '--stop-after', '0']) == train.STOPPED
    assert 'checkpoint at step 10' in capsys.readouterr().out
    name = json.loads((run / 'config.json').read_text())['dataset']['name']
    (here / 'runs' / 'datasets').mkdir()
    shutil.copy(dataset_path, here / 'runs' / 'datasets' / f'{name}.npz')
    packed = _ship(['pack', 'runs/long/pm'], here)
    assert packed.returncode == 0 and 'checkpoint 10' in packed.stdout, packed.stdout + packed.stderr
    assert _ship(['out', '0'], here).returncode == 0
    parts = sorted((here / 'out' / 'ship').iterdir())
    carried = there / 'runs' / 'ship' / 'pm'
    carried.mkdir(parents=True)
    for p in parts[1:]:  # the first part is not carried yet
        shutil.copy(p, carried)
    missing = _ship(['in', 'pm'], there)
    assert missing.returncode == 2 and 'pm.part00' in missing.stdout
    blob = bytearray(parts[0].read_bytes())
    blob[len(blob) // 2] ^= 1
    (carried / parts[0].name).write_bytes(bytes(blob))
    corrupt = _ship(['in', 'pm'], there)
    assert corrupt.returncode == 1 and 'corrupt' in corrupt.stdout and not (there / 'runs' / 'long').exists()
    shutil.copy(parts[0], carried)
    assert _ship(['in', 'pm'], there).returncode == 0
    moved = there / 'runs' / 'long' / 'pm'
    argv = BASE + ['--dataset', str(there / 'runs' / 'datasets' / f'{name}.npz'), '--out', str(moved), '--resume']
    assert train.main(argv) == 0
    assert 'pre-training skipped' in capsys.readouterr().out
    _, a, _, _ = _final_params(full_run)
    _, b, _, _ = _final_params(moved)
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        np.testing.assert_array_equal(x, y)
    ea, eb = (json.loads((d / 'eval.json').read_text()) for d in (full_run, moved))
    assert ea['points'] == eb['points'] and ea['final'] == eb['final']
    segments = json.loads((moved / 'segments.json').read_text())
    assert [(s['start_step'], s['end_step'], s['finished']) for s in segments] == [(0, 10, False), (10, 40, True)]
    assert all(s['wall_s'] > 0 and s['device'] for s in segments)


def test_single_graph_run_equals_chunked_cli(full_run, dataset_path):
    """pipeline.run (one jit, vmapped over seeds) gives the CLI's parameters and evaluations; its
    deferred, batched evaluation of every point equals the CLI's evaluation inside the loop."""
    step, cli_state, spec, env = _final_params(full_run)
    from hgr_mjx.data.dataset import from_npz

    ds = from_npz(dataset_path)
    rc = pipeline.RunConfig(steps=40, eval_interval=20, eval_episodes=2, chunk_steps=10, report_steps=(40,),
                            final_eval_episodes=6)
    keys = jax.random.split(jax.random.PRNGKey(3), 1)
    result = jax.jit(jax.vmap(lambda k, d: pipeline.run(k, spec, env, d, rc), in_axes=(0, None)))(keys, ds)
    for x, y in zip(jax.tree_util.tree_leaves(result.state.params), jax.tree_util.tree_leaves(cli_state.params)):
        np.testing.assert_allclose(x, y, rtol=1e-5, atol=1e-6)
    ev = json.loads((full_run / 'eval.json').read_text())['points']
    np.testing.assert_allclose(np.asarray(result.eval_success).mean(-1)[0], [p['task_success'][0] for p in ev])
    final = np.asarray(result.final_success[0])
    assert final.shape == (5, 6)  # the last point's 2 episodes per task, then 4 more under new keys
    np.testing.assert_array_equal(final[:, :2], np.asarray(result.eval_success[0, -1]))
    cli_final = json.loads((full_run / 'eval.json').read_text())['final']  # --final-eval-episodes 6
    assert cli_final['episodes'] == 6
    np.testing.assert_allclose(cli_final['task_success'][0], final.mean(-1))


@pytest.mark.parametrize('argv, message', [
    (['--task', 'pointmaze-tiny-navigate'], 'Valid tasks'),
    (['--agent.high_alpah=3'], 'unknown hiql-contrastive config keys .*high_alpah'),
    (['--bogus'], 'unrecognised argument'),
    (['--pretrain.horizon=5', '--agent', 'hiql'], 'only to hiql-contrastive'),
])
def test_bad_arguments_get_clear_errors(argv, message, capsys):
    assert train.main(['--preset', 'smoke'] + argv) == 2
    import re

    assert re.search(message, capsys.readouterr().err)


def test_unknown_agent_is_refused(capsys):
    with pytest.raises(SystemExit):
        train.main(['--agent', 'sac'])
    assert 'invalid choice' in capsys.readouterr().err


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
    """benchmarks/paper_from_run: a CLI run directory gives paper_runs' record, which the report reads."""
    from benchmarks import paper_from_run, paper_report

    rec = paper_from_run.record(str(full_run))
    assert (rec['dataset'], rec['agent'], rec['seeds'], rec['eval_steps']) == (
        'pointmaze-medium-navigate', 'hiql-contrastive', 1, [0, 20, 40])
    ev = json.loads((full_run / 'eval.json').read_text())
    assert np.asarray(rec['task_success']).shape == (1, 3, 5)
    np.testing.assert_allclose(np.asarray(rec['overall_success'])[0], [p['overall'][0] for p in ev['points']])
    assert rec['reported_mean'] == ev['reported_mean'] and rec['final_mean'] == ev['final']['mean']
    assert rec['final_eval_episodes'] == 6 and len(rec['sittings']) == 1 and rec['wall_s'] > 0
    assert rec['xla_flags'] == json.loads((full_run / 'config.json').read_text())['xla_flags']
    rec['_file'] = 'paper_x.json'
    assert '| pointmaze-medium-navigate | hiql-contrastive | 40 | 1 |' in paper_report.paper_table([rec])


def test_an_unfinished_run_is_not_a_paper_row(full_run, tmp_path):
    from benchmarks import paper_from_run

    for name in ('config.json', 'eval.json', 'metrics.jsonl'):
        (tmp_path / name).write_text((full_run / name).read_text())
    segments = json.loads((full_run / 'segments.json').read_text())
    (tmp_path / 'segments.json').write_text(json.dumps([dict(segments[0], end_step=20, finished=False)]))
    with pytest.raises(ValueError, match='has not finished .step 20 of 40'):
        paper_from_run.record(str(tmp_path))
    with pytest.raises(FileNotFoundError, match='not a hgr_mjx.train run directory'):
        paper_from_run.record(str(tmp_path / 'nowhere'))

"""The ablation sweep and the paper report, end to end on a tiny dataset: the vmapped variants
train and evaluate, their records carry what the report needs, and studies split over several
files merge into one table; a variant run gets its own row. Also the code probe, and the data
benchmark's guard on the dataset cache, and the ant's contact counter."""

from __future__ import annotations

import json
import os
import shutil
import sys

import jax
import numpy as np
import pytest

from benchmarks import ablations, ant_contact_counts, code_probe, datagen, paper_report, paper_runs, step_profile
from benchmarks.ant_solver_caps import wall_rollout
from benchmarks.common import int_pairs
from hgr_mjx import tasks
from hgr_mjx.data.dataset import from_npz, stand_in
from hgr_mjx.envs import mjcf


def _ablation_cli(monkeypatch, tmp_path, generated, variants: list[str], tag: str):
    path, _ = generated('navigate')
    cache = tmp_path / 'cache'
    cache.mkdir(exist_ok=True)
    shutil.copy(path, cache / 'pointmaze-medium-navigate-v0.npz')
    monkeypatch.setenv('HGR_MJX_CACHE', str(cache))
    monkeypatch.setenv('OGBENCH_DATA_DIR', str(tmp_path / 'no-ogbench'))
    tiny = ['--agent', 'actor_hidden_dims=[16]', '--agent', 'value_hidden_dims=[16]', '--agent', 'batch_size=32',
            '--pretrain', 'hidden_dims=[16]', '--pretrain', 'batch_size=32', '--pretrain', 'steps=40']
    argv = ['ablations', '--seeds', '2', '--steps', '40', '--eval-interval', '20', '--eval-episodes', '2',
            '--max-episode-steps', '20', '--tag', tag, '--out', str(tmp_path / 'results'), '--variants', *variants,
            *tiny]
    monkeypatch.setattr(sys, 'argv', argv)
    ablations.main()


def test_ablation_sweep_and_report(monkeypatch, tmp_path, generated, capsys):
    """base and in-batch negatives share one vmapped graph (2 variants x 2 seeds); the report
    tables them with paired differences and draws the ablation plot."""
    _ablation_cli(monkeypatch, tmp_path, generated, ['base', 'in-batch negatives'], 'sweep')
    results = tmp_path / 'results'
    (path,) = results.glob('ablations_pointmaze-medium-navigate_sweep_*.json')
    rec = json.loads(path.read_text())
    assert [r['variant'] for r in rec['rows']] == ['base', 'in-batch negatives']
    for r in rec['rows']:
        assert len(r['reported_per_seed']) == 2
        assert np.asarray(r['overall_success']).shape == (2, 3)  # seeds x eval points (0, 20, 40)
        assert r['group'] == ['base', 'in-batch negatives']
        assert all(np.isfinite(np.asarray(v)).all() for v in r['pretrain_metrics'].values())
    assert rec['rows'][1]['pretrain_config']['negatives'] == 'in_batch'

    monkeypatch.setattr(sys, 'argv', ['paper_report', '--results', str(results)])
    paper_report.main()
    table = (results / 'paper_table.md').read_text()
    assert '| base |' in table and '| in-batch negatives |' in table
    assert os.path.exists(results / 'plots' / 'ablations_pointmaze-medium-navigate.png')


def _record(variants: dict[str, list[float]], steps: int = 100, device: str = 'cpu') -> dict:
    rows = [dict(variant=v, reported_per_seed=s, reported_mean=float(np.mean(s)), reported_std=float(np.std(s)),
                 pretrain_metrics={'rep/accuracy': [0.8, 0.9]}) for v, s in variants.items()]
    return dict(dataset='d', run_config=dict(steps=steps, eval_interval=50), seeds=2, base_seed=0,
                compute_dtype='bfloat16', versions=dict(device=device), rows=rows, _file='f.json')


def test_paper_runs_compile_only_compiles_and_runs_nothing(monkeypatch, tmp_path, capsys):
    """--compile-only (the device scripts' compile-ahead) compiles each run and stops: nothing is
    executed, no result file is written, and a dataset not on disk is not generated (zeros of
    its recipe's shapes stand in)."""
    monkeypatch.setenv('HGR_MJX_CACHE', str(tmp_path / 'empty-cache'))
    monkeypatch.setenv('OGBENCH_DATA_DIR', str(tmp_path / 'no-ogbench'))

    def never(*_):
        raise AssertionError('--compile-only ran the compiled program')

    monkeypatch.setattr(paper_runs, 'timed', never)
    monkeypatch.setattr(paper_runs, 'load_dataset', never)
    out = tmp_path / 'results'
    monkeypatch.setattr(sys, 'argv', ['paper_runs', '--datasets', 'pointmaze-medium-navigate', '--agents', 'gcbc',
                                      '--seeds', '2', '--steps', '20', '--eval-interval', '20', '--eval-episodes', '2',
                                      '--final-eval-episodes', '0', '--max-episode-steps', '10', '--agent',
                                      'actor_hidden_dims=[16]', '--agent', 'batch_size=32', '--out', str(out),
                                      '--compile-only'])
    paper_runs.main()
    printed = capsys.readouterr().out
    assert "recipe's shapes" in printed and "'compiled_into_cache_s'" in printed
    assert not out.exists() or not list(out.iterdir())
    assert not (tmp_path / 'empty-cache' / 'pointmaze-medium-navigate-v0.npz').exists()


def test_stand_in_has_the_shapes_of_generated_data(generated):
    """A program compiled for the stand-in serves the real data only if every array's shape and
    dtype match: checked against a generated dataset of the same episode count."""
    path, _ = generated('navigate')
    real = from_npz(path)
    recipe = tasks.dataset_recipe('pointmaze-medium-navigate-v0')
    n_episodes = real.observations.shape[0] // recipe.episode_length
    fake = stand_in(n_episodes, recipe.episode_length, real.observations.shape[1], real.actions.shape[1])
    spec = lambda ds: jax.tree.map(lambda x: (x.shape, x.dtype), ds)
    assert spec(fake) == spec(real)
    np.testing.assert_array_equal(fake.start_idx, real.start_idx)
    np.testing.assert_array_equal(fake.valid_idx, real.valid_idx)


def test_ablation_table_merges_files_and_pairs_seeds():
    """Two files of one study (here from two devices) make one table, rows in the sweep's order,
    each against the base as the mean ± std of the per-seed difference and naming its device;
    another step count is another study."""
    table = paper_report.ablation_table([_record({'H=5': [0.5, 0.9]}, device='gpu'), _record({'base': [0.6, 0.7]}),
                                         _record({'base': [0.1, 0.1]}, steps=200)])
    first, second = table.split('\nd, 2 seeds, 200 steps')
    lines = [ln for ln in first.splitlines() if ln.startswith('| base') or ln.startswith('| H=5')]
    assert [ln.split(' | ')[0] for ln in lines] == ['| base', '| H=5']
    assert '| +5.0 ± 15.0 |' in lines[1]  # differences -10 and +20 points
    assert '| 0.850 | gpu |' in lines[1] and '| cpu |' in lines[0]
    assert '| base |' in second and 'H=5' not in second


def _paper_run(agent: str, mean: float, variant: str | None = None, steps: int = 100) -> dict:
    return dict(dataset='antmaze-medium-explore', agent=agent, variant=variant, run_config=dict(steps=steps),
                seeds=4, reported_mean=mean, reported_std=0.0, agent_config=dict(compute_dtype='bfloat16'),
                versions=dict(device='gpu'), _file=f'{agent}-{variant}-{steps}.json')


def test_paper_table_gives_a_variant_its_own_row_after_the_agents():
    """A --variant run of hiql-contrastive is listed after the three agents under its own name,
    without the paper's number (that belongs to the method as published), and the plain run keeps
    its row and the paper's number; an agent never run is listed as such."""
    table = paper_report.paper_table([_paper_run('hiql-contrastive', 0.1, 'raw-state'), _paper_run('hiql', 0.3),
                                      _paper_run('hiql-contrastive', 0.0)])
    cells = [[c.strip() for c in ln.split('|')[1:-1]] for ln in table.splitlines()[2:]]
    rows = [c[1:4] + c[6:7] for c in cells]
    assert rows == [['gcbc', 'not run', '', '2 ± 1'],
                    ['hiql', '100', '4', '37 ± 10'],
                    ['hiql-contrastive', '100', '4', '47'],
                    ['hiql-contrastive (raw-state)', '100', '4', '-']]
    assert '| 10.0 ± 0.0 |' in table.splitlines()[-1]


def test_paper_table_rows_an_agent_by_its_longest_run():
    """Of two plain runs of one agent, the longer (whichever file comes first) is the agent's row,
    with the published number; the shorter follows it, labelled with its steps."""
    runs = [_paper_run('gcbc', 0.2, steps=100_000), _paper_run('gcbc', 0.1, steps=1_000_000)]
    for order in (runs, runs[::-1]):
        cells = [[c.strip() for c in ln.split('|')[1:-1]] for ln in paper_report.paper_table(order).splitlines()[2:]]
        assert [c[1:3] + c[4:5] + c[6:7] for c in cells[:2]] == [['gcbc', '1,000,000', '10.0 ± 0.0', '2 ± 1'],
                                                                 ['gcbc (100k steps)', '100,000', '20.0 ± 0.0', '-']]


def test_cap_pairs_parse_or_name_the_flag(capsys):
    """'A:B' caps become integer pairs; a malformed one is an error naming the flag and the form."""
    import argparse

    parser = argparse.ArgumentParser()
    assert int_pairs(parser, ['8:16', '32:32'], '--caps', 'POINTS:PAIRS') == [(8, 16), (32, 32)]
    for bad in (['16'], ['8:x'], ['1:2:3']):
        with pytest.raises(SystemExit):
            int_pairs(parser, bad, '--caps', 'POINTS:PAIRS')
        assert '--caps takes POINTS:PAIRS' in capsys.readouterr().err


def test_profile_sorts_kernels_into_kinds_and_duration_bins():
    """The GPU kernel names of a recorded HIQL profile land in their kinds, and a trace's events
    are summed per step by kind and by duration."""
    names = {'sm90_xmma_gemm_f32f32_tf32f32_f32_nn_n': 'gemm', 'void cutlass::Kernel2<cutlass_80_tensorop>': 'gemm',
             'gemm_fusion_dot_general_126': 'gemm', 'nvjet_sm90_tst_64x128_64x8_2x1_v_bz_TNN': 'gemm',
             'input_reduce_fusion_32': 'reduction',
             'wrapped_concatenate_2': 'concatenate', 'loop_multiply_tanh_fusion': 'elementwise',
             'loop_transpose_fusion': 'copy_transpose', 'rng_bit_generator': 'other'}
    assert {n: step_profile.kernel_kind(n) for n in names} == names
    events = [('loop_add_fusion', 2_000), ('loop_add_fusion', 2_500), ('gemm_fusion_dot', 150_000)]
    by_kind = step_profile.per_step(events, lambda name, dur: step_profile.kernel_kind(name), steps=2)
    assert by_kind == {'gemm': dict(kernels_per_step=0.5, us_per_step=75.0),
                       'elementwise': dict(kernels_per_step=1.0, us_per_step=2.2)}
    by_bin = step_profile.per_step(events, lambda name, dur: step_profile.duration_bin(dur), steps=1)
    assert by_bin == {'over_100us': dict(kernels_per_step=1, us_per_step=150.0),
                      'under_3us': dict(kernels_per_step=2, us_per_step=4.5)}


def test_ridge_probe_scores_what_the_input_determines():
    """Held-out R^2 is ~1 for a target linear in the input, ~0 for one independent of it, and
    rows that do not pair up are an error naming both shapes."""
    rng = np.random.default_rng(0)
    x, x_test = rng.normal(size=(500, 3)), rng.normal(size=(200, 3))
    w = rng.normal(size=(3, 2))
    assert code_probe.ridge_r2(x, x @ w, x_test, x_test @ w) > 0.999
    assert abs(code_probe.ridge_r2(x, rng.normal(size=(500, 2)), x_test, rng.normal(size=(200, 2)))) < 0.05
    with pytest.raises(ValueError, match='rows differ'):
        code_probe.ridge_r2(x, x[:10] @ w, x_test, x_test @ w)


def test_contact_counter_sees_the_floor_and_the_walls():
    """An ant lifted 5 m has no contacts. The wall rollout's ant touches the floor in most rows,
    and a wall where the rollout flags one; wall contacts are a part of all contacts."""
    model = mjcf.antmaze_model('medium')
    _, _, _, nxt, wall = wall_rollout()
    rows = np.concatenate([nxt, np.zeros((len(nxt), model.nv))], 1)
    lifted = rows[:1].copy()
    lifted[0, 2] = 5.0
    total, walls = ant_contact_counts.contact_counts(model, np.concatenate([lifted, rows]))
    assert total[0] == 0 and walls[0] == 0
    assert (total[1:] > 0).mean() > 0.5 and (walls <= total).all()  # random actions: the ant hops
    assert (walls[1:] > 0).sum() >= 5 and ((walls[1:] > 0) <= wall | np.roll(wall, 1)).mean() > 0.9


def test_mlp_probe_decodes_what_a_linear_one_cannot():
    """A target that is a product and a square of the inputs: ridge R^2 ~0, the MLP's near 1; an
    independent target stays ~0 for the MLP too, and unpaired rows are an error."""
    rng = np.random.default_rng(0)
    x, x_test = rng.normal(size=(4000, 3)), rng.normal(size=(1000, 3))
    target = lambda v: np.stack([v[:, 0] * v[:, 1], v[:, 2] ** 2], 1)
    key = jax.random.PRNGKey(0)
    assert code_probe.ridge_r2(x, target(x), x_test, target(x_test)) < 0.05
    assert code_probe.mlp_r2(x, target(x), x_test, target(x_test), 1500, key) > 0.9
    assert abs(code_probe.mlp_r2(x, rng.normal(size=(4000, 2)), x_test, rng.normal(size=(1000, 2)), 300, key)) < 0.1
    with pytest.raises(ValueError, match='rows differ'):
        code_probe.mlp_r2(x, target(x)[:10], x_test, target(x_test), 10, key)


def test_code_probe_end_to_end_on_a_point_maze(monkeypatch, tmp_path, generated):
    """Pre-train tiny encoders, probe from code, state and both: the state holds the point's
    position exactly, a 2-D state has no body target, and the record names its pre-training."""
    path, _ = generated('navigate')
    out = tmp_path / 'results'
    monkeypatch.setattr(sys, 'argv', ['code_probe', '--dataset', 'pointmaze-medium-navigate', '--data',
                                      os.path.dirname(path), '--pretrain', 'steps=30', '--pretrain', 'batch_size=32',
                                      '--pretrain', 'hidden_dims=[16]', '--mlp-steps', '200', '--out', str(out)])
    code_probe.main()
    (record,) = [json.loads(f.read_text()) for f in out.glob('code_probe_pointmaze-medium-navigate_pre30_*.json')]
    rows = {r['input']: r for r in record['rows']}
    assert list(rows) == list(code_probe.INPUTS)
    assert rows['state']['r2_position'] > 0.999 and rows['code+state']['r2_position'] > 0.999
    assert rows['state']['mlp_r2_position'] > 0.9 and record['mlp']['steps'] == 200
    assert 'r2_body' not in rows['code'] and rows['code']['dims'] == 10
    assert record['pretrain_config']['steps'] == 30 and 'rep/accuracy' in record['pretrain_metrics']


def test_datagen_keeps_only_whole_recipes(monkeypatch, tmp_path, capsys):
    """--keep writes into the dataset cache that training reads, so a partial dataset
    (--episodes below the recipe's N) is refused before anything is collected."""
    monkeypatch.setenv('HGR_MJX_CACHE', str(tmp_path / 'cache'))
    monkeypatch.setattr(sys, 'argv', ['datagen', '--dataset', 'pointmaze-medium-navigate-v0', '--keep',
                                      '--episodes', '2', '--out', str(tmp_path / 'results')])
    with pytest.raises(SystemExit):
        datagen.main()
    assert "--keep needs the recipe's 1000 episodes, not --episodes 2" in capsys.readouterr().err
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


def test_compiled_hiql_step_names_every_pass_and_the_trace_joins_it(tmp_path):
    """Every named pass of a compiled HIQL scan shows up in its optimised HLO, the passes that train
    also backward, and the CPU trace's kernels (their `hlo_op` stats) map onto those names."""
    from jax.profiler import ProfileData

    from benchmarks import hlo_scopes
    from benchmarks.train_throughput import random_walk_dataset
    from hgr_mjx.agents import registry

    spec = registry.make_agent('hiql', dict(batch_size=8, actor_hidden_dims=(8,), value_hidden_dims=(8,)))
    state = spec.module.init(jax.random.PRNGKey(0), 2, 2, spec.config)
    ds = random_walk_dataset(4, 30, 2, 2)
    compiled = jax.jit(lambda s, d: registry.train_steps(spec.module, spec.config, s, d, 3, 'mean')).lower(
        state, ds).compile()
    scopes = hlo_scopes.instruction_scopes(compiled.as_text())
    found = set(scopes.values())
    assert {(s, 'forward') for s in hlo_scopes.SCOPES} <= found
    assert {(s, 'backward') for s in ('value_online', 'low_actor', 'high_actor')} <= found
    assert ('value_target', 'backward') not in found and ('value_advantage', 'backward') not in found
    assert hlo_scopes.scope_of('jit(f)/transpose(jvp(value_online))/Dense_0/dot') == ('value_online', 'backward')
    assert hlo_scopes.scope_of('jit(f)/value_onlineX/add') == (hlo_scopes.UNNAMED, 'forward')
    text = '\n'.join([  # a fusion without metadata takes its computation's op_name, tuple headers included
        '%fused_computation.3 (p: f32[2]) -> (f32[2], /*index=1*/f32[2]) {',
        '  %a.1 = f32[2]{0} add(f32[2]{0} %p, f32[2]{0} %p), metadata={op_name="jit(f)/optimizer/add"}',
        '  ROOT %t = (f32[2]{0}, f32[2]{0}) tuple(%a.1, %a.1)', '}',
        'ENTRY %main.9 (x: f32[2]) -> (f32[2], /*index=1*/f32[2]) {',
        '  %x = f32[2]{0} parameter(0)',
        '  ROOT %loop_add_fusion.2 = (f32[2]{0}, f32[2]{0}) fusion(%x), kind=kLoop, calls=%fused_computation.3', '}'])
    snippet = hlo_scopes.instruction_scopes(text)
    assert snippet['loop_add_fusion_2'] == ('optimizer', 'forward')
    assert snippet['x'] == (hlo_scopes.UNNAMED, 'forward')

    compiled(state, ds)
    with jax.profiler.trace(str(tmp_path)):
        jax.block_until_ready(compiled(state, ds))
    data = ProfileData.from_file(str(next(tmp_path.rglob('*.xplane.pb'))))
    events = [(dict(ev.stats)['hlo_op'], ev.duration_ns) for plane in data.planes for line in plane.lines
              for ev in line.events if 'hlo_op' in dict(ev.stats)]
    summed = step_profile.per_step(events, lambda inst, dur: hlo_scopes.scope_key(inst, scopes), steps=3)
    assert events and 'unmatched' not in summed, sorted(summed)
    assert any(k.startswith('value_online/') for k in summed)


def test_critical_path_counts_launched_ops_on_the_longest_dependency_chain():
    """Two independent fusions feeding a third are 3 launched ops on a chain of 2; parameters,
    tuples and get-tuple-elements launch nothing; the loop body is what is counted."""
    from benchmarks.train_throughput import critical_path_ops, loop_body

    text = '\n'.join([
        '%body.1 (p: (f32[2], s32[])) -> (f32[2], /*index=1*/s32[]) {',
        '  %p = (f32[2]{0}, s32[]) parameter(0)',
        '  %x = f32[2]{0} get-tuple-element((f32[2]{0}, s32[]) %p), index=0',
        '  %a = f32[2]{0} fusion(f32[2]{0} %x), kind=kLoop, calls=%f.1',
        '  %b = f32[2]{0} fusion(f32[2]{0} %x), kind=kLoop, calls=%f.2',
        '  %c = f32[2]{0} fusion(f32[2]{0} %a, f32[2]{0} %b), kind=kLoop, calls=%f.3',
        '  %i = s32[] get-tuple-element((f32[2]{0}, s32[]) %p), index=1',
        '  ROOT %t = (f32[2]{0}, s32[]) tuple(f32[2]{0} %c, s32[] %i)', '}',
        'ENTRY %main.2 (x: (f32[2], s32[])) -> (f32[2], /*index=1*/s32[]) {',
        '  %x.1 = (f32[2]{0}, s32[]) parameter(0)',
        '  ROOT %w = (f32[2]{0}, s32[]) while((f32[2]{0}, s32[]) %x.1), condition=%cond.1, body=%body.1', '}'])
    assert critical_path_ops(loop_body(text)) == 2

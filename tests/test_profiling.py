"""Issue 56's measuring tools on the CPU: the trace summary on a made-up GPU trace, the profile script's
wiring, and the OGBench reference loop against a stand-in impls folder (the real one is fetched on the
GPU machine; tests never download)."""

from __future__ import annotations

import json
import sys
import textwrap

import pytest

from benchmarks import ogbench_reference, profile_step


def _trace():
    meta = [dict(ph='M', name='process_name', pid=1, args=dict(name='/device:GPU:0')),
            dict(ph='M', name='process_name', pid=2, args=dict(name='/host:CPU')),
            dict(ph='M', name='thread_name', pid=1, tid=10, args=dict(name='Stream #13(Compute)')),
            dict(ph='M', name='thread_name', pid=1, tid=11, args=dict(name='Stream #14(MemcpyD2D)')),
            dict(ph='M', name='thread_name', pid=1, tid=12, args=dict(name='XLA Ops'))]
    k = [dict(ph='X', pid=1, tid=10, ts=100, dur=10, name='sm90_xmma_gemm_bf16bf16_bf16f32'),
         dict(ph='X', pid=1, tid=11, ts=105, dur=7, name='loop_add_fusion'),  # overlaps the gemm
         dict(ph='X', pid=1, tid=10, ts=120, dur=5, name='input_reduce_fusion'),
         dict(ph='X', pid=1, tid=11, ts=130, dur=1, name='Memcpy DtoD'),
         dict(ph='X', pid=1, tid=10, ts=140, dur=2, name='cutlass_80_tensorop_gemm'),
         dict(ph='X', pid=1, tid=12, ts=100, dur=42, name='dot.3'),  # a derived lane: left out
         dict(ph='X', pid=2, tid=1, ts=90, dur=60, name='PjitFunction')]  # the host: left out
    return dict(traceEvents=meta + k)


def test_trace_summary_counts_kernels_by_kind_and_the_gaps_between_them():
    kernels = profile_step.device_kernels(_trace())
    assert len(kernels) == 5
    s = profile_step.summarize(kernels, updates=2, wall_s=100e-6)
    # busy: [100, 112) + [120, 125) + [130, 131) + [140, 142) = 20 us over a span of 42 us
    assert s['busy_ms_per_update'] == pytest.approx(0.010) and s['gap_ms_per_update'] == pytest.approx(0.011)
    assert s['kernel_ms_per_update'] == pytest.approx(0.0125) and s['kernels_per_update'] == 2.5
    assert s['busy_share_of_wall'] == pytest.approx(0.2)
    assert {k: v['kernels_per_update'] for k, v in s['by_kind'].items()} == {
        'matmul': 1.0, 'fusion': 0.5, 'reduction': 0.5, 'copy': 0.5}
    assert s['by_kind']['matmul']['share'] == pytest.approx(12 / 25)
    assert s['top_kernels'][0]['name'].startswith('sm90_xmma_gemm') and s['top_kernels'][0]['kind'] == 'matmul'
    assert profile_step.kernel_kind('some_custom_call') == 'other'


def test_profile_script_records_the_step_and_says_when_no_gpu_is_there(tmp_path, capsys):
    profile_step.main(['--agent', 'gcbc', '--small', '--seeds', '1', '--scan-steps', '4', '--episodes', '3',
                       '--obs-dim', '2', '--act-dim', '2', '--trace-dir', str(tmp_path / 'trace'),
                       '--out', str(tmp_path)])
    (path,) = tmp_path.glob('profile_step_gcbc_*.json')
    row = json.loads(path.read_text())['rows'][0]
    assert row['steps_per_s'] > 0 and row['gflops_per_step'] is not None and row['byte_floor_ms'] > 0  # tiny nets
    assert row['kernels'] == 0 and 'no device kernels' in row['note']
    assert 'steps_per_s' in capsys.readouterr().out


def test_profile_script_profiles_an_env_step(tmp_path):
    profile_step.main(['--env', 'pointmaze-medium-v0', '--batch', '2', '--env-steps', '2',
                       '--trace-dir', str(tmp_path / 'trace'), '--out', str(tmp_path)])
    (path,) = tmp_path.glob('profile_step_env_pointmaze-medium-v0_*.json')
    row = json.loads(path.read_text())['rows'][0]
    assert (row['env'], row['batch'], row['env_steps']) == ('pointmaze-medium-v0', 2, 2)
    assert row['env_steps_per_s'] > 0 and row['contact_slots'] >= 0 and row['compile_s'] > 0
    assert row['kernels'] == 0 and 'no device kernels' in row['note']
    with pytest.raises(SystemExit):
        profile_step.main(['--env', 'pointmaze-medium-v0', '--batch', '0'])


STAND_IN = {
    'agents/__init__.py': 'from agents.hiql import HIQLAgent\nagents = dict(hiql=HIQLAgent)\n',
    'agents/hiql.py': '''
        import jax, jax.numpy as jnp

        def get_config():
            return dict(batch_size=16, dataset_class='GCDataset')

        class HIQLAgent:
            """A linear fit standing in for OGBench's agent: create(seed, obs, actions, config), update(batch)."""
            def __init__(self, w):
                self.w = w

            @classmethod
            def create(cls, seed, obs, actions, config):
                return cls(jnp.zeros((obs.shape[-1], actions.shape[-1])))

            def update(self, batch):
                w, loss = _step(self.w, batch['observations'], batch['actions'])
                return HIQLAgent(w), dict(loss=loss)

        @jax.jit
        def _step(w, x, y):
            loss, g = jax.value_and_grad(lambda w: jnp.mean((x @ w - y) ** 2))(w)
            return w - 0.1 * g, loss
        ''',
    'utils/__init__.py': '',
    'utils/datasets.py': '''
        import numpy as np

        class Dataset(dict):
            @classmethod
            def create(cls, **fields):
                return cls(fields)

        class GCDataset:
            def __init__(self, dataset, config):
                self.dataset, self.rng = dataset, np.random.default_rng(0)

            def sample(self, n):
                idx = self.rng.integers(0, len(self.dataset['observations']), n)
                return {k: v[idx] for k, v in self.dataset.items()}
        '''}


def test_ogbench_reference_times_its_loop_and_its_update(tmp_path, monkeypatch):
    impls = tmp_path / 'impls'
    for name, text in STAND_IN.items():
        (impls / name).parent.mkdir(parents=True, exist_ok=True)
        (impls / name).write_text(textwrap.dedent(text))
    monkeypatch.setattr(sys, 'path', list(sys.path))
    for m in [m for m in sys.modules if m.split('.')[0] in ('agents', 'utils')]:
        monkeypatch.delitem(sys.modules, m)
    try:
        ogbench_reference.main(['--impls', str(impls), '--steps', '3', '--repeats', '1', '--episodes', '2',
                                '--obs-dim', '2', '--act-dim', '2', '--out', str(tmp_path)])
        with pytest.raises(ValueError, match="unknown OGBench agent 'qrl'; its impls have hiql"):
            ogbench_reference.load_impls(str(impls), 'qrl')
    finally:
        for m in [m for m in sys.modules if m.split('.')[0] in ('agents', 'utils')]:
            sys.modules.pop(m)
    (path,) = tmp_path.glob('ogbench_reference_hiql_*.json')
    rows = json.loads(path.read_text())['rows']
    assert [r['loop'] for r in rows] == ['loop', 'update_only'] and all(r['seed_steps_per_s'] > 0 for r in rows)
    assert rows[0]['batch'] == 16
    with pytest.raises(FileNotFoundError, match='not an OGBench impls folder'):
        ogbench_reference.load_impls(str(tmp_path), 'hiql')

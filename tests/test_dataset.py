"""OGBench `.npz` format: round trips through both loaders, compact semantics, bad files."""

from __future__ import annotations

import os

import numpy as np
import ogbench
import pytest

from hgr_mjx.data import dataset as ds
from hgr_mjx.data import store


def _ogbench_layout(num_episodes=3, length=5, obs_dim=2, seed=0):
    """A file laid out exactly as OGBench's generators write it."""
    rng = np.random.default_rng(seed)
    n = num_episodes * length
    terminals = np.zeros(n, bool)
    terminals[length - 1::length] = True
    return dict(observations=rng.normal(size=(n, obs_dim)).astype(np.float32),
                actions=rng.uniform(-1, 1, (n, 2)).astype(np.float32), terminals=terminals,
                qpos=rng.normal(size=(n, 2)).astype(np.float32), qvel=rng.normal(size=(n, 2)).astype(np.float32))


def test_real_ogbench_layout_loads(tmp_path):
    path = str(tmp_path / 'x.npz')
    np.savez_compressed(path, **_ogbench_layout())
    d = ds.from_npz(path, obs_dim=2, action_dim=2)
    np.testing.assert_array_equal(d.valids, np.tile([1, 1, 1, 1, 0], 3))
    np.testing.assert_array_equal(d.terminals, np.tile([0, 0, 0, 1, 1], 3))
    np.testing.assert_array_equal(d.final_idx, np.repeat([3, 8, 13], 5))
    np.testing.assert_array_equal(d.start_idx, np.repeat([0, 5, 10], 5))
    np.testing.assert_array_equal(d.valid_idx, [i for i in range(15) if i % 5 != 4])
    ref = ogbench.load_dataset(path, compact_dataset=True)
    np.testing.assert_array_equal(d.valids, ref['valids'])
    np.testing.assert_array_equal(d.terminals, ref['terminals'])


def test_written_file_loads_in_ogbench_and_back(tmp_path):
    src = str(tmp_path / 'src.npz')
    np.savez_compressed(src, **_ogbench_layout(seed=1))
    d = ds.from_npz(src)
    out = str(tmp_path / 'out.npz')
    ds.to_npz(out, d)
    with np.load(out) as f:
        assert f['terminals'].dtype == bool and f['observations'].dtype == np.float32
    for compact in (True, False):
        a, b = ogbench.load_dataset(src, compact_dataset=compact), ogbench.load_dataset(out, compact_dataset=compact)
        for k in a:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    again = ds.from_npz(out)
    for k in ('observations', 'actions', 'valids', 'terminals', 'final_idx'):
        np.testing.assert_array_equal(getattr(d, k), getattr(again, k), err_msg=k)


def test_generated_file_loads_in_ogbench(generated):
    path, info = generated('stitch')
    for p in (path, store.val_path(path)):
        ref = ogbench.load_dataset(p, compact_dataset=True, add_info=True)
        ours = ds.from_npz(p, obs_dim=2, action_dim=2)
        np.testing.assert_array_equal(ours.observations, ref['observations'])
        np.testing.assert_array_equal(ours.actions, ref['actions'])
        np.testing.assert_array_equal(ours.valids, ref['valids'])
        np.testing.assert_array_equal(ours.terminals, ref['terminals'])
        assert ref['qpos'].shape == ref['observations'].shape
        plain = ogbench.load_dataset(p)  # non-compact: N (L - 1) transitions
        assert plain['observations'].shape[0] == ours.valid_idx.shape[0]


def test_missing_file(tmp_path):
    with pytest.raises(ds.DatasetError, match='no such dataset file'):
        ds.from_npz(str(tmp_path / 'nope.npz'))


def test_truncated_file(tmp_path):
    path = str(tmp_path / 'x.npz')
    np.savez_compressed(path, **_ogbench_layout(num_episodes=50))
    raw = open(path, 'rb').read()
    with open(path, 'wb') as f:
        f.write(raw[: len(raw) // 2])
    with pytest.raises(ds.DatasetError, match=r'x\.npz.*(truncated|corrupt)'):
        ds.from_npz(path)


def test_wrong_keys(tmp_path):
    path = str(tmp_path / 'x.npz')
    arrays = _ogbench_layout()
    arrays.pop('terminals')
    np.savez_compressed(path, **arrays)
    with pytest.raises(ds.DatasetError, match="missing keys \\['terminals'\\]"):
        ds.from_npz(path)


def test_wrong_dimensions_for_env(tmp_path):
    path = str(tmp_path / 'x.npz')
    np.savez_compressed(path, **_ogbench_layout(obs_dim=29))
    with pytest.raises(ds.DatasetError, match='dimension 29, the env expects 2'):
        ds.from_npz(path, obs_dim=2)


@pytest.mark.parametrize('edit, message', [
    (lambda t: t.__setitem__(-1, False), 'last row is not terminal'),
    (lambda t: t.__setitem__(5, True), 'single row'),
])
def test_terminals_pattern_that_does_not_fit(tmp_path, edit, message):
    arrays = _ogbench_layout()
    edit(arrays['terminals'])
    path = str(tmp_path / 'x.npz')
    np.savez_compressed(path, **arrays)
    with pytest.raises(ds.DatasetError, match=message):
        ds.from_npz(path)


def test_nan_rows_are_refused(tmp_path):
    arrays = _ogbench_layout()
    arrays['observations'][3, 0] = np.nan
    path = str(tmp_path / 'x.npz')
    np.savez_compressed(path, **arrays)
    with pytest.raises(ds.DatasetError, match='observations contain NaN'):
        ds.from_npz(path)


def test_save_is_atomic(tmp_path, monkeypatch):
    path = str(tmp_path / 'x.npz')

    def broken(*args, **kwargs):
        raise OSError('disk full')

    monkeypatch.setattr(np, 'savez_compressed', broken)
    with pytest.raises(OSError):
        ds.save_stored(path, _ogbench_layout())
    assert os.listdir(tmp_path) == []


def test_plain_and_compressed_files_load_the_same(tmp_path):
    """compress=False (the device's GB-sized ant sets) stores the same arrays, uncompressed."""
    arrays = _ogbench_layout()
    for compress in (True, False):
        path = str(tmp_path / f'{compress}.npz')
        ds.save_stored(path, arrays, compress=compress)
        with np.load(path) as f:
            assert {k: f[k].dtype for k in f} == {k: (bool if k == 'terminals' else np.float32) for k in arrays}
            for k, v in arrays.items():
                np.testing.assert_array_equal(f[k], np.asarray(v, f[k].dtype))
    assert os.path.getsize(tmp_path / 'False.npz') > os.path.getsize(tmp_path / 'True.npz')


def test_store_order(tmp_path, monkeypatch):
    name = 'pointmaze-medium-navigate-v0'
    og, cache, user = tmp_path / 'og', tmp_path / 'cache', tmp_path / 'user'
    for d in (og, cache, user):
        d.mkdir()
    monkeypatch.setenv('OGBENCH_DATA_DIR', str(og))
    monkeypatch.setenv('HGR_MJX_CACHE', str(cache))
    assert store.find(name) == (None, 'cache')
    (cache / f'{name}.npz').write_bytes(b'')
    assert store.find(name) == (str(cache / f'{name}.npz'), 'cache')
    (og / f'{name}.npz').write_bytes(b'')
    assert store.find(name) == (str(og / f'{name}.npz'), 'ogbench')
    (user / f'{name}.npz').write_bytes(b'')
    assert store.find(name, str(user)) == (str(user / f'{name}.npz'), 'user')
    with pytest.raises(FileNotFoundError, match='missing.npz'):
        store.find(name, str(tmp_path / 'missing.npz'))

"""Sharded runs equal unsharded ones: 4 forced CPU devices in a subprocess; mesh rules in-process."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import pytest

from hgr_mjx import sharding

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_sharded_run_and_episodes_equal_unsharded(generated):
    env = dict(os.environ, XLA_FLAGS='--xla_force_host_platform_device_count=4', JAX_PLATFORMS='cpu')
    proc = subprocess.run([sys.executable, '-m', 'tests.sharding_check', generated('stitch')[0]], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report['devices'] == 4
    run = report['run']
    assert run['mesh'] == {'seed': 2, 'episode': 2} and run['spread'] == 4
    assert run['params'] < 1e-5  # per-seed programs differ only in XLA's partitioned fusion order
    assert run['success'] == 0 and run['length'] == 0
    ep = report['episodes']
    assert ep['mesh'] == {'seed': 1, 'episode': 4} and ep['spread'] == 4
    assert 0.2 < ep['success_rate'] < 1.0  # successes and lengths vary, so equality means something
    assert ep['success'] == 0 and ep['length'] == 0


def test_mesh_shape_follows_lanes_and_devices():
    mesh = sharding.make_mesh(lanes=3)
    assert mesh.axis_names == (sharding.SEED_AXIS, sharding.EPISODE_AXIS)
    assert mesh.devices.size == jax.device_count()
    with pytest.raises(ValueError, match='--devices 99: this run sees'):
        sharding.make_mesh(4, 99)
    with pytest.raises(ValueError, match='at least one lane'):
        sharding.make_mesh(0)


def test_episode_constraint_is_a_no_op_without_a_mesh():
    x = jnp.arange(12.0).reshape(6, 2)
    assert sharding.episode_devices() == 1
    assert sharding.constrain_episodes(x) is x
    assert jax.jit(lambda y: sharding.constrain_episodes(y) * 2)(x).shape == (6, 2)

"""Sharded against unsharded runs, in a process of its own with N forced CPU devices.

  XLA_FLAGS=--xla_force_host_platform_device_count=4 python -m tests.sharding_check DATASET.npz

Prints one JSON line: the mesh shapes used and the largest differences found. tests/test_sharding.py
runs it (the device count must be set before JAX starts, so it cannot run inside pytest's process).
"""

from __future__ import annotations

import json
import sys

import jax
import jax.numpy as jnp
import numpy as np

from hgr_mjx import pipeline, sharding
from hgr_mjx.agents import registry
from hgr_mjx.data.dataset import from_npz
from hgr_mjx.evaluation import evaluate
from hgr_mjx.envs.registry import make_env
from tests.policies import oracle_policy

# GCBC, the agent of the smallest program: the lanes and the episode axis are placed by pipeline.run whatever
# the agent (hiql-contrastive's program took twice as long to trace and compile, 75 s a run on 2 cores)
TINY = dict(actor_hidden_dims=(16, 16), batch_size=32)


def runs(ds, seeds: int, mesh=None):
    """pipeline.run over `seeds` lanes, placed on `mesh` (None: one device, no mesh)."""
    spec = registry.make_agent('gcbc', TINY)
    env = make_env('pointmaze-medium-v0', max_episode_steps=30)
    rc = pipeline.RunConfig(steps=40, eval_interval=20, eval_episodes=3, chunk_steps=10, report_steps=(40,))
    keys = pipeline.seed_keys(7, seeds)
    fn = jax.jit(sharding.vmap_lanes(lambda k, d: pipeline.run(k, spec, env, d, rc), in_axes=(0, None)))
    if mesh is None:
        return fn(keys, ds), 1
    with jax.set_mesh(mesh):
        out = fn(sharding.shard_lanes(keys, mesh), sharding.replicate(ds, mesh))
    return out, len(out.state.step.sharding.device_set)


def episodes(mesh=None):
    """5 tasks x 8 oracle episodes of 250 steps, the episode axis split over the mesh."""
    env = make_env('pointmaze-medium-v0', max_episode_steps=250)
    fn = jax.jit(lambda p, k: evaluate(env, oracle_policy, p, k, 8))
    params = {'p_random': jnp.float32(0.3)}  # random actions: successes and lengths vary
    if mesh is None:
        return fn(params, jax.random.PRNGKey(3)), 1
    with jax.set_mesh(mesh):
        res = fn(params, jax.random.PRNGKey(3))
    return res, len(res.success.sharding.device_set)


def max_diff(a, b) -> float:
    return max(float(np.max(np.abs(np.asarray(x, np.float64) - np.asarray(y, np.float64))))
               for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)))


def main(path: str) -> None:
    ds = from_npz(path)
    n = jax.device_count()
    report = dict(devices=n)
    seeds = max(n // 2, 1)  # N/2 seeds on N devices: seeds split in N/2 and each seed's episodes in 2
    mesh = sharding.make_mesh(seeds, n)
    got, spread = runs(ds, seeds, mesh)
    ref, _ = runs(ds, seeds)
    report['run'] = dict(seeds=seeds, mesh=dict(mesh.shape), spread=spread,
                         params=max_diff(got.state.params, ref.state.params),
                         success=max_diff(got.eval_success, ref.eval_success),
                         length=max_diff(got.eval_length, ref.eval_length))
    ref, _ = episodes()
    mesh = sharding.make_mesh(1, n)
    got, spread = episodes(mesh)
    report['episodes'] = dict(mesh=dict(mesh.shape), spread=spread, success_rate=float(ref.success.mean()),
                              success=max_diff(got.success, ref.success), length=max_diff(got.length, ref.length))
    print(json.dumps(report))


if __name__ == '__main__':
    main(sys.argv[1])

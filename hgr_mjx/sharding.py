"""Spreading runs over devices with JAX's own machinery: one ('seed', 'episode') mesh.

Lanes (seeds, or seeds x variants of a sweep) are split over the mesh's 'seed' axis and the
evaluation episodes of each lane over its 'episode' axis. With L lanes on N devices the mesh is
gcd(L, N) x N / gcd(L, N): 8 seeds on 4 GPUs train one seed pair per GPU; 1 seed on 4 GPUs keeps
the (replicated) training and splits its evaluation episodes four ways.

Nothing here changes a computation: `run` and friends stay the same pure functions. The callers
place their inputs with `shard_lanes` / `replicate`, vmap over lanes with `vmap_lanes`, and trace
inside `with jax.set_mesh(mesh)`; `evaluate` calls `constrain_episodes`, a no-op without a mesh.
On the CPU, XLA_FLAGS=--xla_force_host_platform_device_count=N gives N devices to test with.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import jax
from jax.sharding import AxisType, Mesh, NamedSharding, PartitionSpec

SEED_AXIS = 'seed'
EPISODE_AXIS = 'episode'


def initialize_distributed(enabled: bool) -> None:
    """`jax.distributed.initialize()` for multi-host runs (coordinator, process count and id come
    from the cluster environment or JAX's JAX_COORDINATOR_ADDRESS / JAX_NUM_PROCESSES /
    JAX_PROCESS_ID variables); call before anything touches a device."""
    if enabled:
        jax.distributed.initialize()


def make_mesh(lanes: int, devices: int | None = None) -> Mesh:
    """The (seed, episode) mesh over the first `devices` devices (default: all of them)."""
    available = jax.devices()
    n = len(available) if devices is None else devices
    if not 1 <= n <= len(available):
        raise ValueError(f'--devices {n}: this run sees {len(available)} device(s) '
                         f'({available[0].platform}); pass a number from 1 to {len(available)}')
    if lanes < 1:
        raise ValueError(f'need at least one lane (seed), got {lanes}')
    s = math.gcd(lanes, n)
    return jax.make_mesh((s, n // s), (SEED_AXIS, EPISODE_AXIS), axis_types=(AxisType.Auto, AxisType.Auto),
                         devices=available[:n])


def shard_lanes(tree: Any, mesh: Mesh) -> Any:
    """Place every leaf with its leading (lane) axis split over the mesh's seed axis."""
    return jax.device_put(tree, NamedSharding(mesh, PartitionSpec(SEED_AXIS)))


def replicate(tree: Any, mesh: Mesh) -> Any:
    """Place a full copy of every leaf (the dataset, shared inputs) on each device of the mesh."""
    return jax.device_put(tree, NamedSharding(mesh, PartitionSpec()))


def vmap_lanes(fn: Callable, in_axes: Any = 0) -> Callable:
    """`jax.vmap` over lanes whose mapped axis is the mesh's seed axis in any sharding constraint
    inside `fn` (the episode constraints of `evaluate`)."""
    return jax.vmap(fn, in_axes=in_axes, spmd_axis_name=SEED_AXIS)


def episode_devices() -> int:
    """How many ways the context mesh splits episodes (1 without a mesh)."""
    mesh = jax.sharding.get_abstract_mesh()
    if mesh.empty or EPISODE_AXIS not in mesh.axis_names:
        return 1
    return mesh.shape[EPISODE_AXIS]


def constrain_episodes(tree: Any) -> Any:
    """Inside a traced function: split the leading (episode) axis of every array leaf over the
    context mesh's episode axis. A no-op without a mesh or when that axis has size 1."""
    if episode_devices() == 1:
        return tree
    spec = PartitionSpec(EPISODE_AXIS)
    return jax.tree_util.tree_map(lambda x: jax.lax.with_sharding_constraint(x, spec) if x.ndim else x, tree)

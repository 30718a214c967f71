"""Running observation normalisation, shared by the experts' learners (`ppo`, and `sac` where enabled)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class ObsNorm:
    """The count, mean and summed squared deviations (m2) of every observation seen; calling it maps x to
    (x - mean) / std, clipped to [-10, 10]."""
    count: jax.Array
    mean: jax.Array
    m2: jax.Array

    @staticmethod
    def init(size: int) -> 'ObsNorm':
        return ObsNorm(jnp.zeros(()), jnp.zeros(size), jnp.zeros(size))

    def update(self, x: jax.Array) -> 'ObsNorm':
        """Chan et al.'s parallel update with a batch x (N, d)."""
        n = x.shape[0]
        mean_b, var_b = x.mean(0), x.var(0)
        total = self.count + n
        delta = mean_b - self.mean
        mean = self.mean + delta * n / total
        m2 = self.m2 + var_b * n + delta**2 * self.count * n / total
        return ObsNorm(total, mean, m2)

    def __call__(self, x: jax.Array) -> jax.Array:
        std = jnp.sqrt(self.m2 / jnp.maximum(self.count, 1.0)) + 1e-6
        return jnp.clip((x - self.mean) / std, -10.0, 10.0)

"""Networks shared by the agents, written after OGBench's `impls/utils/networks.py` definitions.

  * MLP: Dense -> GELU (tanh approximation, `jax.nn.gelu`'s default) -> optional LayerNorm
    (eps 1e-6, after the activation) per hidden layer; last layer linear unless `activate_final`.
    Kernels Xavier-uniform (variance_scaling(1, fan_avg, uniform)), biases 0.
  * ValueEnsemble: `num_heads` independent MLPs with LayerNorm, scalar output each.
  * MLPEnsemble: `num_heads` independent MLPs with LayerNorm and a vector output each (CRL's phi, psi).
  * GaussianActor: MLP with `activate_final`, no LayerNorm, mean head with init scale 0.01,
    constant std 1 (times the temperature), no tanh.
  * length_normalize: x -> sqrt(d) x / ||x||.
Every module is used as a plain function of (params, inputs) through `.apply`.

`dtype` (the agents' `compute_dtype`) sets the activations' and matmuls' dtype: 'float32' is
OGBench's; 'bfloat16' keeps float32 parameters and outputs (an opt-in deviation, docs/deviations.md).
"""

from __future__ import annotations

from typing import Any, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp


COMPUTE_DTYPES = {'float32': jnp.float32, 'bfloat16': jnp.bfloat16}


def compute_dtype(name: str) -> Any:
    """The jnp dtype for a config's `compute_dtype` name; unknown names raise ValueError."""
    if name not in COMPUTE_DTYPES:
        raise ValueError(f'compute_dtype must be one of {tuple(COMPUTE_DTYPES)}, got {name!r}')
    return COMPUTE_DTYPES[name]


def default_init(scale: float = 1.0):
    return nn.initializers.variance_scaling(scale, 'fan_avg', 'uniform')


def length_normalize(x: jax.Array) -> jax.Array:
    """sqrt(d) * x / ||x|| over the last axis (HIQL's goal representation normalisation)."""
    return x / jnp.linalg.norm(x, axis=-1, keepdims=True) * jnp.sqrt(x.shape[-1])


class MLP(nn.Module):
    hidden_dims: Sequence[int]
    activate_final: bool = False
    layer_norm: bool = False
    dtype: Any = jnp.float32

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for i, size in enumerate(self.hidden_dims):
            x = nn.Dense(size, kernel_init=default_init(), dtype=self.dtype)(x)
            if i + 1 < len(self.hidden_dims) or self.activate_final:
                x = nn.gelu(x)
                if self.layer_norm:
                    x = nn.LayerNorm(epsilon=1e-6, dtype=self.dtype)(x)
        return x


class Encoder(nn.Module):
    """MLP(hidden..., out_dim) with LayerNorm, optionally length-normalised (phi, psi, HIQL's goal rep)."""

    hidden_dims: Sequence[int]
    out_dim: int
    normalize: bool = True
    dtype: Any = jnp.float32

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        z = MLP((*self.hidden_dims, self.out_dim), activate_final=False, layer_norm=True, dtype=self.dtype)(x)
        z = z.astype(jnp.float32)
        return length_normalize(z) if self.normalize else z


def _heads(num_heads: int):
    """MLP vmapped over `num_heads` independent parameter sets, all applied to the same input (axis 0 out)."""
    return nn.vmap(MLP, variable_axes={'params': 0}, split_rngs={'params': True}, in_axes=None, out_axes=0,
                   axis_size=num_heads)


class ValueEnsemble(nn.Module):
    """`num_heads` independent value MLPs on the same input; output (num_heads, ...batch)."""

    hidden_dims: Sequence[int]
    num_heads: int = 2
    layer_norm: bool = True
    dtype: Any = jnp.float32

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        heads = _heads(self.num_heads)((*self.hidden_dims, 1), layer_norm=self.layer_norm, dtype=self.dtype)
        return heads(x)[..., 0].astype(jnp.float32)


class MLPEnsemble(nn.Module):
    """`num_heads` independent MLP(hidden..., out_dim) on the same input; output (num_heads, ...batch, out_dim)."""

    hidden_dims: Sequence[int]
    out_dim: int
    num_heads: int = 2
    layer_norm: bool = True
    dtype: Any = jnp.float32

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        heads = _heads(self.num_heads)((*self.hidden_dims, self.out_dim), layer_norm=self.layer_norm, dtype=self.dtype)
        return heads(x).astype(jnp.float32)


class GaussianActor(nn.Module):
    """Mean of a constant-std Gaussian policy (OGBench's GCActor with const_std, no tanh). Its output
    layer is named 'mean', so `output_dim` reads the action size from the parameters."""

    hidden_dims: Sequence[int]
    action_dim: int
    layer_norm: bool = False
    final_init_scale: float = 1e-2
    dtype: Any = jnp.float32

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        h = MLP(self.hidden_dims, activate_final=True, layer_norm=self.layer_norm, dtype=self.dtype)(x)
        mean = nn.Dense(self.action_dim, kernel_init=default_init(self.final_init_scale), dtype=self.dtype,
                        name='mean')(h)
        return mean.astype(jnp.float32)

    @staticmethod
    def output_dim(params: dict) -> int:
        """The output size of a GaussianActor's parameters (its 'mean' layer's width)."""
        return int(params['params']['mean']['kernel'].shape[-1])


def gaussian_log_prob(mean: jax.Array, x: jax.Array, std: float | jax.Array = 1.0) -> jax.Array:
    """log N(x; mean, std^2 I), summed over the last axis."""
    d = mean.shape[-1]
    z = (x - mean) / std
    return -0.5 * jnp.sum(z**2, axis=-1) - d * jnp.log(std) - 0.5 * d * jnp.log(2 * jnp.pi)


def gaussian_sample(key: jax.Array, mean: jax.Array, temperature: float | jax.Array) -> jax.Array:
    """mean + temperature * N(0, I): std 1 scaled by the temperature; exactly the mean at 0."""
    return mean + temperature * jax.random.normal(key, mean.shape)

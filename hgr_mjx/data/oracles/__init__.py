"""Scripted data-collection oracles (OGBench's manipspace oracles), as pure JAX functions."""

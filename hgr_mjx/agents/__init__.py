"""Agents as pure functions: each module has Config, init, sample_batch, update and act."""

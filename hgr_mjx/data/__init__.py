"""Datasets: the OGBench format, recipes, where files live, samplers, collectors."""

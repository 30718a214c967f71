"""hgr_mjx: OGBench tasks in MuJoCo-MJX and HIQL with contrastive goal representations in JAX."""

__version__ = '0.1.0'

"""Direction-conditioned locomotion experts trained in MJX, which record the datasets."""

import hgr_mjx.envs  # noqa: F401  (MJX's first import, made quiet there, before brax imports it)

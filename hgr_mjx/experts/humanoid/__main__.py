"""`python -m hgr_mjx.experts.humanoid`: the expert's trainer CLI (`main` in this package)."""

import sys

from hgr_mjx.experts.humanoid import main

sys.exit(main())

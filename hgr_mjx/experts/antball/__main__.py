"""`python -m hgr_mjx.experts.antball`: the expert's trainer CLI (`main` in this package)."""

import sys

from hgr_mjx.experts.antball import main

sys.exit(main())

"""`python -m hgr_mjx.experts.ant`: the expert's trainer CLI (`main` in this package)."""

import sys

from hgr_mjx.experts.ant import main

sys.exit(main())

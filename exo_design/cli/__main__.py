"""``python -m exo_design.cli``."""

import sys

from . import main

sys.exit(main())

"""``python -m exo_design.report BUILD_DIR OUT.pdf``: see :mod:`exo_design.report.pdf`."""

import sys

from .pdf import main

sys.exit(main())

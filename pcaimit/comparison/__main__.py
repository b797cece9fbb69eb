"""``python -m pcaimit.comparison``: see :mod:`pcaimit.comparison.run`."""

import sys

from pcaimit.comparison.run import main

sys.exit(main())

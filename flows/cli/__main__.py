"""``python -m pcaimit_flows.cli``: the ``pcaimit`` command."""

import sys

from . import main

sys.exit(main())

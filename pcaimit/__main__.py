"""``python -m pcaimit``: the ``pcaimit`` command (``run``, ``generate``, ``compare``).

The command lives in :mod:`pcaimit_flows.cli` (installed with pcaimit); it is imported
here only when called, so importing :mod:`pcaimit` never loads the pipeline's tools, and
the command itself says in one line which extra to install when one is missing.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``pcaimit`` command; returns its exit status."""
    try:
        from pcaimit_flows.cli import main as cli_main
    except ImportError as exc:
        print(
            f"pcaimit: error: the command is not available ({exc}); "
            "install it with pip install 'pcaimit[pipeline]'",
            file=sys.stderr,
        )
        return 2
    return cli_main(argv)


if __name__ == "__main__":
    sys.exit(main())

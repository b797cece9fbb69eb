"""``pcaimit compare``: the LASA comparison with the peer libraries, logged to MLflow."""

from __future__ import annotations

import argparse
import shutil
import textwrap
from typing import Any

__all__ = ["compare_command", "fitted_summary"]


def fitted_summary(summary: Any, width: int | None = None) -> str:
    """The comparison's summary table, wrapped into blocks of columns that fit ``width``
    characters (default the terminal's width), then the legend of the columns, wrapped.

    Args:
        summary: :attr:`pcaimit.comparison.run.ComparisonResult.summary` (a DataFrame
            indexed by shape and method).
        width: characters per line.
    """
    from pcaimit.comparison.run import COLUMNS

    width = width if width is not None else shutil.get_terminal_size((100, 24)).columns
    text = summary.to_string(float_format=lambda v: f"{v:.4g}", line_width=width)
    legend = [
        textwrap.fill(f"{k}: {v}", width=width, initial_indent="  ", subsequent_indent="    ")
        for k, v in COLUMNS.items()
    ]
    return f"{text}\n\ncolumns:\n" + "\n".join(legend)


def compare_command(args: argparse.Namespace) -> int:
    """Run :func:`pcaimit.comparison.run.run_comparison`, print the summary, log it."""
    import scipy.linalg  # noqa: F401  (load scipy's OpenBLAS before limiting it)

    from pcaimit.comparison.run import run_comparison
    from pcaimit.comparison.threads import limit_blas_threads

    limit_blas_threads(1)
    result = run_comparison(args.out, args.shapes, quick=args.quick)
    print(fitted_summary(result.summary))
    print(f"wrote {len(result.files)} files to {args.out} in {result.seconds:.1f} s")
    if not args.no_track:
        from ..tracking import default_tracking_uri, log_comparison
        from .run_command import quiet_mlflow

        quiet_mlflow()
        uri = default_tracking_uri()
        parent, children = log_comparison(result, tracking_uri=uri, quick=args.quick)
        print(
            f"MLflow: run {parent} with {len(children)} method runs in experiment "
            f"pcaimit-lasa-comparison at {uri}  (view: mlflow ui --backend-store-uri {uri})"
        )
    return 0

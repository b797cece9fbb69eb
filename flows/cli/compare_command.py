"""``pcaimit compare``: the LASA comparison with the peer libraries, logged to MLflow."""

from __future__ import annotations

import argparse
import shutil
import textwrap
from typing import Any

__all__ = ["compare_command", "fitted_summary"]


def fitted_summary(means: Any, width: int | None = None) -> str:
    """:func:`pcaimit.comparison.run.format_summary` fitted to ``width`` characters
    (default the terminal's width): the table wrapped into blocks of columns, the
    explanations and the legend below it wrapped line by line.

    Args:
        means: :attr:`pcaimit.comparison.run.ComparisonResult.means` (a DataFrame).
        width: characters per line.
    """
    from pcaimit.comparison.run import format_summary

    width = width if width is not None else shutil.get_terminal_size((100, 24)).columns
    table = means.to_string(float_format=lambda v: f"{v:.4g}", line_width=width)
    # everything after the table (format_summary's table has no blank line inside)
    notes = format_summary(means).split("\n\n", 1)[1]
    lines = []
    for line in notes.splitlines():
        indent = line[: len(line) - len(line.lstrip())]
        lines.append(
            textwrap.fill(
                line, width=width, subsequent_indent=indent + "  ", break_on_hyphens=False
            )
            if line
            else ""
        )
    return table + "\n\n" + "\n".join(lines)


def compare_command(args: argparse.Namespace) -> int:
    """Run :func:`pcaimit.comparison.run.run_comparison`, print the summary, log it."""

    from pcaimit.blas_threads import limit_blas_threads
    from pcaimit.comparison.run import run_comparison

    limit_blas_threads(1)
    result = run_comparison(args.out, args.shapes, protocols=args.protocols, quick=args.quick)
    print(fitted_summary(result.means))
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

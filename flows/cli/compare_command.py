"""``pcaimit compare``: the LASA comparison with the peer libraries, logged to MLflow."""

from __future__ import annotations

import argparse

__all__ = ["compare_command"]


def compare_command(args: argparse.Namespace) -> int:
    """Run :func:`pcaimit.comparison.run.run_comparison`, print the summary, log it."""
    import scipy.linalg  # noqa: F401  (load scipy's OpenBLAS before limiting it)

    from pcaimit.comparison.run import format_summary, run_comparison
    from pcaimit.comparison.threads import limit_blas_threads

    limit_blas_threads(1)
    result = run_comparison(args.out, args.shapes, protocols=args.protocols, quick=args.quick)
    print(format_summary(result.means))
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

"""The comparison's command: ``python -m pcaimit.comparison [--out DIR] [--shapes ...] [--quick]``.

Runs :func:`pcaimit.comparison.experiment.run_shape` for each shape with
:func:`default_methods`, prints the summary table, and writes into ``--out``
(every file atomically: a temporary file in the same folder, then ``os.replace``):

- ``summary.txt``: the printed table, with a legend of the columns;
- ``summary.csv``: the printed table (index shape, method; errors [mm], times [us]/[ms]);
- ``cases.csv``: every (shape, method, held-out demo, target) case, errors in [m];
- ``fig2_3_reconstruction.png``: like the thesis's Fig. 2.3;
- ``fig2_4_<shape>.png``: like the thesis's Fig. 2.4, one per shape.

``--quick`` (for tests and smoke runs) uses 100 time steps, two held-out demonstrations,
two far targets, smaller peer models and 3 timed calls: a few seconds instead of ~1 min.
OpenBLAS runs on one thread unless ``--blas-threads`` says otherwise
(:mod:`pcaimit.comparison.threads`).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
from matplotlib.figure import Figure

from pcaimit.atomic_write import write_atomic
from pcaimit.comparison.experiment import FAR_TARGETS, ShapeRun, run_shape
from pcaimit.comparison.figures import figure_methods, figure_reconstruction
from pcaimit.comparison.lasa import load_lasa
from pcaimit.comparison.methods import MeanLinearMethod, Method, PcaimitMethod
from pcaimit.comparison.peers import DmpGmrMethod, DmpMethod, GmrMethod, PrompMethod
from pcaimit.comparison.table import COLUMNS, cases_frame, summary_frame
from pcaimit.comparison.threads import limit_blas_threads

__all__ = ["ComparisonResult", "default_methods", "main", "run_comparison", "write_atomic"]

#: The corrected and uncorrected pcaimit entries drawn in Fig. 2.3.
PCAIMIT = PcaimitMethod(lam=1e-2, correction="linear")
PCAIMIT_NO_CF = PcaimitMethod(lam=1e-2, correction="none")
PCAIMIT_AUTO = PcaimitMethod(lam="auto", correction="linear")


def default_methods(*, quick: bool = False) -> list[Method]:
    """The methods of the comparison and their settings.

    pcaimit: 3 components; ``lam`` 1e-2 (the default), 1, ``"auto"`` and 0 (the exact
    solve, Eq. 2.6); corrections linear (Eq. 2.12), hermite and none (Eq. 2.11). Peers: DMP with 50
    weights per dimension (library gains ``alpha_y=25, beta_y=6.25``), with and without
    smooth scaling; ProMP with 20 weights per dimension; GMR with 10 Gaussians
    (k-means++ initialisation, seed 0); DMP+GMR with the same two. ``quick`` halves the
    peers' sizes for speed.
    """
    gmr = GmrMethod(n_components=5 if quick else 10)
    dmp = DmpMethod(n_weights_per_dim=25 if quick else 50)
    return [
        PCAIMIT,
        PcaimitMethod(lam=1.0, correction="linear"),
        PCAIMIT_AUTO,
        PcaimitMethod(lam=0.0, correction="linear", name="pcaimit lam=0 (exact) linear"),
        PcaimitMethod(lam=1e-2, correction="hermite"),
        PCAIMIT_NO_CF,
        MeanLinearMethod(),
        dmp,
        DmpMethod(n_weights_per_dim=dmp.n_weights_per_dim, smooth_scaling=True, name="DMP smooth"),
        DmpGmrMethod(gmr=gmr, dmp=dmp),
        PrompMethod(n_weights_per_dim=10 if quick else 20),
        gmr,
    ]


@dataclass(frozen=True)
class ComparisonResult:
    """What :func:`run_comparison` measured and wrote.

    Attributes:
        runs: one :class:`~pcaimit.comparison.experiment.ShapeRun` per shape.
        summary: the summary table (see :data:`pcaimit.comparison.table.COLUMNS`).
        files: the files written, by name.
        seconds: wall time of the whole run in [s].
    """

    runs: tuple[ShapeRun, ...]
    summary: pd.DataFrame
    files: dict[str, Path]
    seconds: float


def _save_figure(fig: Figure, path: Path) -> Path:
    return write_atomic(path, lambda fh: fig.savefig(fh, format="png", dpi=110))


def _save_csv(frame: pd.DataFrame, path: Path, *, index: bool) -> Path:
    return write_atomic(path, lambda fh: fh.write(frame.to_csv(index=index).encode()))


def run_comparison(
    out: Path, shapes: Sequence[str] = ("Sshape", "WShape"), *, quick: bool = False
) -> ComparisonResult:
    """Run the experiment on ``shapes``, write the table and figures into ``out``.

    Args:
        out: output folder (created if needed).
        shapes: LASA shape names.
        quick: the small configuration described in the module docstring.

    Returns:
        :class:`ComparisonResult`.
    """
    t0 = time.perf_counter()
    methods = default_methods(quick=quick)
    runs = []
    for name in shapes:
        shape = load_lasa(name, n_steps=100 if quick else 200)
        runs.append(
            run_shape(
                shape,
                methods,
                folds=(0, 1) if quick else None,
                far_targets=FAR_TARGETS[:2] if quick else FAR_TARGETS,
                n_repeat=3 if quick else 20,
            )
        )
    summary = summary_frame(runs)
    text = format_summary(summary)
    files = {
        "summary.txt": write_atomic(out / "summary.txt", lambda fh: fh.write(text.encode())),
        "summary.csv": _save_csv(summary.round(6), out / "summary.csv", index=True),
        "cases.csv": _save_csv(cases_frame(runs), out / "cases.csv", index=False),
    }
    fig = figure_reconstruction(runs, method=PCAIMIT.label, uncorrected=PCAIMIT_NO_CF.label)
    files["fig2_3_reconstruction.png"] = _save_figure(fig, out / "fig2_3_reconstruction.png")
    drawn = [
        PCAIMIT.label,
        PCAIMIT_AUTO.label,
        "mean + linear (no PCs)",
        "DMP",
        "DMP+GMR",
        "ProMP",
        "GMR",
    ]
    for run in runs:
        name = f"fig2_4_{run.shape.name}.png"
        files[name] = _save_figure(figure_methods(run, methods=drawn), out / name)
    return ComparisonResult(
        runs=tuple(runs), summary=summary, files=files, seconds=time.perf_counter() - t0
    )


def format_summary(summary: pd.DataFrame) -> str:
    """The summary table as plain text, with a legend of the columns."""
    with pd.option_context("display.width", 250, "display.max_columns", 30):
        text = summary.to_string(float_format=lambda v: f"{v:.4g}")
    legend = "\n".join(f"  {k}: {v}" for k, v in COLUMNS.items())
    return f"{text}\n\ncolumns:\n{legend}"


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m pcaimit.comparison",
        description="pcaimit against DMP, ProMP and GMR on LASA handwriting (Fig. 2.3/2.4).",
    )
    parser.add_argument("--out", type=Path, default=Path("runs/comparison"), help="output folder")
    parser.add_argument("--shapes", nargs="+", default=["Sshape", "WShape"], help="LASA shapes")
    parser.add_argument("--quick", action="store_true", help="small, fast configuration")
    parser.add_argument(
        "--blas-threads",
        type=int,
        default=1,
        help="OpenBLAS threads (default 1: the problems are tiny, threads only slow them)",
    )
    args = parser.parse_args(argv)
    import scipy.linalg  # noqa: F401  (load scipy's OpenBLAS before limiting it)

    limit_blas_threads(args.blas_threads)
    result = run_comparison(args.out, args.shapes, quick=args.quick)
    n_steps = result.runs[0].shape.Y.shape[1]
    print(
        f"LASA {', '.join(args.shapes)}: {n_steps} steps per motion (Eq. 3.1 time "
        "normalisation), zero start/goal velocities, leave-one-out over the demos"
    )
    print(result.files["summary.txt"].read_text())
    print(f"\nwrote {len(result.files)} files to {args.out} in {result.seconds:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The comparison: ``python -m pcaimit.comparison [--out DIR] [--shapes ...] [--quick]``.

:func:`run_comparison` is the one call a command needs. It runs
:func:`pcaimit.comparison.experiment.run_shape` for every shape (default: all 30 LASA
shapes) and protocol (``"positions"``, ``"velocities"``) with :func:`default_methods`,
and writes into ``out`` (every file atomically: a temporary file in the same folder,
then ``os.replace``):

- ``summary.txt``: the means table, the win counts and a legend of the columns;
- ``means.csv``: per (protocol, method) the mean leave-one-out RMSE over shapes [mm],
  the number of shapes won, the largest endpoint error [mm], the 2-sigma coverage, the
  median generation time [us] (:func:`~pcaimit.comparison.table.means_frame`);
- ``summary.csv``: per (protocol, shape, method) every column of
  :data:`~pcaimit.comparison.table.COLUMNS`;
- ``<protocol>_per_shape.csv``: the leave-one-out RMSE [mm], shape x method;
- ``cases.csv``: every (protocol, shape, method, held-out demo, target) case, in [m];
- figures (:mod:`~pcaimit.comparison.figures`, :mod:`~pcaimit.comparison.figures_prior`,
  :mod:`~pcaimit.comparison.figures_thesis`): ``fig2_1_over_response.png``,
  ``fig2_3_reconstruction.png``, ``fig2_4_<shape>.png``, ``fig2_5_infinity_3d.png``,
  ``fig2_6_replanning.png``, ``uncertainty_band.png``, ``via_points.png``.

Far targets (Fig. 2.4) are run on the figure shapes only (``Sshape``, ``WShape``), in the
positions protocol. ``quick`` (for tests and smoke runs) uses 100 time steps, two
held-out demonstrations, two far targets, smaller peer models and 3 timed calls.
OpenBLAS runs on one thread unless ``--blas-threads`` says otherwise
(:mod:`pcaimit.blas_threads`).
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
from pcaimit.blas_threads import limit_blas_threads
from pcaimit.comparison.experiment import FAR_TARGETS, PROTOCOLS, Protocol, ShapeRun, run_shape
from pcaimit.comparison.figures import figure_methods, figure_reconstruction
from pcaimit.comparison.figures_prior import figure_uncertainty, figure_via_points
from pcaimit.comparison.figures_thesis import (
    figure_infinity_3d,
    figure_over_response,
    figure_replanning,
)
from pcaimit.comparison.lasa import LasaShape, lasa_names, load_lasa
from pcaimit.comparison.methods import GaussianMethod, MeanLinearMethod, Method, PcaimitMethod
from pcaimit.comparison.peers import DmpMethod, GmrMethod, PrompMethod
from pcaimit.comparison.table import (
    COLUMNS,
    cases_frame,
    means_frame,
    per_shape_rmse,
    summary_frame,
)
from pcaimit.reconstruction.prior_selection import SelectOn

__all__ = [
    "FIGURE_SHAPES",
    "ComparisonResult",
    "default_methods",
    "main",
    "run_comparison",
    "write_atomic",
]

#: The corrected and uncorrected pcaimit entries drawn in Fig. 2.3.
PCAIMIT = PcaimitMethod(lam=1e-2, correction="linear")
PCAIMIT_NO_CF = PcaimitMethod(lam=1e-2, correction="none")
PCAIMIT_AUTO = PcaimitMethod(lam="auto", correction="linear")
GAUSSIAN = "pcaimit gaussian"
#: Shapes of the figures (and of the far targets).
FIGURE_SHAPES: tuple[str, ...] = ("Sshape", "WShape")


def default_methods(protocol: Protocol = "positions", *, quick: bool = False) -> list[Method]:
    """The methods of the comparison and their settings, for one protocol.

    pcaimit: the gaussian prior (hyperparameters by leave-one-out on the protocol's
    conditions); the thesis's ridge solve with 3 components, ``lam`` 1e-2 (the default)
    and ``"auto"``, curve fitting linear (Eq. 2.12), and 1e-2 with hermite (positions and
    velocities exact) in the velocities protocol; the same without curve fitting
    (Eq. 2.11, for Fig. 2.3) in the positions protocol; the mean + Eq. 2.12 baseline.
    Peers: DMP with 50 weights per dimension (library gains ``alpha_y=25,
    beta_y=6.25``; end velocities passed as ``start_yd``/``goal_yd``); ProMP with 20
    weights per dimension (positions only); GMR with 10 Gaussians (k-means++, seed 0).
    ``quick`` halves the peers' sizes.
    """
    select_on: SelectOn = "positions" if protocol == "positions" else "positions+velocities"
    pcaimit: list[Method] = [GaussianMethod(select_on=select_on, name=GAUSSIAN), PCAIMIT]
    pcaimit.append(PCAIMIT_AUTO)
    if protocol == "velocities":
        pcaimit.append(PcaimitMethod(lam=1e-2, correction="hermite"))
    else:
        pcaimit.append(PCAIMIT_NO_CF)
    return [
        *pcaimit,
        MeanLinearMethod(),
        DmpMethod(n_weights_per_dim=25 if quick else 50),
        PrompMethod(n_weights_per_dim=10 if quick else 20),
        GmrMethod(n_components=5 if quick else 10),
    ]


@dataclass(frozen=True)
class ComparisonResult:
    """What :func:`run_comparison` measured and wrote.

    Attributes:
        runs: one :class:`~pcaimit.comparison.experiment.ShapeRun` per (protocol, shape).
        summary: per (protocol, shape, method) the columns of
            :data:`pcaimit.comparison.table.COLUMNS`; index levels ``protocol``,
            ``shape``, ``method``.
        means: per (protocol, method) the README table
            (:func:`~pcaimit.comparison.table.means_frame`).
        files: the files written, by name.
        seconds: wall time of the whole run in [s].
    """

    runs: tuple[ShapeRun, ...]
    summary: pd.DataFrame
    means: pd.DataFrame
    files: dict[str, Path]
    seconds: float


def _save_figure(fig: Figure, path: Path) -> Path:
    return write_atomic(path, lambda fh: fig.savefig(fh, format="png", dpi=110))


def _save_csv(frame: pd.DataFrame, path: Path, *, index: bool) -> Path:
    return write_atomic(path, lambda fh: fh.write(frame.to_csv(index=index).encode()))


def run_comparison(
    out: Path,
    shapes: Sequence[str] | None = None,
    *,
    protocols: Sequence[Protocol] = PROTOCOLS,
    quick: bool = False,
) -> ComparisonResult:
    """Run the experiment on ``shapes`` x ``protocols``, write the tables and figures.

    Args:
        out: output folder (created if needed).
        shapes: LASA shape names; default all 30 (:func:`~pcaimit.comparison.lasa.lasa_names`).
        protocols: ``"positions"`` and/or ``"velocities"``.
        quick: the small configuration described in the module docstring.

    Returns:
        :class:`ComparisonResult`.
    """
    t0 = time.perf_counter()
    names = list(lasa_names() if shapes is None else shapes)
    n_steps = 100 if quick else 201
    data: dict[str, LasaShape] = {name: load_lasa(name, n_steps=n_steps) for name in names}
    runs = []
    for protocol in protocols:
        methods = default_methods(protocol, quick=quick)
        for name in names:
            far = FAR_TARGETS[:2] if quick else FAR_TARGETS
            with_far = protocol == "positions" and name in FIGURE_SHAPES
            runs.append(
                run_shape(
                    data[name],
                    methods,
                    protocol=protocol,
                    folds=(0, 1) if quick else None,
                    far_targets=far if with_far else (),
                    n_repeat=3 if quick else 20,
                )
            )
    summary = summary_frame(runs)
    means = means_frame(summary)
    text = format_summary(means)
    out.mkdir(parents=True, exist_ok=True)
    files = {
        "summary.txt": write_atomic(out / "summary.txt", lambda fh: fh.write(text.encode())),
        "means.csv": _save_csv(means.round(6), out / "means.csv", index=True),
        "summary.csv": _save_csv(summary.round(6), out / "summary.csv", index=True),
        "cases.csv": _save_csv(cases_frame(runs), out / "cases.csv", index=False),
    }
    for protocol in protocols:
        name = f"{protocol}_per_shape.csv"
        files[name] = _save_csv(per_shape_rmse(summary, protocol).round(6), out / name, index=True)
    files.update(_figures(out, runs, data, quick=quick))
    return ComparisonResult(
        runs=tuple(runs),
        summary=summary,
        means=means,
        files=files,
        seconds=time.perf_counter() - t0,
    )


def _figures(
    out: Path, runs: Sequence[ShapeRun], data: dict[str, LasaShape], *, quick: bool
) -> dict[str, Path]:
    files: dict[str, Path] = {}
    fig_runs = [r for r in runs if r.protocol == "positions" and r.shape.name in FIGURE_SHAPES]
    if fig_runs:
        fig = figure_reconstruction(fig_runs, method=PCAIMIT.label, uncorrected=PCAIMIT_NO_CF.label)
        files["fig2_3_reconstruction.png"] = _save_figure(fig, out / "fig2_3_reconstruction.png")
        drawn = [GAUSSIAN, PCAIMIT.label, PCAIMIT_AUTO.label, "mean + linear (no PCs)"]
        drawn += ["DMP", "ProMP", "GMR"]
        for run in fig_runs:
            name = f"fig2_4_{run.shape.name}.png"
            files[name] = _save_figure(figure_methods(run, methods=drawn), out / name)
    band = [data[n] for n in FIGURE_SHAPES if n in data] or list(data.values())[:2]
    promp = PrompMethod(n_weights_per_dim=10 if quick else 20)
    figures = {
        "uncertainty_band.png": lambda: figure_uncertainty(band, promp=promp),
        "via_points.png": lambda: figure_via_points(band[0], promp=promp),
        "fig2_1_over_response.png": lambda: figure_over_response(band[0]),
        "fig2_5_infinity_3d.png": lambda: figure_infinity_3d(n_steps=100 if quick else 201),
        "fig2_6_replanning.png": lambda: figure_replanning(
            band[0], dmp=DmpMethod(n_weights_per_dim=25 if quick else 50)
        ),
    }
    for name, make in figures.items():
        files[name] = _save_figure(make(), out / name)
    return files


def format_summary(means: pd.DataFrame) -> str:
    """The means table as plain text, with a legend of the per-shape columns."""
    with pd.option_context("display.width", 250, "display.max_columns", 30):
        text = means.to_string(float_format=lambda v: f"{v:.4g}")
    legend = "\n".join(f"  {k}: {v}" for k, v in COLUMNS.items())
    return (
        f"{text}\n\nmean_loo_rmse_mm: mean over shapes of the leave-one-out RMSE; wins: "
        "shapes on which the method has the lowest RMSE of all methods of the protocol; "
        f"coverage_2sigma: held-out samples inside mean +- 2 std\n\nsummary.csv columns:\n{legend}"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m pcaimit.comparison",
        description="pcaimit against DMP, ProMP and GMR on LASA handwriting (Fig. 2.3/2.4).",
    )
    parser.add_argument("--out", type=Path, default=Path("runs/comparison"), help="output folder")
    parser.add_argument("--shapes", nargs="+", default=None, help="LASA shapes (default: all 30)")
    parser.add_argument("--protocols", nargs="+", default=list(PROTOCOLS), choices=list(PROTOCOLS))
    parser.add_argument("--quick", action="store_true", help="small, fast configuration")
    parser.add_argument(
        "--blas-threads",
        type=int,
        default=1,
        help="OpenBLAS threads (default 1: the problems are tiny, threads only slow them)",
    )
    args = parser.parse_args(argv)

    limit_blas_threads(args.blas_threads)
    result = run_comparison(args.out, args.shapes, protocols=args.protocols, quick=args.quick)
    n_steps = result.runs[0].shape.Y.shape[1]
    n_shapes = len({r.shape.name for r in result.runs})
    print(
        f"LASA, {n_shapes} shapes: {n_steps} steps per motion (Eq. 3.1 time "
        f"normalisation), leave-one-out over the demos, protocols {', '.join(args.protocols)}"
    )
    print(result.files["summary.txt"].read_text())
    print(f"\nwrote {len(result.files)} files to {args.out} in {result.seconds:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

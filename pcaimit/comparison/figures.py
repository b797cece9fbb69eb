"""Figures like the thesis's Fig. 2.3 and 2.4 (matplotlib, no display needed).

Functions build and return a :class:`matplotlib.figure.Figure` without touching pyplot's
global state or the file system; :mod:`pcaimit.comparison.run` saves them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from pcaimit.comparison.experiment import LOO_TARGET, ShapeRun
from pcaimit.comparison.metrics import similarity_map

__all__ = ["figure_methods", "figure_reconstruction"]

_MM = 1e3
_STYLES: dict[str, dict[str, object]] = {
    "pcaimit lam=auto": {"color": "tab:brown", "ls": "-", "lw": 1.5},
    "pcaimit": {"color": "k", "ls": "-", "lw": 2.0},
    "DMP": {"color": "tab:blue", "ls": "--", "lw": 1.5},
    "DMP+GMR": {"color": "tab:green", "ls": "-.", "lw": 1.5},
    "GMR": {"color": "tab:purple", "ls": ":", "lw": 2.0},
    "ProMP": {"color": "tab:orange", "ls": "-", "lw": 1.2},
    "mean": {"color": "tab:red", "ls": "-", "lw": 0.8},
}


def _style(label: str) -> dict[str, object]:
    for key in ("DMP+GMR", "DMP", "GMR", "ProMP", "pcaimit lam=auto", "pcaimit", "mean"):
        if label.startswith(key):
            return _STYLES[key]
    return {"color": "tab:gray", "ls": "-", "lw": 1.0}


def _demos(ax: Axes, run: ShapeRun, *, highlight: int | None = None) -> None:
    for i, y in enumerate(run.shape.Y):
        ax.plot(*(_MM * y.T), ":", color="0.3" if i == highlight else "0.65", lw=1.2)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")


def _endpoints(ax: Axes, start: np.ndarray, goal: np.ndarray) -> None:
    ax.plot(*(_MM * start), "o", color="k", mfc="none", ms=7)
    ax.plot(*(_MM * goal), "*", color="k", ms=9)


def figure_reconstruction(
    runs: Sequence[ShapeRun], *, method: str, uncorrected: str, fold: int | None = None
) -> Figure:
    """Fig. 2.3: demonstrations (dotted) and leave-one-out reconstructions (solid).

    One row per shape. Left: every held-out demonstration reconstructed by ``method``
    from its own start and goal. Middle: one held-out demonstration, Eq. 2.11 as is
    (``uncorrected``, dashed) against the same with Eq. 2.12's curve fitting (solid).
    Right: a close-up of the middle panel at the start.

    Args:
        runs: one :class:`ShapeRun` per shape, containing both methods.
        method: label of the corrected pcaimit method.
        uncorrected: label of the same method with ``correction="none"``.
        fold: held-out demonstration of the middle column; default the one where
            Eq. 2.11 misses its start by the most.
    """
    fig = Figure(figsize=(15, 4.6 * len(runs)), layout="constrained")
    axes = fig.subplots(len(runs), 3, squeeze=False)
    for row, run in zip(axes, runs, strict=True):
        folds = sorted({k[1] for k in run.motions if k[0] == method})
        ax = row[0]
        _demos(ax, run)
        for i in folds:
            ax.plot(*(_MM * run.motions[(method, i, LOO_TARGET)].T), "-", lw=1.5)
        ax.set_title(f"{run.shape.name}: demos (dotted), {method} leave-one-out (solid)")

        def start_miss(i: int, run: ShapeRun = run) -> float:
            raw = run.motions[(uncorrected, i, LOO_TARGET)]
            return float(np.linalg.norm(raw[0] - run.targets[(i, LOO_TARGET)][0]))

        fold_i = fold if fold in folds else max(folds, key=start_miss)
        raw = run.motions[(uncorrected, fold_i, LOO_TARGET)]
        fitted = run.motions[(method, fold_i, LOO_TARGET)]
        start, goal = run.targets[(fold_i, LOO_TARGET)]
        for ax in row[1:]:
            ax.plot(*(_MM * run.shape.Y[fold_i].T), ":", color="0.4", lw=1.5, label="held-out demo")
            ax.plot(*(_MM * raw.T), "--", color="tab:blue", lw=1.5, label="Eq. 2.11 (no CF)")
            ax.plot(*(_MM * fitted.T), "-", color="k", lw=1.2, label="Eq. 2.12 (with CF)")
            _endpoints(ax, start, goal)
            ax.set_xlabel("x [mm]")
        row[1].set_aspect("equal", adjustable="datalim")
        row[1].set_title(f"{run.shape.name}, demo {fold_i}: without vs with curve fitting")
        row[1].legend(loc="best", fontsize=8)
        half = max(4.0 * _MM * start_miss(fold_i), 0.5)
        row[2].set_xlim(_MM * start[0] - half, _MM * start[0] + half)
        row[2].set_ylim(_MM * start[1] - half, _MM * start[1] + half)
        row[2].set_aspect("equal")
        row[2].set_title(
            f"close-up at the start: Eq. 2.11 misses it by {_MM * start_miss(fold_i):.2f} mm"
        )
    return fig


def figure_methods(run: ShapeRun, *, methods: Sequence[str], fold: int = 0) -> Figure:
    """Fig. 2.4: the methods side by side on one held-out demonstration and far targets.

    Panels: the held-out demonstration ``fold`` and every method's motion from its
    boundary conditions; a close-up at the goal; one panel per far target with the
    demonstration carried onto the target by the similarity map (grey, the "ideal").

    Args:
        run: the shape's results.
        methods: labels to draw, in legend order.
        fold: the held-out demonstration.
    """
    folds = sorted({k[1] for k in run.motions})
    fold = fold if fold in folds else folds[0]
    names = [k[1] for k in run.targets if k[0] == fold and k[1] != LOO_TARGET]
    n_panels = 2 + len(names)
    n_cols = 4
    n_rows = -(-n_panels // n_cols)
    fig = Figure(figsize=(4.2 * n_cols, 4.0 * n_rows), layout="constrained")
    axes = fig.subplots(n_rows, n_cols, squeeze=False).ravel()
    ref = run.shape.Y[fold]
    start, goal = run.targets[(fold, LOO_TARGET)]

    def draw(ax: Axes, target: str) -> None:
        for label in methods:
            y = run.motions[(label, fold, target)]
            ax.plot(*(_MM * y.T), label=label, **_style(label))  # type: ignore[arg-type]
        _endpoints(ax, *run.targets[(fold, target)])

    ax = axes[0]
    _demos(ax, run, highlight=fold)
    draw(ax, LOO_TARGET)
    ax.set_title(f"{run.shape.name}: held-out demo {fold}")
    ax = axes[1]
    ax.plot(*(_MM * ref.T), ":", color="0.3", lw=1.5)
    draw(ax, LOO_TARGET)
    size = float(np.linalg.norm(start - goal))
    half = _MM * 0.06 * size
    ax.set_xlim(_MM * goal[0] - half, _MM * goal[0] + half)
    ax.set_ylim(_MM * goal[1] - half, _MM * goal[1] + half)
    ax.set_aspect("equal")
    ax.set_title("close-up at the goal")
    for ax, name in zip(axes[2:], names, strict=False):
        s, g = run.targets[(fold, name)]
        ideal, _ = similarity_map(ref, s, g)
        ax.plot(*(_MM * ideal.T), "-", color="0.8", lw=5, label="demo mapped onto targets")
        ax.plot(*(_MM * ref.T), ":", color="0.5", lw=1.2)
        draw(ax, name)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"far target: {name}")
    for ax in axes[n_panels:]:
        ax.axis("off")
    handles, labels = axes[2 if n_panels > 2 else 0].get_legend_handles_labels()
    if n_panels < len(axes):
        axes[-1].legend(handles, labels, loc="center", fontsize=9)
    else:
        fig.legend(handles, labels, loc="outside lower center", ncols=4, fontsize=9)
    for ax in axes[:n_panels]:
        ax.set_xlabel("x [mm]")
    return fig

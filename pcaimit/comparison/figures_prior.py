"""Figures of the gaussian prior: its uncertainty band and via points, ProMP beside it.

Functions build and return a :class:`matplotlib.figure.Figure` (no pyplot state, no
files); :mod:`pcaimit.comparison.run` saves them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from pcaimit.comparison.lasa import LasaShape
from pcaimit.comparison.peers import PrompMethod
from pcaimit.reconstruction import MotionBasis

__all__ = ["figure_uncertainty", "figure_via_points"]

_MM = 1e3


def figure_uncertainty(
    shapes: Sequence[LasaShape], *, promp: PrompMethod, fold: int = 0, seed: int = 0
) -> Figure:
    """Posterior mean, 2-sigma band and samples of the gaussian prior, ProMP's band beside.

    One row per shape, one column per coordinate against time. Both are fitted on every
    demonstration but ``fold`` and conditioned on its start and goal positions; the
    held-out demonstration is drawn dotted.

    Args:
        shapes: the shapes (two in the comparison).
        promp: the ProMP settings.
        fold: the held-out demonstration.
        seed: seed of the drawn samples.
    """
    rng = np.random.default_rng(seed)
    fig = Figure(figsize=(12, 3.6 * len(shapes)), layout="constrained")
    axes = fig.subplots(len(shapes), 2, squeeze=False)
    for row, shape in zip(axes, shapes, strict=True):
        Y = np.asarray(shape.Y)
        train, held = np.delete(Y, fold, axis=0), Y[fold]
        basis = MotionBasis.fit(train, shape.dt, prior="gaussian")
        dist = basis.condition(held[0], held[-1])
        samples = dist.sample(5, rng)
        cond = promp.fit(train, shape.dt).conditioned(held[0], held[-1])
        s = np.linspace(0.0, 1.0, Y.shape[1])
        p_mean = np.asarray(cond.mean_trajectory(s.copy()))
        p_std = np.sqrt(np.maximum(np.asarray(cond.var_trajectory(s.copy())), 0.0))
        t = shape.t
        inside = np.mean(np.abs(held[1:-1] - dist.mean[1:-1]) <= 2 * dist.std[1:-1])
        for k, ax in enumerate(row):
            lo, hi = dist.mean[:, k] - 2 * dist.std[:, k], dist.mean[:, k] + 2 * dist.std[:, k]
            ax.fill_between(t, _MM * lo, _MM * hi, color="tab:brown", alpha=0.25, lw=0)
            for y in samples:
                ax.plot(t, _MM * y[:, k], color="tab:brown", lw=0.5, alpha=0.7)
            ax.plot(t, _MM * dist.mean[:, k], color="tab:brown", lw=2, label="gaussian 2 sigma")
            for sign in (-1, 1):
                ax.plot(
                    t,
                    _MM * (p_mean[:, k] + sign * 2 * p_std[:, k]),
                    "--",
                    color="tab:orange",
                    lw=1,
                    label="ProMP 2 sigma" if sign > 0 else None,
                )
            ax.plot(t, _MM * held[:, k], ":", color="k", lw=1.5, label="held-out demo")
            ax.set_xlabel("t [s]")
            ax.set_ylabel(f"{'xy'[k]} [mm]")
            ax.set_title(
                f"{shape.name}, demo {fold} held out: {'xy'[k]}(t); "
                f"{100 * inside:.0f}% of it inside the 2 sigma band"
            )
        row[0].legend(loc="best", fontsize=8)
    return fig


def figure_via_points(
    shape: LasaShape, *, promp: PrompMethod, offset: float = 0.4, seed: int = 0
) -> Figure:
    """A motion through a via point at ``T / 2``: the gaussian posterior and ProMP.

    Both are fitted on all demonstrations and conditioned on demonstration 0's start and
    goal plus a via point: the mean demonstration at ``T / 2`` moved by ``offset`` times
    the demonstrations' spread (their RMS distance to the mean) per unit of the motion's
    size, perpendicular to the start-goal line.

    Args:
        shape: the shape.
        promp: the ProMP settings.
        offset: via-point displacement in units of ``0.1 ||start - goal||``.
        seed: seed of the drawn samples.
    """
    rng = np.random.default_rng(seed)
    Y = np.asarray(shape.Y)
    basis = MotionBasis.fit(Y, shape.dt, prior="gaussian")
    start, goal = Y[0, 0], Y[0, -1]
    u = (goal - start) / np.linalg.norm(goal - start)
    n = np.array([-u[1], u[0]])
    mid = Y.shape[1] // 2
    t_via = mid * shape.dt
    via = Y.mean(axis=0)[mid] + offset * 0.1 * np.linalg.norm(goal - start) * n
    dist = basis.condition(start, goal, via=[(t_via, via)])
    plain = basis.condition(start, goal)
    samples = dist.sample(8, rng)
    model = promp.fit(Y, shape.dt)
    cond = model.conditioned(start, goal).condition_position(via, t=mid / (Y.shape[1] - 1))
    s = np.linspace(0.0, 1.0, Y.shape[1])
    p_mean = np.asarray(cond.mean_trajectory(s.copy()))
    fig = Figure(figsize=(7, 6), layout="constrained")
    ax = fig.subplots()
    for y in Y:
        ax.plot(*(_MM * y.T), ":", color="0.65", lw=1)
    for y in samples:
        ax.plot(*(_MM * y.T), color="tab:brown", lw=0.5, alpha=0.7)
    ax.plot(*(_MM * plain.mean.T), "-", color="0.3", lw=1.2, label="gaussian, start + goal only")
    ax.plot(*(_MM * dist.mean.T), "-", color="tab:brown", lw=2, label="gaussian with via point")
    ax.plot(*(_MM * p_mean.T), "--", color="tab:orange", lw=1.5, label="ProMP with via point")
    ax.plot(*(_MM * via), "s", color="k", ms=8, mfc="none", label=f"via point at t = {t_via:.2f} s")
    ax.plot(*(_MM * start), "o", color="k", mfc="none", ms=7)
    ax.plot(*(_MM * goal), "*", color="k", ms=9)
    miss = np.linalg.norm(dist.mean[mid] - via)
    ax.set_title(f"{shape.name}: via point met to {miss:.1e} m, 8 posterior samples")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.legend(loc="best", fontsize=8)
    return fig

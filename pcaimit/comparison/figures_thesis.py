"""The thesis figures the LASA comparison adds: Fig. 2.1, 2.5 and 2.6.

- :func:`figure_over_response` (Fig. 2.1): the exact solve of Eq. 2.6/2.7 against the
  ridge solve of Eq. 2.10 for a start far from the demonstrated ones.
- :func:`figure_infinity_3d` (Fig. 2.5): a 3-D ∞ motion learned from **synthetic**
  demonstrations (:mod:`pcaimit.comparison.infinity` says how they are made),
  reconstructed to new goals.
- :func:`figure_replanning` (Fig. 2.6): the target jumps at ``t_c``; pcaimit re-plans
  (Eq. 2.13, ridge and gaussian) and a DMP switches its goal mid-run.

Functions return a :class:`matplotlib.figure.Figure` (no pyplot state, no files).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from pcaimit.comparison.infinity import infinity_demonstrations
from pcaimit.comparison.lasa import LasaShape
from pcaimit.comparison.peers import DmpMethod
from pcaimit.reconstruction import MotionBasis

__all__ = ["figure_infinity_3d", "figure_over_response", "figure_replanning"]

_MM = 1e3


def figure_over_response(shape: LasaShape, *, shift: float = 1.0) -> Figure:
    """Fig. 2.1: exact solve (``lam=0``) against ridge (``lam=1e-2``), no curve fitting.

    The basis (3 components) is fitted on all demonstrations; the start is moved by
    ``shift`` times the start-goal distance away from the goal.

    Args:
        shape: the shape.
        shift: start displacement in units of ``||start - goal||``.
    """
    Y = np.asarray(shape.Y)
    basis = MotionBasis.fit(Y, shape.dt)
    start, goal = Y[0, 0], Y[0, -1]
    far = start + shift * (start - goal)
    fig = Figure(figsize=(12, 5), layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, s, title in ((axes[0], start, "demonstrated start"), (axes[1], far, "far start")):
        for y in Y:
            ax.plot(*(_MM * y.T), ":", color="0.65", lw=1)
        exact = basis.generate(s, goal, lam=0.0, correction="none")
        ridge = basis.generate(s, goal, lam=1e-2, correction="none")
        ax.plot(*(_MM * exact.T), "-", color="tab:red", lw=1.5, label="exact, Eq. 2.6/2.7")
        ax.plot(*(_MM * ridge.T), "-", color="k", lw=1.5, label="ridge lam=1e-2, Eq. 2.10")
        ax.plot(*(_MM * s), "o", color="k", mfc="none", ms=7)
        ax.plot(*(_MM * goal), "*", color="k", ms=9)
        extent = np.abs(exact - exact.mean(axis=0)).max() / np.abs(ridge - ridge.mean(axis=0)).max()
        ax.set_title(f"{shape.name}, {title}: exact/ridge extent {extent:.2f}")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.legend(loc="best", fontsize=8)
    return fig


def figure_infinity_3d(*, n_steps: int = 201, seed: int = 0) -> Figure:
    """Fig. 2.5: synthetic 3-D ∞ demonstrations and reconstructions to two new goals.

    Args:
        n_steps: samples per motion.
        seed: seed of :func:`~pcaimit.comparison.infinity.infinity_demonstrations`.
    """
    demos = infinity_demonstrations(np.random.default_rng(seed), n_steps=n_steps)
    Y = demos.Y
    ridge = MotionBasis.fit(Y, demos.dt)
    gauss = MotionBasis.fit(Y, demos.dt, prior="gaussian")
    start = Y.mean(axis=0)[0]
    goals = [Y.mean(axis=0)[-1] + np.array(d) for d in ((0.03, 0.03, 0.0), (-0.03, 0.0, 0.04))]
    fig = Figure(figsize=(8, 7), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    for y in Y:
        ax.plot(*(_MM * y.T), ":", color="0.6", lw=1)
    for j, goal in enumerate(goals):
        r = ridge.generate(start, goal)
        g = gauss.generate(start, goal)
        ax.plot(*(_MM * r.T), "-", color="k", lw=1.5, label="ridge lam=1e-2" if j == 0 else None)
        ax.plot(*(_MM * g.T), "-", color="tab:brown", lw=1.5, label="gaussian" if j == 0 else None)
        ax.scatter(*(_MM * goal), marker="*", color="k", s=60)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]")
    ax.set_title("Fig. 2.5: 3-D ∞ from 7 synthetic demonstrations (dotted), two new goals")
    ax.legend(loc="upper left", fontsize=8)
    return fig


def _dmp_goal_switch(
    dmp_settings: DmpMethod,
    Y: np.ndarray,
    dt: float,
    start: np.ndarray,
    goal: np.ndarray,
    new_goal: np.ndarray,
    c: int,
) -> np.ndarray:
    """DMP rolled out step by step, its goal set to ``new_goal`` from sample ``c`` on."""
    gen = dmp_settings.fit(Y, dt)
    dmp = gen.dmp
    dmp.configure(start_y=start, goal_y=goal)
    dmp.reset()
    y, yd = start.copy(), np.zeros_like(start)
    out = np.empty((Y.shape[1], start.size))
    out[0] = y
    for i in range(1, Y.shape[1]):
        if i == c:
            dmp.configure(goal_y=new_goal)
        y, yd = dmp.step(y, yd)
        out[i] = y
    return out


def figure_replanning(
    shape: LasaShape, *, dmp: DmpMethod, t_c: float = 1.0, jump: float = 0.3
) -> Figure:
    """Fig. 2.6: the goal jumps at ``t_c`` [s] by ``jump`` times the motion's size, sideways.

    pcaimit (ridge, hermite; gaussian) re-plans from ``t_c`` with the same basis
    (Eq. 2.13); the DMP (fitted to the same demonstrations) gets the new goal at ``t_c``.

    Args:
        shape: the shape; all its demonstrations are used.
        dmp: the DMP settings.
        t_c: time of the jump in [s].
        jump: displacement of the goal in units of ``||start - goal||``.
    """
    Y = np.asarray(shape.Y)
    start, goal = Y[0, 0], Y[0, -1]
    size = np.linalg.norm(goal - start)
    u = (goal - start) / size
    new_goal = goal + jump * size * np.array([-u[1], u[0]])
    c = round(t_c / shape.dt)
    fig = Figure(figsize=(12, 5), layout="constrained")
    axes = fig.subplots(1, 2)
    ridge = MotionBasis.fit(Y, shape.dt)
    gauss = MotionBasis.fit(Y, shape.dt, prior="gaussian")
    curves = {
        "pcaimit ridge, Eq. 2.13": (ridge, "k"),
        "pcaimit gaussian": (gauss, "tab:brown"),
    }
    ax, axv = axes
    for y in Y:
        ax.plot(*(_MM * y.T), ":", color="0.65", lw=1)
    for label, (basis, color) in curves.items():
        first = basis.generate(start, goal)
        moved = basis.replan(first, c * shape.dt, new_goal)
        ax.plot(*(_MM * moved.T), "-", color=color, lw=1.5, label=label)
        speed = np.linalg.norm(np.gradient(moved, shape.dt, axis=0), axis=1)
        axv.plot(shape.t, _MM * speed, "-", color=color, lw=1.5, label=label)
    d = _dmp_goal_switch(dmp, Y, shape.dt, start, goal, new_goal, c)
    ax.plot(*(_MM * d.T), "--", color="tab:blue", lw=1.5, label="DMP, goal switched")
    axv.plot(
        shape.t,
        _MM * np.linalg.norm(np.gradient(d, shape.dt, axis=0), axis=1),
        "--",
        color="tab:blue",
        lw=1.5,
        label="DMP, goal switched",
    )
    ax.plot(*(_MM * start), "o", color="k", mfc="none", ms=7)
    ax.plot(*(_MM * goal), "*", color="0.5", ms=9, label="old goal")
    ax.plot(*(_MM * new_goal), "*", color="k", ms=11, label="new goal")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(f"{shape.name}: goal jumps at t_c = {c * shape.dt:.2f} s")
    ax.legend(loc="best", fontsize=8)
    axv.axvline(c * shape.dt, color="0.5", lw=0.8)
    axv.set_xlabel("t [s]")
    axv.set_ylabel("speed [mm/s]")
    axv.set_title("speed: continuous at t_c for pcaimit")
    axv.legend(loc="best", fontsize=8)
    return fig

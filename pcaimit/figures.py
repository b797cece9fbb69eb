"""Figures of the case studies, like the thesis's Fig. 3.6/3.7 and 4.1-4.5 (matplotlib).

``figure_*`` functions build and return a :class:`matplotlib.figure.Figure` through the
object-oriented API: no pyplot, no change of the process-wide backend, nothing written.
``plot_*`` functions build the same figure and write it as PNG atomically
(:func:`pcaimit.atomic_write.write_atomic`: temporary file, then ``os.replace``).
matplotlib is imported inside the functions, so importing pcaimit does not need it.
"""

from __future__ import annotations

import weakref
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from pcaimit.atomic_write import write_atomic
from pcaimit.workspace.regions import Box, Workspace

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "figure_generated_motions",
    "figure_primitives_by_generation",
    "figure_torque_curve",
    "fixed_margins",
    "has_fixed_margins",
    "plot_generated_motions",
    "plot_primitives_by_generation",
    "plot_torque_curve",
    "save_figure",
]


#: The figures :func:`fixed_margins` placed (held weakly: a closed figure leaves the set).
_FIXED_MARGINS: weakref.WeakSet[Figure] = weakref.WeakSet()


def has_fixed_margins(fig: Figure) -> bool:
    """Whether :func:`fixed_margins` placed the panels of ``fig``."""
    return fig in _FIXED_MARGINS


def save_figure(fig: Figure, path: Path) -> Path:
    """Save a figure as PNG (110 dpi) atomically; returns ``path``.

    A figure placed by :func:`fixed_margins` is saved as it is, drawn once. Any other
    figure is cropped to its contents (``bbox_inches="tight"``), unless it has a layout
    engine (constrained layout), which already fits its panels to the figure. Cropping,
    and a layout engine, each cost matplotlib one more layout of every artist before the
    drawing (0.2-0.5 s for each of a case's 3-D figures).
    """
    if has_fixed_margins(fig) or fig.get_layout_engine() is not None:
        tight = None
    else:
        tight = "tight"
    return write_atomic(path, lambda fh: fig.savefig(fh, format="png", dpi=110, bbox_inches=tight))


def fixed_margins(
    fig: Figure,
    nrows: int,
    ncols: int,
    *,
    left: float = 0.65,
    right: float = 0.25,
    bottom: float = 0.55,
    top: float = 0.45,
    wgap: float = 0.85,
    hgap: float = 0.85,
) -> None:
    """Place the ``nrows x ncols`` panels of ``fig`` with fixed margins and gaps, in [inch].

    Instead of a layout engine: constrained layout measures every label by drawing the
    figure once more when it is saved (0.4-0.6 s for each of a case's large figures, a
    third of writing the case's outputs). The defaults leave room for tick labels, an axis
    label and a title around every panel. The figure gets no layout engine, not even
    matplotlib's ``PlaceHolderLayoutEngine``: ``savefig`` lays out every artist once more
    before drawing a figure that has one. :func:`save_figure` knows the figure
    (:func:`has_fixed_margins`) and does not crop it.
    """
    width, height = fig.get_size_inches()
    panel_w = (width - left - right - wgap * (ncols - 1)) / ncols
    panel_h = (height - bottom - top - hgap * (nrows - 1)) / nrows
    fig.subplots_adjust(
        left=left / width,
        right=1 - right / width,
        bottom=bottom / height,
        top=1 - top / height,
        wspace=wgap / panel_w,
        hspace=hgap / panel_h,
    )
    _FIXED_MARGINS.add(fig)


def _box_edges(lower: Sequence[float], upper: Sequence[float]) -> list[NDArray[np.float64]]:
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    c = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    edges = []
    for i in range(8):
        for j in range(i + 1, 8):
            if np.count_nonzero(c[i] != c[j]) == 1:
                edges.append(np.stack([c[i], c[j]]))
    return edges


def _draw_box(ax: Any, lower: Sequence[float], upper: Sequence[float], **style: Any) -> None:
    _draw_paths(ax, _box_edges(lower, upper), **style)


def _draw_paths(ax: Any, paths: Sequence[NDArray[np.float64]], **style: Any) -> None:
    """Polylines ``(n_points, 2 or 3)`` as one line collection on a 2-D or 3-D axes.

    One artist for all of them: a 3-D panel projects and draws each artist separately, so
    the paths of a database drawn as one line each took most of a case's figure time
    (4.3 s of the table case's Fig. 4.1, 1.2 s with collections).
    """
    if not len(paths):
        return
    if paths[0].shape[1] == 3:
        from mpl_toolkits.mplot3d.art3d import Line3DCollection

        ax.add_collection3d(Line3DCollection(list(paths), **style))
    else:
        from matplotlib.collections import LineCollection

        ax.add_collection(LineCollection(list(paths), **style))
        ax.autoscale_view()


def _chains(m: dict[str, Any], frames: NDArray[np.intp], dims: slice | list[int]) -> list[Any]:
    """Shoulder-elbow-wrist polylines of the arm at ``frames``, in the coordinates ``dims``."""
    return [np.stack([m["shoulder"][f], m["elbow"][f], m["wrist"][f]])[:, dims] for f in frames]


def _draw_scene(ax: Any, workspace: Workspace, furniture: Sequence[Box]) -> None:
    from matplotlib.ticker import MaxNLocator

    _draw_box(ax, workspace.lower, workspace.upper, color="0.5", lw=0.8)
    for b in furniture:
        _draw_box(ax, b.lower, b.upper, color="saddlebrown", lw=0.8, alpha=0.6)
    ax.scatter([0], [0], [0], color="k", s=20)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    # a little smaller than the panel, so that the tick and axis labels stay inside it, and
    # few enough ticks that their labels do not run into each other
    ax.set_box_aspect(None, zoom=0.85)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(nbins=4))


def figure_primitives_by_generation(
    snapshots: Sequence[tuple[int, NDArray[np.float64], NDArray[np.bool_]]],
    workspace: Workspace,
    condition_xyz: NDArray[np.float64],
    reachable: NDArray[np.bool_],
    *,
    title: str = "",
) -> Figure:
    """Fig. 4.1/4.2: wrist paths of the database at chosen generations, plus top and side views.

    Args:
        snapshots: ``(generation, trajectories (n, n_steps, 4), is_demo (n,))`` each.
        workspace: the workspace (box and furniture).
        condition_xyz: all condition-set positions, ``(n_cs, 3)`` in [m]; ``reachable``
            marks them.
        title: the figure's title.
    """
    from matplotlib.figure import Figure

    n = len(snapshots)
    fig = Figure(figsize=(4.4 * (n + 2), 4.6))
    fixed_margins(fig, 1, n + 2, top=0.75 if title else 0.45)
    for i, (gen, P, is_demo) in enumerate(snapshots):
        ax = fig.add_subplot(1, n + 2, i + 1, projection="3d")
        _draw_scene(ax, workspace, workspace.furniture)
        for demo, color in ((True, "tab:blue"), (False, "tab:orange")):
            _draw_paths(ax, [t[:, :3] for t in P[is_demo == demo]], color=color, lw=0.7)
        ax.scatter(*condition_xyz[reachable].T, s=6, color="k")
        ax.scatter(*condition_xyz[~reachable].T, s=12, color="r", marker="x")
        ax.set_title(f"generation {gen}: {len(P)} primitives")
    gen, P, is_demo = snapshots[-1]
    for j, (a, b, name) in enumerate(((0, 1, "top view (x-y)"), (0, 2, "side view (x-z)"))):
        ax2 = fig.add_subplot(1, n + 2, n + 1 + j)
        for demo, color in ((True, "tab:blue"), (False, "tab:orange")):
            _draw_paths(ax2, [t[:, [a, b]] for t in P[is_demo == demo]], color=color, lw=0.7)
        ax2.scatter(condition_xyz[reachable, a], condition_xyz[reachable, b], s=6, color="k")
        ax2.scatter(
            condition_xyz[~reachable, a], condition_xyz[~reachable, b], s=12, color="r", marker="x"
        )
        # equal scales by widening the limits, not by shrinking the panel
        ax2.set_aspect("equal", adjustable="datalim")
        ax2.set_title(f"{name}, generation {gen}")
        ax2.set_xlabel("xyz"[a] + " [m]")
        ax2.set_ylabel("xyz"[b] + " [m]")
    if title:
        fig.suptitle(title)
    return fig


def plot_primitives_by_generation(
    snapshots: Sequence[tuple[int, NDArray[np.float64], NDArray[np.bool_]]],
    workspace: Workspace,
    condition_xyz: NDArray[np.float64],
    reachable: NDArray[np.bool_],
    path: Path,
    *,
    title: str = "",
) -> Path:
    """:func:`figure_primitives_by_generation` written to the PNG ``path``."""
    fig = figure_primitives_by_generation(
        snapshots, workspace, condition_xyz, reachable, title=title
    )
    return save_figure(fig, path)


def figure_torque_curve(
    curves: Mapping[str, Sequence[float]],
    *,
    ylabel: str = "average torque cost [N$^2$ m$^2$ s]",
) -> Figure:
    """Fig. 4.3: average torque cost per generation (generation 0: the demonstrations).

    Args:
        curves: label -> values per generation, starting at generation 0.
        ylabel: the label of the cost axis.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.5, 3.8))
    ax = fig.add_subplot()
    for label, values in curves.items():
        ax.plot(range(len(values)), values, marker="o", label=label)
    ax.set_xlabel("generation")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend()
    return fig


def plot_torque_curve(
    curves: Mapping[str, Sequence[float]],
    path: Path,
    *,
    ylabel: str = "average torque cost [N$^2$ m$^2$ s]",
) -> Path:
    """:func:`figure_torque_curve` written to the PNG ``path``."""
    return save_figure(figure_torque_curve(curves, ylabel=ylabel), path)


def figure_generated_motions(
    motions: Sequence[dict[str, Any]],
    workspace: Workspace,
    *,
    n_poses: int = 8,
) -> Figure:
    """Fig. 4.4/4.5: generated reaching motions with the arm drawn at several instants.

    Args:
        motions: each ``{"shoulder", "elbow", "wrist": (n_steps, 3) in [m], "region":
            (lower, upper), "label": str}``.
        workspace: for the furniture and the box.
        n_poses: arm postures drawn per motion.
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle
    from matplotlib.ticker import MaxNLocator

    fig = Figure(figsize=(13.5, 4.6 * len(motions)))
    fixed_margins(fig, len(motions), 3)
    for r, m in enumerate(motions):
        frames = np.linspace(0, len(m["wrist"]) - 1, n_poses).round().astype(int)
        # the arm in grey, fading in with time (alpha 0.4 at the start, 1 at the end)
        shades = [(0.3, 0.3, 0.3, 0.4 + 0.6 * f / max(frames[-1], 1)) for f in frames]
        views = ((None, "3D"), ((0, 1), "front view (y-z)"), ((0, 2), "side view (x-z)"))
        for c, (axes, name) in enumerate(views):
            if axes is None:
                ax = fig.add_subplot(len(motions), 3, 3 * r + 1, projection="3d")
                _draw_scene(ax, workspace, workspace.furniture)
                _draw_box(ax, m["region"][0], m["region"][1], color="tab:green", lw=1.2)
                _draw_paths(ax, _chains(m, frames, slice(0, 3)), colors=shades, lw=1.5)
                ax.plot(*m["wrist"].T, color="tab:red", lw=1.2)
                ax.set_title(m["label"])
                continue
            a, b = (1, 2) if name.startswith("front") else (0, 2)
            ax2 = fig.add_subplot(len(motions), 3, 3 * r + c + 1)
            _draw_paths(ax2, _chains(m, frames, [a, b]), colors=shades, lw=1.5)
            ax2.plot(m["wrist"][:, a], m["wrist"][:, b], color="tab:red", lw=1.2)
            lo, hi = m["region"]
            ax2.add_patch(
                Rectangle(
                    (lo[a], lo[b]),
                    hi[a] - lo[a],
                    max(hi[b] - lo[b], 1e-3),
                    fill=False,
                    color="tab:green",
                )
            )
            # equal scales by widening the limits: the narrow front view keeps a panel wide
            # enough for its tick labels
            ax2.set_aspect("equal", adjustable="datalim")
            ax2.xaxis.set_major_locator(MaxNLocator(nbins=5))
            ax2.set_title(name)
            ax2.set_xlabel("xyz"[a] + " [m]")
            ax2.set_ylabel("xyz"[b] + " [m]")
    return fig


def plot_generated_motions(
    motions: Sequence[dict[str, Any]],
    workspace: Workspace,
    path: Path,
    *,
    n_poses: int = 8,
) -> Path:
    """:func:`figure_generated_motions` written to the PNG ``path``."""
    return save_figure(figure_generated_motions(motions, workspace, n_poses=n_poses), path)

"""Case-study figures (Fig. 4.1-4.5): built through matplotlib's Figure API, saved atomically."""

from __future__ import annotations

import itertools
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from pcaimit import figures
from pcaimit.workspace import Workspace

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _workspace() -> Workspace:
    return Workspace("w", (0.2, -0.2, -0.3), (0.4, 0.0, -0.2))


def _snapshots(rng: np.random.Generator) -> list[tuple[int, np.ndarray, np.ndarray]]:
    P = rng.uniform(-0.3, 0.4, size=(3, 11, 4))
    return [(0, P[:2], np.array([True, True])), (4, P, np.array([True, True, False]))]


def _motion(rng: np.random.Generator) -> dict[str, object]:
    wrist = rng.uniform(0.1, 0.3, size=(21, 3))
    return {
        "shoulder": np.zeros((21, 3)),
        "elbow": wrist / 2,
        "wrist": wrist,
        "region": ((0.2, -0.2, -0.3), (0.3, -0.1, -0.2)),
        "label": "target 1",
    }


def test_figures_are_figure_objects_with_their_panels():
    rng = np.random.default_rng(3)
    xyz = rng.uniform(size=(6, 3))
    reachable = np.array([True, True, False, True, False, True])
    fig = figures.figure_primitives_by_generation(
        _snapshots(rng), _workspace(), xyz, reachable, title="table"
    )
    assert isinstance(fig, Figure) and len(fig.axes) == 2 + 2  # two snapshots, two views
    assert fig.axes[1].get_title() == "generation 4: 3 primitives"
    curve = figures.figure_torque_curve({"table": [3.0, 2.5, 2.0]})
    (ax,) = curve.axes
    np.testing.assert_array_equal(ax.lines[0].get_ydata(), [3.0, 2.5, 2.0])
    motions = figures.figure_generated_motions([_motion(rng), _motion(rng)], _workspace())
    assert len(motions.axes) == 2 * 3


def test_plot_functions_write_pngs_atomically(tmp_path: Path):
    rng = np.random.default_rng(4)
    out = [
        figures.plot_torque_curve({"a": [1.0, 0.5]}, tmp_path / "t.png"),
        figures.plot_generated_motions([_motion(rng)], _workspace(), tmp_path / "m.png"),
        figures.plot_primitives_by_generation(
            _snapshots(rng),
            _workspace(),
            rng.uniform(size=(4, 3)),
            np.ones(4, bool),
            tmp_path / "p.png",
        ),
    ]
    for path in out:
        assert path.read_bytes()[:8] == PNG_MAGIC
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.png", "p.png", "t.png"]


def test_a_failed_save_keeps_the_old_file(tmp_path: Path):
    path = tmp_path / "t.png"
    path.write_bytes(b"old")
    fig = figures.figure_torque_curve({"a": [1.0, 0.5]})

    def broken(*args: object, **kwargs: object) -> None:
        raise RuntimeError("disk full")

    fig.savefig = broken  # type: ignore[method-assign]
    with pytest.raises(RuntimeError, match="disk full"):
        figures.save_figure(fig, path)
    assert path.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["t.png"]


def test_no_pyplot_and_no_backend_switch(tmp_path: Path):
    code = (
        "import sys, matplotlib\n"
        "matplotlib.use('svg')\n"
        "from pcaimit import figures\n"
        f"figures.plot_torque_curve({{'a': [1.0, 2.0]}}, __import__('pathlib').Path({str(tmp_path / 'x.png')!r}))\n"
        "print(matplotlib.get_backend(), 'matplotlib.pyplot' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["svg", "False"]
    assert (tmp_path / "x.png").read_bytes()[:8] == PNG_MAGIC


def _panel_boxes(fig: Figure) -> list[object]:
    """Each panel's extent with its tick labels, axis labels and title, in pixels."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw(renderer)
    return [ax.get_tightbbox(renderer) for ax in fig.axes]


def _fixed_margin_figures() -> dict[str, Figure]:
    from pcaimit.human_likeness import human_likeness
    from pcaimit.human_likeness_figure import human_likeness_figure

    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 1.0, 101)[:, None]
    paths = 0.3 * (10 * t**3 - 15 * t**4 + 6 * t**5) * np.ones((1, 4))
    summary = human_likeness(np.stack([paths, paths + 0.01 * np.sin(20 * t)]), 0.01).summary()
    return {
        "primitives": figures.figure_primitives_by_generation(
            _snapshots(rng),
            _workspace(),
            rng.uniform(size=(6, 3)),
            np.ones(6, bool),
            title="case table: demonstrations, offspring, condition sets",
        ),
        "generated": figures.figure_generated_motions([_motion(rng), _motion(rng)], _workspace()),
        "human-likeness": human_likeness_figure(
            {"table": [62.3, 60.1, 58.0]},
            {"table": [summary, summary]},
            demonstrations={"table": summary},
            online={"table": summary},
        ),
    }


@pytest.mark.parametrize("name", ["primitives", "generated", "human-likeness"])
def test_fixed_margins_keep_every_label_inside_and_apart(name):
    """Without a layout engine, the margins and gaps of :func:`figures.fixed_margins` still
    keep each panel's labels and title inside the figure and off its neighbours'."""
    fig = _fixed_margin_figures()[name]
    assert figures.has_fixed_margins(fig) and fig.get_layout_engine() is None
    width, height = fig.bbox.width, fig.bbox.height
    boxes = _panel_boxes(fig)
    for box in boxes:
        assert box.x0 >= 0 and box.y0 >= 0 and box.x1 <= width and box.y1 <= height, box
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            overlap_w = min(a.x1, b.x1) - max(a.x0, b.x0)
            overlap_h = min(a.y1, b.y1) - max(a.y0, b.y0)
            assert overlap_w <= 0 or overlap_h <= 0, (name, a, b)


def _draws_when_saved(fig, path):
    """How many times saving ``fig`` (:func:`figures.save_figure`) draws it, laying out
    every artist (a draw without rendering counts too)."""
    from unittest import mock

    from matplotlib.figure import Figure

    with mock.patch.object(Figure, "draw", autospec=True, side_effect=Figure.draw) as draw:
        figures.save_figure(fig, path)
    return draw.call_count


@pytest.mark.parametrize("name", ["primitives", "generated", "human-likeness"])
def test_a_fixed_margin_figure_is_drawn_once_when_saved(name, tmp_path):
    """Neither cropped nor given a layout engine, so ``savefig`` draws it once; marked
    with matplotlib's placeholder layout engine it is laid out twice (the check can fail)."""
    fig = _fixed_margin_figures()[name]
    assert _draws_when_saved(fig, tmp_path / "a.png") == 1
    from matplotlib.layout_engine import PlaceHolderLayoutEngine

    fig.set_layout_engine(PlaceHolderLayoutEngine(adjust_compatible=True, colorbar_gridspec=True))
    assert _draws_when_saved(fig, tmp_path / "b.png") == 2
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()


def test_a_figure_without_fixed_margins_is_cropped(tmp_path):
    """Any other figure without a layout engine is cropped to its contents."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4, 3))
    fig.add_subplot().plot([0, 1], [0, 1])
    assert not figures.has_fixed_margins(fig)
    assert _draws_when_saved(fig, tmp_path / "c.png") == 2  # the crop's layout, then the PNG


def test_fixed_margins_fail_when_the_gaps_are_gone():
    """The check above can fail: with no gaps between panels the labels collide."""
    fig = _fixed_margin_figures()["human-likeness"]
    figures.fixed_margins(fig, 1, 5, wgap=0.0)
    boxes = _panel_boxes(fig)
    assert any(min(a.x1, b.x1) > max(a.x0, b.x0) for a, b in itertools.pairwise(boxes))

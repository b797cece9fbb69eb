"""Case-study figures (Fig. 4.1-4.5): built through matplotlib's Figure API, saved atomically."""

from __future__ import annotations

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

"""The numeric core never imports the pipeline's tools (pure core, thin edges)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "pcaimit"
FORBIDDEN = ("prefect", "mlflow", "rerun", "dask", "distributed")


def test_importing_every_module_loads_no_pipeline_tool():
    modules = sorted(
        ".".join(p.relative_to(PACKAGE.parent).with_suffix("").parts)
        for p in PACKAGE.rglob("*.py")
        if p.name not in ("__main__.py",)
    )
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}:\n"
        "    importlib.import_module(m.removesuffix('.__init__'))\n"
        f"bad = sorted(m for m in sys.modules if m.split('.')[0] in {FORBIDDEN!r})\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"pcaimit imported {out.stdout.strip()}"
    assert len(modules) > 40


def test_no_source_file_mentions_an_import_of_them():
    for path in PACKAGE.rglob("*.py"):
        text = path.read_text()
        for name in FORBIDDEN:
            assert f"import {name}" not in text and f"from {name}" not in text, path


def test_the_evolution_settings_load_without_the_optimiser():
    """``pcaimit run`` reads ``EvolutionConfig`` for its help before it launches the
    Prefect server; ``pcaimit.evolution`` imports its other modules (and scipy.optimize,
    1 s) on first use, and every exported name still resolves."""
    code = (
        "import sys\n"
        "from pcaimit.evolution import EvolutionConfig\n"
        "print('scipy.optimize' in sys.modules)\n"
        "import pcaimit.evolution as e\n"
        "print(all(getattr(e, n) is not None for n in e.__all__))\n"
        "print('scipy.optimize' in sys.modules)\n"
        "from pcaimit.evolution import *\n"
        "print(sorted(e.__all__) == sorted({*e._HOME, 'EvolutionConfig'}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "True", "True", "True"], out.stdout + out.stderr


def test_reading_capture_files_imports_scipy_interpolate_only_at_a_gap(tmp_path):
    """The marker readers and the gap filling load without scipy.interpolate (0.5-0.8 s;
    the tracking process imports them to unpickle a marker map, a cached run reads
    gap-free files); it is imported when a gap is filled, and then fills it."""
    code = (
        "import sys\n"
        "import numpy as np\n"
        "import pcaimit.case_study, pcaimit.mocap\n"
        "from pcaimit.mocap.gap_filling import fill_gaps\n"
        "from pcaimit.mocap.marker_set import MarkerSet\n"
        "print('scipy.interpolate' in sys.modules)\n"
        "xyz = np.tile(np.arange(10.0)[:, None, None], (1, 1, 3))\n"
        "xyz[4] = np.nan\n"
        "filled = fill_gaps(MarkerSet(('m',), xyz, 100.0))\n"
        "print('scipy.interpolate' in sys.modules, float(filled.positions[4, 0, 0]))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.split() == ["False", "True", "4.0"], out.stdout + out.stderr

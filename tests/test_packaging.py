"""The wheel's layout: every package of the tree is declared, the bundled data ship with it
and are found through importlib.resources, and the command degrades to one line without
the pipeline extra. (``.ci/run`` builds and installs the real wheel and runs it.)"""

from __future__ import annotations

import fnmatch
import importlib
import importlib.util
import tomllib
from pathlib import Path

import pytest

from pcaimit.bundled_data import bundled_path
from pcaimit.case_study import bundled_demo_folder, find_capture_files
from pcaimit.robot.arm import DEFAULT_URDF
from pcaimit.workspace import case_names

REPO = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
SETUPTOOLS = PYPROJECT["tool"]["setuptools"]


def _packages_in_tree() -> set[str]:
    names = set()
    for import_name, folder in {"pcaimit": "pcaimit", **SETUPTOOLS["package-dir"]}.items():
        root = REPO / folder
        for init in root.rglob("__init__.py"):
            rel = init.parent.relative_to(root).parts
            names.add(".".join((import_name, *rel)))
    return names


def test_every_package_of_the_tree_is_declared_and_sorted():
    declared = SETUPTOOLS["packages"]
    assert declared == sorted(declared)
    assert set(declared) == _packages_in_tree()
    assert all(name.startswith("pcaimit") for name in declared)


def test_the_declared_packages_import():
    for name in SETUPTOOLS["packages"]:
        importlib.import_module(name)


def test_every_file_the_library_reads_is_package_data():
    patterns = SETUPTOOLS["package-data"]["pcaimit_data"]
    data = REPO / "data"
    needed = [
        *data.glob("robots/*.urdf"),
        *data.glob("workspaces/*.json"),
        *data.glob("demos/*/*.c3d"),
        data / "demos" / "manifest.csv",
    ]
    assert len(needed) > 30
    for path in needed:
        rel = path.relative_to(data).as_posix()
        assert any(fnmatch.fnmatch(rel, p) for p in patterns), rel
    # and the check can fail: a file outside every pattern is caught
    assert not any(fnmatch.fnmatch("figures/shelf_primitives.png", p) for p in patterns)


def test_bundled_data_are_found_through_the_data_package():
    assert bundled_path("robots", "hrp2_right_arm.urdf") == DEFAULT_URDF
    assert DEFAULT_URDF.is_file()
    assert case_names() == ("shelf", "table", "table_panda")
    assert len(find_capture_files(bundled_demo_folder("table"))) == 16
    assert len(find_capture_files(bundled_demo_folder("shelf"))) == 21
    assert not bundled_path("robots", "no-such-arm.urdf").exists()


def test_run_without_the_pipeline_extra_says_what_to_install(monkeypatch, capsys, tmp_path):
    from pcaimit_flows.cli import main

    monkeypatch.chdir(tmp_path)
    real = importlib.util.find_spec

    def without_prefect(name, *args, **kwargs):
        return None if name.split(".")[0] == "prefect" else real(name, *args, **kwargs)

    monkeypatch.setattr(importlib.util, "find_spec", without_prefect)
    rc = main(["run", "--case", "table"])
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert rc == 2 and len(err) == 1, err
    assert "prefect" in err[0] and "pip install 'pcaimit[pipeline]'" in err[0]
    assert not any(tmp_path.iterdir()), "nothing is written"


@pytest.mark.parametrize("module", ["pcaimit", "pcaimit_flows", "pcaimit_data"])
def test_import_names_start_with_pcaimit(module):
    assert importlib.util.find_spec(module) is not None

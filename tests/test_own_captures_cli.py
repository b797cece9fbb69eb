"""The README walkthrough from a real lab C3D, through the command: the raw recording gets
a preflight report (one line per problem, flag names, within 5 s), ``pcaimit segment``
splits it into reach files, and those pass the preflight with ``--max-gap 14``.

The lab file holds three movements of one box-handling task, not the reaches to a table
that the table case needs, so the evolution itself runs on the bundled demonstrations
(tests/test_flows.py); this walkthrough covers ingestion, segmentation and the checks.
"""

from __future__ import annotations

import json
import shutil
import time

import pytest
from conftest import NO_LAB_FIXTURES, lab_fixture
from pcaimit_flows.cli import main

from pcaimit.mocap import read_markers

LAB = lab_fixture("markers_analogs.c3d")
pytestmark = pytest.mark.skipif(not LAB.is_file(), reason=NO_LAB_FIXTURES)

MAP = {
    "shoulder": ["ACRO_tip"],
    "elbow": ["EPICl", "EPICm"],
    "wrist": ["STYLr", "STYLu"],
    "thumb": ["INDEX"],
    "pinky": ["LASTC"],
}


@pytest.fixture
def lab(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "raw").mkdir()
    shutil.copy(LAB, tmp_path / "raw" / LAB.name)
    (tmp_path / "map.json").write_text(json.dumps(MAP))
    return tmp_path


def test_the_raw_lab_file_gets_a_preflight_report_within_5_s(lab, capsys):
    t0 = time.perf_counter()
    rc = main(["run", "--case", "table", "--demos", "raw", "--marker-map", "map.json"])
    seconds = time.perf_counter() - t0
    lines = [x for x in capsys.readouterr().err.splitlines() if x.strip()]
    assert rc == 2 and seconds < 5, (rc, seconds)
    assert len(lines) == 3, lines
    assert "'Daphnee:STYLu' has a 14-frame gap at frames 137-150" in lines[0]
    assert "longer than --max-gap 10 frames" in lines[0]
    assert "0 usable demonstration(s), at least 3 needed" in lines[2]
    assert not (lab / "runs").exists()


def test_segment_then_preflight_passes_with_a_longer_max_gap(lab, capsys):
    rc = main(
        [
            "segment",
            "raw/markers_analogs.c3d",
            "--out",
            "segs",
            "--marker-map",
            "map.json",
            "--max-gap",
            "14",
            "--rest-speed",
            "0.1",
            "--min-rest",
            "0.05",
        ]
    )
    out = capsys.readouterr().out
    assert rc == 0, out
    files = sorted((lab / "segs").glob("*.c3d"))
    assert [f.name for f in files] == [f"markers_analogs_reach0{i}.c3d" for i in (1, 2, 3)]
    assert "3 reach(es)" in out and "0.89 m" in out
    assert sum(read_markers(f).n_frames for f in files) < read_markers(LAB).n_frames
    from pcaimit.case_study import find_capture_files, preflight
    from pcaimit.mocap import load_marker_map
    from pcaimit.robot import Arm

    report = preflight(
        find_capture_files(lab / "segs"),
        case="table",
        arm=Arm.default(),
        out_dir=lab / "runs",
        marker_map=load_marker_map(lab / "map.json"),
        max_gap=14,
        lab_axes="auto",
    )
    assert report.ok, report.lines()
    assert report.n_demos == 3
    assert all("Daphnee:T1 -> Daphnee:STER" in f.lab_axes for f in report.files)

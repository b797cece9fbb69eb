"""Own captures: reach segmentation, lab-axes choice, preflight, retargeting advice."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import NO_LAB_FIXTURES, lab_fixture

from pcaimit.case_study import bundled_demo_folder, find_capture_files, preflight
from pcaimit.errors import InvalidValueError, RetargetingError
from pcaimit.mocap import (
    PYOMECA_MARKER_MAP,
    MarkerSet,
    SegmentationConfig,
    read_arm_markers,
    read_markers,
    segment_reaches,
    wrist_speed,
    write_segments,
)
from pcaimit.retargeting import base_from_lab_axes, choose_lab_axes
from pcaimit.retargeting.retarget_config import RetargetConfig
from pcaimit.retargeting.retarget_demo import _retargeting_advice
from pcaimit.robot import Arm

RATE = 100.0
LAB_C3D = lab_fixture("markers_analogs.c3d")


def reaches_then_rest(n_reaches: int, rest: float = 0.8) -> np.ndarray:
    """Wrist path: rest, then ``n_reaches`` minimum-jerk reaches of 0.3 m (1 s each),
    each followed by ``rest`` seconds at rest; shape (n_frames, 3) in m."""
    parts = [np.zeros((int(rest * RATE), 3))]
    pos = np.zeros(3)
    for i in range(n_reaches):
        s = np.linspace(0.0, 1.0, int(RATE) + 1)[1:]
        mj = 10 * s**3 - 15 * s**4 + 6 * s**5
        goal = pos + 0.3 * np.array([np.cos(i), np.sin(i), 0.0])
        parts.append(pos + mj[:, None] * (goal - pos))
        pos = goal
        parts.append(np.repeat(pos[None], int(rest * RATE), axis=0))
    return np.concatenate(parts)


def test_wrist_speed_of_a_straight_line() -> None:
    t = np.arange(200) / RATE
    w = np.stack([0.5 * t, 0 * t, 0 * t], axis=1)  # 0.5 m/s
    np.testing.assert_allclose(wrist_speed(w, RATE, smoothing=0.0), 0.5, atol=1e-9)
    # the moving average holds the end positions: exact away from the ends only
    np.testing.assert_allclose(wrist_speed(w, RATE)[5:-5], 0.5, atol=1e-9)
    assert wrist_speed(w, RATE)[0] < 0.4


def test_three_reaches_found_with_their_boundaries() -> None:
    w = reaches_then_rest(3)
    reaches = segment_reaches(w, RATE)
    assert len(reaches) == 3
    for i, r in enumerate(reaches):
        motion_start = int((0.8 + i * 1.8) * RATE)  # each reach: 1 s motion + 0.8 s rest
        # the segment holds the whole motion plus up to `pad` of rest on each side
        assert r.start <= motion_start and r.stop >= motion_start + int(RATE)
        assert r.start >= motion_start - 0.1 * RATE - 2
        assert r.rest_to_rest
        assert r.distance == pytest.approx(0.3, abs=0.01)
        assert r.peak_speed == pytest.approx(1.875 * 0.3, rel=0.05)  # minimum jerk


def test_short_pause_is_bridged_and_can_split() -> None:
    # 0.1 s pauses (about 0.3 s below 0.05 m/s with the slow ends of minimum jerk)
    w = reaches_then_rest(2, rest=0.1)
    assert len(segment_reaches(w, RATE, SegmentationConfig(min_rest=0.5))) == 1
    assert len(segment_reaches(w, RATE, SegmentationConfig(min_rest=0.05))) == 2


def test_tiny_motion_is_not_a_reach() -> None:
    w = reaches_then_rest(1) * 0.1  # 3 cm: below min_distance
    assert segment_reaches(w, RATE) == ()
    lenient = SegmentationConfig(min_distance=0.01, rest_speed=0.01)
    assert len(segment_reaches(w, RATE, lenient)) == 1


def test_reach_cut_by_the_recording_is_marked() -> None:
    w = reaches_then_rest(1)[: int(1.5 * RATE)]  # stops mid-reach
    (reach,) = segment_reaches(w, RATE)
    assert not reach.rest_to_rest and "cut by the recording's end" in reach.describe()


def test_segmentation_config_validated() -> None:
    with pytest.raises(InvalidValueError, match=r"SegmentationConfig.rest_speed: expected"):
        SegmentationConfig(rest_speed=-1.0)


def test_write_segments_round_trip(tmp_path: Path) -> None:
    w = reaches_then_rest(2)
    markers = MarkerSet(("wrist", "other"), np.stack([w, w + 1.0], axis=1), RATE)
    reaches = segment_reaches(w, RATE)
    paths = write_segments(markers, reaches, tmp_path, stem="rec")
    assert [p.name for p in paths] == ["rec_reach01.c3d", "rec_reach02.c3d"]
    back = read_markers(paths[1])
    np.testing.assert_allclose(
        back.positions, markers.positions[reaches[1].start : reaches[1].stop], atol=1e-6
    )


def test_lab_axes_identity_and_file(tmp_path: Path) -> None:
    assert choose_lab_axes("identity").method == "identity"
    path = tmp_path / "axes.json"
    path.write_text(json.dumps({"forward": [-1, 0, 0], "up": [0, 0, 1]}))
    axes = choose_lab_axes(path)
    np.testing.assert_allclose(axes.rotation, base_from_lab_axes([-1, 0, 0]))
    np.testing.assert_allclose(axes.rotation @ [-1, 0, 0], [1, 0, 0], atol=1e-12)
    path.write_text(json.dumps({"rotation": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]}))
    with pytest.raises(RetargetingError, match="a reflection"):
        choose_lab_axes(path)


def test_lab_axes_auto_on_trunk_markers() -> None:
    # subject facing lab -y, lab up +y... no: lab z up, facing -y; STER in front of T1
    n = 50
    ster = np.tile([0.0, -0.1, 1.4], (n, 1))
    t1 = np.tile([0.0, 0.0, 1.45], (n, 1))
    t10 = np.tile([0.0, 0.02, 1.2], (n, 1))
    markers = MarkerSet(("S:STER", "S:T1", "S:T10"), np.stack([ster, t1, t10], axis=1), RATE)
    axes = choose_lab_axes("auto", markers)
    assert axes.method == "trunk" and "S:T1 -> S:STER" in axes.description
    np.testing.assert_allclose(axes.rotation @ [0, -1, 0], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(axes.rotation @ [0, 0, 1], [0, 0, 1], atol=1e-12)
    plain = MarkerSet(("a",), ster[:, None, :], RATE)
    assert choose_lab_axes("auto", plain).method == "identity"


def test_retargeting_advice_depends_on_the_cost() -> None:
    config = RetargetConfig()
    assert "more iterations" in _retargeting_advice(1e-4, config)
    assert "check the marker map" in _retargeting_advice(0.12, config)


def test_preflight_bundled_ok_and_fast(tmp_path: Path) -> None:
    files = find_capture_files(bundled_demo_folder("table"))
    report = preflight(files, case="table", arm=Arm.default(), out_dir=tmp_path / "out")
    assert report.ok, report.lines()
    assert report.n_demos == len(files) and report.n_reachable > 0


def test_preflight_lists_every_problem(tmp_path: Path) -> None:
    files = find_capture_files(bundled_demo_folder("table"))[:2]
    broken = tmp_path / "broken.c3d"
    broken.write_bytes(b"not a c3d")
    blocker = tmp_path / "file"
    blocker.write_text("")
    report = preflight([*files, broken], case="nowhere", arm=Arm.default(), out_dir=blocker / "out")
    wheres = [p.where for p in report.problems]
    assert str(broken) in wheres and "workspace" in wheres and "demonstrations" in wheres
    assert str(blocker / "out") in wheres
    assert report.n_demos == 2 and not report.ok
    demo_line = next(p for p in report.problems if p.where == "demonstrations").line()
    assert demo_line.startswith("demonstrations: 2 usable demonstration(s), at least 3 needed")


@pytest.mark.skipif(not LAB_C3D.is_file(), reason=NO_LAB_FIXTURES)
def test_preflight_on_the_lab_file_names_both_gaps(tmp_path: Path) -> None:
    report = preflight(
        [LAB_C3D],
        case="table",
        arm=Arm.default(),
        out_dir=tmp_path,
        marker_map=PYOMECA_MARKER_MAP,
        lab_axes="auto",
    )
    gaps = [p for p in report.problems if p.field == "Daphnee:STYLu"]
    assert [g.message.split(" has a ")[1][:8] for g in gaps] == ["14-frame", "12-frame"]
    assert "Daphnee:T1 -> Daphnee:STER" in report.files[0].lab_axes
    ok = preflight(
        [LAB_C3D],
        case="table",
        arm=Arm.default(),
        out_dir=tmp_path,
        marker_map=PYOMECA_MARKER_MAP,
        max_gap=14,
    )
    assert [p.where for p in ok.problems] == ["demonstrations"]  # one file is one demo


@pytest.mark.skipif(not LAB_C3D.is_file(), reason=NO_LAB_FIXTURES)
def test_segmentation_on_the_lab_file() -> None:
    arm = read_arm_markers(LAB_C3D, marker_map=PYOMECA_MARKER_MAP, max_gap=14)
    # one continuous box handling: the wrist never rests 0.2 s below 0.05 m/s in the middle
    default = segment_reaches(arm.wrist, arm.rate)
    assert len(default) == 1 and not default[0].rest_to_rest
    # with a 0.1 m/s rest threshold and 50 ms rests it splits into its three movements
    parts = segment_reaches(arm.wrist, arm.rate, SegmentationConfig(rest_speed=0.1, min_rest=0.05))
    assert len(parts) == 3 and all(0.8 < r.distance < 1.3 for r in parts)


@pytest.mark.skipif(not LAB_C3D.is_file(), reason=NO_LAB_FIXTURES)
def test_auto_lab_axes_on_the_lab_file_match_the_trunk_by_hand() -> None:
    rec = read_markers(LAB_C3D)
    forward = np.nanmean(rec.marker("Daphnee:STER") - rec.marker("Daphnee:T1"), axis=0)
    axes = choose_lab_axes("auto", rec)
    assert axes.method == "trunk"
    # the mean of the differences and the difference of the means agree where both are seen
    np.testing.assert_allclose(axes.rotation, base_from_lab_axes(forward), atol=1e-3)
    assert not np.allclose(axes.rotation, np.eye(3), atol=0.1)  # the lab is turned


@pytest.mark.skipif(not LAB_C3D.is_file(), reason=NO_LAB_FIXTURES)
def test_walkthrough_lab_file_to_retargeted_segments(tmp_path: Path) -> None:
    """The library side of the README walkthrough: split the lab recording, check the
    segment files, retarget each onto the arm with the lab axes found on the trunk."""
    from pcaimit.retargeting import retarget

    rec = read_markers(LAB_C3D)
    arm_markers = read_arm_markers(LAB_C3D, marker_map=PYOMECA_MARKER_MAP, max_gap=14)
    config = SegmentationConfig(rest_speed=0.1, min_rest=0.05)
    paths = write_segments(
        rec, segment_reaches(arm_markers.wrist, arm_markers.rate, config), tmp_path
    )
    arm = Arm.default()
    report = preflight(
        paths,
        case="table",
        arm=arm,
        out_dir=tmp_path / "out",
        marker_map=PYOMECA_MARKER_MAP,
        max_gap=14,
        lab_axes="auto",
    )
    assert report.ok and report.n_demos == 3, report.lines()
    axes = choose_lab_axes("auto", rec)
    retargeting = RetargetConfig(max_gap=14, base_from_lab=axes.as_config())
    for path in paths:
        demo = retarget(read_markers(path), arm, marker_map=PYOMECA_MARKER_MAP, config=retargeting)
        assert demo.q.shape == (201, 7)
        assert np.all(demo.q >= arm.lower - 1e-12) and np.all(demo.q <= arm.upper + 1e-12)
    # without the lab axes (identity) the subject's forward is taken along the lab's x,
    # about 160 deg off here: the robot cannot follow, and the error says what to check
    with pytest.raises(RetargetingError, match=r"frame \d+ .*check the marker map.*the lab axes"):
        retarget(
            read_markers(paths[0]),
            arm,
            marker_map=PYOMECA_MARKER_MAP,
            config=RetargetConfig(max_gap=14),
        )

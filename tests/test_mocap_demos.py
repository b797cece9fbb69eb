"""The bundled synthetic demonstrations (data/demos) and their generator."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import ezc3d
import numpy as np
import pytest

from pcaimit.errors import InvalidValueError
from pcaimit.mocap import DEFAULT_MARKER_MAP, find_gaps, read_arm_markers, read_markers
from pcaimit.synthetic import (
    MARKER_NAMES,
    SHELF_CASE,
    TABLE_CASE,
    ArmGeometry,
    elbow_from_swivel,
    generate_case,
    main,
    minimum_jerk,
    write_demos,
)

DEMOS = Path(__file__).resolve().parents[1] / "data" / "demos"
CASES = {"table": (16, 1.9, 2.1), "shelf": (21, 1.5, 2.0)}


def _files(case: str) -> list[Path]:
    return sorted((DEMOS / case).glob("*.c3d"))


@pytest.fixture(scope="module")
def arms():
    return {case: [read_arm_markers(p) for p in _files(case)] for case in CASES}


@pytest.mark.parametrize("case", CASES)
def test_counts_names_and_rate(case):
    n, _, _ = CASES[case]
    files = _files(case)
    assert [p.name for p in files] == [f"demo_{i:02d}.c3d" for i in range(1, n + 1)]
    for p in files:
        m = read_markers(p)
        assert m.rate == 50.0
        assert m.names == MARKER_NAMES
        assert p.stat().st_size < 16_000  # small files, they live in git


def test_files_are_in_mm():
    c = ezc3d.c3d(str(DEMOS / "table" / "demo_01.c3d"))
    assert c["parameters"]["POINT"]["UNITS"]["value"] == ["mm"]
    assert 400 < np.nanmax(np.abs(c["data"]["points"][:3])) < 700  # the hanging wrist


@pytest.mark.parametrize("case", CASES)
def test_completion_times(case):
    _, low, high = CASES[case]
    durations = [read_markers(p).duration for p in _files(case)]
    assert low - 1e-9 <= min(durations) and max(durations) <= high + 1e-9
    assert max(durations) - min(durations) > 0.05  # they differ, as human reaches do


@pytest.mark.parametrize("case", CASES)
def test_marker_map_resolves_without_gaps_left(arms, case):
    for arm in arms[case]:
        assert not np.isnan(arm.stacked()).any()


@pytest.mark.parametrize("case", CASES)
def test_segment_lengths_constant_within_noise(arms, case):
    for arm in arms[case]:
        upper = np.linalg.norm(arm.elbow - arm.shoulder, axis=1)
        fore = np.linalg.norm(arm.wrist - arm.elbow, axis=1)
        assert abs(upper.mean() - 0.30) < 0.002 and upper.std() < 0.002
        assert abs(fore.mean() - 0.27) < 0.002 and fore.std() < 0.002
        hand = np.linalg.norm((arm.thumb + arm.pinky) / 2 - arm.wrist, axis=1)
        assert abs(hand.mean() - 0.07) < 0.002 and hand.std() < 0.002


@pytest.mark.parametrize("case", CASES)
def test_same_rest_posture_and_shoulder_near_origin(arms, case):
    for arm in arms[case]:
        np.testing.assert_allclose(arm.wrist[0], [0.08, -0.02, -0.55], atol=0.004)
        assert np.abs(arm.shoulder).max() < 0.01
        # starts and ends at rest: the first and last 3 frames move less than the noise
        # allows (0.7 mm per sample), while mid-reach it moves ~1 cm per frame
        for ends in (arm.wrist[:3], arm.wrist[-3:]):
            assert np.ptp(ends, axis=0).max() < 0.005
        mid = arm.n_frames // 2
        assert np.linalg.norm(arm.wrist[mid + 1] - arm.wrist[mid - 1]) > 0.01


def test_table_targets(arms):
    targets = np.array([arm.wrist[-1] for arm in arms["table"]])
    assert np.all(np.abs(targets[:, 2] + 0.28) < 0.01)
    assert targets[:, 0].min() >= 0.275 and targets[:, 0].max() <= 0.46
    assert targets[:, 1].min() >= -0.325 and targets[:, 1].max() <= 0.02
    # part of the workspace, not all: nothing near its far corner (x 0.46, y -0.32)
    assert targets[:, 0].max() < 0.42 and targets[:, 1].min() > -0.25
    assert np.ptp(targets[:, 0]) > 0.06 and np.ptp(targets[:, 1]) > 0.12  # spread out
    assert np.linalg.norm(targets, axis=1).max() <= 0.535


def test_shelf_targets(arms):
    targets = np.array([arm.wrist[-1] for arm in arms["shelf"]])
    assert targets[:, 2].min() >= 0.25 and targets[:, 2].max() <= 0.40
    assert targets[:, 0].min() >= 0.245 and targets[:, 0].max() <= 0.42
    assert targets[:, 1].min() >= -0.45 and targets[:, 1].max() <= 0.25
    assert np.ptp(targets[:, 2]) > 0.07  # several shelf heights
    assert np.ptp(targets[:, 1]) > 0.25
    assert np.linalg.norm(targets, axis=1).max() <= 0.535


@pytest.mark.parametrize("case", CASES)
def test_elbow_below_or_behind_the_hand(arms, case):
    for arm in arms[case]:
        above_and_in_front = (arm.elbow[:, 2] > arm.wrist[:, 2] + 0.005) & (
            arm.elbow[:, 0] > arm.wrist[:, 0] + 0.005
        )
        assert not above_and_in_front.any()


def test_demos_have_a_few_short_interior_gaps():
    gaps = [g for case in CASES for p in _files(case) for g in find_gaps(read_markers(p))]
    assert 5 <= len(gaps) <= 3 * 37
    assert all(2 <= g.length <= 8 for g in gaps)
    assert not any(g.at_start or g.at_end for g in gaps)


def test_bundled_files_are_what_the_generator_writes(tmp_path):
    write_demos(tmp_path)
    assert (tmp_path / "manifest.csv").read_text() == (DEMOS / "manifest.csv").read_text()
    for case in CASES:
        for p in _files(case):
            fresh = read_markers(tmp_path / case / p.name)
            np.testing.assert_array_equal(fresh.positions, read_markers(p).positions)


def test_module_entry_point_rewrites_the_bundled_files_byte_for_byte(tmp_path):
    out = tmp_path / "demos"
    subprocess.run(
        [sys.executable, "-m", "pcaimit.synthetic", str(out)],
        check=True,
        capture_output=True,
        cwd=DEMOS.parents[1],
    )
    written = sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file())
    bundled = sorted(
        p.relative_to(DEMOS) for p in DEMOS.rglob("*") if p.is_file() and p.name != "README.md"
    )
    assert written == bundled and len(written) == 37 + 1
    for rel in written:
        assert (out / rel).read_bytes() == (DEMOS / rel).read_bytes(), rel


def test_command_line(tmp_path, capsys):
    main([str(tmp_path / "out"), "--seed", "7"])
    assert "wrote 37 synthetic demonstrations" in capsys.readouterr().out
    assert len(list((tmp_path / "out" / "shelf").glob("demo_*.c3d"))) == 21
    other = read_markers(tmp_path / "out" / "table" / "demo_01.c3d")
    assert not np.array_equal(other.positions, read_markers(_files("table")[0]).positions)


def test_readme_says_synthetic():
    text = (DEMOS / "README.md").read_text()
    assert "SYNTHETIC" in text and "not recordings of a person" in text
    assert "python -m pcaimit.synthetic data/demos" in text
    assert "x forward, y left, z up" in text


# --- the generator ---------------------------------------------------------------------


def test_generator_reproducible_for_a_seed():
    a = generate_case(TABLE_CASE, np.random.default_rng(5))
    b = generate_case(TABLE_CASE, np.random.default_rng(5))
    c = generate_case(TABLE_CASE, np.random.default_rng(6))
    assert len(a) == 16
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.markers.positions, y.markers.positions)
    assert any(
        x.markers.n_frames != z.markers.n_frames
        or not np.array_equal(x.markers.positions, z.markers.positions, equal_nan=True)
        for x, z in zip(a, c, strict=True)
    )


def test_noise_level_like_an_optical_system():
    demos = generate_case(SHELF_CASE, np.random.default_rng(1))
    residual = np.concatenate(
        [(d.markers.positions - d.truth.positions).reshape(-1) for d in demos]
    )
    sigma = np.nanstd(residual)
    assert 0.0005 <= sigma <= 0.001


def test_minimum_jerk_boundary_conditions():
    tau = np.linspace(0.0, 1.0, 1001)
    s = minimum_jerk(tau)
    assert s[0] == 0.0 and s[-1] == 1.0
    # zero velocity and acceleration at both ends: s(h) = O(h^3), 1 - s(1 - h) = O(h^3)
    # (a cubic smoothstep 3 tau^2 - 2 tau^3 would give 3 here)
    h = 1e-4
    assert minimum_jerk(np.array(h)) / h**2 < 1e-2
    assert (1.0 - minimum_jerk(np.array(1.0 - h))) / h**2 < 1e-2
    assert np.all(np.diff(s) > 0)
    ds = np.gradient(s, tau)
    assert ds.max() == pytest.approx(1.875, rel=1e-4)  # peak speed of the profile, at 1/2


def _elevation(s, e, w):
    """q_E of docs/method.md Section 3.1, written independently of the generator."""
    n = (w - s) / np.linalg.norm(w - s, axis=1, keepdims=True)
    down = np.array([0.0, 0.0, -1.0])
    u = down - (n @ down)[:, None] * n
    d = (e - s) - np.sum((e - s) * n, axis=1, keepdims=True) * n
    return np.arctan2(np.sum(n * np.cross(u, d), axis=1), np.sum(u * d, axis=1))


def test_elbow_from_swivel_geometry():
    rng = np.random.default_rng(2)
    shoulder = rng.normal(0, 0.01, (50, 3))
    wrist = shoulder + np.array([0.3, -0.1, -0.2]) + rng.normal(0, 0.05, (50, 3))
    swivel = rng.uniform(-1.5, 1.5, 50)
    elbow = elbow_from_swivel(shoulder, wrist, swivel, 0.30, 0.27)
    np.testing.assert_allclose(np.linalg.norm(elbow - shoulder, axis=1), 0.30, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(wrist - elbow, axis=1), 0.27, atol=1e-12)
    np.testing.assert_allclose(_elevation(shoulder, elbow, wrist), swivel, atol=1e-9)


def test_elbow_from_swivel_refuses_bad_input():
    s = np.zeros((1, 3))
    with pytest.raises(InvalidValueError, match="reach"):
        elbow_from_swivel(s, np.array([[0.6, 0.0, 0.0]]), np.zeros(1), 0.30, 0.27)
    with pytest.raises(InvalidValueError, match="vertical"):
        elbow_from_swivel(s, np.array([[0.0, 0.0, -0.5]]), np.zeros(1), 0.30, 0.27)


def test_demos_turn_the_elbow_outward():
    for case in (TABLE_CASE, SHELF_CASE):
        for d in generate_case(case, np.random.default_rng(3)):
            tr = d.truth
            q = _elevation(tr.marker("SHOULDER"), tr.marker("ELBOW"), tr.marker("WRIST"))
            np.testing.assert_allclose(q, d.swivel, atol=1e-9)
            assert abs(q[0]) < 1e-9  # rest: elbow lowest
            assert np.rad2deg(-q[-1]) >= case.end_swivel_deg[0] - 1e-9
            assert np.all(np.abs(np.diff(q)) < np.deg2rad(3.0))  # smooth at 50 Hz
            lowest = elbow_from_swivel(
                tr.marker("SHOULDER")[-1:], tr.marker("WRIST")[-1:], np.zeros(1), 0.30, 0.27
            )
            assert tr.marker("ELBOW")[-1, 1] < lowest[0, 1]  # outward = -y for the right arm


def test_arm_geometry_validation():
    with pytest.raises(InvalidValueError, match="out of reach"):
        ArmGeometry(rest_wrist=(0.0, 0.0, -0.6))
    assert DEFAULT_MARKER_MAP.labels == MARKER_NAMES

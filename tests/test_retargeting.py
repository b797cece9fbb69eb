"""Retargeting (Section 3.1, Appendix A Eq. A.1-A.4, Eq. 3.1): scaled model, per-frame
optimisation within the joint limits, time normalisation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import NO_LAB_FIXTURES, lab_fixture
from hypothesis import given, settings
from hypothesis import strategies as st

from pcaimit.errors import (
    DegenerateDataError,
    InvalidValueError,
    MarkerGapError,
    MarkerNotFoundError,
    PcaimitError,
    RetargetingError,
)
from pcaimit.mocap import (
    ARM_POINTS,
    PYOMECA_MARKER_MAP,
    ArmMarkers,
    MarkerSet,
    read_arm_markers,
    read_markers,
)
from pcaimit.retargeting import (
    PostureObjective,
    RetargetConfig,
    base_from_lab_axes,
    retarget,
    retarget_folder,
    scale_to_robot,
    segment_lengths,
)
from pcaimit.robot import Arm
from pcaimit.time_normalisation import resample

REPO = Path(__file__).resolve().parents[1]
DEMOS = REPO / "data" / "demos"
LAB_C3D = lab_fixture("markers_analogs.c3d")
NAMES = ("SHOULDER", "ELBOW", "WRIST", "THUMB", "PINKY")
EXACT = RetargetConfig(smoothing=None, tolerance=1e-12, cost_tolerance=0.0)


@pytest.fixture(scope="module")
def arm() -> Arm:
    return Arm.default()


def _joint_path(arm: Arm, goal, n_frames: int = 101) -> np.ndarray:
    """Minimum-jerk joint trajectory from the rest posture to ``goal``, (n_frames, 7)."""
    s = np.linspace(0.0, 1.0, n_frames)[:, None]
    ramp = 10 * s**3 - 15 * s**4 + 6 * s**5
    rest = np.asarray(arm.rest_posture)
    return rest + (np.asarray(goal) - rest) * ramp


def _robot_recording(arm: Arm, q: np.ndarray, source: str = "robot_fk.c3d") -> MarkerSet:
    """Markers at the robot's own forward kinematics (robot proportions)."""
    pts = arm.positions(q)
    stacked = np.stack([getattr(pts, p) for p in ARM_POINTS], axis=1)
    return MarkerSet(NAMES, stacked, 50.0, Path(source))


GOAL = (-0.9, -0.35, 0.3, -1.2, 0.4, -0.3, 0.5)


# ----------------------------------------------------------------------------- robot-made data
def test_recovers_joint_trajectory_of_the_robot(arm):
    q_true = _joint_path(arm, GOAL)
    demo = retarget(_robot_recording(arm, q_true), arm, config=EXACT)
    assert np.max(np.abs(demo.q_frames - q_true)) < 1e-6
    assert demo.residuals.wrist.max() < 1e-7
    assert demo.residuals.thumb.max() < 1e-7 and demo.residuals.pinky.max() < 1e-7
    assert demo.residuals.elbow.max() < 1e-6
    wrist = arm.positions(demo.q_frames).wrist
    assert np.max(np.linalg.norm(wrist - arm.positions(q_true).wrist, axis=1)) < 1e-4
    assert demo.scale_factors == pytest.approx(
        {"upper_arm": 1.0, "forearm": 1.0, "hand_length": 1.0, "hand_width": 1.0}, abs=1e-12
    )


def test_grid_is_eq_3_1_of_q_and_p_is_forward_kinematics(arm):
    q_true = _joint_path(arm, GOAL, n_frames=96)
    demo = retarget(_robot_recording(arm, q_true), arm, config=EXACT)
    assert demo.q.shape == (201, 7) and demo.p.shape == (201, 4)
    assert demo.dt == pytest.approx(4.0 / 200)
    assert demo.duration == pytest.approx(95 / 50.0)
    assert demo.rate == 50.0
    np.testing.assert_allclose(demo.q, resample(q_true, 201), atol=1e-6)
    np.testing.assert_allclose(demo.p, arm.augmented(demo.q), atol=1e-12)
    np.testing.assert_allclose(demo.q[[0, -1]], demo.q_frames[[0, -1]], atol=1e-12)
    own = retarget(
        _robot_recording(arm, q_true), arm, config=RetargetConfig(duration=None, n_steps=11)
    )
    assert own.dt == pytest.approx(own.duration / 10)


def test_smoothing_keeps_the_robot_motion(arm):
    q_true = _joint_path(arm, GOAL)
    demo = retarget(_robot_recording(arm, q_true), arm)  # default: 6 Hz smoothing spline
    wrist = arm.positions(demo.q_frames).wrist
    assert np.max(np.linalg.norm(wrist - arm.positions(q_true).wrist, axis=1)) < 1e-3


def test_joint_limits_are_never_violated(arm):
    # The elbow over-extends by 0.4 rad beyond its limit (0) and the shoulder roll beyond
    # its upper limit: the markers are reachable only outside the limits.
    goal = np.array([-0.5, 0.6, 0.2, 0.4, 0.3, 0.2, 0.1])
    q_true = _joint_path(arm, goal)
    assert (q_true > arm.upper).any()
    demo = retarget(_robot_recording(arm, q_true), arm, config=RetargetConfig(smoothing=None))
    for q in (demo.q_frames, demo.q):
        assert (q >= arm.lower).all() and (q <= arm.upper).all()
    on_limit = (demo.q_frames[-1] == arm.lower) | (demo.q_frames[-1] == arm.upper)
    assert on_limit.any()  # the optimum is held on a limit, not beyond it
    assert demo.residuals.cost[-1] > 1e-4  # the markers cannot be matched


def test_residual_check_can_fail(arm):
    q_true = _joint_path(arm, GOAL)
    rec = _robot_recording(arm, q_true)
    moved = np.array(rec.positions)
    moved[50, 2] += [0.0, 0.0, 0.03]  # the wrist marker 3 cm off in one frame
    demo = retarget(rec.with_positions(moved), arm, config=EXACT)
    assert demo.residuals.wrist[50] > 1e-3
    assert np.delete(demo.residuals.wrist, 50).max() < 1e-7


def test_warm_start_gives_continuous_q(arm):
    q_true = _joint_path(arm, GOAL)
    demo = retarget(_robot_recording(arm, q_true), arm, config=EXACT)
    steps = np.abs(np.diff(demo.q_frames, axis=0))
    assert steps.max() <= 1.01 * np.abs(np.diff(q_true, axis=0)).max() + 1e-9
    assert demo.residuals.iterations[1:].max() <= 12


# ----------------------------------------------------------------------------- Eq. A.1-A.4
def _random_target(arm: Arm, rng: np.random.Generator) -> np.ndarray:
    q = rng.uniform(arm.lower, arm.upper)
    pts = arm.positions(q)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    noise = rng.normal(scale=0.02, size=(3, 3))
    return np.vstack([np.stack([pts.wrist, pts.thumb, pts.pinky]) + noise, n])


def test_objective_jacobian_matches_finite_differences(arm, rng):
    objective = PostureObjective(arm, rng.uniform(0.5, 2.0, 9), 1.7)
    for _ in range(5):
        target = _random_target(arm, rng)
        q = rng.uniform(arm.lower + 0.1, arm.upper - 0.1)
        _, J = objective.residual(q, target)
        h = 1e-6
        fd = np.stack(
            [
                (
                    objective.residual(q + h * e, target)[0]
                    - objective.residual(q - h * e, target)[0]
                )
                / (2 * h)
                for e in np.eye(7)
            ],
            axis=1,
        )
        np.testing.assert_allclose(J, fd, atol=1e-8)
        wrong = J.copy()
        wrong[9:] *= -1.0  # a sign error in the elbow term would be caught
        assert not np.allclose(wrong, fd, atol=1e-8)


def test_eq_a3_is_the_squared_misalignment(arm, rng):
    objective = PostureObjective(arm, np.array([1.0, 1, 1, 0, 0, 0, 0, 0, 0]), 1.0)
    target = _random_target(arm, rng)
    q = rng.uniform(arm.lower, arm.upper)
    residual = objective.residual(q, target)
    r = residual.rho
    assert residual.jacobian.shape == (12, 7)
    pts = arm.positions(q)
    upper = pts.elbow - pts.shoulder
    n = target[3]
    eq_a3 = upper @ upper - (n @ upper) ** 2  # the thesis's two terms, the right way round
    angle = np.arccos(n @ upper / np.linalg.norm(upper))
    assert r[9:] @ r[9:] == pytest.approx(eq_a3, rel=1e-12)
    assert eq_a3 == pytest.approx((0.25 * np.sin(angle)) ** 2, rel=1e-9)
    assert objective.cost(q, target) == pytest.approx(
        np.sum((pts.wrist - target[0]) ** 2) + eq_a3, rel=1e-12
    )


# ----------------------------------------------------------------------------- scaled model
def test_scaled_model_sets_robot_lengths_and_keeps_directions(arm):
    human = read_arm_markers(DEMOS / "table" / "demo_03.c3d")
    scaled = scale_to_robot(human, arm).markers
    for (a, b), length in (
        (("shoulder", "elbow"), 0.25),
        (("elbow", "wrist"), 0.25),
    ):
        h = getattr(human, b) - getattr(human, a)
        r = getattr(scaled, b) - getattr(scaled, a)
        np.testing.assert_allclose(np.linalg.norm(r, axis=1), length, rtol=1e-12)
        cos = np.sum(h * r, axis=1) / np.linalg.norm(h, axis=1) / np.linalg.norm(r, axis=1)
        np.testing.assert_allclose(cos, 1.0, atol=1e-12)
    np.testing.assert_allclose(scaled.shoulder, 0.0, atol=1e-15)
    hand_h = 0.5 * (human.thumb + human.pinky) - human.wrist
    hand_r = 0.5 * (scaled.thumb + scaled.pinky) - scaled.wrist
    ratio = 0.07 / segment_lengths(human).hand_length
    np.testing.assert_allclose(hand_r, ratio * hand_h, atol=1e-12)
    np.testing.assert_allclose(np.median(np.linalg.norm(hand_r, axis=1)), 0.07, rtol=1e-9)
    width = np.linalg.norm(scaled.thumb - scaled.pinky, axis=1)
    np.testing.assert_allclose(np.median(width), 0.08, rtol=1e-9)


def test_scaled_model_undoes_a_differently_proportioned_robot(arm, rng):
    q = _joint_path(arm, GOAL, n_frames=20)
    pts = arm.positions(q)
    s, e, w = pts.wrist * 0, pts.elbow, pts.wrist
    e2 = s + 1.2 * (e - s) + 0.3  # longer upper arm, and the lab origin elsewhere
    w2 = e2 + 1.1 * (w - e)
    thumb2 = w2 + 0.9 * (pts.thumb - w)
    pinky2 = w2 + 0.9 * (pts.pinky - w)
    human = ArmMarkers(s + 0.3, e2, w2, thumb2, pinky2, rate=50.0, source=Path("h.c3d"))
    model = scale_to_robot(human, arm, scale_hand_width=False)
    for p in ARM_POINTS:
        np.testing.assert_allclose(getattr(model.markers, p), getattr(pts, p), atol=1e-12)
    assert model.factors == pytest.approx(
        {"upper_arm": 1 / 1.2, "forearm": 1 / 1.1, "hand_length": 1 / 0.9, "hand_width": 1 / 0.9}
    )


@settings(max_examples=25, deadline=None)
@given(
    factors=st.tuples(*[st.floats(0.6, 1.6)] * 3),
    offset=st.tuples(*[st.floats(-2.0, 2.0)] * 3),
    seed=st.integers(0, 2**31),
)
def test_scaled_model_property(factors, offset, seed):
    arm = Arm.default()
    rng = np.random.default_rng(seed)
    q = rng.uniform(arm.lower, arm.upper, size=(6, 7))
    pts = arm.positions(q)
    k_upper, k_fore, k_hand = factors
    s = np.zeros_like(pts.wrist) + offset
    e = s + k_upper * pts.elbow
    w = e + k_fore * (pts.wrist - pts.elbow)
    human = ArmMarkers(
        s,
        e,
        w,
        w + k_hand * (pts.thumb - pts.wrist),
        w + k_hand * (pts.pinky - pts.wrist),
        rate=50.0,
        source=Path("p.c3d"),
    )
    model = scale_to_robot(human, arm)
    for p in ARM_POINTS:
        np.testing.assert_allclose(getattr(model.markers, p), getattr(pts, p), atol=1e-12)


def test_base_from_lab_rotates_the_lab_axes(arm):
    R = base_from_lab_axes([-1.0, 0.0, 0.2])  # the subject faces -x in the lab
    np.testing.assert_allclose(R, np.diag([-1.0, -1.0, 1.0]), atol=1e-15)
    q_true = _joint_path(arm, GOAL)
    rec = _robot_recording(arm, q_true)
    lab = rec.with_positions(rec.positions @ R)  # x_lab = R^T x_base
    demo = retarget(lab, arm, config=RetargetConfig(smoothing=None, base_from_lab=R.tolist()))
    assert demo.residuals.wrist.max() < 1e-6
    with pytest.raises(InvalidValueError, match="rotation matrix"):
        RetargetConfig(base_from_lab=2 * np.eye(3))


# ----------------------------------------------------------------------------- bundled demos
@pytest.fixture(scope="module")
def bundled(arm):
    return {case: retarget_folder(DEMOS / case, arm) for case in ("table", "shelf")}


def test_bundled_demos_retarget_within_limits(bundled, arm):
    assert [len(bundled["table"]), len(bundled["shelf"])] == [16, 21]
    assert [d.source.name for d in bundled["shelf"]] == [f"demo_{i:02d}.c3d" for i in range(1, 22)]
    for demos in bundled.values():
        for d in demos:
            assert d.residuals.wrist.mean() <= 5e-3, d.source
            for q in (d.q_frames, d.q):
                assert (q >= arm.lower).all() and (q <= arm.upper).all(), d.source
            # warm start: no jump to another branch between frames (< 0.2 rad per 20 ms)
            assert np.abs(np.diff(d.q_frames, axis=0)).max() < 0.2, d.source
            assert np.all(np.isfinite(d.p))
            assert d.scale_factors["upper_arm"] == pytest.approx(0.25 / 0.30, rel=0.01)
            assert d.scale_factors["forearm"] == pytest.approx(0.25 / 0.27, rel=0.01)


def test_bundled_demos_share_their_start_posture(bundled):
    starts = np.array([d.q_frames[0] for demos in bundled.values() for d in demos])
    spread = np.ptp(starts, axis=0)  # marker noise at the first frame, not a branch change
    assert spread[:4].max() < 0.05 and spread.max() < 0.1


# ----------------------------------------------------------------------------- errors
def test_missing_marker_names_the_file(arm):
    rec = read_markers(DEMOS / "table" / "demo_01.c3d")
    without = rec.select(["SHOULDER", "ELBOW", "WRIST", "THUMB"])
    with pytest.raises(MarkerNotFoundError, match=r"demo_01\.c3d.*'PINKY'"):
        retarget(without, arm)


def test_long_gap_names_file_marker_and_frames(arm):
    rec = read_markers(DEMOS / "table" / "demo_01.c3d")
    pos = np.array(rec.positions)
    pos[30:45, 2] = np.nan
    with pytest.raises(MarkerGapError, match=r"demo_01\.c3d: marker 'WRIST' .*frames 30-44"):
        retarget(rec.with_positions(pos), arm)
    assert retarget(rec.with_positions(pos), arm, config=RetargetConfig(max_gap=15))


def test_degenerate_segment_names_file_and_frame(arm):
    rec = _robot_recording(arm, _joint_path(arm, GOAL), source="bad.c3d")
    pos = np.array(rec.positions)
    pos[7, 1] = pos[7, 0]  # elbow marker on the shoulder marker
    with pytest.raises(DegenerateDataError, match=r"bad\.c3d: frame 7: the upper arm"):
        retarget(rec.with_positions(pos), arm, config=RetargetConfig(smoothing=None))


def test_failed_optimisation_names_file_and_frame(arm):
    q_back = _joint_path(arm, GOAL)[::-1]  # the first frame is far from the rest posture
    rec = _robot_recording(arm, q_back, source="slow.c3d")
    with pytest.raises(RetargetingError, match=r"slow\.c3d: frame 0 \(t = 0\.00 s\).*1 iter"):
        retarget(rec, arm, config=RetargetConfig(smoothing=None, iterations=1))
    assert issubclass(RetargetingError, PcaimitError)


def test_unfilled_arm_markers_are_refused(arm):
    pts = read_arm_markers(DEMOS / "table" / "demo_02.c3d")
    wrist = np.array(pts.wrist)
    wrist[5] = np.nan
    bad = ArmMarkers(pts.shoulder, pts.elbow, wrist, pts.thumb, pts.pinky, 50.0, pts.source)
    with pytest.raises(RetargetingError, match=r"demo_02\.c3d: ArmMarkers hold NaN"):
        retarget(bad, arm)
    d1 = retarget(pts, arm)
    d2 = retarget(read_markers(DEMOS / "table" / "demo_02.c3d"), arm)
    np.testing.assert_allclose(d1.q, d2.q, atol=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"weights": (1.0,) * 8}, "expected 9 finite weights"),
        ({"weights": (-1.0,) + (1.0,) * 8}, "expected 9 finite weights"),
        ({"weights": (0.0,) * 3 + (1.0,) * 6}, "wrist weights"),
        ({"elbow_weight": np.nan}, "W10"),
        ({"max_gap": -1}, "max_gap: expected an integer >= 0"),
        ({"n_steps": 2}, "n_steps: expected an integer >= 3"),
        ({"iterations": 0}, "iterations"),
        ({"smoothing": -6.0}, "cut-off"),
        ({"smoothing": "loess"}, "cut-off"),
        ({"duration": 0.0}, "duration"),
        ({"tolerance": 0.0}, "tolerance"),
        ({"cost_tolerance": 1.0}, "cost_tolerance"),
    ],
)
def test_config_is_validated(kwargs, message):
    with pytest.raises(InvalidValueError, match=message):
        RetargetConfig(**kwargs)


def test_folder_without_files_is_an_error(arm, tmp_path):
    with pytest.raises(RetargetingError, match="no files matching"):
        retarget_folder(tmp_path, arm)


# ----------------------------------------------------------------------------- real lab file
@pytest.mark.skipif(not LAB_C3D.is_file(), reason=NO_LAB_FIXTURES)
def test_real_lab_recording_retargets(arm):
    rec = read_markers(LAB_C3D)
    forward = np.nanmean(rec.marker("Daphnee:STER") - rec.marker("Daphnee:T1"), axis=0)
    config = RetargetConfig(max_gap=14, base_from_lab=base_from_lab_axes(forward))
    demo = retarget(rec, arm, marker_map=PYOMECA_MARKER_MAP, config=config)
    r = demo.residuals
    for values in (r.wrist, r.thumb, r.pinky, r.elbow):
        assert values.shape == (580,) and np.all(np.isfinite(values))
    assert r.wrist.mean() < 0.01  # subject proportions differ; the scaled model absorbs it
    assert (demo.q >= arm.lower).all() and (demo.q <= arm.upper).all()
    assert demo.scale_factors["hand_width"] > 1.5  # a narrow human hand, a wide robot one

"""Geometric inverse kinematics: round trips, limits, continuity, unreachable targets."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pcaimit.errors import ShapeError, UnreachableTargetError
from pcaimit.robot import Arm


@pytest.fixture(scope="module")
def arm() -> Arm:
    return Arm.default()


def wrapped(a: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * a))


def assert_same_p(p: np.ndarray, expected: np.ndarray, tol: float = 1e-9) -> None:
    np.testing.assert_allclose(p[..., :3], expected[..., :3], atol=tol, rtol=0.0)
    np.testing.assert_allclose(wrapped(p[..., 3] - expected[..., 3]), 0.0, atol=tol)


def random_targets(arm: Arm, rng: np.random.Generator, n: int) -> np.ndarray:
    """Reachable targets spread over the reach: forward kinematics of random postures."""
    q = rng.uniform(arm.lower, arm.upper, size=(n, 7))
    return arm.augmented(q)


def test_round_trip_random_targets(arm: Arm) -> None:
    rng = np.random.default_rng(20261213)
    p = random_targets(arm, rng, 5000)
    r = np.linalg.norm(p[:, :3], axis=1)
    # the sample does cover the reach, from the folded elbow to the straight arm
    assert r.min() < arm.reach.r_min + 0.02 and r.max() > arm.reach.r_max - 0.01
    assert arm.reach == (arm.reach.r_min, arm.reach.r_max) and arm.reach.r_min < arm.reach.r_max
    q = arm.ik(p, continuous=False)
    assert_same_p(arm.augmented(q), p)


def test_round_trip_grid_of_unseen_targets(arm: Arm) -> None:
    # a grid in the workspace in front of the robot, q_E from -1 to 1 rad
    x, y, z, q_e = np.meshgrid(
        np.linspace(0.1, 0.45, 8),
        np.linspace(-0.4, 0.2, 7),
        np.linspace(-0.45, 0.3, 8),
        np.linspace(-1.0, 1.0, 5),
        indexing="ij",
    )
    p = np.stack([x, y, z, q_e], axis=-1).reshape(-1, 4)
    ok = arm.reachable(p, continuous=False)
    assert 0.2 < ok.mean() < 1.0  # a real mix of reachable and unreachable targets
    q = arm.ik(p[ok], continuous=False)
    assert_same_p(arm.augmented(q), p[ok])


def test_ik_within_joint_limits(arm: Arm) -> None:
    rng = np.random.default_rng(7)
    p = random_targets(arm, rng, 3000)
    q = arm.ik(p, continuous=False)
    assert np.all(q >= arm.lower) and np.all(q <= arm.upper)
    # targets at the limits themselves (every joint at a bound)
    corners = np.where(rng.random((500, 7)) < 0.5, arm.lower, arm.upper)
    q = arm.ik(arm.augmented(corners), continuous=False)
    assert np.all(q >= arm.lower) and np.all(q <= arm.upper)


def test_wrist_joints_held_at_rest(arm: Arm) -> None:
    rng = np.random.default_rng(8)
    q = arm.ik(random_targets(arm, rng, 100), continuous=False)
    np.testing.assert_array_equal(q[:, 4:], np.broadcast_to(arm.rest_posture[4:], (100, 3)))


def test_round_trip_at_degenerate_postures(arm: Arm) -> None:
    beta = np.deg2rad(50.0)
    q = np.array(
        [
            [beta / 2, 0.0, 0.0, -beta, 0.0, 0.0, 0.0],  # wrist straight below the shoulder
            [0.0, -beta / 2, np.pi / 2, -beta, 0.0, 0.0, 0.0],  # same, elbow sideways
            [-np.pi / 2, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0],  # straight arm forward
            [-np.pi, 0.0, 0.0, -beta, 0.0, 0.0, 0.0],  # arm up: wrist above the shoulder
            [-0.4, np.deg2rad(-90.0), 0.2, -0.8, 0.0, 0.0, 0.0],  # gimbal lock (roll -90 deg)
            [-np.pi / 2, 0.0, 0.0, arm.lower[3], 0.0, 0.0, 0.0],  # elbow fully bent
        ]
    )
    p = arm.augmented(q)
    assert np.all(np.isfinite(p))
    q_back = arm.ik(p, continuous=False)
    assert_same_p(arm.augmented(q_back), p)


def test_ik_recovers_the_trajectory_and_is_continuous(arm: Arm) -> None:
    # a reaching motion from the rest posture, forward and up, then to the side
    t = np.linspace(0.0, 1.0, 201)[:, None]
    goal = np.array([-1.4, -0.6, 0.5, -1.2, 0.0, 0.0, 0.0])
    s = 3 * t**2 - 2 * t**3
    q_true = arm.rest_posture + s * (goal - arm.rest_posture)
    q = arm.ik(arm.augmented(q_true))
    np.testing.assert_allclose(q, q_true, atol=1e-9)
    assert np.abs(np.diff(q, axis=0)).max() < 0.05


def test_continuity_through_gimbal_lock(arm: Arm) -> None:
    # shoulder roll passes -90 deg, where shoulder pitch and yaw axes align
    t = np.linspace(0.0, 1.0, 101)[:, None]
    start = np.array([-0.5, -1.3, 0.1, -0.7, 0.0, 0.0, 0.0])
    q_true = start + t * np.array([0.4, -0.34, 0.3, 0.0, 0.0, 0.0, 0.0])
    assert q_true[:, 1].min() < -np.pi / 2 < q_true[:, 1].max()
    p = arm.augmented(q_true)
    q = arm.ik(p, q_ref=q_true[0])
    assert_same_p(arm.augmented(q), p)
    # no jump bigger than the motion itself allows away from the singular frame
    jumps = np.abs(np.diff(q, axis=0)).max(axis=1)
    assert np.sort(jumps)[-3] < 0.05


def test_batch_of_trajectories_shape(arm: Arm) -> None:
    rng = np.random.default_rng(9)
    q_true = rng.uniform(arm.lower, arm.upper, size=(3, 5, 7))
    p = arm.augmented(q_true)
    q = arm.ik(p, continuous=False)
    assert q.shape == (3, 5, 7)
    assert_same_p(arm.augmented(q), p)
    assert arm.ik(p[0, 0]).shape == (7,)


def test_per_frame_reference(arm: Arm) -> None:
    rng = np.random.default_rng(10)
    q_true = rng.uniform(arm.lower, arm.upper, size=(50, 7))
    q_true[:, 4:] = arm.rest_posture[4:]
    q = arm.ik(arm.augmented(q_true), q_ref=q_true)
    # with the true posture as reference, ik returns it (the branch nearest to it)
    np.testing.assert_allclose(q, q_true, atol=1e-8)


def test_round_trip_check_can_fail(arm: Arm) -> None:
    rng = np.random.default_rng(11)
    p = random_targets(arm, rng, 20)
    perturbed = p.copy()
    perturbed[:, 3] += 1e-6
    q = arm.ik(perturbed, continuous=False)
    with pytest.raises(AssertionError):
        assert_same_p(arm.augmented(q), p)


def test_too_far_message(arm: Arm) -> None:
    with pytest.raises(UnreachableTargetError) as info:
        arm.ik([0.6, 0.0, 0.0, 0.0])
    assert str(info.value) == (
        "ik: the target (p = [0.6000, 0.0000, 0.0000, 0.0000]) is unreachable: too far "
        "(shoulder-wrist distance 0.6000 m > reach 0.5000 m); 1 of 1 target(s) unreachable"
    )


def test_too_close_message_names_frame(arm: Arm) -> None:
    p = np.array([[0.3, 0.0, -0.2, 0.0], [0.3, 0.0, -0.2, 0.0], [0.05, 0.0, -0.05, 0.0]])
    with pytest.raises(UnreachableTargetError) as info:
        arm.ik(p)
    assert str(info.value) == (
        "ik: frame 2 (p = [0.0500, 0.0000, -0.0500, 0.0000]) is unreachable: too close "
        "(shoulder-wrist distance 0.0707 m < 0.1913 m); 1 of 3 target(s) unreachable"
    )


def test_joint_limit_message(arm: Arm) -> None:
    with pytest.raises(UnreachableTargetError) as info:
        arm.ik([0.3, 0.2, -0.2, 2.5])
    assert str(info.value) == (
        "ik: the target (p = [0.3000, 0.2000, -0.2000, 2.5000]) is unreachable: joint limit "
        "of 'r_shoulder_pitch' (needs 1.5770 rad, range [-3.1416, 1.0472] rad); "
        "1 of 1 target(s) unreachable"
    )


def test_reachable_mask_does_not_raise(arm: Arm) -> None:
    p = np.array([[0.3, 0.0, -0.2, 0.0], [0.6, 0.0, 0.0, 0.0], [0.05, 0.0, -0.05, 0.0]])
    np.testing.assert_array_equal(arm.reachable(p), [True, False, False])
    with pytest.raises(UnreachableTargetError, match=r"frame \(0, 1\) .* 4 of 6 target"):
        arm.ik(p[None].repeat(2, axis=0))


def test_bad_shapes(arm: Arm) -> None:
    with pytest.raises(ShapeError, match=r"p: expected shape \(\.\.\., 4\), got \(3,\)"):
        arm.ik([0.3, 0.0, -0.2])
    with pytest.raises(ShapeError, match="q_ref"):
        arm.ik(np.tile([0.3, 0.0, -0.2, 0.0], (5, 1)), q_ref=np.zeros((4, 7)))


def test_continuity_through_straight_arm(arm: Arm) -> None:
    # the elbow straightens completely at t = 0.5 and bends again (q_E uses its fallback)
    s = np.linspace(0.0, 1.0, 101)
    q_true = np.zeros((101, 7))
    q_true[:, 0] = -1.0 + 0.5 * s
    q_true[:, 1] = -0.3
    q_true[:, 2] = 0.4 - 0.6 * s
    q_true[:, 3] = -0.6 * np.abs(2 * s - 1)
    p = arm.augmented(q_true)
    assert np.abs(np.diff(p[:, 3])).max() < 0.01  # q_E itself has no jump
    q = arm.ik(p)
    np.testing.assert_allclose(q, q_true, atol=1e-9)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7))
def test_round_trip_property(unit: list[float]) -> None:
    arm = _ARM
    q = arm.lower + np.asarray(unit) * (arm.upper - arm.lower)
    p = arm.augmented(q)
    assert_same_p(arm.augmented(arm.ik(p)), p)


_ARM = Arm.default()


def test_ik_or_none_is_ik_without_the_error(arm: Arm) -> None:
    rng = np.random.default_rng(5)
    p = random_targets(arm, rng, 50)
    np.testing.assert_array_equal(arm.ik_or_none(p, continuous=False), arm.ik(p, continuous=False))
    far = p.copy()
    far[7, :3] *= 10.0  # one target beyond the reach
    assert arm.ik_or_none(far, continuous=False) is None
    with pytest.raises(UnreachableTargetError):
        arm.ik(far, continuous=False)

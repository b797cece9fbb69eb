"""dp/dq of the augmented position and dq/dp of the inverse kinematics (used by Eq. 3.5)."""

from __future__ import annotations

import numpy as np
import pytest

from pcaimit import UnreachableTargetError
from pcaimit.robot import Arm
from pcaimit.robot.augmented_jacobian import augmented_jacobian, inverse_augmented_jacobian


@pytest.fixture(scope="module")
def arm():
    return Arm.default()


@pytest.fixture(scope="module")
def trajectory(arm):
    q = np.tile(arm.rest_posture, (31, 1))
    q[:, 0] = np.linspace(0.0, -1.2, 31)
    q[:, 1] = np.linspace(0.0, -0.3, 31)
    q[:, 2] = 0.2
    q[:, 3] = np.linspace(-0.44, -1.2, 31)
    return q


def test_augmented_jacobian_matches_differences_of_the_forward_map(arm, trajectory):
    J = augmented_jacobian(arm, trajectory)
    assert J.shape == (31, 4, 7)
    h = 1e-6
    for j in range(7):
        dq = np.zeros(7)
        dq[j] = h
        fd = (arm.augmented(trajectory + dq) - arm.augmented(trajectory - dq)) / (2 * h)
        np.testing.assert_allclose(J[:, :, j], fd, atol=1e-7)
    # the wrist joints do not move the wrist centre nor the elbow
    np.testing.assert_allclose(J[:, :, 4:], 0.0, atol=1e-7)


def test_inverse_jacobian_is_the_derivative_of_the_inverse_kinematics(arm, trajectory):
    p = arm.augmented(trajectory)
    Jinv = inverse_augmented_jacobian(arm, trajectory)
    h = 1e-6
    for k in range(4):
        dp = np.zeros(4)
        dp[k] = h
        fd = (arm.ik(p + dp) - arm.ik(p - dp)) / (2 * h)
        np.testing.assert_allclose(Jinv[:, :, k], fd, atol=1e-6)
    # a wrong inverse would not give the identity
    J = augmented_jacobian(arm, trajectory)[:, :, :4]
    np.testing.assert_allclose(
        J @ Jinv[:, :4, :], np.broadcast_to(np.eye(4), (31, 4, 4)), atol=1e-9
    )


def test_straight_arm_is_reported(arm):
    q = np.zeros((3, 7))
    q[1] = arm.rest_posture  # a bent arm in the middle: only frames 0 and 2 are singular
    with pytest.raises(UnreachableTargetError) as info:
        inverse_augmented_jacobian(arm, q)
    err = info.value
    assert err.frames == (0, 2) and err.n_targets == 3 and err.source == "augmented Jacobian"
    assert str(err).startswith(
        "augmented Jacobian: frame 0 is unreachable: the augmented position is singular"
    )
    assert str(err).endswith("; 2 of 3 target(s) unreachable")


def test_screw_jacobian_equals_pinocchio_frame_jacobian(arm, trajectory):
    geo = arm.geometry
    pose = geo.pose(trajectory, 7)
    for point in ("elbow", "wrist", "thumb", "pinky"):
        np.testing.assert_allclose(
            geo.point_jacobian(pose, point), arm.jacobian(trajectory, point), atol=1e-12
        )


def test_closed_form_elevation_gradient_equals_its_finite_difference_fallback(arm, trajectory):
    from pcaimit.robot.elbow_elevation import elbow_elevation_gradient

    pts = arm.positions(trajectory)
    exact = elbow_elevation_gradient(pts.shoulder, pts.elbow, pts.wrist, 1e-7)
    numeric = elbow_elevation_gradient(pts.shoulder, pts.elbow, pts.wrist, 1e-7, numeric=True)
    for a, b in zip(exact, numeric, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-6)

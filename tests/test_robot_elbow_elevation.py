"""Elbow elevation angle q_E (docs/method.md) against hand-built configurations."""

from __future__ import annotations

import numpy as np
import pytest

from pcaimit.robot import Arm, elbow_elevation
from pcaimit.robot.elbow_elevation import elbow_direction

L = 0.25  # HRP-2-like upper arm and forearm [m]
BETA = np.deg2rad(50.0)  # elbow flexion used in the hand-built postures


@pytest.fixture(scope="module")
def arm() -> Arm:
    return Arm.default()


def test_points_hand_built() -> None:
    s = np.zeros(3)
    w = np.array([0.4, 0.0, 0.0])  # reaching forward, n = +x
    # elbow below the line: hanging lowest
    assert elbow_elevation(s, np.array([0.2, 0.0, -0.1]), w) == pytest.approx(0.0, abs=1e-15)
    # elbow out to the right side (-y): -pi/2; towards the body (+y): +pi/2
    assert elbow_elevation(s, np.array([0.2, -0.1, 0.0]), w) == pytest.approx(-np.pi / 2)
    assert elbow_elevation(s, np.array([0.2, 0.1, 0.0]), w) == pytest.approx(np.pi / 2)
    # elbow above the line: pi
    assert abs(elbow_elevation(s, np.array([0.2, 0.0, 0.1]), w)) == pytest.approx(np.pi)
    # 45 deg from lowest towards the right side
    assert elbow_elevation(s, np.array([0.2, -0.1, -0.1]), w) == pytest.approx(-np.pi / 4)


def test_invariant_under_rotation_about_vertical_and_translation() -> None:
    rng = np.random.default_rng(3)
    s, e, w = rng.normal(size=(3, 50, 3))
    base = elbow_elevation(s, e, w)
    angle = 0.7
    c, si = np.cos(angle), np.sin(angle)
    rz = np.array([[c, -si, 0.0], [si, c, 0.0], [0.0, 0.0, 1.0]])
    shift = np.array([0.3, -1.0, 2.0])
    moved = elbow_elevation(s @ rz.T + shift, e @ rz.T + shift, w @ rz.T + shift)
    np.testing.assert_allclose(moved, base, atol=1e-12)


def test_elbow_direction_inverts_definition() -> None:
    rng = np.random.default_rng(4)
    n = rng.normal(size=(200, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    q_e = rng.uniform(-np.pi, np.pi, size=200)
    d = elbow_direction(n, q_e)
    got = elbow_elevation(np.zeros(3), 0.1 * n + 0.05 * d, 0.3 * n)
    np.testing.assert_allclose(np.angle(np.exp(1j * (got - q_e))), 0.0, atol=1e-12)


def test_rest_posture_is_zero(arm: Arm) -> None:
    assert arm.augmented(arm.rest_posture)[3] == pytest.approx(0.0, abs=1e-15)


def test_arm_forward_elbow_lowest_and_sideways(arm: Arm) -> None:
    # upper arm forward (pitch -90 deg), forearm bent 50 deg: up (yaw 0), left/right (yaw +-90)
    q = np.zeros((3, 7))
    q[:, 0] = -np.pi / 2
    q[:, 3] = -BETA
    q[1, 2] = np.pi / 2
    q[2, 2] = -np.pi / 2
    q_e = arm.elbow_elevation(q)
    # forearm points up: the elbow is the lowest point -> 0
    assert q_e[0] == pytest.approx(0.0, abs=1e-12)
    # forearm towards the body (+y): elbow out to the right of the line -> -pi/2
    assert q_e[1] == pytest.approx(-np.pi / 2, abs=1e-12)
    # forearm away from the body (-y): elbow on the body side -> +pi/2
    assert q_e[2] == pytest.approx(np.pi / 2, abs=1e-12)


def test_vertical_line_fallback(arm: Arm) -> None:
    # wrist straight below the shoulder: n = -z, u undefined -> u := -x (backward)
    behind = np.array([BETA / 2, 0.0, 0.0, -BETA, 0.0, 0.0, 0.0])  # elbow behind the line
    sideways = np.array([0.0, -BETA / 2, np.pi / 2, -BETA, 0.0, 0.0, 0.0])  # elbow at right
    p = arm.augmented(np.stack([behind, sideways]))
    np.testing.assert_allclose(p[:, :2], 0.0, atol=1e-15)
    np.testing.assert_allclose(p[:, 2], -2 * L * np.cos(BETA / 2), atol=1e-15)
    assert p[0, 3] == pytest.approx(0.0, abs=1e-12)
    assert p[1, 3] == pytest.approx(-np.pi / 2, abs=1e-12)


def test_vertical_fallback_is_limit_from_the_front(arm: Arm) -> None:
    # approaching the vertical from the front gives the fallback value continuously
    eps = np.array([1e-3, 1e-5, 1e-7, 0.0])
    q = np.zeros((4, 7))
    q[:, 0] = BETA / 2 - eps
    q[:, 3] = -BETA
    q_e = arm.elbow_elevation(q)
    np.testing.assert_allclose(q_e, 0.0, atol=1e-12)


def test_straight_arm_fallback_is_continuous(arm: Arm) -> None:
    # straightening the arm with the elbow out to the side keeps q_E (no jump to 0, no NaN)
    bend = np.array([-0.3, -1e-4, -1e-8, -1e-12, 0.0])
    q = np.zeros((5, 7))
    q[:, 0] = -np.pi / 2
    q[:, 2] = np.pi / 2
    q[:, 3] = bend
    q_e = arm.elbow_elevation(q)
    assert np.all(np.isfinite(q_e))
    np.testing.assert_allclose(q_e, -np.pi / 2, atol=1e-6)


def test_straight_arm_without_bend_direction_is_zero() -> None:
    s = np.zeros(3)
    assert elbow_elevation(s, np.array([0.25, 0.0, 0.0]), np.array([0.5, 0.0, 0.0])) == 0.0


def test_check_can_fail(arm: Arm) -> None:
    # a wrongly signed convention would be caught: the sideways posture is not +pi/2
    q = np.zeros(7)
    q[0], q[2], q[3] = -np.pi / 2, np.pi / 2, -BETA
    assert arm.elbow_elevation(q) != pytest.approx(np.pi / 2, abs=1e-3)

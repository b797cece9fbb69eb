"""Inverse dynamics (Eq. 3.3) and the torque cost (Eq. 3.4) with its gradient."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pcaimit.derivative import derivative, second_derivative
from pcaimit.errors import InvalidValueError, ShapeError
from pcaimit.robot import Arm, TorqueCost
from pcaimit.robot.inverse_dynamics import derivative_matrix, joint_torques
from pcaimit.robot.torque_cost import torque_cost_gradient

# two-link planar arm in the x-y plane, joints about z, gravity along -y
M1, M2, L1, LC1, LC2, I1, I2, G = 1.3, 0.8, 0.4, 0.18, 0.15, 0.021, 0.012, 9.81
TWO_LINK_URDF = f"""<?xml version="1.0"?>
<robot name="two_link">
  <link name="base"/>
  <link name="link1">
    <inertial><origin xyz="{LC1} 0 0"/><mass value="{M1}"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="{I1}"/></inertial>
  </link>
  <link name="link2">
    <inertial><origin xyz="{LC2} 0 0"/><mass value="{M2}"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="{I2}"/></inertial>
  </link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="10"/></joint>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/>
    <origin xyz="{L1} 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="10"/></joint>
</robot>
"""


def two_link_closed_form(
    q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, m2: float = M2
) -> np.ndarray:
    """tau = M(q) qdd + C(q, qd) qd + g(q) of the planar two-link arm (textbook form)."""
    c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    c1, c12 = np.cos(q[:, 0]), np.cos(q[:, 0] + q[:, 1])
    m11 = M1 * LC1**2 + I1 + m2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2) + I2
    m12 = m2 * (LC2**2 + L1 * LC2 * c2) + I2
    m22 = m2 * LC2**2 + I2
    h = m2 * L1 * LC2 * s2
    tau1 = m11 * qdd[:, 0] + m12 * qdd[:, 1] - h * (2 * qd[:, 0] * qd[:, 1] + qd[:, 1] ** 2)
    tau2 = m12 * qdd[:, 0] + m22 * qdd[:, 1] + h * qd[:, 0] ** 2
    tau1 += (M1 * LC1 + m2 * L1) * G * c1 + m2 * LC2 * G * c12
    tau2 += m2 * LC2 * G * c12
    return np.stack([tau1, tau2], axis=1)


@pytest.fixture(scope="module")
def arm() -> Arm:
    return Arm.default()


@pytest.fixture(scope="module")
def two_link() -> pin.Model:
    model = pin.buildModelFromXML(TWO_LINK_URDF)
    model.gravity = pin.Motion(np.array([0.0, -G, 0.0, 0.0, 0.0, 0.0]))
    return model


def reaching(arm: Arm, n_steps: int = 201) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n_steps)[:, None]
    goal = np.array([-1.2, -0.3, 0.4, -1.3, 0.2, -0.1, 0.3])
    return arm.rest_posture + (3 * t**2 - 2 * t**3) * (goal - arm.rest_posture)


def test_two_link_against_closed_form(two_link: pin.Model) -> None:
    dt = 0.01
    t = np.arange(120)[:, None] * dt
    q = np.hstack([0.8 * np.sin(2.0 * t) - 0.3, 1.1 * np.cos(1.3 * t)])
    tau = joint_torques(two_link, two_link.createData(), np.ascontiguousarray(q), dt)
    expected = two_link_closed_form(q, derivative(q, dt, axis=0), second_derivative(q, dt, axis=0))
    np.testing.assert_allclose(tau, expected, rtol=1e-10, atol=1e-10)
    # the check has teeth: a 1 % heavier second link is detected
    wrong = two_link_closed_form(
        q, derivative(q, dt, axis=0), second_derivative(q, dt, axis=0), m2=1.01 * M2
    )
    assert np.abs(wrong - tau).max() > 1e-3


def test_torques_use_the_package_derivative(arm: Arm) -> None:
    q = reaching(arm, 51)
    dt = 0.02
    tau = arm.torques(q, dt)
    v, a = derivative(q, dt, axis=0), second_derivative(q, dt, axis=0)
    data = arm.model.createData()
    expected = np.array([pin.rnea(arm.model, data, q[i], v[i], a[i]) for i in range(len(q))])
    np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-12)


def test_static_torques_equal_gravity(arm: Arm) -> None:
    rng = np.random.default_rng(5)
    q_static = rng.uniform(arm.lower, arm.upper, size=7)
    tau = arm.torques(np.tile(q_static, (10, 1)), 0.02)
    gravity = pin.computeGeneralizedGravity(arm.model, arm.model.createData(), q_static)
    np.testing.assert_allclose(tau, np.tile(gravity, (10, 1)), atol=1e-12)
    # hanging straight down, gravity exerts no torque; held forward, the shoulder pitch works
    hanging = arm.torques(np.zeros((3, 7)), 0.02)
    np.testing.assert_allclose(hanging, 0.0, atol=1e-12)
    forward = np.zeros(7)
    forward[0] = -np.pi / 2
    assert abs(arm.torques(np.tile(forward, (3, 1)), 0.02)[0, 0]) > 5.0


def test_torque_cost_trapezoidal_rule(arm: Arm) -> None:
    q = reaching(arm, 41)
    dt = 0.05
    tau = arm.torques(q, dt)
    sq = np.sum(tau**2, axis=1)
    expected = 0.5 * dt * (sq.sum() - 0.5 * sq[0] - 0.5 * sq[-1])
    assert arm.torque_cost(q, dt) == pytest.approx(expected, rel=1e-14)
    # a static posture held for T seconds costs 1/2 |g|^2 T
    q_static = np.tile(q[20], (11, 1))
    g2 = np.sum(arm.torques(q_static, 0.1)[0] ** 2)
    assert arm.torque_cost(q_static, 0.1) == pytest.approx(0.5 * g2 * 1.0, rel=1e-12)


def test_gradient_against_central_differences(arm: Arm) -> None:
    rng = np.random.default_rng(6)
    q = reaching(arm, 15) + 0.05 * rng.normal(size=(15, 7))
    dt = 0.05
    result = arm.torque_cost_gradient(q, dt)
    assert isinstance(result, TorqueCost)
    assert result.value == pytest.approx(arm.torque_cost(q, dt), rel=1e-13)
    assert result.gradient.shape == (15, 7)
    h = 1e-6
    numeric = np.empty_like(q)
    for i in range(q.shape[0]):
        for j in range(7):
            qp, qm = q.copy(), q.copy()
            qp[i, j] += h
            qm[i, j] -= h
            numeric[i, j] = (arm.torque_cost(qp, dt) - arm.torque_cost(qm, dt)) / (2 * h)
    scale = np.abs(numeric).max()
    np.testing.assert_allclose(result.gradient, numeric, atol=1e-6 * scale, rtol=0)
    # the check has teeth: dropping the velocity/acceleration chain rule is detected
    model, data = arm.model, arm.model.createData()
    v, a = derivative(q, dt, axis=0), second_derivative(q, dt, axis=0)
    w = np.full(15, dt)
    w[[0, -1]] = dt / 2
    direct = np.array(
        [
            pin.computeRNEADerivatives(model, data, q[t], v[t], a[t])[0].T
            @ (w[t] * pin.rnea(model, data, q[t], v[t], a[t]))
            for t in range(15)
        ]
    )
    assert np.abs(direct - numeric).max() > 1e-2 * scale


def test_gradient_result_is_read_only(arm: Arm) -> None:
    result = torque_cost_gradient(arm.model, arm.model.createData(), reaching(arm, 11), 0.1)
    with pytest.raises(ValueError):
        result.gradient[0, 0] = 1.0


def test_derivative_matrix_matches_helper() -> None:
    rng = np.random.default_rng(1)
    y = rng.normal(size=(17, 3))
    np.testing.assert_allclose(derivative_matrix(17, 0.1) @ y, derivative(y, 0.1, axis=0))


def test_trajectory_validation(arm: Arm) -> None:
    with pytest.raises(ShapeError, match=r"Q: expected at least 3 samples"):
        arm.torques(np.zeros((2, 7)), 0.02)
    with pytest.raises(ShapeError, match=r"Q: expected shape \(any, 7\)"):
        arm.torque_cost(np.zeros((10, 6)), 0.02)
    with pytest.raises(InvalidValueError, match="dt"):
        arm.torque_cost(np.zeros((10, 7)), 0.0)

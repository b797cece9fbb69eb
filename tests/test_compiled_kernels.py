"""The compiled kernels (numba) against the numpy path and against Pinocchio, to 1e-10."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from pcaimit.errors import InvalidValueError, UnreachableTargetError
from pcaimit.robot import Arm
from pcaimit.robot.augmented_jacobian import inverse_augmented_jacobian
from pcaimit.robot.compiled_kernels import backend, kernels, kernels_for
from pcaimit.robot.elbow_elevation import elbow_elevation
from pcaimit.robot.inverse_kinematics import IKSolution

pytestmark = pytest.mark.skipif(kernels() is None, reason="numba is not installed")

TOL = 1e-10


@pytest.fixture(scope="module", params=["hrp2", "panda"])
def arm(request: pytest.FixtureRequest) -> Arm:
    return Arm.bundled(request.param)


def trajectories(arm: Arm, rng: np.random.Generator, n: int, steps: int = 201) -> np.ndarray:
    """Joint trajectories between random postures (wrist held), ``(n, steps, 7)``."""
    a = rng.uniform(arm.lower, arm.upper, size=(n, 1, 7))
    b = rng.uniform(arm.lower, arm.upper, size=(n, 1, 7))
    s = np.linspace(0.0, 1.0, steps)[None, :, None]
    q = a + (b - a) * (3 * s**2 - 2 * s**3)
    q[..., 4:] = arm.rest_posture[4:]
    return q


def solve_both(arm: Arm, p: np.ndarray, ref: np.ndarray, continuous: bool) -> list[IKSolution]:
    ik = arm._ik
    return [
        ik.solve(p, ref, continuous=continuous, implementation=impl) for impl in ("numba", "numpy")
    ]


def assert_same_solution(a: IKSolution, b: IKSolution) -> None:
    np.testing.assert_array_equal(a.code, b.code)
    np.testing.assert_array_equal(a.joint, b.joint)
    np.testing.assert_allclose(a.q[b.ok], b.q[b.ok], atol=TOL, rtol=0.0)
    np.testing.assert_allclose(a.value, b.value, atol=TOL, rtol=0.0)


def pinocchio_augmented(arm: Arm, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``[wrist, q_E]`` from Pinocchio's forward kinematics, ``(n, 4)``, and the elbow's
    distance [m] from the shoulder-wrist line (``q_E`` is ill-conditioned where it is 0)."""
    model, data = arm.model, arm.model.createData()
    out = np.empty((len(q), 4))
    off_line = np.empty(len(q))
    ids = {name: arm.frame_id(name) for name in ("shoulder", "elbow", "wrist")}
    pin.framesForwardKinematics(model, data, np.zeros(7))
    origin = np.array(data.oMf[ids["shoulder"]].translation)  # arm base frame: at q = 0
    for i, qi in enumerate(q):
        pin.framesForwardKinematics(model, data, qi)
        pos = {n: np.array(data.oMf[f].translation) - origin for n, f in ids.items()}
        out[i, :3] = pos["wrist"]
        out[i, 3] = elbow_elevation(pos["shoulder"], pos["elbow"], pos["wrist"])
        n = pos["wrist"] - pos["shoulder"]
        n /= np.linalg.norm(n)
        a = pos["elbow"] - pos["shoulder"]
        off_line[i] = np.linalg.norm(a - (a @ n) * n)
    return out, off_line


def test_ik_kernel_equals_numpy_path_on_trajectories(arm: Arm) -> None:
    rng = np.random.default_rng(11)
    p = arm.augmented(trajectories(arm, rng, 12))
    kernel, numpy_path = solve_both(arm, p, arm.rest_posture, continuous=True)
    assert numpy_path.ok.mean() > 0.5  # mostly reachable: the comparison has substance
    assert_same_solution(kernel, numpy_path)


def test_ik_kernel_equals_numpy_path_on_random_targets(arm: Arm) -> None:
    # a cube around the shoulder and any q_E: every failure code occurs
    rng = np.random.default_rng(12)
    xyz = rng.uniform(-0.9, 0.9, size=(1, 3000, 3))
    xyz[0, :20] *= 1e-3  # too close
    p = np.concatenate([xyz, rng.uniform(-np.pi, np.pi, size=(1, 3000, 1))], axis=-1)
    # (not continuous: unrelated targets; with continuity, a tie between the branch
    # distances of two unreachable straight-arm frames, equal to 1 ulp, is decided by
    # rounding and the branch parity then differs along the row)
    kernel, numpy_path = solve_both(arm, p, arm.rest_posture, continuous=False)
    assert {0, 1, 2, 3} <= set(np.unique(numpy_path.code))
    assert_same_solution(kernel, numpy_path)


def test_ik_kernel_with_per_frame_reference(arm: Arm) -> None:
    rng = np.random.default_rng(13)
    q = trajectories(arm, rng, 4, steps=50)
    p = arm.augmented(q)
    kernel, numpy_path = solve_both(arm, p, q, continuous=False)
    assert_same_solution(kernel, numpy_path)
    ok = numpy_path.ok
    # each frame takes the branch of its own reference: the postures come back
    np.testing.assert_allclose(kernel.q[ok], q[ok], atol=1e-9)


def test_ik_kernel_result_meets_pinocchio_forward_kinematics(arm: Arm) -> None:
    rng = np.random.default_rng(14)
    p = arm.augmented(trajectories(arm, rng, 3, steps=101)).reshape(1, -1, 4)
    kernel = arm._ik.solve(p, arm.rest_posture, continuous=False, implementation="numba")
    ok = kernel.ok[0]
    assert ok.mean() > 0.5
    back, off_line = pinocchio_augmented(arm, kernel.q[0, ok])
    np.testing.assert_allclose(back[:, :3], p[0, ok, :3], atol=TOL, rtol=0.0)
    bent = off_line > 0.01  # q_E is well-conditioned (for the straighter frames it is
    assert bent.mean() > 0.8  # met to about 1e-16 m / off_line)
    q_e_error = np.angle(np.exp(1j * (back[:, 3] - p[0, ok, 3])))
    np.testing.assert_allclose(q_e_error[bent], 0.0, atol=TOL)


def test_ik_agreement_check_can_fail(arm: Arm) -> None:
    # a kernel fed a slightly wrong elbow constant no longer agrees with the numpy path
    rng = np.random.default_rng(15)
    p = arm.augmented(trajectories(arm, rng, 2))
    good = arm._ik.solve(p, arm.rest_posture, continuous=True, implementation="numpy")
    off = dataclasses.replace(arm._ik, phi=arm._ik.phi + 1e-7)
    wrong = off.solve(p, arm.rest_posture, continuous=True, implementation="numba")
    with pytest.raises(AssertionError):
        assert_same_solution(wrong, good)


def test_jacobian_kernel_equals_numpy_path_and_pinocchio() -> None:
    arm = Arm.default()  # the kernel's case: a shoulder not carried by a joint
    rng = np.random.default_rng(16)
    for q in trajectories(arm, rng, 6):
        try:
            expected = inverse_augmented_jacobian(arm, q, implementation="numpy")
        except UnreachableTargetError:
            with pytest.raises(UnreachableTargetError):
                inverse_augmented_jacobian(arm, q, implementation="numba")
            continue
        got = inverse_augmented_jacobian(arm, q, implementation="numba")
        scale = np.abs(expected).max()
        np.testing.assert_allclose(got, expected, atol=TOL * scale, rtol=0.0)
        # its inverse's position rows are Pinocchio's wrist Jacobian (first four joints)
        J = np.linalg.inv(got[:, :4, :])
        data = arm.model.createData()
        for t in (0, 100, 200):
            jac = pin.computeFrameJacobian(
                arm.model, data, q[t], arm.frame_id("wrist"), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )
            np.testing.assert_allclose(J[t, :3], jac[:3, :4], atol=TOL, rtol=0.0)


def test_jacobian_kernel_reports_a_straight_arm() -> None:
    arm = Arm.default()
    q = np.tile(arm.rest_posture, (5, 1))
    q[:, 3] = 0.0  # straight elbow
    for impl in ("numba", "numpy"):
        with pytest.raises(UnreachableTargetError, match="singular"):
            inverse_augmented_jacobian(arm, q, implementation=impl)  # type: ignore[arg-type]


def test_backend_follows_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    arm = Arm.default()
    rng = np.random.default_rng(17)
    p = arm.augmented(trajectories(arm, rng, 1)[0])
    monkeypatch.setenv("PCAIMIT_KERNELS", "numpy")
    assert backend() == "numpy"
    q_numpy = arm.ik(p)
    monkeypatch.setenv("PCAIMIT_KERNELS", "numba")
    assert backend() == "numba"
    np.testing.assert_allclose(arm.ik(p), q_numpy, atol=TOL, rtol=0.0)
    monkeypatch.setenv("PCAIMIT_KERNELS", "fortran")
    with pytest.raises(InvalidValueError, match="PCAIMIT_KERNELS"):
        backend()


def test_kernels_for_chooses_in_its_block_and_thread_only(monkeypatch: pytest.MonkeyPatch) -> None:
    """``kernels_for`` switches this thread inside the block; a thread started inside it,
    and the code after it, see the default; ``PCAIMIT_KERNELS`` still wins."""
    import threading

    monkeypatch.delenv("PCAIMIT_KERNELS", raising=False)
    assert backend() == "numba"
    seen: list[str] = []
    with kernels_for("numpy"):
        assert backend() == "numpy"
        worker = threading.Thread(target=lambda: seen.append(backend()))
        worker.start()
        worker.join()
        monkeypatch.setenv("PCAIMIT_KERNELS", "numba")
        assert backend() == "numba"
        monkeypatch.delenv("PCAIMIT_KERNELS")
    assert seen == ["numba"] and backend() == "numba"
    with pytest.raises(InvalidValueError, match="kernels_for"):
        with kernels_for("fortran"):  # type: ignore[arg-type]
            pass


@pytest.mark.parametrize("name", ["hrp2", "panda"])
def test_rnea_adjoint_equals_pinocchio(name: str) -> None:
    from pcaimit.robot.torque_cost import ChainDynamics
    from pcaimit.robot.torque_cost_kernel import rnea_adjoint

    arm = Arm.bundled(name)
    model, data = arm.model, arm.model.createData()
    dyn = ChainDynamics.from_model(model, arm.geometry)
    rng = np.random.default_rng(18)
    n = 40
    q = rng.uniform(arm.lower, arm.upper, size=(n, 7))
    v = rng.uniform(-2.0, 2.0, size=(n, 7))
    a = rng.uniform(-5.0, 5.0, size=(n, 7))
    w = rng.uniform(0.5, 1.5, size=n)
    tau, g_q, g_v, g_a = rnea_adjoint(
        q, v, a, w, dyn.axes, dyn.origins, dyn.mass, dyn.com, dyn.inertia, dyn.gravity,
        dyn.armature,
    )  # fmt: skip
    for t in range(n):
        expected = pin.rnea(model, data, q[t], v[t], a[t])
        d_q, d_v, d_a = pin.computeRNEADerivatives(model, data, q[t], v[t], a[t])
        g = w[t] * expected
        scale = max(1.0, float(np.abs(expected).max()))
        np.testing.assert_allclose(tau[t], expected, atol=TOL * scale, rtol=0.0)
        for got, d in ((g_q, d_q), (g_v, d_v), (g_a, d_a)):
            want = d.T @ g
            np.testing.assert_allclose(got[t], want, atol=TOL * max(1.0, np.abs(want).max()))


def test_torque_cost_gradient_kernel_equals_pinocchio_path() -> None:
    from pcaimit.robot.torque_cost import ChainDynamics, torque_cost_gradient

    arm = Arm.default()
    model, data = arm.model, arm.model.createData()
    dyn = ChainDynamics.from_model(model, arm.geometry)
    rng = np.random.default_rng(19)
    q = arm.rest_posture + np.cumsum(rng.normal(0.0, 0.01, size=(201, 7)), axis=0)
    dt = 0.01
    ref = torque_cost_gradient(model, data, q, dt, implementation="numpy")
    got = torque_cost_gradient(model, data, q, dt, dynamics=dyn, implementation="numba")
    assert got.value == pytest.approx(ref.value, rel=TOL)
    scale = np.abs(ref.gradient).max()
    np.testing.assert_allclose(got.gradient, ref.gradient, atol=TOL * scale, rtol=0.0)
    np.testing.assert_allclose(got.torques, ref.torques, atol=TOL * np.abs(ref.torques).max())
    # a model with a heavier forearm gives other torques: the check can fail
    heavy = dataclasses.replace(dyn, mass=dyn.mass * np.where(np.arange(7) == 3, 1.01, 1.0))
    other = torque_cost_gradient(model, data, q, dt, dynamics=heavy, implementation="numba")
    assert abs(other.value - ref.value) > 1e-6 * ref.value


def test_arm_torques_by_kernel_equal_pinocchio(monkeypatch: pytest.MonkeyPatch) -> None:
    arm = Arm.default()
    rng = np.random.default_rng(20)
    q = arm.rest_posture + np.cumsum(rng.normal(0.0, 0.01, size=(201, 7)), axis=0)
    monkeypatch.setenv("PCAIMIT_KERNELS", "numpy")
    ref_tau, ref_cost = arm.torques(q, 0.01), arm.torque_cost(q, 0.01)
    monkeypatch.setenv("PCAIMIT_KERNELS", "numba")
    np.testing.assert_allclose(arm.torques(q, 0.01), ref_tau, atol=TOL * np.abs(ref_tau).max())
    assert arm.torque_cost(q, 0.01) == pytest.approx(ref_cost, rel=TOL)


def test_kernel_derivatives_are_the_derivative_helpers_bit_for_bit() -> None:
    from pcaimit.robot.inverse_dynamics import trajectory_derivatives
    from pcaimit.robot.torque_cost_kernel import trajectory_derivatives as compiled

    rng = np.random.default_rng(22)
    for n in (3, 5, 201):
        q = rng.normal(size=(n, 7))
        for got, want in zip(compiled(q, 0.02), trajectory_derivatives(q, 0.02), strict=True):
            np.testing.assert_array_equal(got, want)


def test_kernel_derivative_transpose_equals_the_dense_product() -> None:
    from pcaimit.robot.inverse_dynamics import derivative_matrix
    from pcaimit.robot.torque_cost_kernel import _derivative_transpose

    rng = np.random.default_rng(21)
    for n in (3, 4, 201):
        x = rng.normal(size=(n, 7))
        dense = derivative_matrix(n, 0.02).T @ x
        np.testing.assert_allclose(_derivative_transpose(x, 0.02), dense, atol=1e-12, rtol=0)
        # and it is the transpose, not the derivative itself
        assert not np.allclose(_derivative_transpose(x, 0.02), derivative_matrix(n, 0.02) @ x)


def test_read_only_and_strided_inputs_give_the_same_ik_and_stay_unchanged(arm: Arm) -> None:
    """The kernel takes a writable C array as it is and copies any other; it writes
    nothing into its inputs."""
    rng = np.random.default_rng(7)
    q = trajectories(arm, rng, 1, 50)[0]
    p = arm.augmented(q)
    before = p.copy()
    with kernels_for("numba"):
        plain = arm.ik(p, q[0])
        np.testing.assert_array_equal(p, before)
        frozen = p.copy()
        frozen.setflags(write=False)
        np.testing.assert_array_equal(arm.ik(frozen, q[0]), plain)
        wide = np.zeros((50, 8))
        wide[:, ::2] = p
        np.testing.assert_array_equal(arm.ik(wide[:, ::2], q[0]), plain)
    with kernels_for("numpy"):
        np.testing.assert_allclose(arm.ik(p, q[0]), plain, atol=TOL)


def test_load_kernels_loads_them_only_where_they_are_used(arm: Arm, monkeypatch) -> None:
    from pcaimit.robot.load_kernels import load_kernels

    assert load_kernels(arm) is True
    monkeypatch.setenv("PCAIMIT_KERNELS", "numpy")
    assert load_kernels(arm) is False

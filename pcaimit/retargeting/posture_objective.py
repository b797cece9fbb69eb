"""The posture objective of Appendix A (Eq. A.1-A.4) and its bounded minimiser.

For one frame, with the scaled-model targets (wrist, thumb, pinky positions ``r^human``
and the human upper-arm direction ``n = r_el,sh^human / |r_el,sh^human|``), the joint
angles ``q`` minimise (Eq. A.1)

    f(q) = E_hand(q)^T W E_hand(q) + W10 ||s_elbow(q)||^2

    E_hand = [r_wrist^h - r_wrist^R(q); r_thumb^h - r_thumb^R(q); r_pinky^h - r_pinky^R(q)]
                                                                         (Eq. A.2)
    ||s_elbow||^2 = r_el,sh^R^T r_el,sh^R - (n^T r_el,sh^R)^2             (Eq. A.3)
    r_el,sh^R = r_el^R(q) - r_sh^R(q)                                    (Eq. A.4)

``W = diag(W_1..W_9)``. Eq. A.3 is printed in the thesis with the two terms the other way
round, which is ``<= 0`` for every ``q``; the square of the misalignment vector
``s_elbow = (I - n n^T) r_el,sh^R`` (the part of the robot's upper arm perpendicular to
the human's, Figure A.1) is the expression above, and that is what is minimised.

``f = ||rho(q)||^2`` with the 12-vector ``rho = [sqrt(W) (r^R - r^h); sqrt(W10) s_elbow]``,
whose Jacobian comes from Pinocchio's frame Jacobians (``LOCAL_WORLD_ALIGNED``, analytic):
``d rho / dq = [sqrt(W) J_point; sqrt(W10) (I - n n^T)(J_el - J_sh)]``.

The minimiser is a **projected Levenberg-Marquardt** method within the joint limits
``lower <= q <= upper``: at each iteration the joints that sit on a limit with the
gradient pushing outward are frozen (active set), the damped Gauss-Newton step
``(J_F^T J_F + mu I) dq_F = -J_F^T rho`` is taken on the free joints and projected onto
the limits; a step that lowers ``f`` is accepted and ``mu`` shrinks, otherwise ``mu``
grows. It stops when the (projected) step is below ``tolerance`` (max-norm, [rad]; that
last step is taken without another evaluation) or when an accepted step lowers ``f`` by
less than ``cost_tolerance * f`` (frames with a large residual, e.g. a posture beyond the
joint limits, where Gauss-Newton converges only linearly).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple
from weakref import WeakKeyDictionary

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray
from scipy.linalg.lapack import dposv as _dposv

from pcaimit.errors import InvalidValueError
from pcaimit.robot import Arm
from pcaimit.validation import check_array

__all__ = ["FrameSolution", "PostureObjective", "WeightedResidual"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_POINTS = ("shoulder", "elbow", "wrist", "thumb", "pinky")
_MU_START = 1e-6
_MU_MIN = 1e-12
_MU_MAX = 1e6


#: Frame ids per arm, checked once (an Arm's model does not change).
_FRAME_IDS: WeakKeyDictionary[Arm, dict[str, int]] = WeakKeyDictionary()


def _frame_ids(arm: Arm) -> dict[str, int]:
    """Pinocchio frame ids of the arm's named points (found by name, checked by position)."""
    cached = _FRAME_IDS.get(arm)
    if cached is not None:
        return cached
    model = arm.model
    data = model.createData()
    q = 0.5 * (arm.lower + arm.upper) + 0.1
    pin.framesForwardKinematics(model, data, q)
    found: dict[str, int] = {}
    for point in _POINTS:
        if point not in arm.point_names:
            raise InvalidValueError(
                f"arm {arm.name!r}: retargeting needs the points {list(_POINTS)}; the arm has "
                f"{list(arm.point_names)} (declare thumb and pinky in the robot JSON, e.g. as "
                "offsets from the hand link)"
            )
        found[point] = arm.frame_id(point)
    origin = np.array(data.oMf[found["shoulder"]].translation)
    for point, fid in found.items():
        got = np.array(data.oMf[fid].translation) - origin
        if not np.allclose(got, arm.position(q, point), atol=1e-9):
            raise InvalidValueError(
                f"arm {arm.name!r}: Pinocchio frame {point!r} is not the arm's {point} point"
            )
    _FRAME_IDS[arm] = found
    return found


def _spd_solve(H: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``H^-1 b`` for the damped Gauss-Newton matrix (symmetric positive definite).

    LAPACK ``dposv`` (Cholesky) directly: a fraction of ``numpy.linalg.solve``'s overhead
    on a 7 x 7 system; falls back to least squares if ``H`` is not positive definite.
    """
    _, x, info = _dposv(H, b)
    if info != 0:
        return np.asarray(np.linalg.lstsq(H, b, rcond=None)[0], dtype=np.float64)
    return np.asarray(x, dtype=np.float64)


class WeightedResidual(NamedTuple):
    """``rho(q)`` of Eq. A.1 (``f = rho @ rho``), shape ``(12,)``, and ``d rho / dq``,
    shape ``(12, 7)``."""

    rho: NDArray[np.float64]
    jacobian: NDArray[np.float64]


@dataclass(frozen=True)
class FrameSolution:
    """Result of the minimisation of Eq. A.1 for one frame.

    Attributes:
        q: joint angles, shape ``(7,)`` in [rad], within the limits.
        cost: ``f`` of Eq. A.1 at the last evaluation (before the final step smaller than
            the tolerance), in [m^2] times the weights' unit.
        iterations: Levenberg-Marquardt iterations used.
        converged: the step fell below the tolerance within the iteration budget.
    """

    q: NDArray[np.float64]
    cost: float
    iterations: int
    converged: bool


class PostureObjective:
    """Eq. A.1-A.4 for one arm and one weighting, with a bounded minimiser.

    Holds one Pinocchio ``Data`` buffer: use one instance per thread.

    Args:
        arm: the robot (needs shoulder, elbow, wrist, thumb and pinky frames).
        weights: ``W_1..W_9`` of Eq. A.2 (wrist xyz, thumb xyz, pinky xyz), shape ``(9,)``,
            in [1/m^2] (any consistent unit), non-negative.
        elbow_weight: ``W10`` of Eq. A.1, non-negative.
    """

    def __init__(self, arm: Arm, weights: ArrayLike, elbow_weight: float) -> None:
        w = check_array(weights, "weights", (9,))
        if (w < 0.0).any() or not (np.isfinite(elbow_weight) and elbow_weight >= 0.0):
            raise InvalidValueError(
                f"weights: expected W_1..W_9 >= 0 and W10 >= 0, got {w.tolist()} and "
                f"{elbow_weight!r}"
            )
        self._model = arm.model
        self._data = self._model.createData()
        ids = _frame_ids(arm)
        self._shoulder = ids["shoulder"]
        self._elbow = ids["elbow"]
        self._shoulder_moves = int(self._model.frames[self._shoulder].parentJoint) != 0
        self._hand_ids = (ids["wrist"], ids["thumb"], ids["pinky"])
        self._sqrt_w = np.sqrt(np.concatenate([w, np.full(3, float(elbow_weight))]))
        self._lower = np.array(arm.lower)
        self._upper = np.array(arm.upper)
        self._r = np.empty(12)
        self._J = np.empty((12, 7))

    def _evaluate(self, q: NDArray[np.float64], target: NDArray[np.float64]) -> float:
        """Fill ``self._r`` (Eq. A.1 residual ``rho``) and ``self._J`` at ``q``; return f."""
        model, data, r, J = self._model, self._data, self._r, self._J
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        oMf = data.oMf
        origin = oMf[self._shoulder].translation
        for i, fid in enumerate(self._hand_ids):  # Eq. A.2, unweighted
            r[3 * i : 3 * i + 3] = oMf[fid].translation - origin - target[i]
            J[3 * i : 3 * i + 3] = pin.getFrameJacobian(model, data, fid, _LWA)[:3]
        n = target[3]
        upper = oMf[self._elbow].translation - origin  # r_el,sh^R, Eq. A.4
        j_upper = pin.getFrameJacobian(model, data, self._elbow, _LWA)[:3]
        if self._shoulder_moves:
            j_upper -= pin.getFrameJacobian(model, data, self._shoulder, _LWA)[:3]
        r[9:] = upper - n * (n @ upper)  # s_elbow, Eq. A.3
        J[9:] = j_upper - n[:, None] * (n @ j_upper)
        r *= self._sqrt_w  # sqrt(W_1..W_9), sqrt(W10)
        J *= self._sqrt_w[:, None]
        return float(r @ r)

    def residual(self, q: NDArray[np.float64], target: NDArray[np.float64]) -> WeightedResidual:
        """The weighted residual ``rho(q)`` and its Jacobian.

        Args:
            q: joint angles, shape ``(7,)`` in [rad].
            target: rows wrist, thumb, pinky positions in [m] and the unit human
                upper-arm direction, shape ``(4, 3)``, arm base frame.

        Returns:
            ``WeightedResidual(rho, jacobian)``: ``rho`` of shape ``(12,)``
            (``f = rho @ rho``, Eq. A.1) and ``d rho / dq`` of shape ``(12, 7)``.
        """
        self._evaluate(np.asarray(q, dtype=np.float64), target)
        return WeightedResidual(self._r.copy(), self._J.copy())

    def cost(self, q: NDArray[np.float64], target: NDArray[np.float64]) -> float:
        """``f(q)`` of Eq. A.1 for one frame (see :meth:`residual` for the arguments)."""
        return self._evaluate(np.asarray(q, dtype=np.float64), target)

    def solve(
        self,
        q0: NDArray[np.float64],
        target: NDArray[np.float64],
        *,
        iterations: int,
        tolerance: float,
        cost_tolerance: float = 1e-6,
    ) -> FrameSolution:
        """Minimise Eq. A.1 within the joint limits from ``q0`` (projected LM).

        Args:
            q0: start, shape ``(7,)`` in [rad] (clipped into the limits).
            target: shape ``(4, 3)``, see :meth:`residual`.
            iterations: most Levenberg-Marquardt iterations.
            tolerance: stop when a step is below this, max-norm in [rad].
            cost_tolerance: also stop when an accepted step lowers ``f`` by less than this
                fraction of ``f`` (large-residual frames converge only linearly).
        """
        lo, hi = self._lower, self._upper
        q = np.minimum(np.maximum(q0, lo), hi)
        cost = self._evaluate(q, target)
        r, J = self._r.copy(), self._J.copy()
        mu = _MU_START
        eye = np.eye(7)
        for it in range(1, iterations + 1):
            g = J.T @ r
            H = J.T @ J
            H += mu * eye
            frozen = ((q <= lo) & (g > 0.0)) | ((q >= hi) & (g < 0.0))
            if frozen.any():
                free = ~frozen
                dq = np.zeros(7)
                dq[free] = _spd_solve(H[np.ix_(free, free)], -g[free])
            else:
                dq = _spd_solve(H, -g)
            q_new = np.minimum(np.maximum(q + dq, lo), hi)
            step = float(np.abs(q_new - q).max())
            if step < tolerance:
                # Converged: the last step changes q by less than the tolerance.
                return FrameSolution(q=q_new, cost=cost, iterations=it, converged=True)
            cost_new = self._evaluate(q_new, target)
            if cost_new <= cost:
                small = cost - cost_new <= cost_tolerance * cost
                q, cost = q_new, cost_new
                if small:
                    return FrameSolution(q=q, cost=cost, iterations=it, converged=True)
                r[:], J[:] = self._r, self._J
                mu = max(mu * 0.3, _MU_MIN)
            else:
                mu *= 10.0
                if mu > _MU_MAX:
                    break
        return FrameSolution(q=q, cost=cost, iterations=iterations, converged=False)

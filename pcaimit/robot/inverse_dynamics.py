"""Inverse dynamics of a joint trajectory (Eq. 3.3) with Pinocchio's RNEA.

``tau = M(q) qdd + c(q, qd) + g(q)`` (Eq. 3.3) at every sample of ``Q``; the velocities and
accelerations come from :mod:`pcaimit.derivative` (the package's one derivative helper),
so they agree with every other velocity in pcaimit. Because that helper is linear,
``Qd = D Q`` and ``Qdd = D D Q`` with a constant ``(n_steps, n_steps)`` matrix ``D``
(:func:`derivative_matrix`), which the torque-cost gradient uses.
"""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pcaimit.derivative import derivative, second_derivative
from pcaimit.robot.compiled_kernels import Backend, backend, kernels

if TYPE_CHECKING:
    from pcaimit.robot.chain_dynamics import ChainDynamics

__all__ = [
    "JointDerivatives",
    "derivative_matrix",
    "joint_torques",
    "trajectory_derivatives",
]


class JointDerivatives(NamedTuple):
    """Joint velocities ``qd`` [rad/s] and accelerations ``qdd`` [rad/s^2], ``(n_steps, nv)``."""

    qd: NDArray[np.float64]
    qdd: NDArray[np.float64]


@lru_cache(maxsize=32)
def _unit_derivative_matrix(n_steps: int) -> NDArray[np.float64]:
    d = derivative(np.eye(n_steps), 1.0, axis=0)
    d.setflags(write=False)
    return d


def derivative_matrix(n_steps: int, dt: float) -> NDArray[np.float64]:
    """The matrix ``D`` with ``derivative(Q, dt, axis=0) == D @ Q``.

    Args:
        n_steps: number of samples, >= 3.
        dt: sampling period in [s].

    Returns:
        shape ``(n_steps, n_steps)`` in [1/s] (read-only when ``dt == 1``).
    """
    d = _unit_derivative_matrix(n_steps)
    return d if dt == 1.0 else d / dt


def trajectory_derivatives(q: NDArray[np.float64], dt: float) -> JointDerivatives:
    """Joint velocities [rad/s] and accelerations [rad/s^2] of ``q`` (n_steps, nv)."""
    return JointDerivatives(derivative(q, dt, axis=0), second_derivative(q, dt, axis=0))


def joint_torques(
    model: pin.Model,
    data: pin.Data,
    q: NDArray[np.float64],
    dt: float,
    *,
    dynamics: ChainDynamics | None = None,
    implementation: Backend | None = None,
) -> NDArray[np.float64]:
    """Joint torques along a trajectory, Eq. 3.3, by RNEA at every sample.

    Args:
        model, data: Pinocchio model of the arm and a data buffer for it.
        q: joint angles, shape ``(n_steps, nv)`` in [rad], C-contiguous, ``n_steps >= 3``.
        dt: sampling period in [s].
        dynamics: the chain's constants; with them (and ``implementation`` ``"numba"``)
            the compiled RNEA of :mod:`pcaimit.robot.torque_cost_kernel`, else
            Pinocchio's ``rnea`` at every sample.
        implementation: ``"numba"`` or ``"numpy"``; default
            :func:`pcaimit.robot.compiled_kernels.backend`.

    Returns:
        ``tau``, shape ``(n_steps, nv)`` in [N m].
    """
    if dynamics is not None and (implementation or backend()) == "numba" and kernels():
        from pcaimit.robot import torque_cost_kernel

        q = np.ascontiguousarray(q, dtype=np.float64)
        v, a = torque_cost_kernel.trajectory_derivatives(q, float(dt))
        return torque_cost_kernel.rnea_adjoint(
            q,
            v,
            a,
            np.zeros(q.shape[0]),
            dynamics.axes,
            dynamics.origins,
            dynamics.mass,
            dynamics.com,
            dynamics.inertia,
            dynamics.gravity,
            dynamics.armature,
            False,
        )[0]
    v, a = trajectory_derivatives(q, dt)
    tau = np.empty_like(q)
    rnea = pin.rnea
    for t in range(q.shape[0]):
        tau[t] = rnea(model, data, q[t], v[t], a[t])
    return tau

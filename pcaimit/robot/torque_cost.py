"""The torque cost of a joint trajectory, Eq. 3.4, and its exact gradient.

``f = 1/2 * integral_{t0}^{tf} ||tau(t)||^2 dt`` (Eq. 3.4), with ``tau`` from the inverse
dynamics (Eq. 3.3), evaluated by the **trapezoidal rule** on the samples::

    f = 1/2 * sum_t w_t ||tau_t||^2 dt,    w_0 = w_{n-1} = 1/2, w_t = 1 otherwise.

The gradient with respect to the joint trajectory ``Q`` (n_steps, 7) is exact for this
discrete ``f``: with ``g_t = w_t dt tau_t`` and Pinocchio's RNEA derivatives
(``computeRNEADerivatives``: ``dtau/dq``, ``dtau/dv``, ``dtau/da = M``),
``Qd = D Q`` and ``Qdd = D^2 Q`` (:func:`~pcaimit.robot.inverse_dynamics.derivative_matrix`)::

    df/dQ = G_q + D^T G_v + (D^T)^2 G_a,   G_x[t] = (dtau/dx)_t^T g_t.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pcaimit.robot.chain_dynamics import ChainDynamics
from pcaimit.robot.compiled_kernels import Backend, backend, kernels
from pcaimit.robot.inverse_dynamics import derivative_matrix, trajectory_derivatives

__all__ = [
    "ChainDynamics",
    "TorqueCost",
    "quadrature_weights",
    "torque_cost",
    "torque_cost_gradient",
]


@dataclass(frozen=True)
class TorqueCost:
    """Torque cost of one trajectory with its gradient (read-only arrays).

    Attributes:
        value: ``f`` of Eq. 3.4 in [N^2 m^2 s].
        gradient: ``df/dQ``, shape ``(n_steps, 7)`` in [N^2 m^2 s / rad].
        torques: ``tau``, shape ``(n_steps, 7)`` in [N m].
    """

    value: float
    gradient: NDArray[np.float64]
    torques: NDArray[np.float64]

    def __post_init__(self) -> None:
        self.gradient.setflags(write=False)
        self.torques.setflags(write=False)


def quadrature_weights(n_steps: int, dt: float) -> NDArray[np.float64]:
    """Trapezoidal weights ``w_t dt`` [s], shape ``(n_steps,)``: ``dt/2`` at both ends."""
    w = np.full(n_steps, dt)
    w[0] = w[-1] = 0.5 * dt
    return w


def torque_cost(tau: NDArray[np.float64], dt: float) -> float:
    """Eq. 3.4 by the trapezoidal rule from torques ``tau`` (n_steps, nv) in [N m]."""
    return 0.5 * float(quadrature_weights(tau.shape[0], dt) @ np.einsum("ij,ij->i", tau, tau))


def torque_cost_gradient(
    model: pin.Model,
    data: pin.Data,
    q: NDArray[np.float64],
    dt: float,
    *,
    dynamics: ChainDynamics | None = None,
    implementation: Backend | None = None,
) -> TorqueCost:
    """Eq. 3.4 and its gradient with respect to the joint trajectory.

    Args:
        model, data: Pinocchio model of the arm and a data buffer for it.
        q: joint angles, shape ``(n_steps, nv)`` in [rad], C-contiguous, ``n_steps >= 3``.
        dt: sampling period in [s].
        dynamics: the chain's constants; with them (and ``implementation`` ``"numba"``)
            the products ``G_x`` come from the compiled kernel of
            :mod:`pcaimit.robot.torque_cost_kernel`, else from Pinocchio's
            ``computeRNEADerivatives`` at every sample.
        implementation: ``"numba"`` or ``"numpy"``; default
            :func:`pcaimit.robot.compiled_kernels.backend`.

    Returns:
        :class:`TorqueCost` with value, gradient ``(n_steps, nv)`` and torques.
    """
    n_steps, nv = q.shape
    weights = quadrature_weights(n_steps, dt)
    if dynamics is not None and (implementation or backend()) == "numba" and kernels():
        from pcaimit.robot import torque_cost_kernel

        value, gradient, tau = torque_cost_kernel.cost_gradient(
            np.ascontiguousarray(q, dtype=np.float64),
            float(dt),
            weights,
            dynamics.axes,
            dynamics.origins,
            dynamics.mass,
            dynamics.com,
            dynamics.inertia,
            dynamics.gravity,
            dynamics.armature,
        )
        return TorqueCost(value=value, gradient=gradient, torques=tau)
    v, a = trajectory_derivatives(q, dt)
    tau = np.empty_like(q)
    dq = np.empty((n_steps, nv, nv))
    dv = np.empty((n_steps, nv, nv))
    da = np.empty((n_steps, nv, nv))
    derivs = pin.computeRNEADerivatives
    for t in range(n_steps):
        dq[t], dv[t], da[t] = derivs(model, data, q[t], v[t], a[t])
        tau[t] = data.tau
    g = weights[:, None] * tau
    g_q = np.einsum("tij,ti->tj", dq, g)
    g_v = np.einsum("tij,ti->tj", dv, g)
    g_a = np.einsum("tij,ti->tj", da, g)
    d_t = derivative_matrix(n_steps, dt).T
    gradient = g_q + d_t @ (g_v + d_t @ g_a)
    value = 0.5 * float(weights @ np.einsum("ij,ij->i", tau, tau))
    return TorqueCost(value=value, gradient=gradient, torques=tau)

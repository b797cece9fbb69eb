"""The one time-derivative helper of the package.

Velocities of demonstrations, of principal components, of joint trajectories (for the
inverse dynamics) and the velocity boundary conditions of Eq. 2.5 are all computed here, so
that they agree with each other exactly (docs/method.md: "one derivative helper for the whole
package").

The scheme is second-order finite differences on a uniform grid: central differences in
the interior, second-order one-sided differences at both ends (``numpy.gradient`` with
``edge_order=2``). It is linear, so the velocity at the first and last sample is a fixed
weighted sum of three samples (:data:`START_WEIGHTS`, :data:`END_WEIGHTS`); the
reconstruction uses those weights to put velocities into its boundary-condition matrices.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "END_WEIGHTS",
    "START_WEIGHTS",
    "derivative",
    "end_velocity",
    "second_derivative",
    "start_velocity",
    "velocity_at",
]

#: Weights (times ``1/dt``) of samples 0, 1, 2 giving the velocity at sample 0.
START_WEIGHTS: NDArray[np.float64] = np.array([-1.5, 2.0, -0.5])
#: Weights (times ``1/dt``) of samples -3, -2, -1 giving the velocity at the last sample.
END_WEIGHTS: NDArray[np.float64] = np.array([0.5, -2.0, 1.5])
START_WEIGHTS.setflags(write=False)
END_WEIGHTS.setflags(write=False)


def derivative(y: NDArray[np.float64], dt: float, *, axis: int = -2) -> NDArray[np.float64]:
    """Time derivative of uniformly sampled trajectories.

    Args:
        y: samples, time along ``axis`` (default: the second-to-last axis, as in
            ``(n_steps, n_dims)`` or ``(n_demos, n_steps, n_dims)``); at least 3 samples.
        dt: sampling period in [s], > 0.
        axis: the time axis.

    Returns:
        dy/dt, same shape as ``y``, in [unit of y / s].
    """
    return np.gradient(y, dt, axis=axis, edge_order=2)


def second_derivative(y: NDArray[np.float64], dt: float, *, axis: int = -2) -> NDArray[np.float64]:
    """Second time derivative: :func:`derivative` applied twice (same scheme, same axis)."""
    return derivative(derivative(y, dt, axis=axis), dt, axis=axis)


def start_velocity(y: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """Velocity at the first sample, equal to ``derivative(y, dt, axis=0)[0]``.

    Args:
        y: samples, time along axis 0, shape ``(n_steps, ...)`` with ``n_steps >= 3``.
        dt: sampling period in [s].

    Returns:
        shape ``y.shape[1:]``, in [unit of y / s].
    """
    return np.tensordot(START_WEIGHTS, y[:3], axes=(0, 0)) / dt


def end_velocity(y: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """Velocity at the last sample, equal to ``derivative(y, dt, axis=0)[-1]``."""
    return np.tensordot(END_WEIGHTS, y[-3:], axes=(0, 0)) / dt


def velocity_at(y: NDArray[np.float64], index: int, dt: float) -> NDArray[np.float64]:
    """Velocity at one sample, equal to ``derivative(y, dt, axis=0)[index]`` without
    computing the others.

    Args:
        y: samples, time along axis 0, shape ``(n_steps, ...)`` with ``n_steps >= 3``.
        index: the sample, ``0 <= index < n_steps``.
        dt: sampling period in [s].

    Returns:
        shape ``y.shape[1:]``, in [unit of y / s].
    """
    n = y.shape[0]
    if index == 0:
        return start_velocity(y, dt)
    if index == n - 1:
        return end_velocity(y, dt)
    return (y[index + 1] - y[index - 1]) / (2.0 * dt)

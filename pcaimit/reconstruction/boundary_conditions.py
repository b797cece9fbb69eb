"""Boundary conditions of a motion (Eq. 2.5) as a linear functional on sampled trajectories.

A trajectory ``x`` of one dimension, sampled at ``n_steps`` points over ``[t0, tf]``, has
the boundary conditions ``b = [x(t0), x(tf), T * x'(t0), T * x'(tf)]`` with
``T = tf - t0``. The velocities are those of :mod:`pcaimit.derivative` (second-order
one-sided differences at the ends), so ``b = L @ x`` with a fixed ``(4, n_steps)`` matrix
``L``; the components' rows of the matrix ``P`` of Eq. 2.6 are ``L @ pc_i``.

Velocity scaling (a decision of METHOD.md): the velocity rows are multiplied by the
duration ``T``, which makes all four rows carry the unit of the position and makes the
ridge penalty of Eq. 2.10 independent of the unit of time. ``T * x'(t0)`` equals
``(n_steps - 1) * (START_WEIGHTS @ x[:3])``: ``dt`` cancels.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pcaimit.derivative import END_WEIGHTS, START_WEIGHTS
from pcaimit.errors import InvalidValueError, ShapeError

__all__ = ["boundary_functional", "boundary_rows", "boundary_values", "offset_column"]


def boundary_functional(n_steps: int) -> NDArray[np.float64]:
    """The matrix ``L`` with ``L @ x = [x0, xf, T*v0, T*vf]`` (Eq. 2.5, scaled velocities).

    Args:
        n_steps: number of samples of the trajectory, >= 3.

    Returns:
        shape ``(4, n_steps)``, dimensionless.
    """
    L = np.zeros((4, n_steps))
    L[0, 0] = 1.0
    L[1, -1] = 1.0
    L[2, :3] = (n_steps - 1) * START_WEIGHTS
    L[3, -3:] = (n_steps - 1) * END_WEIGHTS
    return L


def offset_column() -> NDArray[np.float64]:
    """Column of the constant offset ``w_4`` in ``P`` (Eq. 2.6): ``[1, 1, 0, 0]``."""
    return np.array([1.0, 1.0, 0.0, 0.0])


def boundary_values(
    start: NDArray[np.float64],
    goal: NDArray[np.float64],
    start_vel: NDArray[np.float64],
    goal_vel: NDArray[np.float64],
    duration: float,
) -> NDArray[np.float64]:
    """Stack boundary conditions into ``b`` (Eq. 2.5) with velocities scaled by ``duration``.

    Args:
        start, goal: positions, shape ``(..., n_dims)``, in the units of the motion.
        start_vel, goal_vel: velocities, shape ``(..., n_dims)``, in [unit / s].
        duration: ``T = tf - t0`` in [s].

    Returns:
        shape ``(..., n_dims, 4)``: ``[x0, xf, T*v0, T*vf]`` per dimension.
    """
    return np.stack([start, goal, duration * start_vel, duration * goal_vel], axis=-1)


def boundary_rows(
    start: ArrayLike,
    goal: ArrayLike,
    start_vel: ArrayLike | None,
    goal_vel: ArrayLike | None,
    zero: NDArray[np.float64],
    names: tuple[str, str, str, str] = ("start", "goal", "start_vel", "goal_vel"),
) -> NDArray[np.float64]:
    """Validated ``b`` of Eq. 2.5 as rows ``[x0, xf, v0, vf]``, shape ``(4, n_dims)``.

    Args:
        start, goal: positions, shape ``(n_dims,)``.
        start_vel, goal_vel: velocities in [unit / s], shape ``(n_dims,)``; None is at rest.
        zero: ``np.zeros(n_dims)`` (passed in so that the hot path allocates nothing).
        names: the argument names for the error messages.

    Raises:
        ShapeError: a row of the wrong shape (named); InvalidValueError: NaN or inf.
    """
    n_dims = zero.shape[0]
    values = (
        start,
        goal,
        zero if start_vel is None else start_vel,
        zero if goal_vel is None else goal_vel,
    )
    try:
        d = np.array(values, dtype=np.float64)
    except (TypeError, ValueError):
        d = np.empty(0)
    if d.shape != (4, n_dims):
        for name, v in zip(names, values, strict=True):
            shape = np.shape(v)
            if shape != (n_dims,):
                raise ShapeError(f"{name}: expected shape ({n_dims},), got {shape}")
        raise ShapeError(f"{', '.join(names)}: expected numbers of shape ({n_dims},)")
    if not math.isfinite(d.sum()) and not np.isfinite(d).all():
        row = int(np.argwhere(~np.isfinite(d))[0, 0])
        raise InvalidValueError(f"{names[row]}: contains NaN or inf: {d[row]}")
    return d

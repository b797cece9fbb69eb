"""Error measures of the comparison, on trajectories of shape ``(n_steps, n_dims)`` in [m].

- :func:`rmse`: root-mean-square over time of the Euclidean distance between two
  trajectories on the same grid.
- :func:`endpoint_errors`: Euclidean distance of the first and last sample to the
  requested start and goal.
- :func:`velocity_errors`: the same for the velocities at both ends (of
  :mod:`pcaimit.derivative`, the package's one derivative helper).
- :func:`ramp_shape_error`: :func:`rmse` after subtracting from each trajectory its own
  linear start-goal ramp ``y(0) + s (y(T) - y(0))``, ``s = t / T`` (the ramp of Eq. 2.12).
  What is left is the trajectory's deviation from the straight line between its own
  endpoints, so the measure compares the *shape* of a motion to far targets with the
  shape of a demonstration, independently of where either starts and ends.
- :func:`similarity_shape_error`: :func:`rmse` to the reference carried by the 2D
  similarity transform (rotation, uniform scale, translation; ``z -> a z + c`` in complex
  numbers) that maps the reference's start and goal onto the *requested* ones. It is the
  unique shape-preserving map with those endpoints, so this measure asks "is the motion
  the demonstrated shape, moved, turned and scaled onto the new endpoints?"; missing the
  endpoints counts against it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pcaimit.derivative import end_velocity, start_velocity
from pcaimit.errors import InvalidValueError, ShapeError
from pcaimit.validation import check_array, check_positive

__all__ = [
    "EndpointErrors",
    "SimilarityMap",
    "endpoint_errors",
    "linear_ramp",
    "ramp_shape_error",
    "rmse",
    "similarity_map",
    "similarity_shape_error",
    "velocity_errors",
]


class EndpointErrors(NamedTuple):
    """Errors at the two ends of a motion (in [m] for positions, [m/s] for velocities)."""

    start: float
    goal: float


class SimilarityMap(NamedTuple):
    """A reference carried by a similarity transform.

    Attributes:
        mapped: the mapped reference, shape ``(n_steps, 2)`` in [m].
        scale: ``|a|`` of the transform, unitless.
    """

    mapped: NDArray[np.float64]
    scale: float


def _pair(y: ArrayLike, y_ref: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    sizes: dict[str, int] = {}
    a = check_array(y, "y", ("n_steps", "n_dims"), sizes=sizes)
    b = check_array(y_ref, "y_ref", ("n_steps", "n_dims"), sizes=sizes)
    return a, b


def rmse(y: ArrayLike, y_ref: ArrayLike) -> float:
    """Root-mean-square distance ``sqrt(mean_t ||y(t) - y_ref(t)||^2)``.

    Args:
        y: shape ``(n_steps, n_dims)``, in [m].
        y_ref: same shape, in [m].

    Returns:
        the distance in [m].
    """
    a, b = _pair(y, y_ref)
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def endpoint_errors(y: ArrayLike, start: ArrayLike, goal: ArrayLike) -> EndpointErrors:
    """Distances ``||y(0) - start||`` and ``||y(T) - goal||``.

    Args:
        y: shape ``(n_steps, n_dims)``, in [m].
        start: shape ``(n_dims,)``, in [m].
        goal: shape ``(n_dims,)``, in [m].

    Returns:
        ``EndpointErrors(start, goal)`` in [m].
    """
    sizes: dict[str, int] = {}
    a = check_array(y, "y", (None, "n_dims"), sizes=sizes)
    s = check_array(start, "start", ("n_dims",), sizes=sizes)
    g = check_array(goal, "goal", ("n_dims",), sizes=sizes)
    return EndpointErrors(float(np.linalg.norm(a[0] - s)), float(np.linalg.norm(a[-1] - g)))


def velocity_errors(
    y: ArrayLike,
    dt: float,
    start_vel: ArrayLike | None = None,
    goal_vel: ArrayLike | None = None,
) -> EndpointErrors:
    """Distances ``||y'(0) - start_vel||`` and ``||y'(T) - goal_vel||``.

    Args:
        y: shape ``(n_steps, n_dims)`` with ``n_steps >= 3``, in [m].
        dt: sampling period in [s].
        start_vel: shape ``(n_dims,)`` in [m/s]; None is at rest.
        goal_vel: shape ``(n_dims,)`` in [m/s]; None is at rest.

    Returns:
        ``EndpointErrors(start, goal)`` in [m/s].
    """
    sizes: dict[str, int] = {}
    a = check_array(y, "y", (None, "n_dims"), sizes=sizes)
    if a.shape[0] < 3:
        raise ShapeError(f"y: need at least 3 samples for a velocity, got {a.shape[0]}")
    step = check_positive(dt, "dt")
    zero = np.zeros(a.shape[1])
    v0 = (
        zero if start_vel is None else check_array(start_vel, "start_vel", ("n_dims",), sizes=sizes)
    )
    vf = zero if goal_vel is None else check_array(goal_vel, "goal_vel", ("n_dims",), sizes=sizes)
    return EndpointErrors(
        float(np.linalg.norm(start_velocity(a, step) - v0)),
        float(np.linalg.norm(end_velocity(a, step) - vf)),
    )


def linear_ramp(y: ArrayLike) -> NDArray[np.float64]:
    """The straight line ``y(0) + s (y(T) - y(0))``, ``s = i / (n_steps - 1)``, on y's grid.

    Args:
        y: shape ``(n_steps, n_dims)`` with ``n_steps >= 2``.

    Returns:
        shape ``(n_steps, n_dims)``.
    """
    a = check_array(y, "y", (None, None))
    if a.shape[0] < 2:
        raise ShapeError(f"y: need at least 2 samples, got {a.shape[0]}")
    s = np.linspace(0.0, 1.0, a.shape[0])[:, None]
    return a[0] + s * (a[-1] - a[0])


def ramp_shape_error(y: ArrayLike, y_ref: ArrayLike) -> float:
    """:func:`rmse` of the two trajectories with their own linear start-goal ramps removed.

    Args:
        y: shape ``(n_steps, n_dims)``, in [m].
        y_ref: same shape, in [m].

    Returns:
        ``rmse(y - linear_ramp(y), y_ref - linear_ramp(y_ref))`` in [m].
    """
    a, b = _pair(y, y_ref)
    return rmse(a - linear_ramp(a), b - linear_ramp(b))


def similarity_map(y_ref: ArrayLike, start: ArrayLike, goal: ArrayLike) -> SimilarityMap:
    """Carry a 2D reference by the similarity transform that sends its endpoints to new ones.

    With points as complex numbers ``z = x + i y``, the map is ``z -> a z + c`` with
    ``a = (goal - start) / (y_ref(T) - y_ref(0))`` and ``c = start - a y_ref(0)``.

    Args:
        y_ref: shape ``(n_steps, 2)``, in [m], with distinct start and end.
        start: shape ``(2,)``, in [m].
        goal: shape ``(2,)``, in [m].

    Returns:
        ``SimilarityMap(mapped, scale)``: the mapped reference, shape ``(n_steps, 2)``,
        and the scale ``|a|`` (unitless).

    Raises:
        InvalidValueError: the reference starts where it ends (the map is undefined).
    """
    ref = check_array(y_ref, "y_ref", (None, 2))
    s = check_array(start, "start", (2,))
    g = check_array(goal, "goal", (2,))
    z = ref[:, 0] + 1j * ref[:, 1]
    span = z[-1] - z[0]
    if abs(span) == 0.0:
        raise InvalidValueError("y_ref: starts where it ends, no similarity map is defined")
    a = (complex(g[0], g[1]) - complex(s[0], s[1])) / span
    mapped = a * (z - z[0]) + complex(s[0], s[1])
    return SimilarityMap(np.column_stack([mapped.real, mapped.imag]), float(abs(a)))


def similarity_shape_error(
    y: ArrayLike, y_ref: ArrayLike, start: ArrayLike, goal: ArrayLike
) -> float:
    """:func:`rmse` of ``y`` to ``y_ref`` carried onto the requested endpoints (2D only).

    The target is the ideal answer to "draw the demonstrated shape from ``start`` to
    ``goal``": the reference moved, turned and scaled by :func:`similarity_map`. A motion
    that misses its endpoints or drifts back towards the demonstrated ones is penalised.

    Args:
        y: shape ``(n_steps, 2)``, in [m].
        y_ref: same shape, in [m].
        start: requested start, shape ``(2,)``, in [m].
        goal: requested goal, shape ``(2,)``, in [m].

    Returns:
        the distance in [m].
    """
    a, b = _pair(y, y_ref)
    mapped, _ = similarity_map(b, start, goal)
    return rmse(a, mapped)

"""Vectorised rotation helpers on ``(..., 3)`` stacks: axis-angle matrices, cross product.

Used by the forward kinematics and the elbow elevation angle. The inverse kinematics uses
the component-array versions in :mod:`pcaimit.robot.paden_kahan`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["axis_angle_matrix", "cross"]


def axis_angle_matrix(axis: NDArray[np.float64], angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rotation matrices ``Rot(axis, angle)`` by Rodrigues' formula.

    Args:
        axis: unit axis, shape ``(3,)`` or ``(..., 3)``.
        angle: rotation angle in [rad], shape ``(...)``.

    Returns:
        shape ``(..., 3, 3)``: ``I + sin(angle) K + (1 - cos(angle)) K^2``, ``K = [axis]x``.
    """
    axis = np.asarray(axis, dtype=np.float64)
    angle = np.asarray(angle, dtype=np.float64)
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    zero = np.zeros_like(x)
    k = np.stack(
        [
            np.stack([zero, -z, y], axis=-1),
            np.stack([z, zero, -x], axis=-1),
            np.stack([-y, x, zero], axis=-1),
        ],
        axis=-2,
    )
    k2 = k @ k
    s = np.sin(angle)[..., None, None]
    c = np.cos(angle)[..., None, None]
    return np.eye(3) + s * k + (1.0 - c) * k2


def cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``a x b`` over the last axis with broadcasting (faster than ``np.cross`` on stacks)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)

"""The augmented position ``p = [x, y, z, q_E]`` (Eq. 2.4) of joint angles, from the chain."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pcaimit.robot.elbow_elevation import elbow_elevation
from pcaimit.robot.kinematics import ChainGeometry, ChainPose
from pcaimit.robot.rotations import cross

__all__ = ["augmented_at_pose", "augmented_position"]


def augmented_position(
    geometry: ChainGeometry, q: NDArray[np.float64], bend_sign: float
) -> NDArray[np.float64]:
    """Wrist centre and elbow elevation angle (swivel angle) of joint angles.

    ``q_E`` is the angle of the elbow about the shoulder-wrist line, measured from the
    downward vertical (:func:`~pcaimit.robot.elbow_elevation.elbow_elevation`); for an arm
    whose shoulder point is carried by a joint (offset shoulder) the line starts at the
    shoulder point where it is at the posture ``q``. A straight arm uses the elbow's
    bending direction ``bend_sign * (elbow axis x n)``.

    Args:
        geometry: the arm's chain.
        q: joint angles, shape ``(..., 7)`` in [rad].
        bend_sign: ``+1`` or ``-1``, the side the elbow bends to (see ``GeometricIK``).

    Returns:
        shape ``(..., 4)``: wrist centre in [m] in the arm base frame and ``q_E`` in [rad].
    """
    n_joints = max(geometry.parents[p] for p in ("elbow", "wrist")) + 1
    pose = geometry.pose(q, max(n_joints, 4))
    s = geometry.position(pose, "shoulder")
    e = geometry.position(pose, "elbow")
    w = geometry.position(pose, "wrist")
    return augmented_at_pose(geometry, pose, s, e, w, bend_sign)


def augmented_at_pose(
    geometry: ChainGeometry,
    pose: ChainPose,
    s: NDArray[np.float64],
    e: NDArray[np.float64],
    w: NDArray[np.float64],
    bend_sign: float,
) -> NDArray[np.float64]:
    """:func:`augmented_position` from a computed pose (at least 4 joints) and its points.

    Args:
        geometry: the arm's chain.
        pose: :meth:`ChainGeometry.pose` of the postures.
        s, e, w: shoulder, elbow and wrist at the postures, each ``(..., 3)`` in [m].
        bend_sign: ``+1`` or ``-1``, the side the elbow bends to.

    Returns:
        shape ``(..., 4)`` in [m] and [rad].
    """
    n = w - s
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    bend = bend_sign * cross(geometry.world_axis(pose, 3), n)
    q_e = elbow_elevation(s, e, w, bend_direction=bend)
    return np.concatenate([w, q_e[..., None]], axis=-1)

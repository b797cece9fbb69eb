"""Jacobian of the augmented position ``p = [x, y, z, q_E]`` (Eq. 2.4) w.r.t. the joints.

The evolution (Eq. 3.5) optimises coefficients of ``p(t)``; its gradient needs ``dQ/dp``.
The geometric inverse kinematics holds the three wrist joints at fixed values, so ``p``
depends on the first four joints only and ``dq[:4]/dp = (dp/dq[:4])^-1`` frame by frame.

The wrist rows are Pinocchio's frame Jacobian of the wrist; the ``q_E`` row is the chain
rule ``dq_E/dq = dq_E/de . J_elbow + dq_E/dw . J_wrist``, with the gradient of the
(closed-form, vectorised) elevation angle with respect to the elbow and wrist positions by
central differences (error below 1e-8 relative, tested against differences of the whole
forward map).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import UnreachableTargetError
from pcaimit.robot.elbow_elevation import elbow_elevation

if TYPE_CHECKING:
    from pcaimit.robot.arm import Arm

__all__ = ["augmented_jacobian", "inverse_augmented_jacobian"]


def augmented_jacobian(
    arm: Arm, q: NDArray[np.float64], *, step: float = 1e-7
) -> NDArray[np.float64]:
    """``dp/dq`` of the augmented position, shape ``(..., 4, 7)``.

    Args:
        arm: the arm.
        q: joint angles, shape ``(..., 7)`` in [rad] (arm not straight).
        step: finite-difference step in [m] for the gradient of ``q_E``.

    Returns:
        rows ``x, y, z`` in [m/rad], row ``q_E`` dimensionless.
    """
    q = np.asarray(q, dtype=np.float64)
    pts = arm.positions(q)
    J_w = arm.jacobian(q, "wrist")
    J_e = arm.jacobian(q, "elbow")
    # gradient of q_E(s, e, w) w.r.t. e and w: 12 perturbed evaluations in one call
    eye = step * np.eye(3)
    e = np.broadcast_to(pts.elbow[..., None, :], (*pts.elbow.shape[:-1], 3, 3))
    w = np.broadcast_to(pts.wrist[..., None, :], e.shape)
    s = np.broadcast_to(pts.shoulder[..., None, :], e.shape)
    e_pm = np.stack([e + eye, e - eye, e, e])
    w_pm = np.stack([w, w, w + eye, w - eye])
    q_e = elbow_elevation(np.broadcast_to(s, e_pm.shape), e_pm, w_pm)
    grad_e = np.angle(np.exp(1j * (q_e[0] - q_e[1]))) / (2 * step)  # (..., 3)
    grad_w = np.angle(np.exp(1j * (q_e[2] - q_e[3]))) / (2 * step)
    out = np.empty((*q.shape[:-1], 4, q.shape[-1]))
    out[..., :3, :] = J_w
    out[..., 3, :] = np.einsum("...i,...ij->...j", grad_e, J_e) + np.einsum(
        "...i,...ij->...j", grad_w, J_w
    )
    return out


def inverse_augmented_jacobian(arm: Arm, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """``dq/dp`` along a trajectory with the wrist joints held, shape ``(n_steps, 7, 4)``.

    Args:
        arm: the arm.
        q: joint trajectory, shape ``(n_steps, 7)`` in [rad].

    Returns:
        rows of the first four joints ``(dp/dq[:4])^-1``, rows of the wrist joints zero.

    Raises:
        UnreachableTargetError: ``dp/dq[:4]`` is singular at some frame (straight arm),
            naming the frame.
    """
    J = augmented_jacobian(arm, q)[..., :4]  # (n_steps, 4, 4)
    # |det| relative to the product of the column norms (1 for orthogonal columns): a cheap
    # singularity test (an SVD per frame costs as much as the rest of the Jacobian)
    det = np.abs(np.linalg.det(J))
    scale = np.prod(np.linalg.norm(J, axis=-2), axis=-1)
    ratio = det / np.maximum(scale, np.finfo(float).tiny)
    bad = ~np.isfinite(ratio) | (ratio < 1e-10)
    if bad.any():
        frame = int(np.argmax(bad))
        raise UnreachableTargetError(
            f"frame {frame}: the augmented position is singular in the joints (relative "
            f"determinant {ratio[frame]:.3g}; straight arm or vertical shoulder-wrist line)"
        )
    out = np.zeros((*q.shape[:-1], q.shape[-1], 4))
    out[..., :4, :] = np.linalg.inv(J)
    return out

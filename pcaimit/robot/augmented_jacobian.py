"""Jacobian of the augmented position ``p = [x, y, z, q_E]`` (Eq. 2.4) w.r.t. the joints.

The evolution (Eq. 3.5) optimises coefficients of ``p(t)``; its gradient needs ``dQ/dp``.
The geometric inverse kinematics holds the three wrist joints at fixed values, so ``p``
depends on the first four joints only and ``dq[:4]/dp = (dp/dq[:4])^-1`` frame by frame.

The wrist rows are the position Jacobian of the wrist from the chain's screw axes
(:meth:`~pcaimit.robot.kinematics.ChainGeometry.point_jacobian`, vectorised over the
trajectory; it equals Pinocchio's frame Jacobian); the ``q_E`` row is the chain rule
``dq_E/dq = dq_E/de . J_elbow + dq_E/dw . J_wrist`` with the closed-form gradient of the
elevation angle (:func:`_elevation_gradient`; tested against differences of the whole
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
    geo = arm.geometry
    pose = geo.pose(q, max(max(geo.parents[r] for r in ("elbow", "wrist")) + 1, 4))
    shoulder = geo.position(pose, "shoulder")
    elbow = geo.position(pose, "elbow")
    wrist = geo.position(pose, "wrist")
    J_w = geo.point_jacobian(pose, "wrist", wrist)
    J_e = geo.point_jacobian(pose, "elbow", elbow)
    grad_e, grad_w = _elevation_gradient(shoulder, elbow, wrist, step)
    out = np.empty((*q.shape[:-1], 4, q.shape[-1]))
    out[..., :3, :] = J_w
    out[..., 3, :] = np.einsum("...i,...ij->...j", grad_e, J_e) + np.einsum(
        "...i,...ij->...j", grad_w, J_w
    )
    return out


def _elevation_gradient(
    s: NDArray[np.float64],
    e: NDArray[np.float64],
    w: NDArray[np.float64],
    step: float,
    *,
    numeric: bool = False,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``dq_E/de`` and ``dq_E/dw``, each ``(..., 3)``.

    With ``a = e - s``, ``n = (w - s)/|w - s|`` and ``g`` the downward vertical, the
    projections onto the plane normal to ``n`` drop out of the dot products and
    ``q_E = atan2(N, D)``, ``N = a . (n x g)``, ``D = a . g - (g . n)(a . n)`` (the common
    factor ``1/|u|`` cancels in ``atan2``). Hence, with ``S = N^2 + D^2``::

        dq_E/da = (D (n x g) - N (g - (g . n) n)) / S
        dq_E/dn = (D (g x a) + N ((a . n) g + (g . n) a)) / S
        dq_E/dw = (I - n n^T) / |w - s| . dq_E/dn

    Near a vertical shoulder-wrist line (where the definition switches to its fallback)
    central differences of :func:`elbow_elevation` are used instead (also with
    ``numeric=True``).
    """
    g = np.array([0.0, 0.0, -1.0])
    a = e - s
    r = w - s
    rho = np.linalg.norm(r, axis=-1, keepdims=True)
    n = r / rho
    gn = n[..., 2:3] * g[2]
    an = np.sum(a * n, axis=-1, keepdims=True)
    n_x_g = np.cross(n, g)
    N = np.sum(a * n_x_g, axis=-1, keepdims=True)
    D = a[..., 2:3] * g[2] - gn * an
    S = N * N + D * D
    u_norm = np.sqrt(np.maximum(1.0 - gn * gn, 0.0))
    regular = np.all(u_norm > 1e-3) and np.all(S > 1e-12 * np.sum(a * a, axis=-1, keepdims=True))
    if regular and not numeric:
        grad_e = (D * n_x_g - N * (g - gn * n)) / S
        dn = (D * np.cross(g, a) + N * (an * g + gn * a)) / S
        grad_w = (dn - np.sum(dn * n, axis=-1, keepdims=True) * n) / rho
        return grad_e, grad_w
    eye = step * np.eye(3)
    E = np.broadcast_to(e[..., None, :], (*e.shape[:-1], 3, 3))
    W = np.broadcast_to(w[..., None, :], E.shape)
    Sh = np.broadcast_to(s[..., None, :], E.shape)
    q_e = elbow_elevation(
        np.broadcast_to(Sh, (4, *E.shape)),
        np.stack([E + eye, E - eye, E, E]),
        np.stack([W, W, W + eye, W - eye]),
    )
    grad_e = np.angle(np.exp(1j * (q_e[0] - q_e[1]))) / (2 * step)
    grad_w = np.angle(np.exp(1j * (q_e[2] - q_e[3]))) / (2 * step)
    return grad_e, grad_w


def inverse_augmented_jacobian(arm: Arm, q: NDArray[np.float64]) -> NDArray[np.float64]:
    """``dq/dp`` along a trajectory with the wrist joints held, shape ``(n_steps, 7, 4)``.

    Args:
        arm: the arm.
        q: joint trajectory, shape ``(n_steps, 7)`` in [rad].

    Returns:
        rows of the first four joints ``(dp/dq[:4])^-1``, rows of the wrist joints zero.

    Raises:
        UnreachableTargetError: ``dp/dq[:4]`` is singular at some frame (straight arm),
            listing the singular frames.
    """
    J = augmented_jacobian(arm, q)[..., :4]  # (n_steps, 4, 4)
    # |det| relative to the product of the column norms (1 for orthogonal columns): a cheap
    # singularity test (an SVD per frame costs as much as the rest of the Jacobian)
    det = np.abs(np.linalg.det(J))
    scale = np.prod(np.linalg.norm(J, axis=-2), axis=-1)
    ratio = det / np.maximum(scale, np.finfo(float).tiny)
    bad = ~np.isfinite(ratio) | (ratio < 1e-10)
    if bad.any():
        frames = [int(i) for i in np.flatnonzero(bad)]
        raise UnreachableTargetError(
            frames,
            [
                f"the augmented position is singular in the joints (relative determinant "
                f"{ratio[i]:.3g}; straight arm or vertical shoulder-wrist line)"
                for i in frames
            ],
            n_targets=bad.size,
            source="augmented Jacobian",
        )
    out = np.zeros((*q.shape[:-1], q.shape[-1], 4))
    out[..., :4, :] = np.linalg.inv(J)
    return out

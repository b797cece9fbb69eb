"""Jacobian of the augmented position ``p = [x, y, z, q_E]`` (Eq. 2.4) w.r.t. the joints.

The evolution (Eq. 3.5) optimises coefficients of ``p(t)``; its gradient needs ``dQ/dp``.
The geometric inverse kinematics holds the three wrist joints at fixed values, so ``p``
depends on the first four joints only and ``dq[:4]/dp = (dp/dq[:4])^-1`` frame by frame.

The wrist rows are the position Jacobian of the wrist from the chain's screw axes
(:meth:`~pcaimit.robot.kinematics.ChainGeometry.point_jacobian`, vectorised over the
trajectory; it equals Pinocchio's frame Jacobian); the ``q_E`` row is the chain rule
``dq_E/dq = dq_E/de . J_elbow + dq_E/dw . J_wrist`` with the closed-form gradient of the
elevation angle (``elbow_elevation_gradient`` of :mod:`pcaimit.robot.elbow_elevation`;
tested against differences of the whole forward map).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import UnreachableTargetError
from pcaimit.robot.compiled_kernels import Backend, backend, kernels
from pcaimit.robot.elbow_elevation import elbow_elevation_gradient
from pcaimit.robot.kinematics import ChainGeometry, ChainPose

if TYPE_CHECKING:
    from pcaimit.robot.arm import Arm

__all__ = [
    "SINGULAR_RATIO",
    "augmented_jacobian",
    "chain_augmented_jacobian",
    "inverse_augmented_jacobian",
    "jacobian_at_pose",
]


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
    return chain_augmented_jacobian(arm.geometry, np.asarray(q, dtype=np.float64), step=step)


def chain_augmented_jacobian(
    geo: ChainGeometry, q: NDArray[np.float64], *, step: float = 1e-7
) -> NDArray[np.float64]:
    """:func:`augmented_jacobian` from the chain's screw axes, shape ``(..., 4, 7)``.

    A shoulder point carried by a joint (an offset shoulder) moves too: since ``q_E``
    depends on ``e - s`` and ``w - s`` only, ``dq_E/ds = -(dq_E/de + dq_E/dw)``.

    Args:
        geo: the arm's chain.
        q: joint angles, shape ``(..., 7)`` in [rad] (arm not straight).
        step: finite-difference step in [m] for the gradient of ``q_E``.
    """
    pose = geo.pose(q, max(max(geo.parents[r] for r in ("elbow", "wrist")) + 1, 4))
    shoulder = geo.position(pose, "shoulder")
    elbow = geo.position(pose, "elbow")
    wrist = geo.position(pose, "wrist")
    return jacobian_at_pose(geo, pose, shoulder, elbow, wrist, step=step)


def jacobian_at_pose(
    geo: ChainGeometry,
    pose: ChainPose,
    shoulder: NDArray[np.float64],
    elbow: NDArray[np.float64],
    wrist: NDArray[np.float64],
    *,
    step: float = 1e-7,
) -> NDArray[np.float64]:
    """:func:`chain_augmented_jacobian` at a computed pose and points, ``(..., 4, n_joints)``.

    Args:
        geo: the arm's chain.
        pose: :meth:`ChainGeometry.pose` of the postures.
        shoulder, elbow, wrist: the points at the postures, each ``(..., 3)`` in [m].
        step: finite-difference step in [m] for the gradient of ``q_E``.
    """
    q_shape = (*pose.translations.shape[:-2], len(geo.axes))
    J_w = geo.point_jacobian(pose, "wrist", wrist)
    J_e = geo.point_jacobian(pose, "elbow", elbow)
    grad_e, grad_w = elbow_elevation_gradient(shoulder, elbow, wrist, step)
    out = np.empty((*q_shape[:-1], 4, q_shape[-1]))
    out[..., :3, :] = J_w
    out[..., 3, :] = np.einsum("...i,...ij->...j", grad_e, J_e) + np.einsum(
        "...i,...ij->...j", grad_w, J_w
    )
    if geo.parents["shoulder"] >= 0:
        J_s = geo.point_jacobian(pose, "shoulder", shoulder)
        out[..., 3, :] -= np.einsum("...i,...ij->...j", grad_e + grad_w, J_s)
    return out


def inverse_augmented_jacobian(
    arm: Arm, q: NDArray[np.float64], *, implementation: Backend | None = None
) -> NDArray[np.float64]:
    """``dq/dp`` along a trajectory with the wrist joints held, shape ``(n_steps, 7, 4)``.

    Args:
        arm: the arm.
        q: joint trajectory, shape ``(n_steps, 7)`` in [rad].
        implementation: ``"numba"`` (the compiled kernel of :mod:`pcaimit.robot.ik_kernels`,
            for a shoulder not carried by a joint; otherwise, and near a vertical
            shoulder-wrist line, the numpy path) or ``"numpy"``; default
            :func:`pcaimit.robot.compiled_kernels.backend`.

    Returns:
        rows of the first four joints ``(dp/dq[:4])^-1``, rows of the wrist joints zero.

    Raises:
        UnreachableTargetError: ``dp/dq[:4]`` is singular at some frame (straight arm),
            listing the singular frames.
    """
    geo = arm.geometry
    module = kernels() if (implementation or backend()) == "numba" else None
    if module is not None and geo.parents["shoulder"] < 0 and q.ndim == 2:
        jinv, ratio, regular = module.inverse_augmented_jacobian_kernel(
            np.array(q, dtype=np.float64, order="C"), *geo.jacobian_kernel_arguments()
        )
        if regular:
            _check_singular(ratio)
            return jinv
    J = augmented_jacobian(arm, q)[..., :4]  # (n_steps, 4, 4)
    # |det| relative to the product of the column norms (1 for orthogonal columns): a cheap
    # singularity test (an SVD per frame costs as much as the rest of the Jacobian)
    det = np.abs(np.linalg.det(J))
    scale = np.prod(np.linalg.norm(J, axis=-2), axis=-1)
    _check_singular(det / np.maximum(scale, np.finfo(float).tiny))
    out = np.zeros((*q.shape[:-1], q.shape[-1], 4))
    out[..., :4, :] = np.linalg.inv(J)
    return out


#: Below this ``|det J| / prod(column norms)`` the augmented position counts as singular.
SINGULAR_RATIO = 1e-10


def _check_singular(ratio: NDArray[np.float64]) -> None:
    """Raise where ``|det J| / prod(column norms)`` is below :data:`SINGULAR_RATIO` or not
    finite."""
    bad = ~np.isfinite(ratio) | (ratio < SINGULAR_RATIO)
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

"""Vectorised forward kinematics of the arm's named points (product of exponentials).

The chain is read once from the Pinocchio model at the zero posture: joint ``i`` turns
about the unit axis ``axes[i]`` through the point ``origins[i]`` (both in the arm base
frame at ``q = 0``), so a point ``x0`` carried by joint ``j`` moves to

    x(q) = G_0(q_0) G_1(q_1) ... G_j(q_j) x0,   G_i(t): x -> c_i + Rot(b_i, t) (x - c_i)

which numpy evaluates over a whole trajectory at once (Pinocchio would need one call per
posture); tests check it against ``pin.forwardKinematics``.
The arm base frame has its origin at the shoulder centre and the axes of the model's world
frame (for the bundled arm: the torso, x forward, y left, z up).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pcaimit.robot.rotations import axis_angle_matrix

__all__ = ["ChainGeometry", "ChainPose"]


def _read_only(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class ChainPose:
    """Accumulated rigid motions after each joint, for a stack of postures.

    Attributes:
        rotations: ``R_0..R_j`` of ``G_0 ... G_i``, shape ``(..., 7, 3, 3)``.
        translations: their translations in [m], shape ``(..., 7, 3)``.
    """

    rotations: NDArray[np.float64]
    translations: NDArray[np.float64]


@dataclass(frozen=True)
class ChainGeometry:
    """Screw axes of the 7 joints and the named points, at ``q = 0``, in the arm base frame.

    Attributes:
        axes: unit joint axes ``b_i``, shape ``(7, 3)``.
        origins: a point ``c_i`` on each axis in [m], shape ``(7, 3)``.
        points: role -> position at ``q = 0`` in [m], shape ``(3,)``.
        parents: role -> index (0..6) of the last joint that moves the point, -1 if none.
    """

    axes: NDArray[np.float64]
    origins: NDArray[np.float64]
    points: Mapping[str, NDArray[np.float64]]
    parents: Mapping[str, int]

    @classmethod
    def from_model(cls, model: pin.Model, frame_ids: Mapping[str, int]) -> ChainGeometry:
        """Read the chain of a 7-joint serial ``model`` (joints 1..7) at ``q = 0``.

        Args:
            model: reduced model from :func:`pcaimit.robot.urdf_loading.load_arm_model`.
            frame_ids: role -> frame id; must contain ``"shoulder"``.
        """
        data = model.createData()
        q0 = np.zeros(model.nq)
        pin.forwardKinematics(model, data, q0)
        pin.updateFramePlacements(model, data)
        shoulder = np.array(data.oMf[frame_ids["shoulder"]].translation)
        axes = np.empty((model.njoints - 1, 3))
        origins = np.empty((model.njoints - 1, 3))
        for i in range(1, model.njoints):
            joint = model.joints[i]
            jdata = joint.createData()
            joint.calc(jdata, np.zeros(joint.nq))
            local_axis = np.array(jdata.S).reshape(6, -1)[3:, 0]
            placement = data.oMi[i]
            axes[i - 1] = placement.rotation @ local_axis
            origins[i - 1] = placement.translation - shoulder
        axes /= np.linalg.norm(axes, axis=1, keepdims=True)
        points = {
            role: _read_only(np.array(data.oMf[fid].translation) - shoulder)
            for role, fid in frame_ids.items()
        }
        parents = {role: int(model.frames[fid].parentJoint) - 1 for role, fid in frame_ids.items()}
        return cls(
            axes=_read_only(axes),
            origins=_read_only(origins),
            points=MappingProxyType(points),
            parents=MappingProxyType(parents),
        )

    def jacobian_kernel_arguments(self) -> tuple[Any, ...]:
        """The arguments of :func:`pcaimit.robot.ik_kernels.inverse_augmented_jacobian_kernel`
        after ``q``: the axes and origins ``(7, 3)``, the elbow and wrist at ``q = 0``
        ``(3,)`` in [m] and the joints that carry them."""
        points, parents = self.points, self.parents
        return (
            self.axes,
            self.origins,
            points["elbow"],
            points["wrist"],
            parents["elbow"],
            parents["wrist"],
        )

    def pose(self, q: NDArray[np.float64], n_joints: int = 7) -> ChainPose:
        """Accumulated motions ``G_0 ... G_i`` for ``i < n_joints``.

        Args:
            q: joint angles in [rad], shape ``(..., 7)``.
            n_joints: how many joints to accumulate (points carried by early joints need
                fewer).
        """
        lead = q.shape[:-1]
        rotations = np.empty((*lead, n_joints, 3, 3))
        translations = np.empty((*lead, n_joints, 3))
        r_acc = np.broadcast_to(np.eye(3), (*lead, 3, 3))
        t_acc = np.zeros((*lead, 3))
        for i in range(n_joints):
            r_i = axis_angle_matrix(self.axes[i], q[..., i])
            c = self.origins[i]
            # G_acc * G_i: R = R_acc R_i, t = t_acc + R_acc (c - R_i c)
            t_acc = t_acc + np.einsum("...jk,...k->...j", r_acc, c - r_i @ c)
            r_acc = r_acc @ r_i
            rotations[..., i, :, :] = r_acc
            translations[..., i, :] = t_acc
        return ChainPose(rotations=rotations, translations=translations)

    def position(self, pose: ChainPose, role: str) -> NDArray[np.float64]:
        """Position of the named point in [m], shape ``(..., 3)``, from a :class:`ChainPose`."""
        x0 = self.points[role]
        j = self.parents[role]
        if j < 0:
            return np.broadcast_to(x0, (*pose.translations.shape[:-2], 3)).copy()
        r = pose.rotations[..., j, :, :]
        return np.einsum("...jk,k->...j", r, x0) + pose.translations[..., j, :]

    def point_jacobian(
        self, pose: ChainPose, role: str, x: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """Position Jacobian of a named point, vectorised: ``J[:, i] = a_i x (x - o_i)``.

        ``a_i`` is the world axis of joint ``i`` and ``o_i`` a world point on it (joint ``i``
        leaves the points of its own axis fixed, so ``o_i = G_0..i c_i``); joints after the
        point's parent do not move it. Agrees with Pinocchio's ``LOCAL_WORLD_ALIGNED``
        frame Jacobian (tested).

        Args:
            pose: from :meth:`pose` with at least ``parents[role] + 1`` joints.
            role: the point.
            x: its position if already computed, shape ``(..., 3)``.

        Returns:
            shape ``(..., 3, 7)`` in [m/rad].
        """
        lead = pose.translations.shape[:-2]
        x = self.position(pose, role) if x is None else x
        J = np.zeros((*lead, 3, len(self.axes)))
        for i in range(self.parents[role] + 1):
            a = self.world_axis(pose, i)
            o = np.einsum("...jk,k->...j", pose.rotations[..., i, :, :], self.origins[i])
            o = o + pose.translations[..., i, :]
            J[..., :, i] = np.cross(a, x - o)
        return J

    def world_axis(self, pose: ChainPose, i: int) -> NDArray[np.float64]:
        """Axis of joint ``i`` at the posture, shape ``(..., 3)``: ``R_0..i-1 b_i``."""
        if i == 0:
            return np.broadcast_to(self.axes[0], (*pose.translations.shape[:-2], 3)).copy()
        return np.einsum("...jk,k->...j", pose.rotations[..., i - 1, :, :], self.axes[i])

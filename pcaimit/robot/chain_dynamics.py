"""The inertial constants of a serial arm at ``q = 0``, for the compiled RNEA kernel.

:mod:`pcaimit.robot.torque_cost_kernel` moves these constants with the chain's screw axes
(:class:`~pcaimit.robot.kinematics.ChainGeometry`) instead of walking Pinocchio's tree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pcaimit.robot.kinematics import ChainGeometry

__all__ = ["ChainDynamics"]


@dataclass(frozen=True)
class ChainDynamics:
    """The chain's inertial constants at ``q = 0`` in the arm base frame (for the kernel).

    Attributes:
        axes, origins: joint axes and points on them, ``(n, 3)`` (:class:`ChainGeometry`).
        mass: body masses in [kg], ``(n,)``.
        com: centres of mass in [m], ``(n, 3)``.
        inertia: rotational inertias about them in [kg m^2], ``(n, 3, 3)``.
        gravity: in [m/s^2], ``(3,)``.
        armature: rotor inertias in [kg m^2], ``(n,)``.
    """

    axes: NDArray[np.float64]
    origins: NDArray[np.float64]
    mass: NDArray[np.float64]
    com: NDArray[np.float64]
    inertia: NDArray[np.float64]
    gravity: NDArray[np.float64]
    armature: NDArray[np.float64]

    @classmethod
    def from_model(cls, model: pin.Model, geometry: ChainGeometry) -> ChainDynamics:
        """Read a serial chain of revolute joints (joints 1..n of ``model``)."""
        data = model.createData()
        pin.forwardKinematics(model, data, np.zeros(model.nq))
        shoulder = np.array(data.oMi[1].translation) - geometry.origins[0]
        n = model.njoints - 1
        mass, com, inertia = np.empty(n), np.empty((n, 3)), np.empty((n, 3, 3))
        for i in range(n):
            body, placement = model.inertias[i + 1], data.oMi[i + 1]
            rot = np.array(placement.rotation)
            mass[i] = body.mass
            com[i] = rot @ np.array(body.lever) + np.array(placement.translation) - shoulder
            inertia[i] = rot @ np.array(body.inertia) @ rot.T
        return cls(
            axes=np.ascontiguousarray(geometry.axes),
            origins=np.ascontiguousarray(geometry.origins),
            mass=mass,
            com=com,
            inertia=inertia,
            gravity=np.array(model.gravity.linear, dtype=np.float64),
            armature=np.array(model.armature, dtype=np.float64),
        )

"""The arms that ship with pcaimit: a sorted registry of URDFs and how to load them.

| name | URDF (``data/robots/``) | what |
|---|---|---|
| ``hrp2`` | ``hrp2_right_arm.urdf`` | the thesis's robot, a right arm modelled on HRP-2 |
| ``panda`` | ``panda_arm.urdf`` | modelled on the Franka Emika Panda, hanging like a right arm |

The Panda-like arm's kinematics are Franka's published DH parameters and joint limits;
its masses and inertias are approximated.

Every number of both files and its source is in ``data/robots/README.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pcaimit.bundled_data import bundled_path
from pcaimit.errors import NameNotFoundError

__all__ = ["BUNDLED_ARMS", "BundledArm", "bundled_arm", "bundled_arms"]


@dataclass(frozen=True)
class BundledArm:
    """How to load one bundled arm with :meth:`pcaimit.robot.Arm.from_urdf`.

    Attributes:
        name: registry name (``Arm.bundled(name)``).
        urdf: file name under ``data/robots/``.
        joints: the 7 arm joints, shoulder to wrist.
        rest_posture: the common start posture, shape ``(7,)`` in [rad].
        description: one line for listings.
        retarget_iterations: iterations per frame the retargeting of the bundled
            demonstrations needs (``RetargetConfig.iterations``): the Panda-like arm's longer
            segments need up to ~300 where the HRP-2-like arm converges within 100 (with
            400 its results are the same; a larger default would also let a badly aligned
            recording converge to a poor fit instead of failing with advice).
    """

    name: str
    urdf: str
    joints: tuple[str, ...]
    rest_posture: tuple[float, ...]
    description: str
    retarget_iterations: int = 100

    @property
    def path(self) -> Path:
        """The URDF on disk (through :func:`pcaimit.bundled_data.bundled_path`)."""
        return bundled_path("robots", self.urdf)


#: The registry, sorted by name (tested). Every URDF has the frames shoulder, elbow,
#: wrist, thumb and pinky the retargeting needs (Appendix A).
BUNDLED_ARMS: tuple[BundledArm, ...] = (
    BundledArm(
        name="hrp2",
        urdf="hrp2_right_arm.urdf",
        joints=(
            "r_shoulder_pitch",
            "r_shoulder_roll",
            "r_shoulder_yaw",
            "r_elbow_pitch",
            "r_wrist_yaw",
            "r_wrist_pitch",
            "r_wrist_roll",
        ),
        # arm hanging beside the body, elbow bent 25 deg forward, wrist at 0
        rest_posture=(0.0, 0.0, 0.0, float(np.deg2rad(-25.0)), 0.0, 0.0, 0.0),
        description="7-DOF right arm modelled on HRP-2 (the thesis's robot)",
    ),
    BundledArm(
        name="panda",
        urdf="panda_arm.urdf",
        joints=tuple(f"panda_joint{i}" for i in range(1, 8)),
        # upper arm hanging (joint 2 at pi/2), turned so that the elbow bends forward
        # (joint 3 at pi/2), elbow bent 25 deg past the Panda's straightest elbow angle
        # (-0.47 rad, where the two 0.0825 m elbow offsets line up), hand along the forearm
        rest_posture=(0.0, float(np.pi / 2), float(np.pi / 2), -0.9, 0.0, 2.9, 0.0),
        description="7-DOF arm modelled on the Franka Emika Panda, hanging like a right arm",
        retarget_iterations=400,
    ),
)


def bundled_arms() -> tuple[str, ...]:
    """Names of the bundled arms, sorted (``Arm.bundled(name)`` loads one)."""
    return tuple(a.name for a in BUNDLED_ARMS)


def bundled_arm(name: str) -> BundledArm:
    """The registry entry of a bundled arm.

    Raises:
        NameNotFoundError: ``name`` is not a bundled arm (lists the valid names).
    """
    for entry in BUNDLED_ARMS:
        if entry.name == name:
            return entry
    raise NameNotFoundError("bundled arm", name, bundled_arms(), where="pcaimit")

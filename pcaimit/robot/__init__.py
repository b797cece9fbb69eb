"""The robot arm: augmented position, geometric IK, inverse dynamics and torque cost.

``Arm.default()`` is the bundled 7-DOF right arm modelled on HRP-2, ``Arm.bundled("panda")``
one modelled on the Franka Panda (:func:`bundled_arms` lists them); ``Arm.from_urdf`` and
:func:`load_robot` (a robot JSON) load other 7-DOF arms. See :mod:`pcaimit.robot.arm` for
the frames and units.
"""

from pcaimit.robot.arm import Arm, ArmPoints
from pcaimit.robot.bundled_arms import BundledArm, bundled_arms
from pcaimit.robot.elbow_elevation import elbow_elevation
from pcaimit.robot.inverse_kinematics import Reach
from pcaimit.robot.robot_file import load_robot
from pcaimit.robot.torque_cost import TorqueCost
from pcaimit.robot.urdf_loading import ArmModel

__all__ = [
    "Arm",
    "ArmModel",
    "ArmPoints",
    "BundledArm",
    "Reach",
    "TorqueCost",
    "bundled_arms",
    "elbow_elevation",
    "load_robot",
]

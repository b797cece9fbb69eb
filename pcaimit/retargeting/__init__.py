"""Retargeting human demonstrations to the robot (Section 3.1 and Appendix A).

:func:`retarget` turns one recording (a :class:`~pcaimit.mocap.MarkerSet` or a file) into
the robot's joint and augmented trajectories: the scaled model
(:mod:`~pcaimit.retargeting.scaled_model`), the frame-by-frame minimisation of the
posture objective Eq. A.1-A.4 (:mod:`~pcaimit.retargeting.posture_objective`) and the
time normalisation of Eq. 3.1 (:mod:`~pcaimit.retargeting.retarget_demo`).
:func:`retarget_folder` does it for every file of a folder; :func:`choose_lab_axes` picks
the lab-to-base rotation (``auto``, ``identity`` or a file). Failures raise
:class:`pcaimit.errors.RetargetingError`.
"""

from pcaimit.retargeting.lab_axes import LabAxes, choose_lab_axes
from pcaimit.retargeting.posture_objective import FrameSolution, PostureObjective, WeightedResidual
from pcaimit.retargeting.retarget_config import RetargetConfig
from pcaimit.retargeting.retarget_demo import (
    RetargetedDemo,
    RetargetResiduals,
    retarget,
    retarget_folder,
)
from pcaimit.retargeting.scaled_model import (
    ScaledModel,
    SegmentLengths,
    base_from_lab_axes,
    scale_to_robot,
    segment_lengths,
)

__all__ = [
    "FrameSolution",
    "LabAxes",
    "PostureObjective",
    "RetargetConfig",
    "RetargetResiduals",
    "RetargetedDemo",
    "ScaledModel",
    "SegmentLengths",
    "WeightedResidual",
    "base_from_lab_axes",
    "choose_lab_axes",
    "retarget",
    "retarget_folder",
    "scale_to_robot",
    "segment_lengths",
]

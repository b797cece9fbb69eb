"""Motion-capture input (Section 3.1, step 1): readers, marker map, gap filling, demos.

``read_markers(path)`` reads C3D, TRC and Vicon Nexus CSV files into a :class:`MarkerSet`
(positions in metres, NaN where occluded). A :class:`MarkerMap` says which labels are the
shoulder, elbow, wrist, thumb and pinky; :func:`fill_gaps` fills short occlusion gaps and
refuses long ones. :func:`retarget` turns a recording into the robot's joint and augmented
trajectories (scaled model, Eq. A.1-A.4, Eq. 3.1). :mod:`pcaimit.mocap.synthetic`
generates the bundled (synthetic) reaching demonstrations in ``data/demos``.
"""

from pcaimit.mocap.c3d import read_c3d, write_c3d
from pcaimit.mocap.gap_filling import Gap, fill_gaps, find_gaps
from pcaimit.mocap.marker_map import (
    ARM_POINTS,
    DEFAULT_MARKER_MAP,
    PYOMECA_MARKER_MAP,
    ArmMarkers,
    MarkerMap,
)
from pcaimit.mocap.marker_set import MarkerSet
from pcaimit.mocap.posture_error import FrameSolution, PostureError
from pcaimit.mocap.reader import READERS, read_arm_markers, read_markers
from pcaimit.mocap.retarget_config import RetargetConfig
from pcaimit.mocap.retargeting import (
    RetargetedDemo,
    RetargetingError,
    RetargetResiduals,
    retarget,
    retarget_folder,
)
from pcaimit.mocap.scaled_model import (
    ScaledModel,
    SegmentLengths,
    base_from_lab_axes,
    scale_to_robot,
    segment_lengths,
)
from pcaimit.mocap.trc import read_trc, write_trc
from pcaimit.mocap.vicon_csv import read_vicon_csv

__all__ = [
    "ARM_POINTS",
    "DEFAULT_MARKER_MAP",
    "PYOMECA_MARKER_MAP",
    "READERS",
    "ArmMarkers",
    "FrameSolution",
    "Gap",
    "MarkerMap",
    "MarkerSet",
    "PostureError",
    "RetargetConfig",
    "RetargetResiduals",
    "RetargetedDemo",
    "RetargetingError",
    "ScaledModel",
    "SegmentLengths",
    "base_from_lab_axes",
    "fill_gaps",
    "find_gaps",
    "read_arm_markers",
    "read_c3d",
    "read_markers",
    "read_trc",
    "read_vicon_csv",
    "retarget",
    "retarget_folder",
    "scale_to_robot",
    "segment_lengths",
    "write_c3d",
    "write_trc",
]

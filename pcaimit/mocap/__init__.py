"""Motion-capture input (Section 3.1, step 1): file readers, marker data, gap filling.

``read_markers(path)`` reads C3D, TRC and Vicon Nexus CSV files into a :class:`MarkerSet`
(positions in metres, NaN where occluded). A :class:`MarkerMap` says which labels are the
shoulder, elbow, wrist, thumb and pinky (:func:`load_marker_map` reads one from JSON);
:func:`fill_gaps` fills short occlusion gaps and refuses long ones;
:func:`segment_reaches` splits a long recording into rest-to-rest reaches. Retargeting to the
robot (Appendix A) is :mod:`pcaimit.retargeting`; the generator of the bundled synthetic
demonstrations is :mod:`pcaimit.synthetic`.
"""

from pcaimit.mocap.c3d import read_c3d, write_c3d
from pcaimit.mocap.gap_filling import Gap, fill_gaps, find_gaps
from pcaimit.mocap.marker_map import (
    ARM_POINTS,
    DEFAULT_MARKER_MAP,
    PYOMECA_MARKER_MAP,
    ArmMarkers,
    MarkerMap,
    load_marker_map,
)
from pcaimit.mocap.marker_set import MarkerSet
from pcaimit.mocap.reader import READERS, read_arm_markers, read_markers
from pcaimit.mocap.segmentation import (
    ReachSegment,
    SegmentationConfig,
    segment_reaches,
    wrist_speed,
    write_segments,
)
from pcaimit.mocap.trc import read_trc, write_trc
from pcaimit.mocap.vicon_csv import read_vicon_csv

__all__ = [
    "ARM_POINTS",
    "DEFAULT_MARKER_MAP",
    "PYOMECA_MARKER_MAP",
    "READERS",
    "ArmMarkers",
    "Gap",
    "MarkerMap",
    "MarkerSet",
    "ReachSegment",
    "SegmentationConfig",
    "fill_gaps",
    "find_gaps",
    "load_marker_map",
    "read_arm_markers",
    "read_c3d",
    "read_markers",
    "read_trc",
    "read_vicon_csv",
    "segment_reaches",
    "wrist_speed",
    "write_c3d",
    "write_segments",
    "write_trc",
]

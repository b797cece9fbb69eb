"""``read_markers``: one entry point for every supported capture format (Section 3.1, step 1).

The format is chosen by the file extension (case-insensitive): ``.c3d`` (binary, read with
ezc3d), ``.trc`` (OpenSim text) and ``.csv`` (Vicon Nexus export). :func:`read_arm_markers`
adds the marker map and the gap filling, giving the five arm points of every frame.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from pcaimit.errors import MocapFormatError
from pcaimit.mocap.c3d import read_c3d
from pcaimit.mocap.gap_filling import EdgePolicy, fill_gaps
from pcaimit.mocap.marker_map import DEFAULT_MARKER_MAP, ArmMarkers, MarkerMap
from pcaimit.mocap.marker_set import MarkerSet
from pcaimit.mocap.trc import read_trc
from pcaimit.mocap.vicon_csv import read_vicon_csv

__all__ = ["READERS", "read_arm_markers", "read_markers"]

#: Reader of each supported extension (lower case, sorted).
READERS: dict[str, Callable[[Path], MarkerSet]] = {
    ".c3d": read_c3d,
    ".csv": read_vicon_csv,
    ".trc": read_trc,
}


def read_markers(path: str | Path) -> MarkerSet:
    """Read the marker trajectories of a capture file.

    Args:
        path: a ``.c3d``, ``.trc`` or ``.csv`` (Vicon Nexus) file.

    Returns:
        :class:`MarkerSet`: labels, positions ``(n_frames, n_markers, 3)`` in [m] with NaN
        where occluded, rate in [Hz], the source path.

    Raises:
        MocapFormatError: unknown extension, missing, empty, truncated or corrupted file,
            missing header field; the message names the file and what is wrong.
    """
    path = Path(path)
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        raise MocapFormatError(
            f"{path}: unknown motion-capture extension {path.suffix!r}; expected one of "
            f"{sorted(READERS)}"
        )
    if not path.is_file():
        raise MocapFormatError(f"{path}: no such file")
    return reader(path)


def read_arm_markers(
    path: str | Path,
    *,
    marker_map: MarkerMap = DEFAULT_MARKER_MAP,
    max_gap: int = 10,
    edges: EdgePolicy = "hold",
) -> ArmMarkers:
    """Read a file, fill the gaps of the mapped markers, return the five arm points.

    Only the markers the map uses are gap-filled (others may have long gaps without
    harm).

    Args:
        path: a capture file (see :func:`read_markers`).
        marker_map: which labels are shoulder, elbow, wrist, thumb and pinky.
        max_gap: longest occlusion gap filled, in frames.
        edges: gaps at the start/end of the recording: ``"hold"``, ``"trim"`` or
            ``"raise"`` (see :func:`pcaimit.mocap.fill_gaps`).

    Returns:
        :class:`ArmMarkers` in [m], without NaN.

    Raises:
        MocapFormatError: see :func:`read_markers`.
        MarkerNotFoundError: a mapped label is not in the file (the message lists them).
        MarkerGapError: a gap of a mapped marker is longer than ``max_gap``.
    """
    markers = read_markers(path)
    filled = fill_gaps(
        markers.select(marker_map.file_labels(markers)), max_gap=max_gap, edges=edges
    )
    return marker_map.resolve(filled)

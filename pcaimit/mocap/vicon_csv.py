"""Vicon Nexus CSV exports (the ``Trajectories`` section).

Layout of a section (comma-separated; sections are separated by blank lines, an export
may also hold ``Devices`` or ``Model Outputs`` sections, which are skipped)::

    Trajectories
    100                                   <- frame rate in Hz
    ,,Subject:LABEL1,,,Subject:LABEL2,,,  <- one label per 3 columns
    Frame,Sub Frame,X,Y,Z,X,Y,Z           <- column names
    ,,mm,mm,mm,mm,mm,mm                   <- units, one per coordinate column
    1,0,44.16,-276.86,675.70,...          <- data; empty fields are occluded samples

Every data row must hold as many fields as the column-name row: a shorter row means a cut
or corrupted file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pcaimit.errors import MocapFormatError
from pcaimit.mocap._common import build_marker_set, metres_per_unit, parse_float, read_text
from pcaimit.mocap.data_rows import parse_data_rows
from pcaimit.mocap.marker_set import MarkerSet

__all__ = ["read_vicon_csv"]

_SECTION = "Trajectories"


def _check_section_end(rest: list[str], line_no: int, path: Path) -> None:
    """An empty line ends the section, unless frames follow it (a blank or comma-only line
    inside the data: the rest of the recording would be dropped silently)."""
    for k, line in enumerate(rest):
        if not line.strip(", \t"):
            continue
        first = line.split(",")[0].strip()
        if first.isdigit():
            raise MocapFormatError(
                f"{path}: line {line_no} is empty inside the '{_SECTION}' data (frames go on at "
                f"line {line_no + 1 + k}): corrupted"
            )
        return


def read_vicon_csv(path: str | Path) -> MarkerSet:
    """Read the marker trajectories of a Vicon Nexus CSV export.

    Args:
        path: a ``.csv`` file.

    Returns:
        :class:`MarkerSet` in [m] (each column converted from its unit in the units row),
        rate from the line after ``Trajectories``.

    Raises:
        MocapFormatError: empty file, no ``Trajectories`` section, missing rate, label,
            column-name or units row, labels not on every third column, a short or
            non-numeric data row, a unit that is not a length, no valid sample at all.
    """
    path = Path(path)
    lines = read_text(path)
    starts = [i for i, line in enumerate(lines) if line.split(",")[0].strip() == _SECTION]
    if not starts:
        raise MocapFormatError(
            f"{path}: no '{_SECTION}' section (not a Vicon Nexus marker export?)"
        )
    head = starts[0]
    if head + 5 > len(lines):
        raise MocapFormatError(
            f"{path}: the '{_SECTION}' section needs a rate, label, column-name and units "
            "row; the file ends before them (truncated)"
        )
    rate = parse_float(lines[head + 1].split(",")[0], path, f"line {head + 2} (frame rate)")
    if np.isnan(rate):
        raise MocapFormatError(f"{path}: line {head + 2}: the frame rate is missing")
    label_row = lines[head + 2].split(",")
    column_row = [c.strip() for c in lines[head + 3].split(",")]
    unit_row = lines[head + 4].split(",")
    if column_row[:2] != ["Frame", "Sub Frame"]:
        raise MocapFormatError(
            f"{path}: line {head + 4} must start with 'Frame,Sub Frame' (column names), "
            f"got {lines[head + 3][:40]!r}"
        )
    while column_row and not column_row[-1]:
        column_row.pop()
    n_columns = len(column_row)
    n_markers = (n_columns - 2) // 3
    if n_markers == 0 or n_columns != 2 + 3 * n_markers:
        raise MocapFormatError(
            f"{path}: line {head + 4} has {n_columns - 2} coordinate columns, expected a "
            "multiple of 3 (X, Y, Z per marker)"
        )
    names: list[str] = []
    for k in range(n_markers):
        col = 2 + 3 * k
        label = label_row[col].strip() if col < len(label_row) else ""
        if not label:
            raise MocapFormatError(
                f"{path}: line {head + 3}: no marker label above columns {col + 1}-{col + 3}"
            )
        names.append(label)
    scales = np.empty(3 * n_markers)
    for j in range(3 * n_markers):
        unit = unit_row[2 + j] if 2 + j < len(unit_row) else ""
        scales[j] = metres_per_unit(unit, path, f"line {head + 5} (units), column {j + 3}")
    data = lines[head + 5 :]
    end = len(data)
    for k, line in enumerate(data):
        if not line.strip(", \t"):
            _check_section_end(data[k + 1 :], head + 6 + k, path)
            end = k
            break
    if end == 0:
        raise MocapFormatError(f"{path}: the '{_SECTION}' section holds no frames")
    values = parse_data_rows(
        data[:end],
        range(head + 6, head + 6 + end),
        ",",
        n_columns,
        [0, *range(2, n_columns)],  # Frame and the coordinates (Sub Frame is not read)
        path,
        "",
        names={0: "Frame"},
    )
    frame_arr = values[:, 0]
    rows = values[:, 1:]
    if np.isnan(frame_arr).any() or (np.diff(frame_arr) != 1.0).any():
        raise MocapFormatError(f"{path}: Frame column is not consecutive (rows lost or reordered)")
    positions = (rows * scales).reshape(len(rows), n_markers, 3)
    return build_marker_set(names, positions, rate, path)

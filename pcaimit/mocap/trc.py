"""TRC marker files (the OpenSim text format) and a writer for them.

Layout (tab- or comma-separated; the delimiter is taken from the first line)::

    PathFileType  4  (X/Y/Z)  <file name>
    DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  ...
    100       100         652        51          mm     100           ...
    Frame#  Time  ASISl  <empty>  <empty>  ASISr ...
    <empty> <empty> X1  Y1  Z1  X2 ...
    <optional blank line>
    1  0.00  733.70  80.98  191.87 ...

``DataRate``, ``NumFrames``, ``NumMarkers`` and ``Units`` are required. Empty fields are
occluded samples (NaN). A data row with fewer fields than ``2 + 3 * NumMarkers`` means a
cut or corrupted file and raises. Fewer rows than ``NumFrames`` raise with
``strict=True``; otherwise they give a :class:`MocapFormatWarning` and the rows present
are returned (files trimmed by hand, like the pyomeca test file, keep their old header).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from pcaimit.errors import MocapFormatError, MocapFormatWarning
from pcaimit.mocap._common import build_marker_set, metres_per_unit, parse_float, read_text
from pcaimit.mocap.data_rows import parse_data_rows
from pcaimit.mocap.marker_set import MarkerSet

__all__ = ["read_trc", "write_trc"]

_REQUIRED = ("DataRate", "NumFrames", "NumMarkers", "Units")


def _header(lines: list[str], path: Path) -> tuple[str, dict[str, str]]:
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise MocapFormatError(
            f"{path}: not a TRC file (the first line must start with 'PathFileType' and the "
            "file needs 5 header lines)"
        )
    delimiter = "\t" if "\t" in lines[0] else ","
    keys = [k.strip() for k in lines[1].split(delimiter)]
    values = [v.strip() for v in lines[2].split(delimiter)]
    fields = {k: v for k, v in zip(keys, values, strict=False) if k}
    missing = [k for k in _REQUIRED if not fields.get(k)]
    if missing:
        raise MocapFormatError(
            f"{path}: TRC header field(s) {missing} missing or empty (line 2-3 hold "
            f"{sorted(fields)})"
        )
    return delimiter, fields


def _int_field(fields: dict[str, str], key: str, path: Path) -> int:
    try:
        value = int(float(fields[key]))
    except ValueError:
        raise MocapFormatError(
            f"{path}: TRC header {key} = {fields[key]!r} is not a number"
        ) from None
    if value < 0:
        raise MocapFormatError(f"{path}: TRC header {key} = {value} is negative")
    return value


def read_trc(path: str | Path, *, strict: bool = False) -> MarkerSet:
    """Read a TRC file.

    Args:
        path: a ``.trc`` file.
        strict: raise (instead of warning) when the file holds fewer data rows than its
            ``NumFrames`` header field announces.

    Returns:
        :class:`MarkerSet` in [m] (converted from the ``Units`` field), rate ``DataRate``.

    Raises:
        MocapFormatError: empty or non-TRC file, missing header field, labels that do not
            match ``NumMarkers``, a short, non-numeric or out-of-order data row, an unknown
            unit, no valid sample at all.
    """
    path = Path(path)
    lines = read_text(path)
    delimiter, fields = _header(lines, path)
    n_markers = _int_field(fields, "NumMarkers", path)
    n_frames_header = _int_field(fields, "NumFrames", path)
    rate = parse_float(fields["DataRate"], path, "TRC header DataRate")
    scale = metres_per_unit(fields["Units"], path, "TRC header Units")
    label_fields = lines[3].split(delimiter)
    if len(label_fields) < 2 or label_fields[0].strip() != "Frame#":
        raise MocapFormatError(f"{path}: line 4 must start with 'Frame#' and 'Time'")
    names = [f.strip() for f in label_fields[2:] if f.strip()]
    if len(names) != n_markers:
        raise MocapFormatError(
            f"{path}: line 4 names {len(names)} markers but NumMarkers is {n_markers}"
        )
    width = 2 + 3 * n_markers
    data = [
        (line_no, line)
        for line_no, line in enumerate(lines[5:], start=6)
        if line.strip(delimiter + " \t")
    ]
    if not data:
        raise MocapFormatError(f"{path}: the file holds no data rows")
    values = parse_data_rows(
        [line for _, line in data],
        [line_no for line_no, _ in data],
        delimiter,
        width,
        [0, *range(2, width)],  # Frame# and the coordinates (Time is not read)
        path,
        f"Frame#, Time, 3 x {n_markers} values",
        names={0: "Frame#"},
    )
    frames = values[:, 0]
    rows = values[:, 1:]
    if np.isnan(frames).any() or (np.diff(frames) != 1.0).any():
        raise MocapFormatError(f"{path}: Frame# column is not consecutive (rows lost or reordered)")
    if len(rows) != n_frames_header:
        message = (
            f"{path}: header NumFrames = {n_frames_header} but the file holds {len(rows)} data rows"
        )
        if strict or len(rows) > n_frames_header:
            raise MocapFormatError(message)
        warnings.warn(message + "; reading the rows present", MocapFormatWarning, stacklevel=2)
    positions = rows.reshape(len(rows), n_markers, 3) * scale
    return build_marker_set(names, positions, rate, path)


def write_trc(path: str | Path, markers: MarkerSet, *, unit: str = "mm") -> Path:
    """Write ``markers`` as a tab-separated TRC file (occluded samples as empty fields).

    Args:
        path: destination (``.trc``).
        markers: positions in [m].
        unit: the ``Units`` field; positions are converted to it.

    Returns:
        the path written.
    """
    path = Path(path)
    scale = metres_per_unit(unit, path, "unit")
    n = markers.n_markers
    out = [
        f"PathFileType\t4\t(X/Y/Z)\t{path.name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
        "OrigDataStartFrame\tOrigNumFrames",
        f"{markers.rate:g}\t{markers.rate:g}\t{markers.n_frames}\t{n}\t{unit}\t"
        f"{markers.rate:g}\t1\t{markers.n_frames}",
        "Frame#\tTime\t" + "\t".join(f"{name}\t\t" for name in markers.names),
        "\t\t" + "\t".join(f"X{k}\tY{k}\tZ{k}" for k in range(1, n + 1)),
        "",
    ]
    xyz = markers.positions / scale
    for i in range(markers.n_frames):
        values = ["" if np.isnan(v) else f"{v:.6f}" for v in xyz[i].ravel()]
        out.append(f"{i + 1}\t{i / markers.rate:.6f}\t" + "\t".join(values))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(out) + "\n", encoding="utf-8")
    return path

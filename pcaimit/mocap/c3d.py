"""C3D marker files (read with ``ezc3d``) and the writer used for the bundled demonstrations.

The reader takes the labels from ``POINT:LABELS`` (and ``LABELS2``, ... for more than 255
markers), the rate from ``POINT:RATE`` and the length unit from ``POINT:UNITS``, and
converts the positions to [m]. Samples with a negative residual are invalid (occluded) in
the C3D standard and become NaN.

``ezc3d`` reads a file cut at a frame boundary without complaint (it returns the frames
present) and can crash the interpreter on some corrupted parameter sections, so the
reader first walks the parameter section itself (the block structure of the C3D format:
name lengths, group ids, types, dimensions, offsets all within the section) and afterwards
compares the number of frames read with the header's.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import ezc3d
import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import MocapFormatError
from pcaimit.mocap._common import build_marker_set, metres_per_unit, read_bytes
from pcaimit.mocap.marker_set import MarkerSet

__all__ = ["read_c3d", "write_c3d"]

_BLOCK = 512
_PROCESSORS = {84: "<", 85: "<", 86: ">"}  # Intel, DEC (little-endian ints), MIPS
_PARAM_TYPES = {-1, 1, 2, 4}  # char, byte, int16, float32


def _check_structure(data: bytes, path: Path) -> int:
    """Walk the header and parameter section; raise on anything out of bounds.

    Returns:
        the number of frames the raw header announces (``last - first + 1``; 0 when the
        16-bit header field overflowed and the count must come from the parameters).
    """
    if len(data) < 2 * _BLOCK:
        raise MocapFormatError(
            f"{path}: {len(data)} bytes, shorter than a C3D header and parameter block "
            f"({2 * _BLOCK} bytes): truncated or not a C3D file"
        )
    if data[1] != 0x50:
        raise MocapFormatError(
            f"{path}: byte 2 is {data[1]:#04x}, expected 0x50 (the C3D signature): "
            "corrupted or not a C3D file"
        )
    start = (data[0] - 1) * _BLOCK
    if data[0] < 2 or start + 4 > len(data):
        raise MocapFormatError(
            f"{path}: header points to parameter block {data[0]}, outside the file"
        )
    n_blocks, processor = data[start + 2], data[start + 3]
    if processor not in _PROCESSORS:
        raise MocapFormatError(
            f"{path}: processor type {processor} in the parameter section, expected 84, 85 "
            "or 86 (corrupted)"
        )
    end = start + n_blocks * _BLOCK
    if n_blocks == 0 or end > len(data):
        raise MocapFormatError(
            f"{path}: the parameter section announces {n_blocks} blocks of 512 bytes but the "
            f"file ends before them (truncated)"
        )
    endian = _PROCESSORS[processor]
    groups: dict[int, str] = {}
    members: list[tuple[str, int, int, int, list[int]]] = []  # name, group, type, data, dims
    pos = start + 4
    while pos + 2 <= end:
        n_char = struct.unpack_from("b", data, pos)[0]
        if n_char == 0:
            break
        gid = struct.unpack_from("b", data, pos + 1)[0]
        name_end = pos + 2 + abs(n_char)
        if gid == 0 or name_end + 2 > end:
            raise MocapFormatError(f"{path}: corrupted parameter section at byte {pos}")
        name = data[pos + 2 : name_end].decode("latin-1")
        if not name.isprintable():
            name = f"<unprintable name at byte {pos}>"
        offset = struct.unpack_from(endian + "h", data, name_end)[0]
        body = name_end + 2
        if gid < 0:
            groups[-gid] = name.upper()
            need = body + 1 + (data[body] if body < end else 0)
        else:
            if body + 2 > end:
                raise MocapFormatError(f"{path}: parameter {name!r} runs past its section")
            p_type = struct.unpack_from("b", data, body)[0]
            n_dims = data[body + 1]
            if p_type not in _PARAM_TYPES or n_dims > 7 or body + 2 + n_dims > end:
                raise MocapFormatError(
                    f"{path}: parameter {name!r} has type {p_type} and {n_dims} dimensions "
                    "(corrupted parameter section)"
                )
            dims = [data[body + 2 + k] for k in range(n_dims)]
            need = body + 2 + n_dims + abs(p_type) * int(np.prod(dims)) + 1
            if need <= end:
                need += data[need - 1]
            members.append((name.upper(), gid, p_type, body + 2 + n_dims, dims))
        if need > end:
            raise MocapFormatError(
                f"{path}: parameter section entry {name!r} runs past the end of the section "
                "(truncated or corrupted)"
            )
        if offset == 0:
            break
        nxt = name_end + offset  # the offset counts from its own position
        if nxt < need:
            raise MocapFormatError(
                f"{path}: parameter section entry {name!r} points into itself or backwards "
                "(corrupted)"
            )
        pos = nxt
    orphans = sorted(m[0] for m in members if m[1] not in groups)
    if orphans:
        raise MocapFormatError(
            f"{path}: parameters {orphans} belong to no group (corrupted parameter section)"
        )
    params = {(groups[m[1]], m[0]): m for m in members}

    def ints(group: str, name: str) -> list[int] | None:
        entry = params.get((group, name))
        if entry is None or entry[2] not in (1, 2):
            return None
        count = int(np.prod(entry[4]))
        fmt = endian + ("B" if entry[2] == 1 else "h") * count
        return list(struct.unpack_from(fmt, data, entry[3]))

    def count(group: str, name: str) -> int:
        entry = params.get((group, name))
        return -1 if entry is None else int(np.prod(entry[4]) if entry[4] else 1)

    # Consistency checks between header and parameters. Without them ezc3d reads
    # misaligned frames, or crashes the interpreter when ANALOG:SCALE/OFFSET are missing.
    n_points, n_analog_samples = struct.unpack_from(endian + "HH", data, 2)
    used = ints("POINT", "USED")
    if not used or used[0] != n_points:
        raise MocapFormatError(
            f"{path}: the header holds {n_points} points but POINT:USED is "
            f"{used[0] if used else 'missing'} (corrupted)"
        )
    analog_used = ints("ANALOG", "USED")
    n_analogs = analog_used[0] if analog_used else 0
    if n_analog_samples and (n_analogs <= 0 or n_analog_samples % n_analogs):
        raise MocapFormatError(
            f"{path}: the header holds {n_analog_samples} analog samples per frame, which "
            f"ANALOG:USED = {n_analogs} does not divide (corrupted)"
        )
    if n_analogs > 0:
        for name in ("SCALE", "OFFSET"):
            if count("ANALOG", name) < n_analogs:
                raise MocapFormatError(
                    f"{path}: ANALOG:{name} is missing or shorter than ANALOG:USED = "
                    f"{n_analogs} (corrupted)"
                )
    # The data must start after the parameter section: a start block inside the header or
    # the parameters makes the reader decode parameter bytes as coordinates (1e35 m).
    header_start = struct.unpack_from(endian + "H", data, 16)[0]
    param_start = ints("POINT", "DATA_START")
    for where, block in (
        ("header word 9", header_start),
        ("POINT:DATA_START", param_start[0] % 0x10000 if param_start else None),
    ):
        if block is None:
            continue
        if (block - 1) * _BLOCK < end:
            raise MocapFormatError(
                f"{path}: {where} puts the data at block {block}, inside the header and "
                f"parameter section (blocks 1-{end // _BLOCK}): corrupted"
            )
        if (block - 1) * _BLOCK >= len(data):
            raise MocapFormatError(
                f"{path}: {where} puts the data at block {block}, past the end of the file "
                f"({len(data)} bytes): truncated or corrupted"
            )
    first, last = struct.unpack_from(endian + "HH", data, 6)
    return 0 if last == 0xFFFF else max(last - first + 1, 0)


def _point_parameters(c3d: Any, path: Path) -> tuple[float, str, list[str]]:
    """``POINT:RATE``, ``POINT:UNITS`` and the labels (``LABELS``, ``LABELS2``, ...)."""
    group = c3d["parameters"]["POINT"] if "POINT" in c3d["parameters"] else None
    if group is None:
        raise MocapFormatError(f"{path}: C3D parameter group POINT is missing")

    def value(name: str) -> Any:
        if name not in group:
            raise MocapFormatError(f"{path}: C3D parameter POINT:{name} is missing")
        v = group[name]["value"]
        if v is None or len(v) == 0:
            raise MocapFormatError(f"{path}: C3D parameter POINT:{name} is empty")
        return v

    rate = float(np.asarray(value("RATE"), dtype=np.float64).ravel()[0])
    unit = str(value("UNITS")[0])
    labels = [str(s).strip() for s in value("LABELS")]
    k = 2
    while f"LABELS{k}" in group:
        labels.extend(str(s).strip() for s in group[f"LABELS{k}"]["value"])
        k += 1
    return rate, unit, labels


def read_c3d(path: str | Path) -> MarkerSet:
    """Read the 3D points of a C3D file.

    Args:
        path: a ``.c3d`` file.

    Returns:
        :class:`MarkerSet` with positions in [m] (converted from ``POINT:UNITS``), NaN where
        the residual is negative (invalid sample), the rate of ``POINT:RATE``.

    Raises:
        MocapFormatError: empty, truncated (fewer frames than the header announces) or
            corrupted file, missing ``POINT:LABELS``/``RATE``/``UNITS``, labels that do not
            match the number of points, an unknown unit, no valid sample at all.
    """
    path = Path(path)
    data = read_bytes(path)
    expected = _check_structure(data, path)
    try:
        c3d = ezc3d.c3d(str(path))
        points = np.asarray(c3d["data"]["points"], dtype=np.float64)
        residuals = np.asarray(c3d["data"]["meta_points"]["residuals"], dtype=np.float64)
        if expected == 0:  # more than 65535 frames: TRIAL:ACTUAL_END_FIELD (two words)
            low, high = (int(v) for v in c3d["parameters"]["TRIAL"]["ACTUAL_END_FIELD"]["value"])
            expected = low + 65536 * high
    except Exception as exc:  # ezc3d raises OSError, RuntimeError, ... on bad files
        raise MocapFormatError(f"{path}: not a readable C3D file ({exc})") from None
    try:
        rate, unit, labels = _point_parameters(c3d, path)
    except (TypeError, ValueError, KeyError, IndexError) as exc:
        if isinstance(exc, MocapFormatError):
            raise
        raise MocapFormatError(f"{path}: unreadable POINT parameters ({exc})") from None
    if points.ndim != 3 or points.shape[0] < 3:
        raise MocapFormatError(f"{path}: unexpected point array of shape {points.shape}")
    n_points, n_frames = points.shape[1], points.shape[2]
    if len(labels) < n_points:
        raise MocapFormatError(
            f"{path}: POINT:LABELS names {len(labels)} markers but the file holds {n_points}"
        )
    labels = labels[:n_points]
    if n_frames < expected:
        raise MocapFormatError(
            f"{path}: the header announces {expected} frames but the file holds only "
            f"{n_frames}: truncated"
        )
    scale = metres_per_unit(unit, path, "POINT:UNITS")
    xyz: NDArray[np.float64] = np.transpose(points[:3], (2, 1, 0)) * scale
    if residuals.size == n_points * n_frames:
        invalid = residuals.reshape(n_points, n_frames).T < 0.0
        xyz[invalid] = np.nan
    return build_marker_set(labels, xyz, rate, path)


def write_c3d(path: str | Path, markers: MarkerSet, *, unit: str = "mm") -> Path:
    """Write ``markers`` as a C3D file (float data, occluded samples with residual -1).

    Args:
        path: destination, must end in ``.c3d``.
        markers: the positions to write, in [m].
        unit: length unit stored in ``POINT:UNITS``; positions are converted to it.

    Returns:
        the path written.
    """
    path = Path(path)
    if path.suffix.lower() != ".c3d":
        raise MocapFormatError(f"{path}: a C3D file name must end in .c3d")
    scale = metres_per_unit(unit, path, "unit")
    xyz = markers.positions / scale
    invalid = np.asarray(np.isnan(xyz).any(axis=2), dtype=bool)  # (n_frames, n_markers)
    pts = np.ones((4, markers.n_markers, markers.n_frames))
    pts[:3] = np.transpose(np.where(invalid[..., None], np.nan, xyz), (2, 1, 0))
    residuals = np.where(invalid.T, -1.0, 0.0)[None]
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [markers.rate]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = list(markers.names)
    c3d.add_parameter("POINT", "UNITS", [unit])
    c3d["data"]["points"] = pts
    c3d["data"]["meta_points"]["residuals"] = residuals
    path.parent.mkdir(parents=True, exist_ok=True)
    c3d.write(str(path))
    return path

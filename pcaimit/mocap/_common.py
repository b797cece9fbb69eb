"""Helpers shared by the readers: units, text decoding, number parsing, the final checks.

Private to :mod:`pcaimit.mocap`; every function raises :class:`MocapFormatError` naming
the file, never a parser's own exception.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import MocapFormatError
from pcaimit.mocap.marker_set import MarkerSet

__all__ = [
    "METRES_PER_UNIT",
    "build_marker_set",
    "metres_per_unit",
    "parse_float",
    "read_bytes",
    "read_text",
]

#: Length units found in capture files, with their size in [m] (keys lower case).
METRES_PER_UNIT: dict[str, float] = {
    "centimeter": 1e-2,
    "centimeters": 1e-2,
    "centimetre": 1e-2,
    "centimetres": 1e-2,
    "cm": 1e-2,
    "dm": 1e-1,
    "m": 1.0,
    "meter": 1.0,
    "meters": 1.0,
    "metre": 1.0,
    "metres": 1.0,
    "millimeter": 1e-3,
    "millimeters": 1e-3,
    "millimetre": 1e-3,
    "millimetres": 1e-3,
    "mm": 1e-3,
}


def metres_per_unit(unit: str, path: Path, field: str) -> float:
    """Size of ``unit`` in [m]; ``field`` names where the unit was read, for the message."""
    key = unit.strip().lower()
    if not key:
        raise MocapFormatError(f"{path}: {field} is empty; expected a length unit such as 'mm'")
    try:
        return METRES_PER_UNIT[key]
    except KeyError:
        raise MocapFormatError(
            f"{path}: {field} is {unit!r}; expected one of {sorted(set(METRES_PER_UNIT))}"
        ) from None


def read_bytes(path: Path) -> bytes:
    """The file's content; missing, unreadable or empty files raise :class:`MocapFormatError`."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise MocapFormatError(f"{path}: no such file") from None
    except OSError as exc:
        raise MocapFormatError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if not data.strip():
        raise MocapFormatError(f"{path}: the file is empty")
    return data


def read_text(path: Path) -> list[str]:
    """The file's lines (UTF-8, falling back to Latin-1), without line endings."""
    data = read_bytes(path)
    if b"\x00" in data:
        raise MocapFormatError(f"{path}: binary content (NUL bytes) in a text format")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    return text.splitlines()


def parse_float(text: str, path: Path, where: str) -> float:
    """A number from a text field; an empty field is NaN (an occluded sample)."""
    s = text.strip()
    if not s:
        return float("nan")
    try:
        return float(s)
    except ValueError:
        raise MocapFormatError(f"{path}: {where}: {text!r} is not a number") from None


def build_marker_set(
    names: Sequence[str],
    positions: NDArray[np.float64],
    rate: float,
    path: Path,
) -> MarkerSet:
    """Final checks shared by all readers; ``positions`` already in [m].

    Args:
        names: labels, length ``n_markers``.
        positions: shape ``(n_frames, n_markers, 3)`` in [m], NaN where occluded.
        rate: frame rate in [Hz].
        path: the source file (for messages).

    Raises:
        MocapFormatError: no frames, no markers, no valid sample at all, inf values,
            duplicate labels or a non-positive rate.
    """
    if not np.isfinite(rate) or rate <= 0.0:
        raise MocapFormatError(f"{path}: frame rate is {rate!r}; expected a number > 0 Hz")
    if positions.shape[0] == 0:
        raise MocapFormatError(f"{path}: the file holds no frames")
    if positions.shape[1] == 0:
        raise MocapFormatError(f"{path}: the file holds no markers")
    if np.isinf(positions).any():
        raise MocapFormatError(f"{path}: marker positions hold inf values (corrupted?)")
    if not np.isfinite(positions).any():
        raise MocapFormatError(
            f"{path}: every marker sample is missing (NaN everywhere); nothing to read"
        )
    counts: dict[str, int] = {}
    for n in names:
        counts[n] = counts.get(n, 0) + 1
    duplicates = sorted(n for n, c in counts.items() if c > 1)
    if duplicates:
        raise MocapFormatError(f"{path}: duplicate marker labels {duplicates}")
    return MarkerSet(tuple(names), positions, float(rate), path)


def check_field_count(parts: list[str], width: int, path: Path, where: str) -> None:
    """Check that a data row has ``width`` fields, trailing empty ones aside.

    A row with fewer fields is truncated; a row with a non-empty field beyond ``width`` has
    an extra field somewhere, which would shift every later column onto the wrong marker.

    Raises:
        MocapFormatError: names the file, the line and both counts.
    """
    if len(parts) < width:
        raise MocapFormatError(
            f"{path}: {where} has {len(parts)} fields, expected {width}: truncated or corrupted"
        )
    extra = [k for k in range(width, len(parts)) if parts[k].strip()]
    if extra:
        raise MocapFormatError(
            f"{path}: {where} has {extra[-1] + 1} fields, expected {width}: an extra field "
            "shifts every later column (corrupted)"
        )

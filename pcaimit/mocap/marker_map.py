"""Which labels of a file are the arm's shoulder, elbow, wrist, thumb and pinky.

Section 3.1 uses five points per frame. A capture file names its markers after its own
marker protocol, so a :class:`MarkerMap` says which labels make each point; a point may be
the midpoint of several labels (the elbow centre between the two epicondyles, the wrist
between the styloid processes).

Labels are matched exactly first; with ``prefix=None`` a label also matches a file label
that only adds a subject prefix (``"ACRO_tip"`` matches ``"Daphnee:ACRO_tip"``) if that
match is unique. With a ``prefix`` the map looks for ``prefix + label`` only.

A map can be stored as JSON (:func:`load_marker_map`)::

    {"shoulder": "ACRO_tip", "elbow": ["EPICl", "EPICm"], "wrist": ["STYLr", "STYLu"],
     "thumb": "INDEX", "pinky": "LASTC", "prefix": "Daphnee:"}

Every point is required (a label or a list of labels); ``prefix`` is optional.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import InvalidValueError, MarkerMapFormatError, MarkerNotFoundError
from pcaimit.mocap.marker_set import MarkerSet

__all__ = [
    "ARM_POINTS",
    "DEFAULT_MARKER_MAP",
    "PYOMECA_MARKER_MAP",
    "ArmMarkers",
    "MarkerMap",
    "load_marker_map",
]

#: The five points of Section 3.1, in the order of :meth:`ArmMarkers.stacked`.
ARM_POINTS: tuple[str, ...] = ("shoulder", "elbow", "wrist", "thumb", "pinky")


def _labels(value: str | tuple[str, ...]) -> tuple[str, ...]:
    return (value,) if isinstance(value, str) else tuple(value)


@dataclass(frozen=True)
class MarkerMap:
    """Labels of the five arm points; a tuple of several labels means their midpoint.

    Attributes:
        shoulder: label(s) of the shoulder (joint centre or acromion).
        elbow: label(s) of the elbow, e.g. ``("EPICl", "EPICm")``.
        wrist: label(s) of the wrist, e.g. ``("STYLr", "STYLu")``.
        thumb: label(s) on the thumb (radial) side of the hand, beyond the wrist.
        pinky: label(s) on the little-finger (ulnar) side of the hand, beyond the wrist.
        prefix: if set, every label is looked up as ``prefix + label`` exactly; if None,
            a unique ``"<subject>:" + label`` match is accepted too.
    """

    shoulder: tuple[str, ...] = ("SHOULDER",)
    elbow: tuple[str, ...] = ("ELBOW",)
    wrist: tuple[str, ...] = ("WRIST",)
    thumb: tuple[str, ...] = ("THUMB",)
    pinky: tuple[str, ...] = ("PINKY",)
    prefix: str | None = field(default=None)

    def __post_init__(self) -> None:
        for point in ARM_POINTS:
            labels = _labels(getattr(self, point))
            if not labels or any(not isinstance(s, str) or not s for s in labels):
                raise InvalidValueError(
                    f"MarkerMap.{point}: expected one or more non-empty labels, got "
                    f"{getattr(self, point)!r}"
                )
            object.__setattr__(self, point, labels)

    @classmethod
    def from_dict(cls, raw: Mapping[str, Any], *, source: str | Path = "<memory>") -> MarkerMap:
        """A map from its JSON form: each of :data:`ARM_POINTS` a label or a list of labels,
        optional ``prefix`` (a string or null).

        Args:
            raw: the parsed JSON object.
            source: the file it came from (named in the errors).

        Raises:
            MarkerMapFormatError: ``raw`` is not an object, a point is missing, a key is
                unknown, or a value is not a non-empty label or list of labels; ``field``
                is the key at fault.
        """
        if not isinstance(raw, Mapping):
            raise MarkerMapFormatError(
                source, None, f"expected a JSON object of labels, got {type(raw).__name__}"
            )
        known = (*ARM_POINTS, "prefix")
        unknown = [k for k in raw if k not in known]
        if unknown:
            raise MarkerMapFormatError(
                source,
                str(unknown[0]),
                f"unknown key {unknown[0]!r} in the marker map; valid keys: {', '.join(known)}",
            )
        fields: dict[str, Any] = {}
        for point in ARM_POINTS:
            if point not in raw:
                raise MarkerMapFormatError(
                    source, point, f"missing key {point!r} (a label or a list of labels)"
                )
            value = raw[point]
            labels = [value] if isinstance(value, str) else value
            if (
                not isinstance(labels, list)
                or not labels
                or any(not isinstance(s, str) or not s for s in labels)
            ):
                raise MarkerMapFormatError(
                    source,
                    point,
                    f"key {point!r}: expected a non-empty label or list of labels, got {value!r}",
                )
            fields[point] = tuple(labels)
        prefix = raw.get("prefix")
        if prefix is not None and (not isinstance(prefix, str) or not prefix):
            raise MarkerMapFormatError(
                source, "prefix", f"key 'prefix': expected a non-empty string, got {prefix!r}"
            )
        return cls(**fields, prefix=prefix)

    @property
    def labels(self) -> tuple[str, ...]:
        """Every label the map uses (map spelling, without prefix), without repeats."""
        out: list[str] = []
        for point in ARM_POINTS:
            out.extend(s for s in getattr(self, point) if s not in out)
        return tuple(out)

    def file_label(self, label: str, markers: MarkerSet) -> str:
        """The label in ``markers`` that ``label`` of this map refers to.

        Raises:
            MarkerNotFoundError: not in the file (or ambiguous); lists the file's labels.
        """
        if self.prefix is not None:
            candidates = [self.prefix + label] if self.prefix + label in markers.names else []
        elif label in markers.names:
            candidates = [label]
        else:
            candidates = [n for n in markers.names if n.rsplit(":", 1)[-1] == label]
        if len(candidates) == 1:
            return candidates[0]
        wanted = label if self.prefix is None else self.prefix + label
        raise MarkerNotFoundError(markers.source, wanted, markers.names, matches=candidates)

    def file_labels(self, markers: MarkerSet) -> tuple[str, ...]:
        """The labels of ``markers`` that the map uses, in the order of :attr:`labels`.

        Raises:
            MarkerNotFoundError: one or more labels are missing (all are named, with the
                labels the file does have) or ambiguous.
        """
        found: list[str] = []
        missing: list[str] = []
        for label in self.labels:
            try:
                found.append(self.file_label(label, markers))
            except MarkerNotFoundError as exc:
                if exc.matches:
                    raise
                missing.append(exc.name)
        if missing:
            raise MarkerNotFoundError(markers.source, missing[0], markers.names, missing=missing)
        return tuple(found)

    def resolve(self, markers: MarkerSet) -> ArmMarkers:
        """The five arm points of every frame.

        Args:
            markers: a recording holding all labels of the map (gaps filled or not; a
                midpoint is NaN where one of its markers is).

        Returns:
            :class:`ArmMarkers` with positions in [m].

        Raises:
            MarkerNotFoundError: a label is missing; the message lists the file's labels.
        """
        lookup = dict(zip(self.labels, self.file_labels(markers), strict=True))
        points = {
            point: np.mean(
                [markers.marker(lookup[s]) for s in getattr(self, point)],
                axis=0,
            )
            for point in ARM_POINTS
        }
        return ArmMarkers(**points, rate=markers.rate, source=markers.source)


@dataclass(frozen=True)
class ArmMarkers:
    """The five arm points of Section 3.1 for every frame of one recording.

    Attributes:
        shoulder, elbow, wrist, thumb, pinky: each shape ``(n_frames, 3)``, in [m], NaN
            where occluded.
        rate: frame rate in [Hz].
        source: the file they were read from.
    """

    shoulder: NDArray[np.float64]
    elbow: NDArray[np.float64]
    wrist: NDArray[np.float64]
    thumb: NDArray[np.float64]
    pinky: NDArray[np.float64]
    rate: float
    source: Path

    def __post_init__(self) -> None:
        n = None
        for point in ARM_POINTS:
            arr = np.array(getattr(self, point), dtype=np.float64)
            if arr.ndim != 2 or arr.shape[1] != 3 or (n is not None and arr.shape[0] != n):
                raise InvalidValueError(
                    f"ArmMarkers.{point}: expected shape (n_frames, 3) like the others, got "
                    f"{arr.shape}"
                )
            n = arr.shape[0]
            arr.setflags(write=False)
            object.__setattr__(self, point, arr)

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.wrist.shape[0])

    def stacked(self) -> NDArray[np.float64]:
        """Shape ``(n_frames, 5, 3)`` in [m], points in the order of :data:`ARM_POINTS`."""
        return np.stack([getattr(self, p) for p in ARM_POINTS], axis=1)


#: Map for the bundled demonstrations (``data/demos``): one marker per point.
DEFAULT_MARKER_MAP = MarkerMap()

#: Map for the pyomeca upper-limb marker set (the lab recordings behind PCAIMIT_MOCAP_FIXTURES):
#: acromion tip, midpoint of the epicondyles, midpoint of the radial and ulnar styloids,
#: 2nd and 5th metacarpal heads.
PYOMECA_MARKER_MAP = MarkerMap(
    shoulder=("ACRO_tip",),
    elbow=("EPICl", "EPICm"),
    wrist=("STYLr", "STYLu"),
    thumb=("INDEX",),
    pinky=("LASTC",),
)


def load_marker_map(path: str | Path) -> MarkerMap:
    """Read a marker map from a JSON file (see the module docstring for the format).

    Raises:
        MarkerMapFormatError: the file cannot be read or is not JSON (``field`` None), or
            a key is missing, unknown or malformed (``field`` names it).
    """
    path = Path(path)
    try:
        raw = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MarkerMapFormatError(path, None, f"cannot read the marker map JSON ({exc})") from None
    return MarkerMap.from_dict(raw, source=path)

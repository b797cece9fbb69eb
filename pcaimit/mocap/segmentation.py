"""Split a long capture into rest-to-rest reaches by the wrist speed.

A real recording often holds several reaches, each from rest to rest (Section 3.1 takes
one reach per demonstration). With the wrist speed ``v(t) = |dw/dt|`` (central
differences of :mod:`pcaimit.derivative`, after a centred moving average over
``SegmentationConfig.smoothing`` seconds against marker noise):

1. a frame is **moving** where ``v > rest_speed`` (default 0.05 m/s, about 5 % of the
   peak speed of a 0.3-0.5 m reach in 1-2 s; the usual onset threshold of motor-control
   studies);
2. moving runs separated by less than ``min_rest`` (0.2 s) of rest are merged (a short
   pause inside one reach is not a rest);
3. a run is a **reach** if it lasts at least ``min_duration`` (0.3 s) and the wrist
   travels at least ``min_distance`` (0.05 m) along its path;
4. each reach is widened by ``pad`` (0.1 s) of rest on both sides, never past the file's
   ends nor past the middle of the rest to the next reach.

A reach that starts or ends within ``pad`` of the file's first or last frame is kept but
marked ``rest_to_rest=False`` (the recording cut it).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pcaimit.derivative import derivative
from pcaimit.errors import InvalidValueError, ShapeError
from pcaimit.mocap.c3d import write_c3d
from pcaimit.mocap.marker_set import MarkerSet

__all__ = ["ReachSegment", "SegmentationConfig", "segment_reaches", "wrist_speed", "write_segments"]


@dataclass(frozen=True)
class SegmentationConfig:
    """Thresholds of :func:`segment_reaches` (see the module docstring).

    Attributes:
        rest_speed: wrist speed in [m/s] at or below which the arm is at rest.
        min_rest: shortest rest in [s] between two reaches.
        min_duration: shortest reach in [s].
        min_distance: shortest wrist path of a reach in [m].
        pad: rest in [s] kept before and after each reach.
        smoothing: width in [s] of the moving average of the wrist position.
    """

    rest_speed: float = 0.05
    min_rest: float = 0.2
    min_duration: float = 0.3
    min_distance: float = 0.05
    pad: float = 0.1
    smoothing: float = 0.05

    def __post_init__(self) -> None:
        for name in ("rest_speed", "min_rest", "min_duration", "min_distance", "pad", "smoothing"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value >= 0):
                raise InvalidValueError(
                    f"SegmentationConfig.{name}: expected a number >= 0, got {value!r}"
                )


@dataclass(frozen=True)
class ReachSegment:
    """One rest-to-rest reach of a recording.

    Attributes:
        start, stop: frames ``start:stop`` of the recording (with the padding), 0-based.
        rate: frame rate in [Hz].
        peak_speed: largest wrist speed in [m/s].
        distance: wrist path length in [m].
        rest_to_rest: ``False`` where the file's first or last frame cuts the reach.
    """

    start: int
    stop: int
    rate: float
    peak_speed: float
    distance: float
    rest_to_rest: bool

    @property
    def duration(self) -> float:
        """Length in [s] (with the padding)."""
        return (self.stop - self.start) / self.rate

    def describe(self) -> str:
        """One line, e.g. ``"frames 12-230 (t = 0.12-2.30 s), 0.62 m, peak 0.91 m/s"``."""
        first, last = self.start, self.stop - 1
        cut = "" if self.rest_to_rest else ", cut by the recording's end"
        return (
            f"frames {first}-{last} (t = {first / self.rate:.2f}-{last / self.rate:.2f} s), "
            f"{self.distance:.2f} m, peak {self.peak_speed:.2f} m/s{cut}"
        )


def wrist_speed(wrist: ArrayLike, rate: float, smoothing: float = 0.05) -> NDArray[np.float64]:
    """Speed of the wrist after a centred moving average.

    Args:
        wrist: wrist positions, shape ``(n_frames, 3)`` in [m], no NaN.
        rate: frame rate in [Hz].
        smoothing: width of the moving average in [s] (0: none).

    Returns:
        ``v``, shape ``(n_frames,)`` in [m/s].
    """
    w = np.asarray(wrist, dtype=np.float64)
    if w.ndim != 2 or w.shape[1] != 3 or len(w) < 3:
        raise ShapeError(f"wrist: expected shape (n_frames >= 3, 3), got {w.shape}")
    if not np.isfinite(w).all():
        raise InvalidValueError("wrist: holds NaN; fill the gaps first (pcaimit.mocap.fill_gaps)")
    half = round(smoothing * rate / 2)
    if half > 0:
        padded = np.concatenate([np.repeat(w[:1], half, 0), w, np.repeat(w[-1:], half, 0)])
        kernel = np.ones(2 * half + 1) / (2 * half + 1)
        w = np.stack([np.convolve(padded[:, i], kernel, mode="valid") for i in range(3)], 1)
    return np.linalg.norm(derivative(w, 1.0 / rate, axis=0), axis=1)


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts, stops = np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()
    return list(zip(starts, stops, strict=True))


def segment_reaches(
    wrist: ArrayLike, rate: float, config: SegmentationConfig | None = None
) -> tuple[ReachSegment, ...]:
    """The rest-to-rest reaches of a wrist trajectory (module docstring, steps 1-4).

    Args:
        wrist: wrist positions, shape ``(n_frames, 3)`` in [m], no NaN (e.g.
            ``read_arm_markers(...).wrist``).
        rate: frame rate in [Hz].
        config: thresholds; default :class:`SegmentationConfig`.

    Returns:
        the reaches in time order (empty when the wrist never moves enough).
    """
    config = SegmentationConfig() if config is None else config
    w = np.asarray(wrist, dtype=np.float64)
    v = wrist_speed(w, rate, config.smoothing)
    n = len(v)
    runs = _runs(v > config.rest_speed)
    merged: list[list[int]] = []
    for a, b in runs:  # step 2: bridge short rests
        if merged and (a - merged[-1][1]) / rate < config.min_rest:
            merged[-1][1] = b
        else:
            merged.append([a, b])
    step = np.linalg.norm(np.diff(w, axis=0), axis=1)
    kept = []
    for a, b in merged:  # step 3
        distance = float(step[a : max(b - 1, a)].sum())
        if (b - a) / rate >= config.min_duration and distance >= config.min_distance:
            kept.append((a, b, distance))
    pad = round(config.pad * rate)
    reaches = []
    for i, (a, b, distance) in enumerate(kept):  # step 4
        lo = 0 if i == 0 else (kept[i - 1][1] + a) // 2
        hi = n if i == len(kept) - 1 else (b + kept[i + 1][0]) // 2
        start, stop = max(a - pad, lo), min(b + pad, hi)
        reaches.append(
            ReachSegment(
                start=int(start),
                stop=int(stop),
                rate=float(rate),
                peak_speed=float(v[a:b].max()),
                distance=distance,
                rest_to_rest=a - pad >= 0 and b + pad <= n,
            )
        )
    return tuple(reaches)


def write_segments(
    markers: MarkerSet,
    reaches: Sequence[ReachSegment],
    folder: str | Path,
    *,
    stem: str | None = None,
) -> tuple[Path, ...]:
    """Write each reach of a recording as its own C3D file, which the pipeline reads.

    Args:
        markers: the whole recording (all markers, as read; gaps are kept as gaps).
        reaches: from :func:`segment_reaches` on the same recording.
        folder: destination folder (created).
        stem: file name stem; default the recording's (``<stem>_reach01.c3d``, ...).

    Returns:
        the paths written, in the order of ``reaches``.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    stem = markers.source.stem if stem is None else stem
    paths = []
    for i, reach in enumerate(reaches, start=1):
        if not 0 <= reach.start < reach.stop <= markers.n_frames:
            raise InvalidValueError(
                f"reach {i}: frames {reach.start}:{reach.stop} outside the recording's "
                f"{markers.n_frames} frames"
            )
        part = markers.frames(reach.start, reach.stop)
        paths.append(write_c3d(folder / f"{stem}_reach{i:02d}.c3d", part))
    return tuple(paths)

"""Occlusion gaps: find them, fill the short ones with a spline, refuse the long ones.

Section 3.1, step 1: "Short occlusion gaps are filled; long ones are an error that names
the file, marker and frames." A gap is a run of consecutive frames in which a marker was
not seen (NaN). Interior gaps of at most ``max_gap`` frames are filled, per marker and
coordinate, by the cubic spline (not-a-knot) through all frames where the marker was seen;
the seen samples are returned unchanged.

Gaps touching the first or last frame cannot be interpolated. ``edges`` says what to do
with them (each at most ``max_gap`` frames long, otherwise :class:`MarkerGapError`):

* ``"hold"`` (default): repeat the first/last seen sample (recordings start and end at
  rest, so the marker is still there);
* ``"trim"``: drop those frames from the whole set (every marker), so the recording
  starts/ends at the first/last frame where all markers were seen;
* ``"raise"``: raise :class:`MarkerGapError`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import InvalidValueError, MarkerGapError
from pcaimit.mocap.marker_set import MarkerSet

if TYPE_CHECKING:
    from scipy.interpolate import CubicSpline

__all__ = ["Gap", "fill_gaps", "find_gaps"]

EdgePolicy = Literal["hold", "raise", "trim"]


@dataclass(frozen=True)
class Gap:
    """One occlusion gap of one marker.

    Attributes:
        marker: the marker label.
        start: first missing frame (0-based index).
        stop: one past the last missing frame, so ``length = stop - start``.
        n_frames: frames in the whole recording (to tell edge gaps apart).
    """

    marker: str
    start: int
    stop: int
    n_frames: int

    def __post_init__(self) -> None:
        if not 0 <= self.start < self.stop <= self.n_frames:
            raise InvalidValueError(
                f"gap of {self.marker!r}: need 0 <= start < stop <= n_frames, got "
                f"{self.start}, {self.stop}, {self.n_frames}"
            )

    @property
    def length(self) -> int:
        """Number of missing frames."""
        return self.stop - self.start

    @property
    def at_start(self) -> bool:
        """True if the gap includes the first frame."""
        return self.start == 0

    @property
    def at_end(self) -> bool:
        """True if the gap includes the last frame."""
        return self.stop == self.n_frames

    def describe(self, rate: float) -> str:
        """``"frames 118-121 (t = 1.18-1.21 s)"``, frames 0-based and inclusive."""
        last = self.stop - 1
        return f"frames {self.start}-{last} (t = {self.start / rate:.2f}-{last / rate:.2f} s)"


def find_gaps(markers: MarkerSet, names: Sequence[str] | None = None) -> tuple[Gap, ...]:
    """All occlusion gaps, ordered by marker (file order) then frame.

    Args:
        markers: the recording.
        names: only these markers (default: all).

    Returns:
        the gaps; a marker never seen gives one gap over the whole recording.
    """
    selected = markers.names if names is None else tuple(names)
    gaps: list[Gap] = []
    for name in selected:
        missing = np.isnan(markers.marker(name)[:, 0]).astype(np.int8)
        edges = np.diff(np.concatenate(([0], missing, [0])))
        starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        gaps.extend(
            Gap(name, int(a), int(b), markers.n_frames) for a, b in zip(starts, stops, strict=True)
        )
    return tuple(gaps)


def _gap_error(markers: MarkerSet, gap: Gap, max_gap: int, edges: str) -> MarkerGapError:
    return MarkerGapError(
        markers.source,
        gap.marker,
        range(gap.start, gap.stop),
        rate=markers.rate,
        n_frames=markers.n_frames,
        max_gap=max_gap,
        edges=edges,
    )


def fill_gaps(
    markers: MarkerSet,
    *,
    max_gap: int = 10,
    names: Sequence[str] | None = None,
    edges: EdgePolicy = "hold",
) -> MarkerSet:
    """Fill occlusion gaps of at most ``max_gap`` frames with a cubic spline.

    Args:
        markers: the recording, positions in [m] with NaN where occluded.
        max_gap: longest gap filled, in frames (>= 0); a longer one raises.
        names: fill only these markers (default: all); the others are returned as read.
        edges: what to do with gaps that touch the first or last frame: ``"hold"``,
            ``"trim"`` or ``"raise"`` (see the module docstring).

    Returns:
        a new :class:`MarkerSet` without NaN in the filled markers (fewer frames if
        ``edges="trim"`` removed some).

    Raises:
        MarkerGapError: a gap longer than ``max_gap``, a marker never seen, or an edge gap
            with ``edges="raise"``; the message names file, marker, frames and times.
    """
    if isinstance(max_gap, bool) or not isinstance(max_gap, (int, np.integer)) or max_gap < 0:
        raise InvalidValueError(f"max_gap: expected an integer >= 0 frames, got {max_gap!r}")
    if edges not in ("hold", "raise", "trim"):
        raise InvalidValueError(f"edges: expected 'hold', 'trim' or 'raise', got {edges!r}")
    selected = markers.names if names is None else tuple(names)
    gaps = find_gaps(markers, selected)
    for gap in gaps:
        edge = gap.at_start or gap.at_end
        if gap.length == markers.n_frames or (edge and edges == "raise") or gap.length > max_gap:
            raise _gap_error(markers, gap, max_gap, edges)
    positions = markers.positions.copy()
    frame = np.arange(markers.n_frames)
    for name in selected:
        col = markers.index(name)
        seen = ~np.isnan(positions[:, col, 0])
        if seen.all():
            continue
        first, last = np.flatnonzero(seen)[[0, -1]]
        inside = ~seen & (frame > first) & (frame < last)
        if inside.any():
            positions[inside, col] = _spline(frame[seen], positions[seen, col])(frame[inside])
        if edges == "hold":
            positions[:first, col] = positions[first, col]
            positions[last + 1 :, col] = positions[last, col]
    filled = markers.with_positions(positions)
    if edges == "trim":
        seen_all = ~np.isnan(positions[:, [markers.index(n) for n in selected], 0]).any(axis=1)
        keep = np.flatnonzero(seen_all)
        if keep.size == 0:
            raise MarkerGapError(
                markers.source,
                tuple(selected),
                range(0),
                rate=markers.rate,
                n_frames=markers.n_frames,
                max_gap=max_gap,
                edges=edges,
            )
        filled = filled.frames(int(keep[0]), int(keep[-1]) + 1)
    return filled


def _spline(t: NDArray[np.int_], y: NDArray[np.float64]) -> CubicSpline:
    """Interpolating cubic spline through the seen samples (natural, i.e. linear, for 2-3).

    scipy.interpolate is imported here, at the first gap: it takes 0.5-0.8 s, and a reader
    of gap-free files, or a process that only unpickles a marker map, never needs it."""
    from scipy.interpolate import CubicSpline

    return CubicSpline(t, y, axis=0, bc_type="not-a-knot" if len(t) >= 4 else "natural")

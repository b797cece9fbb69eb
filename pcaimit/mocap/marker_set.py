"""The marker trajectories of one motion-capture recording (Section 3.1, step 1).

Every reader returns a :class:`MarkerSet`: labels, positions in metres with NaN where a
marker was occluded, the frame rate and the file it came from. The positions are stored
read-only, so a ``MarkerSet`` can be shared freely; derived sets (selected markers, filled
gaps) are new objects.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pcaimit.errors import InvalidValueError, MarkerNotFoundError, ShapeError
from pcaimit.validation import check_array, check_positive

__all__ = ["MarkerSet"]


@dataclass(frozen=True)
class MarkerSet:
    """Marker positions of one recording.

    Attributes:
        names: marker labels as written in the file (prefixes such as ``"Daphnee:"``
            kept), unique, length ``n_markers``.
        positions: shape ``(n_frames, n_markers, 3)``, float64, in [m], in the lab frame
            of the file; NaN where the marker was not seen (all three coordinates).
        rate: frame rate in [Hz].
        source: the file the data were read from (``Path("<memory>")`` if none).
    """

    names: tuple[str, ...]
    positions: NDArray[np.float64] = field(repr=False)
    rate: float
    source: Path = Path("<memory>")

    def __post_init__(self) -> None:
        names = tuple(str(n) for n in self.names)
        arr = check_array(self.positions, "positions", ("n_frames", "n_markers", 3), finite=False)
        if np.isinf(arr).any():
            raise InvalidValueError(f"{self.source}: positions hold inf values")
        if arr.shape[1] != len(names):
            raise ShapeError(
                f"{self.source}: {len(names)} names but positions hold {arr.shape[1]} markers"
            )
        if arr.shape[0] < 1:
            raise ShapeError(f"{self.source}: a marker set needs at least one frame")
        duplicates = sorted(n for n, count in Counter(names).items() if count > 1)
        if duplicates:
            raise InvalidValueError(f"{self.source}: duplicate marker labels {duplicates}")
        # A marker sample is either fully seen or fully occluded.
        arr = arr.copy()
        arr[np.isnan(arr).any(axis=2)] = np.nan
        arr.setflags(write=False)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "positions", arr)
        object.__setattr__(self, "rate", check_positive(self.rate, "rate"))
        object.__setattr__(self, "source", Path(self.source))

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.positions.shape[0])

    @property
    def n_markers(self) -> int:
        """Number of markers."""
        return int(self.positions.shape[1])

    @property
    def dt(self) -> float:
        """Sampling period in [s]."""
        return 1.0 / self.rate

    @property
    def duration(self) -> float:
        """Time from the first to the last frame in [s], ``(n_frames - 1) / rate``."""
        return (self.n_frames - 1) / self.rate

    @property
    def t(self) -> NDArray[np.float64]:
        """Time stamps in [s] from 0, shape ``(n_frames,)``."""
        return np.arange(self.n_frames) / self.rate

    @property
    def visible(self) -> NDArray[np.bool_]:
        """True where a marker was seen, shape ``(n_frames, n_markers)``."""
        return ~np.isnan(self.positions[:, :, 0])

    def index(self, name: str) -> int:
        """Column of marker ``name``.

        Raises:
            MarkerNotFoundError: no such label; the message lists the labels of the file.
        """
        try:
            return self.names.index(name)
        except ValueError:
            raise MarkerNotFoundError(self.source, name, self.names) from None

    def marker(self, name: str) -> NDArray[np.float64]:
        """Trajectory of one marker, shape ``(n_frames, 3)``, in [m] (read-only view)."""
        return self.positions[:, self.index(name), :]

    def select(self, names: Sequence[str]) -> MarkerSet:
        """A new set with only the markers ``names``, in that order."""
        cols = [self.index(n) for n in names]
        return MarkerSet(tuple(names), self.positions[:, cols, :], self.rate, self.source)

    def with_positions(self, positions: ArrayLike) -> MarkerSet:
        """A new set with the same labels, rate and source and other positions in [m]."""
        return MarkerSet(self.names, np.asarray(positions), self.rate, self.source)

    def frames(self, start: int, stop: int) -> MarkerSet:
        """A new set with frames ``start:stop`` only (Python slice semantics, step 1)."""
        return self.with_positions(self.positions[start:stop])

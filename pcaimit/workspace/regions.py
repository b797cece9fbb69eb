"""The workspace box of Chapter 3, its 10 cm regions and the region lookup of Chapter 4.

A workspace is an axis-aligned box in the arm base frame (x forward, y left, z up, origin
at the shoulder centre, [m]) split into cubic regions of ``region_size``. An axis of zero
extent (the table case: a plane at table height) has one layer of regions of zero
thickness; for membership such a flat region counts as a slab of ``region_size`` centred
on the plane (a target a few mm above the table plane is in it). Regions are *closed*
boxes: a point on a face shared by two regions belongs to both
(:meth:`Workspace.regions_containing`), which is how a primitive on a shared corner joins
every cluster around it (docs/method.md, export).
"""

from __future__ import annotations

from bisect import bisect_left
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pcaimit.errors import InvalidValueError, ShapeError, TargetOutsideWorkspaceError
from pcaimit.validation import check_array, check_positive

__all__ = ["MAX_REGIONS", "Box", "ConditionPoints", "RegionLookup", "Workspace"]

#: Tolerance in [m] of the closed-box membership tests.
MEMBERSHIP_TOLERANCE = 1e-9

#: Most regions a workspace may have: every region gets a cluster and nine condition sets
#: get checked per region, so a tiny ``region_size`` would exhaust memory before any error.
MAX_REGIONS = 100_000


@dataclass(frozen=True)
class Box:
    """An axis-aligned box (furniture for plots and recordings: the table, the shelf).

    Attributes:
        name: label, e.g. ``"table"``.
        lower, upper: opposite corners in the arm base frame, shape ``(3,)`` in [m].
    """

    name: str
    lower: tuple[float, float, float]
    upper: tuple[float, float, float]

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.lower, float), np.asarray(self.upper, float)
        if (
            lo.shape != (3,)
            or hi.shape != (3,)
            or not (np.isfinite(lo).all() and np.isfinite(hi).all())
        ):
            raise ShapeError(f"box {self.name!r}: lower and upper must be 3 finite numbers")
        if np.any(hi < lo):
            raise InvalidValueError(
                f"box {self.name!r}: upper {self.upper} below lower {self.lower}"
            )


class RegionLookup(NamedTuple):
    """The region used for a target.

    Attributes:
        region: its index (C order over the region grid).
        outside: True when the target is outside the workspace and the nearest region
            was chosen.
    """

    region: int
    outside: bool


class ConditionPoints(NamedTuple):
    """Positions of the condition sets of a workspace.

    Attributes:
        xyz: shape ``(n_points, 3)`` in [m]: region corners first (C order over the
            corner grid), then region centres in region order.
        is_centre: shape ``(n_points,)``, True for the region centres.
    """

    xyz: NDArray[np.float64]
    is_centre: NDArray[np.bool_]


@dataclass(frozen=True)
class Workspace:
    """A box of cubic regions in the arm base frame.

    Attributes:
        name: e.g. ``"table"``.
        lower, upper: opposite corners, shape ``(3,)`` in [m]; each extent a whole number
            of ``region_size`` (or zero).
        region_size: edge of a region in [m] (0.1 in the thesis).
        furniture: boxes drawn with the workspace (table, shelf); no effect on the maths.
    """

    name: str
    lower: tuple[float, float, float]
    upper: tuple[float, float, float]
    region_size: float = 0.1
    furniture: tuple[Box, ...] = ()
    _grid: NDArray[np.int64] = field(init=False, repr=False, compare=False)
    _bounds: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _membership: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    _slabs: tuple[tuple[list[float], list[float]], ...] = field(
        init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        lo = check_array(self.lower, f"workspace {self.name!r}: lower", (3,))
        hi = check_array(self.upper, f"workspace {self.name!r}: upper", (3,))
        size = check_positive(self.region_size, f"workspace {self.name!r}: region_size")
        extent = hi - lo
        if np.any(extent < 0):
            raise InvalidValueError(
                f"workspace {self.name!r}: upper {hi.tolist()} is below lower {lo.tolist()}"
            )
        counts = extent / size
        n_regions = float(np.prod(np.maximum(np.round(counts), 1.0)))
        if not n_regions <= MAX_REGIONS:
            raise InvalidValueError(
                f"workspace {self.name!r}: region_size {size} m splits the box into "
                f"{n_regions:.3g} regions, more than {MAX_REGIONS}; use larger regions"
            )
        whole = np.round(counts)
        if np.any(np.abs(counts - whole) > 1e-6):
            raise InvalidValueError(
                f"workspace {self.name!r}: extents {tuple(np.round(extent, 6))} m are not whole "
                f"multiples of the region size {size} m"
            )
        object.__setattr__(self, "lower", tuple(float(x) for x in lo))
        object.__setattr__(self, "upper", tuple(float(x) for x in hi))
        object.__setattr__(self, "_grid", np.maximum(whole.astype(np.int64), 1))
        # derived once: region boxes and their membership slabs (read-only)
        step = np.where(hi > lo, size, 0.0)
        idx = np.stack(np.unravel_index(np.arange(self.n_regions), self.shape), axis=1)
        lower = lo + idx * step
        bounds = np.stack([lower, np.minimum(lower + step, hi)], axis=1)
        member = bounds.copy()
        flat = hi <= lo
        member[:, 0, flat] -= 0.5 * size
        member[:, 1, flat] += 0.5 * size
        for arr in (bounds, member):
            arr.setflags(write=False)
        object.__setattr__(self, "_bounds", bounds)
        object.__setattr__(self, "_membership", member)
        # per axis, the membership slabs of the regions' grid index along it, tolerance
        # applied as regions_containing applies it (both bounds increase along the axis)
        tol = MEMBERSHIP_TOLERANCE
        grid_index = np.arange(self.n_regions).reshape(self.shape)
        slabs = []
        for axis in range(3):
            along = grid_index[tuple(slice(None) if a == axis else 0 for a in range(3))]
            lows, highs = member[along, 0, axis] - tol, member[along, 1, axis] + tol
            slabs.append((lows.tolist(), highs.tolist()))
        object.__setattr__(self, "_slabs", tuple(slabs))

    # ---------------------------------------------------------------- geometry
    @property
    def shape(self) -> tuple[int, int, int]:
        """Regions along x, y, z (an axis of zero extent counts one)."""
        return (int(self._grid[0]), int(self._grid[1]), int(self._grid[2]))

    @property
    def n_regions(self) -> int:
        """Number of regions."""
        return int(np.prod(self._grid))

    @property
    def region_bounds(self) -> NDArray[np.float64]:
        """Closed boxes of the regions, ``(n_regions, 2, 3)`` in [m], C order over x, y, z."""
        return self._bounds

    @property
    def region_centres(self) -> NDArray[np.float64]:
        """Centres of the regions, shape ``(n_regions, 3)`` in [m]."""
        b = self.region_bounds
        return 0.5 * (b[:, 0] + b[:, 1])

    @property
    def membership_bounds(self) -> NDArray[np.float64]:
        """``region_bounds`` with flat axes thickened to ``region_size``, ``(n_regions, 2, 3)``."""
        return self._membership

    def contains(self, xyz: ArrayLike) -> NDArray[np.bool_]:
        """Whether points lie in the closed workspace (flat axes thickened), ``xyz.shape[:-1]``."""
        p = np.asarray(xyz, dtype=np.float64)
        b = self.membership_bounds
        tol = MEMBERSHIP_TOLERANCE
        lo, hi = b[:, 0].min(axis=0) - tol, b[:, 1].max(axis=0) + tol
        return np.all((p >= lo) & (p <= hi), axis=-1)

    def regions_containing(self, xyz: ArrayLike) -> tuple[int, ...]:
        """All regions whose closed box holds the point (several on a shared face).

        Args:
            xyz: a point, shape ``(3,)`` in [m].

        Returns:
            region indices in increasing order; empty outside the workspace.
        """
        p = check_array(xyz, "target", (3,))
        b = self._membership
        tol = MEMBERSHIP_TOLERANCE
        inside = np.all((p >= b[:, 0] - tol) & (p <= b[:, 1] + tol), axis=1)
        return tuple(int(i) for i in np.flatnonzero(inside))

    def first_region(self, x: float, y: float, z: float) -> int:
        """``regions_containing((x, y, z))[0]`` (the lowest index), ``-1`` outside, without
        array operations (the online path's lookup): the regions are a product of one slab
        per axis, so the lowest index is the first slab along each axis.

        Args:
            x, y, z: a point in [m], finite.
        """
        index = 0
        for value, (lows, highs) in zip((x, y, z), self._slabs, strict=True):
            k = bisect_left(highs, value)  # the first slab whose upper bound is >= value
            if k == len(highs) or lows[k] > value:
                return -1
            index = index * len(highs) + k
        return index

    def distance_to_regions(self, xyz: ArrayLike) -> NDArray[np.float64]:
        """Euclidean distance in [m] from a point to each region's closed box, ``(n_regions,)``."""
        p = check_array(xyz, "target", (3,))
        b = self.membership_bounds
        gap = np.maximum(np.maximum(b[:, 0] - p, p - b[:, 1]), 0.0)
        return np.asarray(np.linalg.norm(gap, axis=1), dtype=np.float64)

    def region_of(self, xyz: ArrayLike, *, nearest: bool = False) -> RegionLookup:
        """The region used for a target (the lowest index if it lies on a shared face).

        Args:
            xyz: target, shape ``(3,)`` in [m].
            nearest: outside the workspace, return the nearest region instead of raising.

        Returns:
            ``RegionLookup(region, outside)``: ``outside`` is True when ``nearest`` chose
            the region.

        Raises:
            TargetOutsideWorkspaceError: outside the workspace and ``nearest`` is False.
        """
        p = check_array(xyz, "target", (3,))
        found = self.first_region(*p.tolist())
        if found >= 0:
            return RegionLookup(found, False)
        dist = self.distance_to_regions(xyz)
        if nearest:
            return RegionLookup(int(np.argmin(dist)), True)
        p = np.asarray(xyz, dtype=float)
        raise TargetOutsideWorkspaceError(
            f"target ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m is outside workspace "
            f"{self.name!r} (box {self.lower} .. {self.upper} m, {dist.min():.4f} m from the "
            "nearest region); pass nearest=True to use the nearest region"
        )

    def condition_points(self) -> ConditionPoints:
        """Positions of the condition sets: every region corner (shared ones once) and centre.

        Returns:
            ``ConditionPoints(xyz, is_centre)``: shape ``(n_points, 3)`` in [m] and
            ``(n_points,)``; corners first in C order over the corner grid, then centres
            in region order.
        """
        lo = np.asarray(self.lower)
        hi = np.asarray(self.upper)
        axes = [
            np.linspace(lo[a], hi[a], self.shape[a] + 1) if hi[a] > lo[a] else np.array([lo[a]])
            for a in range(3)
        ]
        corners = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        centres = self.region_centres
        xyz = np.concatenate([corners, centres])
        is_centre = np.concatenate([np.zeros(len(corners), bool), np.ones(len(centres), bool)])
        # a flat axis makes the centre coincide with nothing, but keep points unique anyway
        _, first = np.unique(np.round(xyz, 9), axis=0, return_index=True)
        keep = np.sort(first)
        return ConditionPoints(xyz[keep], is_centre[keep])

"""The two case studies of Chapter 4 as generator settings: table and shelf reaches.

Wrist targets in the lab frame of :mod:`pcaimit.synthetic` (x forward, y left, z up,
in [m], origin at the right shoulder). They cover only part of each case's workspace
(Fig. 3.6/3.7), so the evolution has regions to spread into.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pcaimit.errors import InvalidValueError

__all__ = ["SHELF_CASE", "TABLE_CASE", "ReachCase"]


@dataclass(frozen=True)
class ReachCase:
    """One case study: how many reaches, how long, to which targets.

    Attributes:
        name: ``"table"`` or ``"shelf"`` (the sub-folder of ``data/demos``).
        n_demos: number of demonstrations.
        duration_range: completion times in [s], drawn uniformly then rounded to frames.
        target_low, target_high: corners of the box the wrist targets are drawn from [m].
        levels: if given, target heights z [m] (the shelf boards), used in turn;
            otherwise z is drawn from the box.
        lateral_cells: targets are spread over this many cells along y (per level).
        bulge: preferred direction of the path curvature in the lab frame (unit vector).
        end_swivel_deg: range of the magnitude of the final (outward, negative) swivel
            angle in [deg].
        max_reach: largest allowed shoulder-wrist distance at the target [m].
    """

    name: str
    n_demos: int
    duration_range: tuple[float, float]
    target_low: tuple[float, float, float]
    target_high: tuple[float, float, float]
    levels: tuple[float, ...] = ()
    lateral_cells: int = 4
    bulge: tuple[float, float, float] = (0.0, 0.0, 1.0)
    end_swivel_deg: tuple[float, float] = (5.0, 25.0)
    max_reach: float = 0.53

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.target_low), np.asarray(self.target_high)
        if self.n_demos < 1 or not (lo <= hi).all():
            raise InvalidValueError(f"ReachCase {self.name!r}: empty target box or no demos")
        if not 0.0 < self.duration_range[0] <= self.duration_range[1]:
            raise InvalidValueError(f"ReachCase {self.name!r}: bad duration_range")


TABLE_CASE = ReachCase(
    name="table",
    n_demos=16,
    duration_range=(1.9, 2.1),
    target_low=(0.28, -0.22, -0.285),
    target_high=(0.40, 0.00, -0.275),
    lateral_cells=4,
    bulge=(0.0, 0.0, 1.0),
    end_swivel_deg=(5.0, 25.0),
)
SHELF_CASE = ReachCase(
    name="shelf",
    n_demos=21,
    duration_range=(1.5, 2.0),
    target_low=(0.25, -0.25, 0.25),
    target_high=(0.36, 0.12, 0.40),
    levels=(0.27, 0.32, 0.37),
    lateral_cells=7,
    bulge=(1.0, 0.0, 0.0),
    end_swivel_deg=(20.0, 45.0),
)

"""Condition sets of the evolution (Section 3.2.2): targets at region corners and centres.

A condition set is a target wrist position plus an elbow elevation angle ``q_E``. The
positions come from :meth:`Workspace.condition_points`; those the arm cannot reach within
its joint limits for *any* ``q_E`` are dropped before the evolution (the ``*`` points of
Fig. 3.6/3.7), with the reason recorded. For the others the set of feasible ``q_E`` (on a
grid) is kept: the evolution picks each condition set's ``q_E`` from its parents
(docs/method.md: distance-weighted mean of the parents' final ``q_E``) and needs to know
whether that value is reachable.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pcaimit.workspace.regions import Workspace

__all__ = [
    "Q_E_GRID",
    "ConditionSets",
    "DistanceWeightedQE",
    "ReachabilityModel",
    "distance_weighted_q_E",
    "find_condition_sets",
    "nearest_on_circle",
]

#: Elbow elevation angles tried per position, [rad]; 5 degree steps over the full turn.
Q_E_GRID: NDArray[np.float64] = np.deg2rad(np.arange(-180.0, 180.0, 5.0))
Q_E_GRID.setflags(write=False)


def distance_weighted_q_E(targets: NDArray[np.float64], xyz: NDArray[np.float64]) -> float:
    """Elbow elevation angle of a target from the primitives around it: the
    distance-weighted (``1/d``) circular mean of their final ``q_E`` (docs/method.md). The
    evolution uses it for a condition set from its parents, online generation for a new
    target from its cluster (through :class:`DistanceWeightedQE`, the same numbers).

    Args:
        targets: final augmented positions of the primitives, shape ``(n, 4)``.
        xyz: the target's position, shape ``(3,)`` in [m].

    Returns:
        ``q_E`` in [rad]; a primitive ending at the target itself decides alone.
    """
    return DistanceWeightedQE(targets)(xyz)


class DistanceWeightedQE:
    """:func:`distance_weighted_q_E` of fixed primitives for many targets: the sines and
    cosines of their ``q_E`` are taken once (a cluster's rule, for online generation).

    Args:
        targets: final augmented positions of the primitives, shape ``(n, 4)``, not
            changed afterwards.
    """

    def __init__(self, targets: NDArray[np.float64]) -> None:
        self._xyz = targets[:, :3]
        self._angles = targets[:, 3]
        self._sin = np.sin(self._angles)
        self._cos = np.cos(self._angles)

    def arrays(
        self,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """New C-contiguous copies of what the rule uses, for a compiled caller
        (:mod:`pcaimit.database.online_kernel`): the primitives' final positions ``(n, 3)``
        in [m], their ``q_E`` ``(n,)`` in [rad], its sine and cosine ``(n,)``."""
        return tuple(  # type: ignore[return-value]
            np.array(a, dtype=np.float64, order="C")
            for a in (self._xyz, self._angles, self._sin, self._cos)
        )

    def __call__(self, xyz: NDArray[np.float64]) -> float:
        """``q_E`` in [rad] for a target ``xyz``, shape ``(3,)`` in [m]."""
        diff = self._xyz - xyz
        d = np.sqrt(np.add.reduce(diff * diff, axis=1))  # np.linalg.norm's own formula
        if (d < 1e-9).any():
            return float(self._angles[int(np.argmin(d))])
        w = 1.0 / d
        return float(np.arctan2(w @ self._sin, w @ self._cos))


def nearest_on_circle(grid: NDArray[np.float64], ok: NDArray[np.bool_], q_E: float) -> float | None:
    """The value of ``grid[ok]`` closest to ``q_E`` on the circle, ``None`` if ``ok`` is empty."""
    if not ok.any():
        return None
    diff = np.abs(np.angle(np.exp(1j * (grid - q_E))))
    diff[~ok] = np.inf
    return float(grid[int(np.argmin(diff))])


class ReachabilityModel(Protocol):
    """What the condition-set search needs of an arm (``pcaimit.robot.Arm`` has it)."""

    @property
    def reach(self) -> tuple[float, float]:
        """Smallest and largest shoulder-wrist distance in [m]."""
        ...

    def reachable(
        self, p: ArrayLike, q_ref: ArrayLike | None = None, *, continuous: bool = True
    ) -> NDArray[np.bool_]:
        """Mask of augmented positions ``(..., 4)`` the inverse kinematics can reach."""
        ...


@dataclass(frozen=True)
class ConditionSets:
    """Candidate targets of a workspace and their reachability.

    Attributes:
        xyz: positions, shape ``(n_points, 3)`` in [m] (arm base frame).
        is_centre: region centre (True) or corner (False), shape ``(n_points,)``.
        reachable: reachable for some ``q_E``, shape ``(n_points,)``.
        reasons: why a point was dropped ("" where reachable), length ``n_points``.
        q_E_grid: the elbow elevation angles tried, shape ``(n_q_E,)`` in [rad].
        feasible: which ``q_E`` of the grid reach each point, shape ``(n_points, n_q_E)``.
    """

    xyz: NDArray[np.float64]
    is_centre: NDArray[np.bool_]
    reachable: NDArray[np.bool_]
    reasons: tuple[str, ...]
    q_E_grid: NDArray[np.float64]
    feasible: NDArray[np.bool_]

    @property
    def n_reachable(self) -> int:
        """Number of condition sets kept for the evolution."""
        return int(self.reachable.sum())

    def nearest_feasible_q_E(self, index: int, q_E: float) -> float | None:
        """The grid ``q_E`` closest (on the circle) to ``q_E`` that reaches point ``index``."""
        return nearest_on_circle(self.q_E_grid, self.feasible[index], q_E)


def find_condition_sets(
    workspace: Workspace,
    arm: ReachabilityModel,
    *,
    q_E_grid: NDArray[np.float64] = Q_E_GRID,
    shoulder: ArrayLike = (0.0, 0.0, 0.0),
) -> ConditionSets:
    """Place condition sets at every region corner and centre and test their reachability.

    Args:
        workspace: the workspace box.
        arm: the robot arm (only ``reach`` and ``reachable`` are used).
        q_E_grid: elbow elevation angles to try, [rad].
        shoulder: shoulder centre in the arm base frame, [m] (the origin for pcaimit arms).

    Returns:
        :class:`ConditionSets`.
    """
    xyz, is_centre = workspace.condition_points()
    n, g = len(xyz), len(q_E_grid)
    p = np.empty((n, g, 4))
    p[:, :, :3] = xyz[:, None, :]
    p[:, :, 3] = q_E_grid[None, :]
    feasible = np.asarray(arm.reachable(p.reshape(-1, 4), continuous=False)).reshape(n, g)
    reachable = np.asarray(feasible.any(axis=1), dtype=bool)
    r_min, r_max = arm.reach
    dist = np.linalg.norm(xyz - np.asarray(shoulder, dtype=float), axis=1)
    reasons = []
    for i in range(n):
        if reachable[i]:
            reasons.append("")
        elif dist[i] > r_max:
            reasons.append(f"too far: {dist[i]:.3f} m from the shoulder, reach {r_max:.3f} m")
        elif dist[i] < r_min:
            reasons.append(f"too close: {dist[i]:.3f} m from the shoulder, minimum {r_min:.3f} m")
        else:
            reasons.append("joint limits: no elbow elevation angle reaches it")
    for arr in (xyz, is_centre, reachable, feasible):
        arr.setflags(write=False)
    return ConditionSets(
        xyz=xyz,
        is_centre=is_centre,
        reachable=reachable,
        reasons=tuple(reasons),
        q_E_grid=np.asarray(q_E_grid, dtype=np.float64),
        feasible=feasible,
    )

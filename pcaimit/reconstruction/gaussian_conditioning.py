"""Validated conditioning of a gaussian basis: ``MotionBasis.condition`` and the fast paths.

:class:`PriorConditioner` turns user conditions (start, goal, their velocities, via points,
a tolerance) into a :class:`~pcaimit.reconstruction.trajectory_distribution.ConstraintPattern`
and a value vector, keeps one
:class:`~pcaimit.reconstruction.trajectory_distribution.ConditionedGains` per pattern, and
returns the posterior. ``generate`` on a gaussian basis uses the fixed pattern "start, goal
and both velocities" (``None`` velocity = at rest), whose gains are built once, so a motion
is one mat-vec (:meth:`PriorConditioner.mean_from_rows`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pcaimit.errors import InvalidValueError, ShapeError, TimeOutOfRangeError
from pcaimit.reconstruction.gaussian_prior import GaussianPrior
from pcaimit.reconstruction.trajectory_distribution import (
    ConditionedGains,
    ConstraintPattern,
    TrajectoryDistribution,
)

__all__ = ["ALL_ENDS", "PriorConditioner"]

#: The pattern of ``generate``: start, goal and both velocities, exact.
ALL_ENDS = ConstraintPattern(start=True, goal=True, start_vel=True, goal_vel=True)

_ALL = (True, True, True, True)
#: Two condition times closer than this fraction of ``T`` are the same time.
_SAME_TIME = 1e-9


def _vector(value: Any, name: str, n_dims: int) -> NDArray[np.float64]:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ShapeError(f"{name}: cannot be read as {n_dims} numbers, got {value!r}") from None
    if arr.shape != (n_dims,):
        raise ShapeError(f"{name}: expected shape ({n_dims},), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise InvalidValueError(f"{name}: contains NaN or inf: {arr}")
    return arr


class PriorConditioner:
    """Conditions a :class:`GaussianPrior` on a grid of period ``dt`` [s].

    Gains are cached per :class:`ConstraintPattern` (every distinct set of via times is a
    new pattern; the cache is not bounded).
    """

    def __init__(self, prior: GaussianPrior, dt: float) -> None:
        self.prior = prior
        self.dt = float(dt)
        self.K = prior.kernel()
        self.F = prior.kernel_factor()
        for arr in (self.K, self.F):
            arr.setflags(write=False)
        self._gains: dict[ConstraintPattern, ConditionedGains] = {}
        self._ends: dict[tuple[bool, bool, bool, bool], ConditionedGains] = {}
        self._shape = (prior.n_steps, prior.n_dims)
        self._batch: NDArray[np.float64] | None = None

    @property
    def duration(self) -> float:
        """``T`` in [s]."""
        return (self.prior.n_steps - 1) * self.dt

    def gains(self, pattern: ConstraintPattern) -> ConditionedGains:
        """The cached :class:`ConditionedGains` of ``pattern`` (built on first use)."""
        g = self._gains.get(pattern)
        if g is None:
            g = ConditionedGains.build(self.prior, self.K, self.F, pattern, self.dt)
            self._gains[pattern] = g
        return g

    # ------------------------------------------------------------------ general case
    def condition(
        self,
        start: ArrayLike | None,
        goal: ArrayLike | None,
        start_vel: ArrayLike | None,
        goal_vel: ArrayLike | None,
        via: Sequence[Sequence[Any]],
        tol: float,
    ) -> TrajectoryDistribution:
        """The posterior given the conditions (``None`` = not constrained).

        Raises:
            ShapeError, InvalidValueError: malformed or non-finite values, a negative
                ``tol``, or two exact conditions on the same quantity at the same time.
            TimeOutOfRangeError: a via time outside ``[0, T]``.
            SingularBoundaryError: the conditions are degenerate for the prior.
        """
        n = self.prior.n_dims
        if not via and isinstance(tol, int | float) and tol == 0:
            fast = self._condition_ends(start, goal, start_vel, goal_vel)
            if fast is not None:
                return fast
        try:
            tol_value = float(tol)
        except (TypeError, ValueError):
            raise InvalidValueError(f"tol: expected a number >= 0, got {tol!r}") from None
        if not math.isfinite(tol_value) or tol_value < 0.0:
            raise InvalidValueError(f"tol: expected a finite number >= 0, got {tol!r}")
        values: list[NDArray[np.float64]] = []
        positions: list[tuple[float, str, NDArray[np.float64]]] = []
        velocities: list[tuple[float, str, NDArray[np.float64]]] = []
        T = self.duration
        for name, v, t, bucket in (
            ("start", start, 0.0, positions),
            ("goal", goal, T, positions),
            ("start_vel", start_vel, 0.0, velocities),
            ("goal_vel", goal_vel, T, velocities),
        ):
            if v is not None:
                arr = _vector(v, name, n)
                values.append(arr)
                bucket.append((t, name, arr))
        via_pattern: list[tuple[float, bool]] = []
        if isinstance(via, np.ndarray) or not isinstance(via, Sequence):
            raise ShapeError(
                "via: expected a sequence of (t, position) or (t, position, velocity), "
                f"got {type(via).__name__}"
            )
        for i, item in enumerate(via):
            if not isinstance(item, Sequence) or len(item) not in (2, 3):
                raise ShapeError(
                    f"via[{i}]: expected (t, position) or (t, position, velocity), got {item!r}"
                )
            try:
                t = float(item[0])
            except (TypeError, ValueError):
                raise InvalidValueError(
                    f"via[{i}]: time must be a number, got {item[0]!r}"
                ) from None
            if not math.isfinite(t):
                raise InvalidValueError(f"via[{i}]: time is {t}")
            if not -_SAME_TIME * T <= t <= T * (1 + _SAME_TIME):
                raise TimeOutOfRangeError(
                    f"via[{i}]: time {t:g} s is outside the motion [0, {T:g}] s"
                )
            t = min(max(t, 0.0), T)
            pos = _vector(item[1], f"via[{i}] position", n)
            values.append(pos)
            positions.append((t, f"via[{i}]", pos))
            has_vel = len(item) == 3
            if has_vel:
                vel = _vector(item[2], f"via[{i}] velocity", n)
                values.append(vel)
                velocities.append((t, f"via[{i}] velocity", vel))
            via_pattern.append((t, has_vel))
        if tol_value == 0.0:
            for kind, bucket in (("position", positions), ("velocity", velocities)):
                self._check_distinct_times(kind, bucket)
        pattern = ConstraintPattern(
            start=start is not None,
            goal=goal is not None,
            start_vel=start_vel is not None,
            goal_vel=goal_vel is not None,
            via=tuple(via_pattern),
            tol=tol_value,
        )
        c = np.concatenate(values) if values else np.zeros(0)
        g = self.gains(pattern)
        mean = (g.offset + g.gain @ c).reshape(self.prior.n_steps, n)
        mean.setflags(write=False)
        c.setflags(write=False)
        return TrajectoryDistribution(mean=mean, values=c, gains=g)

    def _condition_ends(
        self,
        start: ArrayLike | None,
        goal: ArrayLike | None,
        start_vel: ArrayLike | None,
        goal_vel: ArrayLike | None,
    ) -> TrajectoryDistribution | None:
        """Exact end conditions only: the common case, without the general bookkeeping.

        Returns None when the input needs the general path (to raise its error).
        """
        key = (start is not None, goal is not None, start_vel is not None, goal_vel is not None)
        given = [v for v in (start, goal, start_vel, goal_vel) if v is not None]
        try:
            c = np.array(given, dtype=np.float64)
        except (TypeError, ValueError):
            return None
        if c.shape != (len(given), self.prior.n_dims) or not math.isfinite(c.sum()):
            return None
        g = self._ends.get(key)
        if g is None:
            g = self.gains(ConstraintPattern(*key))
            self._ends[key] = g
        c = c.reshape(-1)
        mean = (g.offset + g.gain @ c).reshape(self._shape)
        return TrajectoryDistribution(mean=mean, values=c, gains=g)

    def _check_distinct_times(
        self, kind: str, bucket: list[tuple[float, str, NDArray[np.float64]]]
    ) -> None:
        ordered = sorted(bucket, key=lambda e: e[0])
        for (_, n1, v1), (t2, n2, v2) in itertools.pairwise(ordered):
            t1 = _
            if t2 - t1 <= _SAME_TIME * self.duration:
                what = "conflicting" if not np.array_equal(v1, v2) else "repeated"
                raise InvalidValueError(
                    f"{n2}: {what} exact {kind} condition at t = {t2:g} s, where {n1} "
                    f"already sets {v1} (got {v2}); give each time once or pass tol > 0"
                )

    # ------------------------------------------------------------------ fast paths
    def mean_from_rows(self, d: NDArray[np.float64]) -> NDArray[np.float64]:
        """Mean given ``[start, goal, start_vel, goal_vel]`` rows, shape ``(4, n_dims)``.

        Returns:
            shape ``(n_steps, n_dims)``.
        """
        g = self._ends.get(_ALL)
        if g is None:
            g = self._ends[_ALL] = self.gains(ALL_ENDS)
        return (g.offset + g.gain @ d.reshape(-1)).reshape(self._shape)

    def mean_batch(
        self, d: NDArray[np.float64], out: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """Means for rows ``(n_targets, 4, n_dims)``; shape ``(n_targets, n_steps, n_dims)``.

        One matrix product ``[d, 1] @ [G^T; a]`` (the offset folded in as a last row),
        written into ``out`` when given (C-contiguous, ``(n_targets, n_steps, n_dims)``):
        reusing it saves the page faults of a fresh 64 MB result per 10,000 motions.
        """
        if self._batch is None:
            g = self.gains(ALL_ENDS)
            self._batch = np.ascontiguousarray(np.vstack([g.gain.T, g.offset[None, :]]))
        n = d.shape[0]
        rows = np.empty((n, d[0].size + 1))
        rows[:, :-1] = d.reshape(n, -1)
        rows[:, -1] = 1.0
        if out is None:
            return (rows @ self._batch).reshape(n, *self._shape)
        np.matmul(rows, self._batch, out=out.reshape(n, -1))
        return out

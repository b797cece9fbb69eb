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

__all__ = ["ALL_ENDS", "BATCH_BLOCK", "PriorConditioner"]

#: The pattern of ``generate``: start, goal and both velocities, exact.
ALL_ENDS = ConstraintPattern(start=True, goal=True, start_vel=True, goal_vel=True)

#: Targets per matrix product in :meth:`PriorConditioner.mean_batch`.
BATCH_BLOCK = 512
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
        self._ends: dict[
            tuple[bool, bool, bool, bool],
            tuple[ConditionedGains, NDArray[np.float64], NDArray[np.float64], tuple[int, int]],
        ] = {}
        self._all: ConditionedGains | None = None
        self._shape = (prior.n_steps, prior.n_dims)
        self._batch: dict[bool, NDArray[np.float64]] = {}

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
        if type(via) is tuple and not via and type(tol) in (float, int) and tol == 0:
            fast = self.condition_ends(start, goal, start_vel, goal_vel)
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

    def condition_ends(
        self,
        start: ArrayLike | None,
        goal: ArrayLike | None,
        start_vel: ArrayLike | None,
        goal_vel: ArrayLike | None,
    ) -> TrajectoryDistribution | None:
        """Exact end conditions only: the common case, without the general bookkeeping.

        The given values and a unit row ``e_0`` are stacked into ``c'`` of shape
        ``(n_given + 1, n_dims)``; the mean is the single product ``vec(c') @ H`` with
        ``H = [G^T; a e_0^T]`` (the offset folded in, :meth:`_ends_gain`), so one call
        costs one array construction, a finiteness check on Python floats and one
        BLAS mat-vec.

        Returns:
            the posterior, or None when the input needs the general path (to raise its
            error: a wrong shape, a non-number, NaN or inf, or a value so large that the
            sum of the values overflows).
        """
        key = (start is not None, goal is not None, start_vel is not None, goal_vel is not None)
        entry = self._ends.get(key)
        if entry is None:
            entry = self._ends_gain(key)
        gains, H, unit, shape = entry
        given = tuple(v for v in (start, goal, start_vel, goal_vel) if v is not None)
        try:
            c = np.array((*given, unit), dtype=np.float64)
        except (TypeError, ValueError):
            return None
        # a sum over Python floats is finite exactly when every value is (barring overflow)
        if c.shape != shape or not math.isfinite(sum(c.ravel().tolist())):
            return None
        mean = np.dot(c.ravel(), H).reshape(self._shape)  # np.dot: less dispatch than @
        return TrajectoryDistribution(mean=mean, values=c[:-1].ravel(), gains=gains)

    def _ends_gain(
        self, key: tuple[bool, bool, bool, bool]
    ) -> tuple[ConditionedGains, NDArray[np.float64], NDArray[np.float64], tuple[int, int]]:
        """Gains of an end pattern and ``H = [G^T; a e_0^T; 0]``, ``(n_cond + n_dims, N)``."""
        n = self.prior.n_dims
        gains = self.gains(ConstraintPattern(*key))
        n_cond = gains.gain.shape[1]
        H = np.zeros((n_cond + n, gains.gain.shape[0]))
        H[:n_cond] = gains.gain.T
        H[n_cond] = gains.offset
        unit = np.zeros(n)
        unit[0] = 1.0
        for arr in (H, unit):
            arr.setflags(write=False)
        entry = (gains, H, unit, (n_cond // n + 1, n))
        self._ends[key] = entry
        return entry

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
        g = self._all
        if g is None:
            g = self._all = self.gains(ALL_ENDS)
        return (g.offset + g.gain @ d.reshape(-1)).reshape(self._shape)

    def mean_batch(
        self,
        starts: NDArray[np.float64],
        goals: NDArray[np.float64],
        start_vels: NDArray[np.float64] | None,
        goal_vels: NDArray[np.float64] | None,
        out: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """Means of ``generate`` for many targets, shape ``(n_targets, n_steps, n_dims)``.

        Args:
            starts, goals: shape ``(n_targets, n_dims)``, validated by the caller.
            start_vels, goal_vels: the same or None (at rest).
            out: C-contiguous float64 ``(n_targets, n_steps, n_dims)`` to write into;
                reusing it saves the page faults of a fresh 64 MB result per 10,000
                motions.

        The means are the rows of ``[d, 1] @ H`` with ``H = [G^T; a]`` of the pattern
        "start, goal and both velocities" (the offset folded in as a last row). When
        both velocity arrays are None (at rest) the velocity columns of ``G``, which
        multiply zeros, are left out: 2 ``n_dims + 1`` instead of 4 ``n_dims + 1``
        columns, about half the arithmetic, the same posterior mean (to rounding). The
        product runs in blocks of :data:`BATCH_BLOCK` targets, measured faster than one
        large product (``benchmarks/bench_reconstruction.py``).
        """
        n_dims = self.prior.n_dims
        n = starts.shape[0]
        rest = start_vels is None and goal_vels is None
        H = self._batch_gain(rest)
        rows = np.empty((n, H.shape[0]))
        rows[:, :n_dims] = starts
        rows[:, n_dims : 2 * n_dims] = goals
        if not rest:
            for col, vel in ((2, start_vels), (3, goal_vels)):
                rows[:, col * n_dims : (col + 1) * n_dims] = 0.0 if vel is None else vel
        rows[:, -1] = 1.0
        result = np.empty((n, *self._shape)) if out is None else out
        flat = result.reshape(n, -1)
        for a in range(0, n, BATCH_BLOCK):
            b = min(a + BATCH_BLOCK, n)
            np.matmul(rows[a:b], H, out=flat[a:b])
        return result

    def _batch_gain(self, rest: bool) -> NDArray[np.float64]:
        """``H`` of :meth:`mean_batch`, shape ``(n_cols + 1, n_steps * n_dims)`` (cached)."""
        H = self._batch.get(rest)
        if H is None:
            g = self._all
            if g is None:
                g = self._all = self.gains(ALL_ENDS)
            cols = 2 * self.prior.n_dims if rest else g.gain.shape[1]
            H = np.ascontiguousarray(np.vstack([g.gain[:, :cols].T, g.offset[None, :]]))
            H.setflags(write=False)
            self._batch[rest] = H
        return H

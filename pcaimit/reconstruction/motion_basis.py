"""The public reconstruction object of Chapter 2: :class:`MotionBasis`.

``MotionBasis.fit`` computes the per-dimension PCA of demonstrations (Eq. 2.2);
``generate`` reconstructs a motion from boundary conditions (Eq. 2.5) with the exact
(Eq. 2.6/2.7) or ridge (Eq. 2.10) solve and a curve fitting (Eq. 2.12 or Hermite);
``replan`` continues a motion towards a new goal from ``t_c`` (Eq. 2.13).

Everything that depends only on the basis and ``lam`` is precomputed once and cached
(:mod:`pcaimit.reconstruction.operators`), so one generation is a single small matrix
product.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pcaimit.derivative import velocity_at
from pcaimit.errors import (
    InvalidValueError,
    ShapeError,
    TimeOutOfRangeError,
    TooFewDemonstrationsError,
)
from pcaimit.reconstruction.curve_fitting import CORRECTIONS
from pcaimit.reconstruction.lambda_selection import LamSelection, select_lam
from pcaimit.reconstruction.operators import GenerationOperator, boundary_matrix, build_operator
from pcaimit.reconstruction.pca_basis import pca_per_dimension, prepare_demonstrations
from pcaimit.reconstruction.replanning import SegmentGains
from pcaimit.validation import check_array, check_positive

__all__ = ["MotionBasis"]


def _readonly(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a = np.array(a, dtype=np.float64, copy=True)
    a.setflags(write=False)
    return a


class MotionBasis:
    """Mean and principal components of a set of primitives, per dimension.

    Attributes:
        mean: mean trajectory, shape ``(n_steps, n_dims)``.
        components: principal components, shape ``(n_dims, n_components, n_steps)``,
            each with unit RMS over the grid (zeros where the data have fewer).
        explained_variance_ratio: shape ``(n_dims, n_components)``.
        dt: grid period in [s]; the motion spans ``[0, (n_steps - 1) * dt]``.
        training: the demonstrations the basis was fitted on, shape
            ``(n_demos, n_steps, n_dims)``, or ``None`` (then ``lam="auto"`` is unavailable).

    Arrays are read-only. Construct with :meth:`fit`, or directly from stored arrays
    (the motion database does that).
    """

    def __init__(
        self,
        mean: ArrayLike,
        components: ArrayLike,
        explained_variance_ratio: ArrayLike,
        dt: float,
        *,
        training: ArrayLike | None = None,
    ) -> None:
        sizes: dict[str, int] = {}
        self.mean = _readonly(check_array(mean, "mean", ("n_steps", "n_dims"), sizes=sizes))
        self.components = _readonly(
            check_array(
                components, "components", ("n_dims", "n_components", "n_steps"), sizes=sizes
            )
        )
        self.explained_variance_ratio = _readonly(
            check_array(
                explained_variance_ratio,
                "explained_variance_ratio",
                ("n_dims", "n_components"),
                sizes=sizes,
            )
        )
        if sizes["n_steps"] < 4:
            raise ShapeError(f"mean: need at least 4 time steps, got {sizes['n_steps']}")
        self.dt = check_positive(dt, "dt")
        self.training = (
            None
            if training is None
            else _readonly(
                check_array(training, "training", (None, "n_steps", "n_dims"), sizes=sizes)
            )
        )
        self._operators: dict[tuple[float, str, int], GenerationOperator] = {}
        self._by_arguments: dict[tuple[Any, ...], GenerationOperator] = {}
        self._segments_by_arguments: dict[tuple[Any, ...], SegmentGains] = {}
        self._segments: dict[tuple[float, str, int], SegmentGains] = {}
        self._auto: dict[tuple[str, bool], LamSelection] = {}
        self._mean_flat = self.mean.reshape(-1)
        self._zero = np.zeros(self.n_dims)
        self._zero.setflags(write=False)

    # ------------------------------------------------------------------ construction
    @classmethod
    def fit(
        cls,
        Y: ArrayLike | Sequence[ArrayLike],
        dt: float | Sequence[float],
        n_components: int = 3,
        *,
        n_steps: int | None = None,
        duration: float | None = None,
        smoothing: float | str | None = None,
    ) -> MotionBasis:
        """Fit the per-dimension PCA basis of Eq. 2.2 to demonstrations.

        Args:
            Y: ``(n_demos, n_steps, n_dims)`` on a common grid, or a list of
                ``(n_frames_l, n_dims)`` demonstrations of different lengths and durations
                (stretched to the mean duration and resampled, Eq. 3.1).
            dt: sampling period in [s] (one per demonstration for a list).
            n_components: components per dimension (3 online, Eq. 2.2; 4 in Eq. 3.2).
            n_steps, duration: grid of the time normalisation, e.g. 201 and 4 s.
            smoothing: ``None``, ``"gcv"`` or a smoothing-spline parameter.

        Raises:
            TooFewDemonstrationsError: fewer demonstrations than components (or than 2).
            DegenerateDataError: a dimension with no variance across demonstrations.
            ShapeError, InvalidValueError: malformed or non-finite input.
        """
        if not isinstance(n_components, int | np.integer) or n_components < 1:
            raise InvalidValueError(f"n_components: expected an integer >= 1, got {n_components!r}")
        data, step = prepare_demonstrations(
            Y, dt, n_steps=n_steps, duration=duration, smoothing=smoothing
        )
        if data.shape[0] < n_components:
            raise TooFewDemonstrationsError(
                f"Y: {data.shape[0]} demonstrations cannot give {n_components} principal "
                f"components; pass n_components <= {data.shape[0]} or add demonstrations"
            )
        fit = pca_per_dimension(data, int(n_components))
        return cls(fit.mean, fit.components, fit.explained_variance_ratio, step, training=data)

    # ------------------------------------------------------------------ properties
    @property
    def n_steps(self) -> int:
        """Samples per motion."""
        return int(self.mean.shape[0])

    @property
    def n_dims(self) -> int:
        """Dimensions of the (augmented) position."""
        return int(self.mean.shape[1])

    @property
    def n_components(self) -> int:
        """Components stored per dimension."""
        return int(self.components.shape[1])

    @property
    def duration(self) -> float:
        """``tf - t0`` in [s]."""
        return (self.n_steps - 1) * self.dt

    @property
    def t(self) -> NDArray[np.float64]:
        """Time stamps in [s], shape ``(n_steps,)``."""
        return np.arange(self.n_steps, dtype=np.float64) * self.dt

    def __repr__(self) -> str:
        return (
            f"MotionBasis(n_steps={self.n_steps}, n_dims={self.n_dims}, "
            f"n_components={self.n_components}, dt={self.dt:g})"
        )

    # ------------------------------------------------------------------ solver set-up
    def select_lam(
        self, correction: str = "linear", *, zero_velocity: bool = False
    ) -> LamSelection:
        """Leave-one-out choice of ``lam`` and the number of components (cached).

        ``generate(..., lam="auto")`` uses ``select_lam(correction)``, which scores the
        held-out demonstrations with their own velocities; pass ``zero_velocity=True``
        and use the result's ``lam`` and ``n_used`` explicitly to tune for rest-to-rest
        motions. The first call costs a few tens of ms (one PCA per fold); see
        :mod:`pcaimit.reconstruction.lambda_selection`.
        """
        key = (correction, zero_velocity)
        if key not in self._auto:
            if self.training is None:
                raise TooFewDemonstrationsError(
                    "lam='auto' needs the demonstrations the basis was fitted on; this basis "
                    "was built from stored arrays without them"
                )
            self._auto[key] = select_lam(
                np.asarray(self.training),
                self.n_components,
                correction=correction,
                zero_velocity=zero_velocity,
            )
        return self._auto[key]

    def _resolve(
        self, lam: Any, correction: str, solver: str | None, n_components: int | None
    ) -> tuple[float, int]:
        if correction not in CORRECTIONS:
            raise InvalidValueError(
                f"correction: expected one of {', '.join(CORRECTIONS)}, got {correction!r}"
            )
        n_used = self.n_components if n_components is None else int(n_components)
        if not 0 <= n_used <= self.n_components:
            raise InvalidValueError(
                f"n_components: expected 0..{self.n_components}, got {n_components!r}"
            )
        if solver == "exact":
            return 0.0, n_used
        if solver not in (None, "ridge"):
            raise InvalidValueError(f"solver: expected 'exact' or 'ridge', got {solver!r}")
        if isinstance(lam, str):
            if lam != "auto":
                raise InvalidValueError(f"lam: expected a number >= 0 or 'auto', got {lam!r}")
            sel = self.select_lam(correction)
            return sel.lam, min(sel.n_used, n_used) if n_components is not None else sel.n_used
        try:
            value = float(lam)
        except (TypeError, ValueError):
            raise InvalidValueError(f"lam: expected a number >= 0 or 'auto', got {lam!r}") from None
        if not np.isfinite(value) or value < 0.0:
            raise InvalidValueError(f"lam: expected a finite number >= 0 or 'auto', got {lam!r}")
        if solver == "ridge" and value == 0.0:
            raise InvalidValueError(
                "lam: the ridge solver needs lam > 0 (lam=0 is the exact solve)"
            )
        return value, n_used

    def operator(
        self,
        lam: Any = 1e-2,
        correction: str = "linear",
        *,
        solver: str | None = None,
        n_components: int | None = None,
    ) -> GenerationOperator:
        """The precomputed affine generation map for these settings (cached per basis)."""
        try:
            return self._by_arguments[(lam, correction, solver, n_components)]
        except (KeyError, TypeError):
            pass
        key_lam, n_used = self._resolve(lam, correction, solver, n_components)
        key = (key_lam, correction, n_used)
        op = self._operators.get(key)
        if op is None:
            op = build_operator(
                self.mean,
                self.components,
                lam=key_lam,
                correction=correction,
                n_used=n_used,
                duration=self.duration,
                dims=[str(k) for k in range(self.n_dims)],
            )
            self._operators[key] = op
        try:
            self._by_arguments[(lam, correction, solver, n_components)] = op
        except TypeError:
            pass  # unhashable lam: resolved every call
        return op

    def _segment_gains(
        self, lam: Any, correction: str, solver: str | None, n_components: int | None
    ) -> SegmentGains:
        """Re-planning gains for every change time (cached, see ``replanning``)."""
        try:
            return self._segments_by_arguments[(lam, correction, solver, n_components)]
        except (KeyError, TypeError):
            pass
        key_lam, n_used = self._resolve(lam, correction, solver, n_components)
        gains = self._segments.get((key_lam, correction, n_used))
        if gains is None:
            gains = SegmentGains.build(
                np.asarray(self.mean),
                np.asarray(self.components),
                lam=key_lam,
                correction=correction,
                n_used=n_used,
                dims=[str(k) for k in range(self.n_dims)],
            )
            self._segments[(key_lam, correction, n_used)] = gains
        try:
            self._segments_by_arguments[(lam, correction, solver, n_components)] = gains
        except TypeError:
            pass
        return gains

    def boundary_matrix(self, n_components: int | None = None) -> NDArray[np.float64]:
        """``P`` of Eq. 2.6, shape ``(n_dims, 4, n_used + 1)`` (scaled velocity rows)."""
        n_used = self.n_components if n_components is None else int(n_components)
        return boundary_matrix(np.asarray(self.components), n_used)

    # ------------------------------------------------------------------ generation
    def _boundary_rows(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        start_vel: ArrayLike | None,
        goal_vel: ArrayLike | None,
        names: tuple[str, str, str, str] = ("start", "goal", "start_vel", "goal_vel"),
    ) -> NDArray[np.float64]:
        """Validated ``b`` of Eq. 2.5 as rows ``[x0, xf, v0, vf]``, shape ``(4, n_dims)``."""
        zero = self._zero
        values = (
            start,
            goal,
            zero if start_vel is None else start_vel,
            zero if goal_vel is None else goal_vel,
        )
        try:
            d = np.array(values, dtype=np.float64)
        except (TypeError, ValueError):
            d = np.empty(0)
        if d.shape != (4, self.n_dims):
            for name, v in zip(names, values, strict=True):
                shape = np.shape(v)
                if shape != (self.n_dims,):
                    raise ShapeError(f"{name}: expected shape ({self.n_dims},), got {shape}")
            raise ShapeError(f"{', '.join(names)}: expected numbers of shape ({self.n_dims},)")
        if not math.isfinite(d.sum()) and not np.isfinite(d).all():
            row = int(np.argwhere(~np.isfinite(d))[0, 0])
            raise InvalidValueError(f"{names[row]}: contains NaN or inf: {d[row]}")
        return d

    def generate(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        start_vel: ArrayLike | None = None,
        goal_vel: ArrayLike | None = None,
        lam: float | str = 1e-2,
        correction: str = "linear",
        *,
        solver: str | None = None,
        n_components: int | None = None,
    ) -> NDArray[np.float64]:
        """Reconstruct a motion from its boundary conditions (Eq. 2.10-2.12).

        Args:
            start, goal: positions at ``t0`` and ``tf``, shape ``(n_dims,)``, in the units
                of the data ([m], [rad]).
            start_vel, goal_vel: velocities in [unit / s], shape ``(n_dims,)``; ``None``
                means at rest.
            lam: ``> 0`` ridge (Eq. 2.10; relative to the scale of ``P``, see
                :mod:`~pcaimit.reconstruction.ridge_regression`), ``0`` exact (Eq. 2.6),
                ``"auto"`` leave-one-out cross-validation.
            correction: ``"linear"`` (Eq. 2.12: positions exact), ``"hermite"``
                (positions and velocities exact) or ``"none"`` (Eq. 2.11).
            solver: ``"exact"`` forces the exact solve; ``"ridge"`` requires ``lam > 0``.
            n_components: use only the leading components (default: all stored;
                ``0`` gives the mean plus the correction, the baseline).

        Returns:
            shape ``(n_steps, n_dims)``.
        """
        op = self.operator(lam, correction, solver=solver, n_components=n_components)
        d = self._boundary_rows(start, goal, start_vel, goal_vel)
        d -= op.raw_b_mean
        return (self._mean_flat + d.reshape(-1) @ op.raw_block).reshape(self.n_steps, self.n_dims)

    def generate_batch(
        self,
        starts: ArrayLike,
        goals: ArrayLike,
        start_vels: ArrayLike | None = None,
        goal_vels: ArrayLike | None = None,
        lam: float | str = 1e-2,
        correction: str = "linear",
        *,
        solver: str | None = None,
        n_components: int | None = None,
    ) -> NDArray[np.float64]:
        """:meth:`generate` for many targets at once.

        Args:
            starts, goals: shape ``(n_targets, n_dims)``.
            start_vels, goal_vels: shape ``(n_targets, n_dims)`` in [unit / s], or None.

        Returns:
            shape ``(n_targets, n_steps, n_dims)``.
        """
        op = self.operator(lam, correction, solver=solver, n_components=n_components)
        sizes = {"n_dims": self.n_dims}
        s = check_array(starts, "starts", ("n_targets", "n_dims"), sizes=sizes)
        g = check_array(goals, "goals", ("n_targets", "n_dims"), sizes=sizes)
        n = s.shape[0]
        d = np.empty((n, 4, self.n_dims))
        d[:, 0] = s
        d[:, 1] = g
        for col, vel, name in ((2, start_vels, "start_vels"), (3, goal_vels, "goal_vels")):
            if vel is None:
                d[:, col] = 0.0
            else:
                d[:, col] = check_array(vel, name, ("n_targets", "n_dims"), sizes=sizes)
        d -= op.raw_b_mean
        out = d.reshape(n, -1) @ op.raw_block
        out += self._mean_flat
        return out.reshape(n, self.n_steps, self.n_dims)

    def replan(
        self,
        y: ArrayLike,
        t_c: float,
        new_goal: ArrayLike,
        new_goal_vel: ArrayLike | None = None,
        lam: float | str = 1e-2,
        correction: str = "hermite",
        *,
        solver: str | None = None,
        n_components: int | None = None,
    ) -> NDArray[np.float64]:
        """Continue a motion towards a new goal from ``t_c`` (Eq. 2.13).

        The new boundary conditions are the position and velocity of ``y`` at ``t_c``
        and the new goal; the same basis restricted to ``[t_c, tf]`` gives the rest of the
        motion (Eq. 2.10-2.12 on the restricted grid). ``t_c`` is snapped to the nearest
        sample ``c``; ``y[:c + 1]`` is returned unchanged. With the default
        ``correction="hermite"`` the position and the velocity (of
        :mod:`pcaimit.derivative`) at ``t_c`` are continuous; ``"linear"`` (the thesis's
        Eq. 2.12) keeps only the position continuous.

        Args:
            y: the motion being executed, shape ``(n_steps, n_dims)``.
            t_c: time of the change in [s], ``dt <= t_c <= tf - 3 dt``.
            new_goal: shape ``(n_dims,)``.
            new_goal_vel: shape ``(n_dims,)`` in [unit / s], or None (at rest).

        Returns:
            shape ``(n_steps, n_dims)``.
        """
        traj = np.asarray(y, dtype=np.float64)
        if traj.shape != (self.n_steps, self.n_dims):
            raise ShapeError(f"y: expected shape ({self.n_steps}, {self.n_dims}), got {traj.shape}")
        try:
            tc = float(t_c)
        except (TypeError, ValueError):
            raise InvalidValueError(f"t_c: expected a time in [s], got {t_c!r}") from None
        c = round(tc / self.dt) if np.isfinite(tc) else -1
        if not np.isfinite(tc) or not 1 <= c <= self.n_steps - 4:
            raise TimeOutOfRangeError(
                f"t_c: {t_c!r} s is outside the motion's re-planning range "
                f"[{self.dt:g}, {(self.n_steps - 4) * self.dt:g}] s (motion spans "
                f"0..{self.duration:g} s)"
            )
        gains = self._segment_gains(lam, correction, solver, n_components)
        block, b_mean = gains.raw_layout(c, np.asarray(self.components), self.dt)
        # NaN or inf around t_c shows in y(t_c) or in the velocity (from y[c - 1], y[c + 1])
        d = self._boundary_rows(
            traj[c],
            new_goal,
            velocity_at(traj, c, self.dt),
            new_goal_vel,
            names=("y(t_c)", "new_goal", "y'(t_c)", "new_goal_vel"),
        )
        d -= b_mean
        out = traj.copy()
        out[c:] = self.mean[c:] + (d.reshape(-1) @ block).reshape(-1, self.n_dims)
        out[c] = traj[c]  # exact already up to rounding; keep y bit-identical up to t_c
        return out

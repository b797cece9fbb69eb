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

from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pcaimit.derivative import velocity_at
from pcaimit.errors import (
    InvalidValueError,
    ShapeError,
    TimeOutOfRangeError,
    TooFewDemonstrationsError,
)
from pcaimit.reconstruction.boundary_conditions import boundary_rows
from pcaimit.reconstruction.curve_fitting import Correction
from pcaimit.reconstruction.gaussian_conditioning import PriorConditioner
from pcaimit.reconstruction.gaussian_prior import GaussianPrior, PriorHyperparameters
from pcaimit.reconstruction.lambda_selection import LamSelection
from pcaimit.reconstruction.operators import GenerationOperator, boundary_matrix
from pcaimit.reconstruction.pca_basis import pca_per_dimension, prepare_demonstrations
from pcaimit.reconstruction.prior_selection import (
    Criterion,
    PriorSelection,
    SelectOn,
    select_prior,
)
from pcaimit.reconstruction.ridge_solver import RidgeSolver
from pcaimit.reconstruction.trajectory_distribution import TrajectoryDistribution
from pcaimit.validation import check_array, check_positive

__all__ = ["Lam", "MotionBasis", "Prior"]

#: The prior of a basis: ``"ridge"`` (Eq. 2.10, the thesis) or ``"gaussian"``
#: (:mod:`~pcaimit.reconstruction.gaussian_prior`).
Prior = Literal["ridge", "gaussian"]
#: A ridge parameter (``0`` is the exact solve, Eq. 2.6) or ``"auto"`` (leave-one-out).
Lam = float | Literal["auto"]
#: ``lam`` of ``generate`` when none is given (ridge bases).
DEFAULT_LAM = 1e-2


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
        gaussian: the learned trajectory prior of a ``prior="gaussian"`` basis, else None.
        prior_selection: the leave-one-out table behind ``gaussian.hyper`` when ``fit``
            chose it, else None.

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
        gaussian: GaussianPrior | None = None,
        prior_selection: PriorSelection | None = None,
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
        if gaussian is not None and gaussian.mean.shape != self.mean.shape:
            raise ShapeError(
                f"gaussian: prior of shape {gaussian.mean.shape}, basis {self.mean.shape}"
            )
        self.gaussian = gaussian
        self.prior_selection = prior_selection
        self._conditioner = None if gaussian is None else PriorConditioner(gaussian, self.dt)
        self._ridge = RidgeSolver(self.mean, self.components, self.dt, self.training)
        self._mean_flat = self.mean.reshape(-1)
        self._zero = np.zeros(self.n_dims)
        self._zero.setflags(write=False)

    # ------------------------------------------------------------------ construction
    @classmethod
    def fit(
        cls,
        Y: ArrayLike | Sequence[ArrayLike],
        dt: float | Sequence[float],
        n_components: int | None = None,
        *,
        prior: Prior = "ridge",
        hyper: PriorHyperparameters | None = None,
        select_on: SelectOn = "positions",
        criterion: Criterion = "loo-weighted",
        n_steps: int | None = None,
        duration: float | None = None,
        smoothing: float | str | None = None,
    ) -> MotionBasis:
        """Fit the per-dimension PCA basis of Eq. 2.2 (and, optionally, a gaussian prior).

        Args:
            Y: ``(n_demos, n_steps, n_dims)`` on a common grid, or a list of
                ``(n_frames_l, n_dims)`` demonstrations of different lengths and durations
                (stretched to the mean duration and resampled, Eq. 3.1).
            dt: sampling period in [s] (one per demonstration for a list).
            n_components: components per dimension (3 online, Eq. 2.2; 4 in Eq. 3.2);
                default ``min(3, n_demos)``.
            prior: ``"ridge"`` (the thesis: ``generate`` solves Eq. 2.10) or
                ``"gaussian"`` (:mod:`~pcaimit.reconstruction.gaussian_prior`: ``generate``
                and :meth:`condition` use the posterior of a prior learned from ``Y``).
            hyper: the gaussian prior's hyperparameters; default chosen by leave-one-out
                over ``Y`` (:mod:`~pcaimit.reconstruction.prior_selection`; with only 2
                demonstrations the defaults, ``criterion="fixed"``).
            select_on: the boundary conditions the leave-one-out choice scores.
            criterion: ``"loo-weighted"`` (default) or ``"loo-best"``.
            n_steps, duration: grid of the time normalisation, e.g. 201 and 4 s.
            smoothing: ``None``, ``"gcv"`` or a smoothing-spline parameter.

        Raises:
            TooFewDemonstrationsError: fewer demonstrations than components (or than 2).
            DegenerateDataError: a dimension with no variance across demonstrations.
            ShapeError, InvalidValueError: malformed or non-finite input.
        """
        if prior not in ("ridge", "gaussian"):
            raise InvalidValueError(f"prior: expected 'ridge' or 'gaussian', got {prior!r}")
        if n_components is not None and (
            not isinstance(n_components, int | np.integer) or n_components < 1
        ):
            raise InvalidValueError(f"n_components: expected an integer >= 1, got {n_components!r}")
        data, step = prepare_demonstrations(
            Y, dt, n_steps=n_steps, duration=duration, smoothing=smoothing
        )
        n_used = min(3, data.shape[0]) if n_components is None else int(n_components)
        if data.shape[0] < n_used:
            raise TooFewDemonstrationsError(
                f"Y: {data.shape[0]} demonstrations cannot give {n_used} principal "
                f"components; pass n_components <= {data.shape[0]} or add demonstrations"
            )
        fit = pca_per_dimension(data, n_used)
        gaussian = None
        selection = None
        if prior == "gaussian":
            if hyper is None and data.shape[0] >= 3:
                selection = select_prior(data, step, select_on=select_on, criterion=criterion)
                hyper = selection.hyper
            elif hyper is None:
                hyper = PriorHyperparameters(criterion="fixed")
            gaussian = GaussianPrior.from_demonstrations(data, hyper)
        return cls(
            fit.mean,
            fit.components,
            fit.explained_variance_ratio,
            step,
            training=data,
            gaussian=gaussian,
            prior_selection=selection,
        )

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

    @property
    def prior(self) -> Prior:
        """``"gaussian"`` if the basis carries a learned prior, else ``"ridge"``."""
        return "ridge" if self.gaussian is None else "gaussian"

    def __repr__(self) -> str:
        return (
            f"MotionBasis(n_steps={self.n_steps}, n_dims={self.n_dims}, "
            f"n_components={self.n_components}, dt={self.dt:g}, prior={self.prior!r})"
        )

    # ------------------------------------------------------------------ solver set-up
    def select_lam(
        self, *, correction: Correction = "linear", zero_velocity: bool = False
    ) -> LamSelection:
        """Leave-one-out choice of ``lam`` and the number of components (cached).

        ``generate(..., lam="auto")`` uses ``select_lam(correction=correction)``, which
        scores the held-out demonstrations with their own velocities; pass
        ``zero_velocity=True`` and use the result's ``lam`` and ``n_used`` explicitly to
        tune for rest-to-rest motions. See :mod:`pcaimit.reconstruction.lambda_selection`.
        """
        return self._ridge.select_lam(correction=correction, zero_velocity=zero_velocity)

    def operator(
        self,
        *,
        lam: Lam = DEFAULT_LAM,
        correction: Correction = "linear",
        n_components: int | None = None,
    ) -> GenerationOperator:
        """The precomputed affine generation map of the ridge solve (cached per basis).

        ``lam=0`` is the exact solve (Eq. 2.6/2.7), ``lam > 0`` ridge (Eq. 2.10).
        """
        return self._ridge.operator(lam=lam, correction=correction, n_components=n_components)

    def _ridge_settings(
        self, lam: Lam | None, correction: Correction | None, default: Correction
    ) -> tuple[Lam, Correction]:
        """``lam`` and ``correction`` of a ridge call; on a gaussian basis they must be None."""
        if self._conditioner is not None:
            for name, value in (("lam", lam), ("correction", correction)):
                if value is not None:
                    raise InvalidValueError(
                        f"{name}: a gaussian basis conditions its prior exactly and has no "
                        f"{name}; got {value!r} (fit with prior='ridge' to use it)"
                    )
        return (DEFAULT_LAM if lam is None else lam), (
            default if correction is None else correction
        )

    def boundary_matrix(self, n_components: int | None = None) -> NDArray[np.float64]:
        """``P`` of Eq. 2.6, shape ``(n_dims, 4, n_used + 1)`` (scaled velocity rows)."""
        n_used = self.n_components if n_components is None else int(n_components)
        return boundary_matrix(np.asarray(self.components), n_used)

    # ------------------------------------------------------------------ generation
    def condition(
        self,
        start: ArrayLike | None = None,
        goal: ArrayLike | None = None,
        start_vel: ArrayLike | None = None,
        goal_vel: ArrayLike | None = None,
        via: Sequence[Sequence[Any]] = (),
        tol: float = 0.0,
    ) -> TrajectoryDistribution:
        """The posterior over motions given conditions (gaussian basis only).

        ``None`` means "not constrained" (unlike :meth:`generate`, where a ``None``
        velocity means at rest). Formulas: :mod:`~pcaimit.reconstruction.trajectory_distribution`.

        Args:
            start, goal: positions at ``t = 0`` and ``t = T``, shape ``(n_dims,)``.
            start_vel, goal_vel: velocities there in [unit / s], shape ``(n_dims,)``.
            via: ``(t, position)`` or ``(t, position, velocity)`` items, ``t`` in [s] in
                ``[0, T]``, position ``(n_dims,)``, velocity ``(n_dims,)`` in [unit / s].
            tol: standard deviation of the position conditions in [unit] (velocities:
                ``tol / T``); 0 makes them exact.

        Returns:
            :class:`~pcaimit.reconstruction.trajectory_distribution.TrajectoryDistribution`
            with ``mean``/``std`` ``(n_steps, n_dims)``, ``cov()`` and ``sample(n, rng)``.

        Raises:
            InvalidValueError: a ridge basis (no prior), NaN, ``tol < 0``, or two exact
                conditions of the same kind at the same time.
            TimeOutOfRangeError: a via time outside ``[0, T]``.
            SingularBoundaryError: more or more dependent exact conditions than the prior
                can meet.
        """
        conditioner = self._conditioner
        if conditioner is None:
            raise InvalidValueError(
                "condition: this basis has no gaussian prior; fit it with prior='gaussian'"
            )
        if type(via) is tuple and not via and type(tol) is float and tol == 0.0:
            # exact end conditions: gains precomputed per pattern, one mat-vec
            fast = conditioner.condition_ends(start, goal, start_vel, goal_vel)
            if fast is not None:
                return fast
        return conditioner.condition(start, goal, start_vel, goal_vel, via, tol)

    def generate(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        start_vel: ArrayLike | None = None,
        goal_vel: ArrayLike | None = None,
        *,
        lam: Lam | None = None,
        correction: Correction | None = None,
        n_components: int | None = None,
    ) -> NDArray[np.float64]:
        """Reconstruct a motion from its boundary conditions (Eq. 2.10-2.12).

        On a gaussian basis this is ``condition(start, goal, start_vel or 0, goal_vel or
        0).mean``: every boundary condition exact, from gains built once.

        Args:
            start, goal: positions at ``t0`` and ``tf``, shape ``(n_dims,)``, in the units
                of the data ([m], [rad]).
            start_vel, goal_vel: velocities in [unit / s], shape ``(n_dims,)``; ``None``
                means at rest.
            lam: ridge basis only. ``> 0`` ridge (Eq. 2.10; relative to the scale of
                ``P``, see :mod:`~pcaimit.reconstruction.ridge_regression`), ``0`` exact
                (Eq. 2.6), ``"auto"`` leave-one-out cross-validation; default 1e-2.
            correction: ridge basis only. ``"linear"`` (default; Eq. 2.12: positions
                exact), ``"hermite"`` (positions and velocities exact) or ``"none"``
                (Eq. 2.11).
            n_components: ridge basis only: use only the leading components (default:
                all stored; ``0`` gives the mean plus the correction, the baseline).

        Returns:
            shape ``(n_steps, n_dims)``.
        """
        d = boundary_rows(start, goal, start_vel, goal_vel, self._zero)
        return self.generate_from_rows(d, lam=lam, correction=correction, n_components=n_components)

    def generate_from_rows(
        self,
        d: NDArray[np.float64],
        *,
        lam: Lam | None = None,
        correction: Correction | None = None,
        n_components: int | None = None,
    ) -> NDArray[np.float64]:
        """:meth:`generate` from boundary rows that the caller has built and checked (the
        online path, which builds them from a validated target).

        Args:
            d: ``b`` of Eq. 2.5 as rows ``[x0, xf, v0, vf]``, a finite float64 array of
                shape ``(4, n_dims)`` (velocities in [unit / s]); may be overwritten.
            lam, correction, n_components: as in :meth:`generate`.

        Returns:
            shape ``(n_steps, n_dims)``, a new C-contiguous array.
        """
        lam_v, corr = self._ridge_settings(lam, correction, "linear")
        if self._conditioner is not None:
            return self._conditioner.mean_from_rows(d)
        op = self.operator(lam=lam_v, correction=corr, n_components=n_components)
        d -= op.raw_b_mean
        return (self._mean_flat + d.reshape(-1) @ op.raw_block).reshape(self.n_steps, self.n_dims)

    def generate_batch(
        self,
        starts: ArrayLike,
        goals: ArrayLike,
        start_vels: ArrayLike | None = None,
        goal_vels: ArrayLike | None = None,
        *,
        lam: Lam | None = None,
        correction: Correction | None = None,
        n_components: int | None = None,
        out: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """:meth:`generate` for many targets at once.

        Args:
            starts, goals: shape ``(n_targets, n_dims)``.
            start_vels, goal_vels: shape ``(n_targets, n_dims)`` in [unit / s], or None.
            lam, correction, n_components: as in :meth:`generate`.
            out: gaussian basis only: a C-contiguous float64 array of shape
                ``(n_targets, n_steps, n_dims)`` to write into (saves allocating the
                result every call).

        Returns:
            shape ``(n_targets, n_steps, n_dims)``.
        """
        lam_v, corr = self._ridge_settings(lam, correction, "linear")
        sizes = {"n_dims": self.n_dims}
        s = check_array(starts, "starts", ("n_targets", "n_dims"), sizes=sizes)
        g = check_array(goals, "goals", ("n_targets", "n_dims"), sizes=sizes)
        n = s.shape[0]
        vels = [
            None if vel is None else check_array(vel, name, ("n_targets", "n_dims"), sizes=sizes)
            for vel, name in ((start_vels, "start_vels"), (goal_vels, "goal_vels"))
        ]
        if self._conditioner is not None:
            if out is not None and (
                out.shape != (n, self.n_steps, self.n_dims)
                or out.dtype != np.float64
                or not out.flags.c_contiguous
            ):
                raise ShapeError(
                    f"out: expected a C-contiguous float64 array of shape "
                    f"({n}, {self.n_steps}, {self.n_dims}), got {out.shape} {out.dtype}"
                )
            return self._conditioner.mean_batch(s, g, vels[0], vels[1], out)
        d = np.empty((n, 4, self.n_dims))
        d[:, 0] = s
        d[:, 1] = g
        for col, vel in ((2, vels[0]), (3, vels[1])):
            d[:, col] = 0.0 if vel is None else vel
        if out is not None:
            raise InvalidValueError("out: only a gaussian basis writes into out")
        op = self.operator(lam=lam_v, correction=corr, n_components=n_components)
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
        *,
        lam: Lam | None = None,
        correction: Correction | None = None,
        n_components: int | None = None,
    ) -> NDArray[np.float64]:
        """Continue a motion towards a new goal from ``t_c`` (Eq. 2.13).

        The new boundary conditions are the position and velocity of ``y`` at ``t_c``
        and the new goal; the same basis restricted to ``[t_c, tf]`` gives the rest of the
        motion (Eq. 2.10-2.12 on the restricted grid). ``t_c`` is snapped to the nearest
        sample ``c``; ``y[:c + 1]`` is returned unchanged. With the default
        ``correction="hermite"`` the position and the velocity (of
        :mod:`pcaimit.derivative`) at ``t_c`` are continuous; ``"linear"`` (the thesis's
        Eq. 2.12) keeps only the position continuous. On a gaussian basis the prior is
        conditioned on ``y(0)``, ``y'(0)``, ``y`` at samples ``c - 1`` and ``c``, ``y'(t_c)``
        and the new goal and its velocity (so the velocity at ``t_c`` is continuous).

        Args:
            y: the motion being executed, shape ``(n_steps, n_dims)``.
            t_c: time of the change in [s], ``dt <= t_c <= tf - 3 dt``.
            new_goal: shape ``(n_dims,)``.
            new_goal_vel: shape ``(n_dims,)`` in [unit / s], or None (at rest).
            lam, correction, n_components: ridge basis only, as in :meth:`generate`
                (default correction ``"hermite"``).

        Returns:
            shape ``(n_steps, n_dims)``.
        """
        lam_v, corr = self._ridge_settings(lam, correction, "hermite")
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
        # the motion before t_c is kept as it is (and its start conditions a gaussian
        # prior): it must be finite; the samples at c - 1..c + 1 are named below
        head = traj[: max(c - 1, 0)]
        if not np.isfinite(head).all():
            i = int(np.argmax(~np.isfinite(head).all(axis=1)))
            raise InvalidValueError(
                f"y: contains NaN or inf at sample {i} (t = {i * self.dt:g} s), before "
                f"t_c = {tc:g} s; the motion up to t_c is kept and must be finite"
            )
        # NaN or inf around t_c shows in y(t_c) or in the velocity (from y[c - 1], y[c + 1])
        d = boundary_rows(
            traj[c],
            new_goal,
            velocity_at(traj, c, self.dt),
            new_goal_vel,
            self._zero,
            names=("y(t_c)", "new_goal", "y'(t_c)", "new_goal_vel"),
        )
        out = traj.copy()
        if self._conditioner is not None:
            vias: list[tuple[float, Any] | tuple[float, Any, Any]] = [(c * self.dt, d[0], d[2])]
            if c >= 2:
                vias.insert(0, ((c - 1) * self.dt, traj[c - 1]))
            # the start velocity involves samples 0..2: implied by the positions if c <= 2
            v0 = velocity_at(traj, 0, self.dt) if c >= 3 else None
            post = self._conditioner.condition(traj[0], d[1], v0, d[3], vias, 0.0)
            out[c:] = post.mean[c:]
        else:
            gains = self._ridge.segment_gains(lam_v, corr, n_components)
            block, b_mean = gains.raw_layout(c, np.asarray(self.components), self.dt)
            d -= b_mean
            out[c:] = self.mean[c:] + (d.reshape(-1) @ block).reshape(-1, self.n_dims)
        out[c] = traj[c]  # exact already up to rounding; keep y bit-identical up to t_c
        return out

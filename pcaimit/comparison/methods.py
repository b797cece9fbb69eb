"""One small interface over every method of the comparison, and pcaimit's own entries.

A *method* is a frozen settings object with a ``label`` and ``fit(Y, dt)``; fitting
returns a *generator* whose ``generate(start, goal, start_vel, goal_vel)`` gives one
motion on the demonstrations' time grid. ``None`` velocities are the method's own
default: at rest for the thesis's ridge solve (its only option) and for DMP, free for the
gaussian prior (only the positions are conditioned). Methods that cannot take a velocity
(ProMP as wrapped here, GMR, the mean + Eq. 2.12 baseline) ignore it.

The peers (DMP, ProMP, GMR) live in :mod:`pcaimit.comparison.peers`; this module holds
pcaimit's :class:`~pcaimit.MotionBasis` (:class:`PcaimitMethod`) and the baseline of the
mean trajectory with Eq. 2.12's ramp and no components (:class:`MeanLinearMethod`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pcaimit.reconstruction import MotionBasis
from pcaimit.reconstruction.prior_selection import SelectOn
from pcaimit.reconstruction.trajectory_distribution import TrajectoryDistribution
from pcaimit.validation import check_array

__all__ = [
    "GaussianGenerator",
    "GaussianMethod",
    "Generator",
    "MeanLinearMethod",
    "Method",
    "PcaimitMethod",
]


class Generator(Protocol):
    """A fitted method: motions on the training grid from a start and a goal."""

    def generate(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        start_vel: ArrayLike | None = None,
        goal_vel: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        """One motion from ``start`` to ``goal`` (each ``(n_dims,)`` in [m]), optionally
        with end velocities in [m/s].

        Returns:
            shape ``(n_steps, n_dims)`` in [m], sampled every ``dt`` of the fit.
        """
        ...


class Method(Protocol):
    """Settings of a method; ``fit`` learns from demonstrations."""

    @property
    def label(self) -> str:
        """Name of the method in tables and figures."""
        ...

    def fit(self, Y: NDArray[np.float64], dt: float) -> Generator:
        """Learn from ``Y`` of shape ``(n_demos, n_steps, n_dims)`` in [m], period ``dt`` [s]."""
        ...


@dataclass(frozen=True)
class PcaimitMethod:
    """pcaimit's :class:`~pcaimit.MotionBasis` (Eq. 2.2 with Eq. 2.6/2.10 and 2.11/2.12).

    Attributes:
        lam: ridge parameter of Eq. 2.10; 0 is the exact solve of Eq. 2.6, ``"auto"``
            leave-one-out cross-validation over the fitted demonstrations.
        correction: ``"linear"`` (Eq. 2.12), ``"hermite"`` or ``"none"`` (Eq. 2.11).
        n_components: principal components per dimension (3 in the thesis).
        name: label; default derived from the settings.
    """

    lam: float | Literal["auto"] = 1e-2
    correction: Literal["linear", "hermite", "none"] = "linear"
    n_components: int = 3
    name: str = ""

    @property
    def label(self) -> str:
        """``name`` or e.g. ``"pcaimit lam=0.01 linear"``."""
        if self.name:
            return self.name
        lam = self.lam if isinstance(self.lam, str) else f"{self.lam:g}"
        return f"pcaimit lam={lam} {self.correction}"

    def fit(self, Y: NDArray[np.float64], dt: float) -> _PcaimitGenerator:
        """Fit a :class:`~pcaimit.MotionBasis` with ``n_components`` to ``Y``.

        With ``lam="auto"`` the leave-one-out choice of ``lam`` is made here too (it is
        cached by the basis), so that it counts as fitting time, not generation time.
        """
        basis = MotionBasis.fit(Y, dt=dt, n_components=self.n_components)
        if self.lam == "auto":
            basis.select_lam(correction=self.correction)  # the cross-validation counts as fitting
        return _PcaimitGenerator(basis=basis, lam=self.lam, correction=self.correction)


@dataclass(frozen=True)
class _PcaimitGenerator:
    basis: MotionBasis
    lam: float | Literal["auto"]
    correction: Literal["linear", "hermite", "none"]

    def generate(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        start_vel: ArrayLike | None = None,
        goal_vel: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        y = self.basis.generate(
            start, goal, start_vel, goal_vel, lam=self.lam, correction=self.correction
        )
        return np.asarray(y, dtype=np.float64)


@dataclass(frozen=True)
class GaussianMethod:
    """pcaimit's gaussian prior (:mod:`pcaimit.reconstruction.gaussian_prior`), conditioned
    exactly on the given positions (and velocities, when given).

    Attributes:
        select_on: the conditions the leave-one-out choice of the hyperparameters scores
            (match it to the protocol).
        name: label.
    """

    select_on: SelectOn = "positions"
    name: str = "pcaimit gaussian"

    @property
    def label(self) -> str:
        """The ``name``."""
        return self.name

    def fit(self, Y: NDArray[np.float64], dt: float) -> GaussianGenerator:
        """Fit the basis with ``prior="gaussian"`` (hyperparameters by leave-one-out)."""
        basis = MotionBasis.fit(Y, dt=dt, prior="gaussian", select_on=self.select_on)
        return GaussianGenerator(basis=basis)


@dataclass(frozen=True)
class GaussianGenerator:
    """A fitted :class:`GaussianMethod`; ``None`` velocities are not constrained."""

    basis: MotionBasis

    def distribution(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        start_vel: ArrayLike | None = None,
        goal_vel: ArrayLike | None = None,
    ) -> TrajectoryDistribution:
        """The posterior (mean, std, samples) given the conditions."""
        return self.basis.condition(start, goal, start_vel, goal_vel)

    def generate(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        start_vel: ArrayLike | None = None,
        goal_vel: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        return np.asarray(self.distribution(start, goal, start_vel, goal_vel).mean)


@dataclass(frozen=True)
class MeanLinearMethod:
    """Baseline: the mean demonstration plus Eq. 2.12's ramp, no principal components.

    ``y(t) = mean(t) + alpha + s (beta)``, ``s = t / T``, with ``alpha``/``beta`` making
    start and goal positions exact. What pcaimit adds to this is the components.
    """

    name: str = "mean + linear (no PCs)"

    @property
    def label(self) -> str:
        """The ``name``."""
        return self.name

    def fit(self, Y: NDArray[np.float64], dt: float) -> _MeanLinearGenerator:
        """Average ``Y`` over the demonstrations."""
        arr = check_array(Y, "Y", (None, None, None))
        mean = arr.mean(axis=0)
        mean.setflags(write=False)
        return _MeanLinearGenerator(mean=mean)


@dataclass(frozen=True)
class _MeanLinearGenerator:
    mean: NDArray[np.float64]

    def generate(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        start_vel: ArrayLike | None = None,
        goal_vel: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        s = np.linspace(0.0, 1.0, self.mean.shape[0])[:, None]
        alpha = np.asarray(start, dtype=np.float64) - self.mean[0]  # Eq. 2.12
        beta = np.asarray(goal, dtype=np.float64) - self.mean[-1] - alpha
        return self.mean + alpha + s * beta

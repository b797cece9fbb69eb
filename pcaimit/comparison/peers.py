"""The peer methods of the comparison, behind :class:`~pcaimit.comparison.methods.Method`.

- :class:`DmpMethod`: ``movement_primitives.dmp.DMP`` (Ijspeert et al. 2013; with
  ``smooth_scaling`` the modification of Pastor et al. 2009), the thesis's "DMP with WLS".
  A DMP imitates one trajectory; it imitates the mean of the demonstrations (its weight
  regression is linear in the demonstration and all demonstrations share the goal, so
  this equals averaging the per-demonstration weights). New motions: ``configure`` the
  start and goal, then ``open_loop``.
- :class:`PrompMethod`: ``movement_primitives.promp.ProMP`` (Paraschos et al. 2013),
  learned by its EM ``imitate`` from all demonstrations, conditioned on the start
  position at ``t = 0`` and the goal position at ``t = T`` (``condition_position``,
  noise-free); the motion is the conditioned mean.
- :class:`GmrMethod`: ``gmr.GMM`` over ``(t, x, y)``, Gaussian mixture regression of the
  position on time (the thesis's "GMM-GMR"). It has no start or goal input: it always
  returns the demonstrated mean motion. That is the point of the thesis's comparison.
- :class:`DmpGmrMethod`: a DMP that imitates the GMR trajectory (the thesis's "DMP with
  GMR").

The peer libraries are optional dependencies; they are imported inside ``fit``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pcaimit.errors import ShapeError
from pcaimit.validation import check_array, check_positive

__all__ = ["DmpGmrMethod", "DmpMethod", "GmrMethod", "PrompMethod"]


def _check_fit_input(Y: ArrayLike, dt: float) -> tuple[NDArray[np.float64], float]:
    arr = check_array(Y, "Y", (None, None, None))
    if arr.shape[1] < 3:
        raise ShapeError(f"Y: need at least 3 time steps, got {arr.shape[1]}")
    return arr, check_positive(dt, "dt")


@dataclass(frozen=True)
class DmpMethod:
    """Settings of the DMP peer.

    Attributes:
        n_weights_per_dim: radial basis functions of the forcing term per dimension.
        alpha_y: spring-damper gain (library default 25).
        beta_y: spring-damper gain (library default 6.25 = alpha_y / 4, critically damped).
        smooth_scaling: Pastor et al.'s scaling of the forcing term to new start/goal.
        int_dt: Euler/RK4 integration step of the library in [s].
        name: label.
    """

    n_weights_per_dim: int = 50
    alpha_y: float = 25.0
    beta_y: float = 6.25
    smooth_scaling: bool = False
    int_dt: float = 1e-3
    name: str = "DMP"

    @property
    def label(self) -> str:
        """The ``name``."""
        return self.name

    def fit(self, Y: NDArray[np.float64], dt: float) -> _DmpGenerator:
        """Imitate the mean of ``Y`` (shape ``(n_demos, n_steps, n_dims)``, [m]; ``dt`` [s])."""
        arr, dt = _check_fit_input(Y, dt)
        return _fit_dmp(self, arr.mean(axis=0), dt)


def _fit_dmp(settings: DmpMethod, y: NDArray[np.float64], dt: float) -> _DmpGenerator:
    from movement_primitives.dmp import DMP

    n_steps, n_dims = y.shape
    T = np.arange(n_steps) * dt
    dmp = DMP(
        n_dims=n_dims,
        execution_time=float(T[-1]),
        dt=dt,
        n_weights_per_dim=settings.n_weights_per_dim,
        int_dt=settings.int_dt,
        smooth_scaling=settings.smooth_scaling,
        alpha_y=settings.alpha_y,
        beta_y=settings.beta_y,
    )
    dmp.imitate(T, y)
    return _DmpGenerator(dmp=dmp, n_steps=n_steps)


@dataclass(frozen=True)
class _DmpGenerator:
    dmp: Any
    n_steps: int

    def generate(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        start_vel: ArrayLike | None = None,
        goal_vel: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        n_dims = np.shape(start)[0]
        zero = np.zeros(n_dims)
        self.dmp.configure(
            start_y=np.asarray(start, dtype=np.float64),
            goal_y=np.asarray(goal, dtype=np.float64),
            start_yd=zero if start_vel is None else np.asarray(start_vel, dtype=np.float64),
            goal_yd=zero if goal_vel is None else np.asarray(goal_vel, dtype=np.float64),
        )
        _, y = self.dmp.open_loop()
        # open_loop samples np.arange(0, T + dt, dt): n_steps or n_steps + 1 samples
        if y.shape[0] < self.n_steps:
            raise ShapeError(f"DMP open_loop returned {y.shape[0]} steps, expected {self.n_steps}")
        return np.asarray(y[: self.n_steps], dtype=np.float64)


@dataclass(frozen=True)
class PrompMethod:
    """Settings of the ProMP peer.

    Attributes:
        n_weights_per_dim: normalised radial basis functions per dimension.
        n_iter: maximum EM iterations of ``ProMP.imitate``.
        name: label.
    """

    n_weights_per_dim: int = 20
    n_iter: int = 1000
    name: str = "ProMP"

    @property
    def label(self) -> str:
        """The ``name``."""
        return self.name

    def fit(self, Y: NDArray[np.float64], dt: float) -> _PrompGenerator:
        """Learn the weight distribution from all of ``Y`` ((n_demos, n_steps, n_dims), [m])."""
        from movement_primitives.promp import ProMP

        arr, _ = _check_fit_input(Y, dt)
        n_demos, n_steps, n_dims = arr.shape
        s = np.linspace(0.0, 1.0, n_steps)  # ProMP normalises time to [0, 1] anyway
        promp = ProMP(n_dims=n_dims, n_weights_per_dim=self.n_weights_per_dim)
        promp.imitate(np.tile(s, (n_demos, 1)), arr, n_iter=self.n_iter)
        return _PrompGenerator(promp=promp, s=s)


@dataclass(frozen=True)
class _PrompGenerator:
    promp: Any
    s: NDArray[np.float64]

    def generate(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        start_vel: ArrayLike | None = None,
        goal_vel: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        """Conditioned on the positions only (the wrapped ProMP has no velocity conditioning)."""
        return np.asarray(self.conditioned(start, goal).mean_trajectory(self.s.copy()))

    def conditioned(self, start: ArrayLike, goal: ArrayLike) -> Any:
        """The ProMP conditioned on ``start`` at ``t = 0`` and ``goal`` at ``t = T``."""
        return self.promp.condition_position(
            np.asarray(start, dtype=np.float64), t=0.0, t_max=1.0
        ).condition_position(np.asarray(goal, dtype=np.float64), t=1.0, t_max=1.0)
        # (mean_trajectory divides its time argument in place: callers pass a copy)


@dataclass(frozen=True)
class GmrMethod:
    """Settings of the GMM-GMR peer (mixture over ``(t, y_1..y_n)``, regression on ``t``).

    Attributes:
        n_components: Gaussians of the mixture.
        seed: seed of the EM initialisation (k-means++).
        name: label.
    """

    n_components: int = 10
    seed: int = 0
    name: str = "GMR"

    @property
    def label(self) -> str:
        """The ``name``."""
        return self.name

    def fit(self, Y: NDArray[np.float64], dt: float) -> _GmrGenerator:
        """Fit the mixture to all samples of ``Y`` ((n_demos, n_steps, n_dims), [m])."""
        arr, dt = _check_fit_input(Y, dt)
        return _fit_gmr(self, arr, dt)


def _fit_gmr(settings: GmrMethod, Y: NDArray[np.float64], dt: float) -> _GmrGenerator:
    from gmr import GMM

    n_demos, n_steps, n_dims = Y.shape
    t = np.arange(n_steps, dtype=np.float64) * dt
    X = np.concatenate([np.tile(t, n_demos)[:, None], Y.reshape(-1, n_dims)], axis=1)
    gmm = GMM(n_components=settings.n_components, random_state=settings.seed)
    gmm.from_samples(X, init_params="kmeans++")
    return _GmrGenerator(gmm=gmm, t=t[:, None])


@dataclass(frozen=True)
class _GmrGenerator:
    gmm: Any
    t: NDArray[np.float64]

    def generate(
        self,
        start: ArrayLike,
        goal: ArrayLike,
        start_vel: ArrayLike | None = None,
        goal_vel: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        """The regression of position on time; the conditions are not used."""
        return np.asarray(self.gmm.predict([0], self.t), dtype=np.float64)


@dataclass(frozen=True)
class DmpGmrMethod:
    """A DMP imitating the GMR trajectory ("DMP with GMR" of the thesis).

    Attributes:
        gmr: settings of the mixture.
        dmp: settings of the DMP.
        name: label.
    """

    gmr: GmrMethod = GmrMethod()
    dmp: DmpMethod = DmpMethod()
    name: str = "DMP+GMR"

    @property
    def label(self) -> str:
        """The ``name``."""
        return self.name

    def fit(self, Y: NDArray[np.float64], dt: float) -> _DmpGenerator:
        """Fit GMR to ``Y``, then a DMP to its regression of position on time."""
        arr, dt = _check_fit_input(Y, dt)
        reference = _fit_gmr(self.gmr, arr, dt).generate(arr[0, 0], arr[0, -1])
        return _fit_dmp(self.dmp, reference, dt)

r"""Conditioning the Gaussian trajectory prior on linear conditions: the posterior.

With the prior ``y ~ N(mu, Sigma)``, ``Sigma = U U^T + v_bar K ⊗ I``
(:class:`~pcaimit.reconstruction.gaussian_prior.GaussianPrior`) and conditions
``C y = c + e``, ``e ~ N(0, R)`` (``C``: positions and velocities at chosen times, rows of
shape ``(n_cond, n_steps * n_dims)``), the posterior is Gaussian with

.. math::

    G = \Sigma C^T (C \Sigma C^T + R)^{-1}, \qquad
    \mu_{post} = \mu + G (c - C \mu) = a + G c, \quad a = \mu - G C \mu,

    \Sigma_{post} = \Sigma - G C \Sigma.

``G``, ``a`` and ``C`` depend only on *which* conditions are imposed (the
:class:`ConstraintPattern`: which of start, goal, their velocities, the via times, the
tolerance), not on their values, so they are computed once per pattern
(:class:`ConditionedGains`) and a conditioned mean is one ``(n_steps n_dims, n_cond)``
mat-vec. Only the columns ``Sigma C^T`` are ever formed (from ``U`` and ``K``), never the
``(n_steps n_dims)^2`` covariance, except by :meth:`TrajectoryDistribution.cov`. Samples use
Matheron's rule: with a prior sample ``y = mu + U z_1 + vec(F Z_2)`` (``F F^T = v_bar K``),
``y + G (c + e - C y)`` is an exact posterior sample.

Times of via points are in [s] on ``[0, T]``; a position between two samples is the linear
interpolation of the two, a velocity the same interpolation of the velocities of
:mod:`pcaimit.derivative` (second-order differences), so the conditioned mean meets the
conditions as :func:`pcaimit.derivative.derivative` measures them. ``tol`` is the standard
deviation of the position conditions in [unit]; velocity conditions get ``tol / T`` in
[unit / s] (the thesis's velocity scaling, :mod:`~pcaimit.reconstruction.boundary_conditions`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import SingularBoundaryError
from pcaimit.reconstruction.gaussian_prior import GaussianPrior

__all__ = [
    "ConditionedGains",
    "ConstraintPattern",
    "TrajectoryDistribution",
    "constraint_matrix",
    "derivative_matrix",
]


@dataclass(frozen=True)
class ConstraintPattern:
    """Which conditions are imposed, without their values (the key of the gain cache).

    The value vector ``c`` is ordered: start ``(n_dims,)``, goal, start velocity, goal
    velocity (each only if imposed), then per via point its position and, if given, its
    velocity.

    Attributes:
        start, goal: position at ``t = 0`` / ``t = T`` imposed.
        start_vel, goal_vel: velocity at ``t = 0`` / ``t = T`` imposed.
        via: ``(t, has_velocity)`` per via point, ``t`` in [s].
        tol: standard deviation of the position conditions in [unit]; 0 is exact.
    """

    start: bool = True
    goal: bool = True
    start_vel: bool = False
    goal_vel: bool = False
    via: tuple[tuple[float, bool], ...] = ()
    tol: float = 0.0

    def n_conditions(self, n_dims: int) -> int:
        """Length of the value vector ``c``."""
        ends = int(self.start) + int(self.goal) + int(self.start_vel) + int(self.goal_vel)
        return n_dims * (ends + sum(1 + int(v) for _, v in self.via))


def derivative_matrix(n_steps: int, dt: float) -> NDArray[np.float64]:
    """``D`` with ``D @ x == pcaimit.derivative.derivative(x, dt, axis=0)``.

    Returns:
        shape ``(n_steps, n_steps)`` in [1 / s].
    """
    return np.asarray(np.gradient(np.eye(n_steps), dt, axis=0, edge_order=2), dtype=np.float64)


def _interpolation_row(n_steps: int, t: float, dt: float) -> NDArray[np.float64]:
    """Weights of the linear interpolation at time ``t`` [s], shape ``(n_steps,)``."""
    u = t / dt
    i0 = min(int(np.floor(u)), n_steps - 2)
    w = u - i0
    row = np.zeros(n_steps)
    row[i0] = 1.0 - w
    row[i0 + 1] = w
    if abs(w) < 1e-12:
        row[i0], row[i0 + 1] = 1.0, 0.0
    elif abs(1.0 - w) < 1e-12:
        row[i0], row[i0 + 1] = 0.0, 1.0
    return row


def constraint_matrix(
    pattern: ConstraintPattern, n_steps: int, n_dims: int, dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``C`` of the module docstring and the noise variances (diagonal of ``R``).

    Args:
        pattern: the conditions.
        n_steps, n_dims: trajectory size.
        dt: sampling period in [s].

    Returns:
        ``C`` shape ``(n_cond, n_steps * n_dims)`` and ``r`` shape ``(n_cond,)`` in
        [unit^2] (positions) and [unit^2 / s^2] (velocities).
    """
    D = derivative_matrix(n_steps, dt)
    T = (n_steps - 1) * dt
    time_rows: list[tuple[NDArray[np.float64], bool]] = []  # (weights over samples, is_vel)
    e0 = np.zeros(n_steps)
    e0[0] = 1.0
    eT = np.zeros(n_steps)
    eT[-1] = 1.0
    if pattern.start:
        time_rows.append((e0, False))
    if pattern.goal:
        time_rows.append((eT, False))
    if pattern.start_vel:
        time_rows.append((D[0], True))
    if pattern.goal_vel:
        time_rows.append((D[-1], True))
    for t, has_vel in pattern.via:
        row = _interpolation_row(n_steps, t, dt)
        time_rows.append((row, False))
        if has_vel:
            time_rows.append((row @ D, True))
    n_cond = n_dims * len(time_rows)
    C = np.zeros((n_cond, n_steps, n_dims))
    r = np.empty(n_cond)
    for j, (w, is_vel) in enumerate(time_rows):
        for k in range(n_dims):
            C[j * n_dims + k, :, k] = w
        r[j * n_dims : (j + 1) * n_dims] = (pattern.tol / T if is_vel else pattern.tol) ** 2
    return C.reshape(n_cond, n_steps * n_dims), r


@dataclass(frozen=True)
class ConditionedGains:
    """Everything the posterior needs that does not depend on the condition values.

    Attributes:
        pattern: the conditions.
        prior: the prior.
        C: shape ``(n_cond, n_steps * n_dims)``.
        noise: diagonal of ``R``, shape ``(n_cond,)``.
        gain: ``G``, shape ``(n_steps * n_dims, n_cond)`` (column-major).
        offset: ``a = mu - G C mu``, shape ``(n_steps * n_dims,)``.
        cov_C: ``Sigma C^T``, shape ``(n_steps * n_dims, n_cond)``.
        K: ``v_bar K``, shape ``(n_steps, n_steps)`` in [unit^2].
        F: ``F`` with ``F F^T = v_bar K``, shape ``(n_steps, r_K)`` (prior samples).
    """

    pattern: ConstraintPattern
    prior: GaussianPrior = field(repr=False)
    C: NDArray[np.float64] = field(repr=False)
    noise: NDArray[np.float64] = field(repr=False)
    gain: NDArray[np.float64] = field(repr=False)
    offset: NDArray[np.float64] = field(repr=False)
    cov_C: NDArray[np.float64] = field(repr=False)
    K: NDArray[np.float64] = field(repr=False)
    F: NDArray[np.float64] = field(repr=False)

    @classmethod
    def build(
        cls,
        prior: GaussianPrior,
        K: NDArray[np.float64],
        F: NDArray[np.float64],
        pattern: ConstraintPattern,
        dt: float,
    ) -> ConditionedGains:
        """Solve for ``G`` and ``a`` (module docstring) by a Cholesky factorisation.

        Args:
            prior: the prior.
            K: ``v_bar K``, shape ``(n_steps, n_steps)``.
            F: its factor, shape ``(n_steps, r_K)``.
            pattern: the conditions.
            dt: sampling period in [s].

        Raises:
            SingularBoundaryError: ``C Sigma C^T + R`` is singular: more exact conditions
                than the prior can meet, or conditions that repeat each other.
        """
        C, noise = constraint_matrix(pattern, prior.n_steps, prior.n_dims, dt)
        U = prior.factor
        n_cond = C.shape[0]
        smooth = K @ C.T.reshape(prior.n_steps, prior.n_dims * n_cond)  # (K ⊗ I) C^T
        cov_C = U @ (C @ U).T + smooth.reshape(prior.n_steps * prior.n_dims, n_cond)
        gram = C @ cov_C + np.diag(noise)
        gram = 0.5 * (gram + gram.T)
        scale = float(np.max(np.diag(gram))) if n_cond else 1.0
        try:
            chol = np.linalg.cholesky(gram)
        except np.linalg.LinAlgError:
            chol = None
        if chol is None or (n_cond and float(np.min(np.diag(chol))) ** 2 < 1e-13 * scale):
            raise SingularBoundaryError(
                f"conditions: {n_cond} conditions ({pattern}) are degenerate for the "
                "gaussian prior: they repeat each other or ask more than the prior can meet "
                "exactly; remove some or pass tol > 0"
            )
        Z = np.linalg.solve(chol.T, np.linalg.solve(chol, cov_C.T))  # gram^-1 C Sigma
        gain = np.asfortranarray(Z.T)  # column-major: G @ c is the fastest mat-vec
        mu = prior.mean.reshape(-1)
        offset = mu - gain @ (C @ mu)
        for arr in (C, noise, gain, offset, cov_C):
            arr.setflags(write=False)
        return cls(pattern, prior, C, noise, gain, offset, cov_C, K, F)

    @cached_property
    def std(self) -> NDArray[np.float64]:
        """Posterior standard deviation, shape ``(n_steps, n_dims)`` in [unit].

        ``diag(Sigma_post) = diag(Sigma) - sum_j G_ij (Sigma C^T)_ij``.

        Where this difference cancels (posterior variance below ``1e-6`` of the prior's:
        at and next to exactly conditioned samples) its rounding error, about
        ``cond(C Sigma C^T) eps`` of the prior variance, would show as a std of
        ``1e-8``-``1e-7`` of the prior std; those entries are recomputed in the
        Joseph form ``a_i Sigma a_i^T + sum_j G_ij^2 r_j`` with ``a_i = e_i - G_i C``,
        a sum of non-negative terms that is exact to rounding.
        """
        prior = self.prior
        U = prior.factor
        prior_var = np.sum(U**2, axis=1) + np.repeat(np.diag(self.K), prior.n_dims)
        var = prior_var - np.sum(self.gain * self.cov_C, axis=1)
        low = np.flatnonzero(var < 1e-6 * prior_var)
        if low.size:
            G = self.gain[low]
            m = np.arange(low.size)
            A = -(G @ self.C)  # rows a_i, shape (m, N)
            A[m, low] += 1.0
            CU = self.C @ U
            AU = U[low] - G @ CU
            # rows of A (K ⊗ I) = (K ⊗ I)[low] - G ((K ⊗ I) C^T)^T, (K ⊗ I) C^T from cov_C
            KC = self.cov_C - U @ CU.T
            t, k = np.divmod(low, prior.n_dims)
            K_rows = np.zeros((low.size, prior.n_steps, prior.n_dims))
            K_rows[m, :, k] = self.K[t]
            AK = K_rows.reshape(low.size, -1) - G @ KC.T
            var[low] = (
                np.sum(AU**2, axis=1)
                + np.sum(AK * A, axis=1)
                + np.sum(self.gain[low] ** 2 * self.noise, axis=1)
            )
        out = np.sqrt(np.maximum(var, 0.0)).reshape(prior.n_steps, prior.n_dims)
        out.setflags(write=False)
        return out

    def covariance(self) -> NDArray[np.float64]:
        """``Sigma_post``, shape ``(n_steps n_dims, n_steps n_dims)``, index ``t n_dims + k``."""
        prior = self.prior
        cov = prior.factor @ prior.factor.T + np.kron(self.K, np.eye(prior.n_dims))
        cov -= self.gain @ self.cov_C.T
        return 0.5 * (cov + cov.T)


@dataclass(frozen=True)
class TrajectoryDistribution:
    """The posterior over trajectories given the conditions (module docstring).

    Attributes:
        mean: posterior mean, shape ``(n_steps, n_dims)`` in [unit]; meets exact
            conditions to rounding.
        values: the condition values ``c``, shape ``(n_cond,)``.
        gains: the per-pattern :class:`ConditionedGains`.
    """

    mean: NDArray[np.float64]
    values: NDArray[np.float64] = field(repr=False)
    gains: ConditionedGains = field(repr=False)

    @property
    def std(self) -> NDArray[np.float64]:
        """Posterior standard deviation, shape ``(n_steps, n_dims)``; ~0 where exact."""
        return self.gains.std

    def cov(self) -> NDArray[np.float64]:
        """Full posterior covariance, shape ``(n_steps * n_dims, n_steps * n_dims)``.

        Index ``t * n_dims + k`` (C order of ``(n_steps, n_dims)``); block ``[k::n_dims,
        k::n_dims]`` is dimension ``k`` over time. In [unit^2].
        """
        return self.gains.covariance()

    def sample(self, n: int, rng: np.random.Generator) -> NDArray[np.float64]:
        """``n`` exact posterior samples by Matheron's rule (module docstring).

        Args:
            n: number of samples, >= 1.
            rng: the random generator.

        Returns:
            shape ``(n, n_steps, n_dims)``.
        """
        g = self.gains
        U, F = g.prior.factor, g.F
        n_steps, n_dims = self.mean.shape
        # prior sample mu + U z1 + vec(F Z2): the kernel part as (n_steps, r_K) @ (r_K, n_dims)
        smooth = F @ rng.standard_normal((n, F.shape[1], n_dims))  # (n, n_steps, n_dims)
        prior = smooth.reshape(n, -1)
        prior += rng.standard_normal((n, U.shape[1])) @ U.T
        prior += g.prior.mean.reshape(-1)
        target = self.values - prior @ g.C.T
        if np.any(g.noise > 0):
            target += rng.standard_normal((n, g.noise.size)) * np.sqrt(g.noise)
        post = prior + target @ g.gain.T
        return post.reshape(n, n_steps, n_dims)

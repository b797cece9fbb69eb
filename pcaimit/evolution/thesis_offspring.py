"""Eq. 3.2-3.6 as the thesis writes them (``EvolutionConfig(method="thesis")``).

Per dimension ``k``, with the PCA of the parents (4 unit-RMS components) and
``Phi_k = [pc_k,1 .. pc_k,4, 1]`` of shape ``(n_steps, 5)``::

    p_k = mean_k + Phi_k gamma_k                                         (Eq. 3.2)
    A_k gamma_k = b_k - L mean_k,   A_k = L Phi_k  (4 x 5)                 (Eq. 2.5)
    gamma_k,i0 - sigma_k,i <= gamma_k,i <= gamma_k,i0 + sigma_k,i,  i = 1..5  (Eq. 3.6)

with ``gamma_k,i0`` the ridge solution of Eq. 2.10 for ``i = 1..4`` and ``gamma_k,50 = 0``.
When ``A_k`` has rank 4 the four boundary conditions leave a line of exact solutions,
``gamma_k(s) = gamma_p + s n_k`` (``gamma_p`` the point of the line nearest ``gamma_k0``,
``n_k`` the null vector of ``A_k``): one free coefficient per dimension. Eq. 3.6 on all
five coefficients cuts the line to an interval ``s_lo <= s <= s_hi``. The optimiser
(L-BFGS-B with the exact gradient, run to convergence) searches ``s`` from the point of the
interval nearest ``gamma_k0``.

Fallback (documented, counted per generation as ``GenerationReport.n_fallback``): when
``A_k`` has rank < 4 (fewer than 5 parents give fewer than 4 non-zero components; 3 parents
give 2) or the line misses the box of Eq. 3.6, Eq. 3.2 cannot meet the boundary conditions
within the bounds. That dimension then uses pcaimit's construction: the 4 components with
the Hermite curve fitting (boundary conditions exact), their coefficients free within
Eq. 3.6 around the ridge start.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from pcaimit.evolution.config import EvolutionConfig
from pcaimit.evolution.offspring_problem import OffspringProblem, OffspringTask
from pcaimit.reconstruction.boundary_conditions import boundary_functional
from pcaimit.reconstruction.curve_fitting import correction_operator
from pcaimit.reconstruction.operators import boundary_matrix
from pcaimit.reconstruction.pca_basis import pca_per_dimension
from pcaimit.reconstruction.ridge_regression import ridge_gain

__all__ = ["BoundaryLine", "ThesisProblem", "boundary_line", "thesis_problem"]

#: Relative singular value below which ``A_k`` counts as rank-deficient.
_RANK_TOL = 1e-9


class BoundaryLine(NamedTuple):
    """The exact solutions of ``A gamma = r`` inside the box of Eq. 3.6.

    Attributes:
        point: ``gamma_p``, the solution nearest ``gamma0``, shape ``(5,)``.
        direction: unit null vector ``n`` of ``A``, shape ``(5,)``.
        lower, upper: the interval of ``s`` with ``gamma0 - sigma <= gamma_p + s n <=
            gamma0 + sigma``.
    """

    point: NDArray[np.float64]
    direction: NDArray[np.float64]
    lower: float
    upper: float


def boundary_line(
    A: NDArray[np.float64],
    r: NDArray[np.float64],
    gamma0: NDArray[np.float64],
    sigma: NDArray[np.float64],
) -> BoundaryLine | str:
    """The one-parameter family of Eq. 3.2 coefficients that meet Eq. 2.5 and Eq. 3.6.

    Args:
        A: boundary matrix ``L Phi``, shape ``(4, 5)`` (rows ``x0, xf, T v0, T vf``).
        r: boundary residual ``b - L mean``, shape ``(4,)``.
        gamma0: initial coefficients, shape ``(5,)``.
        sigma: bound half-widths of Eq. 3.6, shape ``(5,)``, >= 0.

    Returns:
        :class:`BoundaryLine`, or the reason (a string) why there is none.
    """
    _, sv, vt = np.linalg.svd(A)
    if sv[-1] < _RANK_TOL * max(sv[0], 1e-300):
        return f"rank {int(np.sum(sv >= _RANK_TOL * sv[0]))} < 4"
    n = vt[-1]
    point = gamma0 + np.linalg.pinv(A) @ (r - A @ gamma0)
    lo, hi = -np.inf, np.inf
    span = 1e-12 * (1.0 + np.abs(gamma0))
    for g, p, d, s in zip(gamma0, point, n, sigma, strict=True):
        if abs(d) < 1e-12:
            if abs(p - g) > s + 1e-12 * (1.0 + abs(g)):
                return "the exact solutions miss the bounds of Eq. 3.6"
            continue
        a, b = (g - s - p) / d, (g + s - p) / d
        lo, hi = max(lo, min(a, b)), min(hi, max(a, b))
    if lo > hi + float(span.max()):
        return "the exact solutions miss the bounds of Eq. 3.6"
    return BoundaryLine(point=point, direction=n, lower=float(lo), upper=float(max(lo, hi)))


class ThesisProblem(NamedTuple):
    """The literal Eq. 3.2-3.6 problem of one offspring.

    Attributes:
        problem: in the form of :class:`OffspringProblem`: a literal dimension has one
            column (``Phi n``) with ``gamma = s``; a fallback dimension has pcaimit's
            Hermite-corrected columns.
        fallback: ``{dimension: reason}`` for the dimensions that needed the fallback.
        coefficients: ``gamma_k(s) = point + s direction`` per literal dimension, for
            checks: ``{dimension: BoundaryLine}``.
    """

    problem: OffspringProblem
    fallback: dict[int, str]
    coefficients: dict[int, BoundaryLine]


def thesis_problem(task: OffspringTask, config: EvolutionConfig) -> ThesisProblem:
    """Set up Eq. 3.2-3.6 as written for a task (module docstring).

    Raises:
        DegenerateDataError: the parents carry no variance in some dimension.
    """
    parents = np.asarray(task.parents, dtype=np.float64)
    _, n_steps, n_dims = parents.shape
    m = config.n_components
    fit = pca_per_dimension(parents, m)
    mean, C = fit.mean, fit.components  # (n_steps, n_dims), (n_dims, m, n_steps)
    L = boundary_functional(n_steps)
    b = np.stack([task.start, task.target, np.zeros(n_dims), np.zeros(n_dims)], axis=1)
    r = b - (L @ mean).T  # (n_dims, 4)
    G = ridge_gain(boundary_matrix(C, m), config.lam)  # Eq. 2.10, (n_dims, m + 1, 4)
    ridge = np.einsum("kij,kj->ki", G, r)[:, :m]
    sig_all = np.array([config.sigma_position] * 3 + [config.sigma_angle], dtype=np.float64)
    present = fit.explained_variance_ratio[:n_dims] > 0
    K = correction_operator("hermite", n_steps)
    gamma0 = np.zeros((n_dims, m))
    sigma = np.zeros((n_dims, m))
    B = np.zeros((n_dims, n_steps, m))
    p_base = np.array(mean)
    z_start = np.zeros((n_dims, m))
    fallback: dict[int, str] = {}
    lines: dict[int, BoundaryLine] = {}
    for k in range(n_dims):
        phi = np.column_stack([C[k].T, np.ones(n_steps)])  # (n_steps, m + 1)
        g0 = np.append(ridge[k], 0.0)  # gamma_k,50 = 0
        line = boundary_line(L @ phi, r[k], g0, sig_all[k])
        if isinstance(line, BoundaryLine):
            lines[k] = line
            mid, half = 0.5 * (line.lower + line.upper), 0.5 * (line.upper - line.lower)
            p_base[:, k] = mean[:, k] + phi @ line.point
            B[k, :, 0] = phi @ line.direction
            gamma0[k, 0], sigma[k, 0] = mid, half
            # start at the point of the interval nearest gamma_k0 (s = 0 if inside)
            z_start[k, 0] = (np.clip(0.0, line.lower, line.upper) - mid) / half if half > 0 else 0
            continue
        fallback[k] = line
        CT = C[k].T  # (n_steps, m)
        B[k] = CT - K @ (L @ CT)
        p_base[:, k] = mean[:, k] + K @ (b[k] - L @ mean[:, k])
        gamma0[k] = ridge[k]
        sigma[k] = np.where(present[k], sig_all[k, :m], 0.0)
    problem = OffspringProblem(
        gamma0=gamma0, sigma=sigma, B=B, p_base=p_base, z_start=z_start.reshape(-1)
    )
    return ThesisProblem(problem=problem, fallback=fallback, coefficients=lines)

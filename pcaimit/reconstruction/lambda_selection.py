"""Choosing the ridge parameter by leave-one-out cross-validation (``lam="auto"``).

The thesis leaves ``lam`` of Eq. 2.10 to the user. pcaimit also offers to choose it from
the demonstrations themselves (METHOD.md): for every candidate ``(lam, n_used)``, each
demonstration in turn is held out, a basis is fitted on the others, and the held-out one is
reconstructed from its own boundary conditions (positions and velocities, Eq. 2.5). The
boundary conditions of the held-out demonstration are its own positions and, by default,
its own velocities (``zero_velocity=True`` scores rest-to-rest reconstructions instead,
for callers who will ask for those). The score is the RMSE over time of each dimension
divided by that dimension's RMS spread about the mean (so metres and radians weigh alike),
averaged over dimensions and folds. Candidates include ``n_used = 0``, the mean with the
curve fitting alone. The smallest score wins; ties go to the larger ``lam`` (the more
conservative solve). A winner on the edge of the ``lam`` grid is flagged (``at_edge``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import TooFewDemonstrationsError
from pcaimit.reconstruction.boundary_conditions import boundary_functional
from pcaimit.reconstruction.operators import build_operator
from pcaimit.reconstruction.pca_basis import pca_per_dimension

__all__ = ["DEFAULT_LAMS", "LamSelection", "select_lam"]

#: Candidate ridge parameters (dimensionless, see ``boundary_conditions``).
DEFAULT_LAMS: tuple[float, ...] = tuple(float(x) for x in np.logspace(-6, 4, 21))


@dataclass(frozen=True)
class LamSelection:
    """Outcome of :func:`select_lam`.

    Attributes:
        lam: the chosen (relative) ridge parameter.
        n_used: the chosen number of components (``0 .. n_components``; 0 is the mean with
            the curve fitting alone).
        lams: the candidates, shape ``(n_lams,)``.
        scores: normalised leave-one-out RMSE, shape ``(n_components + 1, n_lams)``; row
            ``i`` is ``n_used = i``.
        at_edge: the winner uses the smallest or largest candidate ``lam`` (with
            ``n_used > 0``): the best value may lie outside the grid.
    """

    lam: float
    n_used: int
    lams: NDArray[np.float64]
    scores: NDArray[np.float64]
    at_edge: bool


def select_lam(
    Y: NDArray[np.float64],
    n_components: int,
    *,
    correction: str = "linear",
    lams: tuple[float, ...] = DEFAULT_LAMS,
    zero_velocity: bool = False,
) -> LamSelection:
    """Leave-one-out choice of ``lam`` and the number of components.

    Args:
        Y: the demonstrations the basis was fitted on, shape ``(n_demos, n_steps, n_dims)``,
            ``n_demos >= 3``.
        n_components: the largest number of components to consider.
        correction: the correction the generated motions use (scores depend on it).
        lams: candidate ``lam`` values, all > 0.
        zero_velocity: score rest-to-rest reconstructions (velocity conditions zero)
            instead of the held-out demonstrations' own velocities.

    Returns:
        :class:`LamSelection`.
    """
    n_demos, n_steps, _ = Y.shape
    if n_demos < 3:
        raise TooFewDemonstrationsError(
            f"lam='auto': leave-one-out needs at least 3 demonstrations, got {n_demos}"
        )
    L = boundary_functional(n_steps)
    spread = np.sqrt(np.mean((Y - Y.mean(axis=0)) ** 2, axis=(0, 1)))  # (n_dims,)
    scores = np.zeros((n_components + 1, len(lams)))
    for j in range(n_demos):
        train = np.delete(Y, j, axis=0)
        fit = pca_per_dimension(train, n_components)
        held = Y[j]
        b = np.einsum("bt,tk->kb", L, held)  # (n_dims, 4)
        if zero_velocity:
            b[:, 2:] = 0.0
        for i in range(n_components + 1):
            for li, lam in enumerate(lams):
                op = build_operator(
                    fit.mean,
                    fit.components,
                    lam=lam,
                    correction=correction,
                    n_used=i,
                    duration=float(n_steps - 1),
                )
                pred = fit.mean + np.einsum("ktj,kj->tk", op.A, b - op.b_mean)
                rmse = np.sqrt(np.mean((pred - held) ** 2, axis=0))
                scores[i, li] += float(np.mean(rmse / spread)) / n_demos
    lam_arr = np.asarray(lams, dtype=np.float64)
    best = np.min(scores)
    # ties (within 1e-12 relative) go to the larger lam, then to fewer components
    cand = np.argwhere(scores <= best * (1 + 1e-12))
    order = sorted(cand.tolist(), key=lambda ij: (-lam_arr[ij[1]], ij[0]))
    i_best, l_best = order[0]
    at_edge = i_best > 0 and l_best in (0, len(lams) - 1)
    return LamSelection(
        lam=float(lam_arr[l_best]),
        n_used=int(i_best),
        lams=lam_arr,
        scores=scores,
        at_edge=bool(at_edge),
    )

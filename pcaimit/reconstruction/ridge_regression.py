"""Reconstruction weights from boundary conditions: exact (Eq. 2.6/2.7) and ridge (Eq. 2.10).

With ``P`` the ``(4, m)`` matrix of Eq. 2.6 (rows: start/goal position and scaled
velocity; columns: the principal components and the constant offset) and
``d = b - b_mean``, the weights are

- exact, Eq. 2.7: ``w = P^-1 d``, ill-conditioned when ``P`` is near singular (the
  over-response of Fig. 2.1);
- ridge, Eq. 2.10: ``w = (P^T P + lam_k I)^-1 P^T d``, the minimiser of
  ``||d - P w||^2 + lam_k ||w||^2`` (Eq. 2.8).

The scale of ``P`` depends on how components are normalised and on the velocity rows,
so an absolute ``lam`` means different things for different bases (on LASA the velocity
rows reach 50 and ``lam = 1e-2`` was practically the exact solve). pcaimit therefore takes
``lam`` *relative*: ``lam_k = lam * trace(P_k^T P_k) / m``, the user's ``lam`` times the mean
eigenvalue of ``P_k^T P_k``. ``lam = 1e-2`` damps directions of ``P`` carrying less than
about 1 % of its mean energy; ``lam = 1`` halves the weight of an average direction.

Both are linear in ``d``: these functions return the *gain* ``G`` with ``w = G @ d``, which
depends only on the basis and ``lam`` and is computed once per basis.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import SingularBoundaryError

__all__ = ["RANK_TOLERANCE", "exact_gain", "ridge_gain"]

#: Relative singular-value threshold below which ``P`` counts as rank deficient.
RANK_TOLERANCE = 1e-10


def ridge_gain(P: NDArray[np.float64], lam: float) -> NDArray[np.float64]:
    """Ridge gain ``G = (P^T P + lam_k I)^-1 P^T`` (Eq. 2.10), ``lam_k`` relative (see above).

    Args:
        P: boundary-condition matrices, shape ``(..., 4, m)``.
        lam: relative ridge parameter ``lam > 0`` (dimensionless).

    Returns:
        shape ``(..., m, 4)``.
    """
    m = P.shape[-1]
    PT = np.swapaxes(P, -1, -2)
    PTP = PT @ P
    lam_k = lam * np.trace(PTP, axis1=-2, axis2=-1)[..., None, None] / m
    return np.asarray(np.linalg.solve(PTP + lam_k * np.eye(m), PT), dtype=np.float64)


def exact_gain(P: NDArray[np.float64], *, dims: list[str] | None = None) -> NDArray[np.float64]:
    """Exact gain of Eq. 2.6/2.7: ``P^-1`` for square ``P``; otherwise the ``lam -> 0`` limit
    of Eq. 2.10 (minimum-norm or least-squares pseudo-inverse).

    Args:
        P: shape ``(..., 4, m)``.
        dims: names of the leading entries, for the error message.

    Raises:
        SingularBoundaryError: ``P`` has rank below ``min(4, m)`` (relative tolerance
            :data:`RANK_TOLERANCE`); names the dimension and the condition number.
    """
    s = np.linalg.svd(P, compute_uv=False)
    rank_needed = min(P.shape[-2:])
    ratio = s[..., rank_needed - 1] / np.maximum(s[..., 0], np.finfo(float).tiny)
    bad = np.argwhere(np.atleast_1d(ratio) < RANK_TOLERANCE)
    if bad.size:
        i = int(bad[0, 0])
        name = dims[i] if dims is not None else str(i)
        cond = 1.0 / float(np.atleast_1d(ratio)[i]) if np.atleast_1d(ratio)[i] > 0 else np.inf
        raise SingularBoundaryError(
            f"exact solve (Eq. 2.6): the boundary-condition matrix of dimension {name} is "
            f"singular (condition number {cond:.3g}); use the ridge solve (lam > 0, Eq. 2.10)"
        )
    G = np.linalg.inv(P) if P.shape[-1] == P.shape[-2] else np.linalg.pinv(P)
    return np.asarray(G, dtype=np.float64)

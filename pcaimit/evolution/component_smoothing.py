"""Low-pass projection of the parents' principal components before Eq. 3.2 (beyond the thesis).

Why (issue 15, measured on the table case): the principal components of a few parents are
differences between individual demonstrations, so they carry each demonstration's tremor
and corrections at 1-8 Hz, at the same amplitude as the slow shape differences. The torque
optimum of Eq. 3.5 moves the coefficients up to the bounds of Eq. 3.6 to shift the
posture (gravity dominates the cost) and the jitter rides along: 8 cm of extra wrist
motion with as much velocity power at 1-4 Hz as below 0.5 Hz, and 18 speed peaks instead of
the demonstrations' 6. The mean of the parents averages the jitter out; the components
cannot.

The fix projects every component onto the first ``K`` cosine (DCT-II) functions of the grid,

    S = Phi Phi^T,   Phi[t, j] = c_j cos(pi j (t + 1/2) / n),   j = 0 .. K - 1,
    K = floor(2 T f_c) + 1,   T = n dt,

an orthogonal projection whose basis has zero slope at both ends (the even extension has no
jump, so no Gibbs ripple at the boundaries where the reach starts and stops at rest). The
coefficients then move the posture only with motions slower than ``f_c``; the boundary
conditions are still met exactly by the curve fitting after the projection.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import InvalidValueError

__all__ = ["cosine_lowpass"]


@lru_cache(maxsize=16)
def _projection(n_steps: int, n_basis: int) -> NDArray[np.float64]:
    t = (np.arange(n_steps) + 0.5) / n_steps
    phi = np.cos(np.pi * np.outer(t, np.arange(n_basis)))
    phi /= np.linalg.norm(phi, axis=0)
    S = phi @ phi.T
    S.setflags(write=False)
    return S


def cosine_lowpass(n_steps: int, dt: float, cutoff: float) -> NDArray[np.float64]:
    """The projection ``S`` onto the cosine functions below ``cutoff``.

    Args:
        n_steps: samples of the trajectories (>= 2).
        dt: sampling period in [s].
        cutoff: highest frequency kept, in [Hz] (> 0).

    Returns:
        symmetric idempotent matrix, shape ``(n_steps, n_steps)``, read-only; ``S @ y``
        smooths ``y`` of shape ``(n_steps, ...)`` along time.
    """
    if not cutoff > 0 or not dt > 0 or n_steps < 2:
        raise InvalidValueError(
            f"cosine_lowpass: expected n_steps >= 2, dt > 0 s, cutoff > 0 Hz, got "
            f"{n_steps!r}, {dt!r}, {cutoff!r}"
        )
    n_basis = min(n_steps, int(np.floor(2.0 * n_steps * dt * cutoff)) + 1)
    return _projection(n_steps, n_basis)

"""Low-pass smoothing of principal components (beyond the thesis; issue 15).

Why (measured on the case studies, ``benchmarks/bench_human_likeness.py``): the principal
components of a few primitives are differences between individual motions, so they carry
each demonstration's residual capture noise and tremor at 1-8 Hz at the same amplitude as
the slow shape differences, while the mean averages it out. Wherever coefficients multiply
components far from the data (the torque optimum of Eq. 3.5 up to the bounds of Eq. 3.6,
the ridge start of Eq. 2.10 for a condition set outside its parents' span, online
generation to a new target) the jitter is amplified: table case, generation 1, 18 speed
peaks instead of the demonstrations' 6.

The smoother is the Whittaker-Henderson (discrete smoothing spline) operator of order 3::

    S = (I + mu D3^T D3)^-1,   mu = 1 / (2 sin(pi f_c dt))^6,

``D3`` the third-difference matrix of the grid. In the interior its gain at frequency ``f``
is ``1 / (1 + (sin(pi f dt) / sin(pi f_c dt))^6)``: 1/2 at ``f_c``, monotone, no ringing
(a truncated cosine series rang at the rests before and after the reach, which cost SPARC
0.1-0.3). Constants, ramps and quadratics pass unchanged, so slow posture changes do.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import InvalidValueError

__all__ = ["lowpass_operator", "smooth_along_time"]


def _banded_spd_inverse(A: NDArray[np.float64], bandwidth: int) -> NDArray[np.float64]:
    """Inverse of a symmetric positive-definite banded matrix by banded Cholesky.

    Written with element-wise numpy only (no BLAS or LAPACK call), so the result is the
    same bit for bit whatever the number of BLAS threads: the evolution's results must not
    depend on the machine's thread settings (a process-pool or Dask worker runs BLAS
    single-threaded, the main process does not).
    """
    n = A.shape[0]
    R = np.zeros_like(A)  # A = R^T R, R upper triangular with the same bandwidth
    for j in range(n):
        lo = max(0, j - bandwidth)
        for i in range(lo, j + 1):
            k0 = max(0, j - bandwidth)
            acc = A[i, j] - float(np.sum(R[k0:i, i] * R[k0:i, j]))
            R[i, j] = np.sqrt(acc) if i == j else acc / R[i, i]
    # solve R^T Y = I (forward), then R X = Y (backward), every right-hand side at once
    Y = np.eye(n)
    for k in range(n):
        lo = max(0, k - bandwidth)
        Y[k] = (Y[k] - np.sum(R[lo:k, k, None] * Y[lo:k], axis=0)) / R[k, k]
    X = Y
    for k in range(n - 1, -1, -1):
        hi = min(n, k + bandwidth + 1)
        X[k] = (X[k] - np.sum(R[k, k + 1 : hi, None] * X[k + 1 : hi], axis=0)) / R[k, k]
    return X


@lru_cache(maxsize=32)
def _operator(n_steps: int, mu: float) -> NDArray[np.float64]:
    d3 = np.diff(np.eye(n_steps), 3, axis=0)
    A = np.eye(n_steps) + mu * np.einsum("ki,kj->ij", d3, d3)  # I + mu D3^T D3, bandwidth 3
    S = _banded_spd_inverse(A, 3)
    S = 0.5 * (S + S.T)
    S.setflags(write=False)
    return S


def smooth_along_time(
    S: NDArray[np.float64], y: NDArray[np.float64], axis: int
) -> NDArray[np.float64]:
    """``S`` applied along ``axis`` of ``y`` (time), element-wise sums only (no BLAS), so the
    result does not depend on the number of BLAS threads."""
    moved = np.moveaxis(y, axis, 0)
    out = np.einsum("st,t...->s...", S, moved)
    return np.moveaxis(out, 0, axis)


def lowpass_operator(n_steps: int, dt: float, cutoff: float) -> NDArray[np.float64]:
    """The smoothing matrix ``S`` (module docstring).

    Args:
        n_steps: samples of the trajectories, >= 4.
        dt: sampling period in [s], > 0.
        cutoff: frequency of gain 1/2 in [Hz], ``0 < cutoff < 1 / (2 dt)``.

    Returns:
        symmetric matrix, shape ``(n_steps, n_steps)``, read-only; ``S @ y`` smooths ``y``
        of shape ``(n_steps, ...)`` along time.
    """
    if n_steps < 4 or not dt > 0 or not 0 < cutoff < 0.5 / dt:
        raise InvalidValueError(
            "lowpass_operator: expected n_steps >= 4, dt > 0 s and 0 < cutoff < 1/(2 dt) Hz, "
            f"got {n_steps!r}, {dt!r}, {cutoff!r}"
        )
    mu = 1.0 / (2.0 * np.sin(np.pi * cutoff * dt)) ** 6
    return _operator(int(n_steps), float(mu))

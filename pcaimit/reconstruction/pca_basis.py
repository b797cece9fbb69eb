"""Per-dimension PCA of demonstrated trajectories (Eq. 2.2): the :class:`MotionBasis`.

For each dimension ``k`` of the augmented position (Eq. 2.4: ``x, y, z, q_E``), the
demonstrations ``Y[:, :, k]`` (shape ``(n_demos, n_steps)``) are centred on their mean
``p_k,mean(t)`` and decomposed by SVD into principal components ``p_k,pc_i(t)``. A new
motion is ``p_k(t) = p_k,mean(t) + sum_i w_k,i p_k,pc_i(t) + w_k,offset`` (Eq. 2.2).

Normalisation (a documented choice): each component has unit RMS over the grid,
``mean(pc_i**2) == 1``, so the weights ``w`` carry the unit of the dimension and the ridge
parameter ``lam`` of Eq. 2.10 does not depend on ``n_steps``. Signs are fixed so that the
entry of largest magnitude of each component is positive (reproducible bases).

A dimension with fewer than ``n_components + 1`` demonstrations has fewer non-zero
components than asked for: the missing ones are stored as zeros, and the ridge solve
handles the rank deficiency (METHOD.md); the exact solve reports it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pcaimit.errors import (
    DegenerateDataError,
    ShapeError,
    TooFewDemonstrationsError,
)
from pcaimit.time_normalisation import normalise_time, periods, smooth
from pcaimit.validation import check_array, check_positive

__all__ = ["PcaFit", "PreparedDemonstrations", "pca_per_dimension", "prepare_demonstrations"]

#: Relative threshold under which a singular value counts as zero.
_ZERO_SINGULAR = 1e-10


@dataclass(frozen=True)
class PcaFit:
    """Result of :func:`pca_per_dimension`.

    Attributes:
        mean: shape ``(n_steps, n_dims)``.
        components: shape ``(n_dims, n_components, n_steps)``, unit RMS, zero rows where
            the data have fewer components.
        explained_variance_ratio: shape ``(n_dims, n_components)``.
    """

    mean: NDArray[np.float64]
    components: NDArray[np.float64]
    explained_variance_ratio: NDArray[np.float64]


def pca_per_dimension(Y: NDArray[np.float64], n_components: int) -> PcaFit:
    """PCA of each dimension of a stack of trajectories (Eq. 2.2).

    Args:
        Y: shape ``(n_demos, n_steps, n_dims)``, finite.
        n_components: components kept per dimension, >= 0.

    Returns:
        :class:`PcaFit`. Raises :class:`DegenerateDataError` naming a dimension whose
        demonstrations are all identical (no variance: nothing to learn in it).
    """
    n_demos, n_steps, n_dims = Y.shape
    mean = Y.mean(axis=0)
    X = np.moveaxis(Y - mean, 2, 0)  # (n_dims, n_demos, n_steps)
    _, s, Vt = np.linalg.svd(X, full_matrices=False)  # s: (n_dims, r), Vt: (n_dims, r, n_steps)
    scale = np.sqrt(np.sum(Y**2, axis=(0, 1)) / (n_demos * n_steps)) + 1.0
    for k in range(n_dims):
        if s[k, 0] <= _ZERO_SINGULAR * scale[k] * np.sqrt(n_demos * n_steps):
            raise DegenerateDataError(
                f"Y: dimension {k} is the same in every demonstration (no variance); "
                "a basis cannot be fitted to it"
            )
    r = s.shape[1]
    components = np.zeros((n_dims, n_components, n_steps))
    ratio = np.zeros((n_dims, n_components))
    keep = min(n_components, r)
    total = np.sum(s**2, axis=1, keepdims=True)
    nonzero = s[:, :keep] > _ZERO_SINGULAR * s[:, :1]
    V = Vt[:, :keep, :] * np.sqrt(n_steps)
    # Deterministic signs: largest-magnitude entry positive.
    idx = np.argmax(np.abs(V), axis=2)
    signs = np.sign(np.take_along_axis(V, idx[..., None], axis=2))[..., 0]
    signs[signs == 0] = 1.0
    components[:, :keep, :] = np.where(nonzero[..., None], V * signs[..., None], 0.0)
    ratio[:, :keep] = np.where(nonzero, s[:, :keep] ** 2 / total, 0.0)
    return PcaFit(mean=mean, components=components, explained_variance_ratio=ratio)


class PreparedDemonstrations(NamedTuple):
    """Demonstrations on one grid.

    Attributes:
        Y: shape ``(n_demos, n_steps, n_dims)``, float64.
        dt: grid period in [s].
    """

    Y: NDArray[np.float64]
    dt: float


def prepare_demonstrations(
    Y: ArrayLike | Sequence[ArrayLike],
    dt: float | Sequence[float],
    *,
    n_steps: int | None = None,
    duration: float | None = None,
    smoothing: float | str | None = None,
) -> PreparedDemonstrations:
    """Validate demonstrations and bring them onto one time grid.

    Args:
        Y: an array ``(n_demos, n_steps, n_dims)`` on a common grid, or a sequence of
            ``(n_frames_l, n_dims)`` arrays of different lengths (time-normalised by
            Eq. 3.1 via :func:`pcaimit.time_normalisation.normalise_time`).
        dt: sampling period in [s] (one per demonstration for a sequence).
        n_steps, duration: grid of the time normalisation (sequence input, or to resample
            an array input).
        smoothing: ``None`` (no smoothing), ``"gcv"`` (smoothing spline with the parameter
            chosen by generalised cross-validation) or a float smoothing parameter.

    Returns:
        :class:`PreparedDemonstrations` ``(Y, dt)``.
    """
    if isinstance(Y, np.ndarray) and Y.ndim == 3 and n_steps is None and duration is None:
        arr = check_array(Y, "Y", ("n_demos", "n_steps", "n_dims"))
        step = check_positive(dt, "dt")
        demos = list(arr)
        if len(demos) < 2:
            raise TooFewDemonstrationsError(
                f"Y: a basis needs at least 2 demonstrations, got shape {arr.shape}"
            )
    else:
        if isinstance(Y, np.ndarray) and Y.ndim != 3:
            raise ShapeError(
                f"Y: expected shape (n_demos, n_steps, n_dims) or a list of (n_frames, n_dims) "
                f"arrays, got an array of shape {Y.shape}"
            )
        demos = [check_array(y, f"Y[{i}]", (None, None)) for i, y in enumerate(Y)]  # type: ignore[arg-type]
        if len(demos) < 2:
            raise TooFewDemonstrationsError(
                f"Y: a basis needs at least 2 demonstrations, got {len(demos)}"
            )
        step = float(np.mean(periods(dt, len(demos))))
    if smoothing is not None:
        lam = None if smoothing == "gcv" else check_positive(smoothing, "smoothing")
        dts = periods(dt, len(demos))
        demos = [smooth(y, float(d), lam=lam) for y, d in zip(demos, dts, strict=True)]
    if isinstance(Y, np.ndarray) and Y.ndim == 3 and n_steps is None and duration is None:
        out = np.stack(demos)
    else:
        normalised = normalise_time(demos, dt, n_steps=n_steps, duration=duration)
        out, step = normalised.Y, normalised.dt
    if out.shape[0] < 2:
        raise TooFewDemonstrationsError(
            f"Y: a basis needs at least 2 demonstrations, got {out.shape[0]}"
        )
    if out.shape[1] < 4:
        raise ShapeError(f"Y: need at least 4 time steps per demonstration, got {out.shape[1]}")
    return PreparedDemonstrations(out, step)

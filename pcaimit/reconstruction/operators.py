"""Precomputed generation operators: a whole reconstruction as one affine map.

Ridge weights (Eq. 2.10), the sum over components (Eq. 2.11) and the curve fitting
(Eq. 2.12 or Hermite) are all linear in ``d = b - b_mean``. Per dimension ``k``::

    p_k = mean_k + A_k @ d_k,   A_k = A_hat_k + K (I - L A_hat_k),
    A_hat_k = [pc_1 .. pc_m, 1] @ G_k                      (n_steps, 4)

with ``G_k`` the gain of Eq. 2.10 (or 2.7), ``L`` the boundary functional and ``K`` the
correction operator. :class:`GenerationOperator` stores ``A`` in a block form so that one
motion is a ``(4 n_dims,) @ (4 n_dims, n_steps n_dims)`` product and a batch of targets one
matrix product, without Python loops.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pcaimit.reconstruction.boundary_conditions import boundary_functional, offset_column
from pcaimit.reconstruction.curve_fitting import correction_operator
from pcaimit.reconstruction.ridge_regression import exact_gain, ridge_gain

__all__ = ["GenerationOperator", "boundary_matrix", "build_operator"]


def boundary_matrix(components: NDArray[np.float64], n_used: int) -> NDArray[np.float64]:
    """``P`` of Eq. 2.6 for every dimension.

    Args:
        components: shape ``(n_dims, n_components, n_steps)``.
        n_used: number of leading components used (``<= n_components``).

    Returns:
        shape ``(n_dims, 4, n_used + 1)``: columns ``L @ pc_1 .. L @ pc_m`` and the offset.
    """
    n_dims, _, n_steps = components.shape
    L = boundary_functional(n_steps)
    P = np.empty((n_dims, 4, n_used + 1))
    P[:, :, :n_used] = np.einsum("bt,kit->kbi", L, components[:, :n_used, :])
    P[:, :, n_used] = offset_column()
    return P


@dataclass(frozen=True)
class GenerationOperator:
    """The affine map from boundary conditions to a motion.

    Attributes:
        A: shape ``(n_dims, n_steps, 4)``: ``p_k = mean_k + A_k @ (b_k - b_mean_k)``.
        gain: the weight gain ``G``, shape ``(n_dims, n_used + 1, 4)``: ``w = G @ d``.
        b_mean: boundary values of the mean, shape ``(n_dims, 4)``.
        raw_b_mean: ``b_mean`` with unscaled velocities ``[x0, xf, v0, vf]`` (velocities in
            [unit / s]), transposed: shape ``(4, n_dims)``.
        raw_block: shape ``(4 n_dims, n_steps n_dims)``: ``A`` laid out for unscaled
            boundary values, so that ``(b_raw - raw_b_mean).reshape(-1) @ raw_block`` is the
            motion minus the mean, flattened in C order (``b_raw`` of shape ``(4, n_dims)``).
    """

    A: NDArray[np.float64]
    gain: NDArray[np.float64]
    b_mean: NDArray[np.float64]
    raw_b_mean: NDArray[np.float64]
    raw_block: NDArray[np.float64]


def build_operator(
    mean: NDArray[np.float64],
    components: NDArray[np.float64],
    *,
    lam: float,
    correction: str,
    n_used: int,
    duration: float,
    dims: list[str] | None = None,
) -> GenerationOperator:
    """Build the :class:`GenerationOperator` of a basis for one ``lam`` and correction.

    Args:
        mean: shape ``(n_steps, n_dims)``.
        components: shape ``(n_dims, n_components, n_steps)``.
        lam: ridge parameter; ``0`` selects the exact solve (Eq. 2.6/2.7).
        correction: ``"linear"`` (Eq. 2.12), ``"hermite"`` or ``"none"``.
        n_used: leading components used.
        duration: ``tf - t0`` in [s] (for the unscaled layout ``raw_block``).
        dims: dimension names for error messages of the exact solve.
    """
    n_steps, n_dims = mean.shape
    L = boundary_functional(n_steps)
    P = boundary_matrix(components, n_used)
    G = exact_gain(P, dims=dims) if lam == 0.0 else ridge_gain(P, lam)
    basis = np.concatenate(
        [np.swapaxes(components[:, :n_used, :], 1, 2), np.ones((n_dims, n_steps, 1))], axis=2
    )  # (n_dims, n_steps, m)
    A_hat = basis @ G  # (n_dims, n_steps, 4)
    K = correction_operator(correction, n_steps)
    A = A_hat + K @ (np.eye(4) - L @ A_hat)
    b_mean = (L @ mean).T  # (n_dims, 4)
    unscale = np.array([1.0, 1.0, duration, duration])
    layout = np.zeros((4, n_dims, n_steps, n_dims))
    for k in range(n_dims):
        layout[:, k, :, k] = (A[k] * unscale).T
    raw_block = layout.reshape(4 * n_dims, n_steps * n_dims)
    raw_b_mean = np.ascontiguousarray(b_mean.T / unscale[:, None])
    for arr in (A, G, b_mean, raw_b_mean, raw_block):
        arr.setflags(write=False)
    return GenerationOperator(
        A=A, gain=G, b_mean=b_mean, raw_b_mean=raw_b_mean, raw_block=raw_block
    )

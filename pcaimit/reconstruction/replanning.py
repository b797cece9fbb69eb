"""Re-planning towards a moved target (Eq. 2.13), precomputed for every change time.

At sample ``c`` (time ``t_c``) the target moves. The new boundary conditions are
``b = [p(t_c), p_new(tf), p'(t_c), p_new'(tf)]`` (Eq. 2.13) and the same basis, restricted
to ``[t_c, tf]``, gives the rest of the motion with Eq. 2.10-2.12. Everything that depends
only on the basis and ``c`` -- the restricted matrices ``P`` of Eq. 2.6, their ridge
gains, the boundary values of the restricted mean -- is computed for *all* ``c`` at once
(batched 5x5 solves), so a re-plan at any ``t_c`` costs a few small products.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from pcaimit.derivative import END_WEIGHTS, START_WEIGHTS
from pcaimit.reconstruction.boundary_conditions import offset_column
from pcaimit.reconstruction.curve_fitting import correction_operator
from pcaimit.reconstruction.ridge_regression import exact_gain, ridge_gain

__all__ = ["SegmentGains", "SegmentLayout", "segment_boundary_values"]


class SegmentLayout(NamedTuple):
    """The re-planning map of one change sample ``c`` for unscaled boundary values.

    Attributes:
        raw_block: shape ``(4 n_dims, n_seg n_dims)``.
        raw_b_mean: shape ``(4, n_dims)``: rows ``[x_c, x_f, v_c, v_f]`` of the mean.
    """

    raw_block: NDArray[np.float64]
    raw_b_mean: NDArray[np.float64]


def segment_boundary_values(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``L_seg @ x`` for every suffix ``x[..., c:, :]`` at once.

    Args:
        x: shape ``(..., n_steps)`` (time last).

    Returns:
        shape ``(n_steps - 3, ..., 4)``; entry ``c`` holds ``[x_c, x_f, T v_c, T v_f]`` of
        the suffix starting at ``c`` (``T`` its duration, velocities one-sided as in
        :mod:`pcaimit.derivative`), for ``c = 0 .. n_steps - 4``.
    """
    n_steps = x.shape[-1]
    cs = np.arange(n_steps - 3)
    scale = (n_steps - 1 - cs).astype(np.float64)  # n_seg - 1
    windows = np.stack([x[..., cs], x[..., cs + 1], x[..., cs + 2]], axis=-1)  # (..., n_c, 3)
    v0 = windows @ START_WEIGHTS * scale
    vf = (x[..., -3:] @ END_WEIGHTS)[..., None] * scale
    x0 = x[..., cs]
    xf = np.broadcast_to(x[..., -1:], x0.shape)
    out = np.stack([x0, xf, v0, vf], axis=-1)  # (..., n_c, 4)
    return np.moveaxis(out, -2, 0)


@dataclass(frozen=True)
class SegmentGains:
    """Ridge (or exact) gains of the basis restricted to ``[t_c, tf]`` for every ``c``.

    Attributes:
        gain: shape ``(n_steps - 3, n_dims, n_used + 1 + 4, 4)``: rows ``:n_used + 1`` are
            the gain ``G[c]`` of the weights, ``w = G[c] @ d`` (Eq. 2.10 on the restricted
            basis); the last 4 rows are ``I - P[c] G[c]``, which map ``d`` to the residual
            ``b - L p_hat`` that the curve fitting removes (Eq. 2.12).
        b_mean: shape ``(n_steps - 3, n_dims, 4)``: scaled boundary values of the mean.
        n_used: components used.
        correction: ``"linear"``, ``"hermite"`` or ``"none"``.
    """

    gain: NDArray[np.float64]
    b_mean: NDArray[np.float64]
    n_used: int
    correction: str
    _operators: dict[int, NDArray[np.float64]] = field(default_factory=dict, repr=False)
    _raw: dict[int, SegmentLayout] = field(default_factory=dict, repr=False)

    @classmethod
    def build(
        cls,
        mean: NDArray[np.float64],
        components: NDArray[np.float64],
        *,
        lam: float,
        correction: str,
        n_used: int,
        dims: list[str] | None = None,
    ) -> SegmentGains:
        """Precompute the restricted gains for every change sample ``c``.

        Args:
            mean: shape ``(n_steps, n_dims)``.
            components: shape ``(n_dims, n_components, n_steps)``.
            lam: ridge parameter; ``0`` for the exact solve.
            correction: the curve fitting of the continued segment.
            n_used: leading components used.
        """
        P_pc = segment_boundary_values(components[:, :n_used, :])  # (n_c, n_dims, m-1, 4)
        n_c, n_dims = P_pc.shape[:2]
        P = np.empty((n_c, n_dims, 4, n_used + 1))
        P[..., :n_used] = np.swapaxes(P_pc, -1, -2)
        P[..., n_used] = offset_column()
        G = exact_gain(P, dims=dims) if lam == 0.0 else ridge_gain(P, lam)
        G = np.concatenate([G, np.eye(4) - P @ G], axis=-2)
        b_mean = segment_boundary_values(np.ascontiguousarray(mean.T))  # (n_c, n_dims, 4)
        for arr in (G, b_mean):
            arr.setflags(write=False)
        return cls(gain=G, b_mean=b_mean, n_used=n_used, correction=correction)

    def operator_for(self, c: int, components: NDArray[np.float64]) -> NDArray[np.float64]:
        """The affine map ``A_c`` of the segment from ``c`` (cached per ``c``).

        ``p_seg = mean[c:] + A_c @ (b - b_mean[c])`` per dimension, with
        ``A_c = [pc_1 .. pc_m, 1] G_c + K (I - P_c G_c)`` (Eq. 2.10-2.12 on the segment).

        Returns:
            shape ``(n_dims, n_steps - c, 4)``.
        """
        A = self._operators.get(c)
        if A is None:
            m = self.n_used
            G = self.gain[c]  # (n_dims, m + 1 + 4, 4)
            basis = np.swapaxes(components[:, :m, c:], 1, 2)  # (n_dims, n_seg, m)
            A = basis @ G[:, :m, :] + G[:, m : m + 1, :]
            if self.correction != "none":
                K = correction_operator(self.correction, basis.shape[1])  # cached, read-only
                A = A + K @ G[:, m + 1 :, :]
            A.setflags(write=False)
            self._operators[c] = A
        return A

    def raw_layout(self, c: int, components: NDArray[np.float64], dt: float) -> SegmentLayout:
        """``A_c`` laid out for unscaled boundary values, as ``GenerationOperator.raw_block``.

        Returns:
            :class:`SegmentLayout` ``(raw_block, raw_b_mean)``: shapes
            ``(4 n_dims, n_seg n_dims)`` and ``(4, n_dims)``; the segment is
            ``mean[c:] + ((b_raw - raw_b_mean).ravel() @ raw_block).reshape(n_seg, n_dims)``
            with ``b_raw`` rows ``[x_c, x_f, v_c, v_f]``.
        """
        cached = self._raw.get(c)
        if cached is None:
            A = self.operator_for(c, components)  # (n_dims, n_seg, 4)
            n_dims, n_seg, _ = A.shape
            duration = (n_seg - 1) * dt
            unscale = np.array([1.0, 1.0, duration, duration])
            layout = np.zeros((4, n_dims, n_seg, n_dims))
            for k in range(n_dims):
                layout[:, k, :, k] = (A[k] * unscale).T
            block = layout.reshape(4 * n_dims, n_seg * n_dims)
            b_mean = np.ascontiguousarray(self.b_mean[c].T / unscale[:, None])
            for arr in (block, b_mean):
                arr.setflags(write=False)
            cached = self._raw[c] = SegmentLayout(block, b_mean)
        return cached

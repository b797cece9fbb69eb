"""Curve fitting that makes boundary conditions exact (Eq. 2.12, and a Hermite extension).

The ridge reconstruction ``p_hat`` of Eq. 2.11 satisfies the boundary conditions only
approximately. A correction adds ``K @ (b - L @ p_hat)`` to it, where ``L`` is the
boundary functional (:func:`~pcaimit.reconstruction.boundary_conditions.boundary_functional`)
and ``K`` one of:

- ``"linear"``, Eq. 2.12: ``p = p_hat + alpha + s * beta`` with ``s = (t - t0)/(tf - t0)``,
  ``alpha = p(t0) - p_hat(t0)``, ``beta = p(tf) - p_hat(tf) - alpha``; so
  ``K = [1 - s, s, 0, 0]``. Start and goal positions hold exactly, velocities do not.
- ``"hermite"`` (beyond the thesis): a cubic in ``s`` chosen so that ``L @ K = I``;
  positions *and* the velocities of :mod:`pcaimit.derivative` hold exactly.
- ``"none"``: ``K = 0``, Eq. 2.11 as is.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import InvalidValueError
from pcaimit.reconstruction.boundary_conditions import boundary_functional

__all__ = ["CORRECTIONS", "Correction", "correction_operator", "linear_correction"]

Correction = Literal["linear", "hermite", "none"]
CORRECTIONS: tuple[str, ...] = ("hermite", "linear", "none")


def correction_operator(correction: str, n_steps: int) -> NDArray[np.float64]:
    """The operator ``K`` of the chosen correction.

    Args:
        correction: ``"linear"`` (Eq. 2.12), ``"hermite"`` or ``"none"`` (Eq. 2.11).
        n_steps: samples of the motion, >= 4.

    Returns:
        shape ``(n_steps, 4)``, read-only (one array per ``(correction, n_steps)``, made
        once: every offspring of the evolution asks for the same one); columns act on
        ``[x0, xf, T*v0, T*vf]`` residuals.
    """
    if correction not in CORRECTIONS:
        raise InvalidValueError(
            f"correction: expected one of {', '.join(CORRECTIONS)}, got {correction!r}"
        )
    return _operator(correction, int(n_steps))


@lru_cache(maxsize=256)  # every segment length of a re-plan of a 201-step motion
def _operator(correction: str, n_steps: int) -> NDArray[np.float64]:
    K = _build(correction, n_steps)
    K.setflags(write=False)
    return K


def _build(correction: str, n_steps: int) -> NDArray[np.float64]:
    """:func:`correction_operator`, computed (``correction`` already checked)."""
    s = np.linspace(0.0, 1.0, n_steps)
    if correction == "linear":
        K = np.zeros((n_steps, 4))
        K[:, 0] = 1.0 - s
        K[:, 1] = s
        return K
    if correction == "hermite":
        raw = np.stack(
            [
                2 * s**3 - 3 * s**2 + 1,  # h00: value at s=0
                -2 * s**3 + 3 * s**2,  # h01: value at s=1
                s**3 - 2 * s**2 + s,  # h10: slope at s=0
                s**3 - s**2,  # h11: slope at s=1
            ],
            axis=1,
        )
        # Make L @ K = I exactly for the discrete derivative, not only in the continuum.
        return raw @ np.linalg.inv(boundary_functional(n_steps) @ raw)
    return np.zeros((n_steps, 4))  # "none"


def linear_correction(
    p_hat: NDArray[np.float64], start: NDArray[np.float64], goal: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Eq. 2.12 applied to one trajectory.

    Args:
        p_hat: approximate trajectory, shape ``(n_steps, n_dims)``.
        start, goal: the exact start and goal positions, shape ``(n_dims,)``.

    Returns:
        ``p_hat + alpha + s * beta``, shape ``(n_steps, n_dims)``.
    """
    s = np.linspace(0.0, 1.0, p_hat.shape[0])[:, None]
    alpha = start - p_hat[0]
    beta = goal - p_hat[-1] - alpha
    return p_hat + alpha + s * beta

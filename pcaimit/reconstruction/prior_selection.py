"""Choosing the gaussian prior's hyperparameters by leave-one-out (``fit(prior="gaussian")``).

For every candidate ``(ell, rho, w_s, w_r)`` on a grid (:data:`DEFAULT_LENGTHS` x
:data:`DEFAULT_RATIOS` x :data:`DEFAULT_SCALE` x :data:`DEFAULT_ROTATION`; the residual
kernel ``rho (k_ell + beta k_ell_s)`` and the conformal term's weights ``w_s``, ``w_r`` of
:mod:`~pcaimit.reconstruction.gaussian_prior`), each demonstration in turn is held out,
the prior is built from the others and conditioned on the held-out demonstration's own
boundary conditions (``select_on``: start and goal positions, optionally also their
velocities), and the posterior mean is compared with it. The score ``S(ell, rho, w_s, w_r)`` is the
RMSE over time of each dimension divided by that dimension's RMS spread about the mean
(metres and radians weigh alike), averaged over dimensions and folds, as in
:mod:`~pcaimit.reconstruction.lambda_selection`.

Two criteria turn the scores into hyperparameters:

- ``"loo-best"``: the single candidate of smallest score.
- ``"loo-weighted"`` (default): every candidate weighted by
  ``w = exp(-(S - S_min) / (tau S_min))`` (normalised, ``tau = 0.05``), and the kernels
  summed with those weights: ``K = sum_abcd w_abcd rho_b (k_ell_a + beta k_ell_s)``,
  ``w_s = sum_abcd w_abcd w_s[c]`` and ``w_r = sum_abcd w_abcd w_r[d]``. This is still
  one Gaussian prior (a sum of kernels is a kernel). With 6 training demonstrations the
  scores are noisy, and the argmin jumps between neighbours; the weighted sum averages
  over them. Measured on the 30 LASA shapes before the conformal term (leave-one-out of
  the outer demonstration, the inner choice on the other 6): 2.81 mm (``"loo-best"``)
  against 2.79 mm (``"loo-weighted"``), and the best single global setting 2.83 mm.
  Averaging the candidates' posterior means instead of their kernels does not do better
  (2.80-2.84 mm, ``benchmarks/gaussian_prior_averaging.py``). A
  marginal-likelihood criterion is not offered: ``U U^T`` is estimated from the same
  demonstrations, so their evidence grows without bound as the residual shrinks.

Only the columns ``Sigma C^T`` are needed per fold (``C`` picks a few samples), so one
candidate costs ``O(n_steps^2 n_dims)``; the candidates of one length are solved as one
batch. The grid of 480 candidates takes about 90 ms over 6 demonstrations of 201 x 2
samples (load 1.4-2.3; 25 ms for the 30 candidates before the conformal term).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import TooFewDemonstrationsError
from pcaimit.reconstruction.gaussian_prior import (
    SHORT_LENGTH,
    SHORT_RATIO,
    PriorHyperparameters,
    conformal_factors,
    se_kernel,
)
from pcaimit.reconstruction.trajectory_distribution import ConstraintPattern, constraint_matrix

__all__ = [
    "DEFAULT_LENGTHS",
    "DEFAULT_RATIOS",
    "DEFAULT_ROTATION",
    "DEFAULT_SCALE",
    "Criterion",
    "PriorSelection",
    "SelectOn",
    "loo_scores",
    "select_prior",
]

#: Candidate kernel lengths ``ell`` in normalised time.
DEFAULT_LENGTHS: tuple[float, ...] = (0.2, 0.3, 0.4, 0.5, 0.7, 1.0)
#: Candidate residual ratios ``rho``.
DEFAULT_RATIOS: tuple[float, ...] = (0.3, 0.5, 0.7, 1.0, 1.4)
#: Candidate weights ``w_s`` of the conformal term's scaling (0: none).
DEFAULT_SCALE: tuple[float, ...] = (0.0, 0.3, 1.0, 3.0)
#: Candidate weights ``w_r`` of its rotations (0: none).
DEFAULT_ROTATION: tuple[float, ...] = (0.0, 0.3, 1.0, 3.0)
#: Temperature ``tau`` of the ``"loo-weighted"`` criterion.
TEMPERATURE = 0.05

SelectOn = Literal["positions", "positions+velocities"]
Criterion = Literal["loo-weighted", "loo-best"]


@dataclass(frozen=True)
class PriorSelection:
    """Outcome of :func:`select_prior`.

    Attributes:
        hyper: the chosen hyperparameters.
        lengths, ratios, scale, rotation: the grid, shapes ``(n_l,)``, ``(n_r,)``,
            ``(n_s,)``, ``(n_q,)``.
        scores: normalised leave-one-out RMSE, shape ``(n_l, n_r, n_s, n_q)``.
        at_edge: the winner lies on the edge of the grid.
    """

    hyper: PriorHyperparameters
    lengths: NDArray[np.float64]
    ratios: NDArray[np.float64]
    scale: NDArray[np.float64]
    rotation: NDArray[np.float64]
    scores: NDArray[np.float64]
    at_edge: bool


def loo_scores(
    Y: NDArray[np.float64],
    dt: float,
    *,
    lengths: tuple[float, ...] = DEFAULT_LENGTHS,
    ratios: tuple[float, ...] = DEFAULT_RATIOS,
    scale: tuple[float, ...] = DEFAULT_SCALE,
    rotation: tuple[float, ...] = DEFAULT_ROTATION,
    select_on: SelectOn = "positions",
) -> NDArray[np.float64]:
    """Normalised leave-one-out RMSE of every candidate (module docstring).

    Args:
        Y: demonstrations, shape ``(n_demos, n_steps, n_dims)``, ``n_demos >= 3``.
        dt: sampling period in [s].
        lengths, ratios, scale, rotation: the grid.
        select_on: the boundary conditions of the held-out demonstrations.

    Returns:
        shape ``(len(lengths), len(ratios), len(scale), len(rotation))``.
    """
    n_demos, n_steps, n_dims = Y.shape
    if n_demos < 3:
        raise TooFewDemonstrationsError(
            f"prior selection: leave-one-out needs at least 3 demonstrations, got {n_demos}"
        )
    vel = select_on == "positions+velocities"
    pattern = ConstraintPattern(start_vel=vel, goal_vel=vel)
    C, _ = constraint_matrix(pattern, n_steps, n_dims, dt)
    n_cond = C.shape[0]
    Ct = C.T.reshape(n_steps, n_dims * n_cond)
    short = SHORT_RATIO * se_kernel(n_steps, SHORT_LENGTH)
    kernels = [(se_kernel(n_steps, ell) + short) @ Ct for ell in lengths]  # (K ⊗ I) C^T
    spread = np.sqrt(np.mean((Y - Y.mean(axis=0)) ** 2, axis=(0, 1)))
    scores = np.zeros((len(lengths), len(ratios), len(scale), len(rotation)))
    rho = np.asarray(ratios, dtype=np.float64)[:, None, None, None, None]
    w_s = np.asarray(scale, dtype=np.float64)[None, :, None, None, None]
    w_r = np.asarray(rotation, dtype=np.float64)[None, None, :, None, None]
    for j in range(n_demos):
        train = np.delete(Y, j, axis=0)
        mean = train.mean(axis=0).reshape(-1)
        U = (train.reshape(n_demos - 1, -1) - mean).T / np.sqrt(n_demos - 2)
        v_bar = float(np.sum(U**2) / (n_steps * n_dims))
        low = U @ (C @ U).T  # (N, n_cond)
        Phi_s, Phi_r = conformal_factors(train.mean(axis=0), v_bar)
        # (1, n_s, n_q, N, n_cond)
        low_conf = low + w_s * (Phi_s @ (C @ Phi_s).T) + w_r * (Phi_r @ (C @ Phi_r).T)
        held = Y[j].reshape(-1)
        resid = C @ (held - mean)
        for a, KC in enumerate(kernels):
            SC = low_conf + rho * v_bar * KC.reshape(-1, n_cond)  # (n_r, n_s, n_q, N, n_cond)
            x = np.linalg.solve(C @ SC, np.broadcast_to(resid, (*SC.shape[:3], n_cond))[..., None])
            err = (mean - held + (SC @ x)[..., 0]).reshape(*SC.shape[:3], n_steps, n_dims)
            rmse = np.sqrt(np.mean(err**2, axis=3))  # (n_r, n_s, n_q, n_dims)
            scores[a] += np.mean(rmse / spread, axis=3) / n_demos
    return scores


def select_prior(
    Y: NDArray[np.float64],
    dt: float,
    *,
    lengths: tuple[float, ...] = DEFAULT_LENGTHS,
    ratios: tuple[float, ...] = DEFAULT_RATIOS,
    scale: tuple[float, ...] = DEFAULT_SCALE,
    rotation: tuple[float, ...] = DEFAULT_ROTATION,
    select_on: SelectOn = "positions",
    criterion: Criterion = "loo-weighted",
) -> PriorSelection:
    """Hyperparameters from :func:`loo_scores` by ``criterion`` (module docstring).

    Args:
        Y: demonstrations, shape ``(n_demos, n_steps, n_dims)``, ``n_demos >= 3``.
        dt: sampling period in [s].
        lengths, ratios, scale, rotation: the grid.
        select_on: the boundary conditions of the held-out demonstrations.
        criterion: ``"loo-weighted"`` or ``"loo-best"``.

    Returns:
        :class:`PriorSelection`.
    """
    scores = loo_scores(
        Y,
        dt,
        lengths=lengths,
        ratios=ratios,
        scale=scale,
        rotation=rotation,
        select_on=select_on,
    )
    a, b, c, d = np.unravel_index(int(np.argmin(scores)), scores.shape)
    at_edge = (
        a in (0, len(lengths) - 1)
        or b in (0, len(ratios) - 1)
        or c == len(scale) - 1
        or d == len(rotation) - 1
    )
    if criterion == "loo-best":
        hyper = PriorHyperparameters(
            lengths=(float(lengths[a]),),
            weights=(float(ratios[b]),),
            scale_weight=float(scale[c]),
            rotation_weight=float(rotation[d]),
            criterion=criterion,
        )
    else:
        best = float(scores[a, b, c, d])
        w = np.exp(-(scores - best) / (TEMPERATURE * max(best, 1e-300)))
        w /= w.sum()
        # c_a = sum_bcd w_abcd rho_b
        per_length = w.sum(axis=(2, 3)) @ np.asarray(ratios, dtype=np.float64)
        keep = per_length > 1e-6 * per_length.max()
        hyper = PriorHyperparameters(
            lengths=tuple(float(x) for x in np.asarray(lengths)[keep]),
            weights=tuple(float(x) for x in per_length[keep]),
            scale_weight=float(w.sum(axis=(0, 1, 3)) @ np.asarray(scale, dtype=np.float64)),
            rotation_weight=float(w.sum(axis=(0, 1, 2)) @ np.asarray(rotation, dtype=np.float64)),
            criterion=criterion,
        )
    return PriorSelection(
        hyper=hyper,
        lengths=np.asarray(lengths, dtype=np.float64),
        ratios=np.asarray(ratios, dtype=np.float64),
        scale=np.asarray(scale, dtype=np.float64),
        rotation=np.asarray(rotation, dtype=np.float64),
        scores=scores,
        at_edge=bool(at_edge),
    )

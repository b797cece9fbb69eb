"""Richer gaussian priors on LASA: does leave-one-out find what hindsight finds? (issue 10)

The gaussian mode wins 14 of the 30 LASA shapes (positions protocol); the target is 18.
This script measures whether a richer prior family, with its hyperparameters chosen on the
training demonstrations only, raises the wins. Every family adds covariance terms to the
prior of :mod:`pcaimit.reconstruction.gaussian_prior` (all scaled to the mean variance
``v_bar`` of the training demonstrations):

- ``base``: ``U U^T + rho v_bar (k_ell + 0.03 k_0.01) ⊗ I`` on the default grid
  (``ell`` 6 values, ``rho`` 5; what ``fit`` uses today);
- ``+ramp``: ``+ w_r v_bar ((1 - s)(1 - s') + s s') ⊗ I``, ``w_r in {1, 30}``. Conditioned
  on start and goal alone this term gives exactly the mean + Eq. 2.12 ramp, and with the
  sample covariance it is the ridge regression of the trajectory on its endpoints shrunk
  towards the ramp: the family contains the mean + Eq. 2.12 baseline as a limit;
- ``+map``: ``+ w_m phi(s) phi(s')^T ⊗ I`` with ``phi = mean - mean(T)``, ``w_m in {1, 3}``
  (normalised to ``v_bar``): a random linear map of the mean about the goal (rotation and
  scaling of the demonstrated shape);
- ``+perdim``: the sample covariance per dimension (no cross-dimension blocks) instead of
  jointly;
- ``all``: every combination of the above.

For each shape and each outer fold (the held-out demonstration), every candidate is scored
by the inner leave-one-out over the 6 training demonstrations (as ``fit`` does:
normalised RMSE per dimension, start and goal conditioned), the ``"loo-weighted"``
criterion (``tau = 0.05``) turns the scores into one prior, and the outer RMSE is taken
against the held-out demonstration. ``hindsight`` picks, per shape, the candidate with the
best *outer* RMSE: it peeks at the held-out data and is an upper bound, not a method. The
wins count against the other methods' per-shape RMSE of a comparison run
(``positions_per_shape.csv``).

    python -m pcaimit.comparison --out runs/comparison
    PYTHONPATH=. python benchmarks/gaussian_prior_families.py runs/comparison/positions_per_shape.csv
"""

from __future__ import annotations

import argparse
import itertools
import time
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from pcaimit.comparison.lasa import lasa_names, load_lasa
from pcaimit.reconstruction.gaussian_prior import se_kernel
from pcaimit.reconstruction.prior_selection import DEFAULT_LENGTHS, DEFAULT_RATIOS, TEMPERATURE
from pcaimit.reconstruction.trajectory_distribution import ConstraintPattern, constraint_matrix

N_STEPS = 201
PARTS = ("joint", "perdim", "short", "ramp", "map", *(f"se{ell}" for ell in DEFAULT_LENGTHS))


def candidate_weights() -> tuple[NDArray[np.float64], dict[str, NDArray[np.bool_]]]:
    """Weights over :data:`PARTS`, one row per candidate, and each family's rows."""
    rows, tags = [], []
    for perdim, ell, rho, ramp, mp in itertools.product(
        (0, 1), DEFAULT_LENGTHS, DEFAULT_RATIOS, (0.0, 1.0, 30.0), (0.0, 1.0, 3.0)
    ):
        w = dict.fromkeys(PARTS, 0.0)
        w["perdim" if perdim else "joint"] = 1.0
        w[f"se{ell}"], w["short"], w["ramp"], w["map"] = rho, 0.03 * rho, ramp, mp
        rows.append([w[p] for p in PARTS])
        tags.append((perdim, ramp, mp))
    t = np.array(tags)
    base = (t[:, 0] == 0) & (t[:, 1] == 0) & (t[:, 2] == 0)
    families = {
        "base": base,
        "+ramp": (t[:, 0] == 0) & (t[:, 2] == 0),
        "+map": (t[:, 0] == 0) & (t[:, 1] == 0),
        "+perdim": (t[:, 1] == 0) & (t[:, 2] == 0),
        "all": np.ones(len(t), dtype=bool),
    }
    return np.array(rows), families


def covariances(
    train: NDArray[np.float64],
) -> tuple[NDArray[np.float64], dict[str, NDArray[np.float64]], float]:
    """The mean ``(n_steps, n_dims)`` of ``train`` ``(n, n_steps, n_dims)``, every covariance
    part of the module docstring by its name in :data:`PARTS`, ``(N, N)``, and ``v_bar``."""
    n, n_steps, n_dims = train.shape
    mean = train.mean(axis=0)
    X = (train - mean).reshape(n, -1)
    S = X.T @ X / (n - 1)
    v_bar = float(np.trace(S) / S.shape[0])
    same_dim = np.kron(np.ones((n_steps, n_steps)), np.eye(n_dims))
    s = np.linspace(0.0, 1.0, n_steps)
    eye = np.eye(n_dims)
    phi = mean - mean[-1]
    mp = np.kron(phi @ phi.T, eye)
    mp *= v_bar / (np.trace(mp) / S.shape[0])
    covs = {
        "joint": S,
        "perdim": S * same_dim,
        "short": v_bar * np.kron(se_kernel(n_steps, 0.01), eye),
        "ramp": v_bar * np.kron(np.outer(1 - s, 1 - s) + np.outer(s, s), eye),
        "map": mp,
        **{f"se{ell}": v_bar * np.kron(se_kernel(n_steps, ell), eye) for ell in DEFAULT_LENGTHS},
    }
    return mean, covs, v_bar


def parts(train: NDArray[np.float64], CT: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
    """The mean ``(N,)`` and every part's ``Sigma_p C^T``, shape ``(n_parts, N, n_cond)``."""
    mean, covs, _ = covariances(train)
    return mean.reshape(-1), np.stack([covs[p] @ CT for p in PARTS])


def errors(mean, A, C, held, W):
    """Posterior-mean errors of every candidate, shape ``(n_cand, N)``."""
    SC = np.einsum("cp,pnm->cnm", W, A)
    rhs = np.broadcast_to(C @ (held - mean), (len(W), C.shape[0]))[..., None]
    x = np.linalg.solve(C @ SC, rhs)
    return mean - held + (SC @ x)[..., 0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("per_shape_csv", type=Path)
    args = parser.parse_args()
    from pcaimit.blas_threads import limit_blas_threads

    limit_blas_threads(1)
    table = pd.read_csv(args.per_shape_csv, index_col=0)
    best_other = table.drop(columns=["pcaimit gaussian"]).min(axis=1)
    W, families = candidate_weights()
    names = lasa_names()
    outer = np.zeros((len(names), 7, len(W)))  # outer RMSE [m] of every candidate
    chosen = {f: np.zeros((len(names), 7)) for f in families}
    t0 = time.perf_counter()
    for si, name in enumerate(names):
        shape = load_lasa(name, n_steps=N_STEPS)
        Y = np.asarray(shape.Y)
        n_dims = Y.shape[2]
        C, _ = constraint_matrix(ConstraintPattern(), N_STEPS, n_dims, shape.dt)
        for i in range(Y.shape[0]):
            train = np.delete(Y, i, axis=0)
            spread = np.sqrt(np.mean((train - train.mean(axis=0)) ** 2, axis=(0, 1)))
            inner = np.zeros(len(W))
            for j in range(train.shape[0]):
                m2, A2 = parts(np.delete(train, j, axis=0), C.T)
                e = errors(m2, A2, C, train[j].reshape(-1), W).reshape(len(W), N_STEPS, n_dims)
                inner += np.mean(np.sqrt(np.mean(e**2, axis=1)) / spread, axis=1) / train.shape[0]
            mean, A = parts(train, C.T)
            e = errors(mean, A, C, Y[i].reshape(-1), W).reshape(len(W), N_STEPS, n_dims)
            outer[si, i] = np.sqrt(np.mean(np.sum(e**2, axis=2), axis=1))
            for fam, mask in families.items():
                sc = inner[mask]
                w = np.exp(-(sc - sc.min()) / (TEMPERATURE * sc.min()))
                w_eff = (w / w.sum()) @ W[mask]
                err = errors(mean, A, C, Y[i].reshape(-1), w_eff[None])[0].reshape(N_STEPS, -1)
                chosen[fam][si, i] = np.sqrt(np.mean(np.sum(err**2, axis=1)))
        print(f"{name:18s} {time.perf_counter() - t0:6.0f} s", flush=True)
    ref = best_other.loc[names].to_numpy()
    print(
        f"\n{'family':10s} {'candidates':>10s} {'LOO-chosen [mm]':>16s} {'wins':>5s}"
        f" {'hindsight [mm]':>15s} {'wins':>5s}"
    )
    for fam, mask in families.items():
        sel = 1e3 * chosen[fam].mean(axis=1)
        hind = 1e3 * outer[:, :, mask].mean(axis=1).min(axis=1)
        print(
            f"{fam:10s} {int(mask.sum()):10d} {sel.mean():16.3f} {int(np.sum(sel <= ref)):5d}"
            f" {hind.mean():15.3f} {int(np.sum(hind <= ref)):5d}"
        )


if __name__ == "__main__":
    main()

"""Averaging gaussian priors, and a conformal (scale + rotate) term, on LASA (issue 10).

The gaussian mode is the best of all methods on 14 of the 30 LASA shapes (positions
protocol), 16 with velocities; the target is 18. Every prior conditioned on a start and a
goal predicts ``mean + G (b - C mean)``, linear in the offsets; in LASA the goals coincide,
so priors differ only in how they carry the start offset (0.9-5.1 mm) into the motion.
This script measures, with every choice made on the 6 training demonstrations of each
fold (an inner leave-one-out, scored as :mod:`pcaimit.reconstruction.prior_selection`
does), whether

- *model averaging* (the posterior means of several priors averaged with weights from
  their inner scores, ``pm-avg``, or stacked: simplex weights minimising the inner
  squared error) beats the *kernel averaging* of ``fit`` (``cov-avg``: one prior whose kernel is
  the score-weighted sum, ``tau = 0.05``, what ``fit`` does);
- a blend with the mean + Eq. 2.12 ramp (the method the gaussian loses to most often) helps;
- a *conformal* term helps: ``+ w_s Phi_s Phi_s^T + w_r Phi_r Phi_r^T`` (the blocks of
  :func:`pcaimit.reconstruction.gaussian_prior.conformal_factors`): a random scaling
  ``Phi_s = vec(phi)`` and rotation ``Phi_r = [vec(phi G_ab^T)]`` of the mean about the
  goal, ``phi = mean - mean(T)``, each block normalised to ``v_bar``. Conditioned on a start
  alone it carries the mean onto the new start as a rotated and scaled copy (``sim``: that
  map alone, applied to the chord start-goal). ``tied``: one weight ``w_c`` for both
  (``w_s = w_r = w_c / 2``); otherwise ``w_s``, ``w_r`` are two axes of the grid.

Candidates: the sample covariance plus ``rho (k_ell + 0.03 k_0.01)`` on the grid of
``fit`` (6 lengths x 5 ratios), times: the ``map`` weights (the rank-1 linear map of
``gaussian_prior_families.py``) {1, 3}; tied ``w_c`` {0.3, 1, 3, 10, 100}, alone and with
each ``map``; ``(w_s, w_r)`` in {0, 0.3, 1, 3}^2; the ramp kernel {1, 30}: 1050
candidates. ``HINDSIGHT`` picks per shape the candidate of best *outer* RMSE: it peeks at
the held-out demonstration, an upper bound, not a method. Wins count against the other
methods' per-shape RMSE of a comparison run (the gaussian column dropped, so a run before
or after the conformal term gives the same table).

Measured (2 cores shared; cache 6.5 min, analysis 2 min), mean LOO RMSE [mm] / wins of 30:

| design | positions | wins | velocities | wins |
|---|---|---|---|---|
| cov-avg base (``fit`` before the conformal term) | 2.795 | 14 | 2.759 | 16 |
| pm-avg base, tau 0.05 | 2.797 | 14 | 2.761 | 16 |
| pm-avg base, tau 0.2 | 2.806 | 14 | 2.773 | 15 |
| pm-avg base, uniform | 2.837 | 14 | 2.804 | 15 |
| stack base + mean+Eq. 2.12 | 2.850 | 10 | | |
| fixed 0.9 base + 0.1 mean+Eq. 2.12 | 2.831 | 13 | | |
| stack base + map | 2.803 | 13 | 2.763 | 17 |
| 0.5 base + 0.5 map (pm) | 2.785 | 14 | 2.752 | 16 |
| cov-avg +map | 2.795 | 15 | 2.771 | 18 |
| sim alone (no prior) | 3.946 | 13 | 3.946 | 12 |
| cov-avg +conf tied, w_c in {0..100} | 2.778 | 17 | 2.759 | 18 |
| cov-avg +conf tied, w_c in {0, 0.3, 1, 3} | 2.757 | 15 | 2.732 | 18 |
| cov-avg +map +conf tied | 2.780 | 16 | 2.766 | 18 |
| pm-avg +conf tied, tau 0.05 | 2.765 | 15 | 2.742 | 17 |
| HINDSIGHT +conf tied (not a method) | 2.650 | 27 | 2.588 | 24 |
| cov-avg +scale only (w_r = 0) | 2.754 | 18 | 2.730 | 16 |
| cov-avg +rot only (w_s = 0) | 2.806 | 12 | 2.773 | 16 |
| **cov-avg +scale +rot (``fit`` now)** | **2.749** | **18** | **2.732** | **19** |
| the same, tau 0.04 / 0.07 | 2.750 / 2.753 | 18 / 18 | 2.732 / 2.736 | 18 / 19 |
| HINDSIGHT +scale +rot (not a method) | 2.612 | 27 | 2.557 | 24 |

Findings. Averaging posterior means instead of kernels changes the mean by < 0.05 mm and
the wins by <= 1: the candidates' errors are nearly collinear (they share the mean and the
sample-covariance term), so averaging removes little variance. Blending with the ramp
hurts (the shapes that the ramp wins are not the ones the inner scores favour it on).
The conformal term is the gain. With one weight for scaling and rotation the wins move by
+-2 with ``tau`` and the grid (15-18 in positions). The scaling is the part that helps
(alone: 18 / 16), the rotation alone hurts (12 / 16); with separate weights leave-one-out
can use the scaling without the rotation, and the wins hold at 18 in positions and 18-19
with velocities for ``tau`` in 0.04-0.07 (0.03: 17 / 18; 0.1: 16 / 18). ``tau`` (0.05)
and the grids of ``fit`` were not changed to reach 18. Caveat: about ten families were
tried on these 30 shapes before this one, so the choice of the family itself is not
free of selection.

    python -m pcaimit.comparison --out runs/comparison
    PYTHONPATH=. python benchmarks/gaussian_prior_averaging.py /tmp/averaging_cache \
        runs/comparison
"""

from __future__ import annotations

import argparse
import itertools
import time
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from benchmarks.gaussian_prior_families import covariances, errors
from pcaimit.comparison.lasa import lasa_names, load_lasa
from pcaimit.reconstruction.gaussian_prior import conformal_factors
from pcaimit.reconstruction.prior_selection import DEFAULT_LENGTHS, DEFAULT_RATIOS, TEMPERATURE
from pcaimit.reconstruction.trajectory_distribution import ConstraintPattern, constraint_matrix

N_STEPS = 201
PARTS = (
    "joint",
    "short",
    "ramp",
    "map",
    "scale",
    "rot",
    *(f"se{ell}" for ell in DEFAULT_LENGTHS),
)
MAP_WEIGHTS = (1.0, 3.0)
#: One weight ``w_c`` for the scaling and the rotation together (each gets ``w_c / 2``:
#: in 2-D both blocks have the same trace, so this is ``w_c`` on the joint block).
TIED_WEIGHTS = (0.3, 1.0, 3.0, 10.0, 100.0)
#: Separate weights ``w_s``, ``w_r``: the grid of ``fit``.
SPLIT_WEIGHTS = (0.0, 0.3, 1.0, 3.0)
PROTOCOLS = ("positions", "velocities")


def candidate_weights() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Weights over :data:`PARTS` (one row per candidate), tags ``(ramp, map, w_s, w_r)``."""
    tied = [(w / 2, w / 2) for w in TIED_WEIGHTS]
    split = [(a, b) for a in SPLIT_WEIGHTS for b in SPLIT_WEIGHTS if a or b]
    combos = [(0.0, 0.0, 0.0, 0.0)]
    combos += [(0.0, mp, 0.0, 0.0) for mp in MAP_WEIGHTS]
    combos += [(0.0, mp, a, b) for mp in (0.0, *MAP_WEIGHTS) for a, b in tied]
    combos += [(0.0, 0.0, a, b) for a, b in split]
    combos += [(1.0, 0.0, 0.0, 0.0), (30.0, 0.0, 0.0, 0.0)]
    rows, tags = [], []
    for (ramp, mp, ws, wr), ell, rho in itertools.product(combos, DEFAULT_LENGTHS, DEFAULT_RATIOS):
        w = dict.fromkeys(PARTS, 0.0)
        w["joint"], w[f"se{ell}"], w["short"] = 1.0, rho, 0.03 * rho
        w["ramp"], w["map"], w["scale"], w["rot"] = ramp, mp, ws, wr
        rows.append([w[p] for p in PARTS])
        tags.append((ramp, mp, ws, wr))
    return np.array(rows), np.array(tags)


def parts(train: NDArray[np.float64], CT: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
    """The mean ``(N,)`` and every part's ``Sigma_p C^T``, shape ``(n_parts, N, n_cond)``:
    the parts of ``gaussian_prior_families`` plus the scaling and rotation blocks of ``fit``
    (:func:`pcaimit.reconstruction.gaussian_prior.conformal_factors`).
    """
    mean, covs, v_bar = covariances(train)
    Phi_s, Phi_r = conformal_factors(mean, v_bar)
    covs = {**covs, "scale": Phi_s @ Phi_s.T, "rot": Phi_r @ Phi_r.T}
    return mean.reshape(-1), np.stack([covs[p] @ CT for p in PARTS])


def ramp_errors(train: NDArray[np.float64], held: NDArray[np.float64]) -> NDArray[np.float64]:
    """Errors of the mean + Eq. 2.12 baseline, shape ``(N,)``."""
    mean = train.mean(axis=0)
    s = np.linspace(0.0, 1.0, mean.shape[0])[:, None]
    pred = mean + (1 - s) * (held[0] - mean[0]) + s * (held[-1] - mean[-1])
    return (pred - held).reshape(-1)


def similarity_errors(train: NDArray[np.float64], held: NDArray[np.float64]) -> NDArray[np.float64]:
    """Errors of the mean carried onto the held-out chord by a similarity (2-D), ``(N,)``."""
    m = train.mean(axis=0)
    mz, y = m[:, 0] + 1j * m[:, 1], held[:, 0] + 1j * held[:, 1]
    z = y[0] + (y[-1] - y[0]) / (mz[-1] - mz[0]) * (mz - mz[0])
    return np.stack([z.real, z.imag], axis=1).reshape(-1) - held.reshape(-1)


def shape_arrays(name: str, protocol: str, W: NDArray[np.float64]) -> dict[str, NDArray]:
    """Per outer fold: inner scores, inner Gram, outer errors of every candidate (+ ramp).

    The last candidate (index ``len(W)``) is the mean + Eq. 2.12 baseline.
    """
    shape = load_lasa(name, n_steps=N_STEPS)
    Y = np.asarray(shape.Y)
    n_demos, _, n_dims = Y.shape
    vel = protocol == "velocities"
    C, _ = constraint_matrix(
        ConstraintPattern(start_vel=vel, goal_vel=vel), N_STEPS, n_dims, shape.dt
    )
    n_c = len(W) + 2
    inner = np.zeros((n_demos, n_c))
    gram = np.zeros((n_demos, n_c, n_c), dtype=np.float32)
    outer = np.zeros((n_demos, n_c, N_STEPS * n_dims), dtype=np.float32)
    for i in range(n_demos):
        train = np.delete(Y, i, axis=0)
        spread = np.sqrt(np.mean((train - train.mean(axis=0)) ** 2, axis=(0, 1)))
        for j in range(train.shape[0]):
            tr = np.delete(train, j, axis=0)
            m2, A2 = parts(tr, C.T)
            e = np.concatenate(
                [
                    errors(m2, A2, C, train[j].reshape(-1), W),
                    ramp_errors(tr, train[j])[None],
                    similarity_errors(tr, train[j])[None],
                ]
            ).reshape(n_c, N_STEPS, n_dims)
            e = e / spread
            inner[i] += np.mean(np.sqrt(np.mean(e**2, axis=1)), axis=1) / train.shape[0]
            ef = e.reshape(n_c, -1)
            gram[i] += ef @ ef.T / (ef.shape[1] * train.shape[0])
        mean, A = parts(train, C.T)
        outer[i] = np.concatenate(
            [
                errors(mean, A, C, Y[i].reshape(-1), W),
                ramp_errors(train, Y[i])[None],
                similarity_errors(train, Y[i])[None],
            ]
        )
    return {"inner": inner, "gram": gram, "outer": outer}


def cache(cache_dir: Path) -> None:
    """Compute and store :func:`shape_arrays` for every shape and protocol."""
    W, _ = candidate_weights()
    cache_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    for protocol in PROTOCOLS:
        for name in lasa_names():
            path = cache_dir / f"{protocol}_{name}.npz"
            if path.exists():
                continue
            np.savez(path, **shape_arrays(name, protocol, W))
            print(f"{protocol:10s} {name:18s} {time.perf_counter() - t0:6.0f} s", flush=True)


def softmax_weights(scores: NDArray, mask: NDArray, tau: float) -> NDArray:
    w = np.zeros(len(scores))
    sc = scores[mask]
    if np.isinf(tau):
        w[mask] = 1.0 / mask.sum()
        return w
    e = np.exp(-(sc - sc.min()) / (tau * sc.min()))
    w[mask] = e / e.sum()
    return w


def rmse(e: NDArray) -> float:
    return float(np.sqrt(np.sum(e.astype(np.float64) ** 2) / N_STEPS))


def project_simplex(v: NDArray) -> NDArray:
    """Euclidean projection of ``v`` onto the probability simplex."""
    u = np.sort(v)[::-1]
    css = np.cumsum(u)
    k = np.nonzero(u * np.arange(1, len(v) + 1) > (css - 1))[0][-1]
    return np.maximum(v - (css[k] - 1) / (k + 1), 0)


def simplex_qp(G: NDArray, iters: int = 2000) -> NDArray:
    """``argmin_a a^T G a`` over the simplex (projected gradient)."""
    a = np.full(G.shape[0], 1.0 / G.shape[0])
    step = 1.0 / (np.linalg.eigvalsh(G)[-1] + 1e-30)
    for _ in range(iters):
        a = project_simplex(a - step * (G @ a))
    return a


class Analysis:
    """The designs of the module docstring, evaluated from the cached arrays."""

    def __init__(self, cache_dir: Path, per_shape_dir: Path, protocol: str) -> None:
        self.protocol = protocol
        self.names = lasa_names()
        self.W, t = candidate_weights()
        self.ramp, self.sim = len(self.W), len(self.W) + 1
        self.data = {n: dict(np.load(cache_dir / f"{protocol}_{n}.npz")) for n in self.names}
        table = pd.read_csv(per_shape_dir / f"{protocol}_per_shape.csv", index_col=0)
        self.ref = 1e-3 * table.drop(columns=["pcaimit gaussian"]).min(axis=1)[self.names]
        self._parts: dict[str, list] = {}

        def mask(x: NDArray[np.bool_]) -> NDArray[np.bool_]:
            return np.concatenate([x, [False, False]])

        no_ramp = t[:, 0] == 0
        no_map = t[:, 1] == 0
        tied_w = [0.0, *(w / 2 for w in TIED_WEIGHTS)]
        tied = (t[:, 2] == t[:, 3]) & np.isin(t[:, 2], tied_w)
        tied3 = tied & (t[:, 2] <= 1.5)
        split = no_map & np.isin(t[:, 2], SPLIT_WEIGHTS) & np.isin(t[:, 3], SPLIT_WEIGHTS)
        none = (t[:, 2] == 0) & (t[:, 3] == 0)
        self.fam = {
            "base": mask(no_ramp & no_map & none),
            "+map": mask(no_ramp & none),
            "+conf": mask(no_ramp & no_map & tied),
            "+conf<=3": mask(no_ramp & no_map & tied3),
            "+map+conf": mask(no_ramp & tied),
            "+scale": mask(no_ramp & split & (t[:, 3] == 0)),
            "+rot": mask(no_ramp & split & (t[:, 2] == 0)),
            "+scale+rot": mask(no_ramp & split),
        }

    def outer_parts(self, name: str) -> list:
        if name not in self._parts:
            shape = load_lasa(name, n_steps=N_STEPS)
            Y = np.asarray(shape.Y)
            vel = self.protocol == "velocities"
            pattern = ConstraintPattern(start_vel=vel, goal_vel=vel)
            C, _ = constraint_matrix(pattern, N_STEPS, Y.shape[2], shape.dt)
            self._parts[name] = [
                (*parts(np.delete(Y, i, axis=0), C.T), C, Y[i].reshape(-1))
                for i in range(Y.shape[0])
            ]
        return self._parts[name]

    def weights(self, d: dict, i: int, fam: str, tau: float) -> NDArray:
        return softmax_weights(d["inner"][i], self.fam[fam], tau)

    def cov_avg(self, fam: str, tau: float = TEMPERATURE):
        def f(name: str, i: int, d: dict) -> NDArray:
            w = self.weights(d, i, fam, tau)[: self.ramp]
            mean, A, C, held = self.outer_parts(name)[i]
            return errors(mean, A, C, held, (w @ self.W)[None])[0]

        return f

    def pm_avg(self, fam: str, tau: float):
        return lambda name, i, d: self.weights(d, i, fam, tau) @ d["outer"][i]

    def onehot(self, k: int) -> NDArray:
        w = np.zeros(len(self.W) + 2)
        w[k] = 1.0
        return w

    def stack(self, fams: list[str], ramp: bool = False):
        def f(name: str, i: int, d: dict) -> NDArray:
            R = [self.weights(d, i, fam, TEMPERATURE) for fam in fams]
            R = np.array(R + ([self.onehot(self.ramp)] if ramp else []))
            a = simplex_qp(R @ d["gram"][i] @ R.T)
            return (a @ R) @ d["outer"][i]

        return f

    def fixed(self, fams: list[str], a: list[float], ramp: bool = False):
        def f(name: str, i: int, d: dict) -> NDArray:
            R = [self.weights(d, i, fam, TEMPERATURE) for fam in fams]
            R = np.array(R + ([self.onehot(self.ramp)] if ramp else []))
            return (np.asarray(a) @ R) @ d["outer"][i]

        return f

    def per_shape(self, scheme) -> NDArray:
        """Mean outer RMSE [m] per shape."""
        return np.array(
            [
                np.mean([rmse(scheme(n, i, d)) for i in range(d["inner"].shape[0])])
                for n, d in ((n, self.data[n]) for n in self.names)
            ]
        )

    def hindsight(self, fam: str) -> NDArray:
        return np.array(
            [
                np.array([[rmse(e) for e in o[self.fam[fam]]] for o in d["outer"]]).mean(0).min()
                for d in (self.data[n] for n in self.names)
            ]
        )

    def designs(self) -> dict[str, NDArray]:
        out = {
            "cov-avg base (fit before)": self.per_shape(self.cov_avg("base")),
            "pm-avg base, tau 0.05": self.per_shape(self.pm_avg("base", 0.05)),
            "pm-avg base, tau 0.2": self.per_shape(self.pm_avg("base", 0.2)),
            "pm-avg base, uniform": self.per_shape(self.pm_avg("base", np.inf)),
        }
        if self.protocol == "positions":  # the ramp does not meet velocity conditions
            out["stack base + mean+Eq.2.12"] = self.per_shape(self.stack(["base"], ramp=True))
            out["fixed 0.9 base + 0.1 ramp"] = self.per_shape(
                self.fixed(["base"], [0.9, 0.1], ramp=True)
            )
        out |= {
            "stack base + map": self.per_shape(self.stack(["base", "+map"])),
            "0.5 base + 0.5 map (pm)": self.per_shape(self.fixed(["base", "+map"], [0.5, 0.5])),
            "cov-avg +map": self.per_shape(self.cov_avg("+map")),
            "sim alone (no prior)": self.per_shape(lambda n, i, d: d["outer"][i][self.sim]),
            "cov-avg +conf tied, w_c 0..100": self.per_shape(self.cov_avg("+conf")),
            "cov-avg +conf tied, w_c 0..3": self.per_shape(self.cov_avg("+conf<=3")),
            "cov-avg +map +conf tied": self.per_shape(self.cov_avg("+map+conf")),
            "pm-avg +conf tied, tau 0.05": self.per_shape(self.pm_avg("+conf", 0.05)),
            "HINDSIGHT +conf tied": self.hindsight("+conf"),
            "cov-avg +scale only (w_r = 0)": self.per_shape(self.cov_avg("+scale")),
            "cov-avg +rot only (w_s = 0)": self.per_shape(self.cov_avg("+rot")),
            "cov-avg +scale +rot (fit now)": self.per_shape(self.cov_avg("+scale+rot")),
            "  the same, tau 0.04": self.per_shape(self.cov_avg("+scale+rot", 0.04)),
            "  the same, tau 0.07": self.per_shape(self.cov_avg("+scale+rot", 0.07)),
            "HINDSIGHT +scale +rot": self.hindsight("+scale+rot"),
        }
        return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("cache_dir", type=Path, help="arrays per shape (computed if missing)")
    parser.add_argument("per_shape_dir", type=Path, help="a comparison run's output folder")
    args = parser.parse_args()
    from pcaimit.blas_threads import limit_blas_threads

    limit_blas_threads(1)
    cache(args.cache_dir)
    print(f"{'design':32s} {'protocol':10s} {'mean [mm]':>10s} {'wins':>5s}")
    for protocol in PROTOCOLS:
        analysis = Analysis(args.cache_dir, args.per_shape_dir, protocol)
        ref = analysis.ref.to_numpy()
        for label, per in analysis.designs().items():
            wins = int(np.sum(per <= ref))
            print(f"{label:32s} {protocol:10s} {1e3 * per.mean():10.3f} {wins:5d}", flush=True)


if __name__ == "__main__":
    main()

"""How the gaussian prior's hyperparameters are chosen, measured on LASA (issue 10).

Leave-one-out over the 7 demonstrations of each of the 30 LASA shapes (201 steps, [m]):
fit on 6, condition on the 7th's start and goal (protocol ``positions``) or also its end
velocities (``velocities``), RMSE to it. Variants of ``MotionBasis.fit(prior="gaussian")``:

- ``fixed``: one global setting, ``ell = 0.4``, ``rho = 0.5`` (the best single grid point
  over all shapes, with the short-range term);
- ``loo-best``: per fold, the grid point of smallest inner leave-one-out score;
- ``loo-weighted`` (the default): the score-weighted sum of the grid's kernels;
- ``loo-weighted, no short-range term``: the default without ``beta k_ell_s``.

    PYTHONPATH=. python benchmarks/gaussian_prior_criteria.py
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from pcaimit.comparison.lasa import lasa_names, load_lasa
from pcaimit.derivative import end_velocity, start_velocity
from pcaimit.reconstruction import MotionBasis
from pcaimit.reconstruction.gaussian_prior import PriorHyperparameters


def loo_rmse(name: str, protocol: str, variant: str) -> float:
    """Mean leave-one-out RMSE in [m] of one shape."""
    shape = load_lasa(name, n_steps=201)
    Y = np.asarray(shape.Y)
    select_on = "positions" if protocol == "positions" else "positions+velocities"
    total = 0.0
    for i in range(Y.shape[0]):
        train = np.delete(Y, i, axis=0)
        kwargs: dict[str, object] = {"select_on": select_on}
        if variant == "fixed":
            kwargs["hyper"] = PriorHyperparameters.single(0.4, 0.5)
        elif variant == "loo-best":
            kwargs["criterion"] = "loo-best"
        basis = MotionBasis.fit(train, shape.dt, prior="gaussian", **kwargs)  # type: ignore[arg-type]
        if variant.endswith("no short-range term"):
            h = basis.gaussian.hyper  # type: ignore[union-attr]
            bare = dataclasses.replace(h, short_ratio=0.0)
            basis = MotionBasis.fit(train, shape.dt, prior="gaussian", hyper=bare)
        sv = gv = None
        if protocol == "velocities":
            sv, gv = start_velocity(Y[i], shape.dt), end_velocity(Y[i], shape.dt)
        y = basis.condition(Y[i, 0], Y[i, -1], sv, gv).mean
        total += float(np.sqrt(np.mean(np.sum((y - Y[i]) ** 2, axis=1))))
    return total / Y.shape[0]


def main() -> None:
    from pcaimit.blas_threads import limit_blas_threads

    limit_blas_threads(1)
    variants = ["fixed", "loo-best", "loo-weighted", "loo-weighted, no short-range term"]
    print(f"{'variant':36s} {'positions [mm]':>15s} {'velocities [mm]':>16s}")
    for variant in variants:
        t0 = time.perf_counter()
        means = [
            1e3 * np.mean([loo_rmse(n, protocol, variant) for n in lasa_names()])
            for protocol in ("positions", "velocities")
        ]
        print(
            f"{variant:36s} {means[0]:15.3f} {means[1]:16.3f}   ({time.perf_counter() - t0:.0f} s)",
            flush=True,
        )


if __name__ == "__main__":
    main()

"""Speed of MotionBasis generation (issues 2 and 10), side by side with the peer libraries.

Prints a table: median over repeated runs of one ``generate``, ``generate_batch`` of
10,000 targets, one ``replan`` (warm: the segment operator for this ``t_c`` cached; cold:
first re-plan at a new ``t_c``) for the ridge basis (the thesis); for the gaussian prior
(issue 10) the start/goal conditioning mean (gains precomputed per constraint pattern),
``generate`` (start, goal, zero velocities), a batch of 10,000, the posterior ``std``
(cached per pattern: warm; and the first call for a new pattern: cold) and one sample;
the batch also with start/goal velocities (the at-rest batch leaves the velocity columns
of the gain out);
and, in the same process, one motion of a DMP and a ProMP from ``movement_primitives``
(when installed) on the same 201-step x 4-dim data, ProMP's conditioning with its mean
and with its variance. OpenBLAS runs on one thread (the problems are tiny; see
``pcaimit.blas_threads``).

    python benchmarks/bench_reconstruction.py [--repeats 200]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

import numpy as np

from pcaimit import MotionBasis

N_STEPS, N_DIMS, DT = 201, 4, 0.02


def demonstrations(rng: np.random.Generator, n_demos: int = 10) -> np.ndarray:
    """Smooth random reaching-like motions, shape ``(n_demos, 201, 4)``."""
    s = np.linspace(0.0, 1.0, N_STEPS)[:, None]
    ramp = 10 * s**3 - 15 * s**4 + 6 * s**5  # minimum jerk
    out = []
    for _ in range(n_demos):
        start = rng.normal(0.0, 0.05, N_DIMS)
        goal = rng.normal(0.3, 0.1, N_DIMS)
        bump = rng.normal(0.0, 0.05, N_DIMS) * np.sin(np.pi * s)
        wiggle = rng.normal(0.0, 0.01, N_DIMS) * np.sin(2 * np.pi * s)
        out.append(start + (goal - start) * ramp + bump + wiggle)
    return np.stack(out)


def median_time(fn: Callable[[], object], repeats: int, number: int = 1) -> float:
    """Median wall time of ``fn`` in [s] over ``repeats`` runs of ``number`` calls."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    load_start = os.getloadavg()

    from pcaimit.blas_threads import limit_blas_threads

    limit_blas_threads(1)
    rng = np.random.default_rng(0)
    Y = demonstrations(rng)
    basis = MotionBasis.fit(Y, dt=DT, n_components=3)
    start, goal = Y[0, 0], Y[0, -1] + 0.05
    starts = np.repeat(start[None], 10_000, axis=0) + rng.normal(0, 0.01, (10_000, N_DIMS))
    goals = np.repeat(goal[None], 10_000, axis=0) + rng.normal(0, 0.05, (10_000, N_DIMS))
    y = basis.generate(start, goal)
    rows: list[tuple[str, float, str]] = []
    rows.append(
        (
            "pcaimit generate (1 motion)",
            median_time(lambda: basis.generate(start, goal), args.repeats, 100),
            "<= 20 us",
        )
    )
    rows.append(
        (
            "pcaimit generate hermite",
            median_time(
                lambda: basis.generate(start, goal, correction="hermite"), args.repeats, 100
            ),
            "",
        )
    )
    rows.append(
        (
            "pcaimit generate_batch (10,000)",
            median_time(lambda: basis.generate_batch(starts, goals), max(5, args.repeats // 20)),
            "<= 50 ms",
        )
    )
    rows.append(
        (
            "pcaimit replan (warm)",
            median_time(lambda: basis.replan(y, 1.0, goal + 0.1), args.repeats, 100),
            "<= 30 us",
        )
    )
    cold_t = iter(np.arange(1, N_STEPS - 4) * DT)

    def cold() -> None:
        fresh = MotionBasis(basis.mean, basis.components, basis.explained_variance_ratio, DT)
        fresh.replan(y, float(next(cold_t)), goal + 0.1)

    rows.append(("pcaimit replan (cold, new t_c)", median_time(cold, min(args.repeats, 150)), ""))
    t0 = time.perf_counter()
    gauss = MotionBasis.fit(Y, dt=DT, prior="gaussian")
    rows.append(("gaussian fit (with LOO choice of the prior)", time.perf_counter() - t0, "once"))
    gauss.condition(start, goal)
    rows.append(
        (
            "gaussian condition(start, goal).mean",
            median_time(lambda: gauss.condition(start, goal).mean, args.repeats, 100),
            "<= 10 us",
        )
    )
    rows.append(
        (
            "gaussian generate (start, goal, at rest)",
            median_time(lambda: gauss.generate(start, goal), args.repeats, 100),
            "<= 10 us",
        )
    )
    rows.append(
        (
            "gaussian generate_batch (10,000)",
            median_time(lambda: gauss.generate_batch(starts, goals), max(5, args.repeats // 20)),
            "",
        )
    )
    buffer = np.empty((10_000, N_STEPS, N_DIMS))
    rows.append(
        (
            "gaussian generate_batch (10,000, out=)",
            median_time(
                lambda: gauss.generate_batch(starts, goals, out=buffer), max(5, args.repeats // 20)
            ),
            "<= 10 ms",
        )
    )
    svs = rng.normal(0, 0.05, (10_000, N_DIMS))
    gvs = rng.normal(0, 0.05, (10_000, N_DIMS))
    rows.append(
        (
            "gaussian generate_batch (10,000, vels, out=)",
            median_time(
                lambda: gauss.generate_batch(starts, goals, svs, gvs, out=buffer),
                max(5, args.repeats // 20),
            ),
            "",
        )
    )
    rows.append(
        (
            "gaussian condition(...).std (warm)",
            median_time(lambda: gauss.condition(start, goal).std, args.repeats, 100),
            "<= 100 us",
        )
    )
    via_t = iter(np.arange(2, N_STEPS - 2) * DT)

    def cold_std() -> None:
        _ = gauss.condition(start, goal, via=[(float(next(via_t)), y[50])]).std

    rows.append(("gaussian std, new via pattern (cold)", median_time(cold_std, 60), ""))
    sample_rng = np.random.default_rng(1)
    dist = gauss.condition(start, goal)
    rows.append(
        (
            "gaussian sample(1)",
            median_time(lambda: dist.sample(1, sample_rng), args.repeats, 20),
            "<= 100 us",
        )
    )
    try:
        from movement_primitives.dmp import DMP
        from movement_primitives.promp import ProMP
    except ImportError:
        print("movement_primitives not installed: peers skipped (pip install -e '.[peers]')")
    else:
        t = np.arange(N_STEPS) * DT
        dmp = DMP(n_dims=N_DIMS, execution_time=t[-1], dt=DT, n_weights_per_dim=20)
        dmp.imitate(t, Y[0])
        dmp.configure(start_y=start, goal_y=goal)
        rows.append(
            (
                "movement_primitives DMP open_loop",
                median_time(lambda: dmp.open_loop(), max(5, args.repeats // 10)),
                "peer",
            )
        )
        promp = ProMP(n_dims=N_DIMS, n_weights_per_dim=20)
        promp.imitate(np.repeat(t[None], len(Y), 0), Y)

        def promp_motion() -> None:
            c = promp.condition_position(start, t=0.0, t_max=t[-1])
            c = c.condition_position(goal, t=t[-1], t_max=t[-1])
            c.mean_trajectory(t)

        rows.append(
            (
                "movement_primitives ProMP condition+mean",
                median_time(promp_motion, max(5, args.repeats // 10)),
                "peer",
            )
        )

        def promp_var() -> None:
            c = promp.condition_position(start, t=0.0, t_max=t[-1])
            c = c.condition_position(goal, t=t[-1], t_max=t[-1])
            c.var_trajectory(t)

        rows.append(
            (
                "movement_primitives ProMP condition+var",
                median_time(promp_var, max(5, args.repeats // 10)),
                "peer",
            )
        )
    ref = rows[0][1]
    load_end = os.getloadavg()
    print(f"MotionBasis speed, {N_STEPS} steps x {N_DIMS} dims, median of repeated runs")
    print(
        "load average (1, 5, 15 min): "
        f"start {load_start[0]:.2f} {load_start[1]:.2f} {load_start[2]:.2f}, "
        f"end {load_end[0]:.2f} {load_end[1]:.2f} {load_end[2]:.2f} (2 cores)"
    )
    print(f"{'operation':45s} {'median':>12s} {'x pcaimit generate':>19s}  target")
    for name, sec, target in rows:
        shown = f"{sec * 1e6:10.1f} us" if sec < 1e-3 else f"{sec * 1e3:10.2f} ms"
        print(f"{name:45s} {shown:>12s} {sec / ref:19.1f}  {target}")
    print(f"numpy {np.__version__}, OpenBLAS threads limited to 1")


if __name__ == "__main__":
    main()

"""Speed of the evolution's objective and of a whole library evolution, numpy vs compiled kernels.

Part 1, one objective evaluation (``OffspringProblem.cost_and_gradient``: Eq. 3.4 and its
exact gradient at the start of the first generation's offspring of the case), split into
its parts: ``p(z)``, the IK, the inverse augmented Jacobian, the torque cost with its RNEA
gradient; the whole evaluation with the steps one by one (``fused=False``) and in one
compiled call (the default with numba, :mod:`pcaimit.evolution.offspring_kernels`); the
peak/mean wrist-speed guard. Median over offspring and repeats, both implementations
(``PCAIMIT_KERNELS=numpy`` / ``numba``) interleaved in one process.

Part 2, the library evolution of the case (``pcaimit.case_study.evolve_case``, as
``python -m pcaimit.case_study`` runs it), wall time per implementation, ``--runs``
alternating runs each; with ``--workers 2`` through a process pool (one BLAS thread per
worker) and, compiled, through a thread pool (as the command line's). Also checks that the
two implementations give the same final population (costs to 1e-9 relative) or says how
they differ.

    PYTHONPATH=. python benchmarks/bench_evolution.py [--case shelf] [--workers 1] [--runs 2]
"""

from __future__ import annotations

import argparse
import itertools
import os
import statistics
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from typing import Any

import numpy as np

from pcaimit.blas_threads import limit_worker_blas_threads
from pcaimit.case_study import bundled_demo_folder
from pcaimit.case_study.steps import evolve_case, set_up_case
from pcaimit.errors import UnreachableTargetError
from pcaimit.evolution import EvolutionConfig, Population, offspring_tasks
from pcaimit.evolution.offspring import _peak_mean, offspring_problem
from pcaimit.retargeting import retarget_folder
from pcaimit.robot import Arm
from pcaimit.robot.augmented_jacobian import inverse_augmented_jacobian
from pcaimit.workspace import load_workspace

IMPLEMENTATIONS = ("numpy", "numba")


def _median_ms(fn: Callable[[], Any], repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def objective_table(setup: Any, config: EvolutionConfig, arm: Arm, repeats: int) -> None:
    pop = Population(setup.primitives, (None,) * setup.condition_sets.n_reachable, 0)
    tasks = offspring_tasks(pop, setup.condition_sets, config, arm, setup.start)[0]
    problems = []
    for task in tasks:
        problem = offspring_problem(task, config, dt=setup.dt)
        z = np.zeros(problem.free.size)
        try:
            arm.ik(problem.trajectory(z), arm.rest_posture)
        except UnreachableTargetError:
            continue
        problems.append(problem)
        if len(problems) == 8:
            break
    dt = setup.dt
    rows: dict[str, dict[str, list[float]]] = {}
    for impl in IMPLEMENTATIONS * 2:  # interleaved: numpy, numba, numpy, numba
        os.environ["PCAIMIT_KERNELS"] = impl
        for problem in problems:
            z = np.zeros(problem.free.size)
            p = problem.trajectory(z)
            q = arm.ik(p, arm.rest_posture)
            parts = {
                "p(z) = p_base + B gamma": lambda problem=problem, z=z: problem.trajectory(z),
                "IK (Appendix B)": lambda p=p: arm.ik(p, arm.rest_posture),
                "inverse augmented Jacobian": lambda q=q: inverse_augmented_jacobian(arm, q),
                "torque cost + RNEA gradient": lambda q=q: arm.torque_cost_gradient(q, dt),
                "whole objective, steps one by one": lambda problem=problem, z=z: (
                    problem.cost_and_gradient(z, arm, dt, fused=False)
                ),
                "whole objective (cost_and_gradient)": lambda problem=problem, z=z: (
                    problem.cost_and_gradient(z, arm, dt)
                ),
                "peak/mean wrist speed guard": lambda p=p: _peak_mean(p, dt),
            }
            for name, fn in parts.items():
                rows.setdefault(name, {}).setdefault(impl, []).append(_median_ms(fn, repeats))
    os.environ.pop("PCAIMIT_KERNELS")
    print(
        f"\none objective evaluation, {len(problems)} offspring of generation 1, {repeats} repeats"
    )
    print(f"{'part':40s} {'numpy [ms]':>11s} {'numba [ms]':>11s} {'ratio':>7s}")
    for name, by_impl in rows.items():
        a, b = (statistics.median(by_impl[i]) for i in IMPLEMENTATIONS)
        print(f"{name:40s} {a:11.3f} {b:11.3f} {a / b:7.2f}")


def evolution_table(setup: Any, config: EvolutionConfig, arm: Arm, workers: int, runs: int) -> None:
    pools = ("processes", "threads") if workers > 1 else ("one process",)
    # not the numpy path in threads: it holds the GIL, so that is one process's time
    variants = [
        (impl, pool)
        for impl in IMPLEMENTATIONS
        for pool in pools
        if (impl, pool) != ("numpy", "threads")
    ]
    walls: dict[tuple[str, str], list[float]] = {v: [] for v in variants}
    finals: dict[tuple[str, str], np.ndarray] = {}
    for _ in range(runs):
        for impl, pool in variants:
            os.environ["PCAIMIT_KERNELS"] = impl  # inherited by the pool's processes
            t0 = time.perf_counter()
            if pool == "processes":
                with ProcessPoolExecutor(
                    max_workers=workers, initializer=limit_worker_blas_threads
                ) as processes:
                    res = evolve_case(setup, config, arm, map_fn=processes.map)
            elif pool == "threads":
                with ThreadPoolExecutor(max_workers=workers) as threads:
                    res = evolve_case(setup, config, arm, map_fn=threads.map)
            else:
                res = evolve_case(setup, config, arm)
            walls[impl, pool].append(time.perf_counter() - t0)
            finals[impl, pool] = np.array([p.cost for p in res.population.primitives])
    os.environ.pop("PCAIMIT_KERNELS")
    load = os.getloadavg()[0]
    print(
        f"\nlibrary evolution, case {setup.case}, {workers} worker(s), {runs} run(s) each, "
        f"load average {load:.2f} at the end"
    )
    print(
        "(the kernels are loaded in this process by part 1: the threads use them, forked\n"
        " processes inherit them; python -m pcaimit.case_study loads them while it retargets)"
    )
    print(f"{'implementation':16s} {'pool':12s} {'median [s]':>11s}  runs [s]")
    for impl, pool in variants:
        runs_s = ", ".join(f"{w:.2f}" for w in walls[impl, pool])
        print(f"{impl:16s} {pool:12s} {statistics.median(walls[impl, pool]):11.2f}  {runs_s}")
    for first, second in itertools.pairwise(variants):
        a, b = finals[first], finals[second]
        name = f"{first[0]} {first[1]} / {second[0]} {second[1]}"
        if a.shape != b.shape:
            print(f"final population, {name}: {len(a)} vs {len(b)} primitives")
        elif np.array_equal(a, b):
            print(f"final population, {name}: {len(a)} primitives, the same costs bit for bit")
        else:
            rel = float(np.max(np.abs(a - b) / np.abs(a)))
            print(
                f"final population, {name}: {len(a)} primitives in both, "
                f"largest relative cost difference {rel:.2e}"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--case", default="shelf")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--runs", type=int, default=1, help="evolutions per implementation")
    parser.add_argument("--repeats", type=int, default=20, help="repeats per objective part")
    parser.add_argument("--skip-evolution", action="store_true")
    args = parser.parse_args()
    arm = Arm.default()
    config = EvolutionConfig()
    demos = retarget_folder(bundled_demo_folder(args.case), arm)
    setup = set_up_case(args.case, load_workspace(args.case), demos, arm)
    print(f"load average {os.getloadavg()[0]:.2f} at the start")
    objective_table(setup, config, arm, args.repeats)
    if not args.skip_evolution:
        evolution_table(setup, config, arm, args.workers, args.runs)


if __name__ == "__main__":
    main()

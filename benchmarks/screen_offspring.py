"""Screening of the causes of jerky offspring on generation 1 (issue 15, part 2).

For the first generation's tasks of one case, prints per variant the median SPARC / speed
peaks of the start (z = 0) and of the optimised offspring, and the mean torque cost start ->
optimised. Variants are EvolutionConfig overrides (``--set``, as in bench_human_likeness).

    PYTHONPATH=. nice python benchmarks/screen_offspring.py --case table --set max_iterations=50
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from functools import partial

import numpy as np

from benchmarks.bench_human_likeness import parse_overrides
from pcaimit.case_study import bundled_demo_folder, common_start, demonstration_primitives
from pcaimit.evolution import EvolutionConfig, Population, evolve, make_offspring, offspring_tasks
from pcaimit.evolution.offspring import offspring_problem
from pcaimit.evolution.thesis_offspring import thesis_problem
from pcaimit.human_likeness import human_likeness
from pcaimit.retargeting import RetargetConfig, retarget_folder
from pcaimit.robot import Arm
from pcaimit.workspace import find_condition_sets, load_workspace


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--case", default="table")
    parser.add_argument(
        "--retarget-smoothing", type=float, default=None, help="RetargetConfig.smoothing [Hz]"
    )
    parser.add_argument("--set", action="append", default=[])
    parser.add_argument("--generation", type=int, default=1, help="screen this generation")
    args = parser.parse_args()
    config = EvolutionConfig(**parse_overrides(args.set))
    arm = Arm.default()
    rconfig = (
        None
        if args.retarget_smoothing is None
        else RetargetConfig(smoothing=args.retarget_smoothing)
    )
    demos = retarget_folder(bundled_demo_folder(args.case), arm, config=rconfig)
    prims = demonstration_primitives(demos, arm)
    dt = demos[0].dt
    cs = find_condition_sets(load_workspace(args.case), arm)
    pop = Population(prims, (None,) * cs.n_reachable, 0)
    if args.generation > 1:  # the database as the evolution left it before that generation
        before = replace(config, max_generations=args.generation - 1, stop_when_worse=False)
        with ProcessPoolExecutor(2) as pool:
            pop = evolve(
                prims, cs, before, arm, start=common_start(demos), dt=dt, map_fn=pool.map
            ).population
    tasks = offspring_tasks(pop, cs, config, arm, common_start(demos))[0]
    if config.method == "thesis":
        problems = [thesis_problem(t, config).problem for t in tasks]
    else:
        problems = [offspring_problem(t, config, dt=dt) for t in tasks]
    starts = np.stack(
        [
            pr.trajectory(np.zeros(pr.sigma.size) if pr.z_start is None else pr.z_start)
            for pr in problems
        ]
    )
    with ProcessPoolExecutor(2) as pool:
        res = list(pool.map(partial(make_offspring, config=config, arm=arm, dt=dt), tasks))
    ok = [r for r in res if r.primitive is not None]
    P = np.stack([r.primitive.p for r in ok])  # type: ignore[union-attr]
    s0 = human_likeness(starts, dt).summary()
    s1 = human_likeness(P, dt).summary()
    f0 = np.mean([r.initial_cost for r in ok])
    f1 = np.mean([r.primitive.cost for r in ok])  # type: ignore[union-attr]
    evals = np.mean([r.n_evaluations for r in ok])
    print(
        f"| {' '.join(args.set) or 'default'}, generation {args.generation} | {s0.sparc_median:.2f} / {s0.speed_peaks_median:g} / {s0.peak_mean_speed_median:.2f}"
        f" | {s1.sparc_median:.2f} / {s1.speed_peaks_median:g} | {s1.log_jerk_median:.1f} | "
        f"{s1.peak_mean_speed_median:.2f} | {f0:.1f} -> {f1:.1f} | {len(ok)}/{len(res)} | "
        f"{evals:.0f} | {sum(bool(r.fallback) for r in ok)} |"
    )


if __name__ == "__main__":
    main()

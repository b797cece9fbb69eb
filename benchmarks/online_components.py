"""Online generation with 3 vs 5 components vs the gaussian prior (issue 10, item 7).

Builds the table case's database with the library as it is (``pcaimit.case_study.run_case``:
retargeting of ``data/demos/table``, the evolution, the export), then exports the final
population and the generation-1 population into three databases each:

- ``ridge, 3 components`` (the thesis's online number, the default),
- ``ridge, 5 components`` (every stored component, what ``generate`` used before),
- ``gaussian prior`` (each cluster's gaussian trajectory prior, start/target/zero
  velocities exact),

and generates motions to the same 200 random reachable targets of the workspace
(``pcaimit.case_study.random_targets``, seed 0). Reported per database: motions
within the joint limits all along (feasible), the largest wrist error at the end over
feasible motions, the median torque cost (Eq. 3.4) over the targets feasible in all three
variants, the median generation time. The ``q_E`` of a target follows the evolution's rule
(1/d-weighted mean, snapped to a reachable value) in all variants; one more row shows 3
components with the rule used online before (1/d^2 weights, not snapped).

    PYTHONPATH=. python benchmarks/online_components.py [--max-generations 12] [--n 200]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numpy.typing import NDArray

from pcaimit.case_study import random_targets, run_case
from pcaimit.database import Cluster, MotionDatabase, OnlineSettings
from pcaimit.evolution import EvolutionConfig

VARIANTS = {
    "ridge, 3 components": OnlineSettings(n_components=3),
    "ridge, 5 components": OnlineSettings(n_components=5),
    "gaussian prior": OnlineSettings(prior="gaussian"),
}


class OldRuleDatabase(MotionDatabase):
    """The online ``q_E`` rule before issue 10: 1/d^2 weights, not snapped (for comparison)."""

    def _q_E(self, cluster: Cluster, xyz: NDArray[np.float64]) -> float:
        d = np.linalg.norm(cluster.targets[:, :3] - xyz, axis=1)
        if np.any(d < 1e-9):
            return float(cluster.targets[int(np.argmin(d)), 3])
        w = 1.0 / d**2
        q = cluster.targets[:, 3]
        return float(np.arctan2(w @ np.sin(q), w @ np.cos(q)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--max-generations", type=int, default=12)
    parser.add_argument("--n", type=int, default=200)
    args = parser.parse_args()
    t0 = time.perf_counter()
    result = run_case("table", config=EvolutionConfig(max_generations=args.max_generations))
    print(
        f"table case evolved in {time.perf_counter() - t0:.0f} s: "
        f"{len(result.evolution.history) - 1} generations, stop: {result.evolution.stop_reason}"
    )
    targets = random_targets(result, args.n, np.random.default_rng(0))
    db = result.database
    history = result.evolution.history
    populations = {
        "final": result.evolution.population,
        "generation 1": history[min(1, len(history) - 1)],
    }
    print(
        f"{'database':14s} {'variant':22s} {'feasible':>9s} {'max end err [mm]':>17s} "
        f"{'median torque':>14s} {'median [ms]':>12s}"
    )
    for pop_name, population in populations.items():
        P = np.stack([p.p for p in population.primitives])
        motions = {}
        times = {}
        for name, settings in VARIANTS.items():
            dbv = MotionDatabase.from_primitives(
                P, result.workspace, start=db.start, dt=db.dt, arm=db.arm, online=settings
            )
            motions[name] = [dbv.generate(x) for x in targets]
            tt = []
            for x in targets[:50]:
                t1 = time.perf_counter()
                dbv.generate(x, with_cost=False)
                tt.append(time.perf_counter() - t1)
            times[name] = float(np.median(tt))
        all_ok = np.array(
            [all(motions[n][i].feasible for n in VARIANTS) for i in range(len(targets))]
        )
        for name in VARIANTS:
            ms = motions[name]
            ok = [m.feasible for m in ms]
            err = max(
                (
                    float(np.linalg.norm(db.arm.augmented(m.q[-1])[:3] - x))
                    for m, x in zip(ms, targets, strict=True)
                    if m.feasible
                ),
                default=float("nan"),
            )
            torque = (
                float(np.median([m.torque_cost for m, k in zip(ms, all_ok, strict=True) if k]))
                if all_ok.any()
                else float("nan")
            )
            print(
                f"{pop_name:14s} {name:22s} {sum(ok):5d}/{len(ms):<3d} {1e3 * err:17.2e} "
                f"{torque:14.2f} {1e3 * times[name]:12.2f}"
            )
        print(f"{'':14s} (torque over the {int(all_ok.sum())} targets feasible in all three)")
        old = OldRuleDatabase.from_primitives(
            P,
            result.workspace,
            start=db.start,
            dt=db.dt,
            arm=db.arm,
            online=VARIANTS["ridge, 3 components"],
        )
        ms = [old.generate(x) for x in targets]
        ok = [m.feasible for m in ms]
        torque = float(np.median([m.torque_cost for m in ms if m.feasible]))
        new = [m.torque_cost for m in motions["ridge, 3 components"] if m.feasible]
        print(
            f"{pop_name:14s} {'3 comp., old q_E rule':22s} {sum(ok):5d}/{len(ms):<3d} "
            f"(1/d^2, not snapped; median torque over its own feasible {torque:.2f}, "
            f"new rule {float(np.median(new)):.2f})"
        )


if __name__ == "__main__":
    main()

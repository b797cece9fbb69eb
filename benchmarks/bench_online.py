"""Online generation speed (issue 5, point 4): target -> joint trajectory, median of many targets.

Uses ``runs/<case>/database.npz`` if it exists (``python -m pcaimit.case_study`` or
``pcaimit run`` write it), otherwise exports one from the table demonstrations without
evolution. Prints a table: reconstruction of ``p(t)`` only, target to joint trajectory
(region lookup, ``q_E`` choice, Eq. 2.10-2.12, IK), the same with the torque cost of
Eq. 3.4, a re-plan, and side by side in the same process a ProMP of ``movement_primitives``
conditioned on start and goal (reconstruction of ``p(t)`` only, the peer of the first row).
The thesis reports 10 ms in MATLAB for one motion.

    python benchmarks/bench_online.py [--case table] [--repeats 300]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from pcaimit.case_study import bundled_demo_folder, common_start
from pcaimit.database import MotionDatabase
from pcaimit.retargeting import retarget_folder
from pcaimit.robot import Arm
from pcaimit.workspace import load_workspace


def load_or_build(case: str, arm: Arm) -> MotionDatabase:
    path = Path("runs") / case / "database.npz"
    if path.is_file():
        print(f"database: {path}")
        return MotionDatabase.load(path, arm)
    print("database: demonstrations only (no runs/<case>/database.npz yet)")
    demos = retarget_folder(bundled_demo_folder(case), arm)
    P = np.stack([d.p for d in demos])
    return MotionDatabase.from_primitives(
        P, load_workspace(case), start=common_start(demos), dt=demos[0].dt, arm=arm
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--case", default="table")
    parser.add_argument("--repeats", type=int, default=300)
    args = parser.parse_args()
    arm = Arm.default()
    db = load_or_build(args.case, arm)
    rng = np.random.default_rng(0)
    targets = []
    while len(targets) < args.repeats:
        c = db.clusters[int(rng.integers(len(db.clusters)))]
        x = c.targets[int(rng.integers(len(c.targets))), :3] + rng.normal(0, 0.02, 3)
        if db.workspace.contains(x) and db.generate(x, with_cost=False).feasible:
            targets.append(x)

    def median_over_targets(fn) -> float:
        fn(targets[0])
        times = []
        for x in targets:
            t0 = time.perf_counter()
            fn(x)
            times.append(time.perf_counter() - t0)
        return statistics.median(times)

    def p_only(x) -> None:
        cluster = db.cluster_for(x).cluster
        cluster.basis.generate(db.start, np.append(x, cluster.targets[0, 3]))

    rows = [
        ("p(t) only: region, Eq. 2.10-2.12", median_over_targets(p_only)),
        (
            "target -> joint trajectory (IK)",
            median_over_targets(lambda x: db.generate(x, with_cost=False)),
        ),
        ("target -> joints + torque cost", median_over_targets(lambda x: db.generate(x))),
    ]
    base = db.generate(targets[0])
    rows.append(
        (
            "replan at 1.5 s to a new target",
            median_over_targets(lambda x: db.replan(base, 1.5, x, with_cost=False)),
        )
    )
    try:
        from movement_primitives.promp import ProMP
    except ImportError:
        print("movement_primitives not installed: the ProMP row is skipped")
    else:
        c = db.clusters[0]
        Y = np.stack([c.basis.mean + 0.01 * rng.normal(size=c.basis.mean.shape) for _ in range(8)])
        t = c.basis.t
        promp = ProMP(n_dims=4, n_weights_per_dim=20)
        promp.imitate(np.repeat(t[None], len(Y), 0), Y)

        def promp_p(x) -> None:
            cond = promp.condition_position(db.start, t=0.0, t_max=t[-1])
            cond = cond.condition_position(np.append(x, 0.0), t=t[-1], t_max=t[-1])
            cond.mean_trajectory(t)

        rows.append(("peer: ProMP condition + mean (p(t) only)", median_over_targets(promp_p)))
    ref = rows[1][1]
    print(
        f"online generation, case {args.case}, {db.n_steps} steps, median over {len(targets)} targets"
    )
    print(f"{'operation':44s} {'median [ms]':>12s} {'/ target->joints':>17s}  target")
    for name, sec in rows:
        goal = "<= 1 ms (thesis: 10 ms)" if name.startswith("target -> joint trajectory") else ""
        print(f"{name:44s} {sec * 1e3:12.3f} {sec / ref:17.2f}  {goal}")


if __name__ == "__main__":
    main()

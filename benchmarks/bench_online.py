"""Online generation speed (issues 5 and 11): target -> joint trajectory, median of many targets.

Uses ``runs/<case>/database.npz`` if it exists (``python -m pcaimit.case_study`` or
``pcaimit run`` write it), otherwise exports one from the table demonstrations without
evolution. Prints a table: reconstruction of ``p(t)`` only, target to joint trajectory
(region lookup, ``q_E`` choice, Eq. 2.10-2.12, IK), the same with the torque cost of
Eq. 3.4, a re-plan, and side by side in the same process a ProMP of ``movement_primitives``
conditioned on start and goal (reconstruction of ``p(t)`` only, the peer of the first row).
The rows that run the IK (and the torque cost) are measured twice, with the numpy path
(``PCAIMIT_KERNELS=numpy``) and with the compiled kernels (``numba``, the default),
interleaved; target to joints also a third time, as the same steps in separate numpy calls
with only the IK compiled (the hot path before ``pcaimit.database.online_kernel``); each number is the median over ``--runs`` runs of the median over the targets.
The thesis reports 10 ms in MATLAB for one motion.

    python benchmarks/bench_online.py [--case table] [--repeats 300] [--runs 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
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


_FIRST_CALL = """
import time
import numpy as np
from pcaimit.robot import Arm
arm = Arm.default()
p = arm.augmented(np.tile(arm.rest_posture, (201, 1)))
t0 = time.perf_counter()
arm.ik(p)
t1 = time.perf_counter()
arm.ik(p)
print(t1 - t0, time.perf_counter() - t1)
"""


def first_call(kernels: str) -> tuple[float, float]:
    """First and second ``Arm.ik`` of a 201-step trajectory in a fresh process [s]
    (numba: import of numba and loading of its on-disk cache, or compiling)."""
    env = {**os.environ, "PCAIMIT_KERNELS": kernels}
    out = subprocess.run(
        [sys.executable, "-c", _FIRST_CALL], env=env, capture_output=True, text=True, check=True
    )
    first, second = (float(x) for x in out.stdout.split())
    return first, second


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--case", default="table")
    parser.add_argument("--repeats", type=int, default=300)
    parser.add_argument("--runs", type=int, default=3, help="runs over the targets per row")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} at the start")
    arm = Arm.default()
    db = load_or_build(args.case, arm)
    rng = np.random.default_rng(0)
    targets = []
    while len(targets) < args.repeats:
        c = db.clusters[int(rng.integers(len(db.clusters)))]
        x = c.targets[int(rng.integers(len(c.targets))), :3] + rng.normal(0, 0.02, 3)
        if db.workspace.contains(x) and db.generate(x, with_cost=False).feasible:
            targets.append(x)

    def median_over_targets(fn, kernels: str = "numba") -> float:
        os.environ["PCAIMIT_KERNELS"] = kernels
        fn(targets[0])
        per_run = []
        for _ in range(args.runs):
            times = []
            for x in targets:
                t0 = time.perf_counter()
                fn(x)
                times.append(time.perf_counter() - t0)
            per_run.append(statistics.median(times))
        os.environ.pop("PCAIMIT_KERNELS")
        return statistics.median(per_run)

    def p_only(x) -> None:
        cluster = db.cluster_for(x).cluster
        cluster.basis.generate(db.start, np.append(x, cluster.targets[0, 3]))

    def step_by_step(x) -> None:
        # the steps of the ridge hot path as separate numpy calls with the compiled IK, as
        # generate ran them before pcaimit.database.online_kernel did them in one call
        cluster, outside = db._cluster_for(x, False)
        d = np.zeros((4, 4))
        d[0], d[1, :3], d[1, 3] = db.start, x, db._q_E(cluster, x)
        db._motion(db._trajectory(cluster, d), cluster.region, outside, False)

    base = db.generate(targets[0])
    timed = {
        "target -> joint trajectory (IK)": lambda x: db.generate(x, with_cost=False),
        "target -> joints + torque cost": lambda x: db.generate(x),
        "replan at 1.5 s to a new target": lambda x: db.replan(base, 1.5, x, with_cost=False),
    }
    rows = [("p(t) only: region, Eq. 2.10-2.12", median_over_targets(p_only))]
    for name, fn in timed.items():
        old = median_over_targets(fn, "numpy")
        new = median_over_targets(fn, "numba")
        rows += [(f"{name}, numpy path", old), (f"{name}, compiled", new)]
        if name.startswith("target -> joint trajectory"):
            steps = median_over_targets(step_by_step, "numba")
            rows.append((f"{name}, step by step, compiled IK", steps))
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
    ref = rows[2][1]  # target -> joint trajectory, compiled
    print(
        f"online generation, case {args.case}, {db.n_steps} steps, median over "
        f"{len(targets)} targets, median of {args.runs} runs"
    )
    print(f"{'operation':56s} {'median [ms]':>12s} {'/ target->joints':>17s}  target")
    for name, sec in rows:
        goal = "<= 0.3 ms (thesis: 10 ms)" if name.startswith("target -> joint trajectory") else ""
        print(f"{name:56s} {sec * 1e3:12.3f} {sec / ref:17.2f}  {goal}")
    print("\nfirst Arm.ik in a fresh process (median of 3)")
    for kernels in ("numpy", "numba"):
        runs = [first_call(kernels) for _ in range(3)]
        first = statistics.median(r[0] for r in runs)
        second = statistics.median(r[1] for r in runs)
        print(f"{kernels:6s} first call {first * 1e3:9.1f} ms, second {second * 1e3:7.3f} ms")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()

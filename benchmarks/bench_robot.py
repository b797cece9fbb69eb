"""Speed of the robot arm on one 201-step trajectory (4 s at 50 Hz, as in the case studies).

Run: ``.venv/bin/python benchmarks/bench_robot.py [--repeats 50]``

Prints the median (and minimum) wall time of repeated runs for ``Arm.ik``, ``Arm.torque_cost`` (with and
without gradient) and, side by side, raw Pinocchio loops over the same 201 samples (the
floor any Python wrapper around Pinocchio pays). Targets (issue 3): ik <= 1 ms,
torque_cost <= 1 ms, with gradient <= 3 ms.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from pcaimit.derivative import derivative, second_derivative
from pcaimit.robot import Arm

N_STEPS, DT = 201, 0.02


def time_ms(fn: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Median and minimum wall time in [ms] of ``repeats`` runs after one warm-up run."""
    fn()  # warm-up (caches, first-call allocations)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times)), 1e3 * float(np.min(times))


def reaching_trajectory(arm: Arm) -> np.ndarray:
    t = np.linspace(0.0, 1.0, N_STEPS)[:, None]
    goal = np.array([-1.2, -0.3, 0.4, -1.3, 0.0, 0.0, 0.0])
    s = 3 * t**2 - 2 * t**3  # rest to goal, zero velocity at both ends
    return arm.rest_posture + s * (goal - arm.rest_posture)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()
    arm = Arm.default()
    q = reaching_trajectory(arm)
    p = arm.augmented(q)
    model, data = arm.model, arm.model.createData()
    v, a = derivative(q, DT, axis=0), second_derivative(q, DT, axis=0)
    wrist = model.getFrameId("wrist")

    def pin_rnea() -> None:
        for t in range(N_STEPS):
            pin.rnea(model, data, q[t], v[t], a[t])

    def pin_rnea_derivatives() -> None:
        for t in range(N_STEPS):
            pin.computeRNEADerivatives(model, data, q[t], v[t], a[t])

    def pin_fk() -> None:
        for t in range(N_STEPS):
            pin.forwardKinematics(model, data, q[t])
            pin.updateFramePlacements(model, data)
            _ = data.oMf[wrist].translation

    rows = [
        ("Arm.ik (201 steps)", lambda: arm.ik(p), 1.0),
        ("Arm.augmented (201 steps)", lambda: arm.augmented(q), None),
        ("Arm.torques (201 steps)", lambda: arm.torques(q, DT), None),
        ("Arm.torque_cost (201 steps)", lambda: arm.torque_cost(q, DT), 1.0),
        ("Arm.torque_cost_gradient (201 steps)", lambda: arm.torque_cost_gradient(q, DT), 3.0),
        ("pin.rnea python loop (reference)", pin_rnea, None),
        ("pin.computeRNEADerivatives loop (reference)", pin_rnea_derivatives, None),
        ("pin FK + frame placements loop (reference)", pin_fk, None),
    ]
    load = os.getloadavg()
    print(f"median of {args.repeats} runs; load average {load[0]:.2f} on {os.cpu_count()} CPUs")
    print(f"{'operation':46s} {'median [ms]':>12s} {'min [ms]':>9s} {'target [ms]':>12s}  status")
    for name, fn, target in rows:
        ms, best = time_ms(fn, args.repeats)
        if target is None:
            print(f"{name:46s} {ms:12.3f} {best:9.3f} {'-':>12s}")
        else:
            status = "ok" if ms <= target else "SLOW"
            print(f"{name:46s} {ms:12.3f} {best:9.3f} {target:12.1f}  {status}")


if __name__ == "__main__":
    main()

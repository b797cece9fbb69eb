"""Speed of the robot arm on one 201-step trajectory (4 s at 50 Hz, as in the case studies).

Run: ``.venv/bin/python benchmarks/bench_robot.py [--repeats 50]``

Prints the median (and minimum) wall time of repeated runs for ``Arm.ik``, ``Arm.torque_cost`` (with and
without gradient) and, side by side, raw Pinocchio loops over the same 201 samples (the
floor any Python wrapper around Pinocchio pays). Targets (issue 3): ik <= 1 ms,
torque_cost <= 1 ms, with gradient <= 3 ms.

Then the IK of every kind of arm (issue 13): the bundled HRP-2-like and Panda-like arms
(closed form, Appendix B) and an offset-shoulder variant of the Panda-like arm (joint 2
moved 0.069 m off joint 1's axis, as on Baxter/Sawyer-type arms; numeric IK), each on
a 201-step reach from the rest posture (target <= 5 ms) and on random postures within
the limits (round trip within 1e-4 m and 1e-3 rad on >= 95 %, three seeds of 300),
beside a plain Pinocchio damped-least-squares loop on the wrist position only (3 of the
4 coordinates, frame by frame, warm-started: the peer a Python CLIK would be).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

from pcaimit.derivative import derivative, second_derivative
from pcaimit.robot import Arm
from pcaimit.robot.bundled_arms import bundled_arm

OFFSET = 0.069  # [m], joint 2 off joint 1's axis in the offset-shoulder variant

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
    ik_table(args.repeats)


def offset_shoulder_arm(folder: Path) -> Arm:
    """The Panda-like arm with joint 2 moved ``OFFSET`` along joint 1's x axis."""
    entry = bundled_arm("panda")
    old = '<origin xyz="0 0 0" rpy="-1.5707963268 0 0"/>'
    path = folder / "offset_arm.urdf"
    text = entry.path.read_text()
    path.write_text(text.replace(old, f'<origin xyz="{OFFSET} 0 0" rpy="-1.5707963268 0 0"/>', 1))
    return Arm.from_urdf(
        path,
        joints=entry.joints,
        shoulder="shoulder",
        elbow="elbow",
        wrist="wrist",
        thumb="thumb",
        pinky="pinky",
        rest_posture=entry.rest_posture,
    )


def reach_of(arm: Arm) -> np.ndarray:
    """A 201-step reach from the rest posture: shoulder flexion forward, elbow bending."""
    t = np.linspace(0.0, 1.0, N_STEPS)[:, None]
    s = 3 * t**2 - 2 * t**3
    goal = np.array(arm.rest_posture)
    hrp2 = arm.name == "hrp2_right_arm"
    goal[:4] += [-1.2, -0.3, 0.4, -1.0] if hrp2 else [-0.9, -0.37, 0.0, -0.6]
    goal = np.clip(goal, arm.lower, arm.upper)
    return arm.augmented(arm.rest_posture + s * (goal - arm.rest_posture))


def round_trip_rate(arm: Arm, seed: int, n: int = 300) -> float:
    """Share of random postures (first four joints uniform in the limits) whose augmented
    position ``ik`` recovers within 1e-4 m and 1e-3 rad."""
    rng = np.random.default_rng(seed)
    q = np.empty((n, 7))
    q[:, :4] = rng.uniform(arm.lower[:4], arm.upper[:4], size=(n, 4))
    q[:, 4:] = arm.rest_posture[4:]
    p = arm.augmented(q)
    ok = arm.reachable(p, continuous=False)
    back = arm.augmented(arm.ik(p[ok], continuous=False))
    err_x = np.linalg.norm(back[:, :3] - p[ok, :3], axis=1)
    err_a = np.abs(np.angle(np.exp(1j * (back[:, 3] - p[ok, 3]))))
    return float(np.sum((err_x <= 1e-4) & (err_a <= 1e-3)) / n)


def pinocchio_dls_loop(arm: Arm, p: np.ndarray) -> Callable[[], object]:
    """Frame-by-frame DLS on the wrist position with Pinocchio (the peer; no q_E row)."""
    model, data = arm.model, arm.model.createData()
    fid = arm.frame_id("wrist")
    pin.framesForwardKinematics(model, data, np.zeros(7))
    origin = np.array(data.oMf[arm.frame_id("shoulder")].translation)  # arm base origin

    def run() -> None:
        q = np.array(arm.rest_posture)
        for target in p[:, :3] + origin:
            for _ in range(10):
                pin.framesForwardKinematics(model, data, q)
                err = target - data.oMf[fid].translation
                if np.abs(err).max() < 1e-10:
                    break
                J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3, :4]
                q[:4] += J.T @ np.linalg.solve(J @ J.T + 1e-8 * np.eye(3), err)

    return run


def ik_table(repeats: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        arms = {
            "hrp2 (closed form)": Arm.bundled("hrp2"),
            "panda (closed form)": Arm.bundled("panda"),
            f"panda, shoulder offset {OFFSET} m (numeric)": offset_shoulder_arm(Path(tmp)),
        }
        print()
        print(f"IK per 201-step reach and round trips on random postures (median of {repeats})")
        print(
            f"{'arm':42s} {'ik [ms]':>8s} {'pin DLS loop [ms]':>18s} {'round trip ok (3 seeds)':>24s}"
        )
        for name, arm in arms.items():
            p = reach_of(arm)
            ms, _ = time_ms(lambda arm=arm, p=p: arm.ik(p), repeats)
            peer, _ = time_ms(pinocchio_dls_loop(arm, p), max(3, repeats // 10))
            rates = ", ".join(f"{100 * round_trip_rate(arm, seed):.1f} %" for seed in (1, 2, 3))
            status = "ok" if ms <= 5.0 else "SLOW"
            print(f"{name:42s} {ms:8.2f} {peer:18.2f} {rates:>24s}  {status}")


if __name__ == "__main__":
    main()

"""Quality and speed of retargeting (Section 3.1, Appendix A Eq. A.1-A.4).

Prints, for the 37 bundled (synthetic) demonstrations, the residuals of the per-frame
optimisation against the scaled model (mean and max over the frames of each case: wrist,
thumb, pinky position errors in mm, elbow-direction error in deg), the retargeting speed
in frames/s (median of several runs of the whole ``retarget`` call: gap filling,
smoothing, scaled model, optimisation, time normalisation), and the residuals on the real
lab C3D in the folder named by ``PCAIMIT_MOCAP_FIXTURES`` (skipped when unset).

Targets (issue 4): mean wrist error <= 5 mm; >= 1000 frames/s on the 2-core machine.

    .venv/bin/python benchmarks/bench_retargeting.py [--repeats 5] [--gcv]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from pcaimit.mocap import PYOMECA_MARKER_MAP, read_markers
from pcaimit.retargeting import RetargetConfig, RetargetedDemo, base_from_lab_axes, retarget
from pcaimit.robot import Arm

REPO = Path(__file__).resolve().parents[1]
DEMOS = REPO / "data" / "demos"
LAB_C3D = Path(os.environ.get("PCAIMIT_MOCAP_FIXTURES", "/nonexistent")) / "markers_analogs.c3d"


def _row(name: str, demos: list[RetargetedDemo]) -> str:
    r = [d.residuals for d in demos]
    cells = [name, str(len(demos)), str(sum(x.wrist.size for x in r))]
    for key, unit in (("wrist", 1e3), ("thumb", 1e3), ("pinky", 1e3)):
        v = np.concatenate([getattr(x, key) for x in r]) * unit
        cells.append(f"{v.mean():7.3f} / {v.max():7.3f}")
    e = np.rad2deg(np.concatenate([x.elbow for x in r]))
    cells.append(f"{e.mean():6.3f} / {e.max():6.3f}")
    its = np.concatenate([x.iterations for x in r])
    cells.append(f"{its.mean():4.2f} / {its.max():3d}")
    return " | ".join(cells)


HEADER = (
    "case | demos | frames | wrist mm mean / max | thumb mm mean / max | "
    "pinky mm mean / max | elbow deg mean / max | LM iterations mean / max"
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="timing runs (median)")
    parser.add_argument("--gcv", action="store_true", help="also time GCV smoothing (slow)")
    args = parser.parse_args()
    arm = Arm.default()
    recordings = {
        case: [read_markers(p) for p in sorted((DEMOS / case).glob("*.c3d"))]
        for case in ("table", "shelf")
    }
    configs = {
        "default (6 Hz spline, hand width own ratio)": RetargetConfig(),
        "hand scaled by the hand-length ratio only": RetargetConfig(scale_hand_width=False),
        "no smoothing": RetargetConfig(smoothing=None),
    }
    print(f"load average {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} CPUs")
    for label, config in configs.items():
        print(f"\n## residuals after scaling, config: {label}\n")
        print(HEADER)
        results = {
            case: [retarget(m, arm, config=config) for m in recs]
            for case, recs in recordings.items()
        }
        for case, demos in results.items():
            print(_row(case, demos))
        print(_row("all", results["table"] + results["shelf"]))

    print("\n## speed (whole retarget call, all 37 demos per run)\n")
    print("config | frames | median s | frames/s (median of runs) | min-max frames/s")
    all_recs = recordings["table"] + recordings["shelf"]
    n_frames = sum(m.n_frames for m in all_recs)
    timed = [("default", RetargetConfig()), ("no smoothing", RetargetConfig(smoothing=None))]
    if args.gcv:
        timed.append(("GCV smoothing", RetargetConfig(smoothing="gcv")))
    for label, config in timed:
        repeats = 1 if config.smoothing == "gcv" else args.repeats
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            for m in all_recs:
                retarget(m, arm, config=config)
            times.append(time.perf_counter() - t0)
        med = float(np.median(times))
        print(
            f"{label} | {n_frames} | {med:.3f} | {n_frames / med:8.0f} | "
            f"{n_frames / max(times):.0f}-{n_frames / min(times):.0f}"
        )

    print("\n## real lab recording (pyomeca markers_analogs.c3d, 100 Hz)\n")
    if not LAB_C3D.is_file():
        print(f"skipped: {LAB_C3D} is absent")
        return
    rec = read_markers(LAB_C3D)
    forward = np.nanmean(rec.marker("Daphnee:STER") - rec.marker("Daphnee:T1"), axis=0)
    print(HEADER)
    for label, rot in (
        ("lab axes as is", None),
        ("trunk-aligned (STER - T1 forward)", base_from_lab_axes(forward)),
    ):
        config = RetargetConfig(max_gap=14, base_from_lab=rot)
        t0 = time.perf_counter()
        demo = retarget(rec, arm, marker_map=PYOMECA_MARKER_MAP, config=config)
        elapsed = time.perf_counter() - t0
        print(_row(label, [demo]) + f"  ({rec.n_frames / elapsed:.0f} frames/s)")
    factors = ", ".join(f"{k} {v:.3f}" for k, v in demo.scale_factors.items())
    print(f"\nscale factors robot/human: {factors}")
    print(
        "human lengths [m]: "
        + ", ".join(f"{k} {getattr(demo.scale.human, k):.4f}" for k in demo.scale_factors)
    )


if __name__ == "__main__":
    main()

"""Human-likeness of the evolved database (issue 15): demos, offspring per generation, online.

Library run of one case: retarget ``data/demos/<case>``, evolve (two worker processes),
export the clustered database and generate motions to 200 random targets (the online
check's targets). Prints one table: the demonstrations, the offspring of each generation
(median SPARC, speed peaks, peak/mean speed, log dimensionless jerk, peak speed, RMS to the
nearest demonstration; mean torque cost; database ``torque_avg``) and the online motions,
with the acceptance test of the issue's "Done when" on the last lines.

    nice python benchmarks/bench_human_likeness.py --case table
    nice python benchmarks/bench_human_likeness.py --case shelf --set method=thesis
    nice python benchmarks/bench_human_likeness.py --case table --set max_iterations=50

``--set name=value`` overrides an :class:`~pcaimit.evolution.EvolutionConfig` field
(repeatable; tuples as ``0.05,0.05,0.01,0.01``).
"""

from __future__ import annotations

import argparse
import ast
import itertools
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from pcaimit.case_study import bundled_demo_folder, common_start, demonstration_primitives
from pcaimit.database import MotionDatabase
from pcaimit.database.online_settings import OnlineSettings
from pcaimit.evolution import EvolutionConfig, GenerationReport, Population, evolve
from pcaimit.human_likeness import HumanLikenessSummary, human_likeness, wrist_speed
from pcaimit.human_likeness_figure import human_likeness_figure
from pcaimit.retargeting import RetargetConfig, retarget_folder
from pcaimit.robot import Arm
from pcaimit.workspace import find_condition_sets, load_workspace


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``name=value`` pairs into EvolutionConfig keyword arguments."""
    names = {f.name for f in fields(EvolutionConfig)}
    out: dict[str, Any] = {}
    for item in items:
        key, _, raw = item.partition("=")
        if key not in names:
            raise SystemExit(f"--set {key}: not an EvolutionConfig field ({sorted(names)})")
        try:
            value = ast.literal_eval(raw)
        except (ValueError, SyntaxError):
            value = raw
        out[key] = tuple(value) if isinstance(value, list) else value
    return out


def random_targets(workspace: Any, arm: Arm, n: int, seed: int = 0) -> np.ndarray:
    """The online check's targets (pcaimit.case_study_report.random_targets, same rng use)."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(workspace.lower), np.asarray(workspace.upper)
    r_max = arm.reach[1] - 0.02
    out: list[np.ndarray] = []
    while len(out) < n:
        p = lo + (hi - lo) * rng.random(3)
        if np.linalg.norm(p) < r_max:
            out.append(p)
    return np.array(out)


def row(name: str, s: HumanLikenessSummary, torque: float, extra: str = "") -> str:
    return (
        f"| {name} | {s.n} | {s.sparc_median:.2f} | {s.speed_peaks_median:g} | "
        f"{s.peak_mean_speed_median:.2f} | {s.log_jerk_median:.1f} | {s.peak_speed_median:.3f} | "
        f"{s.rms_to_demo_median * 100:.1f} | {torque:.1f} | {extra} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--case", default="table", choices=["table", "shelf"])
    parser.add_argument(
        "--retarget-smoothing", type=float, default=None, help="RetargetConfig.smoothing [Hz]"
    )
    parser.add_argument("--set", action="append", default=[], help="EvolutionConfig name=value")
    parser.add_argument("--targets", type=int, default=200)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--figure", type=Path, default=None, help="write the figure (PNG) here")
    parser.add_argument("--online-lam", type=float, default=1e-2, help="lam of Eq. 2.10 online")
    parser.add_argument("--online-components", type=int, default=3, help="components online")
    parser.add_argument(
        "--online-cutoff",
        type=float,
        default=None,
        help="low-pass of the stored components [Hz] (MotionDatabase.from_primitives); "
        "default none",
    )
    parser.add_argument(
        "--online-stored", type=int, default=5, help="components stored per cluster"
    )
    args = parser.parse_args()
    config = EvolutionConfig(**parse_overrides(args.set))
    arm = Arm.default()
    t0 = time.perf_counter()
    rconfig = (
        None
        if args.retarget_smoothing is None
        else RetargetConfig(smoothing=args.retarget_smoothing)
    )
    demos = retarget_folder(bundled_demo_folder(args.case), arm, config=rconfig)
    prims = demonstration_primitives(demos, arm)
    dt = demos[0].dt
    D = np.stack([d.p for d in prims])
    workspace = load_workspace(args.case)
    cs = find_condition_sets(workspace, arm)
    start = common_start(demos)
    t1 = time.perf_counter()
    lines: list[str] = []
    summaries: list[HumanLikenessSummary] = []

    def on_generation(*args_: Any) -> None:
        # (population, report) today; (report, population) after the lead's evolve rework
        pop = next(a for a in args_ if isinstance(a, Population))
        rep = next(a for a in args_ if isinstance(a, GenerationReport))
        new = [s for s in pop.slots if s is not None and s.generation == rep.generation]
        P = np.stack([s.p for s in new]) if new else np.zeros((0, D.shape[1], 4))
        s = human_likeness(P, dt, demonstrations=D).summary()
        summaries.append(s)
        torque = float(np.mean([s_.cost for s_ in new])) if new else float("nan")
        extra = f"torque_avg {rep.torque_avg:.2f}, tried {rep.tried}, accepted {rep.accepted}"
        fallback = getattr(rep, "n_fallback", None)
        if fallback is not None:
            extra += f", fallback {fallback}"
        lines.append(row(f"offspring kept, generation {rep.generation}", s, torque, extra))
        print(lines[-1], flush=True)

    print(
        f"case {args.case}, config {config.to_dict()}, online: lam {args.online_lam}, "
        f"{args.online_components} of {args.online_stored} stored components, "
        f"low-pass {args.online_cutoff or 'none'}"
    )
    print(
        "| motions | n | SPARC | speed peaks | peak/mean speed | log dimensionless jerk | "
        "peak speed [m/s] | RMS to nearest demo [cm] | torque cost (mean) | notes |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    demo_s = human_likeness(D, dt, demonstrations=D).summary()
    demo_torque = float(np.mean([p.cost for p in prims]))
    print(row("retargeted demonstrations", demo_s, demo_torque), flush=True)
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            result = evolve(
                prims, cs, config, arm, start=start, dt=dt, map_fn=pool.map,
                on_generation=on_generation,
            )  # fmt: skip
    else:
        result = evolve(prims, cs, config, arm, start=start, dt=dt, on_generation=on_generation)
    t2 = time.perf_counter()
    final = np.stack([p.p for p in result.population.primitives])
    cutoff = args.online_cutoff
    db = MotionDatabase.from_primitives(
        final,
        workspace,
        start=start,
        dt=dt,
        arm=arm,
        n_stored=args.online_stored,
        online=OnlineSettings(n_components=args.online_components, lam=args.online_lam),
        component_cutoff=cutoff or None,
    )
    targets = random_targets(workspace, arm, args.targets)
    motions = [db.generate(x) for x in targets]
    ok = [m for m in motions if m.feasible]
    on = human_likeness(np.stack([m.p for m in ok]), dt, demonstrations=D).summary()
    on_torque = float(np.mean([m.torque_cost for m in ok]))
    on_torque_median = float(np.median([m.torque_cost for m in ok]))
    # the "speed spike a few frames before the end": median over the motions of the
    # largest speed in the last 10 frames (0.2 s) relative to the motion's peak speed
    v_on = wrist_speed(np.stack([m.p for m in ok]), dt)
    end_spike = float(np.median(v_on[:, -10:].max(axis=1) / v_on.max(axis=1)))
    t3 = time.perf_counter()
    print(
        row(
            "online motions, final database",
            on,
            on_torque,
            f"feasible {len(ok)}/{len(motions)}, torque median {on_torque_median:.1f}, "
            f"end spike {end_spike:.2f}",
        )
    )
    curve = [p.average_cost for p in result.history]
    falls = all(b < a for a, b in itertools.pairwise(curve))
    filled = sum(s is not None for s in result.population.slots)
    print()
    print(
        f"generations {len(result.reports)} ({result.stop_reason}); conditions reached "
        f"{filled}/{cs.n_reachable}; clusters {len(db.clusters)}; primitives "
        f"{filled + len(prims)}; torque_avg per generation " + ", ".join(f"{c:.1f}" for c in curve)
    )
    print(
        f"wall time: ingestion {t1 - t0:.1f} s, evolution {t2 - t1:.1f} s, "
        f"online check {t3 - t2:.1f} s"
    )
    checks = {
        "SPARC >= demos - 0.15": on.sparc_median >= demo_s.sparc_median - 0.15,
        "log jerk <= demos + 1.0": on.log_jerk_median <= demo_s.log_jerk_median + 1.0,
        "peak/mean <= 1.1 x demos": on.peak_mean_speed_median
        <= 1.1 * demo_s.peak_mean_speed_median,
        "speed peaks <= demos + 1": on.speed_peaks_median <= demo_s.speed_peaks_median + 1,
        "online torque median <= 0.9 x demos' mean": on_torque_median <= 0.9 * demo_torque,
        "torque_avg falls every generation": falls,
    }
    if args.figure is not None:
        label = f"{args.case}, {config.method}"
        fig = human_likeness_figure(
            {label: curve}, {label: summaries}, demonstrations={label: demo_s}, online={label: on}
        )
        fig.savefig(args.figure, format="png", dpi=100)
        print(f"figure: {args.figure}")
    print("done-when: " + "; ".join(f"{k}: {'yes' if v else 'NO'}" for k, v in checks.items()))


if __name__ == "__main__":
    main()

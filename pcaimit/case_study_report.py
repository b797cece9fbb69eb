"""Outputs of a case study: database files, Fig. 4.1-4.5, and the online-generation check.

:func:`online_check` generates motions to many targets the evolution has not seen, spread
over the workspace, with the final database and with one exported from the population after
generation 1, and reports endpoint error, joint-limit feasibility and torque cost of both
(Chapter 4's "generated reaching motions to arbitrarily given targets").
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pcaimit.atomic_write import atomic_write_bytes
from pcaimit.case_study import CaseStudyResult
from pcaimit.database import MotionDatabase
from pcaimit.figures import plot_generated_motions, plot_primitives_by_generation, plot_torque_curve

__all__ = ["OnlineCheck", "online_check", "random_targets", "write_case_outputs"]


@dataclass(frozen=True)
class OnlineCheck:
    """Online generation over random targets, final database against generation 1.

    Attributes:
        n_targets: targets tried.
        feasible_final, feasible_gen1: targets whose whole motion is within reach and limits.
        max_endpoint_error: largest wrist error at the end over feasible motions, [m].
        torque_final, torque_gen1: median torque cost over targets feasible in both, [N^2 m^2 s].
        median_ms: median time of one target-to-joint-trajectory generation (no cost), [ms].
    """

    n_targets: int
    feasible_final: int
    feasible_gen1: int
    max_endpoint_error: float
    torque_final: float
    torque_gen1: float
    median_ms: float


def random_targets(
    result: CaseStudyResult, n: int, rng: np.random.Generator
) -> NDArray[np.float64]:
    """Targets spread uniformly over the workspace box, keeping those the arm can reach."""
    ws = result.workspace
    lo, hi = np.asarray(ws.lower), np.asarray(ws.upper)
    out: list[NDArray[np.float64]] = []
    arm = result.database.arm
    r_max = arm.reach[1] - 0.02
    while len(out) < n:
        p = lo + (hi - lo) * rng.random(3)
        if np.linalg.norm(p) < r_max:
            out.append(p)
    return np.array(out)


def online_check(result: CaseStudyResult, n: int = 200, seed: int = 0) -> OnlineCheck:
    """See the module docstring; targets from ``random_targets`` with ``seed``."""
    db = result.database
    history = result.evolution.history
    gen1 = history[1] if len(history) > 1 else history[0]
    db1 = MotionDatabase.from_primitives(
        np.stack([p.p for p in gen1.primitives]),
        result.workspace,
        start=db.start,
        dt=db.dt,
        arm=db.arm,
    )
    targets = random_targets(result, n, np.random.default_rng(seed))
    feas_f = feas_1 = 0
    err = 0.0
    both: list[tuple[float, float]] = []
    times = []
    for x in targets:
        t0 = time.perf_counter()
        db.generate(x, with_cost=False)
        times.append(time.perf_counter() - t0)
        mf = db.generate(x)
        m1 = db1.generate(x)
        if mf.feasible:
            feas_f += 1
            w = db.arm.augmented(mf.q[-1])[:3]
            err = max(err, float(np.linalg.norm(w - x)))
        feas_1 += m1.feasible
        if mf.feasible and m1.feasible:
            both.append((mf.torque_cost, m1.torque_cost))
    arr = np.array(both) if both else np.full((1, 2), np.nan)
    return OnlineCheck(
        n_targets=len(targets),
        feasible_final=feas_f,
        feasible_gen1=int(feas_1),
        max_endpoint_error=err,
        torque_final=float(np.median(arr[:, 0])),
        torque_gen1=float(np.median(arr[:, 1])),
        median_ms=float(np.median(times) * 1e3),
    )


def _snapshots(result: CaseStudyResult) -> list[tuple[int, NDArray[np.float64], NDArray[np.bool_]]]:
    hist = result.evolution.history
    picks = sorted({1, 2, len(hist) // 2, len(hist) - 1} & set(range(1, len(hist)))) or [0]
    out = []
    for g in picks[:4]:
        prims = hist[g].primitives
        out.append(
            (
                g,
                np.stack([p.p for p in prims]),
                np.array([p.origin == "demonstration" for p in prims]),
            )
        )
    return out


def write_case_outputs(result: CaseStudyResult, out_dir: Path, *, n_check: int = 200) -> list[Path]:
    """Write ``database.npz`` (+ ``.json``), the figures and ``report.json`` into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [result.database.save(out_dir / "database.npz")]
    cs = result.condition_sets
    written.append(
        plot_primitives_by_generation(
            _snapshots(result),
            result.workspace,
            cs.xyz,
            cs.reachable,
            out_dir / "fig4_primitives.png",
            title=(
                f"case {result.case}: demonstrations (blue), offspring (orange), "
                "condition sets (black), unreachable (red x)"
            ),
        )
    )
    curves = {
        f"{result.case}: whole database": result.torque_curve,
        f"{result.case}: demos + sets filled in generation 1": [
            float("nan"),
            *result.torque_curve_like_for_like,
        ],
    }
    written.append(plot_torque_curve(curves, out_dir / "fig4_3_torque.png"))
    db = result.database
    motions = []
    for x in random_targets(result, 2, np.random.default_rng(1)):
        m = db.generate(x)
        pts = db.arm.positions(np.nan_to_num(m.q))
        lo, hi = result.workspace.region_bounds[m.region]
        motions.append(
            {
                "shoulder": pts.shoulder,
                "elbow": pts.elbow,
                "wrist": pts.wrist,
                "region": (lo, hi),
                "label": f"target ({x[0]:.2f}, {x[1]:.2f}, {x[2]:.2f}) m, region {m.region}",
            }
        )
    written.append(
        plot_generated_motions(motions, result.workspace, out_dir / "fig4_generated.png")
    )
    check = online_check(result, n=n_check)
    report = {
        "case": result.case,
        "stop_reason": result.evolution.stop_reason,
        "torque_curve": result.torque_curve,
        "torque_curve_like_for_like": result.torque_curve_like_for_like,
        "generations": [
            {k: v for k, v in asdict(r).items() if k not in ("rejected", "offspring_costs")}
            | {"n_rejected": len(r.rejected)}
            for r in result.evolution.reports
        ],
        "seconds": result.seconds,
        "online_check": asdict(check),
    }
    path = out_dir / "report.json"
    atomic_write_bytes(path, json.dumps(report, indent=2).encode())
    written.append(path)
    return written

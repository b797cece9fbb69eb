"""The outputs of a case study: database files, Fig. 4.1-4.5 and ``report.json``.

:func:`write_case_outputs` writes them into one folder and returns what it wrote as typed
values (:class:`CaseOutputs`), so that callers (the command line, the Prefect flow, MLflow
tracking) never read back the files they just wrote.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pcaimit.atomic_write import atomic_write_bytes
from pcaimit.case_study.online_check import OnlineCheck, online_check, random_targets
from pcaimit.case_study.result import CaseStudyResult
from pcaimit.figures import (
    plot_generated_motions,
    plot_primitives_by_generation,
    plot_torque_curve,
    save_figure,
)
from pcaimit.human_likeness import HumanLikenessSummary
from pcaimit.human_likeness_figure import human_likeness_figure

__all__ = ["CaseOutputs", "case_report", "write_case_outputs"]


@dataclass(frozen=True)
class CaseOutputs:
    """What :func:`write_case_outputs` wrote.

    Attributes:
        files: every file written, by file name (``database.npz``, ``database.json``,
            ``fig4_*.png``, ``report.json``).
        report: the content of ``report.json``.
        online_check: the online-generation check in it.
    """

    files: dict[str, Path]
    report: dict[str, Any]
    online_check: OnlineCheck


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


def case_report(
    result: CaseStudyResult,
    check: OnlineCheck,
    *,
    per_generation: Sequence[HumanLikenessSummary] | None = None,
    demonstrations: HumanLikenessSummary | None = None,
) -> dict[str, Any]:
    """The content of ``report.json``: per-generation numbers (torque, counts, the
    human-likeness medians of the generation's offspring), stop reason, stage times, the
    demonstrations' human-likeness and the online check (JSON types only)."""
    if per_generation is None:
        per_generation = result.human_likeness_per_generation()
    if demonstrations is None:
        demonstrations = result.demonstrations_human_likeness()
    return {
        "case": result.case,
        "method": result.database.metadata.get("config", {}).get("method"),
        "stop_reason": result.evolution.stop_reason,
        "torque_curve": result.torque_curve,
        "torque_curve_like_for_like": result.torque_curve_like_for_like,
        "generations": [
            {k: v for k, v in asdict(r).items() if k not in ("rejected", "offspring_costs")}
            | {"n_rejected": len(r.rejected), "human_likeness": h.to_dict()}
            for r, h in zip(result.evolution.reports, per_generation, strict=True)
        ],
        "demonstrations_human_likeness": demonstrations.to_dict(),
        "seconds": result.seconds,
        "online_check": asdict(check),
    }


def write_case_outputs(
    result: CaseStudyResult, out_dir: Path, *, n_check: int = 200
) -> CaseOutputs:
    """Write ``database.npz`` (+ ``.json``), the figures and ``report.json`` into ``out_dir``.

    Args:
        result: the case study.
        out_dir: the folder (created if needed); each file is written atomically.
        n_check: targets of the online check (:func:`online_check`).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [result.database.save(out_dir / "database.npz")]
    written.append(out_dir / "database.json")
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
    check = online_check(result, n=n_check)
    per_generation = result.human_likeness_per_generation()
    demonstrations = result.demonstrations_human_likeness()
    figure = human_likeness_figure(
        {result.case: result.torque_curve},
        {result.case: per_generation},
        demonstrations={result.case: demonstrations},
        online={result.case: check.human_likeness},
    )
    written.append(save_figure(figure, out_dir / "fig4_3_human_likeness.png"))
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
    report = case_report(
        result, check, per_generation=per_generation, demonstrations=demonstrations
    )
    path = out_dir / "report.json"
    atomic_write_bytes(path, json.dumps(report, indent=2).encode())
    written.append(path)
    return CaseOutputs({p.name: p for p in written}, report, check)

"""The reproduction of Chapter 4 beside the thesis's own numbers (the table of docs/method.md)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from pcaimit.case_study.result import CaseStudyResult

__all__ = ["THESIS", "chapter4_table"]

#: The thesis's Chapter 4 numbers (the table of docs/method.md).
THESIS: dict[str, dict[str, Any]] = {
    "table": {
        "demonstrations": 16,
        "condition_sets": 18,
        "regions": 7,
        "generations": 8,
        "primitives": 34,
    },
    "shelf": {
        "demonstrations": 21,
        "condition_sets": 116,
        "regions": 42,
        "generations": 11,
        "primitives": 137,
    },
}


def chapter4_table(results: Sequence[CaseStudyResult]) -> str:
    """The Chapter 4 table of docs/method.md, ours beside the thesis's."""
    rows = []
    for r in results:
        th = THESIS.get(r.case, {})
        cs = r.condition_sets
        ev = r.evolution
        filled = sum(s is not None for s in ev.population.slots)
        curve = ", ".join(f"{v:.1f}" for v in r.torque_curve)
        like = ", ".join(f"{v:.1f}" for v in r.torque_curve_like_for_like)
        rows.append(
            [
                (f"demonstrations ({r.case})", th.get("demonstrations"), len(r.demos)),
                (
                    "condition sets reachable / all",
                    th.get("condition_sets"),
                    f"{cs.n_reachable} / {len(cs.xyz)}",
                ),
                (
                    "regions in the box / clusters exported",
                    th.get("regions"),
                    f"{r.workspace.n_regions} / {len(r.database.clusters)}",
                ),
                ("generations", th.get("generations"), f"{len(ev.reports)} ({ev.stop_reason})"),
                (
                    "final primitives (condition sets + demos)",
                    th.get("primitives"),
                    f"{filled + len(r.demos)} ({filled} + {len(r.demos)})",
                ),
                ("average torque cost per generation, gen 0 first", "falls (Fig. 4.3)", curve),
                ("same, demos + sets filled in gen 1, gen 1 first", "-", like),
                (
                    "wall time ingestion / evolution / export [s]",
                    "-",
                    " / ".join(f"{r.seconds[k]:.1f}" for k in ("ingestion", "evolution", "export")),
                ),
            ]
        )
    width = max(len(str(c[0])) for row in rows for c in row)
    lines = [f"{'quantity':{width}s} | thesis | pcaimit", f"{'-' * width}-|--------|--------"]
    for row in rows:
        for name, theirs, ours in row:
            lines.append(f"{name:{width}s} | {theirs!s:6s} | {ours}")
        lines.append("")
    return "\n".join(lines)

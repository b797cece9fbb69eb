"""The two case studies of Chapter 4 end to end: demonstrations to clustered database.

``run_case("table")`` reads and retargets the bundled demonstrations (Section 3.1), runs the
evolution over the case's condition sets (Chapter 3) and exports the clustered database
(Section 3.3). :func:`chapter4_table` prints the reproduction beside the thesis's numbers.
Command line (the Prefect flow of ``flows/`` wraps the same functions)::

    python -m pcaimit.case_study --case table shelf --out runs
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pcaimit.atomic_write import atomic_write_bytes
from pcaimit.database import MotionDatabase
from pcaimit.evolution import (
    EvolutionConfig,
    EvolutionResult,
    GenerationReport,
    Population,
    Primitive,
    evolve,
)
from pcaimit.evolution.generation import MapFunction
from pcaimit.mocap.retargeting import RetargetedDemo, retarget_folder
from pcaimit.robot import Arm
from pcaimit.workspace import ConditionSets, find_condition_sets, load_workspace
from pcaimit.workspace.regions import Workspace

__all__ = [
    "DEMOS_DIR",
    "THESIS",
    "CaseStudyResult",
    "chapter4_table",
    "common_start",
    "demonstration_primitives",
    "run_case",
]

DEMOS_DIR = Path(__file__).resolve().parents[1] / "data" / "demos"

#: The thesis's Chapter 4 numbers (METHOD.md table).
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


@dataclass(frozen=True)
class CaseStudyResult:
    """Everything one case produced.

    Attributes:
        case: ``"table"`` or ``"shelf"``.
        workspace: the case's workspace.
        demos: the retargeted demonstrations.
        condition_sets: all condition sets with their reachability.
        evolution: populations and reports per generation.
        database: the exported clustered database.
        seconds: wall time per stage in [s] (ingestion, evolution, export).
    """

    case: str
    workspace: Workspace
    demos: tuple[RetargetedDemo, ...]
    condition_sets: ConditionSets
    evolution: EvolutionResult
    database: MotionDatabase
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def torque_curve(self) -> list[float]:
        """Average torque cost of the database per generation, generation 0 first (Fig. 4.3).

        While the evolution spreads to farther condition sets this average can rise even
        though every accepted offspring is cheaper than its predecessor; see
        :attr:`torque_curve_like_for_like`.
        """
        return [p.average_cost for p in self.evolution.history]

    @property
    def torque_curve_like_for_like(self) -> list[float]:
        """Average cost over the demonstrations and the condition sets filled in generation 1,
        per generation from 1 on: the same primitives, so the effect of the optimisation
        without that of the growing coverage."""
        hist = self.evolution.history
        if len(hist) < 2:
            return []
        keep = [j for j, s in enumerate(hist[1].slots) if s is not None]
        out = []
        for pop in hist[1:]:
            costs = [d.cost for d in pop.demonstrations]
            costs += [pop.slots[j].cost for j in keep]  # type: ignore[union-attr]
            out.append(float(np.mean(costs)))
        return out


def demonstration_primitives(demos: Sequence[RetargetedDemo], arm: Arm) -> tuple[Primitive, ...]:
    """Demonstrations as primitives: ``q`` is the inverse kinematics of ``p`` (wrist joints held,
    as for every offspring), so that all torque costs are computed the same way."""
    out = []
    for d in demos:
        q = arm.ik(d.p, arm.rest_posture)
        out.append(
            Primitive(
                p=np.array(d.p),
                q=q,
                cost=arm.torque_cost(q, d.dt),
                origin="demonstration",
                generation=0,
                label=d.source.name,
            )
        )
    return tuple(out)


def common_start(demos: Sequence[RetargetedDemo]) -> NDArray[np.float64]:
    """The common start of all motions: the mean first augmented position of the demos."""
    return np.mean([d.p[0] for d in demos], axis=0)


def run_case(
    case: str,
    *,
    arm: Arm | None = None,
    config: EvolutionConfig | None = None,
    demos_dir: Path | None = None,
    map_fn: MapFunction | None = None,
    on_generation: Callable[[GenerationReport, Population], None] | None = None,
) -> CaseStudyResult:
    """Run one case study end to end (ingestion, evolution, export).

    Args:
        case: ``"table"`` or ``"shelf"`` (workspace ``data/workspaces/<case>.json``).
        arm: the robot; default :meth:`Arm.default`.
        config: evolution settings; default :class:`EvolutionConfig`.
        demos_dir: folder of C3D files; default ``data/demos/<case>``.
        map_fn: ``map``-like callable for the offspring of a generation.
        on_generation: called after every generation.
    """
    arm = Arm.default() if arm is None else arm
    config = EvolutionConfig() if config is None else config
    t0 = time.perf_counter()
    demos = retarget_folder(demos_dir or DEMOS_DIR / case, arm)
    primitives = demonstration_primitives(demos, arm)
    t1 = time.perf_counter()
    workspace = load_workspace(case)
    cs = find_condition_sets(workspace, arm)
    start = common_start(demos)
    result = evolve(
        primitives,
        cs,
        config,
        arm,
        start=start,
        dt=demos[0].dt,
        map_fn=map_fn,
        on_generation=on_generation,
    )
    t2 = time.perf_counter()
    P = np.stack([p.p for p in result.population.primitives])
    database = MotionDatabase.from_primitives(
        P,
        workspace,
        start=start,
        dt=demos[0].dt,
        arm=arm,
        metadata={"case": case, "config": config.to_dict(), "stop_reason": result.stop_reason},
    )
    t3 = time.perf_counter()
    return CaseStudyResult(
        case=case,
        workspace=workspace,
        demos=demos,
        condition_sets=cs,
        evolution=result,
        database=database,
        seconds={"ingestion": t1 - t0, "evolution": t2 - t1, "export": t3 - t2, "total": t3 - t0},
    )


def chapter4_table(results: Sequence[CaseStudyResult]) -> str:
    """The table of METHOD.md's Chapter 4 section, ours beside the thesis's."""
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


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: run the case studies, print the table, write databases and figures."""
    from pcaimit.case_study_report import write_case_outputs

    parser = argparse.ArgumentParser(prog="python -m pcaimit.case_study", description=__doc__)
    parser.add_argument("--case", nargs="+", default=["table", "shelf"], choices=["table", "shelf"])
    parser.add_argument("--out", type=Path, default=Path("runs"))
    parser.add_argument(
        "--workers", type=int, default=2, help="processes for the offspring (1: none)"
    )
    parser.add_argument("--max-generations", type=int, default=EvolutionConfig().max_generations)
    args = parser.parse_args(argv)
    config = EvolutionConfig(max_generations=args.max_generations)
    results = []
    for case in args.case:
        print(f"[{case}] retargeting, evolving, exporting ...", flush=True)

        def progress(rep: GenerationReport, pop: Population, case: str = case) -> None:
            print(
                f"[{case}] generation {rep.generation}: tried {rep.tried}, "
                f"accepted {rep.accepted}, waiting {rep.waiting}, coverage {rep.coverage:.0%}, "
                f"torque_avg {rep.torque_avg:.2f}",
                flush=True,
            )

        if args.workers > 1:
            with ProcessPoolExecutor(max_workers=args.workers) as pool:
                res = run_case(case, config=config, map_fn=pool.map, on_generation=progress)
        else:
            res = run_case(case, config=config, on_generation=progress)
        results.append(res)
        written = write_case_outputs(res, args.out / case)
        print(f"[{case}] wrote {', '.join(str(p) for p in written)}", flush=True)
    table = chapter4_table(results)
    print(table)
    atomic_write_bytes(args.out / "chapter4.txt", (table + "\n").encode())
    summary = {
        r.case: {
            "torque_curve": r.torque_curve,
            "seconds": r.seconds,
            "stop": r.evolution.stop_reason,
        }
        for r in results
    }
    atomic_write_bytes(args.out / "chapter4.json", json.dumps(summary, indent=2).encode())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

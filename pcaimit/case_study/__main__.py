"""``python -m pcaimit.case_study``: both case studies without Prefect, MLflow or Rerun.

::

    python -m pcaimit.case_study --case table shelf --out runs [--workers 2]
    python -m pcaimit.case_study --case table_panda --robot panda --retarget-iterations 400

Retargets the bundled demonstrations, evolves and exports the database of each case,
writes ``runs/<case>/`` (database, figures, ``report.json``) and prints the Chapter 4 table
beside the thesis's numbers (also written to ``runs/chapter4.txt`` and ``.json``).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from pcaimit.atomic_write import atomic_write_bytes, staged_directory
from pcaimit.blas_threads import limit_worker_blas_threads
from pcaimit.case_study.chapter4 import chapter4_table
from pcaimit.case_study.outputs import write_case_outputs
from pcaimit.case_study.steps import run_case
from pcaimit.evolution import EvolutionConfig, GenerationReport, Population
from pcaimit.retargeting import RetargetConfig
from pcaimit.robot import Arm, bundled_arms
from pcaimit.robot.bundled_arms import bundled_arm
from pcaimit.workspace import case_names


def _progress(case: str) -> Callable[[GenerationReport, Population], None]:
    def progress(rep: GenerationReport, pop: Population) -> None:
        print(
            f"[{case}] generation {rep.generation}: tried {rep.tried}, "
            f"accepted {rep.accepted}, waiting {rep.waiting}, coverage {rep.coverage:.0%}, "
            f"{f'deferred {rep.deferred}, ' if rep.deferred else ''}"
            f"torque_avg {rep.torque_avg:.2f}",
            flush=True,
        )

    return progress


def main(argv: Sequence[str] | None = None) -> int:
    """Run the case studies, print the table, write databases and figures."""
    parser = argparse.ArgumentParser(prog="python -m pcaimit.case_study", description=__doc__)
    parser.add_argument("--case", nargs="+", default=["table", "shelf"], choices=case_names())
    parser.add_argument("--out", type=Path, default=Path("runs"))
    parser.add_argument(
        "--workers", type=int, default=2, help="processes for the offspring (1: none)"
    )
    parser.add_argument("--max-generations", type=int, default=EvolutionConfig().max_generations)
    parser.add_argument(
        "--method", choices=["pcaimit", "thesis"], default="pcaimit", help="see EvolutionConfig"
    )
    parser.add_argument(
        "--robot", default="hrp2", choices=bundled_arms(), help="bundled arm (default hrp2)"
    )
    parser.add_argument(
        "--retarget-iterations",
        type=int,
        help="most iterations of the Eq. A.1 minimisation per frame (default: the arm's)",
    )
    args = parser.parse_args(argv)
    config = EvolutionConfig(method=args.method, max_generations=args.max_generations)
    arm = Arm.bundled(args.robot)
    retargeting = RetargetConfig(
        iterations=args.retarget_iterations or bundled_arm(args.robot).retarget_iterations
    )
    results = []
    for case in args.case:
        print(f"[{case}] retargeting, evolving, exporting ...", flush=True)
        if args.workers > 1:
            with ProcessPoolExecutor(
                max_workers=args.workers, initializer=limit_worker_blas_threads
            ) as pool:
                res = run_case(
                    case,
                    arm=arm,
                    config=config,
                    retargeting=retargeting,
                    map_fn=pool.map,
                    on_generation=_progress(case),
                )
        else:
            res = run_case(
                case,
                arm=arm,
                config=config,
                retargeting=retargeting,
                on_generation=_progress(case),
            )
        results.append(res)
        with staged_directory(args.out / case) as staging:
            outputs = write_case_outputs(res, staging)
        print(f"[{case}] wrote {', '.join(sorted(outputs.files))} to {args.out / case}", flush=True)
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

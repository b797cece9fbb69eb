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
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
from pathlib import Path
from typing import Any

from pcaimit.atomic_write import atomic_write_bytes, staged_directory
from pcaimit.blas_threads import limit_worker_blas_threads
from pcaimit.case_study.chapter4 import chapter4_table
from pcaimit.case_study.outputs import write_case_outputs
from pcaimit.case_study.result import CaseStudyResult
from pcaimit.case_study.steps import run_case
from pcaimit.evolution import EvolutionConfig, GenerationReport, Population
from pcaimit.evolution.offspring import load_offspring_kernels
from pcaimit.retargeting import RetargetConfig
from pcaimit.robot import Arm, bundled_arms
from pcaimit.robot.bundled_arms import bundled_arm
from pcaimit.robot.compiled_kernels import backend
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


def _run_case_on_workers(case: str, workers: int, *, arm: Arm, **kwargs: Any) -> CaseStudyResult:
    """:func:`run_case` on ``workers`` cores (1: in this thread alone).

    The retargeting (Python-bound Eq. A.1 minimisations) runs in worker processes. With the
    compiled kernels in use the offspring run in threads of this process instead: their
    objective releases the GIL, the tasks and results are not pickled, and the kernels are
    loaded once, by a thread while the demonstrations are read and retargeted, instead of
    by each worker process at its first offspring (about 1.5 s of CPU each). Shelf case, 2
    workers, eight rounds alternating with the offspring in the processes: evolution 4.15
    against 4.65 s, the whole command 11.25 against 12.85 s (medians), the same database.
    The processes are started before that thread, so that no process is forked while it
    imports.
    """
    if workers <= 1:
        return run_case(case, arm=arm, **kwargs)
    with ProcessPoolExecutor(max_workers=workers, initializer=limit_worker_blas_threads) as pool:
        if backend() != "numba":  # the numpy path holds the GIL: offspring in processes
            return run_case(case, arm=arm, map_fn=pool.map, **kwargs)
        pool.submit(os.getpid).result()  # starts the processes (with fork: all of them)
        with ThreadPoolExecutor(max_workers=workers) as threads:
            threads.submit(load_offspring_kernels, arm)  # an error is the evolution's to raise
            return run_case(case, arm=arm, map_fn=pool.map, offspring_map_fn=threads.map, **kwargs)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the case studies, print the table, write databases and figures."""
    parser = argparse.ArgumentParser(prog="python -m pcaimit.case_study", description=__doc__)
    parser.add_argument("--case", nargs="+", default=["table", "shelf"], choices=case_names())
    parser.add_argument("--out", type=Path, default=Path("runs"))
    parser.add_argument(
        "--workers",
        type=int,
        default=2,
        help="cores: processes for the retargeting, threads for the offspring (1: none)",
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
        res = _run_case_on_workers(
            case,
            args.workers,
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

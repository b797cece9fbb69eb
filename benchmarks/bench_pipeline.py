"""The pipeline against the library (issue 11): wall times of whole commands, one sitting.

For each case, ``--repeats`` times in turn (so that the three share the machine's load):

- *library*: ``python -m pcaimit.case_study --case C --out runs`` (2 worker processes,
  the same demonstrations, evolution, database and figures, no Prefect, MLflow or Rerun);
- *cold*: ``pcaimit run --case C`` in a fresh temporary folder (empty cache, new MLflow
  store, its own temporary Prefect server);
- *cached*: the same command again in that folder (every task from the cache).

Every command runs as a child of this process, with its output read line by line: the
time of its first line is the "first line" column. Prints the medians and the ratios
(pipeline / library, cached / cold), with the load average before and after.

    python benchmarks/bench_pipeline.py [--cases table shelf] [--repeats 3]
        [--task-runner threads] [-- extra pcaimit run arguments]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Timed:
    """One command: wall time and time to its first output line, [s]."""

    wall: float
    first_line: float


def timed(argv: list[str], cwd: Path) -> Timed:
    """Run ``argv`` in ``cwd``; wall time and time to its first line of output.

    Raises:
        RuntimeError: a non-zero exit (with the end of its output).
    """
    env = {k: v for k, v in os.environ.items() if k not in ("PREFECT_API_URL",)}
    env["PYTHONUNBUFFERED"] = "1"
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        argv, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT
    )
    assert proc.stdout is not None
    first = None
    tail: list[bytes] = []
    for line in iter(proc.stdout.readline, b""):
        if first is None and line.strip():
            first = time.perf_counter() - t0
        tail = [*tail, line][-40:]
    code = proc.wait()
    wall = time.perf_counter() - t0
    if code != 0:
        raise RuntimeError(
            f"{' '.join(argv)} exited {code}:\n" + b"".join(tail).decode(errors="replace")
        )
    return Timed(wall, wall if first is None else first)


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"{one:.2f} {five:.2f} {fifteen:.2f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", nargs="+", default=["table", "shelf"])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--task-runner", default="threads")
    parser.add_argument("extra", nargs="*", help="more pcaimit run arguments (after --)")
    args = parser.parse_args(argv)
    py = sys.executable
    print(f"load average before: {load()}  ({os.cpu_count()} cores)", flush=True)
    rows = []
    for case in args.cases:
        runs: dict[str, list[Timed]] = {"library": [], "cold": [], "cached": []}
        for k in range(args.repeats):
            lib = Path(tempfile.mkdtemp(prefix=f"bench-lib-{case}-"))
            pipe = Path(tempfile.mkdtemp(prefix=f"bench-pipe-{case}-"))
            try:
                runs["library"].append(
                    timed([py, "-m", "pcaimit.case_study", "--case", case, "--out", "runs"], lib)
                )
                cmd = [py, "-m", "pcaimit_flows.cli", "run", "--case", case]
                cmd += ["--task-runner", args.task_runner, *args.extra]
                runs["cold"].append(timed(cmd, pipe))
                runs["cached"].append(timed(cmd, pipe))
            finally:
                shutil.rmtree(lib, ignore_errors=True)
                shutil.rmtree(pipe, ignore_errors=True)
            print(
                f"[{case}] repeat {k + 1}: "
                + ", ".join(f"{n} {v[-1].wall:.1f} s" for n, v in runs.items())
                + f"  (load {load()})",
                flush=True,
            )
        med = {n: statistics.median(t.wall for t in v) for n, v in runs.items()}
        first = {n: statistics.median(t.first_line for t in v) for n, v in runs.items()}
        rows.append((case, med, first))
    print()
    print(f"medians of {args.repeats} runs; load average after: {load()}")
    head = (
        "| case | library [s] | pipeline cold [s] | pipeline cached [s] | cold / library "
        "| cached / cold | first line cold / cached [s] |"
    )
    print(head)
    print("|---|---|---|---|---|---|---|")
    for case, med, first in rows:
        print(
            f"| {case} | {med['library']:.1f} | {med['cold']:.1f} | {med['cached']:.1f} "
            f"| {med['cold'] / med['library']:.2f} | {med['cached'] / med['cold']:.2f} "
            f"| {first['cold']:.1f} / {first['cached']:.1f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

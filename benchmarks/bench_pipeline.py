"""The pipeline against the library (issue 11): wall times of whole commands, one sitting.

For each case, ``--repeats`` times in turn (so that the three share the machine's load):

- *library*: ``python -m pcaimit.case_study --case C --out runs`` (2 workers: processes
  to retarget, threads for the offspring; the same demonstrations, evolution, database
  and figures, no Prefect, MLflow or Rerun);
- *first*: ``pcaimit run --case C`` in a fresh temporary folder (empty task cache, new
  MLflow store, its own temporary Prefect server) with an empty user cache
  (``PCAIMIT_CACHE_DIR``): its server creates and migrates a new database, as on the
  first run on a machine (or after an upgrade of Prefect);
- *cold*: the same in another fresh folder, with the user cache the first run left (the
  migrated Prefect database template, :mod:`pcaimit_flows.server_database`): every
  later new folder on the machine;
- *cached*: the same command again in that folder (every task from the cache);
- *kept cold* and *kept cached*: the same two in a third fresh folder after
  ``pcaimit server start`` there (:mod:`pcaimit_flows.kept_server`): the runs use the
  folder's kept Prefect server instead of booting one each (its boot, before the first
  run, and its CPU are not counted); ``pcaimit server stop`` afterwards. ``--no-kept``
  leaves these out.

Every command runs as a child of this process, with its output read line by line: the
time of its first line is the "first line" column. Prints the medians and the ratios
(pipeline / library, cached / cold), with the load average before and after, and whether
the packages' bytecode is there (:func:`bytecode_state`).

    python benchmarks/bench_pipeline.py [--cases table shelf] [--repeats 3]
        [--task-runner threads] [--no-kept] [-- extra pcaimit run arguments]
"""

from __future__ import annotations

import argparse
import os
import resource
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
    cpu: float = float("nan")


def bytecode_state() -> str:
    """Whether the commands find pcaimit's and pcaimit_flows' modules compiled: a process
    that imports them from source compiles them each time, 0.7-1 s of every command on
    the 2-core machine (an editable install with ``PYTHONDONTWRITEBYTECODE`` set never
    writes the ``.pyc`` files; an installed wheel has them)."""
    import importlib.util

    import pcaimit_flows

    import pcaimit

    files = [Path(m.__file__) for m in (pcaimit, pcaimit_flows) if m.__file__]
    compiled = all(Path(importlib.util.cache_from_source(str(f))).is_file() for f in files)
    writes = "not written (PYTHONDONTWRITEBYTECODE)" if sys.flags.dont_write_bytecode else "written"
    return f"bytecode of pcaimit and pcaimit_flows: {'present' if compiled else 'absent'}, {writes}"


def timed(argv: list[str], cwd: Path, env_extra: dict[str, str] | None = None) -> Timed:
    """Run ``argv`` in ``cwd``; wall time, time to its first line of output, and CPU time
    (user + system) of its process tree.

    Raises:
        RuntimeError: a non-zero exit (with the end of its output).
    """
    env = {k: v for k, v in os.environ.items() if k not in ("PREFECT_API_URL",)}
    env["PYTHONUNBUFFERED"] = "1"
    env.update(env_extra or {})
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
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
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    if code != 0:
        raise RuntimeError(
            f"{' '.join(argv)} exited {code}:\n" + b"".join(tail).decode(errors="replace")
        )
    return Timed(wall, wall if first is None else first, cpu)


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"{one:.2f} {five:.2f} {fifteen:.2f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", nargs="+", default=["table", "shelf"])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--task-runner", default="threads")
    parser.add_argument("--no-kept", action="store_true", help="no runs on a kept server")
    parser.add_argument("extra", nargs="*", help="more pcaimit run arguments (after --)")
    args = parser.parse_args(argv)
    py = sys.executable
    print(f"load average before: {load()}  ({os.cpu_count()} cores)", flush=True)
    print(bytecode_state(), flush=True)
    rows = []
    for case in args.cases:
        kinds = ("library", "first", "cold", "cached")
        if not args.no_kept:
            kinds += ("kept cold", "kept cached")
        runs: dict[str, list[Timed]] = {n: [] for n in kinds}
        for k in range(args.repeats):
            lib = Path(tempfile.mkdtemp(prefix=f"bench-lib-{case}-"))
            new = Path(tempfile.mkdtemp(prefix=f"bench-first-{case}-"))
            pipe = Path(tempfile.mkdtemp(prefix=f"bench-pipe-{case}-"))
            kept = Path(tempfile.mkdtemp(prefix=f"bench-kept-{case}-"))
            cache = {"PCAIMIT_CACHE_DIR": tempfile.mkdtemp(prefix="bench-user-cache-")}
            server = [py, "-m", "pcaimit_flows.cli", "server"]
            try:
                runs["library"].append(
                    timed([py, "-m", "pcaimit.case_study", "--case", case, "--out", "runs"], lib)
                )
                cmd = [py, "-m", "pcaimit_flows.cli", "run", "--case", case]
                cmd += ["--task-runner", args.task_runner, *args.extra]
                runs["first"].append(timed(cmd, new, cache))
                runs["cold"].append(timed(cmd, pipe, cache))
                runs["cached"].append(timed(cmd, pipe, cache))
                if not args.no_kept:
                    timed([*server, "start", "--idle-minutes", "10"], kept, cache)
                    try:
                        runs["kept cold"].append(timed(cmd, kept, cache))
                        runs["kept cached"].append(timed(cmd, kept, cache))
                    finally:
                        timed([*server, "stop"], kept, cache)
            finally:
                for folder in (lib, new, pipe, kept, Path(cache["PCAIMIT_CACHE_DIR"])):
                    shutil.rmtree(folder, ignore_errors=True)
            print(
                f"[{case}] repeat {k + 1}: "
                + ", ".join(
                    f"{n} {v[-1].wall:.1f} s (cpu {v[-1].cpu:.1f})" for n, v in runs.items()
                )
                + f"  (load {load()})",
                flush=True,
            )
        med = {n: statistics.median(t.wall for t in v) for n, v in runs.items()}
        cpu = {n: statistics.median(t.cpu for t in v) for n, v in runs.items()}
        first = {n: statistics.median(t.first_line for t in v) for n, v in runs.items()}
        rows.append((case, med, cpu, first))
    print()
    print(f"medians of {args.repeats} runs; load average after: {load()}")
    head = (
        "| case | library [s] | pipeline first on the machine / cold / cached [s] "
        "| cold / library | cached / cold | CPU library / cold / cached [s] "
        "| first line cold / cached [s] |"
    )
    print(head)
    print("|---|---|---|---|---|---|---|")
    for case, med, cpu, first in rows:
        print(
            f"| {case} | {med['library']:.1f} "
            f"| {med['first']:.1f} / {med['cold']:.1f} / {med['cached']:.1f} "
            f"| {med['cold'] / med['library']:.2f} | {med['cached'] / med['cold']:.2f} "
            f"| {cpu['library']:.1f} / {cpu['cold']:.1f} / {cpu['cached']:.1f} "
            f"| {first['cold']:.1f} / {first['cached']:.1f} |"
        )
    if not args.no_kept:
        print()
        print(
            "| case (kept server) | library [s] | pipeline cold / cached [s] | cold / library "
            "| cached / cold | CPU cold / cached [s], without the server "
            "| first line cold / cached [s] |"
        )
        print("|---|---|---|---|---|---|---|")
        for case, med, cpu, first in rows:
            print(
                f"| {case} | {med['library']:.1f} "
                f"| {med['kept cold']:.1f} / {med['kept cached']:.1f} "
                f"| {med['kept cold'] / med['library']:.2f} "
                f"| {med['kept cached'] / med['kept cold']:.2f} "
                f"| {cpu['kept cold']:.1f} / {cpu['kept cached']:.1f} "
                f"| {first['kept cold']:.1f} / {first['kept cached']:.1f} |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The ``pcaimit`` command: ``run`` the pipeline, ``generate`` a motion, ``compare`` on LASA.

::

    pcaimit run --case table [shelf] [--task-runner threads|processes|dask]
                [--dask-address tcp://host:8786] [--max-generations N] [--out runs]
    pcaimit generate --db runs/table/database.npz --target 0.35 -0.15 -0.25
                [--change-at 1.5 --new-target 0.45 -0.05 -0.25] [--csv m.csv] [--rrd m.rrd]
    pcaimit compare [--quick] [--out runs/comparison]

Bad arguments and bad data print one line on stderr and exit with status 2, before
anything is written. The environment (analytics off, project-local Prefect home and
result store) is set here, before prefect or mlflow is imported.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, NoReturn

from flows.environment import configure

__all__ = ["main"]

EXIT_USAGE = 2


class UsageError(Exception):
    """A bad argument or bad input data: one line on stderr, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (argparse prints the usage as well)."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: error: {message}")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="pcaimit", description="Imitation learning of arm motions with PCA.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    run = sub.add_parser("run", help="the pipeline: demonstrations to a clustered database")
    run.add_argument(
        "--case",
        nargs="+",
        default=["table"],
        help="table, shelf, or a workspace JSON file (several: run one after the other)",
    )
    run.add_argument("--demos", type=Path, help="folder of capture files (default: bundled)")
    run.add_argument("--pattern", default="*.c3d", help="glob of the capture files (*.c3d)")
    run.add_argument("--robot", type=Path, help="robot JSON: urdf, joints, frames (see README)")
    run.add_argument(
        "--marker-map", type=Path, help="JSON: labels of shoulder, elbow, wrist, thumb, pinky"
    )
    run.add_argument("--task-runner", choices=["threads", "processes", "dask"], default="threads")
    run.add_argument("--workers", type=int, help="threads / processes / local Dask workers")
    run.add_argument("--dask-address", help="scheduler of a Dask cluster, tcp://host:8786")
    run.add_argument("--max-generations", type=int)
    run.add_argument("--max-iterations", type=int, help="optimiser iterations per offspring")
    run.add_argument("--lam", type=float, help="ridge parameter of Eq. 2.10")
    run.add_argument("--radius", type=float, help="parent radius [m]")
    run.add_argument("--seed", type=int, default=0, help="seed of the recorded motions' targets")
    run.add_argument("--n-check", type=int, default=200, help="targets of the online check")
    run.add_argument("--out", type=Path, default=Path("runs"))
    run.add_argument("--store", type=Path, help="Prefect result store (the cache)")
    run.add_argument("--no-track", action="store_true", help="no MLflow run")
    run.add_argument("--no-record", action="store_true", help="no Rerun recording")

    gen = sub.add_parser("generate", help="one reaching motion from a database")
    gen.add_argument("--db", type=Path, required=True, help="database .npz (pcaimit run)")
    gen.add_argument("--target", type=float, nargs=3, required=True, metavar=("X", "Y", "Z"))
    gen.add_argument("--q-e", type=float, help="elbow elevation at the target [rad]")
    gen.add_argument("--nearest", action="store_true", help="outside: use the nearest region")
    gen.add_argument("--change-at", type=float, metavar="T", help="re-plan at T [s] (Eq. 2.13)")
    gen.add_argument("--new-target", type=float, nargs=3, metavar=("X", "Y", "Z"))
    gen.add_argument("--csv", type=Path, help="write t, x, y, z, q_E and the joint angles")
    gen.add_argument("--rrd", type=Path, help="write a Rerun recording of the motion")

    cmp_ = sub.add_parser("compare", help="LASA comparison with DMP, ProMP, GMR (MLflow runs)")
    cmp_.add_argument("--out", type=Path, default=Path("runs/comparison"))
    cmp_.add_argument("--shapes", nargs="+", default=["Sshape", "WShape"])
    cmp_.add_argument("--quick", action="store_true", help="small, fast configuration")
    cmp_.add_argument("--no-track", action="store_true", help="no MLflow runs")
    return p


# ------------------------------------------------------------------ progress
def _escape(text: str) -> str:
    from rich.markup import escape

    return escape(text)


class _Bars:
    """Progress bars on stderr (rich, which comes with prefect)."""

    def __init__(self, case: str) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

        self.case = case
        self.console = Console(stderr=True)
        self.progress = Progress(
            "[progress.description]{task.description}",
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            console=self.console,
            transient=False,
        )
        self.tasks: dict[str, Any] = {}

    def __enter__(self) -> _Bars:
        self.progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.progress.stop()

    def stage(self, name: str, total: int) -> None:
        self.tasks[name] = self.progress.add_task(_escape(f"[{self.case}] {name}"), total=total)

    def advance(self, name: str) -> None:
        self.progress.advance(self.tasks[name])

    def generation(self, report: Any, cached: bool) -> None:
        tid = self.tasks["generations"]
        self.progress.update(tid, completed=report.generation)
        self.progress.console.print(
            _escape(
                f"[{self.case}] generation {report.generation}: tried {report.tried}, accepted "
                f"{report.accepted}, waiting {report.waiting}, coverage {report.coverage:.0%}, "
                f"torque_avg {report.torque_avg:.2f}{' (cached)' if cached else ''}"
            ),
            highlight=False,
            soft_wrap=True,
        )

    def finish_generations(self) -> None:
        tid = self.tasks.get("generations")
        if tid is not None:
            task = self.progress.tasks[tid]
            self.progress.update(tid, total=task.completed)


# ------------------------------------------------------------------ run
def _configs(args: argparse.Namespace) -> list[Any]:
    """Validated pipeline configurations (before Prefect starts: bad data exit early)."""

    from flows.pipeline import PipelineConfig, RobotSpec, check_demo_files
    from flows.runners import make_task_runner
    from pcaimit.evolution import EvolutionConfig
    from pcaimit.workspace import load_workspace

    make_task_runner(args.task_runner, workers=args.workers, dask_address=args.dask_address)
    changes = {
        k: v
        for k, v in {
            "max_generations": args.max_generations,
            "max_iterations": args.max_iterations,
            "lam": args.lam,
            "radius": args.radius,
        }.items()
        if v is not None
    }
    evolution = replace(EvolutionConfig(), **changes)
    robot = RobotSpec()
    if args.robot is not None:
        raw = _read_json(args.robot, "robot")
        if not isinstance(raw, dict):
            raise UsageError(f"{args.robot}: expected a JSON object")
        robot = RobotSpec.from_dict(raw, base=args.robot.parent)
    arm = robot.build()
    marker_map = _marker_map(args.marker_map)
    if len(args.case) > 1 and args.demos is not None:
        raise UsageError("pcaimit run: error: --demos needs a single --case")
    configs = []
    for case in args.case:
        load_workspace(case)
        cfg = PipelineConfig(
            case=case,
            demos_dir=args.demos,
            pattern=args.pattern,
            evolution=evolution,
            robot=robot,
            marker_map=marker_map,
            out=args.out,
            store=args.store,
            seed=args.seed,
            n_check=args.n_check,
            track=not args.no_track,
            record=not args.no_record,
            task_runner=args.task_runner,
        )
        check_demo_files(cfg.demo_files(), cfg.marker_map)
        configs.append(cfg)
    del arm
    return configs


def _read_json(path: Path, what: str) -> Any:
    import json

    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise UsageError(f"{path}: cannot read the {what} JSON ({exc})") from None


def _marker_map(path: Path | None) -> Any:
    """The marker map of ``--marker-map`` (default :data:`DEFAULT_MARKER_MAP`)."""
    from pcaimit.mocap import DEFAULT_MARKER_MAP, MarkerMap

    if path is None:
        return DEFAULT_MARKER_MAP
    raw = _read_json(path, "marker map")
    if not isinstance(raw, dict):
        raise UsageError(f"{path}: expected a JSON object of labels")
    try:
        fields: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in raw.items()}
        return MarkerMap(**fields)
    except TypeError as exc:
        raise UsageError(f"{path}: {exc}") from None


def _summary(res: Any, wall: float) -> str:
    case = res.case
    ev = case.evolution
    db = res.files.get("database.npz")
    rrd = res.files.get("review.rrd")
    lines = [
        f"[{case.case}] {len(case.demos)} demonstrations, {case.condition_sets.n_reachable} "
        f"reachable condition sets, {len(ev.reports)} generations ({ev.stop_reason}), "
        f"{len(ev.population.primitives)} primitives, {len(case.database.clusters)} regions; "
        f"{res.n_cached} of {len(res.states)} tasks from the cache; {wall:.1f} s",
        f"  database:  {db} (manifest {db.with_suffix('.json') if db else '-'})",
        f"  figures:   {', '.join(str(p) for n, p in res.files.items() if n.endswith('.png'))}",
    ]
    if rrd is not None:
        lines.append(f"  recording: {rrd}  (view: rerun {rrd})")
    if res.run_id is not None:
        lines.append(
            f"  MLflow:    run {res.run_id} in experiment pcaimit-{case.case} at "
            f"{res.tracking_uri}  (view: mlflow ui --backend-store-uri {res.tracking_uri})"
        )
    lines.append(f"  online generation: {res.online_ms:.2f} ms per target (median)")
    return "\n".join(lines)


def _quiet_mlflow() -> None:
    """MLflow configures its logger when imported; keep its INFO lines (store migration)
    out of the progress display."""
    import mlflow  # noqa: F401

    logging.getLogger("mlflow").setLevel(logging.WARNING)


def _run(args: argparse.Namespace) -> int:
    configs = _configs(args)
    if any(c.track for c in configs):
        _quiet_mlflow()
    from flows.environment import prefect_server
    from flows.pipeline import observe, run_pipeline
    from flows.runners import make_task_runner

    with prefect_server():
        logging.getLogger("distributed").setLevel(logging.WARNING)
        for cfg in configs:
            runner = make_task_runner(
                args.task_runner, workers=args.workers, dask_address=args.dask_address
            )
            t0 = time.perf_counter()
            with _Bars(cfg.name) as bars:
                observe(bars)
                res = run_pipeline(cfg, task_runner=runner)
                bars.finish_generations()
            print(_summary(res, time.perf_counter() - t0), flush=True)
    return 0


# ------------------------------------------------------------------ generate
def _generate(args: argparse.Namespace) -> int:
    import numpy as np

    from pcaimit.atomic_write import atomic_write_bytes
    from pcaimit.database import MotionDatabase

    if (args.change_at is None) != (args.new_target is None):
        raise UsageError("pcaimit generate: error: --change-at and --new-target go together")
    db = MotionDatabase.load(args.db)
    first = db.generate(np.array(args.target), q_E=args.q_e, nearest=args.nearest)
    motion = first
    if args.change_at is not None:
        if not 0.0 <= args.change_at <= float(first.t[-1]):
            raise UsageError(
                f"pcaimit generate: error: --change-at {args.change_at:g} s is outside the "
                f"motion (0 .. {first.t[-1]:g} s)"
            )
        motion = db.replan(first, args.change_at, np.array(args.new_target), nearest=args.nearest)
    if args.csv is not None:
        names = ["t", "x", "y", "z", "q_E", *db.arm.joint_names]
        rows = np.column_stack([motion.t, motion.p, motion.q])
        text = ",".join(names) + "\n" + "\n".join(",".join(f"{v:.9g}" for v in r) for r in rows)
        atomic_write_bytes(args.csv, (text + "\n").encode())
    if args.rrd is not None:
        from flows.recording import record_motion

        record_motion(
            motion,
            db,
            args.rrd,
            first=first if motion is not first else None,
            change_at=args.change_at,
        )
    end = motion.p[-1]
    n_bad = len(motion.unreachable_frames)
    print(
        f"motion to ({end[0]:.3f}, {end[1]:.3f}, {end[2]:.3f}) m, q_E {end[3]:.3f} rad: region "
        f"{motion.region}{' (nearest)' if motion.outside_workspace else ''}, "
        f"{'feasible' if motion.feasible else f'{n_bad} frames unreachable'}"
        f", torque cost {motion.torque_cost:.3f} N^2 m^2 s, {len(motion.t)} steps of "
        f"{db.dt:g} s"
    )
    for flag, path in (("csv", args.csv), ("rrd", args.rrd)):
        if path is not None:
            print(f"  {flag}: {path}" + (f"  (view: rerun {path})" if flag == "rrd" else ""))
    return 0


# ------------------------------------------------------------------ compare
def _compare(args: argparse.Namespace) -> int:
    import scipy.linalg  # noqa: F401  (load scipy's OpenBLAS before limiting it)

    from pcaimit.comparison.run import format_summary, run_comparison
    from pcaimit.comparison.threads import limit_blas_threads

    limit_blas_threads(1)
    result = run_comparison(args.out, args.shapes, quick=args.quick)
    print(format_summary(result.summary))
    print(f"wrote {len(result.files)} files to {args.out} in {result.seconds:.1f} s")
    if not args.no_track:
        _quiet_mlflow()
        from flows.tracking import default_tracking_uri, log_comparison

        uri = default_tracking_uri()
        parent, children = log_comparison(result, tracking_uri=uri, quick=args.quick)
        print(
            f"MLflow: run {parent} with {len(children)} method runs in experiment "
            f"pcaimit-lasa-comparison at {uri}  (view: mlflow ui --backend-store-uri {uri})"
        )
    return 0


# ------------------------------------------------------------------ main
def _terminate(signum: int, frame: object) -> None:
    """SIGTERM as Ctrl-C, so that the Prefect server is stopped and the MLflow run marked
    FAILED (the cache keeps every finished task: the next run resumes there)."""
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pcaimit`` console script; returns the exit status."""
    configure()
    signal.signal(signal.SIGTERM, _terminate)
    from pcaimit.errors import PcaimitError

    try:
        args = _parser().parse_args(argv)
        handler = {"run": _run, "generate": _generate, "compare": _compare}[args.command]
        return handler(args)
    except UsageError as exc:
        msg = " ".join(str(exc).split())
        print(msg if msg.startswith("pcaimit") else f"pcaimit: error: {msg}", file=sys.stderr)
        return EXIT_USAGE
    except PcaimitError as exc:
        print(f"pcaimit: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("pcaimit: interrupted (the next run resumes from the cache)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

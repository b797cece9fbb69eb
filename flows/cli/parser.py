"""The argument parser of the ``pcaimit`` command (``run``, ``generate``, ``segment``,
``server``, ``compare``).

Every option has a help text and shows its default (``pcaimit run --help``). Bad arguments
raise :class:`UsageError` (one line, exit status 2) instead of argparse's usage dump.
"""

from __future__ import annotations

import argparse
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import NoReturn

__all__ = ["UsageError", "build_parser", "package_version"]


class UsageError(Exception):
    """A bad argument or bad input data: one line on stderr, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (argparse prints the usage as well)."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: error: {message}")


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows ``(default: ...)`` after every option that has one (not after ``None`` or
    ``False``, which mean "off" or "see the help text")."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if default is None or default is False or default == argparse.SUPPRESS:
            return text
        if "(default:" in text or action.option_strings == ["-h", "--help"]:
            return text
        shown = " ".join(map(str, default)) if isinstance(default, list) else str(default)
        return f"{text} (default: {shown})".replace("%", "%%")


def package_version() -> str:
    """The installed pcaimit version (``pcaimit.__version__`` when not installed)."""
    try:
        return version("pcaimit")
    except PackageNotFoundError:  # pragma: no cover - a bare checkout on sys.path
        import pcaimit

        return pcaimit.__version__


def _add_run(sub: argparse._SubParsersAction) -> None:
    from pcaimit.evolution import EvolutionConfig

    ev = EvolutionConfig()
    thesis = EvolutionConfig(method="thesis")
    run = sub.add_parser(
        "run",
        help="the pipeline: demonstrations to a clustered database",
        description="Demonstrations to a clustered motion database (Chapter 3), tracked in "
        "MLflow and recorded for Rerun; a second run with unchanged inputs comes from the cache.",
        formatter_class=_Formatter,
    )
    run.add_argument(
        "--case",
        nargs="+",
        default=["table"],
        metavar="CASE",
        help="table, shelf, or a workspace JSON file (several: one after the other)",
    )
    run.add_argument(
        "--demos", type=Path, help="folder of capture files (default: the bundled ones)"
    )
    run.add_argument("--pattern", default="*.c3d", help="glob of the capture files in --demos")
    run.add_argument(
        "--robot",
        default="hrp2",
        help="a bundled arm (hrp2, panda) or a robot JSON: urdf, joints, frames (see README)",
    )
    run.add_argument(
        "--max-gap",
        type=int,
        default=10,
        metavar="FRAMES",
        help="longest marker occlusion gap filled by the spline (longer ones are an error)",
    )
    run.add_argument(
        "--lab-axes",
        default="identity",
        metavar="auto|identity|FILE",
        help="the capture's lab axes: auto (from the trunk markers of each file), identity "
        "(already x forward, y left, z up) or a JSON file with forward/up or a rotation",
    )
    run.add_argument(
        "--retarget-iterations",
        type=int,
        help="most iterations of the Eq. A.1 minimisation per frame (default: what the bundled "
        "arm needs, hrp2 100, panda 400; 100 for a robot JSON)",
    )
    run.add_argument(
        "--marker-map",
        type=Path,
        help="JSON: labels of shoulder, elbow, wrist, thumb, pinky (default: SHOULDER, ...)",
    )
    run.add_argument(
        "--task-runner",
        choices=["threads", "processes", "dask"],
        default="threads",
        help="where the tasks run",
    )
    run.add_argument(
        "--workers", type=int, help="threads, processes or local Dask workers (default: cores)"
    )
    run.add_argument(
        "--dask-address", help="scheduler of an existing Dask cluster, tcp://host:8786"
    )
    run.add_argument(
        "--method",
        choices=["pcaimit", "thesis"],
        default="pcaimit",
        help="evolution: pcaimit's (human-like, measured) or Eq. 3.2-3.6 as the thesis writes them",
    )
    run.add_argument(
        "--max-generations", type=int, default=ev.max_generations, help="generations at most"
    )
    run.add_argument(
        "--max-iterations",
        type=int,
        help=f"optimiser iterations per offspring (default: {ev.max_iterations} with --method "
        f"pcaimit, {thesis.max_iterations} with --method thesis)",
    )
    run.add_argument("--lam", type=float, default=ev.lam, help="ridge parameter of Eq. 2.10")
    run.add_argument("--radius", type=float, default=ev.radius, help="parent radius [m]")
    run.add_argument(
        "--online-prior",
        choices=["ridge", "gaussian"],
        default="ridge",
        help="online generation of the exported database: Eq. 2.10-2.12 or the gaussian prior",
    )
    run.add_argument(
        "--online-components",
        type=int,
        default=3,
        help="principal components per dimension used online (ridge; the thesis uses 3)",
    )
    run.add_argument("--seed", type=int, default=0, help="seed of the recorded motions' targets")
    run.add_argument("--n-check", type=int, default=200, help="targets of the online check")
    run.add_argument("--out", type=Path, default=Path("runs"), help="outputs go to OUT/<case>/")
    run.add_argument(
        "--store",
        type=Path,
        help="Prefect result store, the cache (default: .pcaimit/prefect/results)",
    )
    run.add_argument(
        "--refresh-cache",
        action="store_true",
        help="recompute every task and overwrite its cached result",
    )
    run.add_argument("--no-track", action="store_true", help="no MLflow run")
    run.add_argument(
        "--system-metrics",
        action="store_true",
        help="also log CPU and memory use to the MLflow run (every 10 s)",
    )
    run.add_argument("--no-record", action="store_true", help="no Rerun recording")


def _add_generate(sub: argparse._SubParsersAction) -> None:
    gen = sub.add_parser(
        "generate",
        help="one reaching motion from a database",
        description="One reaching motion from a database (Chapter 4), optionally re-planned "
        "to a new target mid-way (Eq. 2.13).",
        formatter_class=_Formatter,
    )
    gen.add_argument("--db", type=Path, required=True, help="database .npz written by pcaimit run")
    gen.add_argument(
        "--target",
        type=float,
        nargs=3,
        required=True,
        metavar=("X", "Y", "Z"),
        help="wrist target in the arm's base frame [m]",
    )
    gen.add_argument(
        "--q-e", type=float, help="elbow elevation at the target [rad] (default: from the cluster)"
    )
    gen.add_argument(
        "--nearest", action="store_true", help="outside the workspace: use the nearest region"
    )
    gen.add_argument("--change-at", type=float, metavar="T", help="re-plan at T [s] (Eq. 2.13)")
    gen.add_argument(
        "--new-target",
        type=float,
        nargs=3,
        metavar=("X", "Y", "Z"),
        help="the target after re-planning [m] (with --change-at)",
    )
    gen.add_argument("--csv", type=Path, help="write t, x, y, z, q_E and the joint angles")
    gen.add_argument("--rrd", type=Path, help="write a Rerun recording of the motion")


def _add_segment(sub: argparse._SubParsersAction) -> None:
    seg = sub.add_parser(
        "segment",
        help="split long captures into one file per reach",
        description="Find the rest-to-rest reaches of each capture by wrist speed and write "
        "each as <stem>_reachNN.c3d, which pcaimit run --demos reads.",
        formatter_class=_Formatter,
    )
    seg.add_argument("files", nargs="+", type=Path, help="capture files (C3D, TRC, CSV)")
    seg.add_argument("--out", type=Path, required=True, help="folder of the reach files")
    seg.add_argument(
        "--marker-map",
        type=Path,
        help="JSON: labels of the five arm points (default: SHOULDER, ...)",
    )
    seg.add_argument(
        "--max-gap", type=int, default=10, metavar="FRAMES", help="longest gap filled [frames]"
    )
    seg.add_argument(
        "--rest-speed", type=float, default=0.05, help="wrist speed below which it rests [m/s]"
    )
    seg.add_argument(
        "--min-rest", type=float, default=0.2, help="shortest rest between two reaches [s]"
    )
    seg.add_argument("--min-duration", type=float, default=0.3, help="shortest reach [s]")
    seg.add_argument("--min-distance", type=float, default=0.05, help="shortest reach path [m]")
    seg.add_argument("--pad", type=float, default=0.1, help="rest kept before and after [s]")


def _add_server(sub: argparse._SubParsersAction) -> None:
    srv = sub.add_parser(
        "server",
        help="keep a Prefect server for this folder's runs (start, stop, status)",
        description="Keep the Prefect server that pcaimit run otherwise boots for every run "
        "(9-11 s on two cores): the runs in this folder use it while it runs. It stops after "
        "--idle-minutes without a run, or with pcaimit server stop.",
        formatter_class=_Formatter,
    )
    srv.add_argument("action", choices=["start", "stop", "status"], help="what to do")
    srv.add_argument(
        "--idle-minutes",
        type=float,
        default=30.0,
        help="start: minutes without a run after which it stops itself (0: never)",
    )


def _add_compare(sub: argparse._SubParsersAction) -> None:
    cmp_ = sub.add_parser(
        "compare",
        help="LASA comparison with DMP, ProMP, GMR (MLflow runs)",
        description="The thesis's comparison (Fig. 2.3-2.6) on the LASA handwriting data: "
        "PCA reconstruction against the peer libraries.",
        formatter_class=_Formatter,
    )
    cmp_.add_argument("--out", type=Path, default=Path("runs/comparison"), help="output folder")
    cmp_.add_argument("--shapes", nargs="+", help="LASA shapes (default: all 30)")
    cmp_.add_argument(
        "--protocols",
        nargs="+",
        choices=["positions", "velocities"],
        default=["positions", "velocities"],
        help="start/goal positions only, and positions plus the demonstration's end velocities",
    )
    cmp_.add_argument("--quick", action="store_true", help="small, fast configuration")
    cmp_.add_argument("--no-track", action="store_true", help="no MLflow runs")


def build_parser() -> argparse.ArgumentParser:
    """The parser of every subcommand."""
    p = _Parser(
        prog="pcaimit",
        description="Imitation learning of arm motions with PCA (Park & Konno 2015).",
        formatter_class=_Formatter,
    )
    p.add_argument("--version", action="version", version=f"pcaimit {package_version()}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")
    _add_run(sub)
    _add_generate(sub)
    _add_segment(sub)
    _add_server(sub)
    _add_compare(sub)
    return p

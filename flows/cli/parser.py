"""The argument parser of the ``pcaimit`` command (``run``, ``generate``, ``compare``).

Bad arguments raise :class:`UsageError` (one line, exit status 2) instead of argparse's
usage dump.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import NoReturn

__all__ = ["UsageError", "build_parser"]


class UsageError(Exception):
    """A bad argument or bad input data: one line on stderr, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (argparse prints the usage as well)."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: error: {message}")


def build_parser() -> argparse.ArgumentParser:
    """The parser of every subcommand."""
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
        default=400,
        help="most iterations of the Eq. A.1 minimisation per frame",
    )
    run.add_argument(
        "--marker-map", type=Path, help="JSON: labels of shoulder, elbow, wrist, thumb, pinky"
    )
    run.add_argument("--task-runner", choices=["threads", "processes", "dask"], default="threads")
    run.add_argument("--workers", type=int, help="threads / processes / local Dask workers")
    run.add_argument("--dask-address", help="scheduler of a Dask cluster, tcp://host:8786")
    run.add_argument(
        "--method",
        choices=["pcaimit", "thesis"],
        default="pcaimit",
        help="evolution: pcaimit's (human-like, measured) or Eq. 3.2-3.6 as the thesis writes them",
    )
    run.add_argument("--max-generations", type=int)
    run.add_argument("--max-iterations", type=int, help="optimiser iterations per offspring")
    run.add_argument("--lam", type=float, help="ridge parameter of Eq. 2.10")
    run.add_argument("--radius", type=float, help="parent radius [m]")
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

    seg = sub.add_parser("segment", help="split long captures into one file per reach")
    seg.add_argument("files", nargs="+", type=Path, help="capture files (C3D, TRC, CSV)")
    seg.add_argument("--out", type=Path, required=True, help="folder of the reach files")
    seg.add_argument("--marker-map", type=Path, help="JSON: labels of the five arm points")
    seg.add_argument("--max-gap", type=int, default=10, metavar="FRAMES")
    seg.add_argument(
        "--rest-speed", type=float, default=0.05, help="wrist speed below which it rests [m/s]"
    )
    seg.add_argument(
        "--min-rest", type=float, default=0.2, help="shortest rest between reaches [s]"
    )
    seg.add_argument("--min-duration", type=float, default=0.3, help="shortest reach [s]")
    seg.add_argument("--min-distance", type=float, default=0.05, help="shortest reach path [m]")
    seg.add_argument("--pad", type=float, default=0.1, help="rest kept before and after [s]")

    cmp_ = sub.add_parser("compare", help="LASA comparison with DMP, ProMP, GMR (MLflow runs)")
    cmp_.add_argument("--out", type=Path, default=Path("runs/comparison"))
    cmp_.add_argument("--shapes", nargs="+", default=None, help="LASA shapes (default: all 30)")
    cmp_.add_argument(
        "--protocols",
        nargs="+",
        choices=["positions", "velocities"],
        default=["positions", "velocities"],
        help="start/goal positions only, and positions plus the demonstration's end velocities",
    )
    cmp_.add_argument("--quick", action="store_true", help="small, fast configuration")
    cmp_.add_argument("--no-track", action="store_true", help="no MLflow runs")
    return p

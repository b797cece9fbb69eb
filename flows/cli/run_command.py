"""``pcaimit run``: validated pipeline configurations from the arguments, then the flow.

Everything that can be checked without Prefect is checked first (arguments, robot, marker
map, workspace, every capture file), so that bad input exits with one line before any
server starts.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import logging
import os
import shutil
import sys
import textwrap
import threading
import time
from pathlib import Path
from typing import Any

from .parser import UsageError

__all__ = ["aligned_block", "pipeline_configs", "run_command", "summary"]


def _require(modules: dict[str, str]) -> None:
    """Raise :class:`UsageError` naming the extra to install if a module is missing."""
    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        extras = sorted({modules[m] for m in missing})
        raise UsageError(
            f"pcaimit: error: this command needs {', '.join(missing)}; install them with "
            f"pip install 'pcaimit[{','.join(extras)}]'"
        )


def _marker_map(path: Path | None) -> Any:
    """The marker map of ``--marker-map`` (default :data:`DEFAULT_MARKER_MAP`)."""
    from pcaimit.mocap import DEFAULT_MARKER_MAP, load_marker_map

    return DEFAULT_MARKER_MAP if path is None else load_marker_map(path)


#: Python settings named in library messages -> the flag that sets them.
FLAG_OF = {
    "max_gap": "--max-gap",
    "RetargetConfig.iterations": "--retarget-iterations",
    "nearest=True": "--nearest",
}


def flag_names(text: str) -> str:
    """A library message with the Python settings it names replaced by their flags."""
    for name, flag in FLAG_OF.items():
        text = text.replace(f"{name} = ", f"{flag} ").replace(name, flag)
    return text


def pipeline_configs(args: argparse.Namespace) -> list[Any]:
    """Validated :class:`~pcaimit_flows.config.PipelineConfig` per ``--case``, after the
    preflight of every input (:func:`pcaimit.case_study.preflight`).

    Raises:
        UsageError: a bad argument, or the preflight's problems (one line each).
        PcaimitError: a bad robot, marker map or workspace file (one line).
    """
    from dataclasses import replace

    from pcaimit.case_study import preflight
    from pcaimit.database import OnlineSettings
    from pcaimit.evolution import EvolutionConfig
    from pcaimit.retargeting import RetargetConfig
    from pcaimit.robot.compiled_kernels import kernels_for
    from pcaimit.workspace import case_for_arm, load_workspace

    from ..config import PipelineConfig, RobotSpec
    from ..runners import check_task_runner

    check_task_runner(args.task_runner, workers=args.workers, dask_address=args.dask_address)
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
    evolution = EvolutionConfig(method=args.method, **changes)
    online = OnlineSettings(n_components=args.online_components, prior=args.online_prior)
    robot = RobotSpec.parse(args.robot)
    iterations = args.retarget_iterations or robot.retarget_iterations
    retargeting = replace(RetargetConfig(), max_gap=args.max_gap, iterations=iterations)
    arm = robot.build()  # a misspelt joint or frame fails here, before any flow starts
    marker_map = _marker_map(args.marker_map)
    lab_axes = None if args.lab_axes == "identity" else args.lab_axes
    if len(args.case) > 1 and args.demos is not None:
        raise UsageError("pcaimit run: error: --demos needs a single --case")
    configs = []
    for asked in args.case:
        case = asked if robot.file is not None else case_for_arm(asked, robot.name)
        if case != asked:
            print(f"[{asked}] workspace {case}: the {asked} case placed in reach of {robot.name}")
        load_workspace(case)
        cfg = PipelineConfig(
            case=case,
            demos_dir=args.demos,
            pattern=args.pattern,
            evolution=evolution,
            retargeting=retargeting,
            lab_axes=lab_axes,
            online=online,
            robot=robot,
            marker_map=marker_map,
            out=args.out,
            store=args.store,
            seed=args.seed,
            n_check=args.n_check,
            track=not args.no_track,
            record=not args.no_record,
            system_metrics=args.system_metrics,
            refresh_cache=args.refresh_cache,
        )
        # the check's few IK solutions on the numpy path: loading the compiled kernels
        # (numba, 0.7-1.1 s) would delay the first progress line; the flow loads them
        with kernels_for("numpy"):
            report = preflight(
                cfg.demo_files(),
                case=case,
                arm=arm,
                out_dir=cfg.outputs,
                marker_map=marker_map,
                max_gap=args.max_gap,
                lab_axes=lab_axes,
                config=evolution,
            )
        if not report.ok:
            raise UsageError(*(flag_names(p.line()) for p in report.problems))
        axes = sorted({f.lab_axes for f in report.files if f.lab_axes})
        for text in axes:
            print(f"[{cfg.name}] lab axes {text}", file=sys.stderr)
        configs.append(cfg)
    return configs


def aligned_block(title: str, rows: list[tuple[str, str]], width: int | None = None) -> str:
    """``title``, then one ``  label  value`` line per row, labels padded to one column and
    long values wrapped under their own column (to ``width``, default the terminal's)."""
    width = width if width is not None else shutil.get_terminal_size((100, 24)).columns
    pad = max(len(label) for label, _ in rows) + 4
    lines = [title]
    for label, value in rows:
        wrapped = textwrap.wrap(
            value, width=max(width - pad, 30), break_on_hyphens=False, break_long_words=False
        ) or [""]
        lines.append(f"  {label:<{pad - 2}}{wrapped[0]}")
        lines.extend(" " * pad + more for more in wrapped[1:])
    return "\n".join(lines)


def summary(res: Any, wall: float, width: int | None = None) -> str:
    """The block printed at the end of a run: counts, where the outputs are, how to view."""
    case = res.case
    ev = case.evolution
    db = res.files.get("database.npz")
    rrd = res.files.get("review.rrd")
    rows = [
        ("demonstrations", str(len(case.demos))),
        ("condition sets", f"{case.condition_sets.n_reachable} reachable"),
        ("generations", str(len(ev.reports))),
        ("stopped", ev.stop_reason),
        (
            "database",
            f"{len(ev.population.primitives)} primitives in {len(case.database.clusters)} regions",
        ),
        ("online generation", f"{res.online_ms:.2f} ms per target (median)"),
        ("from the cache", f"{res.n_cached} of {len(res.states)} tasks"),
        ("database file", f"{db} (+ .json manifest)" if db else "-"),
    ]
    rows += [("figure", str(p)) for n, p in res.files.items() if n.endswith(".png")]
    if rrd is not None:
        rows.append(("recording", f"{rrd}  (view: rerun {rrd})"))
    if res.run_id is not None:
        rows.append(("MLflow run", f"{res.run_id} in experiment pcaimit-{case.case}"))
        if getattr(res, "model_uri", None):
            serve = f"mlflow models serve -m {res.model_uri} --env-manager local"
            rows.append(("MLflow model", f"{res.model_uri}  (serve: {serve})"))
        rows.append(("MLflow view", f"mlflow ui --backend-store-uri {res.tracking_uri}"))
    return aligned_block(f"[{case.case}] done in {wall:.1f} s", rows, width)


def quiet_mlflow() -> None:
    """MLflow configures its logger when imported; keep its INFO lines (store migration)
    out of the progress display."""
    import mlflow  # noqa: F401

    logging.getLogger("mlflow").setLevel(logging.WARNING)


def _say(text: str) -> None:
    """One progress line on stderr (before the bars start)."""
    print(text, file=sys.stderr, flush=True)


def run_command(args: argparse.Namespace) -> int:
    """``pcaimit run``: every case in turn, on one Prefect server.

    The temporary Prefect server (unless ``PREFECT_API_URL`` names a running server, or
    the folder has a kept one, :mod:`pcaimit_flows.kept_server`) and the MLflow tracking
    process (:mod:`pcaimit_flows.tracking_process`, unless
    ``--no-track``) are launched first, so that they boot while the inputs are checked
    (without prefect) and prefect and the flow are imported; the first progress line
    follows the check.
    """
    t0 = time.perf_counter()
    needed = {"prefect": "pipeline", "rich": "pipeline"}
    if not args.no_track:
        needed["mlflow"] = "pipeline"
    if not args.no_record:
        needed["rerun"] = "pipeline"
    if args.task_runner == "dask":
        needed["prefect_dask"] = "pipeline"
    _require(needed)
    from ..environment import TemporaryServer, outside_api_url
    from ..kept_server import find_kept_server, in_use

    outside = outside_api_url()
    # a server kept for this folder (pcaimit server start) saves the boot
    kept = None if outside else find_kept_server()
    # the server boots (8-9 s, most of it imports) while the inputs are checked and prefect
    # imported; a bad input stops it before it has even bound its port
    early = None if outside or kept else TemporaryServer.start()
    ours = early.api_url if early is not None else kept.api_url if kept is not None else None
    if ours is not None:
        # before prefect is imported: Prefect's settings of import time are all that the
        # threads it starts itself see (the process pool's event forwarding); without the
        # URL there, that thread started an ephemeral server of its own, left running
        os.environ["PREFECT_API_URL"] = ours
    stack = contextlib.ExitStack()  # the MLflow tracking process, closed last
    if kept is not None:
        stack.enter_context(in_use(kept))  # its idle timer waits for this run
        stack.callback(os.environ.pop, "PREFECT_API_URL", None)
    try:
        tracking = None
        if not args.no_track:
            # MLflow is imported in the tracking process meanwhile (tracking_process)
            from ..tracking_process import launch_shared

            tracking = stack.enter_context(launch_shared())
        try:
            configs = pipeline_configs(args)
        except BaseException:
            if early is not None:
                early.abandon()  # a refused command leaves nothing behind
                os.environ.pop("PREFECT_API_URL", None)
            raise
        if tracking is not None and any(c.track for c in configs):
            tracking.open()  # the store opens (or is created) once the inputs are good
        names = ", ".join(c.name for c in configs)
        if kept is not None:
            where = f"the folder's kept Prefect server {kept.api_url}"
        elif outside:
            where = f"Prefect server {outside}"
        else:
            where = "starting a temporary Prefect server"
        what = "prefect, and mlflow beside it" if tracking is not None else "prefect"
        _say(f"[{names}] inputs checked; {where}, loading {what} ...")
        try:
            return _run(args, configs, early, t0)
        finally:
            if early is not None:
                early.stop()
                os.environ.pop("PREFECT_API_URL", None)
    finally:
        stack.close()


#: Modules every flow run imports on first use: Prefect's parameter encoding and its
#: visualisation check at the flow's call (0.25 and 0.02 s measured after prefect and the
#: flow on the 2-core machine).
EVERY_RUN = ("fastapi.encoders", "prefect.utilities.visualization")

#: Modules only a run that computes imports: the offspring and online kernels, matplotlib
#: for the figures, Rerun for the recording (0.86 and 0.79 s for the last two). Imported
#: ahead only in a folder whose result store is still empty: in a cached run they cost
#: CPU while the server boots and are never used (with them always imported, a cached
#: shelf run took 26.0 / 26.6 s against 23.2 / 25.2 s for the tree before, and 4-5 s more
#: CPU, two alternating rounds of bench_pipeline).
COMPUTING = (
    "pcaimit.evolution.offspring_kernels",
    "pcaimit.database.online_kernel",
    "matplotlib.figure",
    "matplotlib.backends.backend_agg",
    "pcaimit_flows.recording",
)


def _computes(cfg: Any) -> bool:
    """Whether the run of ``cfg`` will compute (rather than take from the cache): its
    result store holds nothing yet, or ``--refresh-cache``. A guess for what to import
    ahead, nothing more."""
    from ..environment import result_store

    store = cfg.store or result_store()
    return bool(cfg.refresh_cache) or not (store.is_dir() and any(store.iterdir()))


def warm_up_modules(configs: list[Any]) -> list[str]:
    """What to import while a temporary server boots for the runs of ``configs``:
    :data:`EVERY_RUN`, and :data:`COMPUTING` if one of them will compute (Rerun only if
    one records)."""
    names = list(EVERY_RUN)
    if any(_computes(c) for c in configs):
        record = any(c.record for c in configs)
        names += [n for n in COMPUTING if record or n != "pcaimit_flows.recording"]
    return names


class _WarmUp(threading.Thread):
    """Loads the compiled kernels of the runs' arms
    (:func:`pcaimit.robot.load_kernels.load_kernels`, and for a run that will compute those
    of the offspring too, :func:`pcaimit.evolution.offspring.load_offspring_kernels`);
    then, while a temporary server is
    still booting, imports :data:`EVERY_RUN` and, for a run that will compute
    (:func:`_computes`), :data:`COMPUTING`, one by one: this process has nothing else to
    do then, and each of those imports held the GIL in the flow. :meth:`server_ready`
    stops the imports and waits for the one under way, so that the flow never imports
    beside it (two threads importing modules that import each other can see a module
    half made). An error here is the flow's to report, when it builds the arm or imports
    the module itself."""

    def __init__(self, configs: list[Any], *, imports: bool) -> None:
        super().__init__(name="pcaimit-warm-up", daemon=True)
        self.configs = configs
        self.imports = imports
        self._stop_imports = threading.Event()
        self._importing = threading.Lock()

    def run(self) -> None:
        from pcaimit.evolution.offspring import load_offspring_kernels
        from pcaimit.robot.load_kernels import load_kernels

        for cfg in self.configs:
            load = load_offspring_kernels if _computes(cfg) else load_kernels
            with contextlib.suppress(Exception):
                load(cfg.robot.build())
        if not self.imports:
            return
        for name in warm_up_modules(self.configs):
            with self._importing:
                if self._stop_imports.is_set():
                    return
                with contextlib.suppress(Exception):
                    importlib.import_module(name)

    def server_ready(self) -> None:
        """No import is started after this; returns once the one under way is done."""
        self._stop_imports.set()
        with self._importing:
            pass


def _run(args: argparse.Namespace, configs: list[Any], early: Any, t0: float) -> int:
    from ..environment import prefect_server, route_prefect_console_to_log
    from ..pipeline import run_pipeline
    from ..progress import observe
    from ..runners import make_task_runner
    from .bars import Bars

    route_prefect_console_to_log()
    t_imports = time.perf_counter() - t0
    # the compiled kernels load (1-2.5 s), and the flow's later imports are done, while a
    # temporary server finishes booting
    warm = _WarmUp(configs, imports=early is not None)
    warm.start()
    with prefect_server(started=early) as api:
        warm.server_ready()
        _say(
            f"[{', '.join(c.name for c in configs)}] Prefect API {api} ready "
            f"({time.perf_counter() - t0:.1f} s; imports done at {t_imports:.1f} s)"
        )
        logging.getLogger("distributed").setLevel(logging.WARNING)
        for cfg in configs:
            runner = make_task_runner(
                args.task_runner, workers=args.workers, dask_address=args.dask_address
            )
            t1 = time.perf_counter()
            with Bars(cfg.name) as bars:
                observe(bars)
                res = run_pipeline(cfg, task_runner=runner)
                bars.finish_generations()
            print(summary(res, time.perf_counter() - t1), flush=True)
        if early is not None:
            _say(
                f"[{', '.join(c.name for c in configs)}] stopping the temporary Prefect server "
                "(pcaimit server start keeps one for the next runs in this folder)"
            )
    return 0

"""The Prefect flow of a case study: demonstrations to clustered database, tracked and recorded.

Tasks (each a call into :mod:`pcaimit` plus bookkeeping)::

    ingest(file)                 read + validate one capture file     per demonstration
    retarget(markers)            Section 3.1                          per demonstration
    condition-sets(workspace)    Section 3.2.1                        once
    plan-generation-<g>          offspring_tasks                      per generation
    offspring-<g>-cs<j>          make_offspring (Eq. 3.2-3.6)         per condition set, in parallel
    select-survivors-<g>         select_survivors (3.2.4)             per generation
    export                       MotionDatabase.from_primitives (3.3) once

Every task caches across runs on the *content* of its inputs and the code version
(:mod:`flows.fingerprint`), in a project-local result store: a second run with unchanged
inputs is served from the cache, a changed capture file re-runs its own ingestion and
retargeting and whatever depends on the demonstrations, and a run stopped in generation
``g`` resumes there (generations before it, and the offspring of ``g`` that finished,
come from the cache). The offspring are matched to their condition set by index, so the
database is the same bit for bit whichever task runner computed them.

Run it with :func:`run_pipeline` (or the ``pcaimit run`` command); :func:`pipeline` is the
flow itself and needs a Prefect API (see :func:`flows.environment.prefect_server`).
"""

from __future__ import annotations

import json
import shutil
import tempfile
import time
from collections.abc import Sequence
from contextvars import ContextVar
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray
from prefect import flow, task, unmapped
from prefect.context import TaskRunContext
from prefect.futures import as_completed
from prefect.states import State
from prefect.task_runners import TaskRunner

from flows.environment import result_store
from flows.fingerprint import code_version, fingerprint
from pcaimit.case_study import DEMOS_DIR, CaseStudyResult, common_start, demonstration_primitives
from pcaimit.case_study_report import write_case_outputs
from pcaimit.database import MotionDatabase
from pcaimit.errors import InvalidValueError, PcaimitError
from pcaimit.evolution import (
    EvolutionConfig,
    EvolutionResult,
    GenerationReport,
    OffspringResult,
    OffspringTask,
    Population,
    Primitive,
    make_offspring,
    offspring_tasks,
    select_survivors,
    termination_reason,
)
from pcaimit.mocap import DEFAULT_MARKER_MAP, MarkerMap, MarkerSet, read_markers
from pcaimit.mocap.retargeting import RetargetConfig, RetargetedDemo, retarget
from pcaimit.robot import Arm
from pcaimit.workspace import ConditionSets, find_condition_sets, load_workspace
from pcaimit.workspace.regions import Workspace

__all__ = [
    "PipelineConfig",
    "PipelineObserver",
    "PipelineResult",
    "RobotSpec",
    "check_demo_files",
    "observe",
    "pipeline",
    "run_pipeline",
]


# ------------------------------------------------------------------ configuration
@dataclass(frozen=True)
class RobotSpec:
    """A 7-DOF arm from a URDF (:meth:`pcaimit.robot.Arm.from_urdf`); ``urdf=None`` is the
    bundled HRP-2-like arm (:meth:`Arm.default`).

    Attributes:
        urdf: the URDF file.
        joints: the 7 revolute joints, shoulder to wrist.
        shoulder, elbow, wrist: frames at the shoulder centre, on the elbow axis, at the
            wrist centre.
        thumb, pinky: frames on the hand (needed by the retargeting, Eq. A.2).
        rest_posture: 7 angles in [rad], or ``None`` for zeros clipped into the limits.
    """

    urdf: Path | None = None
    joints: tuple[str, ...] = ()
    shoulder: str = "shoulder"
    elbow: str = "elbow"
    wrist: str = "wrist"
    thumb: str | None = "thumb"
    pinky: str | None = "pinky"
    rest_posture: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if self.urdf is not None and len(self.joints) != 7:
            raise InvalidValueError(
                f"robot {self.urdf}: expected 7 arm joints, got {len(self.joints)}"
            )

    @classmethod
    def from_dict(cls, raw: dict[str, Any], base: Path = Path()) -> RobotSpec:
        """From a JSON object (``urdf`` relative to ``base``)."""
        known = {f for f in cls.__dataclass_fields__}
        unknown = sorted(set(raw) - known)
        if unknown:
            raise InvalidValueError(f"robot: unknown fields {unknown}; expected {sorted(known)}")
        urdf = raw.get("urdf")
        rest = raw.get("rest_posture")
        return cls(
            urdf=None if urdf is None else base / str(urdf),
            joints=tuple(str(j) for j in raw.get("joints", ())),
            shoulder=str(raw.get("shoulder", "shoulder")),
            elbow=str(raw.get("elbow", "elbow")),
            wrist=str(raw.get("wrist", "wrist")),
            thumb=raw.get("thumb", "thumb"),
            pinky=raw.get("pinky", "pinky"),
            rest_posture=None if rest is None else tuple(float(v) for v in rest),
        )

    def build(self) -> Arm:
        """The :class:`Arm`."""
        if self.urdf is None:
            return Arm.default()
        return Arm.from_urdf(
            self.urdf,
            joints=self.joints,
            shoulder=self.shoulder,
            elbow=self.elbow,
            wrist=self.wrist,
            thumb=self.thumb,
            pinky=self.pinky,
            rest_posture=self.rest_posture,
        )


@dataclass(frozen=True)
class PipelineConfig:
    """Everything a pipeline run depends on (validated on creation).

    Attributes:
        case: ``"table"``, ``"shelf"`` or a workspace JSON file
            (:func:`pcaimit.workspace.load_workspace`).
        demos_dir: folder of capture files; default ``data/demos/<case>``.
        pattern: glob of the capture files in ``demos_dir``.
        evolution: settings of the evolution (Chapter 3).
        retargeting: settings of the retargeting (Section 3.1).
        marker_map: labels of the five arm points in the capture files.
        robot: the arm.
        out: outputs go to ``out/<case name>/`` (database, figures, report, recording).
        store: Prefect's result store (the cache); default ``.pcaimit/prefect/results``
            under the working directory.
        seed: seed of the random targets of the motions in the recording.
        n_check: targets of the online check (:func:`pcaimit.case_study_report.online_check`).
        track: log the run to MLflow (:mod:`flows.tracking`).
        tracking_uri: MLflow tracking URI; default ``MLFLOW_TRACKING_URI`` or
            ``sqlite:///mlflow.db`` in the working directory.
        record: write the Rerun recording ``review.rrd``.
        task_runner: name of the task runner, for the records only.
    """

    case: str = "table"
    demos_dir: Path | None = None
    pattern: str = "*.c3d"
    evolution: EvolutionConfig = field(default_factory=EvolutionConfig)
    retargeting: RetargetConfig = field(default_factory=RetargetConfig)
    marker_map: MarkerMap = DEFAULT_MARKER_MAP
    robot: RobotSpec = field(default_factory=RobotSpec)
    out: Path = Path("runs")
    store: Path | None = None
    seed: int = 0
    n_check: int = 200
    track: bool = True
    tracking_uri: str | None = None
    record: bool = True
    task_runner: str = "threads"

    def __post_init__(self) -> None:
        if not self.case:
            raise InvalidValueError("case: expected 'table', 'shelf' or a workspace JSON file")
        if self.n_check < 1:
            raise InvalidValueError(f"n_check: expected >= 1, got {self.n_check!r}")

    @property
    def name(self) -> str:
        """The case's name: ``case`` itself, or the stem of a workspace file."""
        return Path(self.case).stem if self.case.endswith(".json") else self.case

    @property
    def demo_folder(self) -> Path:
        """``demos_dir`` or the bundled demonstrations of the case."""
        return self.demos_dir if self.demos_dir is not None else DEMOS_DIR / self.name

    def demo_files(self) -> list[Path]:
        """The capture files, sorted by name (absolute paths).

        Raises:
            PcaimitError: no such folder, or no file matching ``pattern``.
        """
        folder = self.demo_folder
        if not folder.is_dir():
            raise PcaimitError(f"{folder}: no such folder of demonstrations")
        files = sorted((p.resolve() for p in folder.glob(self.pattern)), key=lambda p: p.name)
        if not files:
            raise PcaimitError(f"{folder}: no files matching {self.pattern!r}")
        return files

    @property
    def outputs(self) -> Path:
        """``out/<name>``."""
        return self.out / self.name


@dataclass(frozen=True)
class PipelineResult:
    """What a pipeline run produced.

    Attributes:
        case: the result as :mod:`pcaimit.case_study` has it (demos, condition sets,
            evolution with its history, database).
        files: the files written, by name (database, manifest, figures, report, recording).
        states: final state name of every task run, by task run name (``"Cached"`` or
            ``"Completed"``).
        run_id: the MLflow run, or ``None`` when not tracked.
        tracking_uri: where the MLflow run is.
        online_ms: median time of one online generation (target to joint trajectory) over
            the targets of the online check, [ms].
        seconds: wall time per stage in [s].
    """

    case: CaseStudyResult
    files: dict[str, Path]
    states: dict[str, str]
    run_id: str | None
    tracking_uri: str | None
    online_ms: float
    seconds: dict[str, float]

    @property
    def n_cached(self) -> int:
        """Task runs served from the cache."""
        return sum(s == "Cached" for s in self.states.values())


# ------------------------------------------------------------------ progress
class PipelineObserver(Protocol):
    """Progress callbacks (the command line draws bars with them)."""

    def stage(self, name: str, total: int) -> None:
        """A stage with ``total`` steps begins."""

    def advance(self, name: str) -> None:
        """One step of stage ``name`` is done."""

    def generation(self, report: GenerationReport, cached: bool) -> None:
        """A generation is done."""


class _Silent:
    def stage(self, name: str, total: int) -> None:
        pass

    def advance(self, name: str) -> None:
        pass

    def generation(self, report: GenerationReport, cached: bool) -> None:
        pass


_SILENT = _Silent()
_OBSERVER: ContextVar[PipelineObserver] = ContextVar("pcaimit_observer", default=_SILENT)


def current_observer() -> PipelineObserver:
    """The observer of this context (a function, so that the flow, which Dask pickles by
    value, does not reference the unpicklable ``ContextVar`` itself)."""
    return _OBSERVER.get()


def observe(observer: PipelineObserver) -> Any:
    """Make ``observer`` receive the progress of the pipeline runs of this context;
    returns the token for ``_OBSERVER.reset``."""
    return _OBSERVER.set(observer)


# ------------------------------------------------------------------ cache keys
def content_key(context: TaskRunContext, parameters: dict[str, Any]) -> str:
    """Cache key: task name, code version and the content of every parameter."""
    return f"{context.task.name}-{fingerprint(code_version(), context.task.name, parameters)}"


_CACHED = {"cache_key_fn": content_key, "persist_result": True, "cache_expiration": None}


# ------------------------------------------------------------------ validation
def check_demo_files(files: Sequence[Path], marker_map: MarkerMap) -> list[MarkerSet]:
    """Read every capture file and check that the marker map finds the arm points.

    Raises:
        MocapFormatError, MarkerNotFoundError: the first bad file (message names it).
    """
    out = []
    for path in files:
        markers = read_markers(path)
        marker_map.file_labels(markers)
        out.append(markers)
    return out


# ------------------------------------------------------------------ tasks
@task(name="ingest", task_run_name="ingest-{path.name}", **_CACHED)  # type: ignore[call-overload]
def ingest(path: Path, marker_map: MarkerMap) -> MarkerSet:
    """Read one capture file and check it has the mapped markers."""
    return check_demo_files([path], marker_map)[0]


@task(name="retarget", task_run_name="retarget-{markers.source.name}", **_CACHED)  # type: ignore[call-overload]
def retarget_demo(
    markers: MarkerSet, arm: Arm, config: RetargetConfig, marker_map: MarkerMap
) -> RetargetedDemo:
    """Section 3.1 on one demonstration."""
    return retarget(markers, arm, marker_map=marker_map, config=config)


@task(name="condition-sets", **_CACHED)  # type: ignore[call-overload]
def condition_sets(workspace: Workspace, arm: Arm) -> ConditionSets:
    """Condition sets of the workspace and their reachability."""
    return find_condition_sets(workspace, arm)


@task(name="demonstration-primitives", **_CACHED)  # type: ignore[call-overload]
def demo_primitives(demos: tuple[RetargetedDemo, ...], arm: Arm) -> tuple[Primitive, ...]:
    """The demonstrations as primitives (IK of ``p``, torque cost)."""
    return demonstration_primitives(demos, arm)


@task(name="plan-generation", task_run_name="plan-generation-{generation}", **_CACHED)  # type: ignore[call-overload]
def plan_generation(
    population: Population,
    cs: ConditionSets,
    config: EvolutionConfig,
    arm: Arm,
    start: NDArray[np.float64],
    generation: int,
) -> tuple[list[OffspringTask], int]:
    """The independent offspring tasks of ``generation`` and how many sets wait."""
    return offspring_tasks(population, cs, config, arm, start)


def _offspring_name() -> str:
    from prefect.runtime import task_run

    t = task_run.parameters["task"]
    return f"offspring-{t.generation}-cs{t.index}"


@task(name="offspring", task_run_name=_offspring_name, **_CACHED)  # type: ignore[call-overload]
def offspring(task: OffspringTask, config: EvolutionConfig, arm: Arm, dt: float) -> OffspringResult:
    """One offspring (Eq. 3.2-3.6)."""
    return make_offspring(task, config=config, arm=arm, dt=dt)


@task(name="select-survivors", task_run_name="select-survivors-{generation}", **_CACHED)  # type: ignore[call-overload]
def survivors(
    population: Population,
    tasks: list[OffspringTask],
    results: list[OffspringResult],
    waiting: int,
    generation: int,
) -> tuple[Population, GenerationReport]:
    """Survivor selection (Section 3.2.4) and the generation's report."""
    return select_survivors(population, tasks, results, waiting=waiting)


@task(name="export", **_CACHED)  # type: ignore[call-overload]
def export(
    trajectories: NDArray[np.float64],
    workspace: Workspace,
    start: NDArray[np.float64],
    dt: float,
    arm: Arm,
    metadata: dict[str, Any],
) -> MotionDatabase:
    """The clustered database (Section 3.3)."""
    return MotionDatabase.from_primitives(
        trajectories, workspace, start=start, dt=dt, arm=arm, metadata=metadata
    )


# ------------------------------------------------------------------ helpers of the flow
def _value(state: State[Any], name: str, states: dict[str, str]) -> Any:
    states[name] = str(state.name)
    return state.result()


def _publish(staging: Path, target: Path) -> dict[str, Path]:
    """Move every file of ``staging`` into ``target`` (``os.replace`` each), remove staging."""
    target.mkdir(parents=True, exist_ok=True)
    files = {}
    for path in sorted(staging.iterdir()):
        dest = target / path.name
        path.replace(dest)
        files[path.name] = dest
    shutil.rmtree(staging, ignore_errors=True)
    return files


# ------------------------------------------------------------------ the flow
@flow(name="pcaimit-pipeline", validate_parameters=False, log_prints=False)
def pipeline(case: str = "table", config: PipelineConfig | None = None) -> PipelineResult:
    """Demonstrations of ``case`` to a clustered database, tracked in MLflow, recorded in Rerun.

    Args:
        case: ``"table"``, ``"shelf"`` or a workspace JSON file (overrides ``config.case``).
        config: everything else; default :class:`PipelineConfig`.

    Returns:
        :class:`PipelineResult`. The outputs are in ``config.out/<case>`` only if the run
        completed (written to a staging folder first).
    """
    config = replace(config or PipelineConfig(), case=case)
    observer = current_observer()
    store = (config.store or result_store()).resolve()
    seconds: dict[str, float] = {}
    states: dict[str, str] = {}
    arm = config.robot.build()
    workspace = load_workspace(config.case)
    files = config.demo_files()
    tracker = None
    if config.track:
        from flows.tracking import RunTracker

        tracker = RunTracker.start(
            config, arm, n_demos=len(files), tracking_uri=config.tracking_uri
        )
    t0 = time.perf_counter()
    try:
        opts: dict[str, Any] = {"result_storage": store}
        # ---- ingestion and retargeting, one task per file, in parallel
        observer.stage("retargeting", len(files))
        read = ingest.with_options(**opts)
        fit = retarget_demo.with_options(**opts)
        ingested = [read.submit(f, config.marker_map) for f in files]
        retargeted = [fit.submit(m, arm, config.retargeting, config.marker_map) for m in ingested]
        names = {}
        for f, fi, fr in zip(files, ingested, retargeted, strict=True):
            names[fi.task_run_id] = f"ingest-{f.name}"
            names[fr.task_run_id] = f"retarget-{f.name}"
        for _ in as_completed(retargeted):
            observer.advance("retargeting")
        for fut in [*ingested, *retargeted]:
            fut.wait()
            states[names[fut.task_run_id]] = str(fut.state.name)
        demos = tuple(fut.result() for fut in retargeted)
        prims = _value(
            demo_primitives.with_options(**opts)(demos, arm, return_state=True),
            "demonstration-primitives",
            states,
        )
        cs = _value(
            condition_sets.with_options(**opts)(workspace, arm, return_state=True),
            "condition-sets",
            states,
        )
        start = common_start(demos)
        dt = demos[0].dt
        t1 = time.perf_counter()
        seconds["ingestion"] = t1 - t0
        # ---- evolution: plan, offspring in parallel on the task runner, survivors
        population = Population(prims, (None,) * cs.n_reachable, 0)
        history = [population]
        reports: list[GenerationReport] = []
        if tracker is not None:
            tracker.log_start(population)
        observer.stage("generations", config.evolution.max_generations)
        plan = plan_generation.with_options(**opts)
        make = offspring.with_options(**opts)
        select = survivors.with_options(**opts)
        while True:
            g = population.generation + 1
            tasks, waiting = _value(
                plan(population, cs, config.evolution, arm, start, g, return_state=True),
                f"plan-generation-{g}",
                states,
            )
            futures = make.map(tasks, unmapped(config.evolution), unmapped(arm), unmapped(dt))
            results = []
            for t, fut in zip(tasks, futures, strict=True):
                fut.wait()
                states[f"offspring-{g}-cs{t.index}"] = str(fut.state.name)
                results.append(fut.result())
            sel_state = select(population, tasks, results, waiting, g, return_state=True)
            new, report = _value(sel_state, f"select-survivors-{g}", states)
            if report.accepted > 0:  # as pcaimit.evolution.evolve: an idle generation is dropped
                population = new
                history.append(population)
            reports.append(report)
            if tracker is not None:
                tracker.log_generation(report)
            observer.generation(report, sel_state.name == "Cached")
            stop = termination_reason(reports, config.evolution)
            if stop is not None:
                break
        kept = tuple(r for r in reports if r.accepted > 0)
        evolution = EvolutionResult(population, kept, stop, tuple(history))
        t2 = time.perf_counter()
        seconds["evolution"] = t2 - t1
        # ---- export
        metadata = {
            "case": config.name,
            "config": config.evolution.to_dict(),
            "stop_reason": stop,
            "code_version": code_version(),
        }
        P = np.stack([p.p for p in population.primitives])
        database = _value(
            export.with_options(**opts)(P, workspace, start, dt, arm, metadata, return_state=True),
            "export",
            states,
        )
        t3 = time.perf_counter()
        seconds["export"] = t3 - t2
        seconds["total"] = t3 - t0
        result = CaseStudyResult(
            case=config.name,
            workspace=workspace,
            demos=demos,
            condition_sets=cs,
            evolution=evolution,
            database=database,
            seconds=seconds,
        )
        # ---- outputs: staged, then published
        observer.stage("outputs", 1)
        config.out.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{config.name}.partial-", dir=config.out))
        try:
            write_case_outputs(result, staging, n_check=config.n_check)
            report = json.loads((staging / "report.json").read_text())
            online = float(report["online_check"]["median_ms"])
            if config.record:
                from flows.recording import record_run

                record_run(result, staging / "review.rrd", seed=config.seed)
            written = _publish(staging, config.outputs)
        finally:
            shutil.rmtree(staging, ignore_errors=True)
        observer.advance("outputs")
        seconds["outputs"] = time.perf_counter() - t3
        run_id = uri = None
        if tracker is not None:
            tracker.finish(result, written, online_ms=online, states=states)
            run_id, uri = tracker.run_id, tracker.tracking_uri
        return PipelineResult(
            case=result,
            files=written,
            states=states,
            run_id=run_id,
            tracking_uri=uri,
            online_ms=online,
            seconds=seconds,
        )
    except BaseException:
        if tracker is not None:
            tracker.fail()
        raise


def run_pipeline(
    config: PipelineConfig,
    *,
    task_runner: TaskRunner[Any] | None = None,
    return_state: bool = False,
) -> Any:
    """Run :func:`pipeline` on ``task_runner`` (default: threads, one per core).

    Needs a Prefect API: wrap it in :func:`flows.environment.prefect_server`.
    """
    from flows.runners import make_task_runner

    runner = task_runner if task_runner is not None else make_task_runner("threads")
    flow_ = pipeline.with_options(task_runner=runner)
    if return_state:
        return flow_(config.case, config, return_state=True)
    return flow_(config.case, config)

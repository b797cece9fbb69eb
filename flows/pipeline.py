"""The Prefect flow of a case study: demonstrations to clustered database, tracked and recorded.

The flow is :func:`pcaimit.case_study.run_case` taken apart into cached tasks
(:mod:`pcaimit_flows.tasks`): it calls the library's steps in the same order, and hands
the library's evolution driver (:func:`pcaimit.evolution.evolve`) a ``map_fn`` that runs
the offspring of a generation as one cached task per worker of the task runner (a batch
each). The outputs (files, online check, recording) are a cached task too. A second run
with unchanged inputs is served from the cache and recomputes nothing; a changed capture
file re-runs its own retargeting and whatever depends on the demonstrations; a run
stopped in generation ``g`` resumes there (the batches that finished come from the cache).
The offspring are matched to their condition set by index, so the database is the same
bit for bit whichever task runner, and however many batches, computed them.

Run it with :func:`run_pipeline` (or the ``pcaimit run`` command); :func:`pipeline` is the
flow itself and needs a Prefect API (see :func:`pcaimit_flows.environment.prefect_server`).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from prefect import flow
from prefect.context import FlowRunContext
from prefect.futures import PrefectFuture
from prefect.task_runners import TaskRunner

from pcaimit.atomic_write import atomic_write_bytes, staged_directory
from pcaimit.case_study import (
    CaseOutputs,
    CaseStudyResult,
    evolve_case,
    read_demonstrations,
    retarget_demonstrations,
)
from pcaimit.evolution import GenerationReport, Population
from pcaimit.human_likeness import generation_summary
from pcaimit.workspace import load_workspace

from .cache_keys import locking_policy
from .config import PipelineConfig
from .environment import result_store
from .progress import current_observer
from .runners import runner_workers
from .signed_results import store_options
from .tasks import (
    PrefectMap,
    condition_sets_task,
    export_task,
    offspring_layout,
    offspring_task,
    outputs_task,
    parameter_wrapper,
    retarget_task,
    set_up_case_task,
)

__all__ = ["PipelineResult", "pipeline", "run_pipeline"]


@dataclass(frozen=True)
class PipelineResult:
    """What a pipeline run produced.

    Attributes:
        case: the result as :mod:`pcaimit.case_study` has it (demos, condition sets,
            evolution with its history, database).
        outputs: what :func:`pcaimit.case_study.write_case_outputs` wrote (report, online
            check), with the paths where the files were published.
        files: every file published, by name (database, manifest, figures, report,
            recording).
        states: final state name of every task run, by task run name (``"Cached"`` or
            ``"Completed"``).
        run_id: the MLflow run, or ``None`` when not tracked.
        tracking_uri: where the MLflow run is.
        seconds: wall time per stage in [s].
        model_uri: the registered model version of the database
            (``models:/pcaimit-<case>/<version>``), or ``None`` when not tracked.
    """

    case: CaseStudyResult
    outputs: CaseOutputs
    files: dict[str, Path]
    states: dict[str, str]
    run_id: str | None
    tracking_uri: str | None
    seconds: dict[str, float]
    model_uri: str | None = None

    @property
    def n_cached(self) -> int:
        """Task runs served from the cache."""
        return sum(s == "Cached" for s in self.states.values())

    @property
    def online_ms(self) -> float:
        """Median time of one online generation (target to joint trajectory), [ms]."""
        return self.outputs.online_check.median_ms


def _value(future: PrefectFuture[Any], name: str, states: dict[str, str]) -> Any:
    future.wait()
    states[name] = str(future.state.name)
    return future.result()


def _runner_name() -> str:
    ctx = FlowRunContext.get()
    return type(ctx.task_runner).__name__ if ctx is not None else "unknown"


def _workers() -> int:
    """Tasks the flow's task runner runs at once (the offspring batches per generation)."""
    ctx = FlowRunContext.get()
    return runner_workers(ctx.task_runner) if ctx is not None else 1


@flow(name="pcaimit-pipeline", validate_parameters=False, log_prints=False)
def pipeline(config: PipelineConfig) -> PipelineResult:
    """Demonstrations of ``config.case`` to a clustered database, tracked in MLflow, recorded
    in Rerun.

    Returns:
        :class:`PipelineResult`. The outputs are in ``config.outputs`` only if the run
        completed (written to a staging folder first).
    """
    observer = current_observer()
    store = (config.store or result_store()).resolve()
    opts: dict[str, Any] = {
        # signed records of the project's own types, no pickle (signed_results)
        **store_options(store),
        # two runs in one folder compute each task once: the second waits for the lock
        "cache_policy": locking_policy(store / ".locks"),
    }
    if config.refresh_cache:
        opts["refresh_cache"] = True
    seconds: dict[str, float] = {}
    states: dict[str, str] = {}
    ctx = FlowRunContext.get()
    # the large parameters are not walked by Prefect on the flow's own thread pool
    as_is = parameter_wrapper(ctx.task_runner if ctx is not None else None)
    arm = config.robot.build()
    workspace = load_workspace(config.case)
    files = config.demo_files()
    tracker = None
    if config.track:
        from .tracking_process import RemoteRunTracker

        # MLflow runs in a process of its own (tracking_process): the run starts there while
        # the demonstrations are retargeted, and the flow waits for it only at the end
        tracker = RemoteRunTracker.start(
            config,
            arm.name,
            n_demos=len(files),
            task_runner=_runner_name(),
            tracking_uri=config.tracking_uri,
            files=files,
        )
    t0 = time.perf_counter()
    try:
        # ---- ingestion and retargeting (Section 3.1), one task per file
        observer.stage("reading, retargeting", len(files))
        # reading is milliseconds per file (the command's preflight has read them all
        # already): in this process, where the files are; a task run would cost more
        recordings = read_demonstrations(files, config.marker_map)
        demos = retarget_demonstrations(
            recordings,
            arm,
            marker_map=config.marker_map,
            config=config.retargeting,
            lab_axes=config.lab_axes,
            map_fn=PrefectMap(
                retarget_task,
                states,
                lambda m: f"retarget-{m.source.name}",
                on_done=lambda: observer.advance("reading, retargeting"),
                options=opts,
            ),
        )
        observer.stage("condition sets, primitives", 2)
        cs = _value(
            condition_sets_task.with_options(**opts).submit(as_is(workspace), as_is(arm)),
            "condition-sets",
            states,
        )
        observer.advance("condition sets, primitives")
        setup = _value(
            set_up_case_task.with_options(**opts).submit(
                config.name, as_is(workspace), as_is(demos), as_is(arm), as_is(cs)
            ),
            "set-up-case",
            states,
        )
        observer.advance("condition sets, primitives")
        t1 = time.perf_counter()
        seconds["ingestion"] = t1 - t0
        # ---- evolution (Chapter 3): the library's driver, offspring as cached tasks
        if tracker is not None:
            tracker.log_start(Population(setup.primitives, (None,) * cs.n_reachable, 0))
        observer.stage("generations", config.evolution.max_generations)
        n_batches, threads = offspring_layout(
            ctx.task_runner if ctx is not None else None, _workers(), config.offspring_batches
        )
        offspring_map = PrefectMap(
            offspring_task,
            states,
            lambda t, k, n: f"offspring-{t.generation}-{k}of{n}",
            on_progress=lambda items, done: observer.offspring(
                items[0].generation, done, len(items)
            ),
            options=opts,
            batch=n_batches,
            wrap=as_is,
            threads=threads,
        )

        demonstrations = np.stack([d.p for d in demos])

        def on_generation(report: GenerationReport, population: Population) -> None:
            if tracker is not None:
                human = generation_summary(
                    population, report.generation, setup.dt, demonstrations=demonstrations
                )
                tracker.log_generation(report, human)
            observer.generation(report, offspring_map.last_cached)

        evolution = evolve_case(
            setup, config.evolution, arm, map_fn=offspring_map, on_generation=on_generation
        )
        t2 = time.perf_counter()
        seconds["evolution"] = t2 - t1
        # ---- export (Section 3.3)
        observer.stage("export", 1)
        database = _value(
            export_task.with_options(**opts).submit(
                as_is(setup), config.evolution, as_is(evolution), as_is(arm), config.online
            ),
            "export",
            states,
        )
        observer.advance("export")
        if tracker is not None:
            tracker.prepare(database)  # the model's kernels load there while outputs are made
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
        # ---- outputs: computed (or taken from the cache) as bytes, staged, then published
        observer.stage("outputs", 1)
        made = _value(
            outputs_task.with_options(**opts).submit(
                as_is(replace(result, seconds={})),
                config.n_check,
                config.record,
                config.seed,
                arm.urdf_path,
            ),
            "outputs",
            states,
        )
        report = dict(made.outputs.report)
        report["seconds"] = dict(seconds)  # this run's stage times, not the cached ones
        contents = dict(made.contents)
        contents["report.json"] = json.dumps(report, indent=2).encode()
        with staged_directory(config.outputs) as staging:
            for name, data in contents.items():
                atomic_write_bytes(staging / name, data)
        published = {name: config.outputs / name for name in sorted(contents)}
        outputs = replace(
            made.outputs, files={n: published[n] for n in made.outputs.files}, report=report
        )
        observer.advance("outputs")
        seconds["outputs"] = time.perf_counter() - t3
        run_id = uri = model = None
        if tracker is not None:
            observer.stage("MLflow: metrics, artifacts, model", 1)
            tracker.finish(result, outputs, published, states=states)
            observer.advance("MLflow: metrics, artifacts, model")
            run_id, uri, model = tracker.run_id, tracker.tracking_uri, tracker.model_uri
        return PipelineResult(
            case=result,
            outputs=outputs,
            files=published,
            states=states,
            run_id=run_id,
            tracking_uri=uri,
            seconds=seconds,
            model_uri=model,
        )
    except BaseException as exc:
        if tracker is not None:
            tracker.fail(exc)
        raise


def run_pipeline(
    config: PipelineConfig,
    *,
    task_runner: TaskRunner[Any] | None = None,
    return_state: bool = False,
) -> Any:
    """Run :func:`pipeline` on ``task_runner`` (default: threads, one per core).

    Needs a Prefect API: wrap it in :func:`pcaimit_flows.environment.prefect_server`.
    """
    from .runners import make_task_runner

    runner = task_runner if task_runner is not None else make_task_runner("threads")
    flow_ = pipeline.with_options(task_runner=runner)
    if return_state:
        return flow_(config, return_state=True)
    return flow_(config)

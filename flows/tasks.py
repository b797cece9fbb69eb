"""The Prefect tasks of the pipeline: each a call into :mod:`pcaimit.case_study` and nothing else.

::

    retarget-<file>        retarget (Section 3.1)               per demonstration, in parallel
                           (the files are read in the flow: milliseconds each)
    condition-sets         find_condition_sets (3.2.1)          once
    set-up-case            set_up_case: demonstration primitives once
    offspring-<g>-<k>of<n> make_offspring (Eq. 3.2-3.6)         a batch of condition sets,
                                                                one batch per worker
    export                 export_database (3.3)                once
    outputs                write_case_outputs, record_run       once: files as bytes

Every task caches across runs on the content of its inputs and the code version
(:mod:`pcaimit_flows.cache_keys`). The two fanned-out steps are the library's own
``map_fn`` hooks (:func:`pcaimit.case_study.retarget_demonstrations`,
:func:`pcaimit.evolution.evolve`): :class:`PrefectMap` runs the library's work function
on each item as a cached task run, or, for the offspring, on batches of items (one task
run costs tens of milliseconds of orchestration, as much as an offspring; a batch per
worker and generation keeps the cache per generation and batch, so a stopped run resumes
in the generation it stopped with the same number of workers).
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from prefect import task, unmapped
from prefect.futures import as_completed
from prefect.utilities.annotations import BaseAnnotation, opaque

from pcaimit.blas_threads import limit_worker_blas_threads
from pcaimit.case_study import (
    CaseOutputs,
    CaseSetup,
    CaseStudyResult,
    export_database,
    set_up_case,
    write_case_outputs,
)
from pcaimit.database import MotionDatabase, OnlineSettings
from pcaimit.evolution import EvolutionConfig, EvolutionResult, OffspringResult, OffspringTask
from pcaimit.mocap import MarkerSet
from pcaimit.retargeting import RetargetedDemo
from pcaimit.robot import Arm
from pcaimit.workspace import ConditionSets, find_condition_sets
from pcaimit.workspace.regions import Workspace

from .cache_keys import CACHED
from .progress import current_observer
from .runners import runs_in_flow_process

__all__ = [
    "OutputFiles",
    "PrefectMap",
    "as_is",
    "batches",
    "condition_sets_task",
    "export_task",
    "offspring_layout",
    "offspring_task",
    "outputs_task",
    "parameter_wrapper",
    "retarget_task",
    "set_up_case_task",
]


def as_is(value: Any) -> Any:
    """``value`` as a task parameter that Prefect hands over without walking through it
    (``prefect.utilities.annotations.opaque``). At each submit Prefect walks every
    parameter, down to each array of each dataclass, for futures to wait for, and once
    more when the task starts, to resolve them: 44 ms for the table case's
    ``EvolutionResult`` and 60 ms for its ``CaseStudyResult`` each time, in the flow's
    process. The pipeline's parameters hold no future. The task (and its cache key) sees
    the value itself. Only for a thread pool of the flow's process: see
    :func:`parameter_wrapper`."""
    return opaque(value)


def _the_value(value: Any) -> Any:
    return value


def parameter_wrapper(task_runner: Any) -> Callable[[Any], Any]:
    """:func:`as_is` for Prefect's ``ThreadPoolTaskRunner``, the identity for any other
    runner (prefect-dask walks the parameters itself, and hands an annotation over to the
    task as the plain tuple it is made of; the process pool pickles them anyway)."""
    return as_is if runs_in_flow_process(task_runner) else _the_value


def _retarget_name() -> str:
    from prefect.runtime import task_run

    return f"retarget-{task_run.parameters['item'].source.name}"


@task(name="retarget", task_run_name=_retarget_name, **CACHED)
def retarget_task(work: Callable[[MarkerSet], RetargetedDemo], item: MarkerSet) -> RetargetedDemo:
    """Section 3.1 on one recording: ``work`` is the library's retargeting function."""
    return work(item)


@task(name="condition-sets", **CACHED)
def condition_sets_task(workspace: Workspace, arm: Arm) -> ConditionSets:
    """Condition sets of the workspace and their reachability (Section 3.2.1)."""
    return find_condition_sets(workspace, arm)


@task(name="set-up-case", **CACHED)
def set_up_case_task(
    case: str,
    workspace: Workspace,
    demos: tuple[RetargetedDemo, ...],
    arm: Arm,
    condition_sets: ConditionSets,
) -> CaseSetup:
    """The demonstrations as primitives, with the condition sets."""
    return set_up_case(case, workspace, demos, arm, condition_sets=condition_sets)


def _offspring_name() -> str:
    from prefect.runtime import task_run

    items = task_run.parameters["items"]
    if isinstance(items, BaseAnnotation):  # the parameters as submitted: as_is(items)
        items = items.unwrap()
    k, n = task_run.parameters["part"]
    return f"offspring-{items[0].generation}-{k}of{n}"


@task(name="offspring", task_run_name=_offspring_name, **CACHED)
def offspring_task(
    work: Callable[[OffspringTask], OffspringResult],
    items: tuple[OffspringTask, ...],
    part: tuple[int, int],
    threads: int = 1,
) -> tuple[OffspringResult, ...]:
    """A batch of offspring (Eq. 3.2-3.6), ``part = (k, n)``: the ``k``-th of ``n`` batches
    of a generation; ``work`` is the library's ``make_offspring``, run on ``threads``
    threads of the task's process (the compiled objective releases the GIL), the results
    in the order of ``items``, each finished one reported to the context's observer
    (:func:`pcaimit_flows.progress.current_observer`). In a worker process (the
    processes runner, Dask) BLAS runs on one thread (``limit_worker_blas_threads``; in
    the flow's own process the library's ``evolve`` limits it)."""
    limit_worker_blas_threads()
    if threads <= 1 or len(items) <= 1:
        return tuple(work(item) for item in items)
    from concurrent.futures import ThreadPoolExecutor
    from concurrent.futures import as_completed as finished

    # the progress of the batch, to the observer of this context: on the threads runner the
    # task runs in the flow's process, and the batch is the whole generation
    observer = current_observer()
    with ThreadPoolExecutor(min(threads, len(items)), thread_name_prefix="offspring") as pool:
        futures = [pool.submit(work, item) for item in items]
        try:
            for done, future in enumerate(finished(futures), start=1):
                future.result()  # an offspring that failed fails the batch at once
                observer.offspring(items[0].generation, done, len(items))
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)  # the ones not started yet: not
            raise
        return tuple(f.result() for f in futures)


def offspring_layout(task_runner: Any, workers: int, batches: int | None) -> tuple[int, int]:
    """How a generation's offspring become task runs: ``(batches, threads per batch)``.

    ``batches`` given (``PipelineConfig.offspring_batches``): that many, each on one
    thread. Otherwise, on Prefect's ``ThreadPoolTaskRunner`` (the flow's own process), one
    task run per generation on ``workers`` threads: every task run costs the Prefect
    server three events to record (Pending, Running, Completed; the server of a cold table
    run recorded 139 events, and 12 task runs fewer took its CPU from 11.2 to 10.4 s on the
    2-core reference machine), while threads of one task compute as fast as the same
    threads in separate task runs. On any other runner (the
    processes runner, Dask), one batch per worker, each on one thread, to spread the
    generation over the workers."""
    if batches is not None:
        return batches, 1
    if runs_in_flow_process(task_runner):
        return 1, max(1, workers)
    return max(1, workers), 1


def batches(items: list[Any], n: int) -> list[list[int]]:
    """Indices of ``items`` in ``min(n, len(items))`` batches, dealt round-robin (item ``i``
    to batch ``i mod n``), so that neighbouring condition sets, of similar cost, spread
    over the workers."""
    k = max(1, min(n, len(items)))
    return [list(range(b, len(items), k)) for b in range(k)]


@task(name="export", **CACHED)
def export_task(
    setup: CaseSetup,
    config: EvolutionConfig,
    evolution: EvolutionResult,
    arm: Arm,
    online: OnlineSettings,
) -> MotionDatabase:
    """The clustered database (Section 3.3)."""
    return export_database(setup, config, evolution, arm, online=online)


@dataclass(frozen=True)
class OutputFiles:
    """What :func:`outputs_task` produced: the files' bytes, by file name, and the typed
    values (:class:`pcaimit.case_study.CaseOutputs`, its ``files`` by name only)."""

    contents: dict[str, bytes]
    outputs: CaseOutputs


@task(name="outputs", **CACHED)
def outputs_task(
    result: CaseStudyResult, n_check: int, record: bool, seed: int, urdf: Path | None
) -> OutputFiles:
    """The outputs of a case (:func:`pcaimit.case_study.write_case_outputs`: database,
    figures, ``report.json`` with its online check) and, with ``record``, the review
    recording (:func:`pcaimit_flows.recording.record_run`), as bytes. ``result`` comes
    without its stage times (they are not an input of the outputs: the flow writes this
    run's into ``report.json``)."""
    with tempfile.TemporaryDirectory(prefix="pcaimit-outputs-") as tmp:
        folder = Path(tmp)
        outputs = write_case_outputs(result, folder, n_check=n_check)
        names = sorted(outputs.files)
        if record:
            from .recording import record_run

            names.append(record_run(result, folder / "review.rrd", seed=seed, urdf=urdf).name)
        contents = {name: (folder / name).read_bytes() for name in names}
    return OutputFiles(contents, replace(outputs, files={n: Path(n) for n in outputs.files}))


class PrefectMap:
    """A ``map_fn`` for the library: ``work(item)`` for every item as a cached task run,
    or for batches of items.

    Args:
        step: the task (:func:`retarget_task`, or :func:`offspring_task` with ``batch``).
        states: receives the final state name of every task run, by run name.
        name: the run name of an item (as the task's ``task_run_name`` gives it); with
            ``batch``, of a batch: ``name(items, k, n)``.
        on_done: called once per finished item (progress).
        on_progress: called with the items and the number finished, first with 0, then
            whenever a task run finishes (progress inside a generation).
        options: task options (the result store, the cache policy).
        batch: the number of batches per call (the workers), or ``None`` for one task run
            per item.
        wrap: applied to each batch of items before it is submitted
            (:func:`parameter_wrapper`).
        threads: the threads of each batch (the step's ``threads`` parameter), with
            ``batch``.
    """

    def __init__(
        self,
        step: Any,
        states: dict[str, str],
        name: Callable[..., str],
        *,
        on_done: Callable[[], None] | None = None,
        on_progress: Callable[[list[Any], int], None] | None = None,
        options: dict[str, Any] | None = None,
        batch: int | None = None,
        wrap: Callable[[Any], Any] = _the_value,
        threads: int = 1,
    ) -> None:
        self._step = step.with_options(**(options or {}))
        self._states = states
        self._name = name
        self._on_done = on_done
        self._on_progress = on_progress
        self._batch = batch
        self._wrap = wrap
        self._threads = threads
        self.last_cached = True

    def __call__(self, work: Callable[[Any], Any], items: Iterable[Any]) -> list[Any]:
        items = list(items)
        if self._batch is None:
            groups = [[i] for i in range(len(items))]
            futures = self._step.map(unmapped(work), items)
            names = [self._name(item) for item in items]
        else:
            groups = batches(items, self._batch)
            futures = [
                self._step.submit(
                    work,
                    self._wrap(tuple(items[i] for i in group)),
                    (k + 1, len(groups)),
                    self._threads,
                )
                for k, group in enumerate(groups)
            ]
            names = [
                self._name(items[group[0]], k + 1, len(groups)) for k, group in enumerate(groups)
            ]
        if self._on_progress is not None and items:
            self._on_progress(items, 0)
            size = {id(f): len(g) for f, g in zip(futures, groups, strict=True)}
            done = 0
            for fut in as_completed(list(futures)):
                done += size[id(fut)]
                self._on_progress(items, done)
        results: list[Any] = [None] * len(items)
        cached = True
        for group, run_name, fut in zip(groups, names, futures, strict=True):
            fut.wait()
            state = str(fut.state.name)
            self._states[run_name] = state
            cached = cached and state == "Cached"
            value = fut.result()
            for i, res in zip(group, [value] if self._batch is None else value, strict=True):
                results[i] = res
                if self._on_done is not None:
                    self._on_done()
        self.last_cached = cached
        return results

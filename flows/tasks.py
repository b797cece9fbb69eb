"""The Prefect tasks of the pipeline: each a call into :mod:`pcaimit.case_study` and nothing else.

::

    read-<file>            read_demonstrations, one file        per demonstration
    retarget-<file>        retarget (Section 3.1)               per demonstration, in parallel
    condition-sets         find_condition_sets (3.2.1)          once
    set-up-case            set_up_case: demonstration primitives once
    offspring-<g>-cs<j>    make_offspring (Eq. 3.2-3.6)         per condition set, in parallel
    export                 export_database (3.3)                once

Every task caches across runs on the content of its inputs and the code version
(:mod:`pcaimit_flows.cache_keys`). The two fanned-out steps are the library's own
``map_fn`` hooks (:func:`pcaimit.case_study.retarget_demonstrations`,
:func:`pcaimit.evolution.evolve`): :class:`PrefectMap` runs the library's work function
on each item as a cached task run.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from prefect import task, unmapped
from prefect.futures import as_completed

from pcaimit.case_study import (
    CaseSetup,
    export_database,
    read_demonstrations,
    set_up_case,
)
from pcaimit.database import MotionDatabase, OnlineSettings
from pcaimit.evolution import EvolutionConfig, EvolutionResult, OffspringResult, OffspringTask
from pcaimit.mocap import MarkerMap, MarkerSet
from pcaimit.retargeting import RetargetedDemo
from pcaimit.robot import Arm
from pcaimit.workspace import ConditionSets, find_condition_sets
from pcaimit.workspace.regions import Workspace

from .cache_keys import CACHED

__all__ = [
    "PrefectMap",
    "condition_sets_task",
    "export_task",
    "offspring_task",
    "read_task",
    "retarget_task",
    "set_up_case_task",
]


@task(name="read", task_run_name="read-{path.name}", **CACHED)
def read_task(path: Path, marker_map: MarkerMap) -> MarkerSet:
    """Read one capture file and check that it has the mapped markers."""
    return read_demonstrations([path], marker_map)[0]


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

    item = task_run.parameters["item"]
    return f"offspring-{item.generation}-cs{item.index}"


@task(name="offspring", task_run_name=_offspring_name, **CACHED)
def offspring_task(
    work: Callable[[OffspringTask], OffspringResult], item: OffspringTask
) -> OffspringResult:
    """One offspring (Eq. 3.2-3.6): ``work`` is the library's ``make_offspring``."""
    return work(item)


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


class PrefectMap:
    """A ``map_fn`` for the library: ``work(item)`` for every item as a cached task run.

    Args:
        step: the task (:func:`retarget_task` or :func:`offspring_task`).
        states: receives the final state name of every task run, by run name.
        name: the run name of an item (as the task's ``task_run_name`` gives it).
        on_done: called once per finished item (progress).
        on_progress: called with the items and the number finished, first with 0, then
            after each item in the order they finish (progress inside a generation).
        options: task options (the result store, the cache policy).
    """

    def __init__(
        self,
        step: Any,
        states: dict[str, str],
        name: Callable[[Any], str],
        *,
        on_done: Callable[[], None] | None = None,
        on_progress: Callable[[list[Any], int], None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> None:
        self._step = step.with_options(**(options or {}))
        self._states = states
        self._name = name
        self._on_done = on_done
        self._on_progress = on_progress
        self.last_cached = True

    def __call__(self, work: Callable[[Any], Any], items: Iterable[Any]) -> list[Any]:
        items = list(items)
        futures = self._step.map(unmapped(work), items)
        if self._on_progress is not None and items:
            self._on_progress(items, 0)
            for done, _ in enumerate(as_completed(list(futures)), start=1):
                self._on_progress(items, done)
        results = []
        cached = True
        for item, fut in zip(items, futures, strict=True):
            fut.wait()
            state = str(fut.state.name)
            self._states[self._name(item)] = state
            cached = cached and state == "Cached"
            results.append(fut.result())
            if self._on_done is not None:
                self._on_done()
        self.last_cached = cached
        return results

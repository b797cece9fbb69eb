"""A case study as the steps the library and the Prefect flow share (Chapter 4).

``run_case`` = :func:`find_capture_files` + :func:`read_demonstrations` +
:func:`retarget_demonstrations` (Section 3.1), :func:`set_up_case` (demonstration
primitives, condition sets), :func:`evolve_case` (Chapter 3) and :func:`export_database`
(Section 3.3). The flow of ``pcaimit_flows`` calls the same functions, each as a cached
Prefect task, and hands its own ``map`` to the two steps that fan out, so that no step
exists twice.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from pcaimit.case_study.demonstrations import (
    Mapper,
    bundled_demo_folder,
    demonstration_primitives,
    find_capture_files,
    read_demonstrations,
    retarget_demonstrations,
)
from pcaimit.case_study.result import CaseSetup, CaseStudyResult
from pcaimit.database import MotionDatabase, OnlineSettings
from pcaimit.evolution import (
    EvolutionConfig,
    EvolutionResult,
    GenerationCallback,
    MapFunction,
    evolve,
)
from pcaimit.mocap import DEFAULT_MARKER_MAP, MarkerMap
from pcaimit.retargeting import RetargetConfig, RetargetedDemo
from pcaimit.robot import Arm
from pcaimit.workspace import ConditionSets, find_condition_sets, load_workspace
from pcaimit.workspace.regions import Workspace

__all__ = [
    "case_name",
    "database_metadata",
    "evolve_case",
    "export_database",
    "run_case",
    "set_up_case",
]


def case_name(case: str | Path) -> str:
    """The name of a case: a bundled case's own (``"table"``), or a workspace file's stem."""
    text = str(case)
    return Path(text).stem if text.endswith(".json") else text


def set_up_case(
    case: str,
    workspace: Workspace,
    demos: tuple[RetargetedDemo, ...],
    arm: Arm,
    *,
    condition_sets: ConditionSets | None = None,
) -> CaseSetup:
    """The demonstrations as primitives and the workspace's condition sets (Section 3.2.1).

    Args:
        case: the case's name.
        workspace: its workspace.
        demos: the retargeted demonstrations.
        arm: the robot.
        condition_sets: already computed condition sets (the flow caches them on their
            own); default :func:`find_condition_sets` of ``workspace``.
    """
    cs = find_condition_sets(workspace, arm) if condition_sets is None else condition_sets
    return CaseSetup(case, workspace, demos, demonstration_primitives(demos, arm), cs)


def evolve_case(
    setup: CaseSetup,
    config: EvolutionConfig,
    arm: Arm,
    *,
    map_fn: MapFunction | None = None,
    on_generation: GenerationCallback | None = None,
) -> EvolutionResult:
    """The evolution of the case's database (:func:`pcaimit.evolution.evolve`)."""
    return evolve(
        setup.primitives,
        setup.condition_sets,
        config,
        arm,
        start=setup.start,
        dt=setup.dt,
        map_fn=map_fn,
        on_generation=on_generation,
    )


def database_metadata(
    setup: CaseSetup, config: EvolutionConfig, evolution: EvolutionResult
) -> dict[str, Any]:
    """What the database records of its making: case, evolution settings, stop reason."""
    return {"case": setup.case, "config": config.to_dict(), "stop_reason": evolution.stop_reason}


def export_database(
    setup: CaseSetup,
    config: EvolutionConfig,
    evolution: EvolutionResult,
    arm: Arm,
    *,
    online: OnlineSettings | None = None,
) -> MotionDatabase:
    """The clustered database of the final population (Section 3.3), with the settings of
    its online generation (default ``OnlineSettings()``: ridge, 3 components)."""
    P = np.stack([p.p for p in evolution.population.primitives])
    return MotionDatabase.from_primitives(
        P,
        setup.workspace,
        start=setup.start,
        dt=setup.dt,
        arm=arm,
        metadata=database_metadata(setup, config, evolution),
        online=online,
    )


def run_case(
    case: str,
    *,
    arm: Arm | None = None,
    config: EvolutionConfig | None = None,
    demos_dir: Path | None = None,
    pattern: str = "*.c3d",
    marker_map: MarkerMap = DEFAULT_MARKER_MAP,
    retargeting: RetargetConfig | None = None,
    online: OnlineSettings | None = None,
    map_fn: Mapper | None = None,
    offspring_map_fn: MapFunction | None = None,
    on_generation: GenerationCallback | None = None,
) -> CaseStudyResult:
    """Run one case study end to end (ingestion, evolution, export).

    Args:
        case: ``"table"``, ``"shelf"`` or a workspace JSON file
            (:func:`pcaimit.workspace.load_workspace`).
        arm: the robot; default :meth:`Arm.default`.
        config: evolution settings; default :class:`EvolutionConfig`.
        demos_dir: folder of capture files; default the bundled demonstrations of ``case``.
        pattern: glob of the capture files.
        marker_map: labels of the five arm points in the files.
        retargeting: retargeting settings; default ``RetargetConfig()``.
        online: settings of the exported database's online generation.
        map_fn: ``map``-like callable for the retargeting and, unless
            ``offspring_map_fn`` is given, the offspring of a generation
            (``ProcessPoolExecutor.map``).
        offspring_map_fn: ``map``-like callable for the offspring of a generation; default
            ``map_fn``. With the compiled kernels in use, a ``ThreadPoolExecutor``'s is the
            faster on one machine: the objective releases the GIL, and the kernels are
            loaded once instead of once per worker process (``python -m
            pcaimit.case_study`` retargets in processes and evolves in threads).
        on_generation: called after every generation.
    """
    arm = Arm.default() if arm is None else arm
    config = EvolutionConfig() if config is None else config
    workspace = load_workspace(case)
    name = case_name(case)
    t0 = time.perf_counter()
    files = find_capture_files(demos_dir or bundled_demo_folder(name), pattern)
    recordings = read_demonstrations(files, marker_map)
    demos = retarget_demonstrations(
        recordings, arm, marker_map=marker_map, config=retargeting, map_fn=map_fn
    )
    setup = set_up_case(name, workspace, demos, arm)
    t1 = time.perf_counter()
    evolution = evolve_case(
        setup,
        config,
        arm,
        map_fn=map_fn if offspring_map_fn is None else offspring_map_fn,
        on_generation=on_generation,
    )
    t2 = time.perf_counter()
    database = export_database(setup, config, evolution, arm, online=online)
    t3 = time.perf_counter()
    return CaseStudyResult(
        case=name,
        workspace=workspace,
        demos=demos,
        condition_sets=setup.condition_sets,
        evolution=evolution,
        database=database,
        seconds={"ingestion": t1 - t0, "evolution": t2 - t1, "export": t3 - t2, "total": t3 - t0},
    )

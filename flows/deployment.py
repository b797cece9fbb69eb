"""The Prefect deployments of the two case studies: a flow with plain parameters.

:func:`pipeline` takes a :class:`~pcaimit_flows.config.PipelineConfig`, which a deployment
cannot store; :func:`case_flow` takes JSON parameters (the case, the folders, the
evolution's main settings), builds the configuration and runs :func:`pipeline` as its
subflow. ``flows/prefect.yaml`` declares the deployments
``pcaimit-case/table`` and ``pcaimit-case/shelf`` for a ``process`` work pool ``pcaimit``::

    prefect work-pool create pcaimit --type process
    prefect deploy --all                      # from the repository's top folder
    prefect worker start --pool pcaimit       # in another shell
    prefect deployment run pcaimit-case/table -p max_generations=3

Relative paths in the parameters are relative to the worker's working directory (the
deployment's ``pull`` step sets it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from prefect import flow

from pcaimit.database import OnlineSettings
from pcaimit.evolution import EvolutionConfig
from pcaimit.retargeting import RetargetConfig
from pcaimit.workspace import case_for_arm

from .config import PipelineConfig, RobotSpec
from .pipeline import pipeline

__all__ = ["case_config", "case_flow"]


def case_config(
    case: str = "table",
    *,
    demos_dir: str | None = None,
    out: str = "runs",
    store: str | None = None,
    max_generations: int | None = None,
    max_iterations: int | None = None,
    method: str = "pcaimit",
    robot: str = "hrp2",
    online_prior: str = "ridge",
    online_components: int = 3,
    seed: int = 0,
    n_check: int = 200,
    track: bool = True,
    tracking_uri: str | None = None,
    record: bool = True,
    refresh_cache: bool = False,
) -> PipelineConfig:
    """The :class:`PipelineConfig` of :func:`case_flow`'s parameters (``None``: the
    default of :class:`~pcaimit.evolution.EvolutionConfig` or of the case)."""
    changes: dict[str, Any] = {
        k: v
        for k, v in {"max_generations": max_generations, "max_iterations": max_iterations}.items()
        if v is not None
    }
    spec = RobotSpec.parse(robot)
    return PipelineConfig(
        case=case if spec.file is not None else case_for_arm(case, spec.name),
        demos_dir=None if demos_dir is None else Path(demos_dir),
        evolution=EvolutionConfig(method=method, **changes),  # type: ignore[arg-type]
        robot=spec,
        retargeting=RetargetConfig(iterations=spec.retarget_iterations),
        online=OnlineSettings(n_components=online_components, prior=online_prior),  # type: ignore[arg-type]
        out=Path(out),
        store=None if store is None else Path(store),
        seed=seed,
        n_check=n_check,
        track=track,
        tracking_uri=tracking_uri,
        record=record,
        refresh_cache=refresh_cache,
    )


@flow(name="pcaimit-case", log_prints=True)
def case_flow(
    case: str = "table",
    demos_dir: str | None = None,
    out: str = "runs",
    store: str | None = None,
    max_generations: int | None = None,
    max_iterations: int | None = None,
    method: str = "pcaimit",
    robot: str = "hrp2",
    online_prior: str = "ridge",
    online_components: int = 3,
    seed: int = 0,
    n_check: int = 200,
    track: bool = True,
    tracking_uri: str | None = None,
    record: bool = True,
    refresh_cache: bool = False,
) -> dict[str, str]:
    """One case study, from plain parameters (a deployment's): the pipeline as a subflow.

    Returns:
        the published files by name (paths as strings) and the MLflow run id (``run_id``).
    """
    config = case_config(
        case,
        demos_dir=demos_dir,
        out=out,
        store=store,
        max_generations=max_generations,
        max_iterations=max_iterations,
        method=method,
        robot=robot,
        online_prior=online_prior,
        online_components=online_components,
        seed=seed,
        n_check=n_check,
        track=track,
        tracking_uri=tracking_uri,
        record=record,
        refresh_cache=refresh_cache,
    )
    result = pipeline(config)
    print(
        f"[{config.name}] {len(result.case.evolution.population.primitives)} primitives in "
        f"{len(result.case.database.clusters)} regions; {result.n_cached} of "
        f"{len(result.states)} tasks from the cache; outputs in {config.outputs}"
    )
    files = {name: str(path) for name, path in result.files.items()}
    if result.run_id is not None:
        files["run_id"] = result.run_id
    return files

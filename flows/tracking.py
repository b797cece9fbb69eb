"""MLflow tracking of pipeline runs and of the LASA comparison.

The store is ``MLFLOW_TRACKING_URI`` or ``sqlite:///mlflow.db`` in the working directory.
Each case has its experiment ``pcaimit-<case>``; with a local sqlite store its artifacts go
to ``mlartifacts/pcaimit-<case>`` beside ``mlflow.db``, set explicitly (MLflow would
otherwise pick ``./mlruns`` relative to whatever directory the process runs in).
Everything is logged through :class:`mlflow.tracking.MlflowClient` with an explicit run id
(MLflow's active run is thread-local; the pipeline's tasks run on other threads or
machines). Look at it with::

    mlflow ui --backend-store-uri sqlite:///mlflow.db
"""

from __future__ import annotations

import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd
from mlflow.entities import Metric, Param, RunTag, ViewType
from mlflow.tracking import MlflowClient

from .run_metrics import (
    failure,
    final_metrics,
    final_tags,
    generation_metrics,
    run_params,
    start_metrics,
)
from .stale_runs import mark_stale_runs, process_tags
from .tracking_context import context_tags, demonstrations_input, now_ms
from .tracking_uri import artifact_root, default_tracking_uri

if TYPE_CHECKING:
    from pcaimit.case_study import CaseOutputs, CaseStudyResult
    from pcaimit.comparison.run import ComparisonResult
    from pcaimit.database import MotionDatabase
    from pcaimit.evolution import GenerationReport, Population
    from pcaimit.human_likeness import HumanLikenessSummary

    from .config import PipelineConfig

__all__ = [
    "RunTracker",
    "artifact_root",
    "default_tracking_uri",
    "experiment_id",
    "log_comparison",
    "open_store",
]


#: Held while a store opens (:func:`open_store`).
_OPENING = threading.Lock()


def open_store(tracking_uri: str | None = None) -> None:
    """Open the MLflow store of ``tracking_uri`` (default :func:`default_tracking_uri`): its
    imports, schema check and engine, 1.8 s on a 2-core machine. A new local sqlite store
    starts as a copy of the template of this MLflow version instead of running every
    migration (:mod:`pcaimit_flows.tracking_database`: 1.4 s of CPU less). MLflow keeps one
    store per URI, so the client that :meth:`RunTracker.start` makes later finds it open;
    ``pcaimit run`` calls this in the tracking process while the Prefect server boots.
    Calls are serialised (a second call waits for the first), so a new store is created
    once, not by two threads at a time."""
    from .tracking_database import TrackingDatabase

    uri = tracking_uri or default_tracking_uri()
    with _OPENING:
        plan = TrackingDatabase.prepare(uri)
        try:
            MlflowClient(tracking_uri=uri).search_experiments(max_results=1)
        except Exception:  # a copy of the template that this MLflow refuses: the default way
            if not plan.refused():
                raise
            _forget_engine(uri)
            MlflowClient(tracking_uri=uri).search_experiments(max_results=1)
        plan.opened()


def _forget_engine(uri: str) -> None:
    """Drop MLflow's pooled engine of ``uri``: its connections still read the store file
    that was removed."""
    from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

    engines = getattr(SqlAlchemyStore, "_engine_map", {})
    engine = engines.pop(uri, None)
    if engine is not None:
        engine.dispose()


def _code_version() -> str:
    from .cache_keys import code_version

    return code_version()


def experiment_id(client: MlflowClient, name: str, tracking_uri: str) -> str:
    """The experiment ``name``, created with a project-local artifact location if new."""
    exp = client.get_experiment_by_name(name)
    if exp is not None:
        return str(exp.experiment_id)
    root = artifact_root(tracking_uri)
    location = None if root is None else (root / name).as_uri()
    return str(client.create_experiment(name, artifact_location=location))


def _run_name(client: MlflowClient, experiment: str, config: PipelineConfig) -> str:
    """``<case> #<n> <date time> lam=.. r=.. m=..``: ``n`` counts the runs of the experiment."""
    n = len(client.search_runs([experiment], max_results=10_000, run_view_type=ViewType.ALL)) + 1
    ev = config.evolution
    stamp = datetime.now().strftime("%Y-%m-%d %H:%M:%S")
    return f"{config.name} #{n} {stamp} lam={ev.lam:g} r={ev.radius:g} m={ev.n_components}"


@dataclass
class RunTracker:
    """One MLflow run of one pipeline run, logged from this process.

    The pipeline's flow logs through :class:`pcaimit_flows.tracking_process.RemoteRunTracker`,
    which runs one of these in a process of its own; the values logged are built by
    :mod:`pcaimit_flows.run_metrics` either way.

    Attributes:
        client: the MLflow client.
        run_id: the run.
        tracking_uri: the store.
        model_uri: ``models:/pcaimit-<case>/<version>`` once :meth:`finish` registered the
            database, else ``None``.
    """

    client: MlflowClient
    run_id: str
    tracking_uri: str
    monitor: Any = field(default=None, repr=False)
    model_uri: str | None = None

    @classmethod
    def start(
        cls,
        config: PipelineConfig,
        robot: str,
        *,
        n_demos: int,
        task_runner: str,
        tracking_uri: str | None = None,
        files: Sequence[Path] = (),
        owner: Mapping[str, str] | None = None,
        code: str | None = None,
    ) -> RunTracker:
        """Create the run in experiment ``pcaimit-<case>``: a readable, distinct name
        (:func:`_run_name`), the context tags (:func:`context_tags`), the parameters
        (:func:`pcaimit_flows.run_metrics.run_params`; ``robot``: the arm's name,
        ``task_runner``: the class name of the flow's task runner), the owning process
        (``owner``, default this one: :func:`~pcaimit_flows.stale_runs.process_tags`; runs of
        dead processes of this host are first marked KILLED), the capture ``files`` as its
        dataset input (:func:`demonstrations_dataset`), and, if ``config.system_metrics``,
        MLflow's system metrics (CPU, memory) every 10 s. ``code``: the code version
        (default :func:`pcaimit_flows.cache_keys.code_version`, which imports Prefect)."""
        uri = tracking_uri or default_tracking_uri()
        open_store(uri)  # at once if the command has opened it; waits if it is opening it
        client = MlflowClient(tracking_uri=uri)
        mark_stale_runs(client)  # runs of killed processes: KILLED, not RUNNING forever
        exp = experiment_id(client, f"pcaimit-{config.name}", uri)
        owner_tags = dict(process_tags() if owner is None else owner)
        run = client.create_run(
            exp,
            run_name=_run_name(client, exp, config),
            tags=context_tags({"case": config.name, "task_runner": task_runner, **owner_tags}),
        )
        params = run_params(
            config,
            robot=robot,
            n_demos=n_demos,
            task_runner=task_runner,
            code_version=code if code is not None else _code_version(),
        )
        client.log_batch(run.info.run_id, params=[Param(k, v) for k, v in params.items()])
        if files:
            inputs = [demonstrations_input(files, name=f"{config.name}-demonstrations")]
            client.log_inputs(run.info.run_id, datasets=inputs)
        monitor = None
        if config.system_metrics:
            from mlflow.system_metrics.system_metrics_monitor import SystemMetricsMonitor

            monitor = SystemMetricsMonitor(run.info.run_id, sampling_interval=10, tracking_uri=uri)
            monitor.start()
        return cls(client, run.info.run_id, uri, monitor)

    def _stop_monitor(self) -> None:
        if self.monitor is not None:
            self.monitor.finish()
            self.monitor = None

    def log_metrics(self, values: Mapping[str, float], step: int) -> None:
        """Log ``values`` at ``step``, timestamped now."""
        ms = now_ms()
        self.client.log_batch(
            self.run_id, metrics=[Metric(k, float(v), ms, step) for k, v in values.items()]
        )

    def log_start(self, population: Population) -> None:
        """Generation 0 (the demonstrations) of the per-generation metrics
        (:func:`pcaimit_flows.run_metrics.start_metrics`)."""
        self.log_metrics(start_metrics(population), 0)

    def log_generation(
        self, report: GenerationReport, human_likeness: HumanLikenessSummary | None = None
    ) -> None:
        """The generation's metrics (:func:`pcaimit_flows.run_metrics.generation_metrics`)
        at step = generation."""
        self.log_metrics(generation_metrics(report, human_likeness), report.generation)

    def finish(
        self,
        result: CaseStudyResult,
        outputs: CaseOutputs,
        files: Mapping[str, Path],
        *,
        states: Mapping[str, str],
    ) -> None:
        """Final metrics, the artifacts, the stop reason, the database as a registered pyfunc
        model (:func:`pcaimit_flows.served_model.log_database_model`); ends the run as
        FINISHED."""
        self.finish_with(
            final_metrics(result, outputs, states),
            final_tags(result, files),
            files,
            step=len(result.evolution.reports),
            database=result.database,
            case=result.case,
        )

    def finish_with(
        self,
        metrics: Mapping[str, float],
        tags: Mapping[str, str],
        files: Mapping[str, Path],
        *,
        step: int,
        database: MotionDatabase | None,
        case: str,
    ) -> None:
        """:meth:`finish` from its values (:func:`pcaimit_flows.run_metrics.final_metrics`
        and :func:`~pcaimit_flows.run_metrics.final_tags`): ``metrics`` at ``step``, ``tags``,
        ``files`` as artifacts (``database/``, ``figures/``, ``recording/`` by suffix), the
        published ``database.npz`` of ``files`` registered as model ``pcaimit-<case>`` with
        ``database`` for its signature; ends the run as FINISHED."""
        self.log_metrics(metrics, step)
        self.client.log_batch(self.run_id, tags=[RunTag(k, v) for k, v in tags.items()])
        folders = {".npz": "database", ".json": "database", ".png": "figures", ".rrd": "recording"}
        for path in sorted(files.values()):
            self.client.log_artifact(self.run_id, str(path), folders.get(path.suffix, ""))
        published = files.get("database.npz")
        if published is not None and database is not None:
            from .served_model import log_database_model

            info = log_database_model(
                self.run_id, self.tracking_uri, published, database, case=case
            )
            self.model_uri = f"models:/pcaimit-{case}/{info.registered_model_version}"
        self._stop_monitor()
        self.client.set_terminated(self.run_id, "FINISHED")

    def fail(self, error: BaseException) -> None:
        """End the run of a failed or interrupted pipeline run (:func:`failure`): KILLED for
        Ctrl-C (:class:`KeyboardInterrupt`, also SIGTERM through the command), FAILED
        otherwise; the tags ``error`` (``<type>: <message>``) and ``error_type`` say why."""
        self.end(*failure(error))

    def end(self, status: str, error_type: str, message: str) -> None:
        """End the run as ``status`` (``KILLED`` or ``FAILED``) with the tags ``error``
        (``<error_type>: <message>``, cut to 5000 characters) and ``error_type``. Never
        raises: a store that is gone leaves the run as it was."""
        try:
            self._stop_monitor()
            self.client.log_batch(
                self.run_id,
                tags=[
                    RunTag("error", f"{error_type}: {message}"[:5000]),
                    RunTag("error_type", error_type),
                ],
            )
            self.client.set_terminated(self.run_id, status)
        except Exception:  # pragma: no cover - the store itself is gone
            pass


def log_comparison(
    result: ComparisonResult, *, tracking_uri: str | None = None, quick: bool = False
) -> tuple[str, list[str]]:
    """Log the LASA comparison: a parent run with the tables and figures, one child run
    per method with its metrics per protocol and shape (``<protocol>.<shape>.<column>``)
    and its means (``<protocol>.<column>``), all with the time they were logged.

    Returns:
        ``(parent run id, child run ids)``.
    """
    uri = tracking_uri or default_tracking_uri()
    client = MlflowClient(tracking_uri=uri)
    exp = experiment_id(client, "pcaimit-lasa-comparison", uri)
    shapes: Sequence[str] = list(dict.fromkeys(r.shape.name for r in result.runs))
    summary = result.summary
    protocols = list(dict.fromkeys(summary.index.get_level_values("protocol")))
    stamp = datetime.now().strftime("%Y-%m-%d %H:%M:%S")
    parent = client.create_run(
        exp,
        run_name=f"comparison {len(shapes)} shapes{' quick' if quick else ''} {stamp}",
        tags=context_tags({"kind": "comparison"}),
    )
    pid = parent.info.run_id
    common = [
        Param("shapes", ",".join(shapes)),
        Param("protocols", ",".join(protocols)),
        Param("quick", str(quick)),
    ]
    client.log_batch(pid, params=[*common, Param("code_version", _code_version())])
    children = []
    ms = now_ms()
    for method in dict.fromkeys(summary.index.get_level_values("method")):
        run = client.create_run(
            exp,
            run_name=str(method),
            tags=context_tags({"mlflow.parentRunId": pid, "kind": "method", "method": str(method)}),
        )
        rid = run.info.run_id
        metrics = []
        rows = summary.xs(method, level="method")
        for (protocol, shape), row in rows.iterrows():
            for col, value in row.items():
                if value == value:  # not NaN
                    metrics.append(Metric(f"{protocol}.{shape}.{col}", float(value), ms, 0))
        means = result.means.xs(method, level="method")
        for protocol, row in means.iterrows():
            for col, value in pd.to_numeric(row, errors="coerce").items():
                if value == value:  # numeric and not NaN
                    metrics.append(Metric(f"{protocol}.{col}", float(value), ms, 0))
        client.log_batch(
            rid, params=[Param("method", str(method)), *common], metrics=metrics[:1000]
        )
        for start in range(1000, len(metrics), 1000):  # MLflow takes 1000 per batch
            client.log_batch(rid, metrics=metrics[start : start + 1000])
        client.set_terminated(rid, "FINISHED")
        children.append(rid)
    for path in sorted(result.files.values()):
        client.log_artifact(pid, str(path))
    client.log_metric(pid, "seconds", result.seconds, timestamp=ms)
    client.set_terminated(pid, "FINISHED")
    return pid, children

"""MLflow runs left RUNNING by a process that died (``kill -9``, a power cut): marked KILLED.

A pipeline run tags its MLflow run with the process that owns it (:func:`process_tags`:
``pcaimit.host``, ``pcaimit.pid`` and the process's start time, so that a reused pid is
not taken for the old process). A process killed without a chance to end its run leaves
it RUNNING; the next pipeline run in the same tracking store calls
:func:`mark_stale_runs`, which ends every RUNNING run of this host whose process is gone
as KILLED, with the tags ``error`` and ``error_type`` (``ProcessDied``) saying so. Runs of
other hosts are left alone (their processes cannot be checked from here).
"""

from __future__ import annotations

import os
import socket
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from mlflow.tracking import MlflowClient

__all__ = [
    "HOST_TAG",
    "PID_TAG",
    "START_TAG",
    "mark_stale_runs",
    "process_alive",
    "process_start",
    "process_tags",
]

#: Tags of the process that owns a run.
HOST_TAG, PID_TAG, START_TAG = "pcaimit.host", "pcaimit.pid", "pcaimit.process_start"


def process_start(pid: int) -> str:
    """Start time of process ``pid`` in clock ticks since boot (``/proc/<pid>/stat`` field
    22), or ``""`` where there is no ``/proc``."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text(encoding="ascii", errors="replace")
    except OSError:
        return ""
    return stat.rpartition(")")[2].split()[19]


def process_tags() -> dict[str, str]:
    """``{HOST_TAG: hostname, PID_TAG: pid, START_TAG: start time}`` of this process."""
    pid = os.getpid()
    return {HOST_TAG: socket.gethostname(), PID_TAG: str(pid), START_TAG: process_start(pid)}


def process_alive(pid: int, start: str = "") -> bool:
    """Whether process ``pid`` of this host runs and (given ``start``) is the one that
    started at that time."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, owned by someone else
        pass
    if start and process_start(pid) not in ("", start):
        return False  # the pid was reused by a newer process
    return True


def mark_stale_runs(client: MlflowClient) -> list[str]:
    """End as KILLED every RUNNING run of this host (any experiment of the store) whose
    owning process (:func:`process_tags`) is gone; tag ``error`` and ``error_type``.

    Returns:
        the ids of the runs marked.
    """
    from mlflow.entities import RunTag, ViewType

    host = socket.gethostname()
    experiments = [e.experiment_id for e in client.search_experiments(view_type=ViewType.ALL)]
    if not experiments:
        return []
    runs = client.search_runs(
        experiments,
        filter_string=f"attributes.status = 'RUNNING' and tags.`{HOST_TAG}` = '{host}'",
        run_view_type=ViewType.ALL,
        max_results=10_000,
    )
    marked = []
    for run in runs:
        tags = run.data.tags
        try:
            pid = int(tags.get(PID_TAG, ""))
        except ValueError:
            continue
        if process_alive(pid, tags.get(START_TAG, "")):
            continue
        message = (
            f"ProcessDied: process {pid} on {host} ended without ending this run "
            "(killed); marked KILLED by the next run"
        )
        client.log_batch(
            run.info.run_id,
            tags=[RunTag("error", message), RunTag("error_type", "ProcessDied")],
        )
        client.set_terminated(run.info.run_id, "KILLED")
        marked.append(run.info.run_id)
    return marked

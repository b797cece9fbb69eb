"""The task runners of the pipeline: threads, processes, or a Dask cluster.

The offspring of a generation are independent and matched to their condition set by
index, so every runner gives the same database bit for bit. :func:`check_task_runner`
validates the arguments without importing prefect (the command line checks everything
before the Prefect server starts); :func:`make_task_runner` builds the runner.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

from pcaimit.errors import InvalidValueError

if TYPE_CHECKING:
    from prefect.task_runners import TaskRunner

__all__ = [
    "RUNNERS",
    "check_task_runner",
    "make_task_runner",
    "runner_workers",
    "runs_in_flow_process",
]

#: Names accepted by :func:`make_task_runner`, sorted.
RUNNERS = ("dask", "processes", "threads")

_SCHEMES = ("tcp://", "tls://", "inproc://", "ucx://", "ws://", "wss://")


def check_task_runner(
    kind: str = "threads", *, workers: int | None = None, dask_address: str | None = None
) -> int:
    """Validate the arguments of :func:`make_task_runner` (prefect is not imported).

    Returns:
        the number of workers (default: the number of cores).

    Raises:
        InvalidValueError: an unknown ``kind``, ``workers < 1``, a malformed address or an
            address without ``kind="dask"``.
    """
    n = workers if workers is not None else (os.cpu_count() or 1)
    if n < 1:
        raise InvalidValueError(f"workers: expected >= 1, got {n}")
    if kind not in RUNNERS:
        raise InvalidValueError(f"task runner: expected one of {list(RUNNERS)}, got {kind!r}")
    if dask_address is not None and kind != "dask":
        raise InvalidValueError("--dask-address needs --task-runner dask")
    if dask_address is not None and not dask_address.startswith(_SCHEMES):
        raise InvalidValueError(
            "--dask-address: expected a scheduler address like tcp://host:8786, "
            f"got {dask_address!r}"
        )
    return n


def make_task_runner(
    kind: str = "threads", *, workers: int | None = None, dask_address: str | None = None
) -> TaskRunner[Any]:
    """A Prefect task runner.

    Args:
        kind: ``"threads"`` (default), ``"processes"`` or ``"dask"``.
        workers: threads, processes or local Dask workers; default the number of cores.
        dask_address: scheduler of an existing Dask cluster (``tcp://host:8786``); with
            ``kind="dask"`` and no address, a :class:`distributed.LocalCluster` of
            ``workers`` single-threaded worker processes is started for the run.

    Raises:
        InvalidValueError: see :func:`check_task_runner`.
    """
    n = check_task_runner(kind, workers=workers, dask_address=dask_address)
    if kind == "threads":
        from prefect.task_runners import ThreadPoolTaskRunner

        return ThreadPoolTaskRunner(max_workers=n)
    if kind == "processes":
        from prefect.task_runners import ProcessPoolTaskRunner

        return ProcessPoolTaskRunner(max_workers=n)
    from prefect_dask import DaskTaskRunner

    if dask_address is not None:
        return DaskTaskRunner(address=dask_address)
    return DaskTaskRunner(
        cluster_kwargs={
            "n_workers": n,
            "threads_per_worker": 1,
            "processes": True,
            "dashboard_address": "127.0.0.1:0",
        }
    )


def runs_in_flow_process(runner: Any) -> bool:
    """Whether ``runner`` runs tasks on threads of the flow's own process (Prefect's
    ``ThreadPoolTaskRunner``), rather than in other processes (the processes runner, Dask)."""
    from prefect.task_runners import ThreadPoolTaskRunner

    return isinstance(runner, ThreadPoolTaskRunner)


def runner_workers(runner: Any) -> int:
    """How many tasks ``runner`` (a started task runner) runs at once: its threads or
    processes, or the threads of every worker of its Dask cluster; 1 if unknown."""
    n = getattr(runner, "_max_workers", None)
    if isinstance(n, int) and 0 < n < 1 << 20:
        return n
    client = getattr(runner, "_client", None)
    if client is not None:
        try:
            threads = client.nthreads()
        except Exception:  # a cluster that does not answer: one batch per generation
            return 1
        return max(1, sum(int(v) for v in threads.values()))
    return 1

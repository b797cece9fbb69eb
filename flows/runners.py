"""The task runners of the pipeline: threads, processes, or a Dask cluster.

The offspring of a generation are independent and matched to their condition set by
index, so every runner gives the same database bit for bit.
"""

from __future__ import annotations

import os
from typing import Any

from prefect.task_runners import ProcessPoolTaskRunner, TaskRunner, ThreadPoolTaskRunner

from pcaimit.errors import InvalidValueError

__all__ = ["RUNNERS", "make_task_runner"]

#: Names accepted by :func:`make_task_runner`, sorted.
RUNNERS = ("dask", "processes", "threads")

_SCHEMES = ("tcp://", "tls://", "inproc://", "ucx://", "ws://", "wss://")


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
    if kind == "threads":
        return ThreadPoolTaskRunner(max_workers=n)
    if kind == "processes":
        return ProcessPoolTaskRunner(max_workers=n)
    from prefect_dask import DaskTaskRunner

    if dask_address is not None:
        if not dask_address.startswith(_SCHEMES):
            raise InvalidValueError(
                "--dask-address: expected a scheduler address like tcp://host:8786, "
                f"got {dask_address!r}"
            )
        return DaskTaskRunner(address=dask_address)
    return DaskTaskRunner(
        cluster_kwargs={
            "n_workers": n,
            "threads_per_worker": 1,
            "processes": True,
            "dashboard_address": "127.0.0.1:0",
        }
    )

"""Environment of a pipeline process: project-local stores, no analytics, one Prefect server.

:func:`configure` must run before prefect or mlflow is imported (both read their settings
at import); the command line calls it first thing. :func:`prefect_server` starts one
temporary Prefect API server for a whole run and exports its address, so that process-pool
and Dask workers talk to it instead of each starting their own (which costs seconds per
worker).
"""

from __future__ import annotations

import os
import subprocess
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from .server_watchdog import start_watchdog

__all__ = ["STATE_DIR", "configure", "prefect_server", "result_store"]

#: Project-local state folder under the working directory.
STATE_DIR = Path(".pcaimit")

#: Seconds the temporary server gets to finish its writes before it is stopped.
_SETTLE = 1.0

#: Defaults set by :func:`configure` (an existing environment variable wins).
_OFF = {
    "DO_NOT_TRACK": "true",
    "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
    "MLFLOW_DISABLE_TELEMETRY": "true",
    "PREFECT_UI_ENABLED": "false",
    # the pcaimit command draws its own progress; Prefect's per-task INFO lines would bury it
    "PREFECT_LOGGING_LEVEL": "WARNING",
    "PREFECT_SERVER_LOGGING_LEVEL": "WARNING",
    "GIT_PYTHON_REFRESH": "quiet",
    # Dask's scheduler and workers log every connection at INFO
    "DASK_LOGGING__DISTRIBUTED": "warning",
}


def result_store(workdir: Path | None = None) -> Path:
    """Folder of Prefect's cached task results, ``<workdir>/.pcaimit/prefect/results``."""
    return (
        (Path.cwd() if workdir is None else workdir).resolve() / STATE_DIR / "prefect" / "results"
    )


def configure(workdir: Path | None = None) -> dict[str, str]:
    """Set the environment defaults of a pipeline process; returns what it set.

    Analytics and telemetry off (Prefect, MLflow, ``DO_NOT_TRACK``), ``PREFECT_HOME`` and
    the local result storage under ``<workdir>/.pcaimit/prefect`` instead of ``$HOME``.
    Variables already set are left alone.
    """
    base = (Path.cwd() if workdir is None else workdir).resolve() / STATE_DIR / "prefect"
    wanted = dict(_OFF)
    wanted["PREFECT_HOME"] = str(base / "home")
    wanted["PREFECT_RESULTS_LOCAL_STORAGE_PATH"] = str(base / "results")
    done = {}
    for key in ("PREFECT_HOME", "PREFECT_RESULTS_LOCAL_STORAGE_PATH"):
        Path(os.environ.get(key, wanted[key])).mkdir(parents=True, exist_ok=True)
    for key, value in wanted.items():
        if key not in os.environ:
            os.environ[key] = value
            done[key] = value
    return done


def _drain() -> None:
    """Flush Prefect's pending events and logs before the server stops (as
    ``prefect_test_harness`` does), or the stopping server logs cancelled writes."""
    import inspect

    from prefect.events.worker import EventsWorker
    from prefect.logging.handlers import APILogWorker
    from prefect.utilities.asyncutils import run_coro_as_sync

    async def drain() -> None:
        try:
            pending = APILogWorker.instance().drain()
            if inspect.isawaitable(pending):
                await pending
        except RuntimeError:
            pass
        events = EventsWorker.drain_all()
        if inspect.isawaitable(events):
            await events

    run_coro_as_sync(drain())
    time.sleep(_SETTLE)  # let the server's own services write what they received


def _server_log() -> Path:
    """``<PREFECT_HOME>/server.log``: where the temporary server's own output goes."""
    home = Path(os.environ.get("PREFECT_HOME", str(STATE_DIR / "prefect" / "home")))
    home.mkdir(parents=True, exist_ok=True)
    return home / "server.log"


@contextmanager
def _server_output_to(log: Path) -> Iterator[None]:
    """Let a child process started in the block write its stdout and stderr to ``log``
    (the server's shutdown tracebacks belong in a log, not in the user's terminal)."""
    saved = [os.dup(1), os.dup(2)]
    with open(log, "ab") as fh:
        try:
            os.dup2(fh.fileno(), 1)
            os.dup2(fh.fileno(), 2)
            yield
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)


@contextmanager
def prefect_server(timeout: int = 120) -> Iterator[str]:
    """The Prefect API for this run: the configured one, or one temporary server.

    If ``PREFECT_API_URL`` is set (a real server, or ``prefect_test_harness``), it is used;
    otherwise one temporary server (sqlite under ``PREFECT_HOME``) is started, its URL
    put into the settings and into ``os.environ`` (inherited by worker processes), and
    stopped on exit. Its own output (the shutdown tracebacks of its services among it)
    goes to ``<PREFECT_HOME>/server.log``, and a guard process
    (:mod:`pcaimit_flows.server_watchdog`) stops it if this process dies without a chance
    to (``kill -9``).

    Yields:
        the API URL.
    """
    import prefect.settings
    from prefect.server.api.server import SubprocessASGIServer

    current = prefect.settings.PREFECT_API_URL.value()
    if current:
        yield str(current)
        return

    guards: list[subprocess.Popen[bytes]] = []

    class GuardedServer(SubprocessASGIServer):
        """The temporary server, its output in a log file, a guard beside each process."""

        def _run_uvicorn_command(self) -> subprocess.Popen[Any]:
            with _server_output_to(_server_log()):
                process = super()._run_uvicorn_command()
            guards.append(start_watchdog(process.pid))
            return process

    server = GuardedServer()
    server.start(timeout=timeout)
    previous = os.environ.get("PREFECT_API_URL")
    os.environ["PREFECT_API_URL"] = server.api_url
    try:
        with prefect.settings.temporary_settings(
            updates={prefect.settings.PREFECT_API_URL: server.api_url}
        ):
            yield server.api_url
    finally:
        _drain()
        if previous is None:
            os.environ.pop("PREFECT_API_URL", None)
        else:
            os.environ["PREFECT_API_URL"] = previous
        server.stop()
        for guard in guards:
            guard.terminate()
            guard.wait()

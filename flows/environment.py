"""Environment of a pipeline process: project-local stores, no analytics, one Prefect server.

:func:`configure` must run before prefect or mlflow is imported (both read their settings
at import); the command line calls it first thing. :func:`prefect_server` gives the run
one Prefect API: the server ``PREFECT_API_URL`` points at, or one temporary server for the
whole run whose address it exports, so that process-pool and Dask workers talk to it
instead of each starting their own (which costs seconds per worker). The temporary server
(:class:`TemporaryServer`) is launched without importing prefect, so the command line
starts it first and it boots while prefect, mlflow and the flow are imported.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .server_database import ServerDatabase
from .server_watchdog import start_watchdog

__all__ = [
    "STATE_DIR",
    "TemporaryServer",
    "answers",
    "configure",
    "home_log",
    "outside_api_url",
    "prefect_server",
    "result_store",
    "route_prefect_console_to_log",
]

#: Project-local state folder under the working directory.
STATE_DIR = Path(".pcaimit")

#: Seconds the temporary server gets to finish its writes before it is stopped.
_SETTLE = 0.5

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


def _drain(settle: bool = True) -> None:
    """Flush Prefect's pending events and logs before the server stops (as
    ``prefect_test_harness`` does), or the stopping server logs cancelled writes.

    Must run while the run's API URL is still in the settings: a log or events worker
    started without it would start a second, ephemeral, server (measured: 22 s on a loaded
    machine, the cost of every run's shutdown before this was fixed). Only the workers
    that exist are drained (``drain_all``), none is created for it. ``settle``: wait
    :data:`_SETTLE` seconds more for the server's own services (before it is stopped).
    """
    import inspect

    from prefect.events.worker import EventsWorker
    from prefect.logging.handlers import APILogWorker
    from prefect.utilities.asyncutils import run_coro_as_sync

    async def drain() -> None:
        for worker in (APILogWorker, EventsWorker):
            pending = worker.drain_all()
            if inspect.isawaitable(pending):
                await pending

    run_coro_as_sync(drain())
    if settle:
        time.sleep(_SETTLE)  # let the server's own services write what they received


def route_prefect_console_to_log() -> Path:
    """Keep Prefect's console log lines (a failing task's traceback among them) out of the
    terminal, where the command prints one line per error, and write them to
    ``<PREFECT_HOME>/run.log`` instead. Prefect must have been imported.

    Returns:
        the log file.
    """
    import logging

    log = home_log("run.log")
    root = logging.getLogger()
    for handler in root.handlers:
        if type(handler).__name__ == "PrefectConsoleHandler":
            handler.setLevel(logging.CRITICAL + 1)
    if not any(getattr(h, "baseFilename", None) == str(log) for h in root.handlers):
        file_handler = logging.FileHandler(log, encoding="utf-8")
        file_handler.setLevel(logging.WARNING)
        file_handler.setFormatter(
            logging.Formatter("%(asctime)s %(name)s %(levelname)s %(message)s")
        )
        root.addHandler(file_handler)
    return log


def home_log(name: str) -> Path:
    """``<PREFECT_HOME>/<name>`` (the home created if missing): where the run's logs go
    (``server.log``, ``run.log``, the MLflow tracking process's ``tracking.log``)."""
    home = Path(os.environ.get("PREFECT_HOME", str(STATE_DIR / "prefect" / "home")))
    home.mkdir(parents=True, exist_ok=True)
    return home / name


def _server_log() -> Path:
    """``<PREFECT_HOME>/server.log``: where the temporary server's own output goes."""
    return home_log("server.log")


def _free_port() -> int:
    with contextlib.closing(socket.socket(socket.AF_INET, socket.SOCK_STREAM)) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def answers(api_url: str, timeout: float = 2.0) -> bool:
    """Whether a Prefect API answers ``GET <api_url>/health`` with 200 (no HTTP proxy for
    this machine's own addresses)."""
    local = api_url.startswith(("http://127.0.0.1:", "http://localhost:"))
    handlers = [urllib.request.ProxyHandler({})] if local else []
    opener = urllib.request.build_opener(*handlers)
    try:
        with opener.open(f"{api_url.rstrip('/')}/health", timeout=timeout) as r:
            return bool(r.status == 200)
    except (OSError, ValueError):
        return False


class TemporaryServer:
    """The run's own Prefect API server (uvicorn, sqlite under ``PREFECT_HOME``), started
    without importing prefect, so that it boots while the run imports prefect and mlflow.

    :meth:`start` launches it (the same command as Prefect's own temporary server, on a
    free port of 127.0.0.1, output to ``<PREFECT_HOME>/server.log``) with a guard process
    beside it (:mod:`pcaimit_flows.server_watchdog`); :meth:`wait` blocks until it answers;
    :meth:`stop` ends it and its guard.
    """

    def __init__(self) -> None:
        self.port = 0
        self.process: subprocess.Popen[bytes] | None = None
        self.guard: subprocess.Popen[bytes] | None = None
        self.started = 0.0
        self.database: ServerDatabase | None = None
        self.created: list[Path] = []  # files this server's launch created (see abandon)

    @property
    def api_url(self) -> str:
        """``http://127.0.0.1:<port>/api``."""
        return f"http://127.0.0.1:{self.port}/api"

    @classmethod
    def start(cls) -> TemporaryServer:
        """Launch the server (returns at once; :meth:`wait` for it)."""
        server = cls()
        server._launch()
        return server

    def _launch(self) -> None:
        spec = importlib.util.find_spec("prefect")
        if spec is None or spec.origin is None:
            raise ModuleNotFoundError("prefect")
        self.port = _free_port()
        log = _server_log()
        if not log.exists():
            self.created.append(log)
        if self.database is None:
            # a new run folder starts from the migrated template (server_database)
            self.database = ServerDatabase.prepare(log.parent)
            if self.database.from_template:
                self.created.extend(self.database.files())
        env = {
            **os.environ,
            "PREFECT_UI_ENABLED": "0",
            "PREFECT__SERVER_EPHEMERAL": "1",
            "PREFECT__SERVER_FINAL": "1",
            **self.database.env,
        }
        env.pop("PREFECT_API_URL", None)
        with open(log, "ab") as out:
            self.process = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "uvicorn",
                    "--app-dir",
                    str(Path(spec.origin).parent.parent),
                    "--factory",
                    "prefect.server.api.server:create_app",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    str(self.port),
                    "--log-level",
                    "error",
                    "--lifespan",
                    "on",
                ],
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=subprocess.STDOUT,
            )
        self.started = time.monotonic()
        if self.guard is not None:
            self.guard.terminate()
            self.guard.wait()
        self.guard = start_watchdog(self.process.pid)

    def wait(self, timeout: float = 120.0) -> str:
        """Block until the server answers; returns its API URL.

        Raises:
            RuntimeError: it exited or did not answer within ``timeout`` seconds (the
                message names its log).
        """
        assert self.process is not None
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            code = self.process.poll()
            if code == 3:  # the port was taken in the meantime: another one
                self._launch()
                continue
            if code is not None:
                if self.database is not None and self.database.failed():
                    self._launch()  # it skipped its migrations: once more, the default way
                    continue
                raise RuntimeError(
                    f"the temporary Prefect server exited with status {code} (see {_server_log()})"
                )
            if answers(self.api_url, timeout=1.0):
                if self.database is not None:
                    self.database.answered()
                return self.api_url
            time.sleep(0.05)
        self.stop()
        raise RuntimeError(
            f"the temporary Prefect server did not answer within {timeout:.0f} s "
            f"(see {_server_log()})"
        )

    def abandon(self) -> None:
        """Stop a server that was never used (the run's inputs were bad) and remove the
        files its launch created (its log, a database copied from the template), so that
        a refused command leaves the folder as it was. The server is stopped seconds
        before it would have created a database of its own."""
        self.stop()
        for path in self.created:
            with contextlib.suppress(OSError):
                path.unlink()
        self.created = []

    def stop(self) -> None:
        """Stop the server (SIGTERM, SIGKILL after 5 s) and its guard."""
        if self.process is not None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
            self.process = None
        if self.guard is not None:
            self.guard.terminate()
            self.guard.wait()
            self.guard = None


def outside_api_url() -> str | None:
    """``PREFECT_API_URL`` of the environment, if set (checked without importing prefect)."""
    return os.environ.get("PREFECT_API_URL") or None


@contextmanager
def prefect_server(timeout: int = 120, *, started: TemporaryServer | None = None) -> Iterator[str]:
    """The Prefect API for this run: the configured one, or one temporary server.

    If ``PREFECT_API_URL`` is set (a running server, or ``prefect_test_harness``) and is
    not the URL of ``started`` (which the command puts there before prefect is imported),
    it is used, after checking that it answers; otherwise the temporary server ``started`` (or
    a new :class:`TemporaryServer`) is waited for, its URL put into the settings and into
    ``os.environ`` (inherited by worker processes), and stopped on exit. Its own output
    (the shutdown tracebacks of its services among it) goes to
    ``<PREFECT_HOME>/server.log``, and a guard process stops it if this process dies
    without a chance to (``kill -9``).

    Yields:
        the API URL.

    Raises:
        InvalidValueError: ``PREFECT_API_URL`` is set but nothing answers there.
    """
    import prefect.settings

    current = prefect.settings.PREFECT_API_URL.value()
    if current and (started is None or str(current) != started.api_url):
        if started is not None:
            started.stop()
        if not answers(str(current), timeout=5.0):
            from pcaimit.errors import InvalidValueError

            raise InvalidValueError(
                f"PREFECT_API_URL = {current}: no Prefect server answers there "
                "(start one with prefect server start, or unset it for a temporary one)"
            )
        try:
            yield str(current)
        finally:
            # the command ends with os._exit: what is still queued would be lost
            _drain(settle=False)
        return

    server = started if started is not None else TemporaryServer.start()
    try:
        api_url = server.wait(timeout)
    except BaseException:
        server.stop()
        raise
    previous = os.environ.get("PREFECT_API_URL")
    os.environ["PREFECT_API_URL"] = api_url
    try:
        with prefect.settings.temporary_settings(
            updates={prefect.settings.PREFECT_API_URL: api_url}
        ):
            try:
                yield api_url
            finally:
                _drain()  # with the URL still set (see _drain)
    finally:
        if previous is None:
            os.environ.pop("PREFECT_API_URL", None)
        else:
            os.environ["PREFECT_API_URL"] = previous
        server.stop()

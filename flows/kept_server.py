"""A Prefect server kept between the runs of one folder: ``pcaimit server start|stop|status``.

Without ``PREFECT_API_URL``, every ``pcaimit run`` boots a temporary Prefect server of its
own, and on a 2-core machine that boot (9-11 s, nearly all of it importing Prefect's
server) is most of a cached re-run. ``pcaimit server start`` starts the same server (the
command of :class:`~pcaimit_flows.environment.TemporaryServer`: 127.0.0.1, a free port,
the folder's Prefect home and database, Prefect's ephemeral services) under a small
supervisor process of its own session, and records it in
``<PREFECT_HOME>/kept-server.json``. A later ``pcaimit run`` in the same folder (the same
Prefect home) that finds the record, the supervisor alive, the same Prefect version and
the server answering, uses that server instead of booting one; anything else (no record,
a dead process, another Prefect version, a damaged record) falls back to a temporary
server, and a record of a dead process is removed.

The supervisor stops the server and removes the record:

- after ``idle_minutes`` with no run using it (a run registers itself for its duration
  under ``<PREFECT_HOME>/kept-server.users/<pid>``; a run that died is not counted);
- on ``pcaimit server stop`` (SIGTERM), or when the server itself exits;
- if the supervisor is killed (``kill -9``), the server's guard
  (:mod:`pcaimit_flows.server_watchdog`) stops the server within a second.

Nothing here imports Prefect: the command finds the server before it imports anything
heavy. Process liveness is checked with ``os.kill(pid, 0)`` and the start time in
``/proc`` (:func:`pcaimit_flows.stale_runs.process_alive`; POSIX).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

from pcaimit.atomic_write import atomic_write_bytes
from pcaimit.errors import InvalidValueError, PcaimitError

from .environment import TemporaryServer, answers, home_log
from .server_database import prefect_version
from .stale_runs import process_alive, process_start

__all__ = [
    "DEFAULT_IDLE_MINUTES",
    "KeptServer",
    "KeptServerError",
    "find_kept_server",
    "idle_seconds",
    "in_use",
    "read_record",
    "record_path",
    "start_kept_server",
    "stop_kept_server",
    "supervise",
]

#: Minutes a kept server waits for the next run before it stops itself.
DEFAULT_IDLE_MINUTES = 30.0

#: Seconds between two looks of the supervisor (server alive? idle?).
_POLL = 1.0

_RECORD = "kept-server.json"
_USERS = "kept-server.users"


class KeptServerError(PcaimitError, RuntimeError):
    """A kept Prefect server could not be started or stopped (the message names its log)."""


@dataclass(frozen=True)
class KeptServer:
    """The record of a kept server (``<PREFECT_HOME>/kept-server.json``).

    Attributes:
        pid: the supervisor's process id (SIGTERM stops the server and the supervisor).
        server_pid: the server's (uvicorn's) process id.
        api_url: ``http://127.0.0.1:<port>/api``.
        prefect: the Prefect version the server runs.
        idle_minutes: minutes without a run after which it stops itself (0: never).
        started: when it answered, seconds since the epoch.
        pid_start: the supervisor's start time in clock ticks since boot
            (:func:`~pcaimit_flows.stale_runs.process_start`; ``""`` where there is no
            ``/proc``), so that a reused pid is not taken for it.
    """

    pid: int
    server_pid: int
    api_url: str
    prefect: str
    idle_minutes: float
    started: float
    pid_start: str = ""


def record_path() -> Path:
    """``<PREFECT_HOME>/kept-server.json``."""
    return home_log(_RECORD)


def _users_dir() -> Path:
    return home_log(_USERS)


def _is_supervisor(kept: KeptServer) -> bool:
    """Whether the record's supervisor still runs: its pid is alive and, where ``/proc``
    tells, started when the record says (a record outlives a reboot, and its pid may
    belong to another process since)."""
    return process_alive(kept.pid, kept.pid_start)


def read_record(path: Path | None = None) -> KeptServer | None:
    """The record at ``path`` (default :func:`record_path`), or ``None`` when there is none
    or it cannot be read as one (a damaged record means no server this command knows)."""
    path = record_path() if path is None else path
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return KeptServer(
            pid=int(data["pid"]),
            server_pid=int(data["server_pid"]),
            api_url=str(data["api_url"]),
            prefect=str(data["prefect"]),
            idle_minutes=float(data["idle_minutes"]),
            started=float(data["started"]),
            pid_start=str(data.get("pid_start", "")),
        )
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _live_record() -> KeptServer | None:
    """The record of :func:`record_path` if its supervisor still runs; else ``None``, and a
    record that is damaged or names a process that is gone (or a reused pid) is removed."""
    path = record_path()
    if not path.exists():
        return None
    kept = read_record(path)
    if kept is None or not _is_supervisor(kept):
        with contextlib.suppress(OSError):
            path.unlink()
        return None
    return kept


def find_kept_server(*, check: bool = True) -> KeptServer | None:
    """The kept server of this Prefect home, if it can serve this process's runs.

    ``None`` when there is no record, the record is damaged, its supervisor is gone or its
    pid belongs to another program now (the record is then removed), it runs another
    Prefect version than the one installed here, or (with ``check``) it does not answer
    ``/health`` within a second.
    """
    kept = _live_record()
    if kept is None:
        return None
    if kept.prefect != prefect_version():
        return None
    if check and not answers(kept.api_url, timeout=1.0):
        return None
    return kept


@contextlib.contextmanager
def in_use(kept: KeptServer) -> Iterator[None]:
    """Register this process as a user of ``kept`` while the block runs, so that its idle
    timer does not stop it under a run (a file named by the pid; removed on exit, and not
    counted once the process is dead)."""
    users = _users_dir()
    users.mkdir(parents=True, exist_ok=True)
    mine = users / str(os.getpid())
    mine.touch()
    try:
        yield
    finally:
        with contextlib.suppress(OSError):
            mine.unlink()
        with contextlib.suppress(OSError):
            os.utime(users)  # the idle time counts from the end of this run


def idle_seconds(users: Path, since: float, now: float) -> float:
    """Seconds the kept server has had no user at ``now``: 0 while a live process is
    registered under ``users``; else the time since the later of ``since`` (when it began
    to serve) and the last change of ``users`` (a run's end). Files of dead processes are
    removed.

    Args:
        users: the folder of the users' pid files.
        since: when the server began to serve, seconds since the epoch.
        now: seconds since the epoch.
    """
    last = since
    if users.is_dir():
        for entry in users.iterdir():
            try:
                pid = int(entry.name)
            except ValueError:
                continue
            if process_alive(pid):
                return 0.0
            with contextlib.suppress(OSError):
                entry.unlink()
        with contextlib.suppress(OSError):
            last = max(last, users.stat().st_mtime)
    return max(0.0, now - last)


def supervise(idle_minutes: float) -> int:
    """The supervisor's program: start the server, record it, wait for the end (idle
    timeout, SIGTERM, the server's exit), stop it and remove the record. Returns the exit
    status (0: a normal end)."""
    stopping: list[int] = []

    def _stop(signum: int, frame: object) -> None:
        stopping.append(signum)

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    if hasattr(signal, "SIGHUP"):
        signal.signal(signal.SIGHUP, _stop)
    os.environ.pop("PREFECT_API_URL", None)
    server = TemporaryServer.start()
    path = record_path()
    try:
        api_url = server.wait()
        assert server.process is not None
        kept = KeptServer(
            pid=os.getpid(),
            server_pid=server.process.pid,
            api_url=api_url,
            prefect=prefect_version(),
            idle_minutes=float(idle_minutes),
            started=time.time(),
            pid_start=process_start(os.getpid()),
        )
        atomic_write_bytes(path, json.dumps(asdict(kept), indent=2).encode())
        users = _users_dir()
        while not stopping:
            if server.process is None or server.process.poll() is not None:
                return 1
            if idle_minutes > 0 and idle_seconds(users, kept.started, time.time()) >= (
                idle_minutes * 60.0
            ):
                return 0
            time.sleep(_POLL)
        return 0
    finally:
        mine = read_record(path)
        if mine is not None and mine.pid == os.getpid():
            with contextlib.suppress(OSError):
                path.unlink()
        server.stop()


def start_kept_server(
    idle_minutes: float = DEFAULT_IDLE_MINUTES, *, timeout: float = 120.0
) -> tuple[KeptServer, bool]:
    """Start a kept server for this Prefect home, or find the one already there.

    Args:
        idle_minutes: minutes without a run after which it stops itself (0: never).
        timeout: seconds to wait for it to answer.

    Returns:
        its record, and whether it was started now (``False``: it was running already).

    Raises:
        InvalidValueError: ``idle_minutes`` is negative or not a number.
        KeptServerError: it exited or did not answer within ``timeout`` (the message names
            ``server.log``).
    """
    if not (idle_minutes >= 0.0) or idle_minutes == float("inf"):
        raise InvalidValueError(
            f"idle minutes = {idle_minutes}: expected a finite number >= 0 (0: never)"
        )
    running = find_kept_server()
    if running is not None:
        return running, False
    log = home_log("server.log")
    # the child finds pcaimit_flows where this process found it; its own session, so that
    # the terminal's Ctrl-C and hang-up do not reach it
    boot = (
        "import sys; "
        f"sys.path[:0] = {json.dumps([p for p in sys.path if p])}; "
        "from pcaimit_flows.kept_server import supervise; "
        f"sys.exit(supervise({float(idle_minutes)!r}))"
    )
    env = {k: v for k, v in os.environ.items() if k != "PREFECT_API_URL"}
    with open(log, "ab") as out:
        process = subprocess.Popen(
            [sys.executable, "-c", boot],
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=subprocess.STDOUT,
            env=env,
            close_fds=True,
            start_new_session=True,
        )
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        kept = read_record()
        if kept is not None and kept.pid == process.pid:
            return kept, True
        code = process.poll()
        if code is not None:
            raise KeptServerError(
                f"the kept Prefect server exited with status {code} before it answered (see {log})"
            )
        time.sleep(0.1)
    process.terminate()
    process.wait()
    raise KeptServerError(
        f"the kept Prefect server did not answer within {timeout:.0f} s (see {log})"
    )


def stop_kept_server(timeout: float = 15.0) -> KeptServer | None:
    """Stop this Prefect home's kept server; returns its record, or ``None`` if none runs.

    Raises:
        KeptServerError: its supervisor did not end within ``timeout`` seconds (it was
            then killed, and its server with it by the server's guard).
    """
    kept = _live_record()
    if kept is None:
        return None
    os.kill(kept.pid, signal.SIGTERM)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not process_alive(kept.pid) or _zombie(kept.pid):
            return kept
        time.sleep(0.05)
    with contextlib.suppress(ProcessLookupError):
        os.kill(kept.pid, signal.SIGKILL)
    with contextlib.suppress(OSError):
        record_path().unlink()
    raise KeptServerError(
        f"the kept Prefect server's supervisor (pid {kept.pid}) did not stop within "
        f"{timeout:.0f} s; it was killed (see {home_log('server.log')})"
    )


def _zombie(pid: int) -> bool:
    """Whether ``pid`` has exited and waits only to be reaped (its parent is this process
    when it was started here)."""
    try:
        waited, _ = os.waitpid(pid, os.WNOHANG)
    except ChildProcessError:
        return False
    return waited == pid

"""The temporary Prefect server of a run lives no longer than the run, even after ``kill -9``.

:func:`start_watchdog` starts a small guard process beside the server. It polls every
``interval`` seconds whether the run's process is still alive; when the run dies by any
means (SIGKILL included, when no ``finally`` runs), it stops the server (SIGTERM, then
SIGKILL after 3 s) and exits. A normal end stops the guard first. Nothing here depends on
Prefect: the guard only knows two process ids.
"""

from __future__ import annotations

import os
import subprocess
import sys

__all__ = ["GUARD_SOURCE", "start_watchdog"]

#: The guard's program (``python -c``): argv = run pid, server pid, poll interval [s].
GUARD_SOURCE = """
import os, signal, sys, time
run, server, interval = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
def alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
while alive(run) and os.getppid() == run:
    if not alive(server):
        sys.exit(0)
    time.sleep(interval)
for sig, wait in ((signal.SIGTERM, 3.0), (signal.SIGKILL, 0.0)):
    try:
        os.kill(server, sig)
    except ProcessLookupError:
        break
    deadline = time.monotonic() + wait
    while alive(server) and time.monotonic() < deadline:
        time.sleep(0.05)
"""


def start_watchdog(server_pid: int, *, interval: float = 0.5) -> subprocess.Popen[bytes]:
    """Start the guard of ``server_pid`` for this process (see the module docstring).

    Args:
        server_pid: the process to stop when this one dies.
        interval: poll period in [s].

    Returns:
        the guard process; ``terminate()`` it when the server was stopped normally.
    """
    return subprocess.Popen(
        [sys.executable, "-c", GUARD_SOURCE, str(os.getpid()), str(server_pid), str(interval)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        close_fds=True,
    )

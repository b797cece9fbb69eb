"""``kill -9`` of ``pcaimit run`` leaves no process of it behind: the temporary Prefect
server's guard stops the server within seconds; a normal end prints no server traceback."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import processes_left, processes_with_env

pytestmark = pytest.mark.pipeline


def _processes_with_home(home: Path) -> dict[int, str]:
    """pid -> command line of every process whose environment has ``PREFECT_HOME=home``."""
    return processes_with_env(f"PREFECT_HOME={home}")


def _run_env(home: Path, tmp_path: Path) -> dict[str, str]:
    """The environment of a ``pcaimit run`` with its own Prefect home and results, and no
    outside API (so that it starts its temporary server)."""
    env = {
        **os.environ,
        "PREFECT_HOME": str(home),
        "PREFECT_RESULTS_LOCAL_STORAGE_PATH": str(tmp_path / "results"),
    }
    env.pop("PREFECT_API_URL", None)
    return env


@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs /proc")
def test_kill_9_of_a_run_leaves_no_server_behind(tmp_path):
    home = tmp_path / "prefect-home"
    env = _run_env(home, tmp_path)
    run = subprocess.Popen(
        [sys.executable, "-m", "pcaimit_flows.cli", "run", "--case", "table", "--no-track"],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 120
        server = {}
        while time.monotonic() < deadline and run.poll() is None:
            server = {p: c for p, c in _processes_with_home(home).items() if "create_app" in c}
            if server and (home / "server.log").exists():
                break
            time.sleep(0.2)
        assert server, "the temporary server never started"
        time.sleep(1.0)  # the guard starts right after the server answers
        os.kill(run.pid, signal.SIGKILL)
        run.wait()
        left = processes_left(f"PREFECT_HOME={home}")
        assert not left, f"left behind 10 s after kill -9: {left}"
    finally:
        if run.poll() is None:
            run.kill()
        for pid in _processes_with_home(home):
            os.kill(pid, signal.SIGKILL)


@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs /proc")
def test_a_run_on_the_process_pool_leaves_no_server_behind(tmp_path):
    """The process pool's event forwarding runs in a thread Prefect starts itself, which
    reads Prefect's settings of import time: without the run's API URL there, it started
    an ephemeral Prefect server of its own, left running (holding the run's output open)
    after the run ended."""
    home = tmp_path / "prefect-home"
    env = _run_env(home, tmp_path)
    argv = [sys.executable, "-m", "pcaimit_flows.cli", "run", "--case", "table"]
    argv += ["--no-track", "--no-record", "--task-runner", "processes", "--workers", "2"]
    argv += ["--max-generations", "1"]
    log = tmp_path / "run.log"
    try:
        with open(log, "wb") as out:  # a file, not a pipe a left-over process would hold
            done = subprocess.run(argv, cwd=tmp_path, env=env, stdout=out, stderr=out)
        assert done.returncode == 0, log.read_text(errors="replace")[-3000:]
        left = processes_left(f"PREFECT_HOME={home}")
        assert not left, f"left behind after a normal end: {left}"
    finally:
        for pid in _processes_with_home(home):
            os.kill(pid, signal.SIGKILL)

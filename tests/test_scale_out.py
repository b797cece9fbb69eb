"""README's multi-machine recipe, on one machine with separate processes.

A Prefect server (``prefect server start``) that the workers reach through
``PREFECT_API_URL``, ``dask scheduler`` and two ``dask worker`` processes on 127.0.0.1, a
shared ``--store``, and ``pcaimit run --task-runner dask --dask-address ...``: the database
is byte for byte the one of the threads runner, and no process of the test is left behind
(each runs in its own process group, killed in a ``finally``; checked through ``/proc``).
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from conftest import processes_left

pytestmark = pytest.mark.pipeline

BIN = Path(sys.executable).parent
GENERATIONS = "2"


def _free_port() -> int:
    with contextlib.closing(socket.socket(socket.AF_INET, socket.SOCK_STREAM)) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _wait_for(check, what: str, timeout: float = 120.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if check():
            return
        time.sleep(0.2)
    raise AssertionError(f"{what} did not come up within {timeout:.0f} s")


def _answers(url: str) -> bool:
    opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))
    try:
        with opener.open(url, timeout=2) as r:
            return bool(r.status == 200)
    except OSError:
        return False


def _listening(port: int) -> bool:
    with contextlib.closing(socket.socket(socket.AF_INET, socket.SOCK_STREAM)) as sock:
        sock.settimeout(1.0)
        return sock.connect_ex(("127.0.0.1", port)) == 0


def _run(argv: list[str], cwd: Path, env: dict[str, str], log: Path) -> None:
    with open(log, "wb") as fh:
        proc = subprocess.run(argv, cwd=cwd, env=env, stdout=fh, stderr=subprocess.STDOUT)
    text = log.read_text(errors="replace")
    assert proc.returncode == 0, text[-4000:]
    assert "Traceback" not in text, text[-4000:]


@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs /proc")
@pytest.mark.skipif(not (BIN / "dask").exists(), reason="needs the dask command")
def test_readme_multi_machine_recipe_on_one_machine(tmp_path):
    marker = f"PCAIMIT_SCALE_OUT_TEST={tmp_path}"
    base = {
        **os.environ,
        marker.split("=", 1)[0]: str(tmp_path),
        "PREFECT_HOME": str(tmp_path / "prefect-home"),
        "PREFECT_UI_ENABLED": "false",
        "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
        "DO_NOT_TRACK": "true",
        "MLFLOW_DISABLE_TELEMETRY": "true",
        "DASK_LOGGING__DISTRIBUTED": "warning",
    }
    base.pop("PREFECT_API_URL", None)
    api_port, dask_port = _free_port(), _free_port()
    api = f"http://127.0.0.1:{api_port}/api"
    scheduler = f"tcp://127.0.0.1:{dask_port}"
    remote = {**base, "PREFECT_API_URL": api}
    procs: list[subprocess.Popen[bytes]] = []

    def start(argv: list[str], env: dict[str, str], name: str) -> None:
        with open(tmp_path / f"{name}.log", "wb") as log:  # the child keeps its own copy
            procs.append(
                subprocess.Popen(
                    argv,
                    cwd=tmp_path,
                    env=env,
                    stdin=subprocess.DEVNULL,
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    start_new_session=True,  # its own process group, killed in the finally
                )
            )

    try:
        # the Prefect server the workers reach (README step 4, on 127.0.0.1 here)
        start(
            [
                str(BIN / "prefect"),
                "server",
                "start",
                "--host",
                "127.0.0.1",
                "--port",
                str(api_port),
            ],
            base,
            "prefect-server",
        )
        # step 2: the scheduler and two single-threaded workers, reporting to that server
        start(
            [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(dask_port),
             "--dashboard-address", "127.0.0.1:0"],
            remote,
            "dask-scheduler",
        )  # fmt: skip
        _wait_for(lambda: _listening(dask_port), "the Dask scheduler")
        for k in range(2):
            start(
                [str(BIN / "dask"), "worker", scheduler, "--nthreads", "1",
                 "--dashboard-address", "127.0.0.1:0", "--name", f"w{k}"],
                remote,
                f"dask-worker-{k}",
            )  # fmt: skip
        _wait_for(lambda: _answers(f"{api}/health"), "the Prefect server")
        # step 3: a shared store; the run on the cluster
        cluster = tmp_path / "cluster"
        cluster.mkdir()
        _run(
            [str(BIN / "pcaimit"), "run", "--case", "table", "--max-generations", GENERATIONS,
             "--task-runner", "dask", "--dask-address", scheduler,
             "--store", str(tmp_path / "shared-store")],
            cluster,
            remote,
            tmp_path / "run-dask.log",
        )  # fmt: skip
        # the reference: threads, its own temporary server and store
        threads = tmp_path / "threads"
        threads.mkdir()
        _run(
            [str(BIN / "pcaimit"), "run", "--case", "table", "--max-generations", GENERATIONS],
            threads,
            base,
            tmp_path / "run-threads.log",
        )
        got = cluster / "runs" / "table" / "database.npz"
        ref = threads / "runs" / "table" / "database.npz"
        assert got.read_bytes() == ref.read_bytes()
        assert got.with_suffix(".json").read_bytes() == ref.with_suffix(".json").read_bytes()
        # the offspring were computed on the workers: their results are in the shared store
        assert any((tmp_path / "shared-store").iterdir())
        log = (tmp_path / "run-dask.log").read_text()
        assert re.search(r"from the cache\s+0 of \d+ tasks", log), log[-2000:]
    finally:
        for proc in procs:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGTERM)
        deadline = time.monotonic() + 15
        for proc in procs:
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        left = processes_left(marker)
        for pid in left:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
    assert not left, f"left behind: {left}"

"""A Prefect server kept between the runs of a folder (``pcaimit server``,
:mod:`pcaimit_flows.kept_server`): how a run finds it, when it stops itself, and (marked
``pipeline``) that runs use it, give the database of a temporary server byte for byte, and
that nothing of it is left after ``stop``, its idle timeout or ``kill -9``."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import processes_left, processes_with_env
from pcaimit_flows import kept_server as ks
from pcaimit_flows.cli import main
from pcaimit_flows.cli.server_command import EXIT_NOT_RUNNING
from pcaimit_flows.server_database import prefect_version
from pcaimit_flows.stale_runs import process_start

from pcaimit.errors import InvalidValueError


@pytest.fixture
def home(tmp_path, monkeypatch):
    """A Prefect home of the test's own."""
    h = tmp_path / "prefect-home"
    monkeypatch.setenv("PREFECT_HOME", str(h))
    return h


def _dead_pid() -> int:
    """A process id that no process has (a child that has exited and been reaped)."""
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def _write_record(home: Path, **fields) -> Path:
    record = {
        "pid": os.getpid(),
        "server_pid": os.getpid(),
        "api_url": "http://127.0.0.1:9/api",
        "prefect": prefect_version(),
        "idle_minutes": 30.0,
        "started": time.time(),
        **fields,
    }
    home.mkdir(parents=True, exist_ok=True)
    path = home / "kept-server.json"
    path.write_text(json.dumps(record))
    return path


def test_idle_time_counts_from_the_last_run_and_not_while_one_runs(tmp_path):
    users = tmp_path / "users"
    users.mkdir()
    now = time.time()
    # no user yet: idle since the server began to serve
    assert ks.idle_seconds(users, now - 100.0, now) == pytest.approx(
        now - max(now - 100.0, users.stat().st_mtime)
    )
    assert ks.idle_seconds(tmp_path / "missing", now - 100.0, now) == pytest.approx(100.0)
    # a live run: not idle, however long ago it began
    (users / str(os.getpid())).touch()
    assert ks.idle_seconds(users, now - 1e6, now) == 0.0
    (users / str(os.getpid())).unlink()
    # a run that died: its file is removed, and the idle time counts from that change
    dead = users / str(_dead_pid())
    dead.touch()
    os.utime(users, (now - 50.0, now - 50.0))
    idle = ks.idle_seconds(users, now - 1000.0, now)
    assert not dead.exists()
    assert 0.0 <= idle <= 50.0 + 1.0
    (users / "not-a-pid").touch()  # ignored
    assert ks.idle_seconds(users, now + 10.0, now) == 0.0  # never negative


def test_in_use_registers_the_run_for_its_duration(home):
    kept = ks.KeptServer(os.getpid(), os.getpid(), "http://127.0.0.1:9/api", "x", 30.0, 0.0)
    users = home / "kept-server.users"
    with ks.in_use(kept):
        assert (users / str(os.getpid())).exists()
        assert ks.idle_seconds(users, 0.0, time.time()) == 0.0
    assert not (users / str(os.getpid())).exists()
    assert ks.idle_seconds(users, 0.0, time.time()) < 5.0  # counts from the run's end


@pytest.fixture
def supervisor():
    """A live process in the role of a kept server's supervisor; killed at the end."""
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    yield proc.pid
    proc.kill()
    proc.wait()


def test_a_run_finds_only_a_live_answering_server_of_its_prefect_version(home, supervisor):
    assert ks.find_kept_server() is None  # no record
    path = _write_record(home, pid=_dead_pid())
    assert ks.find_kept_server() is None
    assert not path.exists(), "the record of a dead supervisor is removed"
    if Path("/proc/self/stat").exists():
        # alive, but started at another time than the record's supervisor: a reused pid
        path = _write_record(home, pid=supervisor, pid_start="1")
        assert ks.find_kept_server(check=False) is None
        assert not path.exists(), "the record of a reused pid is removed"
        path = _write_record(home, pid=supervisor, pid_start=process_start(supervisor))
        assert ks.find_kept_server(check=False) == ks.read_record(path)
    path = _write_record(home, pid=supervisor, prefect="0.0.1")
    assert ks.find_kept_server() is None
    assert path.exists(), "another Prefect version's server is left alone"
    path = _write_record(home, pid=supervisor)  # nothing listens on port 9
    assert ks.find_kept_server(check=False) == ks.read_record(path)
    assert ks.find_kept_server() is None
    path.write_text('{"pid": 1, "api_url": ')  # damaged
    assert ks.read_record(path) is None
    assert ks.find_kept_server() is None


@pytest.mark.parametrize("minutes", [-1.0, float("nan"), float("inf")])
def test_idle_minutes_must_be_a_finite_number_not_below_zero(home, minutes):
    with pytest.raises(InvalidValueError, match="idle minutes"):
        ks.start_kept_server(minutes)
    assert not (home / "kept-server.json").exists()


def test_server_status_and_stop_without_a_kept_server(home, capsys):
    assert main(["server", "status"]) == EXIT_NOT_RUNNING
    assert "no kept Prefect server runs" in capsys.readouterr().out
    assert main(["server", "stop"]) == 0
    assert "no kept Prefect server runs" in capsys.readouterr().out
    path = _write_record(home, pid=_dead_pid())
    assert main(["server", "stop"]) == 0
    assert not path.exists()


# ---- with a real server (pipeline): ~10 s of boot each


def _env(home: Path, tmp_path: Path) -> dict[str, str]:
    env = {
        **os.environ,
        "PREFECT_HOME": str(home),
        "PREFECT_RESULTS_LOCAL_STORAGE_PATH": str(tmp_path / "results"),
    }
    env.pop("PREFECT_API_URL", None)
    return env


def _cli(argv: list[str], cwd: Path, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "pcaimit_flows.cli", *argv],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


_RUN = ["run", "--case", "table", "--max-generations", "1", "--no-track", "--no-record"]


@pytest.mark.pipeline
@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs /proc")
def test_runs_use_the_kept_server_and_give_the_temporary_servers_database(tmp_path):
    kept_dir, temp_dir = tmp_path / "kept", tmp_path / "temporary"
    kept_dir.mkdir()
    temp_dir.mkdir()
    home = kept_dir / "prefect-home"
    env = _env(home, kept_dir)
    try:
        started = _cli(["server", "start", "--idle-minutes", "5"], kept_dir, env)
        assert started.returncode == 0, started.stderr
        assert "started: Prefect server http://127.0.0.1:" in started.stdout
        record = ks.read_record(home / "kept-server.json")
        assert record is not None and record.idle_minutes == 5.0
        again = _cli(["server", "start"], kept_dir, env)
        assert "already running" in again.stdout, again.stdout + again.stderr

        for _ in range(2):  # cold, then cached: both on the kept server
            run = _cli(_RUN, kept_dir, env)
            assert run.returncode == 0, run.stderr[-3000:]
            assert f"kept Prefect server {record.api_url}" in run.stderr
            assert "temporary" not in run.stderr
            assert ks.read_record(home / "kept-server.json") == record, "still running"
        assert "from the cache     " in run.stdout

        other = _cli(_RUN, temp_dir, _env(temp_dir / "prefect-home", temp_dir))
        assert other.returncode == 0, other.stderr[-3000:]
        assert "starting a temporary Prefect server" in other.stderr
        a = (kept_dir / "runs" / "table" / "database.npz").read_bytes()
        b = (temp_dir / "runs" / "table" / "database.npz").read_bytes()
        assert a == b

        status = _cli(["server", "status"], kept_dir, env)
        assert status.returncode == 0 and record.api_url in status.stdout
        stopped = _cli(["server", "stop"], kept_dir, env)
        assert stopped.returncode == 0 and "stopped" in stopped.stdout
        assert not (home / "kept-server.json").exists()
        left = processes_left(f"PREFECT_HOME={home}")
        assert not left, f"left behind after stop: {left}"
    finally:
        for pid in processes_with_env(f"PREFECT_HOME={home}"):
            os.kill(pid, signal.SIGKILL)


@pytest.mark.pipeline
@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs /proc")
def test_the_kept_server_waits_for_a_run_stops_when_idle_and_after_kill_9(tmp_path):
    home = tmp_path / "prefect-home"
    env = _env(home, tmp_path)
    try:
        started = _cli(["server", "start", "--idle-minutes", "0.1"], tmp_path, env)  # 6 s
        assert started.returncode == 0, started.stderr
        # the run (20-40 s) outlasts the idle timeout: it holds the server while it runs
        run = _cli(_RUN, tmp_path, env)
        assert run.returncode == 0, run.stderr[-3000:]
        assert "kept Prefect server" in run.stderr
        left = processes_left(f"PREFECT_HOME={home}", seconds=30.0)
        assert not left, f"still there 30 s after a 6 s idle timeout: {left}"
        assert not (home / "kept-server.json").exists()

        started = _cli(["server", "start", "--idle-minutes", "0"], tmp_path, env)  # never
        assert started.returncode == 0, started.stderr
        record = ks.read_record(home / "kept-server.json")
        assert record is not None
        time.sleep(3.0)
        assert processes_with_env(f"PREFECT_HOME={home}"), "idle timeout 0 means never"
        os.kill(record.pid, signal.SIGKILL)
        left = processes_left(f"PREFECT_HOME={home}")
        assert not left, f"left behind 10 s after kill -9 of the supervisor: {left}"
        status = _cli(["server", "status"], tmp_path, env)
        assert status.returncode == EXIT_NOT_RUNNING
        assert not (home / "kept-server.json").exists(), "the dead server's record is removed"
    finally:
        for pid in processes_with_env(f"PREFECT_HOME={home}"):
            os.kill(pid, signal.SIGKILL)

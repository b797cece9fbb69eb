"""MLflow tracking in a process of its own (pcaimit_flows.tracking_process): the same run as
one logged in this process, owned by this process, errors that name what failed, and ends
that leave no run RUNNING and no process behind (kill -9 of the flow's process, Ctrl-C, a
refused command)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

pytest.importorskip("mlflow")

from mlflow.tracking import MlflowClient
from pcaimit_flows.config import PipelineConfig
from pcaimit_flows.run_metrics import generation_metrics
from pcaimit_flows.stale_runs import HOST_TAG, PID_TAG, START_TAG, process_tags
from pcaimit_flows.tracking import RunTracker
from pcaimit_flows.tracking_process import (
    RemoteRunTracker,
    TrackingError,
    TrackingProcess,
    launch_shared,
)

from pcaimit.case_study import bundled_demo_folder
from pcaimit.evolution import GenerationReport

TABLE = bundled_demo_folder("table")


@pytest.fixture
def store(tmp_path, monkeypatch) -> str:
    monkeypatch.setenv("PREFECT_HOME", str(tmp_path / "home"))
    return f"sqlite:///{tmp_path / 'mlflow.db'}"


def _report(generation: int) -> GenerationReport:
    return GenerationReport(
        generation=generation,
        tried=5,
        accepted=3,
        rejected={},
        waiting=1,
        offspring_costs={0: 1.5},
        torque_avg=40.0 - generation,
        coverage=0.5,
        n_primitives=19,
    )


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (exited, not yet reaped by its parent) is not running
    stat = Path(f"/proc/{pid}/stat")
    return not (stat.exists() and stat.read_text().rpartition(")")[2].split()[0] == "Z")


def _wait_gone(pid: int, timeout: float = 60.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not _alive(pid):
            return True
        time.sleep(0.1)
    return False


def test_a_remote_run_has_the_params_metrics_and_owner_of_one_logged_here(store, tmp_path):
    files = sorted(TABLE.glob("*.c3d"))[:2]
    cfg = PipelineConfig(case="table", tracking_uri=store, out=tmp_path / "runs")
    here = RunTracker.start(
        cfg, "hrp2", n_demos=2, task_runner="T", tracking_uri=store, files=files
    )
    remote = RemoteRunTracker.start(
        cfg, "hrp2", n_demos=2, task_runner="T", tracking_uri=store, files=files
    )
    for gen in (1, 2):
        here.log_generation(_report(gen))
        remote.log_generation(_report(gen))
    here.fail(RuntimeError("stop\nhere"))
    remote.fail(RuntimeError("stop\nhere"))
    assert not remote.process.alive  # it started its own process, and closed it
    client = MlflowClient(store)
    a, b = client.get_run(here.run_id), client.get_run(remote.run_id)
    assert a.info.run_id != b.info.run_id
    assert a.data.params == b.data.params and a.data.params["robot"] == "hrp2"
    assert a.data.metrics == b.data.metrics == generation_metrics(_report(2))
    history = client.get_metric_history(b.info.run_id, "torque_avg")
    assert [(m.step, m.value) for m in history] == [(1, 39.0), (2, 38.0)]
    assert b.info.status == a.info.status == "FAILED"
    assert b.data.tags["error"] == a.data.tags["error"] == "RuntimeError: stop here"
    # owned by this process, not by the tracking process
    assert b.data.tags[PID_TAG] == str(os.getpid()) == a.data.tags[PID_TAG]
    assert b.data.tags[START_TAG] == process_tags()[START_TAG]
    assert b.data.tags["mlflow.source.name"] == a.data.tags["mlflow.source.name"]
    assert b.inputs.dataset_inputs[0].dataset.digest == a.inputs.dataset_inputs[0].dataset.digest


def test_the_flows_process_does_not_import_mlflow(store, tmp_path):
    code = textwrap.dedent(
        f"""
        import sys
        from pathlib import Path
        from pcaimit_flows.config import PipelineConfig
        from pcaimit_flows.tracking_process import RemoteRunTracker
        cfg = PipelineConfig(case="table", tracking_uri={store!r}, out=Path({str(tmp_path)!r}))
        t = RemoteRunTracker.start(cfg, "hrp2", n_demos=0, task_runner="T", tracking_uri={store!r})
        print(t.run_id)
        t.fail(KeyboardInterrupt())
        print("mlflow" in sys.modules)
        """
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True
    )
    run_id, imported = out.stdout.split()
    assert imported == "False"
    run = MlflowClient(store).get_run(run_id)
    assert run.info.status == "KILLED" and run.data.tags["error_type"] == "KeyboardInterrupt"


def test_a_failure_names_what_failed_and_reaches_the_flow(store, tmp_path):
    cfg = PipelineConfig(case="table", tracking_uri=store, out=tmp_path / "runs")
    with launch_shared(store) as process:
        tracker = RemoteRunTracker.start(
            cfg, "hrp2", n_demos=0, task_runner="T", tracking_uri=store
        )
        assert tracker.process is process  # the shared one
        process.send("metrics", "no-such-run", {"x": 1.0}, 0)  # not waited for ...
        with pytest.raises(TrackingError, match="LookupError: no run 'no-such-run'") as err:
            for _ in range(600):  # ... its failure arrives later
                process.check()
                time.sleep(0.05)
        assert str(process.log) in str(err.value)
        tracker.fail(RuntimeError("x"))
        assert process.alive  # a shared process outlives the run
    assert not process.alive
    # a store that cannot be opened: the run's start fails, with MLflow's reason
    (tmp_path / "a-file").write_text("not a folder")
    uri = f"sqlite:///{tmp_path / 'a-file' / 'm.db'}"
    bad = PipelineConfig(case="table", tracking_uri=uri, out=tmp_path)
    broken = RemoteRunTracker.start(
        bad, "hrp2", n_demos=0, task_runner="T", tracking_uri=bad.tracking_uri
    )
    with pytest.raises(TrackingError, match="MLflow tracking failed") as err:
        for _ in range(600):  # a generation's check raises it once it has arrived
            broken.log_generation(_report(1))
            time.sleep(0.05)
    assert "a-file" in str(err.value)  # MLflow's reason names the store's path
    broken.fail(RuntimeError("x"))  # never raises
    assert not broken.process.alive


def test_a_killed_flow_process_leaves_its_run_killed_and_no_process(store, tmp_path):
    code = textwrap.dedent(
        f"""
        import os, signal, sys
        from pathlib import Path
        from pcaimit_flows.config import PipelineConfig
        from pcaimit_flows.tracking_process import RemoteRunTracker
        cfg = PipelineConfig(case="table", tracking_uri={store!r}, out=Path({str(tmp_path)!r}))
        t = RemoteRunTracker.start(cfg, "hrp2", n_demos=0, task_runner="T", tracking_uri={store!r})
        print(t.run_id, t.process._process.pid, flush=True)
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == -signal.SIGKILL
    run_id, pid = out.stdout.split()
    assert _wait_gone(int(pid)), "the tracking process outlived the flow's process"
    run = MlflowClient(store).get_run(run_id)
    assert run.info.status == "KILLED"
    assert run.data.tags["error_type"] == "ProcessDied"
    assert run.data.tags[HOST_TAG] and run.data.tags[PID_TAG] != pid


def test_ctrl_c_leaves_the_tracking_process_to_end_the_run(store, tmp_path):
    cfg = PipelineConfig(case="table", tracking_uri=store, out=tmp_path / "runs")
    tracker = RemoteRunTracker.start(cfg, "hrp2", n_demos=0, task_runner="T", tracking_uri=store)
    run_id = tracker.run_id
    os.kill(tracker.process._process.pid, signal.SIGINT)  # as the terminal's Ctrl-C does
    time.sleep(0.5)
    assert tracker.process.alive
    tracker.fail(KeyboardInterrupt())
    run = MlflowClient(store).get_run(run_id)
    assert run.info.status == "KILLED" and run.data.tags["error_type"] == "KeyboardInterrupt"


def test_a_process_never_used_stops_at_once_and_leaves_no_log(tmp_path, monkeypatch):
    monkeypatch.setenv("PREFECT_HOME", str(tmp_path / "home"))
    process = TrackingProcess.launch(f"sqlite:///{tmp_path / 'mlflow.db'}")
    assert process.log.exists()
    t0 = time.monotonic()
    process.close()  # while it still imports MLflow
    assert time.monotonic() - t0 < 5.0
    assert not process.alive and not process.log.exists()
    assert not (tmp_path / "mlflow.db").exists()

"""MLflow tracking without Prefect: run names, context tags, dataset input, statuses, real
timestamps, and the database as a pyfunc model served over HTTP."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("mlflow")

from mlflow.tracking import MlflowClient
from mlflow.utils.git_utils import get_git_commit
from pcaimit_flows.config import PipelineConfig
from pcaimit_flows.served_model import (
    REQUIREMENT_MODULES,
    _requirement_modules,
    log_database_model,
    predict_motions,
)
from pcaimit_flows.tracking import RunTracker
from pcaimit_flows.tracking_context import demonstrations_dataset

import pcaimit
from pcaimit.case_study import bundled_demo_folder, common_start
from pcaimit.database import MotionDatabase
from pcaimit.retargeting import retarget_folder
from pcaimit.robot import Arm
from pcaimit.workspace import load_workspace

TABLE = bundled_demo_folder("table")


@pytest.fixture
def store(tmp_path) -> str:
    return f"sqlite:///{tmp_path / 'mlflow.db'}"


def _start(store: str, tmp_path: Path, files) -> RunTracker:
    cfg = PipelineConfig(case="table", tracking_uri=store, out=tmp_path / "runs")
    return RunTracker.start(
        cfg,
        Arm.default().name,
        n_demos=len(files),
        task_runner="T",
        tracking_uri=store,
        files=files,
    )


def test_runs_have_distinct_names_context_tags_and_the_demonstrations(store, tmp_path):
    files = sorted(TABLE.glob("*.c3d"))[:3]
    t0 = time.time() * 1000
    a, b = _start(store, tmp_path, files), _start(store, tmp_path, files)
    client = MlflowClient(store)
    ra, rb = client.get_run(a.run_id), client.get_run(b.run_id)
    assert ra.info.run_name != rb.info.run_name
    assert ra.info.run_name.startswith("table #1 ") and rb.info.run_name.startswith("table #2 ")
    for run in (ra, rb):
        tags = run.data.tags
        assert tags["mlflow.user"] and tags["mlflow.source.type"] == "LOCAL"
        commit = get_git_commit(str(Path(pcaimit.__file__).parent))
        if commit is not None:  # a checkout (not an installed wheel)
            assert tags["mlflow.source.git.commit"] == commit
        (inp,) = run.inputs.dataset_inputs
        assert inp.dataset.name == "table-demonstrations"
        assert {t.key: t.value for t in inp.tags}["mlflow.data.context"] == "training"
        assert inp.dataset.digest == demonstrations_dataset(files, name="x").digest
    # the digest is of the files' content: another file set gives another digest
    other = sorted(TABLE.glob("*.c3d"))[1:4]
    assert (
        demonstrations_dataset(other, name="x").digest != ra.inputs.dataset_inputs[0].dataset.digest
    )
    a.log_metrics({"torque_avg": 1.0}, 0)
    (m,) = client.get_metric_history(a.run_id, "torque_avg")
    assert t0 - 1000 <= m.timestamp <= time.time() * 1000 + 1000  # a real time, not 1970


def test_failed_and_interrupted_runs_carry_status_and_error(store, tmp_path):
    files = sorted(TABLE.glob("*.c3d"))[:1]
    killed, failed = _start(store, tmp_path, files), _start(store, tmp_path, files)
    killed.fail(KeyboardInterrupt())
    failed.fail(RuntimeError("optimiser diverged\nin generation 2"))
    client = MlflowClient(store)
    rk, rf = client.get_run(killed.run_id), client.get_run(failed.run_id)
    assert rk.info.status == "KILLED" and rk.data.tags["error_type"] == "KeyboardInterrupt"
    assert rf.info.status == "FAILED"
    assert rf.data.tags["error"] == "RuntimeError: optimiser diverged in generation 2"


@pytest.fixture(scope="module")
def database() -> MotionDatabase:
    arm = Arm.default()
    demos = retarget_folder(TABLE, arm)
    return MotionDatabase.from_primitives(
        np.stack([d.p for d in demos]),
        load_workspace("table"),
        start=common_start(demos),
        dt=demos[0].dt,
        arm=arm,
    )


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.pipeline
def test_the_database_is_served_as_a_registered_pyfunc_model(database, store, tmp_path):
    path = tmp_path / "database.npz"
    database.save(path)
    client = MlflowClient(store)
    exp = client.create_experiment("e", artifact_location=(tmp_path / "art").as_uri())
    run = client.create_run(exp)
    info = log_database_model(run.info.run_id, store, path, database, case="table")
    assert info.registered_model_version == 1
    assert [i.name for i in info.signature.inputs.inputs] == ["x", "y", "z", "q_E"]
    port = _free_port()
    env = dict(os.environ, MLFLOW_TRACKING_URI=store)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    mlflow_cli = shutil.which("mlflow", path=env["PATH"]) or "mlflow"
    command = [mlflow_cli, "models", "serve", "-m", "models:/pcaimit-table/1"]
    command += ["--env-manager", "local", "-h", "127.0.0.1", "-p", str(port)]
    server = subprocess.Popen(
        command,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.time() + 120
        while True:
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{port}/ping", timeout=2)
                break
            except OSError:
                assert server.poll() is None, "mlflow models serve exited"
                assert time.time() < deadline, "the model server did not come up"
                time.sleep(0.5)
        targets = [[0.35, -0.15, -0.25], [0.30, -0.10, -0.25]]
        body = json.dumps({"dataframe_split": {"columns": ["x", "y", "z"], "data": targets}})
        request = urllib.request.Request(
            f"http://127.0.0.1:{port}/invocations",
            data=body.encode(),
            headers={"Content-Type": "application/json"},
        )
        with urllib.request.urlopen(request, timeout=60) as response:
            answer = json.loads(response.read())["predictions"]
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=30)
    assert len(answer) == 2
    expected = predict_motions(database, pd.DataFrame(targets, columns=["x", "y", "z"]))
    for k, got in enumerate(answer):
        motion = database.generate(np.array(targets[k]), nearest=True)
        assert got["region"] == expected["region"][k] == motion.region
        assert got["feasible"] is bool(expected["feasible"][k]) is motion.feasible
        # the trajectory that came over HTTP is the library's, and it ends at the target
        assert np.allclose(np.array(got["p"], dtype=float), motion.p, rtol=0, atol=1e-12)
        assert np.allclose(np.array(got["p"])[-1, :3], targets[k], atol=1e-9)
    # and the check can fail: the other target's motion is not this one's
    assert not np.allclose(np.array(answer[0]["p"]), database.generate(np.array(targets[1])).p)


def test_system_metrics_are_off_by_default_and_stop_with_the_run(store, tmp_path):
    files = sorted(TABLE.glob("*.c3d"))[:1]
    assert _start(store, tmp_path, files).monitor is None
    cfg = PipelineConfig(case="table", out=tmp_path / "runs", system_metrics=True)
    tracker = RunTracker.start(
        cfg, Arm.default().name, n_demos=1, task_runner="T", tracking_uri=store, files=files
    )
    thread = tracker.monitor._process
    assert thread is not None and thread.is_alive()
    tracker.fail(RuntimeError("stop"))
    assert tracker.monitor is None and not thread.is_alive()


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_the_next_run_marks_runs_of_dead_processes_killed(store, tmp_path):
    from pcaimit_flows.stale_runs import HOST_TAG, PID_TAG, START_TAG, process_tags

    client = MlflowClient(store)
    exp = client.create_experiment("pcaimit-table")
    here = socket.gethostname()
    dead = client.create_run(exp, tags={HOST_TAG: here, PID_TAG: str(_dead_pid())})
    reused = client.create_run(
        exp, tags={HOST_TAG: here, PID_TAG: str(os.getpid()), START_TAG: "1"}
    )
    alive = client.create_run(exp, tags=process_tags())
    elsewhere = client.create_run(exp, tags={HOST_TAG: "other-host", PID_TAG: "1"})
    untagged = client.create_run(exp)
    files = sorted(TABLE.glob("*.c3d"))[:1]
    new = _start(store, tmp_path, files)
    status = {r: client.get_run(r.info.run_id).info.status for r in (dead, reused, alive)}
    assert status[dead] == "KILLED" and status[reused] == "KILLED", status
    assert status[alive] == "RUNNING"
    for run in (elsewhere, untagged):
        assert client.get_run(run.info.run_id).info.status == "RUNNING"
    tags = client.get_run(dead.info.run_id).data.tags
    assert tags["error_type"] == "ProcessDied" and "ended without ending this run" in tags["error"]
    own = client.get_run(new.run_id).data.tags
    assert own[PID_TAG] == str(os.getpid()) and own[HOST_TAG] == here and own[START_TAG]
    new.fail(RuntimeError("x"))


def test_the_requirement_check_without_mlflows_full_module_map_finds_the_same():
    """Inside ``_requirement_modules`` MLflow's requirement check sees the installed pcaimit
    and mlflow, and still reports a version pcaimit is not; the full map is unset again
    afterwards (and an existing one is never replaced)."""
    import mlflow
    from mlflow.utils import requirements_utils as ru

    built = ru._MODULES_TO_PACKAGES, ru._PACKAGES_TO_MODULES  # by an earlier test, maybe
    ru._MODULES_TO_PACKAGES = ru._PACKAGES_TO_MODULES = None
    version = ru._get_installed_version("pcaimit")
    with _requirement_modules(REQUIREMENT_MODULES):
        assert ru._check_requirement_satisfied("pcaimit[pipeline]") is None
        assert ru._check_requirement_satisfied(f"mlflow=={mlflow.__version__}") is None
        miss = ru._check_requirement_satisfied("pcaimit==0.0.0.dev0")
        assert miss is not None and miss.installed_version == version
    assert ru._MODULES_TO_PACKAGES is None and ru._PACKAGES_TO_MODULES is None
    full = {"numpy": ["numpy"]}
    ru._MODULES_TO_PACKAGES = full
    try:
        with _requirement_modules(REQUIREMENT_MODULES):
            assert ru._MODULES_TO_PACKAGES is full
    finally:
        ru._MODULES_TO_PACKAGES, ru._PACKAGES_TO_MODULES = built


def test_a_store_opened_in_a_thread_while_a_run_starts_is_created_once(
    store, tmp_path, monkeypatch
):
    """``pcaimit run`` opens the MLflow store in a thread while the Prefect server boots,
    and the flow's run may start while it is still creating a new one: the two wait for
    each other (a second creation of the same new sqlite store races its migrations)."""
    import threading

    from pcaimit_flows.tracking import open_store

    errors: list[BaseException] = []

    def opening() -> None:
        try:
            open_store(store)
        except BaseException as exc:  # pragma: no cover - the failure this test is for
            errors.append(exc)

    from mlflow.store.tracking.sqlalchemy_store import SqlAlchemyStore

    built = []
    original = SqlAlchemyStore.__init__

    def counted(self, db_uri, *args, **kwargs):
        if db_uri == store:
            built.append(threading.current_thread().name)
        original(self, db_uri, *args, **kwargs)

    monkeypatch.setattr(SqlAlchemyStore, "__init__", counted)
    threads = [threading.Thread(target=opening) for _ in range(3)]
    for t in threads:
        t.start()
    tracker = _start(store, tmp_path, sorted(TABLE.glob("*.c3d"))[:1])
    for t in threads:
        t.join()
    assert not errors
    assert len(built) == 1, built  # one store for the URI, not one per thread
    client = MlflowClient(store)
    assert client.get_run(tracker.run_id).info.run_name.startswith("table #1 ")
    assert [e.name for e in client.search_experiments()] == ["pcaimit-table", "Default"]

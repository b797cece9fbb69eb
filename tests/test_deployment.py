"""The deployments of ``prefect.yaml``: deployed to a temporary Prefect server, run with
``prefect deployment run`` and executed by a local ``process`` worker (the commands of
docs/tracking-and-replay.md, in a temporary folder)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("prefect")

from prefect.settings import PREFECT_API_URL
from prefect.testing.utilities import prefect_test_harness

from pcaimit.case_study import bundled_demo_folder

pytestmark = pytest.mark.pipeline

REPO = Path(__file__).resolve().parents[1]


def _prefect(args: list[str], cwd: Path, env: dict[str, str], timeout: int = 300) -> str:
    exe = Path(sys.executable).parent / "prefect"
    done = subprocess.run(
        [str(exe), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )
    assert done.returncode == 0, (args, done.stdout[-3000:], done.stderr[-3000:])
    return done.stdout + done.stderr


def test_a_deployment_run_is_executed_by_a_process_worker(tmp_path):
    shutil.copy(REPO / "flows" / "prefect.yaml", tmp_path / "deployments.yaml")
    demos = tmp_path / "demos"
    demos.mkdir()
    for f in sorted(bundled_demo_folder("table").glob("*.c3d"))[:5]:
        shutil.copy(f, demos / f.name)
    with prefect_test_harness(server_startup_timeout=120):
        env = dict(os.environ, PREFECT_API_URL=str(PREFECT_API_URL.value()))
        env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
        env["PREFECT_CLI_PROMPT"] = "false"
        env["PWD"] = str(tmp_path)  # prefect.yaml: the working directory is {{ $PWD }}
        _prefect(["work-pool", "create", "pcaimit", "--type", "process"], tmp_path, env)
        out = _prefect(
            ["--no-prompt", "deploy", "--prefect-file", "deployments.yaml", "--all"], tmp_path, env
        )
        assert "pcaimit-case/table" in out and "pcaimit-case/shelf" in out
        params = ["max_generations=1", "max_iterations=2", "demos_dir=demos", "n_check=5"]
        params += ["record=false", f"tracking_uri=sqlite:///{tmp_path / 'mlflow.db'}"]
        run = _prefect(
            ["deployment", "run", "pcaimit-case/table", *(f"-p={p}" for p in params)],
            tmp_path,
            env,
        )
        flow_run_id = run.split("UUID:")[1].split()[0]
        _prefect(["worker", "start", "--pool", "pcaimit", "--run-once"], tmp_path, env, 900)
        state = _prefect(["flow-run", "inspect", flow_run_id], tmp_path, env)
    assert "COMPLETED" in state, state[-2000:]
    # the worker ran the pipeline in the deployment's working directory
    assert (tmp_path / "runs" / "table" / "database.npz").is_file()
    assert (tmp_path / "mlflow.db").is_file()

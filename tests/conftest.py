"""Shared fixtures: seeded generators, smooth synthetic demonstrations, the test environment.

The real lab recordings (C3D, TRC, Vicon CSV of a biomechanics lab, not part of the
repository) are found through the environment variable ``PCAIMIT_MOCAP_FIXTURES`` (a
folder holding ``markers_analogs.c3d``, ``markers.trc``, ``markers.csv``); the tests that
need them skip, saying so, when it is unset. Prefect and MLflow get a temporary home for
the whole session, set before either is imported.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]

#: Environment variable naming the folder of the real lab recordings.
FIXTURES_ENV = "PCAIMIT_MOCAP_FIXTURES"
LAB_FIXTURES = Path(os.environ[FIXTURES_ENV]) if os.environ.get(FIXTURES_ENV) else None
#: Skip reason of the tests that need the lab recordings.
NO_LAB_FIXTURES = f"no lab recordings: set {FIXTURES_ENV} to their folder"

_SESSION_HOME: Path | None = None


def processes_with_env(entry: str) -> dict[int, str]:
    """pid -> command line of every other process whose environment holds ``entry``
    (``"NAME=value"``), read from ``/proc`` (what a test leaves behind)."""
    out = {}
    want = entry.encode()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            env = (proc / "environ").read_bytes().split(b"\0")
            cmd = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if want in env:
            out[int(proc.name)] = cmd
    return out


def processes_left(entry: str, seconds: float = 10.0) -> dict[int, str]:
    """:func:`processes_with_env` once it is empty, or after ``seconds`` (processes that
    are still stopping get that long)."""
    deadline = time.monotonic() + seconds
    left = processes_with_env(entry)
    while left and time.monotonic() < deadline:
        time.sleep(0.2)
        left = processes_with_env(entry)
    return left


def lab_fixture(name: str) -> Path:
    """Path of one lab recording (may not exist: the caller skips on ``is_file()``)."""
    return (LAB_FIXTURES or Path("/nonexistent")) / name


def pytest_configure(config: pytest.Config) -> None:
    """Temporary Prefect home, result store and MLflow store for the session (before prefect
    is imported), user cache folder (the Prefect database template); analytics and
    telemetry off; no outside Prefect API. Runs of tests that
    set no store of their own go to the session's MLflow store, not to ``mlflow.db`` in the
    working directory (the checkout)."""
    global _SESSION_HOME
    _SESSION_HOME = Path(tempfile.mkdtemp(prefix="pcaimit-tests-"))
    for key, value in {
        "PREFECT_HOME": str(_SESSION_HOME / "prefect-home"),
        "PREFECT_RESULTS_LOCAL_STORAGE_PATH": str(_SESSION_HOME / "prefect-results"),
        "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
        "DO_NOT_TRACK": "true",
        "MLFLOW_DISABLE_TELEMETRY": "true",
        "PREFECT_LOGGING_LEVEL": "WARNING",
        # the HMAC key of the result stores, not the user's own
        "PCAIMIT_RESULT_KEY_FILE": str(_SESSION_HOME / "result-store.key"),
        "MLFLOW_TRACKING_URI": f"sqlite:///{_SESSION_HOME / 'mlflow.db'}",
        # the migrated Prefect database template of the session, not the user's cache
        "PCAIMIT_CACHE_DIR": str(_SESSION_HOME / "cache"),
    }.items():
        os.environ[key] = value
    os.environ.pop("PREFECT_API_URL", None)


def pytest_unconfigure(config: pytest.Config) -> None:
    if _SESSION_HOME is not None:
        shutil.rmtree(_SESSION_HOME, ignore_errors=True)


def reaching_demos(
    rng: np.random.Generator, n_demos: int = 8, n_steps: int = 201, n_dims: int = 4
) -> np.ndarray:
    """Smooth reaching-like motions with independent modes, shape (n_demos, n_steps, n_dims)."""
    s = np.linspace(0.0, 1.0, n_steps)[:, None]
    ramp = 10 * s**3 - 15 * s**4 + 6 * s**5
    out = []
    for _ in range(n_demos):
        start = rng.normal(0.0, 0.05, n_dims)
        goal = rng.normal(0.3, 0.1, n_dims)
        bump = rng.normal(0.0, 0.05, n_dims) * np.sin(np.pi * s)
        wiggle = rng.normal(0.0, 0.02, n_dims) * np.sin(2 * np.pi * s)
        tilt = rng.normal(0.0, 0.02, n_dims) * s**2
        out.append(start + (goal - start) * ramp + bump + wiggle + tilt)
    return np.stack(out)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


@pytest.fixture
def demos(rng: np.random.Generator) -> np.ndarray:
    return reaching_demos(rng)

"""Orchestration pieces of the pipeline that need no Prefect server: the offspring batches,
the content key of pcaimit objects without dataclass, the runner check without prefect, and
an unreachable ``PREFECT_API_URL``."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from pcaimit_flows.cache_keys import fingerprint
from pcaimit_flows.runners import check_task_runner
from pcaimit_flows.tasks import batches

from pcaimit.case_study import bundled_demo_folder
from pcaimit.database import MotionDatabase
from pcaimit.errors import InvalidValueError
from pcaimit.retargeting import retarget_folder
from pcaimit.robot import Arm
from pcaimit.workspace import load_workspace


@pytest.mark.parametrize(("n_items", "n"), [(19, 2), (19, 3), (5, 8), (1, 2), (116, 2)])
def test_batches_cover_every_item_once_round_robin_and_balanced(n_items, n):
    groups = batches(list(range(n_items)), n)
    assert len(groups) == min(n, n_items)
    assert sorted(i for g in groups for i in g) == list(range(n_items))
    sizes = [len(g) for g in groups]
    assert max(sizes) - min(sizes) <= 1
    for k, group in enumerate(groups):  # item i in batch i mod n
        assert all(i % len(groups) == k for i in group), group


@pytest.fixture(scope="module")
def database() -> MotionDatabase:
    arm = Arm.default()
    demos = retarget_folder(bundled_demo_folder("table"), arm)[:5]
    P = np.stack([d.p for d in demos])
    return MotionDatabase.from_primitives(
        P, load_workspace("table"), start=P[:, 0].mean(axis=0), dt=demos[0].dt, arm=arm
    )


def test_a_database_is_keyed_by_its_content(database):
    """The outputs task takes the database: its key is stable across copies and changes
    with one sample of one cluster's mean."""
    key = fingerprint(database)
    assert key == fingerprint(database)
    cluster = database.clusters[0]
    basis = cluster.basis
    mean = basis.mean.copy()
    mean[3, 1] = np.nextafter(mean[3, 1], np.inf)
    other = type(basis).__new__(type(basis))
    other.__dict__.update(vars(basis))
    other.__dict__["mean"] = mean
    moved = type(database).__new__(type(database))
    moved.__dict__.update(vars(database))
    moved.__dict__["clusters"] = (replace(cluster, basis=other), *database.clusters[1:])
    assert fingerprint(moved) != key


def test_runner_arguments_are_checked_without_importing_prefect():
    code = (
        "import sys\n"
        "from pcaimit_flows.runners import check_task_runner\n"
        "assert check_task_runner('dask', workers=2, dask_address='tcp://h:8786') == 2\n"
        "assert 'prefect' not in sys.modules, sorted(m for m in sys.modules if 'prefect' in m)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    with pytest.raises(InvalidValueError, match="needs --task-runner dask"):
        check_task_runner("threads", dask_address="tcp://h:8786")
    with pytest.raises(InvalidValueError, match="tcp://host:8786"):
        check_task_runner("dask", dask_address="h:8786")
    with pytest.raises(InvalidValueError, match="workers: expected >= 1"):
        check_task_runner("threads", workers=0)

"""Orchestration pieces of the pipeline that need no Prefect server: the offspring batches,
the content key of pcaimit objects without dataclass, the runner check without prefect, and
an unreachable ``PREFECT_API_URL``."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass, replace

import numpy as np
import pytest
from pcaimit_flows.cache_keys import fingerprint
from pcaimit_flows.progress import _OBSERVER, observe
from pcaimit_flows.runners import check_task_runner
from pcaimit_flows.tasks import (
    as_is,
    batches,
    offspring_layout,
    offspring_task,
    parameter_wrapper,
)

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


def test_as_is_hands_the_value_over_without_prefect_walking_through_it():
    """What the pipeline relies on for its large parameters: Prefect neither collects
    inputs from inside an ``as_is`` value at submit nor walks it when the task starts, and
    the task receives the value itself. A plain value is walked down to its arrays (the
    control: the check can fail)."""
    from prefect.utilities.collections import visit_collection
    from prefect.utilities.engine import collect_task_run_inputs_sync

    from pcaimit.workspace.regions import Box

    value = {"boxes": [Box(f"box{i}", (0.0, 0.0, 0.0), (1.0, 1.0, 1.0)) for i in range(50)]}
    seen: list[object] = []

    def walk(expr):
        seen.clear()
        return visit_collection(
            expr,
            visit_fn=lambda x: seen.append(x) or x,
            return_data=True,
            max_depth=-1,
            remove_annotations=True,
        )

    assert walk(value) == value
    assert len(seen) > 100  # the dict, its list, every box and every field of it
    assert walk(as_is(value)) is value
    assert len(seen) <= 2  # the annotation and the value, nothing inside
    assert collect_task_run_inputs_sync(as_is(value)) == set()


def test_parameters_are_handed_over_as_is_only_on_the_flows_thread_pool():
    """prefect-dask hands an annotation over to the task as the plain tuple it is made of,
    so there the parameters go as they are."""
    from prefect.task_runners import ThreadPoolTaskRunner
    from prefect_dask import DaskTaskRunner

    value = (1, 2)
    assert parameter_wrapper(ThreadPoolTaskRunner(max_workers=2)) is as_is
    assert parameter_wrapper(DaskTaskRunner())(value) is value
    assert parameter_wrapper(None)(value) is value


def test_offspring_layout_one_task_on_threads_or_one_batch_per_worker():
    from prefect.task_runners import ThreadPoolTaskRunner
    from prefect_dask import DaskTaskRunner

    threads = ThreadPoolTaskRunner(max_workers=3)
    assert offspring_layout(threads, 3, None) == (1, 3)  # one task run, three threads
    assert offspring_layout(DaskTaskRunner(), 4, None) == (4, 1)  # spread over the workers
    assert offspring_layout(threads, 3, 5) == (5, 1)  # asked for: five batches
    assert offspring_layout(None, 0, None) == (1, 1)


def test_a_batch_on_threads_gives_the_results_in_the_order_of_its_items():
    """The threaded batch returns what the sequential one does, in the items' order, even
    when the later items finish first; the work runs on more than one thread."""
    import threading
    import time

    names: set[str] = set()

    @dataclass(frozen=True)
    class Item:
        i: int
        generation: int = 4

    def work(item: Item) -> tuple[int, int]:
        names.add(threading.current_thread().name)
        time.sleep(0.02 * (8 - item.i))  # the first items take longest
        return item.i, item.i**2

    class Seen:
        def __init__(self) -> None:
            self.calls: list[tuple[int, int, int]] = []

        def offspring(self, generation: int, done: int, total: int) -> None:
            self.calls.append((generation, done, total))

    items = tuple(Item(i) for i in range(8))
    sequential = offspring_task.fn(work, items, (1, 1))
    seen = Seen()
    token = observe(seen)
    try:
        threaded = offspring_task.fn(work, items, (1, 1), 3)
    finally:
        _OBSERVER.reset(token)
    assert threaded == sequential == tuple((i, i * i) for i in range(8))
    assert len({n for n in names if n.startswith("offspring")}) == 3
    assert seen.calls == [(4, k, 8) for k in range(1, 9)]  # each as it ends


def test_a_failed_offspring_fails_its_threaded_batch_without_the_rest():
    """The first failure ends the batch: the offspring not started yet are not computed."""
    import threading
    import time

    started: list[int] = []
    lock = threading.Lock()

    @dataclass(frozen=True)
    class Item:
        i: int
        generation: int = 1

    def work(item: Item) -> int:
        with lock:
            started.append(item.i)
        if item.i == 0:
            raise RuntimeError("offspring 0 failed")
        time.sleep(0.05)
        return item.i

    with pytest.raises(RuntimeError, match="offspring 0 failed"):
        offspring_task.fn(work, tuple(Item(i) for i in range(40)), (1, 1), 2)
    assert len(started) < 10, started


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

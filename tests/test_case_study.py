"""The table case end to end on the bundled demonstrations, with a short evolution."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pcaimit.case_study import THESIS, chapter4_table, run_case, write_case_outputs
from pcaimit.database import MotionDatabase
from pcaimit.evolution import EvolutionConfig


@pytest.fixture(scope="module")
def table():
    return run_case("table", config=EvolutionConfig(max_generations=2, max_iterations=3))


def test_counts_of_the_table_case(table):
    assert len(table.demos) == THESIS["table"]["demonstrations"] == 16
    assert (len(table.condition_sets.xyz), table.condition_sets.n_reachable) == (32, 19)
    assert len(table.evolution.reports) == 2
    assert table.evolution.reports[0].tried > 0
    # every demonstration starts where the offspring start (the common start)
    starts = np.array([d.p[0] for d in table.demos])
    np.testing.assert_allclose(starts.mean(axis=0), table.database.start, atol=1e-12)
    assert np.abs(starts - table.database.start).max() < 0.02


def test_torque_cost_falls_over_the_generations_once_the_sets_are_covered(table):
    curve = table.torque_curve
    assert len(curve) == 3 and np.all(np.isfinite(curve))
    assert curve[-1] < curve[0]


def test_outputs_are_written_and_the_database_loads(table, tmp_path):
    outputs = write_case_outputs(table, tmp_path, n_check=20)
    names = set(outputs.files)
    assert all(p.is_file() and p.parent == tmp_path for p in outputs.files.values())
    assert {
        "database.npz",
        "fig4_3_torque.png",
        "fig4_primitives.png",
        "fig4_generated.png",
        "fig4_3_human_likeness.png",
        "report.json",
    } <= names
    db = MotionDatabase.load(tmp_path / "database.npz")
    assert len(db.clusters) == len(table.database.clusters)
    report = json.loads((tmp_path / "report.json").read_text())
    assert report == json.loads(json.dumps(outputs.report))  # the returned values are the file's
    check = report["online_check"]
    assert check["n_targets"] == 20 and check["feasible_final"] > 0
    assert check["max_endpoint_error"] < 1e-9
    assert outputs.online_check.n_targets == 20
    assert outputs.online_check.feasible_final == check["feasible_final"]
    # human-likeness beside every torque number: demonstrations, each generation, online
    demos = report["demonstrations_human_likeness"]
    assert demos["n"] == 16 and -3.0 < demos["sparc_median"] < -1.0
    per_generation = [g["human_likeness"] for g in report["generations"]]
    assert len(per_generation) == len(table.evolution.reports)
    assert all(
        h["n"] == r.accepted for h, r in zip(per_generation, table.evolution.reports, strict=True)
    )
    online = check["human_likeness"]
    assert online["n"] == check["feasible_final"] and online["speed_peaks_median"] >= 1
    text = chapter4_table([table])
    assert "demonstrations (table)" in text and "| 16     | 16" in text


def test_the_command_retargets_in_processes_and_evolves_in_threads(table, tmp_path):
    """``python -m pcaimit.case_study --workers 2``: the same case as :func:`run_case` in
    one thread (the database byte for byte), retargeted by worker processes, the
    offspring computed by threads of this process after a thread loaded their kernels."""
    from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor
    from unittest import mock

    from pcaimit.case_study import __main__ as command
    from pcaimit.robot import Arm

    config = EvolutionConfig(max_generations=2, max_iterations=3)
    maps: dict[str, object] = {}
    loaded: list[object] = []

    def run_case_spy(case, **kwargs):
        maps.update(kwargs)
        return run_case(case, **kwargs)

    def load_spy(arm):
        loaded.append(arm)
        return True

    arm = Arm.default()
    with (
        mock.patch.object(command, "run_case", run_case_spy),
        mock.patch.object(command, "load_offspring_kernels", load_spy),
    ):
        two = command._run_case_on_workers("table", 2, arm=arm, config=config)
    assert isinstance(maps["map_fn"].__self__, ProcessPoolExecutor)
    assert isinstance(maps["offspring_map_fn"].__self__, ThreadPoolExecutor)
    assert loaded == [arm]
    two.database.save(tmp_path / "two.npz")
    table.database.save(tmp_path / "one.npz")
    assert (tmp_path / "two.npz").read_bytes() == (tmp_path / "one.npz").read_bytes()


def test_the_command_evolves_in_processes_on_the_numpy_path(monkeypatch):
    """Without the compiled kernels the objective holds the GIL: the offspring go to the
    worker processes, and no kernel is loaded."""
    from concurrent.futures import ProcessPoolExecutor

    from pcaimit.case_study import __main__ as command
    from pcaimit.robot import Arm

    seen: dict[str, object] = {}
    monkeypatch.setenv("PCAIMIT_KERNELS", "numpy")
    monkeypatch.setattr(command, "run_case", lambda case, **kwargs: seen.update(kwargs))
    monkeypatch.setattr(command, "load_offspring_kernels", lambda arm: pytest.fail("loaded"))
    command._run_case_on_workers("table", 2, arm=Arm.default())
    assert isinstance(seen["map_fn"].__self__, ProcessPoolExecutor)
    assert "offspring_map_fn" not in seen

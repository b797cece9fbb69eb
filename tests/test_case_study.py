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

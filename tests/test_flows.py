"""The Prefect pipeline on a tiny case: caching, partial re-runs, resume, MLflow, Rerun, Dask.

Five of the bundled table demonstrations in a temporary folder, two generations of three
optimiser iterations. Prefect's home and result store are the session's temporary ones
(``conftest.py``); each run has its own result store and MLflow store.
"""

from __future__ import annotations

import shutil
import threading
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from mlflow.tracking import MlflowClient
from mlflow.utils.git_utils import get_git_commit
from pcaimit_flows.config import PipelineConfig
from pcaimit_flows.pipeline import PipelineResult, run_pipeline
from pcaimit_flows.progress import _OBSERVER, observe
from pcaimit_flows.runners import make_task_runner
from prefect.testing.utilities import prefect_test_harness
from rerun.chunk import RrdReader

import pcaimit
import pcaimit.evolution.generation as generation_module
from pcaimit.case_study import bundled_demo_folder, run_case, write_case_outputs
from pcaimit.evolution import EvolutionConfig
from pcaimit.mocap import read_markers, write_c3d
from pcaimit.mocap.marker_set import MarkerSet
from pcaimit.robot import Arm

pytestmark = pytest.mark.pipeline

TABLE = bundled_demo_folder("table")
TINY = EvolutionConfig(max_generations=2, max_iterations=3)
N_DEMOS = 5


@pytest.fixture(scope="session")
def harness():
    with prefect_test_harness(server_startup_timeout=120):
        yield


def _copy_demos(folder: Path) -> Path:
    folder.mkdir(parents=True)
    for f in sorted(TABLE.glob("*.c3d"))[:N_DEMOS]:
        shutil.copy(f, folder / f.name)
    return folder


def _config(root: Path, demos: Path, **changes) -> PipelineConfig:
    base = {
        "case": "table",
        "demos_dir": demos,
        "evolution": TINY,
        "out": root / "runs",
        "store": root / "store",
        "n_check": 10,
        "tracking_uri": f"sqlite:///{root / 'mlflow.db'}",
    }
    base.update(changes)
    return PipelineConfig(**base)


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as npz:
        return {k: npz[k] for k in npz.files}


def assert_same_database(a: Path, b: Path) -> None:
    """Same arrays bit for bit, the same manifest (checksums included), the same bytes."""
    x, y = _arrays(a), _arrays(b)
    assert sorted(x) == sorted(y)
    for key in x:
        assert x[key].dtype == y[key].dtype and x[key].shape == y[key].shape, key
        assert x[key].tobytes() == y[key].tobytes(), key
    assert a.with_suffix(".json").read_bytes() == b.with_suffix(".json").read_bytes()
    assert a.read_bytes() == b.read_bytes()


@pytest.fixture(scope="module")
def runs(harness, tmp_path_factory) -> tuple[PipelineConfig, PipelineResult, PipelineResult]:
    """A first run (tracked and recorded) and a second one with unchanged inputs."""
    root = tmp_path_factory.mktemp("main")
    cfg = _config(root, _copy_demos(root / "demos"))
    first = run_pipeline(cfg)
    db = first.files["database.npz"]
    kept = root / "first.npz"
    shutil.copy(db, kept)
    shutil.copy(db.with_suffix(".json"), kept.with_suffix(".json"))
    state = run_pipeline(cfg, return_state=True)
    assert state.is_completed(), state
    second = state.result()
    return cfg, first, second, kept


def test_first_run_computes_every_task(runs):
    cfg, first, _, _ = runs
    assert first.states, "no task states recorded"
    assert set(first.states.values()) == {"Completed"}, first.states
    names = set(first.states)
    assert {f"retarget-demo_0{i}.c3d" for i in range(1, N_DEMOS + 1)} <= names
    assert {"condition-sets", "set-up-case", "export"} <= names
    # the offspring of a generation in one task run, on one thread per worker (two here)
    assert {"offspring-1-1of1", "offspring-2-1of1"} <= names
    assert not any(n.endswith("of2") for n in names), names
    assert "outputs" in names
    for name in ("database.npz", "database.json", "fig4_3_torque.png", "review.rrd"):
        assert (cfg.outputs / name).is_file(), name
    assert not list(cfg.out.glob(".*partial*")), "staging folder left behind"


def test_second_run_is_served_from_the_cache(runs):
    _, first, second, kept = runs
    assert set(second.states) == set(first.states)
    not_cached = {k: v for k, v in second.states.items() if v != "Cached"}
    assert not not_cached, not_cached
    assert_same_database(kept, second.files["database.npz"])


def test_flow_and_library_give_the_same_database_and_reports(runs, tmp_path):
    """The flow is :func:`pcaimit.case_study.run_case` as cached tasks: same database bytes,
    same generation reports, same report.json but for the wall times."""
    cfg, first, _, kept = runs
    seen = []
    ref = run_case(
        "table",
        config=TINY,
        demos_dir=cfg.demo_folder,
        on_generation=lambda report, population: seen.append(report),
    )
    got = first.case.evolution
    assert got.stop_reason == ref.evolution.stop_reason
    assert got.reports == ref.evolution.reports
    P_ref = np.stack([p.p for p in ref.evolution.population.primitives])
    P_got = np.stack([p.p for p in got.population.primitives])
    assert P_ref.tobytes() == P_got.tobytes()
    outputs = write_case_outputs(ref, tmp_path, n_check=cfg.n_check)
    assert_same_database(kept, outputs.files["database.npz"])

    def untimed(report: dict) -> dict:
        out = {k: v for k, v in report.items() if k != "seconds"}
        out["online_check"] = {k: v for k, v in report["online_check"].items() if k != "median_ms"}
        return out

    assert untimed(first.outputs.report) == untimed(outputs.report)
    # the library's callback sees every generation, as the flow's progress does
    assert [r.generation for r in seen] == list(range(1, len(seen) + 1))
    assert [r for r in seen if r.accepted > 0] == list(ref.evolution.reports)


def test_two_runs_have_distinct_names_commit_tags_dataset_and_a_served_model(runs):
    cfg, first, second, _ = runs
    client = MlflowClient(tracking_uri=cfg.tracking_uri)
    a, b = client.get_run(first.run_id), client.get_run(second.run_id)
    assert a.info.run_name != b.info.run_name
    assert a.info.status == b.info.status == "FINISHED"
    commit = get_git_commit(str(Path(pcaimit.__file__).parent))
    for run in (a, b):
        if commit is not None:  # a checkout, not an installed wheel
            assert run.data.tags["mlflow.source.git.commit"] == commit
        (inp,) = run.inputs.dataset_inputs
        assert inp.dataset.name == "table-demonstrations"
    # same capture files, same digest
    assert a.inputs.dataset_inputs[0].dataset.digest == b.inputs.dataset_inputs[0].dataset.digest
    versions = client.search_model_versions("name='pcaimit-table'")
    assert sorted(v.run_id for v in versions) == sorted([first.run_id, second.run_id])


def test_mlflow_holds_params_metric_history_and_artifacts(runs):
    cfg, first, _, _ = runs
    client = MlflowClient(tracking_uri=cfg.tracking_uri)
    run = client.get_run(first.run_id)
    assert run.info.status == "FINISHED"
    assert client.get_experiment(run.info.experiment_id).name == "pcaimit-table"
    assert client.get_experiment(run.info.experiment_id).artifact_location.startswith("file://")
    p = run.data.params
    assert p["case"] == "table" and float(p["lam"]) == TINY.lam
    assert p["components"] == str(TINY.n_components)
    assert p["robot"] == Arm.default().name and "+" in p["code_version"]
    assert p["task_runner"] == "ThreadPoolTaskRunner"
    history = client.get_metric_history(first.run_id, "torque_avg")
    steps = sorted((m.step, m.value) for m in history)
    curve = first.case.torque_curve
    assert [s for s, _ in steps] == list(range(len(curve)))
    assert np.allclose([v for _, v in steps], curve, rtol=0, atol=0)
    sparc = client.get_metric_history(first.run_id, "sparc_median")
    expected = [h.sparc_median for h in first.case.human_likeness_per_generation()]
    assert [m.value for m in sorted(sparc, key=lambda m: m.step)] == expected
    assert all(m.timestamp > 1e12 for m in sparc)  # real timestamps [ms], not 1970
    assert "online_sparc_median" in run.data.metrics
    assert "demonstrations_sparc_median" in run.data.metrics
    assert p["method"] == "pcaimit"
    accepted = client.get_metric_history(first.run_id, "offspring_accepted")
    assert [m.value for m in sorted(accepted, key=lambda m: m.step)][1:] == [
        r.accepted for r in first.case.evolution.reports
    ]
    final = run.data.metrics
    assert final["regions"] == len(first.case.database.clusters)
    assert final["primitives"] == len(first.case.evolution.population.primitives)
    assert final["online_generation_ms"] == first.outputs.online_check.median_ms > 0
    assert final["online_feasible_final"] == first.outputs.online_check.feasible_final
    artifacts = {
        a.path
        for folder in ("database", "figures", "recording")
        for a in client.list_artifacts(first.run_id, folder)
    }
    assert {
        "database/database.npz",
        "database/database.json",
        "figures/fig4_3_torque.png",
        "figures/fig4_primitives.png",
        "recording/review.rrd",
    } <= artifacts


def test_recording_reads_back(runs):
    _, first, _, _ = runs
    reader = RrdReader(first.files["review.rrd"])
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1
    summary = reader.store().summary()
    lines = summary.splitlines()

    def has(entity: str, timeline: str | None) -> bool:
        return any(
            line.split()[0] == entity and (timeline is None or f"'{timeline}'" in line)
            for line in lines
        )

    for entity in ("/world/workspace/regions", "/world/furniture", "/world/demonstrations"):
        assert has(entity, None), entity
    assert has("/world/condition_sets", "generation")
    assert has("/world/primitives", "generation")
    assert has("/plots/torque/average", "generation")
    # one arm from the URDF performs the motions one after another
    assert has("/world/motions/m0/wrist_path", None)
    joints = {
        ln.split()[0] for ln in lines if ln.startswith("/world/arm/joints/") and "'time'" in ln
    }
    assert len(joints) == 7, joints
    assert any(ln.startswith("/world/arm/") and "/visual_geometries/" in ln for ln in lines)
    stream = (
        reader.store().stream().filter(content="/world/condition_sets", has_timeline="generation")
    )
    rows = sum(c.num_rows for c in stream.to_chunks())
    assert rows == len(first.case.evolution.history)


def _shifted(path: Path, dx: float) -> None:
    m = read_markers(path)
    write_c3d(path, MarkerSet(m.names, m.positions + np.array([dx, 0.0, 0.0]), m.rate, m.source))


def test_changing_one_file_reruns_only_what_depends_on_it(harness, tmp_path):
    demos = _copy_demos(tmp_path / "demos")
    cfg = _config(
        tmp_path,
        demos,
        evolution=EvolutionConfig(max_generations=1, max_iterations=2),
        track=False,
        record=False,
    )
    run_pipeline(cfg)
    _shifted(demos / "demo_03.c3d", 0.004)
    again = run_pipeline(cfg).states
    for i in range(1, N_DEMOS + 1):
        expected = "Completed" if i == 3 else "Cached"
        assert again[f"retarget-demo_0{i}.c3d"] == expected, (i, again)
    assert again["condition-sets"] == "Cached"
    assert again["set-up-case"] == "Completed"
    assert again["export"] == "Completed"


def test_interrupted_run_resumes_in_the_generation_it_stopped(runs, tmp_path, monkeypatch):
    cfg0, *_, kept = runs
    cfg = _config(tmp_path, cfg0.demo_folder, track=False, record=False)
    real = generation_module.select_survivors

    def interrupted(population, *args, **kwargs):
        if population.generation == 1:  # the offspring of generation 2 are computed
            raise RuntimeError("killed in generation 2")
        return real(population, *args, **kwargs)

    monkeypatch.setattr(generation_module, "select_survivors", interrupted)
    with pytest.raises(RuntimeError, match="killed in generation 2"):
        run_pipeline(cfg)
    assert not (cfg.outputs / "database.npz").exists(), "a failed run published outputs"
    assert not list(cfg.out.glob(".*partial*")), "staging folder left behind"
    monkeypatch.setattr(generation_module, "select_survivors", real)
    states = run_pipeline(cfg).states
    done = {k: v for k, v in states.items() if k.startswith(("offspring-1-", "offspring-2-"))}
    assert any(k.startswith("offspring-2-") for k in done), states
    assert set(done.values()) == {"Cached"}, done
    assert states["export"] == "Completed"
    assert_same_database(kept, cfg.outputs / "database.npz")


def test_ctrl_c_marks_the_mlflow_run_killed_with_an_error_tag(runs, tmp_path, monkeypatch):
    cfg0, *_ = runs
    cfg = _config(tmp_path, cfg0.demo_folder, record=False)
    real = generation_module.select_survivors

    def interrupted(population, *args, **kwargs):
        if population.generation == 1:
            raise KeyboardInterrupt
        return real(population, *args, **kwargs)

    monkeypatch.setattr(generation_module, "select_survivors", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_pipeline(cfg)
    client = MlflowClient(tracking_uri=cfg.tracking_uri)
    (run,) = client.search_runs(
        [client.get_experiment_by_name("pcaimit-table").experiment_id],
        filter_string="tags.error_type = 'KeyboardInterrupt'",
    )
    assert run.info.status == "KILLED"
    assert run.data.tags["error"].startswith("KeyboardInterrupt")


def test_two_runs_in_one_folder_compute_each_task_once(harness, tmp_path):
    """The cache key's file locks (serializable isolation): two runs started together on
    one result store compute every task once; the other run waits and reads the result."""
    demos = _copy_demos(tmp_path / "demos")
    ev = EvolutionConfig(max_generations=1, max_iterations=2)
    cfgs = [
        _config(tmp_path, demos, evolution=ev, out=tmp_path / f"runs{k}", track=False, record=False)
        for k in range(2)
    ]
    results: list[PipelineResult | BaseException | None] = [None, None]
    barrier = threading.Barrier(2)

    def run(k: int) -> None:
        barrier.wait()
        try:
            results[k] = run_pipeline(cfgs[k])
        except BaseException as exc:  # reported below
            results[k] = exc

    threads = [threading.Thread(target=run, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=900)
    a, b = results
    assert isinstance(a, PipelineResult) and isinstance(b, PipelineResult), results
    assert set(a.states) == set(b.states)
    twice = {n for n in a.states if a.states[n] == b.states[n] == "Completed"}
    assert not twice, f"computed by both runs: {sorted(twice)}"
    for name in a.states:
        assert sorted([a.states[name], b.states[name]]) == ["Cached", "Completed"], name
    assert_same_database(a.files["database.npz"], b.files["database.npz"])


class _Recorder:
    """A progress observer that keeps the offspring calls."""

    def __init__(self) -> None:
        self.offspring_calls: list[tuple[int, int, int]] = []

    def stage(self, name: str, total: int) -> None:
        pass

    def advance(self, name: str) -> None:
        pass

    def offspring(self, generation: int, done: int, total: int) -> None:
        self.offspring_calls.append((generation, done, total))

    def generation(self, report, cached: bool) -> None:
        pass


def test_refresh_cache_recomputes_with_offspring_progress(runs):
    """--refresh-cache on a full cache: every task computed again, the same database; the
    observer sees the offspring of each generation counted from 0 to all of them."""
    cfg0, first, _, kept = runs
    cfg = replace(cfg0, refresh_cache=True, track=False, record=False)
    recorder = _Recorder()
    token = observe(recorder)
    try:
        res = run_pipeline(cfg)
    finally:
        _OBSERVER.reset(token)
    assert set(res.states) == set(first.states)
    assert set(res.states.values()) == {"Completed"}, res.states
    assert_same_database(kept, res.files["database.npz"])
    for report in res.case.evolution.reports:
        calls = [c for c in recorder.offspring_calls if c[0] == report.generation]
        if report.tried:
            # counted from 0 to all of them, one at a time: on the threads runner the
            # generation is one task run whose offspring, on two threads, report as they end
            done = [d for _, d, _ in calls]
            assert done[0] == 0 and done[-1] == report.tried, done
            assert done == sorted(done) and set(done) == set(range(report.tried + 1)), done
            assert {t for *_, t in calls} == {report.tried}


def test_dask_local_cluster_gives_the_same_database(runs, tmp_path):
    cfg0, *_, kept = runs
    cfg = _config(tmp_path, cfg0.demo_folder, track=False, record=False)
    res = run_pipeline(cfg, task_runner=make_task_runner("dask", workers=2))
    assert set(res.states.values()) == {"Completed"}, "the Dask run must compute, not hit a cache"
    assert_same_database(kept, res.files["database.npz"])


def test_process_pool_gives_the_same_database_through_the_signed_store(runs, tmp_path):
    """Worker processes write and read the signed records (the key file is found through
    the environment they inherit); a second run on the same store is all cache hits."""
    cfg0, *_, kept = runs
    cfg = _config(tmp_path, cfg0.demo_folder, track=False, record=False)
    res = run_pipeline(cfg, task_runner=make_task_runner("processes", workers=2))
    assert set(res.states.values()) == {"Completed"}, "the process run must compute"
    assert_same_database(kept, res.files["database.npz"])
    again = run_pipeline(cfg, task_runner=make_task_runner("processes", workers=2))
    assert set(again.states.values()) == {"Cached"}, again.states
    assert_same_database(kept, again.files["database.npz"])

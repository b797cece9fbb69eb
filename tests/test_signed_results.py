"""The result store holds signed records of the project's own types; nothing is unpickled.

A planted cloudpickle record (whose unpickling would create a marker file), a record
signed but naming the pickle serializer, an edited record and a record moved to another
cache key are all refused before Prefect parses them; the control test shows that the
planted record does run code through Prefect's own storage. The pipeline test plants one
in a real store and shows the next run recomputes that task, creates no marker and
publishes the same database.
"""

from __future__ import annotations

import builtins
import os
import re
import shutil
import stat
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pcaimit_flows.result_codec import RecordFormatError, decode, encode
from pcaimit_flows.result_serializer import ProjectSerializer
from pcaimit_flows.signed_results import (
    KEY_FILE_ENV,
    MAGIC,
    SignedFileSystem,
    key_file,
    result_key,
    sign_record,
)
from prefect._internal.result_records import ResultRecord, ResultRecordMetadata
from prefect.filesystems import LocalFileSystem
from prefect.results import ResultStore
from prefect.serializers import PickleSerializer

from pcaimit.errors import ResultRecordError
from pcaimit.evolution import OffspringResult
from pcaimit.evolution.population import Primitive
from pcaimit.mocap.marker_set import MarkerSet
from pcaimit.robot import Arm
from pcaimit.workspace.regions import Box, Workspace


class Planted:
    """Unpickling this creates the file ``marker`` (stands for arbitrary code)."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (builtins.open, (self.marker, "w"))


def _pickle_record(marker: Path, key: str) -> bytes:
    """A Prefect record as Prefect's own storage writes it, with a cloudpickle payload."""
    return ResultRecord(
        result=Planted(marker),
        metadata=ResultRecordMetadata(
            serializer=PickleSerializer(picklelib="cloudpickle"), storage_key=key
        ),
    ).serialize()


def _store(folder: Path, key: Path) -> ResultStore:
    return ResultStore(
        result_storage=SignedFileSystem(basepath=str(folder), key_path=str(key)),
        serializer=ProjectSerializer(),
        cache_result_in_memory=False,
    )


@pytest.fixture
def key(tmp_path) -> Path:
    return tmp_path / "config" / "result-store.key"


@pytest.fixture
def folder(tmp_path) -> Path:
    path = tmp_path / "results"
    path.mkdir()
    return path


def _sample() -> OffspringResult:
    p = np.linspace(0.0, 1.0, 24).reshape(6, 4)
    prim = Primitive(
        p=p, q=np.full((6, 7), np.nan), cost=1.5, origin="offspring", generation=2, label="o3"
    )
    return OffspringResult(
        index=3, primitive=prim, reason="", initial_cost=2.0, n_evaluations=9, fallback={4: "x"}
    )


# ----------------------------------------------------------------------------- codec
def test_codec_round_trips_the_project_types_exactly(tmp_path):
    ws = Workspace("w", (0.0, -0.5, -0.3), (0.4, 0.0, 0.1), 0.1, (Box("t", (0, 0, 0), (1, 1, 1)),))
    ms = MarkerSet(("a", "b"), np.arange(12.0).reshape(2, 2, 3), 100.0, tmp_path / "x.c3d")
    value = {
        "offspring": _sample(),
        "workspace": ws,
        "markers": ms,
        "scalars": (np.float32(0.1), np.int64(-3), float("nan"), 0.1, -0.0, True, None),
        "text": np.array(["ab", "c"]),
    }
    back = decode(encode(value))
    assert back["offspring"].fallback == {4: "x"}
    assert back["offspring"].primitive.p.tobytes() == value["offspring"].primitive.p.tobytes()
    assert np.isnan(back["offspring"].primitive.q).all()
    assert back["workspace"] == ws and back["workspace"].region_centres.shape
    assert back["markers"].names == ("a", "b") and back["markers"].source == ms.source
    f32, i64, nan, tenth, negzero, flag, none = back["scalars"]
    assert type(f32) is np.float32 and f32 == np.float32(0.1) and type(i64) is np.int64
    assert np.isnan(nan) and tenth == 0.1 and str(negzero) == "-0.0" and flag is True
    assert none is None and back["text"].tolist() == ["ab", "c"]


def test_codec_round_trips_the_outputs_task_result_with_file_bytes():
    from pathlib import Path

    from pcaimit_flows.tasks import OutputFiles

    from pcaimit.case_study import CaseOutputs
    from pcaimit.case_study.online_check import OnlineCheck
    from pcaimit.human_likeness import HumanLikenessSummary

    summary = HumanLikenessSummary(3, -1.4, 1.0, 1.9, 10.0, 0.2, 0.05)
    check = OnlineCheck(200, 195, 200, 0.0, 43.5, 56.8, 0.2, summary)
    outputs = CaseOutputs({"database.npz": Path("/runs/table/database.npz")}, {"a": 1}, check)
    value = OutputFiles({"database.npz": bytes(range(256)), "empty": b""}, outputs)
    back = decode(encode(value))
    assert back == value and type(back.contents["empty"]) is bytes
    assert type(back) is OutputFiles and back.outputs.online_check == check


def test_codec_round_trips_an_arm_to_the_same_digest():
    arm = Arm.default()
    back = decode(encode(arm))
    assert back.digest() == arm.digest()
    assert back.urdf_path == arm.urdf_path


@pytest.mark.parametrize(
    ("document", "words"),
    [
        (b"\x80\x04K\x01.", "not a JSON document"),
        (b'{"format": "pcaimit-result-0", "value": 1}', "not a pcaimit-result-1 document"),
        (
            b'{"format": "pcaimit-result-1", "value": {"$dataclass": ["os.system", {}]}}',
            "not a class of the pcaimit package",
        ),
        (
            b'{"format": "pcaimit-result-1", "value": {"$dataclass": ["pcaimit.errors.Path", {}]}}',
            "not a class defined in pcaimit.errors",
        ),
        (
            b'{"format": "pcaimit-result-1", "value": {"$array": ["|O", [1], "AAAAAAAAAAA="]}}',
            "dtype '|O' is not stored",
        ),
        (
            b'{"format": "pcaimit-result-1", "value": {"$array": ["<f8", [2], "AAAAAAAAAAA="]}}',
            "8 bytes of data for shape [2]",
        ),
        (b'{"format": "pcaimit-result-1", "value": {"$pickle": "gAQ="}}', "unknown tag '$pickle'"),
        (b'{"format": "pcaimit-result-1", "value": {"$bytes": 5}}', "$bytes holds base64 text"),
        (b'{"format": "pcaimit-result-1", "value": {"$bytes": "a!"}}', "$bytes is not base64"),
        (
            b'{"format": "pcaimit-result-1", "value": {"$dataclass": ["pcaimit_flowsx.a.B", {}]}}',
            "not a class of the pcaimit package",
        ),
        (b'{"format": "pcaimit-result-1", "value": {"a": 1}}', "unknown tag 'a'"),
        (b'{"format": "pcaimit-result-1", "value": [1, 2]}', "expected a tagged value"),
    ],
)
def test_codec_refuses_what_it_did_not_write(document, words):
    with pytest.raises(RecordFormatError, match=re.escape(words)):
        decode(document)


@pytest.mark.parametrize(
    "value", [np.array([object()]), lambda: 1, Planted(Path("x")), np.zeros(2, "i4,f8")]
)
def test_codec_will_not_store_other_objects(value):
    with pytest.raises(TypeError, match="result codec"):
        encode(value)


# ----------------------------------------------------------------------------- the key
def test_the_key_is_made_once_owner_only_and_found_through_the_environment(key, monkeypatch):
    first = result_key(key)
    assert len(first) == 32 and result_key(key) == first
    assert stat.S_IMODE(key.stat().st_mode) == 0o600
    monkeypatch.setenv(KEY_FILE_ENV, str(key))
    assert key_file() == key
    monkeypatch.delenv(KEY_FILE_ENV)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(key.parent))
    assert key_file() == key.parent / "pcaimit" / "result-store.key"


def test_an_unusable_key_file_is_an_error_naming_it(tmp_path):
    bad = tmp_path / "bad.key"
    bad.write_text("not hex\n")
    with pytest.raises(ResultRecordError, match="bad.key: result-store key: not readable"):
        result_key(bad)
    short = tmp_path / "short.key"
    short.write_text("abcd\n")
    with pytest.raises(ResultRecordError, match="2 bytes, need >= 16"):
        result_key(short)


# ----------------------------------------------------------------------------- the store
def test_a_record_round_trips_and_is_signed_on_disk(folder, key):
    store = _store(folder, key)
    store.write(_sample(), key="offspring-abc")
    raw = (folder / "offspring-abc").read_bytes()
    assert raw.startswith(MAGIC) and b'"type":"pcaimit"' in raw and b"pickle" not in raw
    assert store.exists("offspring-abc")
    back = store.read("offspring-abc").result
    assert back.primitive.p.tobytes() == _sample().primitive.p.tobytes()


def test_control_prefects_own_storage_runs_a_planted_record(folder, tmp_path):
    """Shows the threat: through a plain LocalFileSystem the planted record runs."""
    marker = tmp_path / "marker"
    (folder / "task-key").write_bytes(_pickle_record(marker, "task-key"))
    plain = ResultStore(result_storage=LocalFileSystem(basepath=str(folder)))
    plain.exists("task-key")
    assert marker.exists()


def test_a_planted_pickle_record_is_refused_without_running(folder, key, tmp_path, caplog):
    marker = tmp_path / "marker"
    (folder / "task-key").write_bytes(_pickle_record(marker, "task-key"))
    store = _store(folder, key)
    assert not store.exists("task-key")  # a cache miss: the task runs again
    with pytest.raises(ResultRecordError, match="task-key: not a signed pcaimit result record"):
        store.read("task-key")
    assert not marker.exists()
    assert "refused cached result" in caplog.text and "task-key" in caplog.text


def test_a_signed_record_naming_the_pickle_serializer_is_refused(folder, key, tmp_path):
    """Even with the key (a leaked key, a bug that signs foreign records) no pickle is read."""
    marker = tmp_path / "marker"
    signed = sign_record(_pickle_record(marker, "k"), "k", result_key(key))
    (folder / "k").write_bytes(signed)
    store = _store(folder, key)
    assert not store.exists("k")
    with pytest.raises(ResultRecordError, match="serializer 'pickle'; only 'pcaimit' is read"):
        store.read("k")
    assert not marker.exists()


def test_an_edited_record_is_refused(folder, key):
    store = _store(folder, key)
    store.write(_sample(), key="k")
    path = folder / "k"
    raw = path.read_bytes()
    path.write_bytes(raw.replace(b'\\"index\\": 3', b'\\"index\\": 4'))
    # the edit is a valid record that changes the result ...
    edited = path.read_bytes().partition(b"\n")[2].partition(b"\n")[2]
    assert ResultRecord.deserialize(edited).result.index == 4
    # ... and is refused
    assert not store.exists("k")
    with pytest.raises(ResultRecordError, match="HMAC does not match"):
        store.read("k")


def test_a_record_moved_to_another_cache_key_is_refused(folder, key):
    store = _store(folder, key)
    store.write(_sample(), key="a")
    shutil.copy(folder / "a", folder / "b")
    assert store.exists("a") and not store.exists("b")


def test_a_record_signed_with_another_key_is_refused(folder, key, tmp_path):
    _store(folder, tmp_path / "other.key").write(_sample(), key="k")
    assert not _store(folder, key).exists("k")


def test_a_truncated_record_is_refused(folder, key):
    store = _store(folder, key)
    store.write(_sample(), key="k")
    path = folder / "k"
    path.write_bytes(path.read_bytes()[: len(MAGIC) + 30])
    assert not store.exists("k")


def test_records_are_written_atomically_with_the_umask(folder, key):
    old = os.umask(0o027)
    try:
        _store(folder, key).write(_sample(), key="k")
    finally:
        os.umask(old)
    assert stat.S_IMODE((folder / "k").stat().st_mode) == 0o640
    assert [p.name for p in folder.iterdir()] == ["k"]


# ----------------------------------------------------------------------------- the pipeline
@pytest.mark.pipeline
def test_a_planted_record_in_a_real_store_is_recomputed_not_run(tmp_path):
    from pcaimit_flows.config import PipelineConfig
    from pcaimit_flows.pipeline import run_pipeline
    from prefect.testing.utilities import prefect_test_harness

    from pcaimit.case_study import bundled_demo_folder
    from pcaimit.evolution import EvolutionConfig

    demos = tmp_path / "demos"
    demos.mkdir()
    for f in sorted(bundled_demo_folder("table").glob("*.c3d"))[:5]:
        shutil.copy(f, demos / f.name)
    cfg = PipelineConfig(
        case="table",
        demos_dir=demos,
        evolution=EvolutionConfig(max_generations=1, max_iterations=2),
        out=tmp_path / "runs",
        store=tmp_path / "store",
        n_check=5,
        track=False,
        record=False,
    )
    marker = tmp_path / "marker"
    with prefect_test_harness(server_startup_timeout=120):
        first = run_pipeline(cfg)
        kept = (cfg.outputs / "database.npz").read_bytes()
        records = sorted(p for p in cfg.store.iterdir() if p.is_file())
        assert records and all(p.read_bytes().startswith(MAGIC) for p in records)
        assert not any(b"pickle" in p.read_bytes() for p in records)
        planted = next(p for p in records if p.name.startswith("condition-sets-"))
        planted.write_bytes(_pickle_record(marker, str(planted)))
        edited = next(p for p in records if p.name.startswith("retarget-"))
        raw = edited.read_bytes()
        mid = len(raw) // 2
        edited.write_bytes(raw[:mid] + bytes([raw[mid] ^ 1]) + raw[mid + 1 :])
        second = run_pipeline(replace(cfg, record=False))
    assert not marker.exists(), "the planted record ran"
    assert second.states["condition-sets"] == "Completed"
    recomputed = {k for k, v in second.states.items() if v == "Completed"}
    assert "condition-sets" in recomputed and any(k.startswith("retarget-") for k in recomputed)
    assert second.states["export"] in ("Cached", "Completed")
    assert first.states["condition-sets"] == "Completed"
    assert (cfg.outputs / "database.npz").read_bytes() == kept
    assert planted.read_bytes().startswith(MAGIC)  # rewritten by the recomputation

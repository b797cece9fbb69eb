"""Bad inputs and faults, one case each: a clear error of the right type whose message names
the argument, field or file at fault (issue 12's corpus, consolidated).

Groups: library arguments, capture-file readers (broken files written in ``tmp_path``),
marker maps, workspaces, robots, databases, the ``pcaimit`` command (exit 2 and one line),
the result store, and faults (Ctrl-C, SIGTERM, kill -9, a read-only output folder). The
faults that need a real run are marked ``pipeline``. Every case asserts the error type and
a piece of the message that names the culprit; the readers' cases also check that the
untouched file reads (the test can fail).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import struct
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import reaching_demos
from test_database import arm, database  # noqa: F401  (fixtures)
from test_mocap_readers import _markers, _write_csv

from pcaimit.database import MotionDatabase
from pcaimit.errors import (
    DatabaseFormatError,
    InvalidValueError,
    MarkerMapFormatError,
    MocapFormatError,
    NameNotFoundError,
    PcaimitError,
    ResultRecordError,
    RobotFormatError,
    ShapeError,
    TargetOutsideWorkspaceError,
    TimeOutOfRangeError,
    TooFewDemonstrationsError,
    WorkspaceFormatError,
)
from pcaimit.evolution import EvolutionConfig
from pcaimit.mocap import load_marker_map, read_markers, write_c3d, write_trc
from pcaimit.reconstruction import MotionBasis
from pcaimit.robot import Arm, load_robot
from pcaimit.robot.bundled_arms import bundled_arm
from pcaimit.workspace import load_workspace
from pcaimit.workspace.regions import Workspace

DT = 0.02


@pytest.fixture(scope="module")
def basis() -> MotionBasis:
    return MotionBasis.fit(reaching_demos(np.random.default_rng(3), n_demos=6), DT, 3)


@pytest.fixture(scope="module")
def hrp2() -> Arm:
    return Arm.default()


def _ragged(n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(1)
    return [np.cumsum(rng.normal(size=(40 + 5 * i, 3)), axis=0) for i in range(n)]


# ------------------------------------------------------------------ library arguments
LIBRARY = {
    "fit on (0, 50, 3)": (
        lambda b, a, d: MotionBasis.fit(np.zeros((0, 50, 3)), DT),
        TooFewDemonstrationsError,
        "Y: a basis needs at least 2 demonstrations, got shape (0, 50, 3)",
    ),
    "fit on an empty list": (
        lambda b, a, d: MotionBasis.fit([], DT),
        TooFewDemonstrationsError,
        "Y: a basis needs at least 2 demonstrations, got 0",
    ),
    "fit ragged, dt list too short": (
        lambda b, a, d: MotionBasis.fit(_ragged(3), [DT, DT]),
        ShapeError,
        "dt: 2 periods for 3 demonstrations",
    ),
    "fit ragged, dt list of one": (
        lambda b, a, d: MotionBasis.fit(_ragged(2), [DT]),
        ShapeError,
        "dt: 1 periods for 2 demonstrations",
    ),
    "fit ragged, a zero period": (
        lambda b, a, d: MotionBasis.fit(_ragged(3), [DT, 0.0, DT]),
        InvalidValueError,
        "dt[1]",
    ),
    "fit a 2-D array": (
        lambda b, a, d: MotionBasis.fit(np.zeros((50, 3)), DT),
        ShapeError,
        "Y: expected shape (n_demos, n_steps, n_dims)",
    ),
    "fit with dt < 0": (
        lambda b, a, d: MotionBasis.fit(reaching_demos(np.random.default_rng(0)), -DT),
        InvalidValueError,
        "dt",
    ),
    "fit n_components=0": (
        lambda b, a, d: MotionBasis.fit(reaching_demos(np.random.default_rng(0)), DT, 0),
        InvalidValueError,
        "n_components",
    ),
    "fit prior='x'": (
        lambda b, a, d: MotionBasis.fit(reaching_demos(np.random.default_rng(0)), DT, prior="x"),
        InvalidValueError,
        "prior: expected 'ridge' or 'gaussian'",
    ),
    "replan NaN in y before t_c": (
        lambda b, a, d: b.replan(
            _with_nan(b.generate(np.zeros(4), np.ones(4)), 10), 1.0, np.ones(4)
        ),
        InvalidValueError,
        "y: contains NaN or inf at sample 10",
    ),
    "replan t_c past the end": (
        lambda b, a, d: b.replan(b.generate(np.zeros(4), np.ones(4)), 99.0, np.ones(4)),
        TimeOutOfRangeError,
        "t_c: 99.0 s is outside",
    ),
    "replan y of the wrong shape": (
        lambda b, a, d: b.replan(np.zeros((5, 4)), 1.0, np.ones(4)),
        ShapeError,
        "y: expected shape",
    ),
    "ik on (0, 3)": (
        lambda b, a, d: a.ik(np.zeros((0, 3))),
        ShapeError,
        "p: expected shape (..., 4)",
    ),
    "ik with a q_ref of the wrong shape": (
        lambda b, a, d: a.ik(np.array([0.3, -0.2, -0.2, 0.5]), q_ref=np.zeros(3)),
        ShapeError,
        "q_ref",
    ),
    "torques of 2 samples": (
        lambda b, a, d: a.torques(np.zeros((2, 7)), DT),
        ShapeError,
        "Q: expected at least 3 samples",
    ),
    "generate q_E='x'": (
        lambda b, a, d: d.generate(d.workspace.region_centres[0], q_E="x"),
        InvalidValueError,
        "q_E: expected the elbow elevation angle in [rad] or None, got 'x'",
    ),
    "generate q_E=NaN": (
        lambda b, a, d: d.generate(d.workspace.region_centres[0], q_E=float("nan")),
        InvalidValueError,
        "q_E: expected a finite angle",
    ),
    "generate a target of shape (2,)": (
        lambda b, a, d: d.generate(np.zeros(2)),
        ShapeError,
        "target_xyz",
    ),
    "generate outside the workspace": (
        lambda b, a, d: d.generate(np.array([5.0, 5.0, 5.0])),
        TargetOutsideWorkspaceError,
        "5",
    ),
    "replan q_E='x'": (
        lambda b, a, d: d.replan(
            d.generate(d.workspace.region_centres[0]), 1.0, d.workspace.region_centres[0], q_E="x"
        ),
        InvalidValueError,
        "q_E",
    ),
    "a workspace of 1e-7 m regions": (
        lambda b, a, d: Workspace("room", (0, 0, 0), (0.2, 0.9, 0.5), region_size=1e-7),
        InvalidValueError,
        "region_size 1e-07 m splits the box",
    ),
    "max_generations=0": (
        lambda b, a, d: EvolutionConfig(max_generations=0),
        InvalidValueError,
        "max_generations",
    ),
    "an unknown evolution method": (
        lambda b, a, d: EvolutionConfig(method="x"),
        InvalidValueError,
        "method: expected one of pcaimit, thesis",
    ),
}


def _with_nan(y: np.ndarray, i: int) -> np.ndarray:
    y = y.copy()
    y[i, 1] = np.nan
    return y


@pytest.mark.parametrize("case", list(LIBRARY))
def test_library_arguments(case, basis, hrp2, database):  # noqa: F811
    call, error, words = LIBRARY[case]
    with pytest.raises(error) as info:
        call(basis, hrp2, database)
    assert words in str(info.value), str(info.value)
    assert isinstance(info.value, PcaimitError)


@pytest.mark.parametrize("shape", [(0, 4), (2, 0, 4)])
def test_ik_of_no_targets_is_an_empty_result_of_the_right_shape(hrp2, shape):
    q = hrp2.ik(np.zeros(shape))
    assert q.shape == (*shape[:-1], 7)
    assert hrp2.reachable(np.zeros(shape)).shape == shape[:-1]


# ------------------------------------------------------------------ readers
def _trc_extra_field(tmp_path: Path) -> Path:
    path = write_trc(tmp_path / "rec.trc", _markers())
    lines = path.read_text().splitlines()
    parts = lines[10].split("\t")
    lines[10] = "\t".join([*parts[:5], "0.5", *parts[5:]])
    path.write_text("\n".join(lines) + "\n")
    return path


def _csv_edit(tmp_path: Path, edit) -> Path:
    path = _write_csv(tmp_path / "rec.csv", _markers())
    lines = path.read_text().splitlines()
    edit(lines)
    path.write_text("\n".join(lines) + "\n")
    return path


def _c3d_edit(tmp_path: Path, edit) -> Path:
    path = write_c3d(tmp_path / "rec.c3d", _markers())
    data = bytearray(path.read_bytes())
    edit(data)
    path.write_bytes(bytes(data))
    return path


def _replace_field(lines: list[str], line: int, column: int, value: str) -> None:
    parts = lines[line].split(",")
    parts[column] = value
    lines[line] = ",".join(parts)


READERS = {
    "TRC row with an extra field": (_trc_extra_field, "rec.trc: line 11"),
    "Vicon CSV row with an extra field": (
        lambda t: _csv_edit(t, lambda ls: ls.__setitem__(8, ls[8] + ",1.5")),
        "rec.csv: line 9 has 18 fields, expected 17",
    ),
    "Vicon CSV comma-only line in the data": (
        lambda t: _csv_edit(t, lambda ls: ls.insert(6, "," * 16)),
        "rec.csv: line 7 is empty inside the 'Trajectories' data",
    ),
    "Vicon CSV text in a coordinate": (
        lambda t: _csv_edit(t, lambda ls: _replace_field(ls, 8, 4, "abc")),
        "rec.csv: line 9, column 5: 'abc' is not a number",
    ),
    "Vicon CSV frame rate not a number": (
        lambda t: _csv_edit(t, lambda ls: ls.__setitem__(1, "fast")),
        "rec.csv: line 2 (frame rate): 'fast' is not a number",
    ),
    "C3D data start inside the parameters": (
        lambda t: _c3d_edit(t, lambda d: struct.pack_into("<H", d, 16, 2)),
        "rec.c3d: header word 9 puts the data at block 2",
    ),
    "C3D data start past the end": (
        lambda t: _c3d_edit(t, lambda d: struct.pack_into("<H", d, 16, len(d) // 512 + 5)),
        "past the end of the file",
    ),
    "C3D truncated to 700 bytes": (
        lambda t: _c3d_edit(t, lambda d: d.__delitem__(slice(700, None))),
        "rec.c3d: 700 bytes, shorter than a C3D header",
    ),
    "C3D with a wrong signature": (
        lambda t: _c3d_edit(t, lambda d: d.__setitem__(1, 0x11)),
        "rec.c3d: byte 2 is 0x11, expected 0x50",
    ),
    "an empty C3D": (lambda t: _write(t / "rec.c3d", b""), "rec.c3d: the file is empty"),
    "a TRC of only its header": (
        lambda t: _write(
            t / "rec.trc",
            "\n".join(write_trc(t / "g.trc", _markers()).read_text().splitlines()[:5]) + "\n",
        ),
        "rec.trc: the file holds no data rows",
    ),
    "a CSV without a Trajectories section": (
        lambda t: _write(t / "rec.csv", "hello,world\n1,2\n"),
        "rec.csv: no 'Trajectories' section",
    ),
    "an unknown extension": (
        lambda t: _write(t / "rec.xyz", "1 2 3"),
        "rec.xyz: unknown motion-capture extension '.xyz'",
    ),
    "a missing file": (lambda t: t / "gone.c3d", "gone.c3d: no such file"),
}


def _write(path: Path, data: bytes | str) -> Path:
    path.write_bytes(data if isinstance(data, bytes) else data.encode())
    return path


@pytest.mark.parametrize("case", list(READERS))
def test_readers_refuse_broken_files_naming_file_and_place(tmp_path, case):
    make, words = READERS[case]
    path = make(tmp_path)
    with pytest.raises(MocapFormatError) as info:
        read_markers(path)
    assert words in str(info.value), str(info.value)


def test_readers_read_the_untouched_files(tmp_path):
    """The control of the cases above: the same files before the edit read."""
    m = _markers()
    for path in (
        write_trc(tmp_path / "a.trc", m),
        _write_csv(tmp_path / "a.csv", m),
        write_c3d(tmp_path / "a.c3d", m),
    ):
        assert read_markers(path).n_frames == m.n_frames


# ------------------------------------------------------------------ marker maps
MAP = {"shoulder": "A", "elbow": ["B", "C"], "wrist": "D", "thumb": "E", "pinky": "F"}

MARKER_MAPS = {
    "no wrist key": (
        {k: v for k, v in MAP.items() if k != "wrist"},
        "wrist",
        "missing key 'wrist'",
    ),
    "no shoulder key": (
        {k: v for k, v in MAP.items() if k != "shoulder"},
        "shoulder",
        "missing key 'shoulder'",
    ),
    "prefix 5": (MAP | {"prefix": 5}, "prefix", "key 'prefix': expected a non-empty string, got 5"),
    "prefix ''": (MAP | {"prefix": ""}, "prefix", "key 'prefix'"),
    "an unknown key": (MAP | {"hand": "X"}, "hand", "unknown key 'hand'"),
    "an empty label": (MAP | {"elbow": ""}, "elbow", "key 'elbow': expected a non-empty label"),
    "a number among the labels": (MAP | {"elbow": ["B", 3]}, "elbow", "key 'elbow'"),
    "a JSON list": ([1, 2], None, "expected a JSON object of labels, got list"),
}


@pytest.mark.parametrize("case", list(MARKER_MAPS))
def test_marker_maps(tmp_path, case):
    raw, field, words = MARKER_MAPS[case]
    path = tmp_path / "map.json"
    path.write_text(json.dumps(raw))
    with pytest.raises(MarkerMapFormatError) as info:
        load_marker_map(path)
    assert info.value.field == field
    assert str(info.value).startswith(f"{path}: ") and words in str(info.value), str(info.value)


def test_a_marker_map_that_is_not_json(tmp_path):
    path = _write(tmp_path / "map.json", "{shoulder")
    with pytest.raises(MarkerMapFormatError, match=r"map\.json: cannot read the marker map JSON"):
        load_marker_map(path)


def test_the_good_marker_map_loads(tmp_path):
    path = tmp_path / "map.json"
    path.write_text(json.dumps(MAP))
    assert load_marker_map(path).wrist == ("D",)


# ------------------------------------------------------------------ workspaces
ROOM = {"name": "room", "lower": [0.2, -0.2, -0.3], "upper": [0.4, 0.2, -0.3]}

WORKSPACES = {
    "a JSON list": ([1, 2], None, "expected a JSON object with name, lower, upper, got list"),
    "null": (None, None, "got NoneType"),
    "no upper": ({k: v for k, v in ROOM.items() if k != "upper"}, "upper", "missing field 'upper'"),
    "lower a string": (ROOM | {"lower": "abc"}, "lower", "lower: expected [x, y, z] in [m]"),
    "upper of two numbers": (ROOM | {"upper": [1, 2]}, "upper", "upper: expected [x, y, z]"),
    "name a number": (ROOM | {"name": 5}, "name", "name: expected a string, got 5"),
    "region_size a string": (ROOM | {"region_size": "big"}, "region_size", "region_size"),
    "region_size 1e-7": (ROOM | {"region_size": 1e-7}, None, "more than 100000"),
    "upper below lower": (
        ROOM | {"lower": [0.5, 0.0, 0.0]},
        None,
        "upper [0.4, 0.2, -0.3] is below",
    ),
    "furniture 5": (ROOM | {"furniture": 5}, "furniture", "furniture must be a list of objects"),
    "furniture without a corner": (
        ROOM | {"furniture": [{"name": "t", "lower": [0, 0, 0]}]},
        "furniture[0].upper",
        "missing field 'furniture[0].upper'",
    ),
}


@pytest.mark.parametrize("case", list(WORKSPACES))
def test_workspaces(tmp_path, case):
    raw, field, words = WORKSPACES[case]
    path = tmp_path / "room.json"
    path.write_text(json.dumps(raw))
    with pytest.raises(WorkspaceFormatError) as info:
        load_workspace(path)
    assert info.value.field == field
    assert str(info.value).startswith(f"{path}: ") and words in str(info.value), str(info.value)


def test_an_unknown_case_name_lists_the_bundled_ones():
    with pytest.raises(NameNotFoundError, match="kitchen"):
        load_workspace("kitchen")


# ------------------------------------------------------------------ robots
def _hrp2(**changes) -> dict:
    entry = bundled_arm("hrp2")
    urdf = Path(Arm.default().urdf_path)
    return {"urdf": str(urdf), "joints": list(entry.joints)} | changes


ROBOTS = {
    "a JSON list": ([1], None, "expected a JSON object, got list"),
    "rest_posture 'abc'": (_hrp2(rest_posture="abc"), "rest_posture", "rest_posture: expected 7"),
    "thumb 5": (_hrp2(thumb=5), "thumb", "thumb: expected a frame name or an offset, got 5"),
    "joints 'abc'": (_hrp2(joints="abc"), "joints", "joints: expected 7 joint names, got 'abc'"),
    "an unknown field": (_hrp2(hands=2), "hands", "unknown field(s) ['hands']"),
    "bundled 'kuka'": ({"bundled": "kuka"}, "bundled", "bundled arm 'kuka' not found"),
    "no urdf": ({"joints": ["a"] * 7}, "urdf", "missing field 'urdf' (or 'bundled')"),
    "a missing urdf": (_hrp2(urdf="none.urdf"), "urdf", "urdf: cannot read"),
}


@pytest.mark.parametrize("case", list(ROBOTS))
def test_robots(tmp_path, case):
    raw, field, words = ROBOTS[case]
    path = tmp_path / "robot.json"
    path.write_text(json.dumps(raw))
    with pytest.raises(RobotFormatError) as info:
        load_robot(path)
    assert info.value.field == field
    assert str(info.value).startswith(f"{path}: ") and words in str(info.value), str(info.value)


def test_the_good_robot_file_loads(tmp_path):
    path = tmp_path / "robot.json"
    path.write_text(json.dumps(_hrp2()))
    assert load_robot(path).joint_names == Arm.default().joint_names


# ------------------------------------------------------------------ databases
def _edit_manifest(path: Path, change) -> None:
    with zipfile.ZipFile(path) as zf:
        members = {i.filename: zf.read(i.filename) for i in zf.infolist()}
    raw = np.lib.format.read_array(__import__("io").BytesIO(members["__manifest__.npy"]))
    manifest = json.loads(raw.tobytes())
    change(manifest)
    buf = __import__("io").BytesIO()
    np.lib.format.write_array(buf, np.frombuffer(json.dumps(manifest).encode(), np.uint8))
    members["__manifest__.npy"] = buf.getvalue()
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)


DATABASES = {
    "dt doubled in the manifest": (
        lambda p: _edit_manifest(p, lambda m: m.update(dt=m["dt"] * 2)),
        "manifest_sha256",
        "the manifest fails its checksum",
    ),
    "a region moved to 999": (
        lambda p: _edit_manifest(p, lambda m: m["clusters"][0].update(region=999)),
        "manifest_sha256",
        "the manifest fails its checksum",
    ),
    "not a zip": (lambda p: p.write_bytes(b"PK junk" * 10), None, "not a readable .npz database"),
    "an empty file": (lambda p: p.write_bytes(b""), None, "not a readable .npz database"),
    "a plain npz without manifest": (
        lambda p: np.savez(p, a=np.zeros(3)),
        "__manifest__",
        "no manifest",
    ),
    "a missing file": (lambda p: p.unlink(), None, "no such database file"),
}


@pytest.mark.parametrize("case", list(DATABASES))
def test_databases(tmp_path, database, case):  # noqa: F811
    spoil, field, words = DATABASES[case]
    path = database.save(tmp_path / "database.npz")
    MotionDatabase.load(path)  # the untouched file loads
    spoil(path)
    with pytest.raises(DatabaseFormatError) as info:
        MotionDatabase.load(path)
    assert info.value.field == field
    assert str(path) in str(info.value) and words in str(info.value), str(info.value)


# ------------------------------------------------------------------ the command
@pytest.fixture
def workdir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for key, value in {
        "PREFECT_HOME": str(tmp_path / "prefect-home"),
        "PREFECT_RESULTS_LOCAL_STORAGE_PATH": str(tmp_path / "results"),
        "MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path / 'mlflow.db'}",
    }.items():
        monkeypatch.setenv(key, value)
    return tmp_path


def _one_line(capsys, argv: list[str]) -> str:
    from pcaimit_flows.cli import main

    rc = main(argv)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert rc == 2 and len(lines) == 1, (rc, err)
    assert "Traceback" not in err
    return lines[0]


COMMANDS = {
    "an unknown case": (["run", "--case", "kitchen"], {}, "kitchen"),
    "max-generations 0": (["run", "--max-generations", "0"], {}, "max_generations"),
    "a missing robot file": (["run", "--robot", "no-robot.json"], {}, "no-robot.json"),
    "a marker map without wrist": (
        ["run", "--marker-map", "map.json", "--no-track"],
        {"map.json": json.dumps({k: v for k, v in MAP.items() if k != "wrist"})},
        "map.json: missing key 'wrist'",
    ),
    "a marker map with prefix 5": (
        ["run", "--marker-map", "map.json", "--no-track"],
        {"map.json": json.dumps(MAP | {"prefix": 5})},
        "map.json: key 'prefix'",
    ),
    "a workspace file that is a list": (
        ["run", "--case", "room.json", "--no-track"],
        {"room.json": "[1, 2]"},
        "room.json: expected a JSON object",
    ),
    "a robot JSON with thumb 5": (
        ["run", "--robot", "robot.json", "--no-track"],
        {"robot.json": json.dumps(_hrp2(thumb=5))},
        "robot.json: thumb: expected a frame name",
    ),
    "outputs where a file is": (
        ["run", "--out", "runs", "--no-track"],
        {"runs": "a file"},
        "runs is a file, not a folder",
    ),
    "a read-only output folder": (
        ["run", "--out", "/proc/pcaimit-outputs", "--no-track"],
        {},
        "/proc/pcaimit-outputs/table: cannot write outputs here",
    ),
    "a missing database": (
        ["generate", "--db", "none.npz", "--target", "0.3", "-0.1", "-0.25"],
        {},
        "none.npz: no such database file",
    ),
    "a database that is not one": (
        ["generate", "--db", "bad.npz", "--target", "0.3", "-0.1", "-0.25"],
        {"bad.npz": "not a zip"},
        "bad.npz: not a readable .npz database",
    ),
    "a target of two numbers": (
        ["generate", "--db", "x.npz", "--target", "1", "2"],
        {},
        "--target",
    ),
}


@pytest.mark.parametrize("case", list(COMMANDS))
def test_the_command_exits_2_with_one_line(workdir, capsys, case):
    argv, files, words = COMMANDS[case]
    for name, text in files.items():
        (workdir / name).write_text(text)
    line = _one_line(capsys, argv)
    assert words in line, line
    assert not (workdir / "mlflow.db").exists()


def test_generate_csv_into_an_unwritable_place_is_one_line(workdir, capsys, database):  # noqa: F811
    db = database.save(workdir / "database.npz")
    target = [str(v) for v in database.workspace.region_centres[0]]
    line = _one_line(
        capsys,
        ["generate", "--db", str(db), "--target", *target, "--csv", "/proc/pcaimit/m.csv"],
    )
    assert "/proc/pcaimit" in line, line


# ------------------------------------------------------------------ the result store
def test_a_planted_pickle_in_the_result_store_is_refused_without_running(tmp_path):
    from pcaimit_flows.signed_results import SignedFileSystem
    from test_signed_results import _pickle_record

    marker = tmp_path / "marker"
    store = tmp_path / "store"
    store.mkdir()
    (store / "k").write_bytes(_pickle_record(marker, "k"))
    fs = SignedFileSystem(basepath=str(store), key_path=str(tmp_path / "key"))
    with pytest.raises(ResultRecordError) as info:
        fs.read_path("k", _sync=True)
    assert info.value.field == "signature" and str(store / "k") in str(info.value)
    assert not marker.exists()


# ------------------------------------------------------------------ faults
def _cli(tmp_path: Path, *args: str) -> subprocess.Popen[str]:
    env = {
        **os.environ,
        "PREFECT_HOME": str(tmp_path / "prefect-home"),
        "PREFECT_RESULTS_LOCAL_STORAGE_PATH": str(tmp_path / "results"),
        "MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path / 'mlflow.db'}",
    }
    env.pop("PREFECT_API_URL", None)
    return subprocess.Popen(
        [sys.executable, "-m", "pcaimit_flows.cli", "run", "--case", "table", "--no-record", *args],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # a test session started in the background of a non-interactive shell inherits
        # SIGINT ignored, and Python then installs no KeyboardInterrupt handler: restore it
        preexec_fn=_default_sigint,
    )


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _wait_for_mlflow_run(tmp_path: Path, proc: subprocess.Popen[str], timeout: float = 180):
    """The MLflow client and the first run, once the command has created it. The store is
    polled read-only with sqlite3 (an MlflowClient would create or migrate the tables at
    the same time as the command, and one of the two fails)."""
    import sqlite3

    from mlflow.tracking import MlflowClient

    db = tmp_path / "mlflow.db"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if db.exists():
            try:
                with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1) as con:
                    rows = con.execute("SELECT run_uuid FROM runs").fetchall()
            except sqlite3.Error:
                rows = []
            if rows:
                client = MlflowClient(f"sqlite:///{db}")
                return client, client.get_run(rows[0][0])
        time.sleep(0.5)
    err = proc.stderr.read() if proc.poll() is not None and proc.stderr else ""
    raise AssertionError(f"no MLflow run appeared; rc={proc.poll()}; stderr: {err[-2000:]}")


@pytest.mark.pipeline
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_run_ends_with_one_line_and_a_killed_mlflow_run(tmp_path, sig):
    proc = _cli(tmp_path, "--max-generations", "12")
    try:
        client, run = _wait_for_mlflow_run(tmp_path, proc)
        time.sleep(2.0)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode != 0
    assert "Traceback" not in err, err
    assert client.get_run(run.info.run_id).info.status == "KILLED"


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (``/proc``)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rpartition(")")[2].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _wait_for_status(client, run_id: str, status: str, timeout: float = 60.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        run = client.get_run(run_id)
        if run.info.status == status:
            return run
        time.sleep(0.2)
    return client.get_run(run_id)


@pytest.mark.pipeline
def test_kill_9_of_the_command_leaves_its_run_killed_by_its_tracking_process(tmp_path):
    """The MLflow tracking process (pcaimit_flows.tracking_process) reads the end of its
    input when the command dies, ends the run KILLED and exits."""
    proc = _cli(tmp_path, "--max-generations", "12")
    try:
        client, run = _wait_for_mlflow_run(tmp_path, proc)
        kids = _children(proc.pid)
        proc.kill()
        proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    after = _wait_for_status(client, run.info.run_id, "KILLED")
    assert after.info.status == "KILLED" and after.data.tags["error_type"] == "ProcessDied"
    assert "tracking process" in after.data.tags["error"]
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(Path(f"/proc/{k}").exists() for k in kids):
        time.sleep(0.2)
    left = [k for k in kids if Path(f"/proc/{k}").exists()]
    for k in left:  # the server and its guard end by their own watchdog; do not wait
        os.kill(k, signal.SIGKILL)
    assert not left, f"processes left behind: {left}"


@pytest.mark.pipeline
def test_kill_9_of_every_process_then_the_next_run_marks_the_stale_run_killed(tmp_path):
    from mlflow.tracking import MlflowClient
    from pcaimit_flows.stale_runs import mark_stale_runs

    proc = _cli(tmp_path, "--max-generations", "12")
    try:
        client, run = _wait_for_mlflow_run(tmp_path, proc)
        # a power cut: the command and its tracking process, at once
        for pid in [*_children(proc.pid), proc.pid]:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert client.get_run(run.info.run_id).info.status == "RUNNING"
    marked = mark_stale_runs(MlflowClient(f"sqlite:///{tmp_path / 'mlflow.db'}"))
    assert marked == [run.info.run_id]
    after = client.get_run(run.info.run_id)
    assert after.info.status == "KILLED" and after.data.tags["error_type"] == "ProcessDied"


def test_a_read_only_output_folder_is_refused_before_any_work(tmp_path):
    from pcaimit.atomic_write import check_writable_folder
    from pcaimit.errors import OutputError

    with pytest.raises(OutputError, match="/proc/pcaimit-out: cannot write outputs here"):
        check_writable_folder(Path("/proc/pcaimit-out"))
    if os.geteuid() != 0:  # root writes into a chmod 555 folder
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        try:
            with pytest.raises(OutputError, match="ro: cannot write outputs here"):
                check_writable_folder(ro / "out")
        finally:
            ro.chmod(0o755)
    shutil.rmtree(tmp_path / "ro", ignore_errors=True)

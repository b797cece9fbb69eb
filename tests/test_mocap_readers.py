"""Readers on files written here, and on broken variants of them (no lab fixtures needed)."""

from __future__ import annotations

import warnings
from pathlib import Path

import ezc3d
import numpy as np
import pytest

from pcaimit.errors import (
    MarkerGapError,
    MarkerNotFoundError,
    MocapFormatError,
    MocapFormatWarning,
    PcaimitError,
)
from pcaimit.mocap import (
    DEFAULT_MARKER_MAP,
    MarkerSet,
    read_arm_markers,
    read_c3d,
    read_markers,
    read_trc,
    read_vicon_csv,
    write_c3d,
    write_trc,
)

NAMES = ("SHOULDER", "ELBOW", "WRIST", "THUMB", "PINKY")


def _markers(n_frames: int = 60, rate: float = 50.0, seed: int = 0) -> MarkerSet:
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames) / rate
    base = np.array(
        [[0, 0, 0], [0, 0, -0.3], [0.1, 0, -0.5], [0.15, 0.02, -0.55], [0.15, -0.02, -0.55]]
    )
    wave = 0.1 * np.sin(2 * np.pi * 0.5 * t)[:, None, None] * np.array([1.0, 0.5, 0.2])
    positions = (
        base[None] + wave * np.arange(5)[None, :, None] / 4 + rng.normal(0, 1e-4, (n_frames, 5, 3))
    )
    positions[20:24, 3] = np.nan  # a 4-frame gap of THUMB
    return MarkerSet(NAMES, positions, rate, Path("<test>"))


def _write_csv(path: Path, markers: MarkerSet, unit: str = "mm") -> Path:
    scale = {"mm": 1e3, "m": 1.0, "cm": 1e2}[unit]
    lines = ["Trajectories", f"{markers.rate:g}"]
    lines.append(",," + ",".join(f"Sub:{n},," for n in markers.names))
    lines.append("Frame,Sub Frame," + ",".join("X,Y,Z" for _ in markers.names))
    lines.append(",," + ",".join(",".join([unit] * 3) for _ in markers.names))
    for i, frame in enumerate(markers.positions * scale):
        values = ["" if np.isnan(v) else f"{v:.6g}" for v in frame.ravel()]
        lines.append(f"{i + 1},0," + ",".join(values))
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture()
def files(tmp_path):
    m = _markers()
    return {
        "markers": m,
        "c3d": write_c3d(tmp_path / "rec.c3d", m),
        "trc": write_trc(tmp_path / "rec.trc", m),
        "csv": _write_csv(tmp_path / "rec.csv", m),
    }


# --- round trips and agreement --------------------------------------------------------


@pytest.mark.parametrize("fmt", ["c3d", "trc", "csv"])
def test_round_trip(files, fmt):
    m = files["markers"]
    back = read_markers(files[fmt])
    assert back.source == files[fmt]
    assert back.rate == m.rate
    assert back.positions.shape == m.positions.shape
    tol = {"c3d": 1e-7, "trc": 1e-9, "csv": 1e-6}[fmt]  # float32 mm, 6 decimals, 6 digits
    np.testing.assert_allclose(back.positions, m.positions, atol=tol, equal_nan=True)
    np.testing.assert_array_equal(back.visible, m.visible)


def test_the_three_formats_agree(files):
    c3d, trc, csv = (read_markers(files[k]) for k in ("c3d", "trc", "csv"))
    assert c3d.names == trc.names == NAMES
    assert csv.names == tuple(f"Sub:{n}" for n in NAMES)
    np.testing.assert_allclose(trc.positions, c3d.positions, atol=1e-7, equal_nan=True)
    np.testing.assert_allclose(csv.positions, c3d.positions, atol=1e-6, equal_nan=True)


@pytest.mark.parametrize(("unit", "scale"), [("m", 1.0), ("cm", 1e-2), ("mm", 1e-3)])
def test_units_are_read_from_the_file(tmp_path, unit, scale):
    m = _markers()
    for path in (
        write_c3d(tmp_path / f"u_{unit}.c3d", m, unit=unit),
        write_trc(tmp_path / f"u_{unit}.trc", m, unit=unit),
        _write_csv(tmp_path / f"u_{unit}.csv", m, unit=unit),
    ):
        np.testing.assert_allclose(
            read_markers(path).positions, m.positions, atol=1e-6, equal_nan=True
        )
    # and the conversion is really applied: the same numbers labelled mm are 1000x smaller
    if unit == "m":
        text = (tmp_path / "u_m.trc").read_text().replace("\tm\t", "\tmm\t", 1)
        (tmp_path / "as_mm.trc").write_text(text)
        np.testing.assert_allclose(
            read_markers(tmp_path / "as_mm.trc").positions,
            m.positions * 1e-3,
            atol=1e-9,
            equal_nan=True,
        )


def test_c3d_residual_minus_one_is_nan(files):
    c = ezc3d.c3d(str(files["c3d"]))
    residuals = c["data"]["meta_points"]["residuals"][0]
    assert (residuals[3, 20:24] == -1).all() and (residuals[3, :20] >= 0).all()
    assert np.isnan(read_c3d(files["c3d"]).marker("THUMB")[20:24]).all()


# --- broken files ----------------------------------------------------------------------


def _raises(path: Path, error: type[PcaimitError], match: str) -> str:
    with pytest.raises(error, match=match) as info:
        read_markers(path)
    assert str(path) in str(info.value), "the message must name the file"
    return str(info.value)


@pytest.mark.parametrize("fmt", ["c3d", "trc", "csv"])
def test_empty_file(tmp_path, fmt):
    path = tmp_path / f"empty.{fmt}"
    path.write_bytes(b"")
    _raises(path, MocapFormatError, "empty")


@pytest.mark.parametrize("fmt", ["c3d", "trc", "csv"])
def test_random_bytes(tmp_path, fmt):
    path = tmp_path / f"noise.{fmt}"
    path.write_bytes(np.random.default_rng(3).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    _raises(path, MocapFormatError, ".")


@pytest.mark.parametrize("fmt", ["c3d", "trc", "csv"])
def test_cut_file(files, tmp_path, fmt):
    data = files[fmt].read_bytes()
    path = tmp_path / f"cut.{fmt}"
    path.write_bytes(data[: int(len(data) * 0.6)])
    _raises(path, MocapFormatError, "truncated")


def test_trc_cut_at_a_row_boundary_warns_or_raises(files, tmp_path):
    lines = files["trc"].read_text().splitlines()
    path = tmp_path / "short.trc"
    path.write_text("\n".join(lines[:40]) + "\n")
    with pytest.warns(MocapFormatWarning, match="NumFrames = 60 but the file holds 34"):
        assert read_trc(path).n_frames == 34
    with pytest.raises(MocapFormatError, match="NumFrames = 60"):
        read_trc(path, strict=True)


def test_wrong_extension(files, tmp_path):
    path = tmp_path / "rec.mkv"
    path.write_bytes(files["c3d"].read_bytes())
    _raises(path, MocapFormatError, r"unknown motion-capture extension '\.mkv'")


def test_missing_file(tmp_path):
    _raises(tmp_path / "nothing.c3d", MocapFormatError, "no such file")


def test_extension_is_case_insensitive(files, tmp_path):
    path = tmp_path / "REC.C3D"
    path.write_bytes(files["c3d"].read_bytes())
    assert read_markers(path).names == NAMES


def test_c3d_units_missing(tmp_path):
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [50.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ["A"]
    pts = np.ones((4, 1, 10))
    c["data"]["points"] = pts
    path = tmp_path / "no_units.c3d"
    c.write(str(path))
    _raises(path, MocapFormatError, "POINT:UNITS is empty")


def test_c3d_unknown_unit(tmp_path):
    path = write_c3d(tmp_path / "furlong.c3d", _markers())
    data = path.read_bytes().replace(b"mm", b"fu")
    path.write_bytes(data)
    _raises(path, MocapFormatError, "POINT:UNITS is 'fu'")


def test_c3d_corrupted_parameter_section(files, tmp_path):
    data = bytearray(files["c3d"].read_bytes())
    start = (data[0] - 1) * 512
    data[start + 3] = 200  # processor type
    path = tmp_path / "bad_proc.c3d"
    path.write_bytes(bytes(data))
    _raises(path, MocapFormatError, "processor type 200")
    data = bytearray(files["c3d"].read_bytes())
    data[1] = 0x51
    path.write_bytes(bytes(data))
    _raises(path, MocapFormatError, "C3D signature")


@pytest.mark.parametrize("field", ["DataRate", "NumFrames", "NumMarkers", "Units"])
def test_trc_header_field_missing(files, tmp_path, field):
    lines = files["trc"].read_text().splitlines()
    keys, values = lines[1].split("\t"), lines[2].split("\t")
    k = keys.index(field)
    lines[1] = "\t".join(keys[:k] + keys[k + 1 :])
    lines[2] = "\t".join(values[:k] + values[k + 1 :])
    path = tmp_path / "no_field.trc"
    path.write_text("\n".join(lines))
    _raises(path, MocapFormatError, f"TRC header field\\(s\\) \\['{field}'\\] missing")


def test_trc_not_a_number(files, tmp_path):
    text = files["trc"].read_text().splitlines()
    fields = text[10].split("\t")
    fields[4] = "12.3.4"
    text[10] = "\t".join(fields)
    path = tmp_path / "nan.trc"
    path.write_text("\n".join(text))
    _raises(path, MocapFormatError, r"line 11, column 5: '12\.3\.4' is not a number")


def test_trc_rows_lost(files, tmp_path):
    lines = files["trc"].read_text().splitlines()
    del lines[20]
    path = tmp_path / "lost.trc"
    path.write_text("\n".join(lines))
    _raises(path, MocapFormatError, "not consecutive")


def test_csv_units_row_missing(files, tmp_path):
    lines = files["csv"].read_text().splitlines()
    del lines[4]
    path = tmp_path / "no_units.csv"
    path.write_text("\n".join(lines))
    _raises(path, MocapFormatError, "units")


def test_csv_without_trajectories_section(files, tmp_path):
    lines = files["csv"].read_text().splitlines()
    lines[0] = "Devices"
    path = tmp_path / "devices.csv"
    path.write_text("\n".join(lines))
    _raises(path, MocapFormatError, "no 'Trajectories' section")


def test_csv_section_after_devices(files, tmp_path):
    text = "Devices\n1000\n,,Force\nFrame,Sub Frame,Fx\n,,N\n1,0,3.0\n\n" + files["csv"].read_text()
    path = tmp_path / "two_sections.csv"
    path.write_text(text)
    np.testing.assert_allclose(
        read_vicon_csv(path).positions, read_markers(files["csv"]).positions, equal_nan=True
    )


@pytest.mark.parametrize("fmt", ["c3d", "trc", "csv"])
def test_nan_everywhere(tmp_path, fmt):
    m = _markers()
    m = m.with_positions(np.full_like(m.positions, np.nan))
    writers = {"c3d": write_c3d, "trc": write_trc, "csv": _write_csv}
    path = writers[fmt](tmp_path / f"nan.{fmt}", m)
    _raises(path, MocapFormatError, "NaN everywhere")


def test_required_marker_removed(tmp_path):
    m = _markers().select(["SHOULDER", "WRIST", "THUMB", "PINKY"])
    path = write_c3d(tmp_path / "no_elbow.c3d", m)
    assert read_markers(path).n_markers == 4  # the file itself is fine
    with pytest.raises(MarkerNotFoundError) as info:
        read_arm_markers(path)
    message = str(info.value)
    assert str(path) in message
    assert (
        message
        == f"{path}: no marker 'ELBOW'; the file has ['SHOULDER', 'WRIST', 'THUMB', 'PINKY']"
    )
    assert info.value.missing == ("ELBOW",) and info.value.file == path


def test_long_gap_raises_naming_file_marker_frames(tmp_path):
    m = _markers()
    positions = m.positions.copy()
    positions[30:42, 1] = np.nan  # 12 frames of ELBOW
    path = write_c3d(tmp_path / "long_gap.c3d", m.with_positions(positions))
    with pytest.raises(MarkerGapError) as info:
        read_arm_markers(path, max_gap=10)
    assert str(info.value) == (
        f"{path}: marker 'ELBOW' has a 12-frame gap at frames 30-41 (t = 0.60-0.82 s), "
        "longer than max_gap = 10 frames"
    )
    err = info.value
    assert (err.file, err.marker, err.frames, err.max_gap) == (path, "ELBOW", range(30, 42), 10)
    arm = read_arm_markers(path, max_gap=12)
    assert not np.isnan(arm.stacked()).any()


def test_default_map_on_a_written_file(files):
    arm = read_arm_markers(files["c3d"])
    np.testing.assert_allclose(
        arm.wrist, DEFAULT_MARKER_MAP.resolve(files["markers"]).wrist, atol=1e-7
    )
    assert not np.isnan(arm.thumb).any()  # the 4-frame gap was filled


def test_no_raw_parser_exception_on_fuzzed_text(files, tmp_path):
    rng = np.random.default_rng(11)
    for fmt in ("trc", "csv"):
        data = bytearray(files[fmt].read_bytes())
        for k in range(40):
            bad = bytearray(data)
            for p in rng.integers(0, len(bad), size=5):
                bad[p] = int(rng.choice(list(b",\t\n-.eE0x ")))
            path = tmp_path / f"fuzz_{k}.{fmt}"
            path.write_bytes(bytes(bad))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", MocapFormatWarning)
                try:
                    read_markers(path)
                except PcaimitError as exc:
                    assert str(path) in str(exc)

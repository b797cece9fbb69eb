"""MarkerSet and MarkerMap: labels, midpoints, prefixes, errors listing the file's labels."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import pcaimit.mocap as mocap
import pcaimit.retargeting as retargeting
import pcaimit.synthetic as synthetic
from pcaimit.errors import (
    InvalidValueError,
    MarkerMapFormatError,
    MarkerNotFoundError,
    NameNotFoundError,
    PcaimitError,
    ShapeError,
)
from pcaimit.mocap import (
    ARM_POINTS,
    DEFAULT_MARKER_MAP,
    PYOMECA_MARKER_MAP,
    MarkerMap,
    MarkerSet,
    load_marker_map,
)

PYOMECA_LABELS = ("ACRO_tip", "EPICl", "EPICm", "STYLr", "STYLu", "INDEX", "LASTC", "T10")


def _set(names, prefix="", n_frames=5, seed=0):
    rng = np.random.default_rng(seed)
    return MarkerSet(
        tuple(prefix + n for n in names),
        rng.normal(size=(n_frames, len(names), 3)),
        100.0,
        Path("lab.c3d"),
    )


def _isort_key(name: str) -> tuple[int, str]:
    # ruff's RUF022 order: CONSTANTS, then Classes, then functions
    return (0 if name.isupper() else 1 if name[0].isupper() else 2, name)


@pytest.mark.parametrize("package", [mocap, retargeting, synthetic])
def test_public_api_sorted_and_resolves(package):
    assert package.__all__ == sorted(package.__all__, key=_isort_key)
    assert len(set(package.__all__)) == len(package.__all__)
    for name in package.__all__:
        assert getattr(package, name) is not None


def test_readers_retargeting_and_generator_are_separate():
    assert "retarget" not in mocap.__all__ and "write_demos" not in mocap.__all__
    assert "read_markers" not in retargeting.__all__
    # RetargetingError lives in pcaimit.errors only
    assert "RetargetingError" not in retargeting.__all__ + mocap.__all__


def test_marker_set_is_read_only_and_validated():
    m = _set(["A", "B"])
    with pytest.raises(ValueError, match="read-only"):
        m.positions[0, 0, 0] = 1.0
    assert m.n_frames == 5 and m.n_markers == 2 and m.duration == pytest.approx(0.04)
    with pytest.raises(ShapeError, match="2 names but positions hold 3 markers"):
        MarkerSet(("A", "B"), np.zeros((4, 3, 3)), 50.0)
    with pytest.raises(InvalidValueError, match="duplicate marker labels \\['A'\\]"):
        MarkerSet(("A", "A"), np.zeros((4, 2, 3)), 50.0)
    with pytest.raises(InvalidValueError, match="rate"):
        MarkerSet(("A",), np.zeros((4, 1, 3)), 0.0)


def test_partially_missing_sample_is_fully_missing():
    p = np.zeros((3, 1, 3))
    p[1, 0, 2] = np.nan
    m = MarkerSet(("A",), p, 10.0)
    assert np.isnan(m.positions[1, 0]).all()
    assert m.visible.tolist() == [[True], [False], [True]]


def test_marker_lookup_lists_the_labels():
    m = _set(["A", "B"])
    with pytest.raises(MarkerNotFoundError) as info:
        m.marker("C")
    assert str(info.value) == "lab.c3d: no marker 'C'; the file has ['A', 'B']"
    assert isinstance(info.value, NameNotFoundError) and isinstance(info.value, LookupError)


def test_default_map_resolves_in_order():
    m = _set(["PINKY", "THUMB", "WRIST", "ELBOW", "SHOULDER"])
    arm = DEFAULT_MARKER_MAP.resolve(m)
    np.testing.assert_array_equal(arm.shoulder, m.marker("SHOULDER"))
    np.testing.assert_array_equal(arm.pinky, m.marker("PINKY"))
    stacked = arm.stacked()
    assert stacked.shape == (5, 5, 3)
    for k, point in enumerate(ARM_POINTS):
        np.testing.assert_array_equal(stacked[:, k], getattr(arm, point))


def test_midpoint_of_several_labels():
    m = _set(PYOMECA_LABELS)
    arm = PYOMECA_MARKER_MAP.resolve(m)
    np.testing.assert_allclose(arm.elbow, (m.marker("EPICl") + m.marker("EPICm")) / 2)
    np.testing.assert_allclose(arm.wrist, (m.marker("STYLr") + m.marker("STYLu")) / 2)
    np.testing.assert_array_equal(arm.thumb, m.marker("INDEX"))


def test_subject_prefix_matched_when_unique():
    m = _set(PYOMECA_LABELS, prefix="Daphnee:")
    arm = PYOMECA_MARKER_MAP.resolve(m)
    np.testing.assert_array_equal(arm.shoulder, m.marker("Daphnee:ACRO_tip"))
    explicit = MarkerMap(
        **{p: getattr(PYOMECA_MARKER_MAP, p) for p in ARM_POINTS}, prefix="Daphnee:"
    )
    np.testing.assert_array_equal(explicit.resolve(m).wrist, arm.wrist)
    with pytest.raises(MarkerNotFoundError, match="'Bob:ACRO_tip'"):
        MarkerMap(**{p: getattr(PYOMECA_MARKER_MAP, p) for p in ARM_POINTS}, prefix="Bob:").resolve(
            m
        )


def test_two_subjects_are_ambiguous():
    names = [f"Ann:{n}" for n in PYOMECA_LABELS] + [f"Bob:{n}" for n in PYOMECA_LABELS]
    m = MarkerSet(tuple(names), np.zeros((2, len(names), 3)), 100.0, Path("two.c3d"))
    with pytest.raises(MarkerNotFoundError, match="ambiguous.*'Ann:ACRO_tip', 'Bob:ACRO_tip'"):
        PYOMECA_MARKER_MAP.resolve(m)


def test_missing_labels_all_named_with_the_file_labels():
    m = _set(["SHOULDER", "WRIST", "THUMB"])
    with pytest.raises(MarkerNotFoundError) as info:
        DEFAULT_MARKER_MAP.resolve(m)
    assert str(info.value) == (
        "lab.c3d: no markers ['ELBOW', 'PINKY']; the file has ['SHOULDER', 'WRIST', 'THUMB']"
    )
    assert info.value.missing == ("ELBOW", "PINKY") and info.value.name == "ELBOW"
    assert info.value.valid == ("SHOULDER", "WRIST", "THUMB") and not info.value.matches


def test_nan_propagates_through_midpoints():
    m = _set(PYOMECA_LABELS)
    p = m.positions.copy()
    p[2, m.index("EPICm")] = np.nan
    arm = PYOMECA_MARKER_MAP.resolve(m.with_positions(p))
    assert np.isnan(arm.elbow[2]).all() and not np.isnan(arm.elbow[[0, 1, 3, 4]]).any()


@pytest.mark.parametrize("bad", [(), ("",), ("A", "")])
def test_map_validation(bad):
    with pytest.raises(InvalidValueError, match="MarkerMap.elbow"):
        MarkerMap(elbow=bad)


def test_map_accepts_a_single_string():
    assert MarkerMap(elbow="ELB").elbow == ("ELB",)  # type: ignore[arg-type]
    assert MarkerMap(elbow="ELB").labels == ("SHOULDER", "ELB", "WRIST", "THUMB", "PINKY")  # type: ignore[arg-type]


# --- marker maps stored as JSON ----------------------------------------------------------


def test_load_marker_map_round_trips_the_pyomeca_map(tmp_path):
    path = tmp_path / "map.json"
    raw = {p: list(getattr(PYOMECA_MARKER_MAP, p)) for p in ARM_POINTS}
    raw["shoulder"] = "ACRO_tip"  # one label may be a plain string
    path.write_text(json.dumps(raw))
    assert load_marker_map(path) == PYOMECA_MARKER_MAP
    raw["prefix"] = "Daphnee:"
    path.write_text(json.dumps(raw))
    assert load_marker_map(path).prefix == "Daphnee:"
    assert load_marker_map(path) != PYOMECA_MARKER_MAP


@pytest.mark.parametrize(
    ("change", "field", "message"),
    [
        (
            lambda r: r.pop("wrist"),
            "wrist",
            "missing key 'wrist' (a label or a list of labels)",
        ),
        (
            lambda r: r.update(wirst="X"),
            "wirst",
            "unknown key 'wirst' in the marker map; valid keys: shoulder, elbow, wrist, "
            "thumb, pinky, prefix",
        ),
        (
            lambda r: r.update(elbow=[]),
            "elbow",
            "key 'elbow': expected a non-empty label or list of labels, got []",
        ),
        (
            lambda r: r.update(thumb=3),
            "thumb",
            "key 'thumb': expected a non-empty label or list of labels, got 3",
        ),
        (
            lambda r: r.update(prefix=""),
            "prefix",
            "key 'prefix': expected a non-empty string, got ''",
        ),
    ],
)
def test_bad_marker_map_names_file_and_key(tmp_path, change, field, message):
    path = tmp_path / "map.json"
    raw = {p: p.upper() for p in ARM_POINTS}
    path.write_text(json.dumps(raw))
    assert load_marker_map(path) == DEFAULT_MARKER_MAP  # the unchanged file is fine
    change(raw)
    path.write_text(json.dumps(raw))
    with pytest.raises(MarkerMapFormatError) as info:
        load_marker_map(path)
    assert str(info.value) == f"{path}: {message}"
    assert (info.value.path, info.value.field) == (path, field)
    assert isinstance(info.value, PcaimitError)


def test_unreadable_marker_map(tmp_path):
    path = tmp_path / "map.json"
    path.write_text("[1, 2]")
    with pytest.raises(MarkerMapFormatError, match=r"map.json: expected a JSON object of labels"):
        load_marker_map(path)
    path.write_text("{not json")
    with pytest.raises(MarkerMapFormatError, match=r"map.json: cannot read the marker map JSON"):
        load_marker_map(path)
    with pytest.raises(MarkerMapFormatError, match=r"nothere.json: cannot read") as info:
        load_marker_map(tmp_path / "nothere.json")
    assert info.value.field is None

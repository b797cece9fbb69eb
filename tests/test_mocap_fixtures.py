"""The readers on real lab recordings (pyomeca test data, found through
``PCAIMIT_MOCAP_FIXTURES``; see ``conftest.py``).

Skipped when the fixtures are absent: the project's own tests must not depend on them.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import NO_LAB_FIXTURES, lab_fixture

from pcaimit.errors import MarkerGapError, MocapFormatError, MocapFormatWarning
from pcaimit.mocap import (
    PYOMECA_MARKER_MAP,
    fill_gaps,
    find_gaps,
    read_arm_markers,
    read_c3d,
    read_markers,
    read_trc,
    write_trc,
)

C3D = lab_fixture("markers_analogs.c3d")
TRC = lab_fixture("markers.trc")
CSV = lab_fixture("markers.csv")

pytestmark = pytest.mark.skipif(not C3D.is_file(), reason=NO_LAB_FIXTURES)


@pytest.fixture(scope="module")
def c3d():
    return read_markers(C3D)


@pytest.fixture(scope="module")
def csv():
    return read_markers(CSV)


def test_c3d_shape_rate_units(c3d):
    assert c3d.positions.shape == (580, 51, 3)
    assert c3d.rate == 100.0
    assert c3d.source == C3D
    assert "Daphnee:LASTC" in c3d.names
    # mm in the file, metres here: a lab is a few metres wide, not a few thousand.
    assert 0.5 < np.nanmax(np.abs(c3d.positions)) < 5.0
    # the first frame of ASISr, read with ezc3d directly: (667.12, 305.80, 175.21) mm
    np.testing.assert_allclose(
        c3d.marker("Daphnee:ASISr")[0], [0.66712, 0.30580, 0.17521], atol=1e-5
    )


def test_c3d_wrist_travels_about_0_9_m(c3d):
    arm = PYOMECA_MARKER_MAP.resolve(c3d)
    travel = np.nanmax(np.linalg.norm(arm.wrist - arm.wrist[0], axis=1))
    assert 0.8 < travel < 1.0
    upper = np.nanmedian(np.linalg.norm(arm.elbow - arm.shoulder, axis=1))
    fore = np.nanmedian(np.linalg.norm(arm.wrist - arm.elbow, axis=1))
    assert 0.25 < upper < 0.35 and 0.22 < fore < 0.30


def test_lastc_gap_is_found(c3d):
    gaps = find_gaps(c3d, ["Daphnee:LASTC"])
    assert sum(g.length for g in gaps) == 23  # 23 missing frames in frames 118-191
    assert (gaps[0].start, gaps[0].stop) == (118, 122)
    assert gaps[-1].stop - 1 == 191
    assert max(g.length for g in gaps) == 4
    assert not any(g.at_start or g.at_end for g in gaps)


def test_lastc_gap_filled_with_max_gap_4(c3d):
    filled = fill_gaps(c3d, max_gap=4, names=["Daphnee:LASTC"])
    lastc = filled.marker("Daphnee:LASTC")
    assert not np.isnan(lastc).any()
    seen = c3d.visible[:, c3d.index("Daphnee:LASTC")]
    np.testing.assert_array_equal(lastc[seen], c3d.marker("Daphnee:LASTC")[seen])
    # the filled hand marker moves smoothly: no jump larger than the largest seen one
    step = np.linalg.norm(np.diff(lastc, axis=0), axis=1)
    seen_step = np.nanmax(np.linalg.norm(np.diff(c3d.marker("Daphnee:LASTC"), axis=0), axis=1))
    assert step.max() <= 1.5 * seen_step
    # the other markers are untouched (SCAP_CP keeps its 92-frame gap)
    assert np.isnan(filled.marker("Daphnee:SCAP_CP")).any()


def test_lastc_gap_raises_with_max_gap_3(c3d):
    with pytest.raises(MarkerGapError) as info:
        fill_gaps(c3d, max_gap=3, names=["Daphnee:LASTC"])
    message = str(info.value)
    assert str(C3D) in message
    assert "'Daphnee:LASTC'" in message
    assert "4-frame gap at frames 118-121" in message


def test_read_arm_markers_on_the_lab_c3d():
    with pytest.raises(MarkerGapError, match="STYLu"):  # 14-frame gap of the ulnar styloid
        read_arm_markers(C3D, marker_map=PYOMECA_MARKER_MAP, max_gap=10)
    arm = read_arm_markers(C3D, marker_map=PYOMECA_MARKER_MAP, max_gap=14)
    assert arm.stacked().shape == (580, 5, 3)
    assert not np.isnan(arm.stacked()).any()


def test_vicon_csv_matches_the_c3d(c3d, csv):
    assert csv.names == c3d.names
    assert csv.rate == 100.0
    assert csv.positions.shape == c3d.positions.shape
    np.testing.assert_array_equal(np.isnan(csv.positions), np.isnan(c3d.positions))
    # the CSV prints 6 significant digits of mm: within 0.005 mm of the C3D floats
    np.testing.assert_allclose(csv.positions, c3d.positions, atol=6e-6, equal_nan=True)


def test_trc_fixture():
    with pytest.warns(MocapFormatWarning, match="NumFrames = 652 but the file holds 93"):
        trc = read_trc(TRC)
    assert trc.positions.shape == (93, 51, 3)
    assert trc.rate == 100.0
    assert trc.names[0] == "ASISl" and "LASTC" in trc.names
    np.testing.assert_allclose(trc.marker("ASISl")[0], [0.7337041, 0.0809832, 0.1918668])
    with pytest.raises(MocapFormatError, match="NumFrames = 652"):
        read_trc(TRC, strict=True)
    # the same marker set without the subject prefix: the pyomeca map resolves on both
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MocapFormatWarning)
        arm = PYOMECA_MARKER_MAP.resolve(read_markers(TRC))
    assert arm.n_frames == 93


def test_trc_written_from_the_c3d_reads_back_the_same(c3d, tmp_path):
    # The fixture TRC is another trial (see its header), so compare TRC and C3D holding
    # the same data: the C3D written as TRC (6 decimals of mm).
    path = write_trc(tmp_path / "same.trc", c3d)
    trc = read_markers(path)
    assert trc.names == c3d.names and trc.rate == c3d.rate
    np.testing.assert_allclose(trc.positions, c3d.positions, atol=1e-9, equal_nan=True)


def test_cut_lab_c3d_raises(tmp_path):
    data = C3D.read_bytes()
    for n in (100, 5000, len(data) // 2, len(data) - 1000):
        path = tmp_path / f"cut_{n}.c3d"
        path.write_bytes(data[:n])
        with pytest.raises(MocapFormatError) as info:
            read_c3d(path)
        assert str(path) in str(info.value)


def test_lab_c3d_with_analog_offset_renamed_raises_instead_of_crashing(tmp_path):
    # ezc3d 1.7 segfaults on this file; the structure check must catch it first.
    data = bytearray(C3D.read_bytes())
    # the parameter entry: name length 6, a positive (parameter) group id, "OFFSET"
    header_end = 512 * (data[0] - 1 + data[512 * (data[0] - 1) + 2])
    hits = [
        i
        for i in range(512, header_end)
        if data[i : i + 6] == b"OFFSET" and data[i - 2] == 6 and data[i - 1] < 128
    ]
    assert len(hits) == 1
    data[hits[0] + 5] = ord("Z")  # ANALOG:OFFSET -> ANALOG:OFFSEZ
    path = tmp_path / "no_offset.c3d"
    path.write_bytes(bytes(data))
    with pytest.raises(MocapFormatError, match="ANALOG:OFFSET"):
        read_c3d(path)


def test_cut_lab_csv_raises(tmp_path):
    text = CSV.read_text()
    path = tmp_path / "cut.csv"
    path.write_text(text[: len(text) // 2])
    with pytest.raises(MocapFormatError, match="truncated or corrupted"):
        read_markers(path)

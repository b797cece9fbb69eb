"""Strict readers: a data row with a wrong field count, an empty line inside the data, a C3D
whose data start points into its own header or parameters are refused, naming the file and
the line or field; the untouched files still read."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from test_mocap_readers import _markers, _write_csv

from pcaimit.errors import MocapFormatError
from pcaimit.mocap import read_c3d, read_trc, read_vicon_csv, write_c3d, write_trc


def _insert_field(line: str, delimiter: str, at: int, value: str) -> str:
    parts = line.split(delimiter)
    return delimiter.join([*parts[:at], value, *parts[at:]])


@pytest.mark.parametrize("value", ["0.5", ""])
def test_trc_row_with_an_extra_field_is_refused(tmp_path, value):
    path = write_trc(tmp_path / "rec.trc", _markers())
    lines = path.read_text().splitlines()
    read_trc(path)  # the untouched file reads
    lines[10] = _insert_field(lines[10], "\t", 5, value)  # data row 5 (line 11)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(MocapFormatError, match=r"rec\.trc: line 11 .*expected 17: an extra field"):
        read_trc(path)


@pytest.mark.parametrize("value", ["12.5", ""])
def test_vicon_csv_row_with_an_extra_field_is_refused(tmp_path, value):
    path = _write_csv(tmp_path / "rec.csv", _markers())
    read_vicon_csv(path)
    lines = path.read_text().splitlines()
    lines[8] = _insert_field(lines[8], ",", 4, value)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(MocapFormatError, match=r"rec\.csv: line 9 has 18 fields, expected 17"):
        read_vicon_csv(path)


def test_vicon_csv_trailing_empty_fields_are_accepted(tmp_path):
    path = _write_csv(tmp_path / "rec.csv", _markers())
    plain = read_vicon_csv(path).positions
    lines = path.read_text().splitlines()
    padded = [line + ",," for line in lines]  # exporters pad every line to one width
    path.write_text("\n".join(padded) + "\n")
    np.testing.assert_array_equal(read_vicon_csv(path).positions, plain)


def test_vicon_csv_comma_only_line_inside_the_data_is_refused(tmp_path):
    path = _write_csv(tmp_path / "rec.csv", _markers())
    lines = path.read_text().splitlines()
    lines.insert(6, "," * 16)  # after the first data row
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(MocapFormatError, match=r"line 7 is empty inside the 'Trajectories' data"):
        read_vicon_csv(path)


def test_vicon_csv_empty_line_at_the_end_of_the_section_is_fine(tmp_path):
    m = _markers()
    path = _write_csv(tmp_path / "rec.csv", m)
    path.write_text(path.read_text() + ",,,\n\nModel Outputs\n100\n")
    assert read_vicon_csv(path).n_frames == m.n_frames


@pytest.mark.parametrize("block", [1, 2])
def test_c3d_data_start_inside_the_parameter_section_is_refused(tmp_path, block):
    path = write_c3d(tmp_path / "rec.c3d", _markers())
    data = bytearray(path.read_bytes())
    good = struct.unpack_from("<H", data, 16)[0]
    assert good > 2
    read_c3d(path)  # the untouched file reads
    struct.pack_into("<H", data, 16, block)
    path.write_bytes(bytes(data))
    with pytest.raises(MocapFormatError, match=rf"header word 9 puts the data at block {block}"):
        read_c3d(path)


def test_c3d_data_start_past_the_end_is_refused(tmp_path):
    path = write_c3d(tmp_path / "rec.c3d", _markers())
    data = bytearray(path.read_bytes())
    struct.pack_into("<H", data, 16, len(data) // 512 + 5)
    path.write_bytes(bytes(data))
    with pytest.raises(MocapFormatError, match="past the end of the file"):
        read_c3d(path)

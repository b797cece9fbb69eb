"""The data rows of TRC and Vicon CSV files through pandas: the same numbers as Python's
float() of every field, the same strict field counts, the same messages."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pcaimit.errors import MocapFormatError
from pcaimit.mocap._common import parse_float
from pcaimit.mocap.data_rows import parse_data_rows

PATH = Path("rec.trc")


def _reference(lines, columns, delimiter="\t"):
    return np.array(
        [[parse_float(line.split(delimiter)[c], PATH, "x") for c in columns] for line in lines]
    )


def test_the_numbers_are_those_of_float_bit_for_bit():
    rng = np.random.default_rng(5)
    values = rng.normal(0, 500, (300, 9)) * 10.0 ** rng.integers(-6, 6, (300, 9))
    values[rng.random(values.shape) < 0.05] = np.nan
    lines = [
        f"{i + 1}\t{i / 100}\t" + "\t".join("" if v != v else repr(float(v)) for v in row)
        for i, row in enumerate(values)
    ]
    columns = [0, *range(2, 11)]
    got = parse_data_rows(lines, range(6, 306), "\t", 11, columns, PATH, "what")
    want = _reference(lines, columns)
    assert got.shape == (300, 10)
    assert got.tobytes() == want.tobytes()
    assert np.isnan(got[:, 1:]).sum() == np.isnan(values).sum() > 0


@pytest.mark.parametrize("field", ["nan", "1_000", " 2.5 ", "inf"])
def test_fields_pandas_does_not_read_are_read_as_float_reads_them(field):
    lines = ["1\t0\t1.0\t2.0", f"2\t0\t{field}\t3.0"]
    got = parse_data_rows(lines, [6, 7], "\t", 4, [0, 2, 3], PATH, "")
    want = _reference(lines, [0, 2, 3])
    assert np.array_equal(got, want, equal_nan=True)


def test_a_field_that_is_no_number_names_the_line_and_column():
    lines = ["1,0,1.0,2.0", "2,0,abc,3.0"]
    with pytest.raises(MocapFormatError, match=r"rec.trc: line 9, column 3: 'abc' is not a number"):
        parse_data_rows(lines, [8, 9], ",", 4, [0, 2, 3], PATH, "")
    with pytest.raises(MocapFormatError, match=r"line 8, Frame#: 'x' is not a number"):
        parse_data_rows(["x,0,1,2"], [8], ",", 4, [0, 2, 3], PATH, "", names={0: "Frame#"})


def test_field_counts_are_strict():
    ok = ["1\t0\t1\t2", "2\t0\t3\t4\t\t"]  # trailing empty fields are allowed
    assert parse_data_rows(ok, [6, 7], "\t", 4, [0, 2, 3], PATH, "").shape == (2, 3)
    with pytest.raises(
        MocapFormatError, match=r"line 7 \(F, T, 2 values\) has 3 fields, expected 4"
    ):
        parse_data_rows(
            ["1\t0\t1\t2", "2\t0\t3"], [6, 7], "\t", 4, [0, 2, 3], PATH, "F, T, 2 values"
        )
    with pytest.raises(MocapFormatError, match=r"line 6 has 5 fields, expected 4: an extra field"):
        parse_data_rows(["1\t0\t1\t2\t9"], [6], "\t", 4, [0, 2, 3], PATH, "")

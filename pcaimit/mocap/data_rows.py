"""The data rows of the text capture formats (TRC, Vicon CSV), parsed by pandas' C reader.

Each reader hands over its data rows (blank ones already dropped) with their line numbers.
The field counts are checked first, row by row, as strictly as before (a short row, or a
non-empty field beyond the row's width, raises naming the line: it would shift every later
column onto the wrong marker); a count costs one :meth:`str.count`. Then
:func:`pandas.read_csv` converts the wanted columns at once. Empty fields are occluded
samples (NaN); nothing else counts as missing (``"NA"``, ``"null"`` are not numbers). If any
field is not a number for pandas, the rows are parsed field by field instead, which names
the line and column of a bad field and accepts exactly what the readers accepted before
(Python's :class:`float` of the stripped field). 6,000 frames x 50 markers:
``benchmarks/bench_readers.py``.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pcaimit.mocap._common import check_field_count, parse_float

__all__ = ["parse_data_rows"]


def _field_by_field(
    lines: Sequence[str],
    line_numbers: Sequence[int],
    delimiter: str,
    columns: Sequence[int],
    path: Path,
    names: Mapping[int, str],
) -> NDArray[np.float64]:
    rows = []
    for line_no, line in zip(line_numbers, lines, strict=True):
        parts = line.split(delimiter)
        rows.append(
            [
                parse_float(parts[c], path, f"line {line_no}, {names.get(c, f'column {c + 1}')}")
                for c in columns
            ]
        )
    return np.asarray(rows, dtype=np.float64).reshape(len(lines), len(columns))


def parse_data_rows(
    lines: Sequence[str],
    line_numbers: Sequence[int],
    delimiter: str,
    width: int,
    columns: Sequence[int],
    path: Path,
    what: str,
    names: Mapping[int, str] | None = None,
) -> NDArray[np.float64]:
    """The numbers of the data rows of a text capture file.

    Args:
        lines: the data rows, as text (no blank rows).
        line_numbers: their 1-based line numbers in the file (for the messages).
        delimiter: the field separator (``"\\t"`` or ``","``).
        width: the fields every row must have (empty fields beyond it are allowed).
        columns: the 0-based fields to read, ascending.
        path: the file (for the messages).
        what: what a row holds (for the messages), e.g. ``"Frame#, Time, 3 x 50 values"``;
            empty: the messages say only the line.
        names: how messages call some fields (``{0: "Frame#"}``); others are
            ``column <k + 1>``.

    Returns:
        shape ``(len(lines), len(columns))``; empty fields are NaN.

    Raises:
        MocapFormatError: a row with fewer than ``width`` fields or a non-empty field
            beyond it, a field that is not a number (each names the file and the line).
    """
    names = dict(names or {})
    counts = [line.count(delimiter) + 1 for line in lines]
    for line_no, line, n in zip(line_numbers, lines, counts, strict=True):
        if n != width:
            where = f"line {line_no} ({what})" if what else f"line {line_no}"
            check_field_count(line.split(delimiter), width, path, where)
    if not lines:
        return np.empty((0, len(columns)))
    import pandas as pd  # here: reading a C3D file need not load pandas

    try:
        frame = pd.read_csv(
            io.StringIO("\n".join(lines)),
            sep=delimiter,
            header=None,
            names=list(range(max(counts))),
            usecols=list(columns),
            dtype=np.float64,
            na_values=[""],
            keep_default_na=False,
            quoting=csv.QUOTE_NONE,
            skip_blank_lines=False,
            engine="c",
        )
    except ValueError:  # a field pandas cannot read as a number: find it, or accept it
        return _field_by_field(lines, line_numbers, delimiter, columns, path, names)
    values = frame.to_numpy(dtype=np.float64)
    if values.shape != (len(lines), len(columns)):  # pragma: no cover - defensive
        return _field_by_field(lines, line_numbers, delimiter, columns, path, names)
    return values

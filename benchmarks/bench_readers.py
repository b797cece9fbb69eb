"""TRC and Vicon CSV data rows: the per-field Python loop (before issue 14) against pandas'
C parser (now, :func:`pcaimit.mocap.data_rows.parse_data_rows`), on a recording of 6,000
frames x 50 markers (``--frames``, ``--markers``), 1 % of the samples occluded. Prints the
median of ``--repeats`` reads of the whole file (header, rows, checks, the MarkerSet) and
checks that both give the same positions bit for bit.

    python benchmarks/bench_readers.py [--frames 6000] [--markers 50] [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
import warnings
from pathlib import Path
from unittest import mock

import numpy as np

from pcaimit.mocap import _common, trc, vicon_csv
from pcaimit.mocap.marker_set import MarkerSet
from pcaimit.mocap.trc import read_trc, write_trc
from pcaimit.mocap.vicon_csv import read_vicon_csv


def python_rows(lines, line_numbers, delimiter, width, columns, path, what, names=None):
    """The rows as the readers parsed them before issue 14: split, check the field count,
    one ``parse_float`` per field."""
    rows = []
    for line_no, line in zip(line_numbers, lines, strict=True):
        parts = line.split(delimiter)
        where = f"line {line_no}"
        _common.check_field_count(parts, width, path, f"{where} ({what})")
        rows.append(
            [_common.parse_float(parts[k], path, f"{where}, column {k + 1}") for k in columns]
        )
    return np.asarray(rows, dtype=np.float64).reshape(len(rows), len(columns))


def vicon_text(markers: MarkerSet) -> str:
    n = markers.n_markers
    xyz = markers.positions * 1000.0
    out = [
        "Trajectories",
        f"{markers.rate:g}",
        ",," + ",".join(f"S:{name},," for name in markers.names),
        "Frame,Sub Frame," + ",".join("X,Y,Z" for _ in range(n)),
        ",," + ",".join("mm,mm,mm" for _ in range(n)),
    ]
    for i in range(markers.n_frames):
        values = ["" if np.isnan(v) else f"{v:.5f}" for v in xyz[i].ravel()]
        out.append(f"{i + 1},0," + ",".join(values))
    return "\n".join(out) + "\n"


def median_s(read, path: Path, repeats: int) -> tuple[float, np.ndarray]:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the pyomeca TRC is trimmed below its NumFrames
            result = read(path)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result.positions


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=6000)
    parser.add_argument("--markers", type=int, default=50)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    positions = rng.normal(0.0, 0.5, (args.frames, args.markers, 3))
    positions[rng.random(positions.shape[:2]) < 0.01] = np.nan
    markers = MarkerSet(tuple(f"M{k}" for k in range(args.markers)), positions, 100.0, Path("x"))
    print(f"{args.frames} frames x {args.markers} markers, median of {args.repeats} reads")
    print(f"{'format':<10} | {'Python loop [s]':>15} | {'pandas [s]':>10} | {'speed-up':>8} | same")
    print(f"{'-' * 10}-|-{'-' * 15}-|-{'-' * 10}-|-{'-' * 8}-|-----")
    with tempfile.TemporaryDirectory() as tmp:
        files = {"TRC": write_trc(Path(tmp) / "m.trc", markers)}
        files["Vicon CSV"] = Path(tmp) / "m.csv"
        files["Vicon CSV"].write_text(vicon_text(markers))
        readers = {"TRC": (read_trc, trc), "Vicon CSV": (read_vicon_csv, vicon_csv)}
        for name, path in files.items():
            read, module = readers[name]
            new, p_new = median_s(read, path, args.repeats)
            with mock.patch.object(module, "parse_data_rows", python_rows):
                old, p_old = median_s(read, path, args.repeats)
            same = p_new.tobytes() == p_old.tobytes()
            print(f"{name:<10} | {old:>15.3f} | {new:>10.3f} | {old / new:>7.1f}x | {same}")
    lab = os.environ.get("PCAIMIT_MOCAP_FIXTURES")
    if lab:
        for name, file in (("TRC", "markers.trc"), ("Vicon CSV", "markers.csv")):
            read, module = readers[name]
            new, p_new = median_s(read, Path(lab) / file, args.repeats)
            with mock.patch.object(module, "parse_data_rows", python_rows):
                old, p_old = median_s(read, Path(lab) / file, args.repeats)
            same = (
                np.array_equal(p_new, p_old, equal_nan=True) and p_new.tobytes() == p_old.tobytes()
            )
            print(
                f"{'lab ' + file:<10} | {old:>15.3f} | {new:>10.3f} | {old / new:>7.1f}x | {same}"
            )


if __name__ == "__main__":
    main()

"""The whole database file is covered: an edited manifest field, a manifest of the wrong
JSON type, an npy header that claims a huge or object array, a structured or re-signed
wrong-dtype array are refused before anything is built from them."""

from __future__ import annotations

import io
import json
import struct
import zipfile

import numpy as np
import pytest
from test_database import _rewrite, arm, database  # noqa: F401  (fixtures)

from pcaimit.database import MotionDatabase, storage
from pcaimit.errors import DatabaseFormatError


@pytest.fixture
def saved(tmp_path, database):  # noqa: F811
    return database.save(tmp_path / "database.npz")


def test_an_unsigned_edit_of_a_manifest_field_fails_the_manifest_checksum(saved):
    MotionDatabase.load(saved)  # the untouched file loads
    _rewrite(saved, change_manifest=lambda m: m.update(dt=m["dt"] * 2), sign=False)
    with pytest.raises(DatabaseFormatError) as info:
        MotionDatabase.load(saved)
    assert info.value.field == "manifest_sha256"
    assert str(info.value) == f"{saved}: the manifest fails its checksum (edited or corrupted)"


def test_swapped_regions_fail_the_checksum(saved):
    def swap(m):
        a, b = m["clusters"][0], m["clusters"][1]
        a["region"], b["region"] = b["region"], a["region"]

    _rewrite(saved, change_manifest=swap, sign=False)
    with pytest.raises(DatabaseFormatError, match="manifest fails its checksum"):
        MotionDatabase.load(saved)


@pytest.mark.parametrize("manifest", [[1, 2], "text", None, 3])
def test_a_manifest_that_is_not_an_object(saved, manifest):
    _rewrite(saved, change_manifest=lambda m: None, sign=False)
    with np.load(saved) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["__manifest__"] = np.frombuffer(json.dumps(manifest).encode(), dtype=np.uint8)
    np.savez(saved, **arrays)
    with pytest.raises(DatabaseFormatError, match="manifest is a JSON .*, not an object"):
        MotionDatabase.load(saved)


def test_an_arrays_table_that_is_not_a_table(saved):
    _rewrite(saved, change_manifest=lambda m: m.update(arrays="start"))
    with pytest.raises(DatabaseFormatError, match="no 'arrays' table of objects") as info:
        MotionDatabase.load(saved)
    assert info.value.field == "arrays"


def test_an_older_schema_is_refused_with_advice(saved):
    _rewrite(saved, change_manifest=lambda m: m.update(schema_version=1))
    with pytest.raises(DatabaseFormatError, match="export the database again"):
        MotionDatabase.load(saved)


def _npy_header(shape, descr="<f8") -> bytes:
    header = repr({"descr": descr, "fortran_order": False, "shape": shape}).encode()
    pad = 64 - (10 + len(header) + 1) % 64
    header += b" " * pad + b"\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header


def _replace_member(path, name, payload: bytes):
    with zipfile.ZipFile(path) as zf:
        members = {i.filename: zf.read(i.filename) for i in zf.infolist()}
    members[f"{name}.npy"] = payload
    with zipfile.ZipFile(path, "w") as zf:
        for n, data in members.items():
            zf.writestr(n, data)


def test_a_header_claiming_8_tib_is_refused_without_reading(saved):
    _replace_member(saved, "start", _npy_header((2**40,)))
    with pytest.raises(DatabaseFormatError, match=r"array 'start' has shape \[1099511627776\]"):
        MotionDatabase.load(saved)


@pytest.mark.parametrize("descr", ["|O", [("a", "<f8"), ("b", "<f8")], "<U4"])
def test_object_structured_and_text_arrays_are_refused(saved, descr):
    _replace_member(saved, "start", _npy_header((4,), descr) + b"\0" * 64)
    with pytest.raises(DatabaseFormatError, match="expected a plain numeric dtype") as info:
        MotionDatabase.load(saved)
    assert info.value.field == "start"


def test_a_resigned_array_of_the_wrong_shape_is_refused(saved):
    def reshape(arrays):
        key = next(k for k in arrays if k.endswith("/targets"))
        arrays[key] = np.zeros((3, 7))

    def resign(m):
        key = next(k for k in m["arrays"] if k.endswith("/targets"))
        m["arrays"][key] = {
            "shape": [3, 7],
            "dtype": "float64",
            "sha256": storage._digest(np.zeros((3, 7))),
        }

    _rewrite(saved, change_arrays=reshape, change_manifest=resign)
    with pytest.raises(
        DatabaseFormatError, match=r"/targets' has shape \[3, 7\], expected \[\d+, 4\]"
    ):
        MotionDatabase.load(saved)


def _first_two(m):
    return m["clusters"][0], m["clusters"][1]


_SUFFIXES = ("mean", "components", "explained_variance_ratio", "targets")


def _swap_names(table, a: str, b: str) -> None:
    for suffix in _SUFFIXES:
        x, y = f"{a}/{suffix}", f"{b}/{suffix}"
        table[x], table[y] = table[y], table[x]


def test_resigned_swapped_regions_are_found_by_their_targets(saved):
    """A forger moves region 0's cluster to region 1 and back the other way: names, table
    and checksums all consistent, only the data now sit in the wrong regions."""

    def swap(m):
        a, b = _first_two(m)
        a["n_members"], b["n_members"] = b["n_members"], a["n_members"]
        _swap_names(m["arrays"], a["key"], b["key"])

    def swap_arrays(arrays):
        keys = sorted({k.split("/")[0] for k in arrays if k.startswith("region")})
        _swap_names(arrays, keys[0], keys[1])

    _rewrite(saved, change_arrays=swap_arrays, change_manifest=swap)
    with pytest.raises(DatabaseFormatError, match="lies outside the region") as info:
        MotionDatabase.load(saved)
    assert info.value.field.endswith("/targets")


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        (
            lambda m: m["clusters"][0].update(region=999),
            "clusters[0].region",
            "outside the workspace",
        ),
        (
            lambda m: m["clusters"][1].update(region=m["clusters"][0]["region"]),
            "clusters[1].region",
            "appears twice",
        ),
        (
            lambda m: m["clusters"][0].update(key="region042"),
            "clusters[0].key",
            "does not name region",
        ),
        (
            lambda m: m["clusters"][0].update(region="0"),
            "clusters[0].region",
            "expected an integer",
        ),
        (lambda m: m.update(n_steps=m["n_steps"] + 1), "region000/mean", "expected"),
        (lambda m: m.update(dt=-0.02), "dt", "expected a positive number"),
        (lambda m: m.update(clusters={}), "clusters", "no list of clusters"),
    ],
)
def test_resigned_inconsistent_tables_are_refused(saved, change, field, words):
    _rewrite(saved, change_manifest=change)
    with pytest.raises(DatabaseFormatError, match=words) as info:
        MotionDatabase.load(saved)
    assert info.value.field == field


def test_members_that_are_not_arrays(saved):
    _replace_member(saved, "notes.txt", b"hello")  # ends in .txt.npy: a garbage header
    with pytest.raises(DatabaseFormatError, match="no valid .npy header"):
        MotionDatabase.load(saved)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("readme.txt", "x")
    saved.write_bytes(buf.getvalue())
    with pytest.raises(DatabaseFormatError, match="unexpected member 'readme.txt'"):
        MotionDatabase.load(saved)

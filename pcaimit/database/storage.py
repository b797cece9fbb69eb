"""On-disk format of the motion database: ``.npz`` (no pickle) plus a JSON manifest.

The ``.npz`` holds the arrays and, as the uint8 array ``__manifest__``, the manifest: schema
version, robot, workspace, configuration, and for every array its shape, dtype and SHA-256
of its bytes. A copy of the manifest is written beside it (``database.json``) for people and
experiment trackers. :func:`read_npz` rejects a truncated file, a tampered array, a missing
or extra array and a newer schema with :class:`DatabaseFormatError`. Writes are atomic:
temporary file in the same folder, ``fsync``, ``os.replace``.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from pcaimit.atomic_write import atomic_write_bytes, write_atomic
from pcaimit.errors import DatabaseFormatError

__all__ = ["SCHEMA_VERSION", "StoredArrays", "atomic_write_bytes", "read_npz", "write_npz"]

#: Version of the layout written by :func:`write_npz`; readers refuse newer ones.
SCHEMA_VERSION = 1
_MANIFEST_KEY = "__manifest__"


def _digest(arr: NDArray[Any]) -> str:
    return hashlib.sha256(np.ascontiguousarray(arr).tobytes()).hexdigest()


def write_npz(
    path: Path, arrays: dict[str, NDArray[Any]], manifest: dict[str, Any]
) -> dict[str, Any]:
    """Write arrays and manifest atomically; returns the manifest as written.

    Args:
        path: the ``.npz`` file; the manifest copy goes to ``path.with_suffix(".json")``.
        arrays: name -> array (numeric dtypes only).
        manifest: metadata; ``schema_version`` and ``arrays`` are filled in here.
    """
    full = dict(manifest)
    full["schema_version"] = SCHEMA_VERSION
    full["arrays"] = {
        name: {"shape": list(a.shape), "dtype": str(a.dtype), "sha256": _digest(a)}
        for name, a in sorted(arrays.items())
    }
    text = json.dumps(full, indent=2, sort_keys=True)
    payload = dict(arrays)
    payload[_MANIFEST_KEY] = np.frombuffer(text.encode(), dtype=np.uint8)
    write_atomic(path, lambda fh: np.savez(fh, **payload))  # type: ignore[arg-type]
    atomic_write_bytes(path.with_suffix(".json"), (text + "\n").encode())
    return full


class StoredArrays(NamedTuple):
    """The verified content of a database file.

    Attributes:
        arrays: name -> array, every array listed in the manifest (checksums verified).
        manifest: the parsed JSON manifest (schema version, array table, metadata).
    """

    arrays: dict[str, NDArray[Any]]
    manifest: dict[str, Any]


def read_npz(path: Path) -> StoredArrays:
    """Read and verify a database file.

    Returns:
        ``StoredArrays(arrays, manifest)``.

    Raises:
        DatabaseFormatError: the file is missing, truncated, not an npz, has no or a
            malformed manifest, a newer or unknown schema, or an array whose shape, dtype
            or checksum differs from the manifest (each message names the file and what).
    """
    if not path.is_file():
        raise DatabaseFormatError(path, None, "no such database file")
    try:
        with np.load(path, allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise DatabaseFormatError(
            path, None, f"not a readable .npz database (truncated or corrupted: {exc})"
        ) from None
    raw = arrays.pop(_MANIFEST_KEY, None)
    if raw is None:
        raise DatabaseFormatError(
            path, _MANIFEST_KEY, f"no manifest ({_MANIFEST_KEY!r} array missing)"
        )
    try:
        manifest = json.loads(raw.tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DatabaseFormatError(
            path, _MANIFEST_KEY, f"manifest is not valid JSON ({exc})"
        ) from None
    version = manifest.get("schema_version")
    if not isinstance(version, int):
        raise DatabaseFormatError(path, "schema_version", "manifest has no integer schema_version")
    if version > SCHEMA_VERSION:
        raise DatabaseFormatError(
            path,
            "schema_version",
            f"schema version {version} is newer than this pcaimit reads ({SCHEMA_VERSION}); "
            "upgrade pcaimit",
        )
    if version < 1:
        raise DatabaseFormatError(path, "schema_version", f"unknown schema version {version}")
    listed = manifest.get("arrays")
    if not isinstance(listed, dict):
        raise DatabaseFormatError(path, "arrays", "manifest has no 'arrays' table")
    missing = sorted(set(listed) - set(arrays))
    extra = sorted(set(arrays) - set(listed))
    if missing or extra:
        raise DatabaseFormatError(
            path,
            (missing + extra)[0],
            f"arrays do not match the manifest (missing: {missing or 'none'}, "
            f"not listed: {extra or 'none'})",
        )
    for name, meta in listed.items():
        a = arrays[name]
        if list(a.shape) != meta.get("shape") or str(a.dtype) != meta.get("dtype"):
            raise DatabaseFormatError(
                path,
                name,
                f"array {name!r} has shape {list(a.shape)} dtype {a.dtype}, manifest "
                f"says {meta.get('shape')} {meta.get('dtype')}",
            )
        if _digest(a) != meta.get("sha256"):
            raise DatabaseFormatError(path, name, f"array {name!r} fails its checksum (tampered?)")
    return StoredArrays(arrays, manifest)

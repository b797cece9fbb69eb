"""On-disk format of the motion database: ``.npz`` (no pickle) plus a JSON manifest.

The ``.npz`` holds the arrays and, as the uint8 array ``__manifest__``, the manifest: schema
version, robot, workspace, configuration, for every array its shape, dtype and SHA-256 of
its bytes, and the SHA-256 of the manifest itself (``manifest_sha256``, over its canonical
JSON without that field), so an edit of any field (``dt``, a region) is detected like an
edit of an array. A copy of the manifest is written beside it (``database.json``) for
people and experiment trackers.

:func:`read_npz` checks in this order, raising :class:`DatabaseFormatError` naming the file
and the field: the zip container; the manifest (size, JSON object, schema, checksum); then
the ``.npy`` header of every member against the manifest (shape, a plain numeric dtype, no
object or structured arrays) *before* any array is read, so a header that claims a huge
array costs nothing; last the arrays' checksums. Writes are atomic: temporary file in the
same folder, ``fsync``, ``os.replace``.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.lib import format as npy_format
from numpy.typing import NDArray

from pcaimit.atomic_write import atomic_write_bytes, write_atomic
from pcaimit.errors import DatabaseFormatError

__all__ = [
    "SCHEMA_VERSION",
    "StoredArrays",
    "atomic_write_bytes",
    "manifest_digest",
    "read_npz",
    "sign_manifest",
    "write_npz",
]

#: Version of the layout written by :func:`write_npz`; readers refuse newer ones. Version 2
#: adds the manifest's own checksum; version 1 files (without it) are refused.
SCHEMA_VERSION = 2
_MANIFEST_KEY = "__manifest__"
_CHECKSUM_KEY = "manifest_sha256"
#: Largest manifest read, [bytes] (a real one is a few kB per region).
MAX_MANIFEST_BYTES = 16 * 2**20
#: dtype kinds an array may have: bool, signed and unsigned integers, floats.
_NUMERIC_KINDS = "biuf"


def manifest_digest(manifest: dict[str, Any]) -> str:
    """SHA-256 (hex) of the canonical JSON (sorted keys, compact) of ``manifest`` without its
    ``manifest_sha256`` field."""
    body = {k: v for k, v in manifest.items() if k != _CHECKSUM_KEY}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


def sign_manifest(manifest: dict[str, Any]) -> dict[str, Any]:
    """A copy of ``manifest`` with its ``manifest_sha256`` field set."""
    return {**manifest, _CHECKSUM_KEY: manifest_digest(manifest)}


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
    full = sign_manifest(full)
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


def _headers(zf: zipfile.ZipFile, path: Path) -> dict[str, tuple[tuple[int, ...], np.dtype[Any]]]:
    """Shape and dtype of every ``.npy`` member, from its header only (no data read)."""
    out = {}
    for info in zf.infolist():
        if not info.filename.endswith(".npy"):
            raise DatabaseFormatError(path, info.filename, f"unexpected member {info.filename!r}")
        name = info.filename[: -len(".npy")]
        with zf.open(info) as fh:
            try:
                version = npy_format.read_magic(fh)
                if version == (1, 0):
                    shape, _, dtype = npy_format.read_array_header_1_0(fh)
                else:
                    shape, _, dtype = npy_format.read_array_header_2_0(fh)
            except (ValueError, EOFError, OSError) as exc:
                raise DatabaseFormatError(
                    path, name, f"array {name!r} has no valid .npy header ({exc})"
                ) from None
        if dtype.hasobject or dtype.fields is not None or dtype.kind not in _NUMERIC_KINDS:
            raise DatabaseFormatError(
                path, name, f"array {name!r} has dtype {dtype}; expected a plain numeric dtype"
            )
        out[name] = (tuple(int(n) for n in shape), dtype)
    return out


def _manifest(zf: zipfile.ZipFile, path: Path, shape: tuple[int, ...], dtype: Any) -> Any:
    if dtype != np.uint8 or len(shape) != 1 or shape[0] > MAX_MANIFEST_BYTES:
        raise DatabaseFormatError(
            path,
            _MANIFEST_KEY,
            f"manifest must be a uint8 array of at most {MAX_MANIFEST_BYTES} bytes, got "
            f"{dtype} of shape {list(shape)}",
        )
    with zf.open(f"{_MANIFEST_KEY}.npy") as fh:
        raw = np.lib.format.read_array(fh, allow_pickle=False)
    try:
        return json.loads(raw.tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DatabaseFormatError(
            path, _MANIFEST_KEY, f"manifest is not valid JSON ({exc})"
        ) from None


def _check_manifest(manifest: Any, path: Path) -> dict[str, dict[str, Any]]:
    """Schema, checksum and array table of a parsed manifest; returns the table."""
    if not isinstance(manifest, dict):
        raise DatabaseFormatError(
            path, _MANIFEST_KEY, f"manifest is a JSON {type(manifest).__name__}, not an object"
        )
    version = manifest.get("schema_version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise DatabaseFormatError(path, "schema_version", "manifest has no integer schema_version")
    if version > SCHEMA_VERSION:
        raise DatabaseFormatError(
            path,
            "schema_version",
            f"schema version {version} is newer than this pcaimit reads ({SCHEMA_VERSION}); "
            "upgrade pcaimit",
        )
    if version < SCHEMA_VERSION:
        raise DatabaseFormatError(
            path,
            "schema_version",
            f"schema version {version} (an older pcaimit, manifest not checksummed); export "
            "the database again with this version",
        )
    if manifest.get(_CHECKSUM_KEY) != manifest_digest(manifest):
        raise DatabaseFormatError(
            path, _CHECKSUM_KEY, "the manifest fails its checksum (edited or corrupted)"
        )
    listed = manifest.get("arrays")
    if not isinstance(listed, dict) or not all(isinstance(m, dict) for m in listed.values()):
        raise DatabaseFormatError(path, "arrays", "manifest has no 'arrays' table of objects")
    return listed


def read_npz(path: Path) -> StoredArrays:
    """Read and verify a database file (the checks and their order: module docstring).

    Returns:
        ``StoredArrays(arrays, manifest)``.

    Raises:
        DatabaseFormatError: the file is missing, truncated, not an npz, has no or a
            malformed manifest, a newer, older or unknown schema, a manifest or array that
            fails its checksum, or an array whose header disagrees with the manifest (each
            message names the file and the field).
    """
    if not path.is_file():
        raise DatabaseFormatError(path, None, "no such database file")
    try:
        with zipfile.ZipFile(path) as zf:
            headers = _headers(zf, path)
            if _MANIFEST_KEY not in headers:
                raise DatabaseFormatError(
                    path, _MANIFEST_KEY, f"no manifest ({_MANIFEST_KEY!r} array missing)"
                )
            manifest = _manifest(zf, path, *headers.pop(_MANIFEST_KEY))
            listed = _check_manifest(manifest, path)
            missing = sorted(set(listed) - set(headers))
            extra = sorted(set(headers) - set(listed))
            if missing or extra:
                raise DatabaseFormatError(
                    path,
                    (missing + extra)[0],
                    f"arrays do not match the manifest (missing: {missing or 'none'}, "
                    f"not listed: {extra or 'none'})",
                )
            for name, meta in listed.items():
                shape, dtype = headers[name]
                if list(shape) != meta.get("shape") or str(dtype) != meta.get("dtype"):
                    raise DatabaseFormatError(
                        path,
                        name,
                        f"array {name!r} has shape {list(shape)} dtype {dtype}, manifest "
                        f"says {meta.get('shape')} {meta.get('dtype')}",
                    )
            arrays = {}
            for name in listed:
                with zf.open(f"{name}.npy") as fh:
                    arrays[name] = np.lib.format.read_array(fh, allow_pickle=False)
    except DatabaseFormatError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise DatabaseFormatError(
            path, None, f"not a readable .npz database (truncated or corrupted: {exc})"
        ) from None
    for name, meta in listed.items():
        if _digest(arrays[name]) != meta.get("sha256"):
            raise DatabaseFormatError(path, name, f"array {name!r} fails its checksum (tampered?)")
    return StoredArrays(arrays, manifest)

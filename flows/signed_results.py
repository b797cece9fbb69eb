"""The result store of the pipeline: signed records of the project's own types, no pickle.

Prefect keeps a cached task result as a *record* file in the result store (a JSON document
whose metadata names the serializer of its payload) and, when it reads one, trusts that
name: a planted record naming the pickle serializer would run code on the next cached run,
whatever serializer the task was given. Here the tasks get

- :class:`~pcaimit_flows.result_serializer.ProjectSerializer`: the payload is a JSON document of
  the project's own types (arrays, frozen dataclasses, configs, typed results), decoded
  without pickle;
- :class:`SignedFileSystem` as their result storage: every record file is
  ``PCAIMIT-RESULT 1\\n<HMAC-SHA256 hex>\\n<Prefect's record>``; the HMAC covers the
  record's name in the store (so a record cannot be moved to another cache key) and its
  bytes, under a key kept *outside* the store. A file is handed to Prefect only if its
  HMAC verifies and its metadata names the ``pcaimit`` serializer; anything else (a
  planted pickle, an edited record, a record of an older version) is refused with
  :class:`~pcaimit.errors.ResultRecordError` before Prefect parses it. Prefect treats a
  refused cache entry as missing: the task is computed again and its record rewritten;
  a warning naming the file goes to the run's log.

The key (:func:`result_key`) is 32 random bytes, hex, in the file named by
``PCAIMIT_RESULT_KEY_FILE``, by default ``$XDG_CONFIG_HOME/pcaimit/result-store.key``
(``~/.config/pcaimit/result-store.key``), created on first use with mode 0600. Every
process that reads or writes the store needs the same key: the worker processes of a run
on this machine (threads, processes, a local Dask cluster) find it in the same place; the
workers of a Dask cluster on other machines need a copy (same path in each worker's home,
or ``PCAIMIT_RESULT_KEY_FILE`` set in the workers' environment). Whoever can read the key
can forge records, so keep it off the shared store.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import logging
import os
import secrets
import time
from functools import lru_cache
from pathlib import Path
from typing import Any

from prefect._internal.compatibility.async_dispatch import async_dispatch
from prefect.filesystems import LocalFileSystem
from pydantic import Field

from pcaimit.atomic_write import atomic_write_bytes
from pcaimit.errors import ResultRecordError

from .result_serializer import ProjectSerializer

__all__ = [
    "KEY_FILE_ENV",
    "MAGIC",
    "SignedFileSystem",
    "block_name",
    "key_file",
    "result_key",
    "sign_record",
    "store_options",
    "verify_record",
]

#: Environment variable naming the key file.
KEY_FILE_ENV = "PCAIMIT_RESULT_KEY_FILE"

#: First line of every record file.
MAGIC = b"PCAIMIT-RESULT 1\n"

_LOG = logging.getLogger("pcaimit_flows.signed_results")


def key_file() -> Path:
    """``$PCAIMIT_RESULT_KEY_FILE``, else ``$XDG_CONFIG_HOME/pcaimit/result-store.key``
    (``~/.config/pcaimit/result-store.key``)."""
    env = os.environ.get(KEY_FILE_ENV)
    if env:
        return Path(env).expanduser()
    config = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(config) / "pcaimit" / "result-store.key"


@lru_cache(maxsize=8)
def _read_key(path: str) -> bytes:
    p = Path(path)
    if not p.exists():
        p.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        try:
            fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:  # another process made it first
            pass
        else:
            with os.fdopen(fd, "w", encoding="ascii") as fh:
                fh.write(secrets.token_hex(32) + "\n")
    try:
        text = p.read_text(encoding="ascii").strip()
        key = bytes.fromhex(text)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ResultRecordError(
            p, None, f"result-store key: not readable as hex ({exc}); set {KEY_FILE_ENV}"
        ) from None
    if len(key) < 16:
        raise ResultRecordError(p, None, f"result-store key: {len(key)} bytes, need >= 16")
    return key


def result_key(path: Path | None = None) -> bytes:
    """The HMAC key of the result store (see the module docstring), created if missing.

    Raises:
        ResultRecordError: the key file is unreadable, not hex or shorter than 16 bytes.
    """
    return _read_key(str((path or key_file()).resolve()))


def _mac(key: bytes, name: str, record: bytes) -> str:
    msg = MAGIC + name.encode("utf-8") + b"\0" + record
    return hmac.new(key, msg, hashlib.sha256).hexdigest()


def sign_record(record: bytes, name: str, key: bytes) -> bytes:
    """The file content of Prefect's ``record`` stored as ``name`` (path in the store)."""
    return MAGIC + _mac(key, name, record).encode("ascii") + b"\n" + record


def verify_record(content: bytes, name: str, key: bytes, path: Path) -> bytes:
    """Prefect's record inside a file written by :func:`sign_record`, checked.

    Raises:
        ResultRecordError: no signature line (a plain Prefect record, a planted pickle),
            a wrong HMAC (edited, moved or forged), or a record whose metadata names
            another serializer than ``pcaimit``.
    """
    if not content.startswith(MAGIC):
        raise ResultRecordError(path, "signature", "not a signed pcaimit result record")
    head, sep, record = content[len(MAGIC) :].partition(b"\n")
    if not sep or len(head) != 64:
        raise ResultRecordError(path, "signature", "malformed signature line")
    if not hmac.compare_digest(head, _mac(key, name, record).encode("ascii")):
        raise ResultRecordError(
            path, "signature", "HMAC does not match (edited, moved, or signed with another key)"
        )
    try:
        doc = json.loads(record)
        serializer = doc["metadata"]["serializer"]["type"]
    except (UnicodeDecodeError, ValueError, KeyError, TypeError):
        raise ResultRecordError(path, "metadata", "not a Prefect result record") from None
    if serializer != ProjectSerializer().type:
        raise ResultRecordError(
            path, "metadata.serializer", f"serializer {serializer!r}; only 'pcaimit' is read"
        )
    return record


class SignedFileSystem(LocalFileSystem):
    """A local folder of signed result records (the module docstring): Prefect storage
    that refuses, before Prefect parses them, records not signed with the result key or
    not written by :class:`~pcaimit_flows.result_serializer.ProjectSerializer`.

    Attributes:
        basepath: the store folder.
        key_path: the key file; ``None``: :func:`key_file` in the process that reads or
            writes (so that each Dask worker uses its own configuration).
    """

    _block_type_name = "pcaimit signed results"

    key_path: str | None = Field(default=None, description="HMAC key file of the store.")

    def _name(self, path: Path) -> str:
        return path.relative_to(self._resolve_path("")).as_posix()

    def _key(self) -> bytes:
        return result_key(None if self.key_path is None else Path(self.key_path))

    def _verified(self, path: Path, content: bytes) -> bytes:
        try:
            return verify_record(content, self._name(path), self._key(), path)
        except ResultRecordError as exc:
            _LOG.warning("refused cached result %s (the task runs again)", exc)
            raise

    def _signed(self, path: Path, content: bytes) -> Path:
        if path.exists() and not path.is_file():
            raise ValueError(f"Path {path} already exists and is not a file.")
        path.parent.mkdir(parents=True, exist_ok=True)
        return atomic_write_bytes(path, sign_record(content, self._name(path), self._key()))

    def _read(self, path: str) -> bytes:
        resolved = self._resolve_path(path)
        if not resolved.is_file():
            raise ValueError(f"Path {resolved} does not exist or is not a file.")
        return self._verified(resolved, resolved.read_bytes())

    async def aread_path(self, path: str) -> bytes:
        """The verified record ``path`` (see :func:`verify_record`)."""
        return self._read(path)

    @async_dispatch(aread_path)
    def read_path(self, path: str) -> bytes:  # type: ignore[override]
        """The verified record ``path`` (see :func:`verify_record`)."""
        return self._read(path)

    async def awrite_path(self, path: str, content: bytes) -> str:
        """Write Prefect's record ``content`` signed, atomically."""
        return str(self._signed(self._resolve_path(path), content))

    @async_dispatch(awrite_path)
    def write_path(self, path: str, content: bytes) -> str:  # type: ignore[override]
        """Write Prefect's record ``content`` signed, atomically."""
        return str(self._signed(self._resolve_path(path), content))


def _save(storage: SignedFileSystem, name: str, attempts: int = 8) -> None:
    """Save ``storage`` as ``name``; two runs starting together on one Prefect database
    race to register the block type and the document, the loser tries again."""
    from prefect.exceptions import ObjectAlreadyExists

    for attempt in range(attempts):
        try:
            storage.save(name, overwrite=True, _sync=True)  # type: ignore[call-arg]
            return
        except ObjectAlreadyExists:
            if attempt == attempts - 1:
                raise
            time.sleep(0.05 * (attempt + 1))


def block_name(store: Path) -> str:
    """Name of the saved storage block of ``store``: ``pcaimit-results-<12 hex digits>``
    (a hash of its absolute path)."""
    digest = hashlib.sha256(str(Path(store).resolve()).encode()).hexdigest()[:12]
    return f"pcaimit-results-{digest}"


def store_options(store: Path, key_path: Path | None = None) -> dict[str, Any]:
    """Task options that keep results in ``store`` as signed records of the project's own
    types: ``result_storage`` and ``result_serializer``.

    Prefect takes only storage blocks saved to its API as a task's result storage, so the
    block is saved (as :func:`block_name`, its folder and key file path; never the key);
    needs the Prefect API (call it inside the flow). A state whose result Prefect fetches
    later by the block's id then reads through the same signed storage.
    """
    storage = SignedFileSystem(
        basepath=str(Path(store).resolve()),
        key_path=None if key_path is None else str(key_path),
    )
    return {
        "result_storage": _saved(storage, block_name(store)),
        "result_serializer": ProjectSerializer(),
    }


def _saved(storage: SignedFileSystem, name: str) -> SignedFileSystem:
    """The block ``name`` as saved: the one already in the API when it has the same folder
    and key file (one read, 0.14 s against 0.43 s for a save, measured on a kept server),
    else ``storage`` saved now (a first run, a moved key file, a changed block schema)."""
    try:
        found = SignedFileSystem.load(name, _sync=True)  # type: ignore[call-arg]
    except Exception:  # not there, or not readable as this version's block: save anew
        found = None
    if (
        isinstance(found, SignedFileSystem)
        and found.basepath == storage.basepath
        and found.key_path == storage.key_path
    ):
        return found
    _save(storage, name)
    return storage

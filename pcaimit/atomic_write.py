"""Atomic file writes: a reader sees the old file or the new one, never half of one.

Every file pcaimit writes (databases, manifests, figures, tables) goes through
:func:`write_atomic` (or :func:`write_atomic_path` for writers that need a file name): a
temporary file in the same folder, ``fsync``, then ``os.replace``;
on any error the temporary file is removed and the old file is left as it was. A set of
files that belong together (the outputs of a run) is written into a staging folder and
moved into place only when all of it was written (:func:`staged_directory`).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from pcaimit.errors import OutputError

__all__ = [
    "atomic_write_bytes",
    "check_writable_folder",
    "current_umask",
    "staged_directory",
    "write_atomic",
    "write_atomic_path",
]


_UMASK_LOCK = threading.Lock()


def current_umask() -> int:
    """The process's file-mode creation mask (read without changing it where the system
    tells, else set and restored under a lock)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except OSError:  # pragma: no cover - not Linux
        pass
    with _UMASK_LOCK:  # pragma: no cover - not Linux
        mask = os.umask(0o022)
        os.umask(mask)
    return mask  # pragma: no cover


def write_atomic_path(path: Path, write: Callable[[Path], object]) -> Path:
    """Write ``path`` by calling ``write(temporary_path)``, then rename it into place.

    For writers that take a file name rather than a file object (e.g. Rerun's
    ``RecordingStream.save``). The temporary file is in the same folder, flushed to disk
    before the rename, and removed on any error.

    Args:
        path: the destination (its folder is created if needed).
        write: writes the whole content to the path it is given.

    Returns:
        ``path``.
    """
    path = Path(path)
    if path.is_dir():
        raise OutputError(path, "is a folder; expected a file name")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise OutputError(path, f"cannot write here ({exc.strerror or exc})") from None
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        # mkstemp creates the file 0600; give it the mode a plain open() would have
        os.chmod(tmp, 0o666 & ~current_umask())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def write_atomic(path: Path, write: Callable[[IO[bytes]], object]) -> Path:
    """Write ``path`` by calling ``write(file)`` on a temporary file, then rename it.

    Args:
        path: the destination (its folder is created if needed).
        write: writes the whole content to the binary file object it is given.

    Returns:
        ``path``.
    """

    def to_path(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            write(fh)

    return write_atomic_path(path, to_path)


def atomic_write_bytes(path: Path, data: bytes) -> Path:
    """:func:`write_atomic` of a byte string."""
    return write_atomic(path, lambda fh: fh.write(data))


def check_writable_folder(folder: Path) -> Path:
    """Check, before any work whose results go there, that ``folder`` can receive files.

    Nothing is created: an existing folder, or else its nearest existing parent (where
    the folder would be made), must take a file (a temporary one, removed at once).

    Returns:
        ``folder``.

    Raises:
        OutputError: a file stands where the folder or one of its parents should be, or
            the place is not writable (permissions, a read-only file system).
    """
    folder = Path(folder)
    probe = folder
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise OutputError(folder, f"cannot hold outputs: {probe} is a file, not a folder")
    try:
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as exc:
        raise OutputError(folder, f"cannot write outputs here ({exc.strerror or exc})") from None
    return folder


@contextmanager
def staged_directory(target: Path) -> Iterator[Path]:
    """A staging folder whose files are moved into ``target`` only if the block completes.

    The staging folder is a hidden sibling of ``target`` (same file system, so every move is
    an ``os.replace``). On an error or an interrupt nothing of it reaches ``target`` and the
    staging folder is removed; files of ``target`` that the block did not write are kept.

    Yields:
        the staging folder, to write the outputs into.
    """
    target = Path(target)
    check_writable_folder(target.parent)
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.partial-", dir=target.parent))
    try:
        yield staging
        target.mkdir(parents=True, exist_ok=True)
        for path in sorted(staging.iterdir()):
            os.replace(path, target / path.name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)

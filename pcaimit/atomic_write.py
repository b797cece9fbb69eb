"""Atomic file writes: a reader sees the old file or the new one, never half of one.

Every file pcaimit writes (databases, manifests, figures, tables) goes through
:func:`write_atomic`: a temporary file in the same folder, ``fsync``, then ``os.replace``;
on any error the temporary file is removed and the old file is left as it was.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO

__all__ = ["atomic_write_bytes", "write_atomic"]


def write_atomic(path: Path, write: Callable[[IO[bytes]], object]) -> Path:
    """Write ``path`` by calling ``write(file)`` on a temporary file, then rename it.

    Args:
        path: the destination (its folder is created if needed).
        write: writes the whole content to the binary file object it is given.

    Returns:
        ``path``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_bytes(path: Path, data: bytes) -> Path:
    """:func:`write_atomic` of a byte string."""
    return write_atomic(path, lambda fh: fh.write(data))

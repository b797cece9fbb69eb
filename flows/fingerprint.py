"""Content fingerprints of task inputs, and the code version: the cache keys of the pipeline.

Prefect's default input hashing pickles the arguments, so the memory layout of an array,
its write flag or a float's history change the key (ECOSYSTEM.md). Here every input is
reduced to the bytes that define it: arrays by dtype, shape and C-order data, files by
their absolute path and their content, dataclasses field by field, the arm by its
Pinocchio model. The code version hashes the source of ``pcaimit/`` and of the task bodies (plus
``pcaimit.__version__``), so a change of the code that computes results invalidates the
cached ones.
"""

from __future__ import annotations

import dataclasses
import hashlib
import pickle
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

import pcaimit
from pcaimit.robot import Arm

__all__ = ["code_version", "file_digest", "fingerprint"]

_PCAIMIT = Path(pcaimit.__file__).resolve().parent
_FLOWS = Path(__file__).resolve().parent


@lru_cache(maxsize=1)
def code_version() -> str:
    """``"<pcaimit version>+<12 hex digits>"``: the version and a hash of the sources that
    produce cached results (``pcaimit/**/*.py``, ``flows/pipeline.py``,
    ``flows/fingerprint.py``; relative path, then content)."""
    h = hashlib.sha256()
    files = [*sorted(_PCAIMIT.rglob("*.py")), _FLOWS / "pipeline.py", _FLOWS / "fingerprint.py"]
    for path in files:
        rel = path.relative_to(_PCAIMIT.parent).as_posix()
        h.update(f"{rel}\0".encode())
        h.update(path.read_bytes())
        h.update(b"\0")
    return f"{pcaimit.__version__}+{h.hexdigest()[:12]}"


def file_digest(path: Path) -> str:
    """SHA-256 of a file's content (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _feed(h: Any, obj: Any) -> None:
    """Update hash ``h`` with a type-tagged, layout-independent encoding of ``obj``."""
    if obj is None or isinstance(obj, bool | int | str):
        h.update(f"{type(obj).__name__}:{obj!r}\0".encode())
    elif isinstance(obj, float):
        h.update(f"float:{obj.hex()}\0".encode())
    elif isinstance(obj, np.generic):
        _feed(h, obj.item())
    elif isinstance(obj, np.ndarray):
        arr = np.ascontiguousarray(obj)
        if arr.dtype == object:
            raise TypeError("fingerprint: object arrays are not supported")
        h.update(f"ndarray:{arr.dtype.str}:{arr.shape}\0".encode())
        h.update(arr.tobytes())
    elif isinstance(obj, Path):
        p = obj.resolve()
        h.update(f"path:{p.as_posix()}\0".encode())
        if p.is_file():
            h.update(f"sha256:{file_digest(p)}\0".encode())
    elif isinstance(obj, Arm):
        model, frame_ids, rest, name = obj.__reduce__()[1]
        h.update(b"arm\0")
        h.update(hashlib.sha256(pickle.dumps(model)).digest())
        _feed(h, dict(frame_ids))
        _feed(h, np.asarray(rest))
        _feed(h, name)
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        h.update(f"dataclass:{type(obj).__module__}.{type(obj).__qualname__}\0".encode())
        for f in dataclasses.fields(obj):
            h.update(f"{f.name}=".encode())
            _feed(h, getattr(obj, f.name))
    elif isinstance(obj, Mapping):
        h.update(f"mapping:{len(obj)}\0".encode())
        for key in sorted(obj, key=repr):
            _feed(h, key)
            _feed(h, obj[key])
    elif isinstance(obj, list | tuple):
        h.update(f"{type(obj).__name__}:{len(obj)}\0".encode())
        for item in obj:
            _feed(h, item)
    else:
        raise TypeError(f"fingerprint: no content encoding for {type(obj).__name__}")


def fingerprint(*objs: Any) -> str:
    """SHA-256 (hex) of the content of ``objs`` (see the module docstring).

    Raises:
        TypeError: an object of a type without a content encoding (rather than a key that
            silently depends on memory layout).
    """
    h = hashlib.sha256()
    for obj in objs:
        _feed(h, obj)
    return h.hexdigest()

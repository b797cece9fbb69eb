"""Cache keys of the pipeline's tasks: the content of their inputs and the code version.

Prefect's default input hashing pickles the arguments, so the memory layout of an array,
its write flag or a float's history change the key. Here every input is reduced to the
bytes that define it: arrays by dtype, shape and C-order data, files by their absolute path
and their content, dataclasses field by field, the arm by :meth:`pcaimit.robot.Arm.digest`,
other pcaimit objects (a database, a motion basis) by their public attributes,
a :func:`functools.partial` by its function's qualified name and its arguments. The code
version hashes the source of ``pcaimit`` and of the task bodies (plus
``pcaimit.__version__``), so a change of the code that computes results invalidates the
cached ones.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from prefect.cache_policies import CachePolicy
from prefect.context import TaskRunContext
from prefect.locking.filesystem import FileSystemLockManager

import pcaimit
from pcaimit.robot import Arm

from .result_serializer import ProjectSerializer

__all__ = [
    "CACHED",
    "CONTENT",
    "ContentKey",
    "code_version",
    "content_key",
    "fingerprint",
    "locking_policy",
]

_PCAIMIT = Path(pcaimit.__file__).resolve().parent
_HERE = Path(__file__).resolve().parent


@lru_cache(maxsize=1)
def code_version() -> str:
    """``"<pcaimit version>+<12 hex digits>"``: the version and a hash of the sources that
    produce cached results (``pcaimit/**/*.py``, this module, the task bodies, the result
    codec and the recording; relative path, then content)."""
    h = hashlib.sha256()
    sources = {f"pcaimit/{p.relative_to(_PCAIMIT).as_posix()}": p for p in _PCAIMIT.rglob("*.py")}
    for name in (
        "tasks.py",
        "cache_keys.py",
        "result_codec.py",
        "result_serializer.py",
        "recording.py",
    ):
        sources[f"pcaimit_flows/{name}"] = _HERE / name
    for rel in sorted(sources):
        h.update(f"{rel}\0".encode())
        h.update(sources[rel].read_bytes())
        h.update(b"\0")
    return f"{pcaimit.__version__}+{h.hexdigest()[:12]}"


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
            with open(p, "rb") as fh:
                h.update(f"sha256:{hashlib.file_digest(fh, 'sha256').hexdigest()}\0".encode())
    elif isinstance(obj, Arm):
        h.update(f"arm:{obj.digest()}\0".encode())

    elif isinstance(obj, functools.partial):
        func = obj.func
        h.update(f"partial:{func.__module__}.{func.__qualname__}\0".encode())
        _feed(h, obj.args)
        _feed(h, dict(obj.keywords))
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
    elif type(obj).__module__.startswith("pcaimit.") and hasattr(obj, "__dict__"):
        # a pcaimit class (a database, a motion basis): its public attributes; the private
        # ones are lookup tables and solvers derived from them
        h.update(f"object:{type(obj).__module__}.{type(obj).__qualname__}\0".encode())
        for name in sorted(k for k in vars(obj) if not k.startswith("_")):
            h.update(f"{name}=".encode())
            _feed(h, vars(obj)[name])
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


def content_key(context: TaskRunContext, parameters: dict[str, Any]) -> str:
    """Cache key of a task run: task name, code version and the content of every parameter."""
    return f"{context.task.name}-{fingerprint(code_version(), context.task.name, parameters)}"


@dataclasses.dataclass
class ContentKey(CachePolicy):
    """Prefect cache policy: :func:`content_key` (task name, code version and the content
    of every input). As a :class:`~prefect.cache_policies.CachePolicy` it takes Prefect's
    isolation and locking (:func:`locking_policy`)."""

    def compute_key(
        self,
        task_ctx: TaskRunContext,
        inputs: dict[str, Any],
        flow_parameters: dict[str, Any],
        **kwargs: Any,
    ) -> str | None:
        """The cache key of one task run."""
        return content_key(task_ctx, inputs)


#: The content key without locking.
CONTENT = ContentKey()


def locking_policy(lock_dir: Path) -> ContentKey:
    """:data:`CONTENT` with serializable isolation and file locks in ``lock_dir``: a task
    run holds the lock of its key while it computes, so a second run in the same folder
    (the same result store) waits for it and takes its result from the cache instead of
    computing it again."""
    return CONTENT.configure(
        isolation_level="SERIALIZABLE", lock_manager=FileSystemLockManager(Path(lock_dir))
    )


#: Task options of every cached task: the content key, results kept, never expiring, in
#: the project's own format (:class:`~pcaimit_flows.result_serializer.ProjectSerializer`, no
#: pickle); the flow adds its signed result store and the store's locks
#: (:func:`pcaimit_flows.signed_results.store_options`, :func:`locking_policy`).
CACHED: dict[str, Any] = {
    "cache_policy": CONTENT,
    "persist_result": True,
    "cache_expiration": None,
    "result_serializer": ProjectSerializer(),
}

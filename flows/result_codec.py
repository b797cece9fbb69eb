"""The serializer of the pipeline's cached task results: the project's own types as JSON.

A task result (a :class:`~pcaimit.mocap.MarkerSet`, a
:class:`~pcaimit.retargeting.RetargetedDemo`, the condition sets, the case set-up, an
offspring, the :class:`~pcaimit.database.MotionDatabase`) becomes one JSON document, every
value a tagged node::

    null, true, 3, "text"                 JSON scalars (bool, int, str, None)
    {"$float": "0x1.999999999999ap-4"}    a float, exactly (hex; NaN and inf too)
    {"$scalar": ["<f8", ...]}             a NumPy scalar, by dtype and value
    {"$array": ["<f8", [3, 4], "base64"]} a NumPy array: dtype, shape, C-order bytes
    {"$tuple": [...]}, {"$list": [...]}   sequences
    {"$dict": [[key, value], ...]}        a mapping (keys of any encodable type)
    {"$path": "/abs/file.c3d"}            a path
    {"$bytes": "base64"}                  bytes (a written output file's content)
    {"$dataclass": ["pcaimit.x.Y", {...}]} a dataclass of the ``pcaimit`` or
                                          ``pcaimit_flows`` package, by its ``__init__``
                                          fields
    {"$basis": {...}}, {"$database": {...}}, {"$arm": {...}}
                                          the three classes that are not dataclasses
                                          (MotionBasis, MotionDatabase, Arm), by their
                                          constructor arguments (the arm's Pinocchio model
                                          as its text archive)
    {"$error": ["module.Class", "message"]}  an exception (a failed task's record)

Decoding builds objects only of these kinds: arrays from bytes (numeric, bool or text
dtypes; no object or structured arrays), and instances of dataclasses defined in
``pcaimit`` and ``pcaimit_flows`` modules through their constructors, so a record can
neither run code nor name an arbitrary class.
:class:`pcaimit_flows.result_serializer.ProjectSerializer` is this codec as a Prefect
serializer (``type: "pcaimit"``); :mod:`pcaimit_flows.signed_results` makes sure that
Prefect reads only records written with it. This module does not import Prefect (the
served model and the MLflow tracking process decode and encode arms with it).
"""

from __future__ import annotations

import base64
import dataclasses
import importlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from pcaimit.errors import PcaimitError

__all__ = ["FORMAT", "RecordFormatError", "decode", "encode"]

#: What a MotionBasis and a MotionDatabase are stored as: their constructor arguments, by name.
_BASIS_FIELDS = (
    "mean",
    "components",
    "explained_variance_ratio",
    "dt",
    "training",
    "gaussian",
    "prior_selection",
)
_DATABASE_FIELDS = ("clusters", "workspace", "start", "dt", "arm", "metadata", "online")

#: The version tag of the JSON document (``{"format": FORMAT, "value": ...}``).
FORMAT = "pcaimit-result-1"

#: dtype kinds an array may have: bool, signed, unsigned, float, complex, str, bytes.
_ARRAY_KINDS = frozenset("biufcUS")


class RecordFormatError(ValueError):
    """A result document that is not in the codec's format (the message says where)."""


def _qualname(cls: type) -> str:
    return f"{cls.__module__}.{cls.__qualname__}"


def _project_class(name: str) -> type:
    """The class ``name`` (``"pcaimit.module.Class"``) of a ``pcaimit`` or ``pcaimit_flows``
    module."""
    module, _, qual = name.rpartition(".")
    package = module.partition(".")[0]
    if package not in ("pcaimit", "pcaimit_flows") or not qual.isidentifier():
        raise RecordFormatError(f"class {name!r} is not a class of the pcaimit package")
    try:
        cls = getattr(importlib.import_module(module), qual)
    except (ImportError, AttributeError):
        raise RecordFormatError(f"class {name!r} does not exist") from None
    if not isinstance(cls, type) or cls.__module__ != module:
        raise RecordFormatError(f"{name!r} is not a class defined in {module}")
    return cls


# --------------------------------------------------------------------------- encode
def _encode_array(arr: np.ndarray) -> dict[str, Any]:
    if arr.dtype.kind not in _ARRAY_KINDS or arr.dtype.fields is not None:
        raise TypeError(f"result codec: arrays of dtype {arr.dtype} are not stored")
    data = arr if arr.flags.c_contiguous else arr.copy(order="C")  # 0-d arrays stay 0-d
    return {"$array": [data.dtype.str, list(data.shape), base64.b64encode(data.tobytes()).decode()]}


def _encode(obj: Any) -> Any:
    from pcaimit.database import MotionDatabase
    from pcaimit.reconstruction import MotionBasis
    from pcaimit.robot import Arm

    if obj is None or isinstance(obj, bool | str):
        return obj
    if isinstance(obj, np.generic):
        return {"$scalar": _encode_array(np.asarray(obj))["$array"]}
    if isinstance(obj, int):
        return int(obj)
    if isinstance(obj, float):
        return {"$float": float(obj).hex()}
    if isinstance(obj, np.ndarray):
        return _encode_array(obj)
    if isinstance(obj, Path):
        return {"$path": str(obj)}
    if isinstance(obj, bytes):
        return {"$bytes": base64.b64encode(obj).decode()}
    if isinstance(obj, tuple) and not hasattr(obj, "_fields"):
        return {"$tuple": [_encode(v) for v in obj]}
    if isinstance(obj, list):
        return {"$list": [_encode(v) for v in obj]}
    if isinstance(obj, dict):
        return {"$dict": [[_encode(k), _encode(v)] for k, v in obj.items()]}
    if isinstance(obj, Arm):
        return {
            "$arm": {
                "model": obj.model_archive(),
                "frame_ids": _encode(dict(obj._frame_ids)),
                "rest": _encode(np.asarray(obj.rest_posture)),
                "name": obj.name,
                "urdf_path": _encode(obj.urdf_path),
            }
        }
    if isinstance(obj, MotionBasis):
        return {"$basis": {name: _encode(getattr(obj, name)) for name in _BASIS_FIELDS}}
    if isinstance(obj, MotionDatabase):
        return {"$database": {name: _encode(getattr(obj, name)) for name in _DATABASE_FIELDS}}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        cls = type(obj)
        if _project_class(_qualname(cls)) is not cls:  # pragma: no cover - defensive
            raise TypeError(f"result codec: {_qualname(cls)} is not importable by name")
        fields = {f.name: _encode(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}
        return {"$dataclass": [_qualname(cls), fields]}
    if isinstance(obj, BaseException):
        return {"$error": [_qualname(type(obj)), str(obj)]}
    raise TypeError(f"result codec: no encoding for {_qualname(type(obj))}")


def encode(obj: Any) -> bytes:
    """``obj`` as the codec's JSON document (ASCII bytes).

    Raises:
        TypeError: a value of a type the codec does not store (an object array, a class
            outside ``pcaimit``, a function).
    """
    return json.dumps(
        {"format": FORMAT, "value": _encode(obj)}, ensure_ascii=True, allow_nan=False
    ).encode("ascii")


# --------------------------------------------------------------------------- decode
def _decode_array(node: Any, where: str) -> np.ndarray:
    if not (isinstance(node, list) and len(node) == 3):
        raise RecordFormatError(f"{where}: an array is [dtype, shape, data]")
    dtype_str, shape, data = node
    if not isinstance(dtype_str, str) or not isinstance(data, str):
        raise RecordFormatError(f"{where}: array dtype and data must be strings")
    try:
        dtype = np.dtype(dtype_str)
    except TypeError:
        raise RecordFormatError(f"{where}: unknown dtype {dtype_str!r}") from None
    if dtype.kind not in _ARRAY_KINDS or dtype.fields is not None or dtype.hasobject:
        raise RecordFormatError(f"{where}: dtype {dtype_str!r} is not stored")
    if not (isinstance(shape, list) and all(type(n) is int and n >= 0 for n in shape)):
        raise RecordFormatError(f"{where}: shape must be a list of sizes, got {shape!r}")
    raw = base64.b64decode(data.encode("ascii"), validate=True)
    if len(raw) != math.prod(shape) * dtype.itemsize:
        raise RecordFormatError(
            f"{where}: {len(raw)} bytes of data for shape {shape} of {dtype_str}"
        )
    return np.frombuffer(raw, dtype=dtype).reshape(tuple(shape)).copy()


def _fields(node: Any, names: tuple[str, ...], where: str) -> dict[str, Any]:
    if not isinstance(node, dict) or sorted(node) != sorted(names):
        raise RecordFormatError(f"{where}: expected the fields {list(names)}")
    return {k: _decode(node[k], f"{where}.{k}") for k in names}


def _decode(node: Any, where: str) -> Any:
    if node is None or isinstance(node, bool | str):
        return node
    if isinstance(node, int):
        return node
    if not (isinstance(node, dict) and len(node) == 1):
        raise RecordFormatError(f"{where}: expected a tagged value, got {type(node).__name__}")
    ((tag, body),) = node.items()
    if tag == "$float":
        if not isinstance(body, str):
            raise RecordFormatError(f"{where}: a float is its hex string")
        try:
            return float.fromhex(body)
        except ValueError:
            raise RecordFormatError(f"{where}: {body!r} is not a hex float") from None
    if tag == "$scalar":
        arr = _decode_array(body, where)
        if arr.shape != ():
            raise RecordFormatError(f"{where}: a scalar has shape []")
        return arr[()]
    if tag == "$array":
        return _decode_array(body, where)
    if tag in ("$tuple", "$list"):
        if not isinstance(body, list):
            raise RecordFormatError(f"{where}: {tag} holds a list")
        items = [_decode(v, f"{where}[{i}]") for i, v in enumerate(body)]
        return tuple(items) if tag == "$tuple" else items
    if tag == "$dict":
        if not (isinstance(body, list) and all(isinstance(p, list) and len(p) == 2 for p in body)):
            raise RecordFormatError(f"{where}: $dict holds [key, value] pairs")
        out = {}
        for i, (k, v) in enumerate(body):
            key = _decode(k, f"{where}[{i}].key")
            if not isinstance(key, str | int | float | bool | tuple | type(None)):
                raise RecordFormatError(f"{where}[{i}]: unhashable key")
            out[key] = _decode(v, f"{where}[{key!r}]")
        return out
    if tag == "$path":
        if not isinstance(body, str):
            raise RecordFormatError(f"{where}: a path is a string")
        return Path(body)
    if tag == "$bytes":
        if not isinstance(body, str):
            raise RecordFormatError(f"{where}: $bytes holds base64 text")
        try:
            return base64.b64decode(body.encode("ascii"), validate=True)
        except (ValueError, UnicodeEncodeError):
            raise RecordFormatError(f"{where}: $bytes is not base64") from None
    if tag == "$dataclass":
        if not (isinstance(body, list) and len(body) == 2 and isinstance(body[0], str)):
            raise RecordFormatError(f"{where}: $dataclass is [class, fields]")
        cls = _project_class(body[0])
        if not dataclasses.is_dataclass(cls):
            raise RecordFormatError(f"{where}: {body[0]} is not a dataclass")
        names = tuple(f.name for f in dataclasses.fields(cls) if f.init)
        return cls(**_fields(body[1], names, f"{where}.{cls.__name__}"))
    if tag == "$basis":
        from pcaimit.reconstruction import MotionBasis

        f = _fields(body, _BASIS_FIELDS, f"{where}.MotionBasis")
        return MotionBasis(
            f["mean"],
            f["components"],
            f["explained_variance_ratio"],
            f["dt"],
            training=f["training"],
            gaussian=f["gaussian"],
            prior_selection=f["prior_selection"],
        )
    if tag == "$database":
        from pcaimit.database import MotionDatabase

        f = _fields(body, _DATABASE_FIELDS, f"{where}.MotionDatabase")
        return MotionDatabase(
            f["clusters"],
            f["workspace"],
            f["start"],
            f["dt"],
            f["arm"],
            f["metadata"],
            online=f["online"],
        )
    if tag == "$arm":
        return _decode_arm(body, where)
    if tag == "$error":
        if not (
            isinstance(body, list) and len(body) == 2 and all(isinstance(s, str) for s in body)
        ):
            raise RecordFormatError(f"{where}: $error is [class, message]")
        return RuntimeError(f"{body[0]}: {body[1]}")
    raise RecordFormatError(f"{where}: unknown tag {tag!r}")


def _decode_arm(body: Any, where: str) -> Any:
    from pcaimit.robot.arm import arm_from_archive

    if not isinstance(body, dict) or not isinstance(body.get("model"), str):
        raise RecordFormatError(f"{where}: $arm holds the model as a string")
    rest = {k: v for k, v in body.items() if k != "model"}
    f = _fields(rest, ("frame_ids", "rest", "name", "urdf_path"), f"{where}.Arm")
    try:
        return arm_from_archive(body["model"], f["frame_ids"], f["rest"], f["name"], f["urdf_path"])
    except PcaimitError:
        raise  # the archive loaded; the arm itself is wrong
    except (RuntimeError, ValueError, TypeError) as exc:  # Boost: RuntimeError, ArgumentError
        raise RecordFormatError(f"{where}.model: not a Pinocchio model ({exc})") from None


def decode(data: bytes) -> Any:
    """The value of a document written by :func:`encode`.

    Raises:
        RecordFormatError: not JSON, another format version, or a node that is malformed or
            names a class outside ``pcaimit`` (the message gives its place in the tree).
    """
    try:
        doc = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RecordFormatError(f"not a JSON document ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or set(doc) != {"format", "value"}:
        raise RecordFormatError(f"not a {FORMAT} document")
    return _decode(doc["value"], "value")

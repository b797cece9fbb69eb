"""``check_*`` helpers: turn user input into arrays of the right shape and dtype, or raise.

Validate at the boundary, trust inside: public functions call these on their arguments;
internal functions do not re-check.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pcaimit.errors import InvalidValueError, ShapeError

__all__ = ["check_array", "check_finite", "check_non_negative", "check_positive"]


def _describe(shape: Sequence[int | str | None]) -> str:
    return "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"


def check_array(
    value: Any,
    name: str,
    shape: Sequence[int | str | None],
    *,
    finite: bool = True,
    sizes: dict[str, int] | None = None,
) -> NDArray[np.float64]:
    """Convert ``value`` to a C-contiguous float64 array of the expected shape.

    Args:
        value: array-like input.
        name: the argument name used in error messages.
        shape: expected shape; an ``int`` fixes a size, ``None`` accepts any size, a
            ``str`` names a size that must agree everywhere it appears (and with
            ``sizes``, where given).
        finite: reject NaN and inf.
        sizes: named sizes already known, e.g. ``{"n_dims": 4}``; updated in place with
            the sizes this array fixes.

    Returns:
        the array, float64, C-contiguous (a copy only where needed).

    Raises:
        ShapeError: wrong number of dimensions or a wrong size, naming both.
        InvalidValueError: NaN or inf where ``finite`` is set, naming the first index.
    """
    try:
        arr = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name}: cannot be read as a numeric array ({exc})") from None
    if arr.ndim != len(shape):
        raise ShapeError(
            f"{name}: expected {len(shape)} dimensions {_describe(shape)}, got shape {arr.shape}"
        )
    known = sizes if sizes is not None else {}
    for axis, (want, got) in enumerate(zip(shape, arr.shape, strict=True)):
        if want is None:
            continue
        if isinstance(want, str):
            if want in known and known[want] != got:
                raise ShapeError(
                    f"{name}: axis {axis} ({want}) has size {got}, expected {known[want]}"
                )
            known[want] = got
        elif want != got:
            raise ShapeError(
                f"{name}: expected shape {_describe(shape)}, got {arr.shape} (axis {axis})"
            )
    if finite:
        check_finite(arr, name)
    return arr


#: Float arrays up to this size are checked value by value: for a target or a start row
#: (3 or 4 values) that takes 1 us where ``np.isfinite(arr).all()`` takes 6 us.
_FEW = 16


def check_finite(arr: NDArray[np.float64], name: str) -> NDArray[np.float64]:
    """Raise :class:`InvalidValueError` naming the first non-finite entry of ``arr``."""
    if arr.size <= _FEW and arr.dtype.kind == "f":
        if all(map(math.isfinite, arr.ravel().tolist())):
            return arr
    elif np.isfinite(arr).all():
        return arr
    bad = ~np.isfinite(arr)
    index = tuple(int(i) for i in np.argwhere(bad)[0])
    raise InvalidValueError(
        f"{name}: {int(bad.sum())} non-finite value(s), first at index {index} ({arr[index]!r})"
    )


def check_positive(value: Any, name: str) -> float:
    """Return ``value`` as a finite float > 0, or raise :class:`InvalidValueError`."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{name}: expected a number > 0, got {value!r}") from None
    if not np.isfinite(x) or x <= 0.0:
        raise InvalidValueError(f"{name}: expected a finite number > 0, got {value!r}")
    return x


def check_non_negative(value: Any, name: str) -> float:
    """Return ``value`` as a finite float >= 0, or raise :class:`InvalidValueError`."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{name}: expected a number >= 0, got {value!r}") from None
    if not np.isfinite(x) or x < 0.0:
        raise InvalidValueError(f"{name}: expected a finite number >= 0, got {value!r}")
    return x

"""Which implementation the closed-form IK and the inverse augmented Jacobian use.

Two implementations of the same formulas: the vectorised numpy path
(:mod:`pcaimit.robot.inverse_kinematics`, :mod:`pcaimit.robot.augmented_jacobian`) and
compiled frame-by-frame kernels (:mod:`pcaimit.robot.ik_kernels`, numba). They agree to
1e-10 (tests); the kernels are 5-20x faster on a 201-step trajectory, whose numpy path is
bound by the call overhead of some 150 small array operations.

The environment variable ``PCAIMIT_KERNELS`` chooses: ``numba`` (default; falls back to
``numpy`` when numba cannot be imported) or ``numpy``. Where it is not set, a caller can
choose for one block of its own thread (:func:`kernels_for`): a short job, a handful of
IK solutions, should not pay for loading the kernels. numba is imported, and the kernels
compiled or loaded from numba's on-disk cache, on first use, so ``import pcaimit`` does not
pay for it. The kernels release the GIL (``nogil=True``), so the threads of a task runner
run them in parallel.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from functools import cache
from types import ModuleType
from typing import Literal

from pcaimit.errors import InvalidValueError

__all__ = ["Backend", "backend", "kernels", "kernels_for"]

Backend = Literal["numba", "numpy"]
_ENV = "PCAIMIT_KERNELS"
#: The choice of :func:`kernels_for` in the current thread (or task), if any.
_CHOSEN: ContextVar[Backend | None] = ContextVar("pcaimit_kernels", default=None)


@contextmanager
def kernels_for(choice: Backend) -> Iterator[None]:
    """Use ``choice`` inside the block, in this thread only (threads started inside it
    start with the default); ``PCAIMIT_KERNELS``, when set, still wins.

    Raises:
        InvalidValueError: ``choice`` is neither ``numba`` nor ``numpy``.
    """
    if choice not in ("numba", "numpy"):
        raise InvalidValueError(f"kernels_for: expected 'numba' or 'numpy', got {choice!r}")
    token = _CHOSEN.set(choice)
    try:
        yield
    finally:
        _CHOSEN.reset(token)


def backend() -> Backend:
    """The implementation in use: ``PCAIMIT_KERNELS`` if set, else ``numba`` if importable.

    Raises:
        InvalidValueError: ``PCAIMIT_KERNELS`` is neither ``numba`` nor ``numpy``.
    """
    choice = os.environ.get(_ENV, "").strip().lower() or _CHOSEN.get() or "numba"
    if choice not in ("numba", "numpy"):
        raise InvalidValueError(f"{_ENV}: expected 'numba' or 'numpy', got {choice!r}")
    if choice == "numba" and kernels() is None:
        return "numpy"
    return "numba" if choice == "numba" else "numpy"


@cache
def kernels() -> ModuleType | None:
    """:mod:`pcaimit.robot.ik_kernels`, or ``None`` when numba is not installed."""
    try:
        from pcaimit.robot import ik_kernels
    except ImportError:
        return None
    return ik_kernels

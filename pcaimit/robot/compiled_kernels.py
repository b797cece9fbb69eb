"""Which implementation the closed-form IK and the inverse augmented Jacobian use.

Two implementations of the same formulas: the vectorised numpy path
(:mod:`pcaimit.robot.inverse_kinematics`, :mod:`pcaimit.robot.augmented_jacobian`) and
compiled frame-by-frame kernels (:mod:`pcaimit.robot.ik_kernels`, numba). They agree to
1e-10 (tests); the kernels are 5-20x faster on a 201-step trajectory, whose numpy path is
bound by the call overhead of some 150 small array operations.

The environment variable ``PCAIMIT_KERNELS`` chooses: ``numba`` (default; falls back to
``numpy`` when numba cannot be imported) or ``numpy``. numba is imported, and the kernels
compiled or loaded from numba's on-disk cache, on first use, so ``import pcaimit`` does not
pay for it. The kernels release the GIL (``nogil=True``), so the threads of a task runner
run them in parallel.
"""

from __future__ import annotations

import os
from functools import cache
from types import ModuleType
from typing import Literal

from pcaimit.errors import InvalidValueError

__all__ = ["Backend", "backend", "kernels"]

Backend = Literal["numba", "numpy"]
_ENV = "PCAIMIT_KERNELS"


def backend() -> Backend:
    """The implementation in use: ``PCAIMIT_KERNELS`` if set, else ``numba`` if importable.

    Raises:
        InvalidValueError: ``PCAIMIT_KERNELS`` is neither ``numba`` nor ``numpy``.
    """
    choice = os.environ.get(_ENV, "numba").strip().lower() or "numba"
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

"""Limit the threads of the OpenBLAS libraries loaded in this process.

The comparison's problems are tiny (3x3 covariances, 4x4 solves, 200-step trajectories).
On the 2-core machine OpenBLAS's thread pool makes them much slower: ``gmr``'s EM spent
8 ms per 3x3 triangular solve with threads and 0.4 ms without (a GMR fit of 10 s vs
0.5 s). Setting ``OPENBLAS_NUM_THREADS=1`` before Python starts has the same effect; this
helper does it from inside a running process (as ``threadpoolctl`` would, which is not a
dependency), by calling ``openblas_set_num_threads`` of every loaded OpenBLAS through
:mod:`ctypes`. numpy and scipy each bundle their own OpenBLAS with prefixed symbol names.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

__all__ = ["limit_blas_threads"]

_SETTERS = (
    "scipy_openblas_set_num_threads64_",
    "scipy_openblas_set_num_threads",
    "openblas_set_num_threads64_",
    "openblas_set_num_threads",
)


def _loaded_openblas() -> list[str]:
    try:
        maps = Path("/proc/self/maps").read_text()
    except OSError:
        return []
    paths = {line.split()[-1] for line in maps.splitlines() if "openblas" in line.lower()}
    return sorted(p for p in paths if p.startswith("/"))


def limit_blas_threads(n_threads: int = 1) -> list[str]:
    """Set the thread count of every OpenBLAS already loaded (Linux; no-op elsewhere).

    Import numpy and ``scipy.linalg`` first so that both libraries are loaded.

    Args:
        n_threads: threads per library, >= 1.

    Returns:
        the paths of the libraries that were limited.
    """
    done = []
    for path in _loaded_openblas():
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _SETTERS:
            setter = getattr(lib, name, None)
            if setter is not None:
                setter(ctypes.c_int(n_threads))
                done.append(path)
                break
    return done

"""Limit the threads of the BLAS libraries loaded in this process (threadpoolctl).

The comparison's problems are tiny (3x3 covariances, 4x4 solves, 200-step trajectories).
On the 2-core machine OpenBLAS's thread pool makes them much slower: ``gmr``'s EM spent
8 ms per 3x3 triangular solve with threads and 0.4 ms without (a GMR fit of 10 s vs
0.5 s). Setting ``OPENBLAS_NUM_THREADS=1`` before Python starts has the same effect; this
helper does it from inside a running process through :func:`threadpoolctl.threadpool_limits`
(numpy and scipy each bundle their own OpenBLAS; threadpoolctl finds both).
"""

from __future__ import annotations

from threadpoolctl import threadpool_info, threadpool_limits

__all__ = ["limit_blas_threads"]


def limit_blas_threads(n_threads: int = 1) -> list[str]:
    """Set the thread count of every BLAS library already loaded, for the rest of the
    process.

    Import numpy and ``scipy.linalg`` first so that both libraries are loaded.

    Args:
        n_threads: threads per library, >= 1.

    Returns:
        the paths of the libraries that were limited, sorted.
    """
    threadpool_limits(limits=n_threads, user_api="blas")
    blas = [info for info in threadpool_info() if info["user_api"] == "blas"]
    return sorted({str(info["filepath"]) for info in blas})

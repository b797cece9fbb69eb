"""The threads of the BLAS libraries loaded in this process (threadpoolctl).

pcaimit's linear algebra is tiny: 3x3 covariances, 4x4 solves, SVDs of three or four
201-step trajectories, and L-BFGS-B over eight coefficients. On the 2-core machine the
thread pool of OpenBLAS only costs:

- ``gmr``'s EM (the comparison) spent 8 ms per 3x3 triangular solve with threads and
  0.4 ms without (a GMR fit of 10 s against 0.5 s);
- scipy's L-BFGS-B, the optimiser of every offspring, keeps a second thread busy: 300
  minimisations over eight coefficients took 0.34 s of wall and 0.68 s of CPU with two
  threads, 0.32 s of both with one. With two worker processes on two cores that second
  thread took the other worker's core: the library's shelf evolution
  (``python -m pcaimit.case_study --case shelf --workers 2``) took 7.5-8.7 s with the
  default and 6.2-7.9 s with one BLAS thread (three runs each, alternating; the same
  database bit for bit).

Setting ``OPENBLAS_NUM_THREADS=1`` before Python starts has the same effect; these helpers
do it from inside a running process through :func:`threadpoolctl.threadpool_limits` (numpy
and scipy each bundle their own OpenBLAS; threadpoolctl finds both once loaded).
:func:`pcaimit.evolution.evolve` runs its generations under :func:`blas_threads` ``(1)``;
a worker process of a pool calls :func:`limit_blas_threads` once (the command line's
process pool as its initializer, the pipeline's offspring task in a worker process; Dask's
worker processes start with ``OPENBLAS_NUM_THREADS=1`` already).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Iterator
from contextlib import contextmanager

from threadpoolctl import threadpool_info, threadpool_limits

__all__ = ["blas_threads", "limit_blas_threads", "limit_worker_blas_threads"]

_limited_pid: int | None = None  # the process limit_worker_blas_threads limited


def _load_blas() -> None:
    """Import numpy's and scipy's BLAS, so that a limit reaches both."""
    import numpy.linalg  # noqa: F401
    import scipy.linalg  # noqa: F401


def limit_blas_threads(n_threads: int = 1) -> list[str]:
    """Set the thread count of numpy's and scipy's BLAS for the rest of the process.

    Args:
        n_threads: threads per library, >= 1.

    Returns:
        the paths of the libraries that were limited, sorted.
    """
    _load_blas()
    threadpool_limits(limits=n_threads, user_api="blas")
    blas = [info for info in threadpool_info() if info["user_api"] == "blas"]
    return sorted({str(info["filepath"]) for info in blas})


@contextmanager
def blas_threads(n_threads: int = 1) -> Iterator[None]:
    """numpy's and scipy's BLAS on ``n_threads`` threads inside the block, as before after.

    The limit is the process's, not the thread's: threads started inside the block (a
    thread pool's workers) share it. Open and close the block in one thread, and not in
    two threads at once: OpenBLAS takes its thread count back only from the thread that
    set it (measured with threadpoolctl 3 and OpenBLAS 0.3.31), so of two overlapping
    blocks the second would restore the first one's limit.
    """
    _load_blas()
    with threadpool_limits(limits=n_threads, user_api="blas"):
        yield


def limit_worker_blas_threads() -> bool:
    """In a worker process (one started by ``multiprocessing``: a process pool's, Dask's),
    limit BLAS to one thread for the rest of the process, once; in the main process do
    nothing (its BLAS is the user's). Returns whether this process is so limited."""
    global _limited_pid
    if multiprocessing.parent_process() is None:
        return False
    pid = os.getpid()  # a forked child inherits the flag with the memory: compare the pid
    if _limited_pid != pid:
        limit_blas_threads(1)
        _limited_pid = pid
    return True

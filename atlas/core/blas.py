"""One BLAS/OpenMP thread for the solver's small matrix products, in any process.

The per-speed solve and its samples call BLAS on small arrays (an 8 x 8192 matrix-vector
product, bumps times a derivative matrix): far too little work to share between threads.
Unpinned, OpenBLAS wakes a pool of spinning threads for each of them; on a loaded machine a
product that takes 0.1 ms alone then waits tens of ms for a core (measured: one profile at
v = 0.3 took 2.5 times longer unpinned than pinned, at v = 0.1 2.7 times, interleaved in one
process on the 2 shared cores; docs/performance.md). One thread also fixes the reduction order:
a solve in the caller's process gives the bytes of a solve in the pool's workers (which pin
their whole process, ``atlas.core.parallel.pin_blas_threads``), whatever OMP_NUM_THREADS says;
unpinned, w differed from them by up to 5e-13 at v <= 0.1.

``one_blas_thread`` limits the pools for the duration of a call only (a library must not change
its caller's thread settings for good). Its threadpoolctl controller is built once per process
(1 ms: it scans the loaded libraries) and reused: entering the limit then costs about 15 us,
against 1.4 ms for a fresh ``threadpool_limits``.
"""

from __future__ import annotations

import contextlib
import functools
import os
import sys
import threading
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

__all__ = ["one_blas_thread", "single_blas_thread"]

F = TypeVar("F", bound=Callable[..., Any])

#: (pid, scipy's BLAS loaded) -> controller; a forked child or a newly loaded BLAS gets its own
_CONTROLLERS: dict[tuple[int, bool], Any] = {}
#: blocks under way in this process (threads and nesting): the first sets the limit, the last
#: restores the caller's settings, so that concurrent solves never unpin one another
_LOCK = threading.Lock()
_ACTIVE: list = []  # [depth, limiter] while a block is under way


def _controller():
    # scipy loads a second OpenBLAS (scipy.linalg's) that a controller built before it misses
    key = (os.getpid(), "scipy.linalg" in sys.modules)
    ctl = _CONTROLLERS.get(key)
    if ctl is None:
        # lazy: threadpoolctl's import (12 ms) is paid by the first solve, not by start-up
        from threadpoolctl import ThreadpoolController

        ctl = _CONTROLLERS[key] = ThreadpoolController()
    return ctl


@contextlib.contextmanager
def single_blas_thread() -> Iterator[None]:
    """Within the block, BLAS and OpenMP pools of this process use one thread; restored after
    the last block under way ends (blocks may nest and run in several threads)."""
    with _LOCK:
        if _ACTIVE:
            _ACTIVE[0] += 1
        else:
            _ACTIVE[:] = [1, _controller().limit(limits=1)]
    try:
        yield
    finally:
        with _LOCK:
            _ACTIVE[0] -= 1
            if _ACTIVE[0] == 0:
                _ACTIVE.pop(0)
                _ACTIVE.pop(0).restore_original_limits()


def one_blas_thread(fn: F) -> F:
    """Decorator: ``fn`` runs with one BLAS/OpenMP thread (``single_blas_thread``)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with single_blas_thread():
            return fn(*args, **kwargs)

    return wrapper  # type: ignore[return-value]

"""The solver's BLAS products run on one thread whatever the caller's settings
(atlas.core.blas): the bytes of w do not depend on the thread count, the caller's settings are
restored afterwards, and concurrent or nested blocks leave them as they found them."""

from __future__ import annotations

import threading

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

from atlas.core.blas import single_blas_thread
from atlas.solver import wiener_hopf as wh

ETA = np.arange(-20.0, 40.0 + 1e-9, 1.0 / 32.0)


def _threads() -> list[int]:
    return [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]


def _fresh_w(v: float) -> np.ndarray:
    wh._steady_state_cached.cache_clear()
    return wh.steady_state(v).w(ETA)


def test_w_is_bitwise_the_same_with_one_or_two_caller_threads():
    # at v = 0.1 two BLAS threads moved w by 1.7e-13 before the solve pinned itself (a reduction
    # split between threads sums in another order): pinned, the bytes are equal
    with threadpool_limits(limits=1):
        w1 = _fresh_w(0.1)
    with threadpool_limits(limits=2):
        w2 = _fresh_w(0.1)
        assert set(_threads()) == {2}  # the caller's setting is back after the solve
    assert np.array_equal(w1, w2)


def test_blocks_nest_then_restore_the_callers_setting():
    with threadpool_limits(limits=2):
        with single_blas_thread():
            with single_blas_thread():
                assert set(_threads()) == {1}
            assert set(_threads()) == {1}  # the inner block's end keeps the outer's limit
        assert set(_threads()) == {2}


def test_concurrent_blocks_leave_the_callers_setting():
    # (OpenBLAS reports its thread count per calling thread, so the limit is observed from the
    # main thread only: what matters is that no block, ending in any order, leaves it changed)
    barrier = threading.Barrier(4)

    def work():
        with single_blas_thread():
            barrier.wait()

    with threadpool_limits(limits=2):
        threads = [threading.Thread(target=work) for _ in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert set(_threads()) == {2}

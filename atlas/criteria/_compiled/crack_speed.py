"""The compiled crack-speed estimate v~ of the kernels that need one (pseudo-instantaneous IT,
structural-temporal): ``atlas.criteria.kernels.FailureSpeedEstimate``, operation for operation.
Each kernel maps the estimate to its own quantity (a threshold, the look-back d/v~)."""

from __future__ import annotations

from numba import njit

#: what ``after_failure`` found: too few failures (nothing changes), simultaneous failures
#: (the time of the last failure moves, the estimate stays), a new estimate
NONE, SAME_SPEED, NEW_SPEED = 0, 1, 2


@njit(cache=True, error_model="numpy", inline="always")
def relaxed(v_last, t_last, t, grace):
    """v~ relaxed while no bond fails (``FailureSpeedEstimate.advance``): grace/(t - t_last)
    once the wait exceeds grace/v_last, else -1 (no estimate yet, or no change)."""
    if v_last >= 0.0:
        wait = t - t_last
        if wait * v_last > grace:
            return grace / wait
    return -1.0


@njit(cache=True, error_model="numpy", inline="always")
def after_failure(span, i, t, fail_i, fail_t, n_fail):
    """(what, v): v~ = |i - i_first|/(t - t_first) over the last ``span`` failure intervals
    (``FailureSpeedEstimate.on_failure``); ``what`` one of NONE, SAME_SPEED, NEW_SPEED."""
    if n_fail < 2:
        return NONE, 0.0
    nn = min(span, n_fail - 1)
    i1 = fail_i[n_fail - 1 - nn]
    t1 = fail_t[n_fail - 1 - nn]
    if t > t1:
        return NEW_SPEED, abs(i - i1) / (t - t1)
    return SAME_SPEED, 0.0

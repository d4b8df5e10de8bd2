"""Compiled pseudo-instantaneous IT scheme (eq:uous): the brittle kernel with the threshold
u_s/Psi(v~, tau) moved by the crack-speed estimate v~
(``atlas.criteria.incubation_pseudo.PseudoState``, operation for operation)."""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from atlas.criteria._compiled.brittle import commit, start_end, trial
from atlas.criteria.compiled import register_compiled
from atlas.criteria.incubation_pseudo import GRACE, PSI_FLOOR

#: threshold u_s/Psi(v~); v_last: the last speed estimate (< 0: none yet), t_last: the time of
#: the last failure; span: failure intervals of the estimate; the Psi table; g as brittle's
PseudoState = namedtuple(
    "PseudoState", ["threshold", "v_last", "t_last", "span", "v_grid", "psi_grid", "g"]
)


def state(n: int, table, span: int) -> PseudoState:
    v_grid, psi_grid = (np.ascontiguousarray(x, dtype=float) for x in table)
    return PseudoState(1.0, -1.0, 0.0, int(span), v_grid, psi_grid, np.zeros(n))


@njit(cache=True, inline="always")
def _with(cs, threshold, v_last, t_last):
    """cs with new scalars (numba's namedtuples have no _replace)."""
    return PseudoState(threshold, v_last, t_last, cs.span, cs.v_grid, cs.psi_grid, cs.g)


@njit(cache=True)
def threshold_at(speed, v_grid, psi_grid):
    """u_s/Psi(v~) with v~ clipped to the table."""
    if speed < v_grid[0]:
        speed = v_grid[0]
    if speed > v_grid[-1]:
        speed = v_grid[-1]
    q = np.interp(speed, v_grid, psi_grid)
    return 1.0 / max(q, PSI_FLOOR)


@njit(cache=True, inline="always")
def advance(cs, t):
    """Relax v~ while no bond fails (kernels.FailureSpeedEstimate.advance)."""
    if cs.v_last >= 0.0:
        wait = t - cs.t_last
        if wait * cs.v_last > GRACE:
            threshold = threshold_at(GRACE / wait, cs.v_grid, cs.psi_grid)
            return _with(cs, threshold, cs.v_last, cs.t_last)
    return cs


@njit(cache=True, inline="always")
def on_failure(cs, i, t, fail_i, fail_t, n_fail):
    """v~ over the last ``span`` failure intervals (kernels.FailureSpeedEstimate.on_failure)."""
    if n_fail < 2:
        return cs
    nn = min(cs.span, n_fail - 1)
    i1 = fail_i[n_fail - 1 - nn]
    t1 = fail_t[n_fail - 1 - nn]
    if t > t1:
        v_last = abs(i - i1) / (t - t1)
        return _with(cs, threshold_at(v_last, cs.v_grid, cs.psi_grid), v_last, t)
    return _with(cs, cs.threshold, cs.v_last, t)


@njit(cache=True, inline="always")
def restore(cs, saved):
    """A replayed step starts from the threshold of the step's start."""
    return _with(cs, saved.threshold, cs.v_last, cs.t_last)


register_compiled(
    PseudoState,
    trial=trial,
    start_end=start_end,
    commit=commit,
    advance=advance,
    on_failure=on_failure,
    restore=restore,
)

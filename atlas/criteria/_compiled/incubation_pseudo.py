"""Compiled pseudo-instantaneous IT scheme (eq:uous): the brittle kernel with the threshold
u_s/Psi(v~, tau) moved by the crack-speed estimate v~
(``atlas.criteria.incubation_pseudo.PseudoState``, operation for operation)."""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from atlas.criteria._compiled import crack_speed
from atlas.criteria._compiled.brittle import commit, start_end, trial
from atlas.criteria.compiled import register_compiled

#: threshold u_s/Psi(v~); v_last: the last speed estimate (< 0: none yet), t_last: the time of
#: the last failure; span: failure intervals of the estimate; the Psi table; g as brittle's;
#: grace, psi_floor: the scheme's constants (``atlas.criteria.incubation_pseudo`` GRACE,
#: PSI_FLOOR, given by the criterion so that these pieces do not import it)
PseudoState = namedtuple(
    "PseudoState",
    ["threshold", "v_last", "t_last", "span", "v_grid", "psi_grid", "g", "grace", "psi_floor"],
)


def state(n: int, table, span: int, *, grace: float, psi_floor: float) -> PseudoState:
    v_grid, psi_grid = (np.ascontiguousarray(x, dtype=float) for x in table)
    return PseudoState(
        1.0, -1.0, 0.0, int(span), v_grid, psi_grid, np.zeros(n), float(grace), float(psi_floor)
    )


@njit(cache=True, error_model="numpy", inline="always")
def _with(cs, threshold, v_last, t_last):
    """cs with new scalars (numba's namedtuples have no _replace)."""
    return PseudoState(
        threshold, v_last, t_last, cs.span, cs.v_grid, cs.psi_grid, cs.g, cs.grace, cs.psi_floor
    )


@njit(cache=True, error_model="numpy")
def threshold_at(speed, v_grid, psi_grid, psi_floor):
    """u_s/Psi(v~) with v~ clipped to the table (and Psi to psi_floor)."""
    if speed < v_grid[0]:
        speed = v_grid[0]
    if speed > v_grid[-1]:
        speed = v_grid[-1]
    q = np.interp(speed, v_grid, psi_grid)
    return 1.0 / max(q, psi_floor)


@njit(cache=True, error_model="numpy", inline="always")
def _threshold(cs, speed):
    return threshold_at(speed, cs.v_grid, cs.psi_grid, cs.psi_floor)


@njit(cache=True, error_model="numpy", inline="always")
def advance(cs, t):
    """Relax v~ while no bond fails (``crack_speed.relaxed``)."""
    speed = crack_speed.relaxed(cs.v_last, cs.t_last, t, cs.grace)
    if speed >= 0.0:
        return _with(cs, _threshold(cs, speed), cs.v_last, cs.t_last)
    return cs


@njit(cache=True, error_model="numpy", inline="always")
def on_failure(cs, i, t, fail_i, fail_t, n_fail):
    """v~ over the last ``span`` failure intervals (``crack_speed.after_failure``)."""
    what, v_last = crack_speed.after_failure(cs.span, i, t, fail_i, fail_t, n_fail)
    if what == crack_speed.NEW_SPEED:
        return _with(cs, _threshold(cs, v_last), v_last, t)
    if what == crack_speed.SAME_SPEED:
        return _with(cs, cs.threshold, cs.v_last, t)
    return cs


@njit(cache=True, error_model="numpy", inline="always")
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

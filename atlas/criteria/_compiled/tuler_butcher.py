"""Compiled Tuler-Butcher kernel (eq:TBcrit0, any exponent p >= 1): the damage integral per
bond, trapezoidal, O(1) per bond-step (``atlas.criteria.tuler_butcher.TulerButcherState``,
operation for operation)."""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from atlas.criteria.compiled import register_compiled

#: gs, rates (2, n): damage - D and the rate (u/u_s - 1)_+^p per bond, row side[0] committed
#: (the step's start), the other row the trial (the step's end); side (1,): changed in place
#: by commit, which swaps the rows' roles (a new state per step cost ~7 % of a step here: the
#: reference counts of its arrays); p the exponent; half_dt = dt/2 (the trapezoid's weight)
DamageState = namedtuple("DamageState", ["gs", "rates", "side", "p", "half_dt"])


def state(g, rate, p: float, dt: float) -> DamageState:
    return DamageState(
        np.stack([g, g]), np.stack([rate, rate]), np.zeros(1, np.int64), float(p), 0.5 * dt
    )


@njit(cache=True, error_model="numpy", inline="always")
def rate_of(p, x):
    """(x/u_s - 1)_+^p (p = 2: one multiplication, as the NumPy state)."""
    r = x - 1.0
    if r < 0.0:
        r = 0.0
    if p == 2.0:
        return r * r
    return r**p


@njit(cache=True, error_model="numpy", inline="always")
def _damage(g, g_new, rate, rate_new, p, half_dt, lo, hi, u, square):
    """The trapezoid's step of the damage on [lo, hi); ``square``: p = 2, a constant where it
    is inlined (the loop has no branch on p: LLVM vectorises it). The flag: 0 if some g >= 0,
    else -1, from a count of g >= 0 (an integer sum vectorises, a conditional float did not);
    on views from lo (a loop from 0: no wrap-around of a possibly negative index)."""
    n = max(hi - lo, 0)
    u_, g_, gn_, r_, rn_ = u[lo:hi], g[lo:hi], g_new[lo:hi], rate[lo:hi], rate_new[lo:hi]
    count = 0
    for k in range(n):
        r = u_[k] - 1.0
        if r < 0.0:
            r = 0.0
        if square:
            r = r * r
        elif r > 0.0:  # 0**p = 0 (p >= 1): pow only where the bond is over u_s
            r = r**p
        rn_[k] = r
        x = (r_[k] + r) * half_dt + g_[k]
        gn_[k] = x
        count += x >= 0.0
    return 0.0 if count > 0 else -1.0


@njit(cache=True, error_model="numpy", inline="always")
def trial(cs, lo, hi, top, u):
    s = cs.side[0]
    g, g_new, rate, rate_new = cs.gs[s], cs.gs[1 - s], cs.rates[s], cs.rates[1 - s]
    if cs.p == 2.0:
        hit = _damage(g, g_new, rate, rate_new, cs.p, cs.half_dt, lo, hi, u, True)
    else:
        hit = _damage(g, g_new, rate, rate_new, cs.p, cs.half_dt, lo, hi, u, False)
    return hit, g_new


@njit(cache=True, error_model="numpy")
def start_end(cs, i, u0, v0, u, v, dt):
    s = cs.side[0]
    return cs.gs[s, i], cs.rates[s, i] * dt, rate_of(cs.p, u[i]) * dt


@njit(cache=True, error_model="numpy", inline="always")
def commit(cs, lo, hi, top, u):
    # the trial row becomes the committed one: outside [lo, hi) both rows hold the same values
    cs.side[0] = 1 - cs.side[0]
    return cs


register_compiled(DamageState, trial=trial, start_end=start_end, commit=commit)

"""Compiled Tuler-Butcher kernel (eq:TBcrit0, any exponent p >= 1): the damage integral per
bond, trapezoidal, O(1) per bond-step (``atlas.criteria.tuler_butcher.TulerButcherState``,
operation for operation)."""

from __future__ import annotations

from collections import namedtuple

from numba import njit

from atlas.criteria.compiled import register_compiled

#: g, g_new: damage - D (committed, trial); rate, rate_new: (u/u_s - 1)_+^p at the step's
#: start and end; p the exponent; half_dt = dt/2 (the trapezoid's weight)
DamageState = namedtuple("DamageState", ["g", "g_new", "rate", "rate_new", "p", "half_dt"])


def state(g, rate, p: float, dt: float) -> DamageState:
    return DamageState(g, g.copy(), rate, rate.copy(), float(p), 0.5 * dt)


@njit(cache=True, inline="always")
def rate_of(p, x):
    """(x/u_s - 1)_+^p (p = 2: one multiplication, as the NumPy state)."""
    r = x - 1.0
    if r < 0.0:
        r = 0.0
    if p == 2.0:
        return r * r
    return r**p


@njit(cache=True, inline="always")
def trial(cs, lo, hi, top, u):
    g, g_new, rate, rate_new = cs.g, cs.g_new, cs.rate, cs.rate_new
    p, half_dt = cs.p, cs.half_dt
    hit = -1.0
    for i in range(lo, hi):
        r = rate_of(p, u[i])
        rate_new[i] = r
        x = (rate[i] + r) * half_dt + g[i]
        g_new[i] = x
        if x >= 0.0:
            hit = 0.0
    return hit, g_new


@njit(cache=True)
def start_end(cs, i, u0, v0, u, v, dt):
    return cs.g[i], cs.rate[i] * dt, rate_of(cs.p, u[i]) * dt


@njit(cache=True, inline="always")
def commit(cs, lo, hi, top, u):
    # swap instead of copy: outside [lo, hi) both arrays hold the same values
    return DamageState(cs.g_new, cs.g, cs.rate_new, cs.rate, cs.p, cs.half_dt)


register_compiled(DamageState, trial=trial, start_end=start_end, commit=commit)

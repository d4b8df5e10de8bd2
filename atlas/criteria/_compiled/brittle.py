"""Compiled brittle kernel (eq:idbrit0): g = u - threshold, the threshold u_s (or the
pseudo-instantaneous IT scheme's u_s/Psi(v~, tau), ``_compiled.incubation_pseudo``)."""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from atlas.criteria.compiled import register_compiled
from atlas.criteria.kernels import U_S

#: threshold: the opening at which a bond fails (u_s); g: the trial functional per bond
BrittleState = namedtuple("BrittleState", ["threshold", "g"])


def state(n: int) -> BrittleState:
    return BrittleState(U_S, np.zeros(n))


@njit(cache=True, error_model="numpy", inline="always")
def trial(cs, lo, hi, top, u):
    """The flag: 0 if some g = u - threshold >= 0 on [lo, hi), else -1; and g, written on
    [lo, hi) only where the flag is 0 (the engine reads g only then). Most steps fail no bond:
    the pass only counts the bonds with g >= 0, on a view from lo (a loop from 0: numba's index
    wrap-around for a negative start otherwise kept LLVM from vectorising it), an integer sum
    that vectorises where the conditional assignment of a float flag did not: 20 against 102
    ns for 256 bonds. Both passes are calls without reference counts (_nrt=False: they return
    a number and no view outlives them); inlined, each view was an atomic increment and
    decrement per step."""
    if _count_over(u, lo, hi, cs.threshold) == 0:
        return -1.0, cs.g
    _fill(cs.g, u, lo, hi, cs.threshold)
    return 0.0, cs.g


@njit(cache=True, error_model="numpy", _nrt=False)
def _count_over(u, lo, hi, threshold):
    """The number of bonds of [lo, hi) with u - threshold >= 0."""
    n = max(hi - lo, 0)
    u_ = u[lo : lo + n]
    count = 0
    for k in range(n):
        count += u_[k] - threshold >= 0.0
    return count


@njit(cache=True, error_model="numpy", _nrt=False)
def _fill(g, u, lo, hi, threshold):
    """g = u - threshold on [lo, hi)."""
    n = max(hi - lo, 0)
    u_, g_ = u[lo : lo + n], g[lo : lo + n]
    for k in range(n):
        g_[k] = u_[k] - threshold


@njit(cache=True, error_model="numpy")
def start_end(cs, i, u0, v0, u, v, dt):
    return u0[i] - cs.threshold, v0[i] * dt, v[i] * dt


@njit(cache=True, error_model="numpy", inline="always")
def commit(cs, lo, hi, top, u):
    return cs


register_compiled(BrittleState, trial=trial, start_end=start_end, commit=commit)

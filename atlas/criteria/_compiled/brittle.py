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


@njit(cache=True, inline="always")
def trial(cs, lo, hi, top, u):
    """The flag: 0 if some g = u - threshold >= 0 on [lo, hi), else -1; and g, written on
    [lo, hi) only where the flag is 0 (the engine reads g only then). Most steps fail no bond:
    the compare-only pass ran 0.12 against 0.17 us per step for the pass that also stores g
    (300 bonds); a flag, not the max: the max reduction of floats does not vectorise."""
    g = cs.g
    threshold = cs.threshold
    hit = -1.0
    for i in range(lo, hi):
        if u[i] - threshold >= 0.0:
            hit = 0.0
    if hit >= 0.0:
        for i in range(lo, hi):
            g[i] = u[i] - threshold
    return hit, g


@njit(cache=True)
def start_end(cs, i, u0, v0, u, v, dt):
    return u0[i] - cs.threshold, v0[i] * dt, v[i] * dt


@njit(cache=True, inline="always")
def commit(cs, lo, hi, top, u):
    return cs


register_compiled(BrittleState, trial=trial, start_end=start_end, commit=commit)

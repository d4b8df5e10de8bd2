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
    """g = u - threshold on [lo, hi); the flag is 0 if some g >= 0, else -1 (a flag, not the
    max: the max reduction of floats does not vectorise, the flag does)."""
    g = cs.g
    threshold = cs.threshold
    hit = -1.0
    for i in range(lo, hi):
        x = u[i] - threshold
        g[i] = x
        if x >= 0.0:
            hit = 0.0
    return hit, g


@njit(cache=True)
def start_end(cs, i, u0, v0, u, v, dt):
    return u0[i] - cs.threshold, v0[i] * dt, v[i] * dt


@njit(cache=True, inline="always")
def commit(cs, lo, hi, top, u):
    return cs


register_compiled(BrittleState, trial=trial, start_end=start_end, commit=commit)

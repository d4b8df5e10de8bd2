"""Compiled incubation-time kernel (eq:itor0 scaled by m = tau/dt): the ring buffer of the last
m + 1 samples of u per bond and its running sum, O(1) per bond-step
(``atlas.criteria.incubation.IncubationState``, operation for operation)."""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from atlas.criteria.compiled import register_compiled

#: ring-buffer window sums are re-summed this often (round-off), as in the NumPy state
RESUM = 4096

#: buf (m + 1, n): the window, row k_row the newest sample; S, S_new: window sums (committed,
#: trial); g, g_new: the functional (committed, trial); sig: the trial samples; c_m = m u_s;
#: count: committed steps (the re-summing clock)
IncubationState = namedtuple(
    "IncubationState", ["buf", "S", "S_new", "g", "g_new", "sig", "c_m", "k_row", "count"]
)


def state(buf, S, g, m: int) -> IncubationState:
    """The compiled state from the NumPy state's arrays (newest row 0)."""
    n = S.size
    return IncubationState(buf, S, S.copy(), g, g.copy(), np.zeros(n), m * 1.0, 0, 0)


@njit(cache=True, inline="always")
def update(cs, lo, hi, u, S_from):
    """S_new = S_from - s(t - tau) + s(t) (S_from: the window sum to update), g_new from it;
    the samples into sig. The flag: 0 if some g >= 0, else -1."""
    buf, S_new, g_new, sig = cs.buf, cs.S_new, cs.g_new, cs.sig
    R = buf.shape[0]
    out_k = (cs.k_row + 1) % R
    end_k = (cs.k_row + 2) % R
    c_m = cs.c_m
    hit = -1.0
    for i in range(lo, hi):
        s = u[i]
        sig[i] = s
        Sn = S_from[i]
        Sn -= buf[out_k, i]
        Sn += s
        S_new[i] = Sn
        x = (s + buf[end_k, i]) * -0.5
        x += Sn
        x -= c_m
        g_new[i] = x
        if x >= 0.0:
            hit = 0.0
    return hit


@njit(cache=True, inline="always")
def trial(cs, lo, hi, top, u):
    return update(cs, lo, hi, u, cs.S), cs.g_new


@njit(cache=True)
def start_end(cs, i, u0, v0, u, v, dt):
    # derivative of the window sum: (s(t) - s(t - tau))/dt per unit time, times dt
    buf = cs.buf
    R = buf.shape[0]
    return cs.g[i], u0[i] - buf[(cs.k_row + 1) % R, i], u[i] - buf[(cs.k_row + 2) % R, i]


@njit(cache=True, inline="always")
def accept(cs, lo, hi):
    """The newest samples into the buffer, the trial sums and functional become the state's."""
    buf, sig = cs.buf, cs.sig
    R = buf.shape[0]
    k1 = (cs.k_row + 1) % R
    for i in range(lo, hi):
        buf[k1, i] = sig[i]
    return IncubationState(buf, cs.S_new, cs.S, cs.g_new, cs.g, sig, cs.c_m, k1, cs.count + 1)


@njit(cache=True, inline="always")
def commit(cs, lo, hi, top, u):
    cs = accept(cs, lo, hi)
    if cs.count % RESUM == 0:
        buf, S = cs.buf, cs.S
        R = buf.shape[0]
        for i in range(lo, hi):
            acc = buf[0, i]
            for r in range(1, R):
                acc += buf[r, i]
            S[i] = acc
    return cs


register_compiled(IncubationState, trial=trial, start_end=start_end, commit=commit)

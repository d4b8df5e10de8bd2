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


@njit(cache=True, error_model="numpy", inline="always")
def update(cs, lo, hi, u, S_from):
    """S_new = S_from - s(t - tau) + s(t) (S_from: the window sum to update), g_new from it;
    the samples into sig. The flag: 0 if some g >= 0, else -1. On views from lo (a loop from
    0: numba's wrap-around of a possibly negative index kept LLVM from vectorising it), the
    flag from a count of g >= 0 (an integer sum vectorises, a conditional float did not)."""
    buf = cs.buf
    R = buf.shape[0]
    out_k = (cs.k_row + 1) % R
    end_k = (cs.k_row + 2) % R
    c_m = cs.c_m
    n = max(hi - lo, 0)
    u_, sig_, S_, Sn_, g_ = u[lo:hi], cs.sig[lo:hi], S_from[lo:hi], cs.S_new[lo:hi], cs.g_new[lo:hi]
    out_, end_ = buf[out_k, lo:hi], buf[end_k, lo:hi]
    count = 0
    for k in range(n):
        s = u_[k]
        sig_[k] = s
        Sn = S_[k]
        Sn -= out_[k]
        Sn += s
        Sn_[k] = Sn
        x = (s + end_[k]) * -0.5
        x += Sn
        x -= c_m
        g_[k] = x
        count += x >= 0.0
    return 0.0 if count > 0 else -1.0


@njit(cache=True, error_model="numpy", inline="always")
def trial(cs, lo, hi, top, u):
    return update(cs, lo, hi, u, cs.S), cs.g_new


@njit(cache=True, error_model="numpy")
def start_end(cs, i, u0, v0, u, v, dt):
    # derivative of the window sum: (s(t) - s(t - tau))/dt per unit time, times dt
    buf = cs.buf
    R = buf.shape[0]
    return cs.g[i], u0[i] - buf[(cs.k_row + 1) % R, i], u[i] - buf[(cs.k_row + 2) % R, i]


@njit(cache=True, error_model="numpy", inline="always")
def accept(cs, lo, hi):
    """The newest samples into the buffer, the trial sums and functional become the state's."""
    buf, sig = cs.buf, cs.sig
    R = buf.shape[0]
    k1 = (cs.k_row + 1) % R
    row, sig_ = buf[k1, lo:hi], sig[lo:hi]  # views: a loop from 0 (see update)
    for k in range(max(hi - lo, 0)):
        row[k] = sig_[k]
    return IncubationState(buf, cs.S_new, cs.S, cs.g_new, cs.g, sig, cs.c_m, k1, cs.count + 1)


@njit(cache=True, error_model="numpy", inline="always")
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

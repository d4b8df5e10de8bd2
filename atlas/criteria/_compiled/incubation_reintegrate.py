"""Compiled re-integrating incubation-time kernel: the window sum of eq:itor0 exact to rounding
once, a compensated pair Sh + Sl advanced by the newest sample and the one leaving the window,
O(1) per bond-step (``atlas.criteria.incubation_reintegrate.ReintegrateState``, operation for
operation; its module docstring has the accuracy argument).

One pass per bond reads the samples' ring once (the row leaving the window; the next row, its
successor, is read again the step after, from the cache) and writes the pair and g: the trial
and commit of 240 bonds at m = 500 took 0.26 us per step against 1.45 for the two passes over
the prefix sums' rings they replace (three rows of 8 MB rings from m steps back). The loops
index views that start at lo (a range from 0: numba's index wrap-around for negative indices
otherwise made LLVM use gathers and scatters), and the flag is a count of g >= 0 (an integer sum
vectorises; the conditional assignment of a float did not)."""

from __future__ import annotations

from collections import namedtuple

from numba import njit

from atlas.criteria._compiled.incubation import start_end
from atlas.criteria.compiled import register_compiled

#: buf (m + 1, n): the samples' ring (``IncubationState``'s layout; row k_row the newest); Sh,
#: Sl: the window sums' compensated pairs (committed), Sh_new, Sl_new: the trial's; g, g_new: the
#: functional (committed, trial); c_m = m u_s; count: committed steps
ReintegrateState = namedtuple(
    "ReintegrateState",
    ["buf", "Sh", "Sl", "Sh_new", "Sl_new", "g", "g_new", "c_m", "k_row", "count"],
)


def state(buf, Sh, Sl, g, m: int) -> ReintegrateState:
    """The compiled state from the NumPy state's arrays (samples' newest row 0, no step yet)."""
    return ReintegrateState(buf, Sh, Sl, Sh.copy(), Sl.copy(), g, g.copy(), m * 1.0, 0, 0)


@njit(cache=True, error_model="numpy", inline="always")
def _advance(sh, sl, s, q):
    """``window_add``: (sh, sl) + s - q, renormalised; returns (H, L)."""
    h = sh + s  # TwoSum(sh, s) = h + e exactly
    bb = h - sh
    e = (sh - (h - bb)) + (s - bb)
    h2 = h - q  # TwoSum(h, -q) = h2 + e2 exactly
    b2 = h2 - h
    e2 = (h - (h2 - b2)) + (-q - b2)
    lo_ = sl + (e + e2)
    H = h2 + lo_  # renormalised: |L| <= ulp(H)/2
    return H, lo_ - (H - h2)


@njit(cache=True, error_model="numpy", inline="always")
def trial(cs, lo, hi, top, u):
    """The pairs on [lo, top) (every bond that moves: a bond's sum must not miss a step), and
    g = S - (s_j + s_(j-m))/2 - m u_s on [lo, hi), S = Sh rounded once."""
    buf = cs.buf
    R = buf.shape[0]
    out_k = (cs.k_row + 1) % R  # s_(j-m-1), leaving the window
    end_k = (cs.k_row + 2) % R  # s_(j-m)
    c_m = cs.c_m
    n = max(hi - lo, 0)
    s_, q_, e_ = u[lo:hi], buf[out_k, lo:hi], buf[end_k, lo:hi]
    sh_, sl_, hn_, ln_ = cs.Sh[lo:hi], cs.Sl[lo:hi], cs.Sh_new[lo:hi], cs.Sl_new[lo:hi]
    g_ = cs.g_new[lo:hi]
    count = 0
    for k in range(n):
        s = s_[k]
        H, L = _advance(sh_[k], sl_[k], s, q_[k])
        hn_[k] = H
        ln_[k] = L
        x = (s + e_[k]) * -0.5
        x += H
        x -= c_m
        g_[k] = x
        count += x >= 0.0
    b = max(hi, lo)  # the moving bonds beyond the window: their sums only
    s_, q_ = u[b:top], buf[out_k, b:top]
    sh_, sl_, hn_, ln_ = cs.Sh[b:top], cs.Sl[b:top], cs.Sh_new[b:top], cs.Sl_new[b:top]
    for k in range(max(top - b, 0)):
        H, L = _advance(sh_[k], sl_[k], s_[k], q_[k])
        hn_[k] = H
        ln_[k] = L
    return (0.0 if count > 0 else -1.0), cs.g_new


@njit(cache=True, error_model="numpy", inline="always")
def commit(cs, lo, hi, top, u):
    """The newest samples into the ring (u: the step's final elongations, those of the last
    trial), the trial's sums and functional become the state's."""
    buf = cs.buf
    R = buf.shape[0]
    k1 = (cs.k_row + 1) % R
    row, s_ = buf[k1, lo:top], u[lo:top]
    for k in range(max(top - lo, 0)):
        row[k] = s_[k]
    return ReintegrateState(
        buf, cs.Sh_new, cs.Sl_new, cs.Sh, cs.Sl, cs.g_new, cs.g, cs.c_m, k1, cs.count + 1
    )


register_compiled(ReintegrateState, trial=trial, start_end=start_end, commit=commit)

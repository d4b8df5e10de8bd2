"""Compiled re-integrating incubation-time kernel: the window sum of eq:itor0 as the difference
of two compensated prefix sums of the stored history, P_j - P_(j-m-1), O(1) per bond-step
(``atlas.criteria.incubation_reintegrate.ReintegrateState``, operation for operation).

P_j = s_(-m) + ... + s_j is kept as an unevaluated sum hi + lo of two doubles (Knuth's TwoSum,
then Dekker's renormalisation): each addition is exact to ~2^-106 |P|, so the difference is
the window's sum rounded once, not a running sum whose round-off accumulates. The running-sum
kernel (``_compiled.incubation``) is measured against it."""

from __future__ import annotations

from collections import namedtuple

from numba import njit

from atlas.criteria._compiled.incubation import start_end
from atlas.criteria.compiled import register_compiled

#: buf (m + 1, n): the samples' ring (``IncubationState``'s layout; row k_row the newest); Ph,
#: Pl (m + 2, n): the prefix sums' ring, row j % (m + 2) holding P_j = Ph + Pl; g, g_new: the
#: functional (committed, trial); sig: the trial samples; c_m = m u_s; count: committed steps
ReintegrateState = namedtuple(
    "ReintegrateState", ["buf", "Ph", "Pl", "g", "g_new", "sig", "c_m", "k_row", "count"]
)


def state(buf, Ph, Pl, g, m: int) -> ReintegrateState:
    """The compiled state from the NumPy state's arrays (samples' newest row 0, no step yet)."""
    return ReintegrateState(buf, Ph, Pl, g, g.copy(), buf[0].copy(), m * 1.0, 0, 0)


@njit(cache=True, inline="always")
def trial(cs, lo, hi, top, u):
    """P_j on [lo, top) (every bond that moves: a bond's prefix must not miss a step), then
    g = (P_j - P_(j-m-1)) - (s_j + s_(j-m))/2 - m u_s on [lo, hi)."""
    buf, Ph, Pl, g_new, sig = cs.buf, cs.Ph, cs.Pl, cs.g_new, cs.sig
    R = buf.shape[0]
    Rp = Ph.shape[0]
    end_k = (cs.k_row + 2) % R  # s_(j-m)
    jp = cs.count % Rp  # P_(j-1)
    jn = (cs.count + 1) % Rp  # P_j
    jo = (cs.count + 2) % Rp  # P_(j-m-1)
    for i in range(lo, top):
        s = u[i]
        sig[i] = s
        a = Ph[jp, i]
        h = a + s  # TwoSum(a, s) = h + e exactly
        bb = h - a
        e = (a - (h - bb)) + (s - bb)
        lo_ = Pl[jp, i] + e
        H = h + lo_  # renormalised: |L| <= ulp(H)/2
        Ph[jn, i] = H
        Pl[jn, i] = lo_ - (H - h)
    c_m = cs.c_m
    hit = -1.0
    for i in range(lo, hi):
        H = Ph[jn, i]
        oh = Ph[jo, i]
        d = H - oh  # TwoSum(H, -oh) = d + ed exactly
        dd = d - H
        ed = (H - (d - dd)) + (-oh - dd)
        Sn = d + (ed + (Pl[jn, i] - Pl[jo, i]))
        x = (sig[i] + buf[end_k, i]) * -0.5
        x += Sn
        x -= c_m
        g_new[i] = x
        if x >= 0.0:
            hit = 0.0
    return hit, g_new


@njit(cache=True, inline="always")
def commit(cs, lo, hi, top, u):
    """The newest samples into the ring (the prefix row is written by the trial)."""
    buf, sig = cs.buf, cs.sig
    R = buf.shape[0]
    k1 = (cs.k_row + 1) % R
    for i in range(lo, top):
        buf[k1, i] = sig[i]
    return ReintegrateState(buf, cs.Ph, cs.Pl, cs.g_new, cs.g, sig, cs.c_m, k1, cs.count + 1)


register_compiled(ReintegrateState, trial=trial, start_end=start_end, commit=commit)

"""The incubation-time criterion with a re-integrating simulator kernel: the reference of the
ring buffer.

Its steady states are the incubation-time criterion's (``atlas.criteria.incubation``: the same
functional, cube and link functional); what differs is the time-domain kernel. It integrates the
stored history afresh every step instead of updating a running sum: the window sum over the last
tau is the difference P_j - P_(j-m-1) of two prefix sums of the samples (m = tau/dt), each kept
as a compensated pair of doubles (TwoSum), so the window sum is the exact sum of its m + 1
samples rounded once (to ~2^-106 |P| besides) whatever the length of the run, in O(1) per
bond-step. The running sum of the ring buffer (re-summed every 4096 steps) gathers round-off of
~m eps per re-summing period instead; the two place failures at the same times to round-off,
which is what this kernel measures. No cube of its own.

Units: tau in 1/v_c.
"""

from __future__ import annotations

import numpy as np

from atlas.criteria.incubation import (
    INCUBATION,
    IncubationKernel,
    IncubationTime,
    incubation_past,
    rest_window,
)
from atlas.criteria.kernels import U_S, no_extra, steps_per

__all__ = ["INCUBATION_REINTEGRATE", "IncubationReintegrate", "ReintegrateKernel"]


def two_sum_add(hi, lo, s):
    """(hi, lo) + s as a renormalised pair: TwoSum(hi, s) = h + e exactly (Knuth), lo + e
    folded in (Dekker's FastTwoSum). Arrays or scalars; the compiled kernel's operations."""
    h = hi + s
    bb = h - hi
    e = (hi - (h - bb)) + (s - bb)
    lo = lo + e
    H = h + lo
    return H, lo - (H - h)


def two_sum_difference(ah, al, bh, bl):
    """(ah + al) - (bh + bl) rounded once to a double (to ~2^-106 |a| besides)."""
    d = ah - bh
    dd = d - ah
    ed = (ah - (d - dd)) + (-bh - dd)
    return d + (ed + (al - bl))


def prefix_rings(buf):
    """(Ph, Pl) (m + 2, n): the prefix sums P_k = s_(-m) + ... + s_k, k = -m..0, of the
    samples' ring ``buf`` (m + 1, n; row (-q) mod (m + 1) holds t = -q dt), row k mod (m + 2)."""
    R, n = buf.shape
    m = R - 1
    Rp = m + 2
    Ph, Pl = np.zeros((Rp, n)), np.zeros((Rp, n))
    h, lo = buf[(-m) % R].copy(), np.zeros(n)
    Ph[(-m) % Rp] = h
    for k in range(-m + 1, 1):
        h, lo = two_sum_add(h, lo, buf[k % R])
        Ph[k % Rp], Pl[k % Rp] = h, lo
    return Ph, Pl


class ReintegrateState:
    """The window of eq:itor0 integrated afresh each step from the stored history: the
    trapezoidal integral dt (S - (u(t) + u(t - tau))/2), S = P_j - P_(j-m-1) the exact sum of
    the window's m + 1 samples rounded once (module docstring), O(1) per bond-step.

    Every bond from the window's start on has its prefix advanced every step (a bond at rest
    has w = 0: its prefix stays 0, as in the compiled kernel, which skips it), so a bond that
    enters the criterion window carries its whole history. Scaled by m like ``IncubationState``:
    g = S - (u(t) + u(t - tau))/2 - m u_s.
    """

    def __init__(self, n, u_init, dt, tau, past=None):
        m = steps_per(tau, dt)
        self.m, self.rows = m, m + 1
        self.k = 0  # row of the newest sample
        self.count = 0  # committed steps: P_count in row count mod (m + 2)
        self.c = m * U_S
        if past is None:
            self.buf, _, self.g = rest_window(u_init, m)
        else:  # the window over [-tau, 0] holds the given past
            self.buf, _, self.g = incubation_past(past, n, u_init, dt, m)
        self.Ph, self.Pl = prefix_rings(self.buf)
        self.g_new = self.g.copy()

    def trial(self, u, v, lo, hi):
        Rp = self.m + 2
        jn, jo = (self.count + 1) % Rp, (self.count + 2) % Rp
        s = u[lo:]
        jp = self.count % Rp
        H, L = two_sum_add(self.Ph[jp, lo:], self.Pl[jp, lo:], s)
        self.Ph[jn, lo:], self.Pl[jn, lo:] = H, L
        w = hi - lo
        Sn = two_sum_difference(H[:w], L[:w], self.Ph[jo, lo:hi], self.Pl[jo, lo:hi])
        end_row = self.buf[(self.k + 2) % self.rows, lo:hi]  # sample t_{n+1-m}
        gn = self.g_new[lo:hi]
        np.add(s[:w], end_row, out=gn)
        gn *= -0.5
        gn += Sn
        gn -= self.c
        return gn

    def start(self, idx, u0, v0, dt):
        # derivative of the window sum: (u(t) - u(t - tau))/dt per unit time, times dt
        return self.g[idx], u0[idx] - self.buf[(self.k + 1) % self.rows, idx]

    def end_deriv(self, idx, u, v, dt):
        return u[idx] - self.buf[(self.k + 2) % self.rows, idx]

    def commit(self, u, v, lo, hi):
        k1 = (self.k + 1) % self.rows
        self.buf[k1, lo:] = u[lo:]
        self.g, self.g_new = self.g_new, self.g
        self.k = k1
        self.count += 1

    def on_failure(self, i, t, history):
        pass


class ReintegrateKernel(IncubationKernel):
    name = "incubation_reintegrate"
    state_class = ReintegrateState

    def compiled_state(self, n, u_init, dt, past=None):
        from atlas.criteria._compiled import incubation_reintegrate  # lazy on purpose: numba

        buf, _, g, m = self.window(n, u_init, dt, past)
        return incubation_reintegrate.state(buf, *prefix_rings(buf), g, m)


class IncubationReintegrate(IncubationTime):
    """The incubation-time criterion, simulated with the re-integrating kernel."""

    name = "incubation_reintegrate"
    label = "IT (re-integrated)"
    long_name = "incubation time, re-integrating simulator kernel"
    has_cube = False

    @property
    def steady_criterion(self):
        return INCUBATION

    def kernel(self, tau=None, **params):
        no_extra(self.name, params, ("tau",))
        return ReintegrateKernel(tau)


INCUBATION_REINTEGRATE = IncubationReintegrate()

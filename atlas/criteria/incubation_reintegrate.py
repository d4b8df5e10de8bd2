"""The incubation-time criterion with a re-integrating simulator kernel: the reference of the
ring buffer.

Its steady states are the incubation-time criterion's (``atlas.criteria.incubation``: the same
functional, cube and link functional); what differs is the time-domain kernel. Its window sum
over the last tau (m + 1 samples, m = tau/dt) is the exact sum of the window's samples rounded
once, whatever the length of the run, in O(1) per bond-step: the sum is kept as a compensated
pair of doubles S = Sh + Sl, and each step adds the newest sample and takes off the one that
leaves the window by two exact TwoSums (Knuth), their error terms folded into Sl and the pair
renormalised (Dekker). The only roundings are the two in the low part, under u^2 (|S| + 2
|S + s|) per step (u = 2^-53; the renormalisation is exact), so after K steps the pair is
within ~3 K u^2 max|S| of the exact window sum, far below the half ulp of S that rounding it
once costs. The earlier form, the difference P_j - P_(j-m-1) of two compensated prefix sums of
the whole history, had the same structure with the history's sum |P| ~ K/m |S| in place of
|S|: it is the less accurate of the two (measured on the QUICK runs of tau = 2 and 5, 3.8e6
window sums each: where the two differ, 860 and 382 times, the prefix form is the one off the
correctly rounded sum every time), and it read three rows of rings from m steps back where
this reads one. The running sum of the ring buffer
(re-summed every 4096 steps) gathers round-off of ~m eps per re-summing period instead; the two
place failures at the same times to round-off, which is what this kernel measures. No cube of
its own.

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
    folded in (Dekker's FastTwoSum). Arrays or scalars."""
    h = hi + s
    bb = h - hi
    e = (hi - (h - bb)) + (s - bb)
    lo = lo + e
    H = h + lo
    return H, lo - (H - h)


def window_add(hi, lo, s, q):
    """(hi, lo) + s - q as a renormalised pair: TwoSum(hi, s) = h + e and TwoSum(h, -q) =
    h2 + e2 exactly, lo + (e + e2) folded in, then FastTwoSum(h2, .). hi is the pair rounded
    once. Arrays or scalars; the compiled kernel's operations, in its order."""
    h = hi + s
    bb = h - hi
    e = (hi - (h - bb)) + (s - bb)
    h2 = h - q
    b2 = h2 - h
    e2 = (h - (h2 - b2)) + (-q - b2)
    lo = lo + (e + e2)
    H = h2 + lo
    return H, lo - (H - h2)


def window_pair(buf):
    """(Sh, Sl): the compensated sum of the samples' ring ``buf`` (m + 1, n; row (-q) mod
    (m + 1) holds t = -q dt), added oldest first."""
    R, n = buf.shape
    h, lo = buf[(-(R - 1)) % R].copy(), np.zeros(n)
    for k in range(-(R - 1) + 1, 1):
        h, lo = two_sum_add(h, lo, buf[k % R])
    return h, lo


class ReintegrateState:
    """The window of eq:itor0 integrated exactly each step: the trapezoidal integral
    dt (S - (u(t) + u(t - tau))/2), S the exact sum of the window's m + 1 samples rounded once
    (module docstring), O(1) per bond-step.

    Every bond from the window's start on has its sum advanced every step (a bond at rest has
    w = 0: its sum stays 0, as in the compiled kernel, which skips it), so a bond that enters
    the criterion window carries its whole history. Scaled by m like ``IncubationState``:
    g = S - (u(t) + u(t - tau))/2 - m u_s.
    """

    def __init__(self, n, u_init, dt, tau, past=None):
        m = steps_per(tau, dt)
        self.m, self.rows = m, m + 1
        self.k = 0  # row of the newest sample
        self.c = m * U_S
        if past is None:
            self.buf, _, self.g = rest_window(u_init, m)
        else:  # the window over [-tau, 0] holds the given past
            self.buf, _, self.g = incubation_past(past, n, u_init, dt, m)
        self.Sh, self.Sl = window_pair(self.buf)
        self.Sh_new, self.Sl_new = self.Sh.copy(), self.Sl.copy()
        self.g_new = self.g.copy()

    def trial(self, u, v, lo, hi):
        s = u[lo:]
        out_row = self.buf[(self.k + 1) % self.rows, lo:]  # sample t_{n-m}: leaves the window
        H, L = window_add(self.Sh[lo:], self.Sl[lo:], s, out_row)
        self.Sh_new[lo:], self.Sl_new[lo:] = H, L
        w = hi - lo
        end_row = self.buf[(self.k + 2) % self.rows, lo:hi]  # sample t_{n+1-m}
        gn = self.g_new[lo:hi]
        np.add(s[:w], end_row, out=gn)
        gn *= -0.5
        gn += H[:w]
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
        self.Sh, self.Sh_new = self.Sh_new, self.Sh
        self.Sl, self.Sl_new = self.Sl_new, self.Sl
        self.k = k1

    def on_failure(self, i, t, history):
        pass


class ReintegrateKernel(IncubationKernel):
    name = "incubation_reintegrate"
    state_class = ReintegrateState

    def compiled_state(self, n, u_init, dt, past=None):
        from atlas.criteria._compiled import incubation_reintegrate  # lazy on purpose: numba

        buf, _, g, m = self.window(n, u_init, dt, past)
        return incubation_reintegrate.state(buf, *window_pair(buf), g, m)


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

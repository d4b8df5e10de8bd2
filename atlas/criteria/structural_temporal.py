"""Structural-temporal criterion (Petrov & Morozov) on the steady profile; IT is its d -> 0 case.

A bond fails when the mean over the last tau of its elongation, itself averaged over a
structural length d ahead of it, reaches u_s. In the steady state (eta = x - v t) the bond now at
eta' > 0 has seen, over the last tau, the space means over [eta, eta + d] for eta in
[eta', eta' + v tau], so the tip bond fails when

    Psi_ST(v; tau, d) = (1/(v tau d)) int_0^{v tau} int_0^d w(eta + s) ds d eta = u_s/u0

and the state is admissible iff Psi_ST > 0 and the same double mean started at any eta' > 0,
m(eta') = (1/(L d)) int_{eta'}^{eta'+L} int_0^d w(eta + s) ds d eta (L = v tau), stays below
Psi_ST (the far field included: a wave A cos(k eta + phi) averages to at most
A |sinc(k L/2)| |sinc(k d/2)|). d -> 0 is the incubation-time criterion (eq:itchain), tau -> 0
Novozhilov's spatial mean (1/d) int_0^d w = W(d)/d.

With W = int_0 w and Q = int_0 W the double integral is a closed combination,

    L d m(eta') = Q(eta' + L + d) - Q(eta' + d) - Q(eta' + L) + Q(eta'),

and Q is the exact integral of the cubic Hermite interpolant of the stored (W, w) samples (per
cell h [(W_i + W_(i+1))/2 + h (w_i - w_(i+1))/12], the Euler-Maclaurin-corrected trapezoid),
so Psi_ST and m carry only the samples' own W error (<= step^4 max|w'''|/384). Rounding in the
combination is ~1e-15 max|Q| / (L d): keep L d >~ 1e-8.

Units: tau in 1/v_c, d and eta in lattice spacings, v in v_c. The samples must hold the
longest window: v tau + d <= extent - 10 (the far field is bounded beyond the samples).

Its simulator kernel (``StructuralTemporalKernel``; compiled in
``atlas.criteria._compiled.structural_temporal``) and its link functional (the IT window sup of
the d-smoothed link elongation) live here.

The spatial mean over d in the simulator
----------------------------------------
The chain has displacements at the masses only, and the steady profile varies within one
spacing: the mean over the piecewise-cubic interpolant of the masses i, i+1, ... differs from
(1/d) int_0^d w(eta + s) ds by 1-15 % in Psi_ST at v = 0.2-0.5 (measured while writing the
kernel), far outside the 0.5 % the steady speeds must meet. The kernel therefore uses the
space-time equivalence of the steady state, u(x_i + s, t) = u_i(t - s/v): the mean over d ahead
of bond i is its own mean over the last l = d/v, with v the crack speed estimated from the
failures (as in the paper's pseudo-instantaneous IT scheme). In a steady state at speed v this
is exactly Psi_ST(v; tau, d) above; d -> 0 gives the incubation criterion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from atlas.core.validation import as_positive
from atlas.criteria._compiled import structural_temporal  # lazy on purpose: numba
from atlas.criteria.base import Criterion, Evaluation, Parameter
from atlas.criteria.kernels import (
    U_S,
    FailureSpeedEstimate,
    KernelSpec,
    hermite,
    no_extra,
    past_samples,
    positive,
    span_of,
    steps_per,
)
from atlas.steady.energy import as_lattice_speeds
from atlas.steady.samples import AheadSamples, ahead_samples

__all__ = [
    "STRUCTURAL_TEMPORAL",
    "StructuralTemporal",
    "psi_structural",
    "structural_temporal_admissible",
    "structural_temporal_from_samples",
    "double_mean_excess",
    "window_span_limit",
    "StructuralTemporalKernel",
    "StructuralTemporalState",
    "structural_past",
]

#: screening step of the double means in eta' (lattice spacings) and the margin below Psi
#: within which screened maxima are refined by golden section (as for the IT criterion)
SCREEN_STEP = 1.0 / 64.0
SCREEN_MARGIN = 1e-3
#: the samples' last FAR_MARGIN spacings are where the far-field bound is measured
FAR_MARGIN = 10.0
#: the simulator's crack-speed estimate: its floor (v_c) and relaxation (FailureSpeedEstimate)
V_FLOOR = 0.05
GRACE = 1.5
#: screening stride (grid points) of the link windows of the d-smoothed elongation: every
#: screened local maximum within the sampling bound (stride h)^2 max|m''|/8 of the best is
#: refined by golden section on a bracket of two screening steps. The golden section assumes
#: one maximum per bracket; where the window mean oscillates on a shorter scale (the lowest
#: speeds: features of width ~v) a wide bracket can hold several and the section may settle
#: on a lower one. Measured on the default grid against stride 1: rho* with stride 4 was low
#: by up to 1.8e-3 (v = 0.02; <= 1e-6 elsewhere), with stride 2 within 2.9e-8 everywhere, at
#: the same cost (17.8 s against 17.1 s CPU for 961 speeds)
LINK_STRIDE = 2
#: golden-section steps of the link refinement: the bracket of two screening steps (1/8)
#: shrinks to 1/8 0.618^14 = 1.5e-4, so a maximum errs by at most max|m''| (1.5e-4)^2/8 ~
#: 3e-9 max|m''|. Measured on the default grid against 24 steps: rho* lower by <= 3.7e-8
#: (relative 7e-9), the size of the screening stride's own effect (2.9e-8, above) and far
#: inside the functional's accuracy against a dense double mean (2e-5); 22 % less CPU for the
#: structural-temporal links (the costliest of them)
LINK_GOLDEN_STEPS = 14


def window_span_limit(s: AheadSamples) -> float:
    """Longest v tau + d (lattice spacings) the samples allow: extent - 10."""
    return s.extent - FAR_MARGIN


def _check_span(s: AheadSamples, L: np.ndarray, d: np.ndarray) -> None:
    top = window_span_limit(s)
    span = L[:, None] + d[None, :]
    if np.any(span > top):
        i, j = np.unravel_index(np.argmax(span), span.shape)
        raise ValueError(
            f"structural_temporal: v*tau + d must stay <= {top:g} lattice spacings (samples "
            f"to eta = {s.extent:g} minus the far-field margin {FAR_MARGIN:g}); got "
            f"tau = {L[i] / s.v:g}, d = {d[j]:g} at v = {s.v:g}"
        )


@dataclass(frozen=True, eq=False)
class _QTable:
    """Q = int_0 W at the nodes and, per cell, the Horner coefficients of the integral of the
    cubic Hermite W: Q(x) = Q_i + u (c1 + u (c2 + u (c3 + u c4))), u = x/h - i."""

    step: float
    nodes: np.ndarray
    coef: np.ndarray  # (4, ncells): c1..c4, the step folded in


def _Q_table(s: AheadSamples) -> _QTable:
    """Exact integrals of the cubic Hermite cells of W on (W, w): per cell
    h [(W_i + W_(i+1))/2 + h (w_i - w_(i+1))/12] (the Euler-Maclaurin-corrected trapezoid)."""
    h = s.step
    y0, y1 = s.W[:-1], s.W[1:]
    d0, d1 = s.w[:-1] * h, s.w[1:] * h
    a = 2 * (y0 - y1) + d0 + d1  # W(u) = a u^3 + b u^2 + d0 u + y0 in the cell
    b = 3 * (y1 - y0) - 2 * d0 - d1
    cells = h * (0.5 * (y0 + y1) + (d0 - d1) / 12.0)
    return _QTable(
        step=h,
        nodes=np.concatenate([[0.0], np.cumsum(cells)]),
        coef=h * np.array([y0, d0 / 2.0, b / 3.0, a / 4.0]),
    )


def _Q_at(q: _QTable, x) -> np.ndarray:
    """Q(x) = int_0^x W for 0 <= x <= extent."""
    t = np.asarray(x, dtype=float) / q.step
    i = np.clip(np.floor(t).astype(np.intp), 0, q.coef.shape[1] - 1)
    u = t - i
    c = q.coef
    return q.nodes[i] + u * (c[0, i] + u * (c[1, i] + u * (c[2, i] + u * c[3, i])))


@njit(cache=True, inline="always")
def _Q_node_offset(nodes, coef, step, node, offset):
    """Q(node h + offset), the cell shift and fraction taken from the offset alone (node h
    is a cell boundary), so only the gathers depend on the node."""
    t = offset / step
    j = np.int64(np.floor(t))
    u = t - j
    i = min(node + j, coef.shape[1] - 1)
    if i < node + j:  # x = extent: the last cell's end
        u = 1.0
    return nodes[i] + u * (coef[0, i] + u * (coef[1, i] + u * (coef[2, i] + u * coef[3, i])))


@njit(cache=True)
def _screen_double_means(nodes, coef, step, idx, L, d):
    """Per pair (L_r, d_r): the largest interior local maximum of the screened double mean
    m(idx h) (-inf if none) and its position in idx (the first of equal maxima). Compiled,
    one row at a time: the numbers of the NumPy (pairs x points) form it replaced, bit for
    bit (tests/criteria/test_structural_temporal.py), without its matrices."""
    best = np.empty(L.size)
    where = np.empty(L.size, np.int64)
    m = np.empty(idx.size)
    for r in range(L.size):
        Lr, dr = L[r], d[r]
        scale = Lr * dr
        for p in range(idx.size):
            n = idx[p]
            m[p] = (
                _Q_node_offset(nodes, coef, step, n, Lr + dr)
                - _Q_node_offset(nodes, coef, step, n, dr)
                - _Q_node_offset(nodes, coef, step, n, Lr)
                + nodes[n]
            ) / scale
        top, at = -np.inf, 1
        for p in range(1, idx.size - 1):
            x = m[p]
            cand = x if (x >= m[p - 1] and x >= m[p + 1]) else -np.inf
            if top != top:  # np.argmax stops at the first NaN
                break
            if cand > top or cand != cand:
                top, at = cand, p
        best[r] = top
        where[r] = at
    return best, where


@njit(cache=True, inline="always")
def _Q_point(nodes, coef, step, x):
    """``_Q_at`` at one point, compiled (the same operations)."""
    t = x / step
    i = min(max(np.int64(np.floor(t)), 0), coef.shape[1] - 1)
    u = t - i
    return nodes[i] + u * (coef[0, i] + u * (coef[1, i] + u * (coef[2, i] + u * coef[3, i])))


@njit(cache=True, inline="always")
def _double_mean_point(nodes, coef, step, e, L, d):
    """``_double_mean`` at one point, compiled (the same operations)."""
    return (
        _Q_point(nodes, coef, step, e + L + d)
        - _Q_point(nodes, coef, step, e + d)
        - _Q_point(nodes, coef, step, e + L)
        + _Q_point(nodes, coef, step, e)
    ) / (L * d)


@njit(cache=True)
def _golden_double_means(nodes, coef, step, a, b, L, d, steps, g):
    """max of the double mean found by golden section on each bracket [a, b] (both interior
    points re-evaluated every step): the compiled refinement of double_mean_excess, the
    numbers of its former NumPy loop."""
    out = np.empty(a.size)
    for r in range(a.size):
        lo, hi, Lr, dr = a[r], b[r], L[r], d[r]
        c, e = hi - g * (hi - lo), lo + g * (hi - lo)
        fc = _double_mean_point(nodes, coef, step, c, Lr, dr)
        fe = _double_mean_point(nodes, coef, step, e, Lr, dr)
        for _ in range(steps):
            if fc > fe:
                hi = e
            else:
                lo = c
            c, e = hi - g * (hi - lo), lo + g * (hi - lo)
            fc = _double_mean_point(nodes, coef, step, c, Lr, dr)
            fe = _double_mean_point(nodes, coef, step, e, Lr, dr)
        out[r] = np.nan if (fc != fc or fe != fe) else (fc if fc >= fe else fe)
    return out


def _double_mean(q: _QTable, e, L, d):
    """m(e) = [Q(e + L + d) - Q(e + d) - Q(e + L) + Q(e)] / (L d) (broadcasting)."""
    return (_Q_at(q, e + L + d) - _Q_at(q, e + d) - _Q_at(q, e + L) + _Q_at(q, e)) / (L * d)


def far_double_mean_sup(s: AheadSamples, L, d) -> np.ndarray:
    """sup over far eta' of the double mean for each (L, d) pair (equal-length arrays): a
    wave A cos(k eta + phi) averages over the window L and the length d to at most
    A |sinc(k L/2)| |sinc(k d/2)|; the remainder bound is added."""
    L = np.atleast_1d(np.asarray(L, dtype=float))
    d = np.atleast_1d(np.asarray(d, dtype=float))
    if s.wave_k.size == 0:
        return np.full(L.shape, s.remainder_bound)
    fl = np.abs(np.sinc(0.5 * L[:, None] * s.wave_k[None, :] / np.pi))
    fd = np.abs(np.sinc(0.5 * d[:, None] * s.wave_k[None, :] / np.pi))
    return (fl * fd) @ s.wave_amp + s.remainder_bound


def double_mean_excess(s: AheadSamples, L, d, psi_vals) -> np.ndarray:
    """Admissibility margin per (L, d) pair (1-D arrays of equal length): max over eta' > 0 of
    m(eta') - Psi_ST, far field included. Negative means admissible (besides Psi_ST > 0).

    As for the IT criterion (atlas.criteria.incubation.window_mean_excess): m is screened on a
    SCREEN_STEP grid of eta' (only where sup_{eta >= eta'} w can still reach Psi_ST), interior
    maxima within SCREEN_MARGIN of Psi_ST are refined by golden section; the sign is always
    decided, the value is the true maximum only near zero. At the tip m(0) = Psi_ST and
    m'(0+) = [W(L + d) - W(L) - W(d)]/(L d): m'(0+) >= 0 means m rises above Psi_ST just ahead.
    """
    L = np.atleast_1d(np.asarray(L, dtype=float))
    d = np.atleast_1d(np.asarray(d, dtype=float))
    psi_vals = np.atleast_1d(np.asarray(psi_vals, dtype=float))
    q = _Q_table(s)
    stride = max(1, int(round(SCREEN_STEP / s.step)))
    # per pair, only eta' where sup_{eta >= eta'} w can still reach its Psi_ST matter; pairs
    # are screened in groups of similar reach (most reach a few spacings, the few with Psi_ST
    # below the waves' amplitude the whole samples), windows inside the samples
    run_sup = np.maximum.accumulate(s.w[::-1])[::-1]
    reach = np.searchsorted(-run_sup, -(psi_vals - SCREEN_MARGIN), side="right") + 1
    n_top = ((s.extent - (L + d)) / s.step).astype(np.intp)
    nx_row = np.maximum(np.minimum(n_top, reach + 1), 4 * stride)
    group = np.ceil(np.log2(nx_row / stride)).astype(int)
    best = np.empty(L.size)
    j = np.empty(L.size, dtype=np.intp)
    for g_id in np.unique(group):
        rows = np.flatnonzero(group == g_id)
        idx = np.arange(1, int(nx_row[rows].max()), stride)
        best[rows], jg = _screen_double_means(q.nodes, q.coef, q.step, idx, L[rows], d[rows])
        j[rows] = idx[jg]  # node index of the screened maximum
    need = best > psi_vals - SCREEN_MARGIN
    if np.any(need):
        rows = np.flatnonzero(need)
        a, b = (j[rows] - stride) * s.step, (j[rows] + stride) * s.step
        g = 0.5 * (np.sqrt(5.0) - 1.0)
        # 40 steps: the bracket shrinks to 2^-5 * 0.618^40 ~ 1e-10
        top = _golden_double_means(
            q.nodes, q.coef, float(q.step), a, b, L[rows], d[rows], 40, float(g)
        )
        best[rows] = np.maximum(best[rows], top)
    excess = np.maximum(best, far_double_mean_sup(s, L, d)) - psi_vals
    slope0 = (s.W_at(L + d) - s.W_at(L) - s.W_at(d)) / (L * d)
    return np.where(slope0 >= 0.0, np.maximum(excess, slope0), excess)


def structural_temporal_from_samples(s: AheadSamples, tau, d) -> tuple[np.ndarray, np.ndarray]:
    """(Psi_ST, admissible), each (ntau, nd), for one speed from its profile samples."""
    tt = np.atleast_1d(as_positive(tau, "tau"))
    dd = np.atleast_1d(as_positive(d, "d", unit="lattice spacings"))
    L = s.v * tt
    _check_span(s, L, dd)
    q = _Q_table(s)
    Lg, dg = np.meshgrid(L, dd, indexing="ij")
    psi = _double_mean(q, 0.0, Lg, dg)
    ok = psi > 0
    exc = np.full(psi.shape, np.inf)
    if np.any(ok):
        exc[ok] = double_mean_excess(s, Lg[ok], dg[ok], psi[ok])
    return psi, ok & (exc < 0.0)


def psi_structural(v, tau, d, *, lattice=None) -> np.ndarray:
    """Psi_ST(v; tau, d) = u_s/u0, shape (nv, ntau, nd) (tau in 1/v_c, d in spacings).

    d -> 0 gives the IT Psi (eq:itchain), tau -> 0 Novozhilov's W(d)/d. ``lattice``: an
    atlas.lattices.chain.Lattice (None: Slepyan's chain; speeds then 0.02 c <= v < c).

    >>> round(float(psi_structural(0.5, 1e-9, 1e-3)[0, 0, 0]), 3)
    1.0
    """
    vv = np.atleast_1d(as_lattice_speeds(v, lattice))
    tt = np.atleast_1d(as_positive(tau, "tau"))
    dd = np.atleast_1d(as_positive(d, "d", unit="lattice spacings"))
    out = []
    for x in vv:
        s = ahead_samples(float(x), lattice)
        L = s.v * tt
        _check_span(s, L, dd)
        Lg, dg = np.meshgrid(L, dd, indexing="ij")
        out.append(_double_mean(_Q_table(s), 0.0, Lg, dg))
    return np.array(out)


def structural_temporal_admissible(v, tau, d, *, lattice=None) -> np.ndarray:
    """Admissibility mask (bool, (nv, ntau, nd)): Psi_ST > 0 and m(eta') < Psi_ST;
    ``lattice`` as in ``psi_structural``."""
    vv = np.atleast_1d(as_lattice_speeds(v, lattice))
    tt = np.atleast_1d(as_positive(tau, "tau"))
    dd = np.atleast_1d(as_positive(d, "d", unit="lattice spacings"))
    return np.array(
        [structural_temporal_from_samples(ahead_samples(float(x), lattice), tt, dd)[1] for x in vv]
    )


class StructuralTemporal(Criterion):
    """The structural-temporal criterion (Petrov & Morozov) as an atlas criterion."""

    name = "structural_temporal"
    label = "ST"
    long_name = "structural-temporal"
    references = (
        "Petrov & Morozov (1994), structural-temporal criterion; the paper's eq:itor0 "
        "(d -> 0) with a space mean over d; Novozhilov's spatial mean (tau -> 0)"
    )
    ratio_name = "Psi"
    ratio_long_name = "structural-temporal strength ratio Psi = u_s/u0"
    ratio_description = (
        "Psi(v; tau, d) = (1/(v tau d)) int_0^{v tau} int_0^d w(eta + s) ds d eta; "
        "d -> 0: eq:itchain"
    )
    admissible_description = (
        "1 where Psi > 0 and every double mean of w over the window (eta', eta' + v tau) and "
        "the length d, eta' > 0, stays below Psi (waves ahead included)"
    )
    parameters = (
        Parameter(
            "tau",
            "incubation time",
            "incubation time tau of eq:itor0, in units of spacing/v_c",
            default_grid={"start": 0.05, "stop": 10.0, "step": 0.05},
            scale="spacing / v_c",
        ),
        Parameter(
            "d",
            "structural length",
            "structural length d of the space mean ahead of a bond, in lattice spacings",
            default_grid={"values": [0.25, 0.5, 1.0, 2.0]},
            scale="spacing",
        ),
    )
    brittle_limit = {"tau": 0.0, "d": 0.0}
    ratio_may_be_nonpositive = True
    kernel_options = ("span",)
    kernel_cost = 4.0  # the four history look-ups per bond-step

    def evaluate(self, samples, grid) -> Evaluation:
        ratio, admissible = structural_temporal_from_samples(samples, grid["tau"], grid["d"])
        return Evaluation(ratio=ratio, admissible=admissible)

    def link_demand(self, history, grid):
        """x* = sup |double mean of delta over (v tau, d)|, far field included, per (tau, d):
        the IT window sup of the d-smoothed history."""
        L = history.v * np.atleast_1d(np.asarray(grid["tau"], dtype=float))
        dd = np.atleast_1d(np.asarray(grid["d"], dtype=float))
        out = np.empty((L.size, dd.size))
        for j, d in enumerate(dd):
            out[:, j] = history.smoothed(float(d)).window_sup(
                L, stride=LINK_STRIDE, golden_steps=LINK_GOLDEN_STEPS
            )
        return out

    def kernel(self, tau=None, d=None, span=None, **params):
        no_extra(self.name, params, ("tau", "d", "span"))
        return StructuralTemporalKernel(tau, d, 2 if span is None else span)


STRUCTURAL_TEMPORAL = StructuralTemporal()


# ---- the simulator kernel ------------------------------------------------------------------
def history_rows(tau, d, dt) -> int:
    """Rows of the kernel's ring of (C, D): the longest look-back tau + d/V_FLOOR, plus 4."""
    return steps_per(tau, dt) + int(math.ceil(d / (V_FLOOR * dt))) + 4


def structural_past(past, n, u_init, dt, count):
    """(C, D) at t = -q dt, q = 0..count, rows q: C = int_0^t u (C(t) = -int_t^0 u), D = int_0^t C,
    by the kernel's own trapezoid with the end correction, integrated backwards from t = 0."""
    u = past_samples(past, n, u_init, dt, count)
    C = np.zeros((count + 1, n))
    D = np.zeros((count + 1, n))
    for q in range(1, count + 1):
        C[q] = C[q - 1] - 0.5 * dt * (u[q] + u[q - 1])
        D[q] = D[q - 1] - 0.5 * dt * (C[q] + C[q - 1]) - (dt * dt / 12.0) * (u[q] - u[q - 1])
    return C, D


class StructuralTemporalState(FailureSpeedEstimate):
    """The structural-temporal criterion in time: the mean over the last tau of the mean over
    a structural length d ahead of the bond reaches u_s (module docstring: the space-time form).

    With C_i = int_0^t u_i and D_i = int_0^t C_i kept per step (trapezoid with the end
    correction, so D is exact for a cubic C), and l = d/v~ (v~ the crack speed estimate),

        M_i(t) = [D(t) - D(t - tau) - D(t - l) + D(t - tau - l)] / (tau l),   g = M - u_s,

    dM/dt = [C(t) - C(t - tau) - C(t - l) + C(t - tau - l)] / (tau l). D between grid times by
    cubic Hermite on (D, C); before t = 0 the chain rested at u_init (C = u_init t, D =
    u_init t^2/2), or the given past (``structural_past``). v~ from the last ``span`` failure
    intervals, relaxed while no bond fails (as the pseudo-instantaneous IT scheme), 1 (or the
    past's ``speed`` if it has one) before the second failure, clipped to [V_FLOOR, 1]. Every
    bond ahead of the tip is tracked (the window is not used: D needs the whole history).
    """

    V_FLOOR = V_FLOOR
    GRACE = GRACE

    def __init__(self, n, u_init, dt, tau, d, span=2, past=None):
        m = steps_per(tau, dt)
        self.m, self.tau, self.d, self.dt, self.span = m, float(tau), float(d), dt, int(span)
        self.rows = history_rows(tau, d, dt)
        self.u_init = np.array(u_init, dtype=float)
        self.C = np.zeros((self.rows, n))  # row n % rows: C at t_n
        self.D = np.zeros((self.rows, n))
        self.u_prev = self.u_init.copy()
        self.step = 0  # committed steps: the state is at t_step
        self.v_est, self.v_last, self.t_last = 1.0, None, None
        # the past: C and D at t = -q dt (rows q), or None (rest at u_init: closed forms)
        self.pC = self.pD = None
        if past is not None:
            self.pC, self.pD = structural_past(past, n, u_init, dt, self.rows)
            if getattr(past, "speed", None) is not None:  # the steady speed: first estimate
                self._set_speed(float(past.speed))
        self.C_new = np.zeros(n)
        self.D_new = np.zeros(n)

    # --- history lookups (rows <= step committed; step + 1 the trial values) -----------------
    def _row(self, j, which, sl):
        if j < 0:
            if self.pC is not None:
                return (self.pC if which == "C" else self.pD)[-j, sl]
            t = j * self.dt
            return self.u_init[sl] * (t if which == "C" else 0.5 * t * t)
        if j == self.step + 1:
            return (self.C_new if which == "C" else self.D_new)[sl]
        return (self.C if which == "C" else self.D)[j % self.rows, sl]

    def _at(self, time_, which, sl):
        """D (Hermite on (D, C)) or C (linear) at an arbitrary past time."""
        q = time_ / self.dt
        j = int(math.floor(q + 1e-12))
        f = q - j
        if abs(f) < 1e-12:
            return self._row(j, which, sl)
        if which == "C":
            c0, c1 = self._row(j, "C", sl), self._row(j + 1, "C", sl)
            return c0 + f * (c1 - c0)
        return hermite(
            f,
            self._row(j, "D", sl),
            self._row(j, "C", sl) * self.dt,
            self._row(j + 1, "D", sl),
            self._row(j + 1, "C", sl) * self.dt,
        )

    def _window(self, n_end, which, sl):
        """tau l M (or its derivative) at grid time t_{n_end}."""
        t = n_end * self.dt
        ell = self.d / self.v_est
        x = self._row(n_end, which, sl) - self._row(n_end - self.m, which, sl)
        x = x - self._at(t - ell, which, sl) + self._at(t - self.tau - ell, which, sl)
        return x, self.tau * ell

    def trial(self, u, v, lo, hi):
        sl = slice(lo, None)
        n = self.step
        C0, D0 = self._row(n, "C", sl), self._row(n, "D", sl)
        up = self.u_prev[sl]
        un = u[sl]
        self.C_new[sl] = C0 + 0.5 * self.dt * (up + un)
        self.D_new[sl] = (
            D0 + 0.5 * self.dt * (C0 + self.C_new[sl]) + (self.dt * self.dt / 12.0) * (up - un)
        )
        x, scale = self._window(n + 1, "D", slice(lo, hi))
        return x / scale - U_S

    def start(self, idx, u0, v0, dt):
        x, scale = self._window(self.step, "D", idx)
        dx, _ = self._window(self.step, "C", idx)
        return x / scale - U_S, dx / scale * dt

    def end_deriv(self, idx, u, v, dt):
        dx, scale = self._window(self.step + 1, "C", idx)
        return dx / scale * dt

    def commit(self, u, v, lo, hi):
        k = (self.step + 1) % self.rows
        self.C[k, lo:] = self.C_new[lo:]
        self.D[k, lo:] = self.D_new[lo:]
        self.u_prev[lo:] = u[lo:]
        self.step += 1

    def _set_speed(self, speed):
        self.v_est = min(max(speed, self.V_FLOOR), 1.0)

    # the stepper restores this before it replays a step (as the pseudo scheme's threshold)
    @property
    def threshold(self):
        return self.v_est

    @threshold.setter
    def threshold(self, value):
        self.v_est = value


class StructuralTemporalKernel(KernelSpec):
    """The simulator kernel of the structural-temporal criterion (tau in 1/v_c, a multiple of
    the step; d in lattice spacings; ``span``: failure intervals of the speed estimate)."""

    name = "structural_temporal"

    def __init__(self, tau, d, span=2):
        self.params = {
            "tau": positive("tau", tau),
            "d": positive("d", d, hi=50.0),
            "span": span_of(span),
        }

    @property
    def step_multiple(self):
        return self.params["tau"]

    @property
    def memory(self):
        return self.params["tau"]

    def build(self, n, u_init, dt, past=None):
        p = self.params
        return StructuralTemporalState(n, u_init, dt, p["tau"], p["d"], span=p["span"], past=past)

    def compiled_state(self, n, u_init, dt, past=None):

        p = self.params
        rows = history_rows(p["tau"], p["d"], dt)
        u0 = np.array(u_init, dtype=float)
        pC = pD = None
        speed = 1.0
        if past is not None:
            pC, pD = structural_past(past, n, u0, dt, rows)
            if getattr(past, "speed", None) is not None:
                speed = min(max(float(past.speed), V_FLOOR), 1.0)
        return structural_temporal.state(
            n,
            u0,
            dt,
            steps_per(p["tau"], dt),
            p["tau"],
            p["d"],
            p["span"],
            rows,
            pC,
            pD,
            speed,
            grace=GRACE,
            v_floor=V_FLOOR,
        )

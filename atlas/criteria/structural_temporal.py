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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from atlas.core.validation import as_positive
from atlas.criteria.base import Criterion, Evaluation, Parameter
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
]

#: screening step of the double means in eta' (lattice spacings) and the margin below Psi
#: within which screened maxima are refined by golden section (as for the IT criterion)
SCREEN_STEP = 1.0 / 64.0
SCREEN_MARGIN = 1e-3
#: the samples' last FAR_MARGIN spacings are where the far-field bound is measured
FAR_MARGIN = 10.0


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

    def evaluate(self, samples, grid) -> Evaluation:
        ratio, admissible = structural_temporal_from_samples(samples, grid["tau"], grid["d"])
        return Evaluation(ratio=ratio, admissible=admissible)


STRUCTURAL_TEMPORAL = StructuralTemporal()

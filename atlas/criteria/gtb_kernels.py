"""Compiled root solver of the generalised Tuler-Butcher criterion (p != 2).

The rule is ``generalised_tuler_butcher._F_p`` (its direct-sum branch): the trapezoid rule on
the samples sorted by w (descending) with the Euler-Maclaurin tip term and the crossing-cell
correction, evaluated here one level lam at a time; and ``_solve_p``'s root finder: the coarse
table that brackets each root, then Newton steps (F_p' = -p F_(p-1)) safeguarded by the
bisection bracket. The NumPy form summed each level's terms in one matrix product, this one in
order of the sorted samples, so F agrees to rounding (~1e-16 relative; tested against
``_F_p``), not bit for bit; the roots converge to rounding either way.

Units: lam and w in units of u0 (dimensionless), eta in lattice spacings, v in v_c, D in 1/v_c.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy", inline="always")
def _power(x, e):
    """x**e with NumPy's fast exponents (0, 1, 2, 1/2: exact products or the correctly
    rounded root) and pow otherwise: the exponents of the default p grid {1, 1.5, 3}."""
    if e == 0.0:
        return 1.0
    if e == 1.0:
        return x
    if e == 2.0:
        return x * x
    if e == 0.5:
        return np.sqrt(x)
    return x**e


@njit(cache=True, error_model="numpy")
def _crossing_terms(top, rise, lam, q):
    """sum over the cells crossing lam (0 < delta = top - lam <= rise) of the correction of
    order q (``_crossing_correction`` without the factor step): the cells are sorted by top
    (descending), so the scan stops at the first cell whose top is not above lam."""
    total = 0.0
    for j in range(top.size):
        d = top[j] - lam
        if d <= 0.0:
            break
        R = rise[j]
        if d > R:
            continue
        if q == 0.0:
            total += d / R - 0.5
        else:
            d_low = max(d, 0.25 * R) if q < 1.0 else d
            total += d ** (q + 1) / ((q + 1) * R) - 0.5 * d**q + q * d_low ** (q - 1.0) * R / 12.0
    return total


@njit(cache=True, error_model="numpy")
def overstretch(w_desc, weights, top, rise, step, dw0, lam_min, lam, q):
    """F_q(lam) = int (w - lam)_+^q by the corrected trapezoid rule (+inf below lam_min)."""
    if lam < lam_min:
        return np.inf
    F = 0.0
    for i in range(w_desc.size):
        excess = w_desc[i] - lam
        if excess <= 0.0:
            break
        F += _power(excess, q) * weights[i]
    tip = max(1.0 - lam, 0.0)  # w(0) = 1
    slope = q * (max(tip, 1e-300) ** (q - 1.0) if tip > 0 else 0.0) * dw0
    F = F + step**2 / 12.0 * slope
    F = F + step * _crossing_terms(top, rise, lam, q)
    return max(F, 0.0)


@njit(cache=True, error_model="numpy")
def _overstretch_pair(w_desc, weights, top, rise, step, dw0, lam, p):
    """(F_p, F_(p-1)) at lam >= lam_min in one pass (Newton's value and derivative)."""
    F = 0.0
    F1 = 0.0
    for i in range(w_desc.size):
        excess = w_desc[i] - lam
        if excess <= 0.0:
            break
        low = _power(excess, p - 1.0)
        F += low * excess * weights[i]
        F1 += low * weights[i]
    tip = max(1.0 - lam, 0.0)
    h12 = step**2 / 12.0 * dw0
    if tip > 0:
        F = F + h12 * p * tip ** (p - 1.0)
        if p != 1.0:
            F1 = F1 + h12 * (p - 1.0) * tip ** (p - 2.0)
    F = F + step * _crossing_terms(top, rise, lam, p)
    F1 = F1 + step * _crossing_terms(top, rise, lam, p - 1.0)
    return max(F, 0.0), F1


@njit(cache=True, error_model="numpy")
def solve_roots(w_desc, weights, top, rise, step, dw0, lam_min, v, D, p, nodes, iterations):
    """Root Lambda of F_p(Lambda)/(v D) = Lambda^p per D, and whether it exists (NaN if not):
    ``_solve_p``'s coarse table on ``nodes`` (from a quarter up the range [lam_min, hi] to
    hi) brackets each root, then safeguarded Newton from the last point with g > 0."""
    n = D.size
    out = np.full(n, np.nan)
    has_root = np.ones(n, np.bool_)
    lo0 = lam_min
    hi0 = max(w_desc[0], 1.0) + 1e-12
    if lam_min > 0.0:
        F_lo = overstretch(w_desc, weights, top, rise, step, dw0, lam_min, lo0 + 1e-15, p)
        for k in range(n):
            has_root[k] = F_lo - v * D[k] * (lo0 + 1e-15) ** p > 0
    m = nodes[0]
    table_nodes = nodes.size
    F_nodes = np.empty(table_nodes)
    nodes_p = np.empty(table_nodes)  # nodes^p, the same for every D
    for j in range(table_nodes):
        F_nodes[j] = overstretch(w_desc, weights, top, rise, step, dw0, lam_min, nodes[j], p)
        nodes_p[j] = nodes[j] ** p
    for k in range(n):
        if not has_root[k]:
            continue
        vD = v * D[k]
        # g decreases: nodes[last] is the last with g > 0, the next brackets the root with it
        last = -1
        for j in range(table_nodes):
            if F_nodes[j] - vD * nodes_p[j] > 0:
                last += 1
        lo, hi = lo0, hi0
        if last >= 0:
            jj = min(last, table_nodes - 2)
            g_a = F_nodes[jj] - vD * nodes_p[jj]
            g_b = F_nodes[jj + 1] - vD * nodes_p[jj + 1]
            lo, hi = nodes[jj], nodes[jj + 1]
            x = nodes[jj] + g_a / (g_a - g_b) * (nodes[jj + 1] - nodes[jj])
        else:
            hi = m
            x = 0.5 * (lo + hi)
        g_lo = np.nan
        dg_lo = np.nan
        for _ in range(iterations):
            F, F1 = _overstretch_pair(w_desc, weights, top, rise, step, dw0, x, p)
            g = F - vD * x**p
            dg = -p * (F1 + vD * x ** (p - 1.0))
            if g > 0:
                lo = x
                g_lo, dg_lo = g, dg
            else:
                hi = x
            step_x = x - g / dg
            step_lo = lo - g_lo / dg_lo
            if np.isfinite(step_x) and lo < step_x < hi:
                x_new = step_x
            elif np.isfinite(step_lo) and lo < step_lo < hi:
                x_new = step_lo
            else:
                x_new = 0.5 * (lo + hi)
            # converged: the Newton correction is below rounding (x_new may then sit on the
            # bracket's end), or the bracket itself is that small
            tiny = abs(g) <= 4e-16 * abs(dg) * x
            done = tiny or abs(x_new - x) <= 4e-16 * x_new or hi - lo <= 4e-16 * hi
            if not tiny:
                x = x_new
            if done:
                break
        out[k] = x
    return out, has_root

"""Compiled window maxima of the horizontal links (``atlas.links.strength._window_sup_fast``).

One pass per window length: the screened window means, the local maxima that may matter, and
their golden-section refinement, with only one row of screened values in memory. The kernel
performs the floating-point operations of the NumPy code it replaced (a (window, grid) table
by matrix products, the candidate search on it, a vectorised golden section), in the same order
and without fused multiply-adds (numba's default: no fast-math); it refines fewer candidates
(in decreasing order of their bound, stopping when the bound falls below the best refined
value: those left cannot change the maximum), so the results are the same numbers bit for bit
(tests/links/test_link_kernels.py compares it with the NumPy form). What it saves is the table
and its temporaries, NumPy's per-call overhead and the refinements that cannot matter.

``cache=True``: compiled once per machine (the package's ``__pycache__``), then loaded.
Units: eta in lattice spacings, the piecewise polynomials in the units of what they sample.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _piece_value(value, coef, eta0, h, x):
    """``_Pieces.at`` at one point: Horner on the piece below x."""
    n = value.size
    k = int((x - eta0) / h)
    k = min(max(k, 0), n - 2)
    t = x - (eta0 + k * h)
    deg = coef.shape[0]
    acc = coef[deg - 1, k]
    for p in range(deg - 2, -1, -1):
        acc = acc * t + coef[p, k]
    return value[k] + acc * t


@njit(cache=True, inline="always")
def _window_mean(value, coef, eta0, h, e, length):
    """|F(e + L) - F(e)| / L, F the antiderivative pieces."""
    upper = _piece_value(value, coef, eta0, h, e + length)
    lower = _piece_value(value, coef, eta0, h, e)
    return abs((upper - lower) / length)


@njit(cache=True)
def _golden_one(value, coef, eta0, h, lo, hi, L, steps, g):
    """The golden-section maximum of the window mean |F(e + L) - F(e)|/L on the bracket
    [lo, hi]: ``steps`` steps, one new point each (g = (sqrt 5 - 1)/2); max(f(c), f(d)) of the
    final pair, NaN if either is."""
    c = hi - g * (hi - lo)
    d = lo + g * (hi - lo)
    fc = _window_mean(value, coef, eta0, h, c, L)
    fd = _window_mean(value, coef, eta0, h, d, L)
    for _ in range(steps):
        if fc > fd:
            hi = d
            new = hi - g * (hi - lo)
            fn = _window_mean(value, coef, eta0, h, new, L)
            d, fd = c, fc
            c, fc = new, fn
        else:
            lo = c
            new = lo + g * (hi - lo)
            fn = _window_mean(value, coef, eta0, h, new, L)
            c, fc = d, fd
            d, fd = new, fn
    return np.nan if (fc != fc or fd != fd) else (fc if fc >= fd else fd)


@njit(cache=True)
def _screen_row(value, coef, qj, rj, ncol, stride, L, m):
    """m[t] = |F(x_i + L) - F(x_i)| / L at i = t stride, t < ncol (F(x_i + L) the polynomial
    of piece i + qj at rj, its terms summed from t^1 up, as the matrix product it replaced);
    returns max m (-inf if ncol = 0). The degrees the links use (4: an antiderivative of the
    cubic pieces; 5: of a smoothed history's) are written out, which lets the compiler keep
    the powers and coefficient rows in registers."""
    deg = coef.shape[0]
    best = -np.inf
    r1 = rj
    r2 = rj**2
    r3 = rj**3
    r4 = rj**4
    if deg == 4:
        c0, c1, c2, c3 = coef[0], coef[1], coef[2], coef[3]
        for t in range(ncol):
            i = t * stride
            c = i + qj
            poly = c0[c] * r1 + c1[c] * r2 + c2[c] * r3 + c3[c] * r4
            x = abs((value[c] + poly) - value[i]) / L
            m[t] = x
            best = max(best, x)
        return best
    if deg == 5:
        r5 = rj**5
        c0, c1, c2, c3, c4 = coef[0], coef[1], coef[2], coef[3], coef[4]
        for t in range(ncol):
            i = t * stride
            c = i + qj
            poly = c0[c] * r1 + c1[c] * r2 + c2[c] * r3 + c3[c] * r4 + c4[c] * r5
            x = abs((value[c] + poly) - value[i]) / L
            m[t] = x
            best = max(best, x)
        return best
    rp = np.empty(deg)
    for p in range(deg):
        rp[p] = rj ** (p + 1)
    for t in range(ncol):
        i = t * stride
        c = i + qj
        poly = 0.0
        for p in range(deg):
            poly += coef[p, c] * rp[p]
        x = abs((value[c] + poly) - value[i]) / L
        m[t] = x
        best = max(best, x)
    return best


@njit(cache=True)
def curvature_window(coef, weight, span):
    """(n + 1,) for pieces of ``coef`` (degree, n): at k, the largest per-piece bound
    b_j = sum_p weight[p] |coef[p + 1, j]| (summed from p = 0 up, as NumPy sums the rows) over
    j = k .. k + span - 1, the pieces past the last one counting as the one before it
    (``atlas.links.strength._curvature_window``: the same numbers as its NumPy form, a
    sliding-window maximum of the padded bounds). Finite coefficients."""
    n = coef.shape[1]
    padded = np.empty(n + span)
    for j in range(n):
        acc = weight[0] * abs(coef[1, j])
        for p in range(1, weight.size):
            acc += weight[p] * abs(coef[p + 1, j])
        padded[j] = acc
    pad = padded[n - 2] if n > 1 else 0.0
    for j in range(n, n + span):
        padded[j] = pad
    out = np.empty(n + 1)
    for k in range(n + 1):
        best = padded[k]
        for j in range(k + 1, k + span):
            if padded[j] > best:
                best = padded[j]
        out[k] = best
    return out


@njit(cache=True)
def window_sup_rows(
    value, coef, eta0, h, length, q, r, counts, stride, margin, floor, window, steps, g
):
    """sup over e of |F(e + L) - F(e)|/L per window length L (``_window_sup_fast``), one row
    of screening per L with nothing stored but that row.

    Per row j: the screened values m_t at the grid points x_(t stride), t < counts[j]
    (``_screen_row``); best = their maximum. Unless best + margin[j] <= floor[j] (the far
    field decides), the interior local maxima of m that reach max(best, floor) - margin are
    candidates, each with a bound on m over its bracket of two screening steps (the chord and
    |m''| <= (window[start] + window[shifted])/L: ``_overshoot``, ``_local_curvature``). They
    are refined by golden section on their brackets in decreasing order of that bound, while
    the bound reaches max(best, floor, the largest refined value so far): a candidate below
    it cannot change the result. A row without any candidate refines its largest sample.
    Returns max(best, refined) per row (NaN if a refinement met NaN)."""
    n = value.size
    end = eta0 + (n - 1) * h
    step = stride * h
    out = np.empty(length.size)
    width = counts.max() if counts.size else 0
    m = np.empty(width)
    bound = np.empty(width)
    where = np.empty(width, np.int64)
    for j in range(length.size):
        L = length[j]
        ncol = counts[j]
        best = _screen_row(value, coef, q[j], r[j], ncol, stride, L, m)
        fl = floor[j]
        if not best + margin[j] > fl:
            out[j] = best
            continue
        low = max(best - margin[j], fl - margin[j])
        k = 0  # candidates: their bound and column
        for t in range(1, ncol - 1):
            x = m[t]
            if x >= low and x >= m[t - 1] and x >= m[t + 1]:
                start = min(max((t - 1) * stride - 1, 0), n - 1)
                shifted = int(np.floor(((t - 1) * stride * h + L) / h)) - 1
                shifted = min(max(shifted, 0), n - 1)
                M = max((window[start] + window[shifted]) / L, 1e-300)
                s = max((m[t - 1] - x) / step + 0.5 * M * step, 0.0)
                rise = s * s / (2.0 * M)
                s = max((m[t + 1] - x) / step + 0.5 * M * step, 0.0)
                rise = max(rise, s * s / (2.0 * M))
                bound[k] = x + (rise + 1e-14)
                where[k] = t
                k += 1
        if k == 0:
            t = 0
            for c in range(ncol):
                if m[c] > m[t]:
                    t = c
            arg = eta0 + t * step
            a = max(arg - step, eta0)
            b = min(arg + step, end - L)
            refined = _golden_one(value, coef, eta0, h, a, b, L, steps, g)
            out[j] = np.nan if refined != refined else max(best, refined)
            continue
        level = max(best, fl)  # what a candidate must reach to matter
        refined = -np.inf
        while True:
            top = -1
            for c in range(k):  # the unrefined candidate of the largest bound
                if bound[c] >= level and (top < 0 or bound[c] > bound[top]):
                    top = c
            if top < 0:
                break
            arg = eta0 + where[top] * step
            bound[top] = -np.inf
            a = max(arg - step, eta0)
            b = min(arg + step, end - L)
            value_top = _golden_one(value, coef, eta0, h, a, b, L, steps, g)
            if value_top != value_top:
                refined = np.nan
                break
            if value_top > refined:
                refined = value_top
                level = max(level, refined)
        out[j] = np.nan if refined != refined else max(best, refined)
    return out

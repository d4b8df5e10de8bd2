"""The generalised Tuler-Butcher rule in NumPy: the oracle of the compiled production rule
(``atlas.criteria.generalised_tuler_butcher._overstretch`` and ``_solve_roots``).

``F_p`` is the corrected trapezoid rule of int_0^inf (w - lam)_+^q over the sorted samples, all
levels at once (a matrix product), with the crossing cells' correction; with ``sums``
(``power_sums``, integer q) the same rule by the binomial expansion of the power sums (the
p = 2 trick of the Tuler-Butcher module); ``solve_on_sums`` bisects 60 times on it. Other
arithmetic, the same rule: the production rule must agree with both to rounding
(tests/criteria/test_generalised_tuler_butcher.py).
"""

from __future__ import annotations

from math import comb

import numpy as np

from atlas.criteria.generalised_tuler_butcher import _Cells
from atlas.criteria.tuler_butcher import _Sorted


def _crossing_correction(cells: _Cells, lam: np.ndarray, q: float) -> np.ndarray:
    """Correction of the trapezoid rule of (w - lam)_+^q for the cells crossing w = lam.

    In a crossing cell (one node above lam by delta, rise Delta) w is taken linear: the exact
    cell integral h delta^(q+1)/((q+1) Delta) replaces the trapezoid's (h/2) delta^q, and the
    Euler-Maclaurin end term of the smooth stretch ending (or starting) at the node above,
    +(h^2/12) q delta^(q-1) |w'| with |w'| ~ Delta/h, is added. Leaves O(h^3 w'') per
    crossing instead of O(h^(q+1)); exact for linear w. The correction of order q - 1 is the
    derivative's (d/dlam of order q = -q times order q - 1)."""
    row, col, d = _crossings(cells, lam)
    R = cells.rise[col]
    if q == 0.0:
        c = d / R - 0.5
    else:
        # q < 1 only occurs in Newton's derivative: keep delta^(q-1) bounded there
        d_low = np.maximum(d, 0.25 * R) if q < 1.0 else d
        c = d ** (q + 1) / ((q + 1) * R) - 0.5 * d**q + q * d_low ** (q - 1.0) * R / 12.0
    return cells.step * np.bincount(row, weights=c, minlength=lam.size)


def _crossings(cells: _Cells, lam: np.ndarray):
    """(level index, cell index, delta) of every cell crossing a level: 0 < delta <= rise,
    delta = top - lam, ordered by level, then cell (the order of np.nonzero on the levels x
    cells table, so that the sums over them are the same numbers).

    Only a few cells cross each level, so they are found without the table: each cell
    [top - rise, top) covers a run of the sorted levels (two searchsorted calls), a run
    widened by a relative 1e-12 and then filtered by the exact condition."""
    lam = np.asarray(lam, dtype=float)
    k = int(np.searchsorted(-cells.top, -np.min(lam), side="left"))  # cells with top > min
    top, rise = cells.top[:k], cells.rise[:k]
    order = np.argsort(lam, kind="stable")
    levels = lam[order]
    pad = 1e-12 * (np.abs(top) + rise) + 1e-300
    first = np.searchsorted(levels, top - rise - pad, side="left")
    last = np.searchsorted(levels, top + pad, side="right")
    counts = last - first
    col = np.repeat(np.arange(k), counts)
    start = np.repeat(first - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
    row = order[start + np.arange(col.size)]
    delta = top[col] - lam[row]
    keep = (delta > 0) & (delta <= rise[col])
    row, col, delta = row[keep], col[keep], delta[keep]
    sort = np.lexsort((col, row))
    return row[sort], col[sort], delta[sort]


def power_sums(t: _Sorted, n: int) -> np.ndarray:
    """Cumulative trapezoid-weighted sums of w^j, j = 0..n, over the samples sorted by w
    (descending): row j, column k is the sum over the top k samples (the sorted trick)."""
    weights = np.diff(t.c)
    powers = t.w_desc[None, :] ** np.arange(n + 1)[:, None]
    return np.concatenate([np.zeros((n + 1, 1)), np.cumsum(weights * powers, axis=1)], axis=1)


def F_p(
    t: _Sorted,
    lam: np.ndarray,
    p: float,
    order: float | None = None,
    sums: np.ndarray | None = None,
    cells: _Cells | None = None,
) -> np.ndarray:
    """int_0^inf (w - lam)_+^q (q = order, default p) by the trapezoid rule on the sorted
    samples with the tip end correction (h^2/12) d/d eta (w - lam)_+^q; +inf below the
    far-field sup. lam is 1-D.

    Integer q with ``sums`` (``power_sums``): the binomial expansion
    sum_j C(q, j) (-lam)^(q-j) S_j over the top k samples (the p = 2 trick of tuler_butcher,
    exact algebra, rounding ~1e-15 of the largest S_j). Otherwise only the samples with
    w > min(lam) are summed directly. With ``cells`` the crossing cells are corrected
    (``_crossing_correction``)."""
    q = p if order is None else order
    lam = np.asarray(lam, dtype=float)
    if sums is not None and q == int(q) and q < sums.shape[0]:
        kk = np.searchsorted(-t.w_desc, -lam, side="left")  # samples with w > lam
        n = int(q)
        F = np.zeros(lam.shape)
        for j in range(n + 1):
            F = F + comb(n, j) * (-lam) ** (n - j) * sums[j, kk]
    else:
        k = int(np.searchsorted(-t.w_desc, -np.min(lam), side="left"))
        weights = np.diff(t.c[: k + 1])  # the trapezoid weights of the top k samples
        excess = t.w_desc[None, :k] - lam[:, None]
        if q == 0.0:
            F = (excess > 0) @ weights
        else:
            F = np.maximum(excess, 0.0) ** q @ weights
    tip = np.maximum(t.w0 - lam, 0.0)
    # with the crossing correction the tip slope is the first cell's, as in the correction's
    # end terms: the two cancel exactly as the level lam passes w(0) = 1 (no jump in F there)
    dw0 = t.dw0 if cells is None else cells.tip_rise / t.step
    slope = q * np.where(tip > 0, np.maximum(tip, 1e-300) ** (q - 1.0), 0.0) * dw0
    F = F + t.step**2 / 12.0 * slope
    if cells is not None:
        F = F + _crossing_correction(cells, lam, q)
    return np.where(lam < t.lam_min, np.inf, np.maximum(F, 0.0))


def solve_on_sums(t: _Sorted, D: np.ndarray, p: float, cells: _Cells | None):
    """(Lambda, has_root): 60 bisections of g = F_p - v D lam^p, F_p from the binomial power
    sums (integer p), on the production solver's bracket."""
    D = np.asarray(D, dtype=float)
    hi0 = max(float(t.w_desc[0]), 1.0) + 1e-12
    vD = t.v * D
    sums = power_sums(t, int(p))
    lo = np.full(D.size, t.lam_min)
    hi = np.full(D.size, hi0)
    if t.lam_min > 0.0:
        g_lo = F_p(t, lo + 1e-15, p, sums=sums, cells=cells) - vD * (lo + 1e-15) ** p
        has_root = g_lo > 0
    else:  # no waves ahead: F_p(0+) > 0 = 0^p (w(0) = 1), a root for every D
        has_root = np.ones(D.size, dtype=bool)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        g = F_p(t, mid, p, sums=sums, cells=cells) - vD * mid**p
        lo = np.where(g > 0, mid, lo)
        hi = np.where(g > 0, hi, mid)
    return np.where(has_root, 0.5 * (lo + hi), np.nan), has_root

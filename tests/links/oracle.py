"""The slow reference path of the horizontal-link functionals: the oracle of
``atlas.links.strength`` (whose vectorised path the criteria's ``link_demand`` hooks use).

One scipy spline per history (the per-cell not-a-knot spline of delta), its roots for the sup,
every grid point screened at stride 1 with 40 golden-section steps for the window means, the
damage integrals by bisection on the spline resampled at step/8. Agreement with the production
path: tests/links/test_links_fast.py.
"""

from __future__ import annotations

import numpy as np

from atlas.links.strength import LinkHistory, _bisect_root, _squared_excess


def spline(h: LinkHistory):
    """Cubic spline of delta, one not-a-knot piece per unit cell [n, n + 1]: w has
    derivative jumps at the integers (eq:orig propagates the tip's), so a single spline
    across them would lose two orders there; inside each cell the error is O(step^4)."""
    from scipy.interpolate import CubicSpline, PPoly

    eta, d = h.eta, h.delta
    per = 1.0 / h.step
    aligned = abs(per - round(per)) < 1e-9 and abs(h.eta0 - round(h.eta0)) < 1e-9
    if not aligned or round(per) < 4:
        return CubicSpline(eta, d)
    m = int(round(per))
    xs, cs = [], []
    for a in range(0, d.size - 1, m):
        b = min(a + m, d.size - 1)
        if b - a < 3:  # a short last cell: merge with the previous piece
            b = d.size - 1
        sp = CubicSpline(eta[a : b + 1], d[a : b + 1])
        xs.append(sp.x[:-1])
        cs.append(sp.c)
        if b == d.size - 1:
            break
    return PPoly(np.concatenate(cs, axis=1), np.concatenate([*xs, [eta[-1]]]))


def antiderivative(h: LinkHistory):
    return spline(h).antiderivative()


def sup_abs(h) -> float:
    """sup |delta| over the grid (spline extrema; O(step^4))."""
    sp = spline(h)
    roots = sp.derivative().roots(extrapolate=False)
    roots = roots[np.isfinite(roots)]
    x = np.concatenate([h.eta, roots])
    return float(np.max(np.abs(sp(x))))


def window_sup(h, length) -> np.ndarray:
    """sup over eta of |(1/L) int_eta^{eta+L} delta| for windows inside the grid, per L.

    Screened on the grid points; every local maximum within the sampling bound of the best
    is refined by golden section on the spline (bracket of two grid steps shrunk 40 times
    by 0.618: below 1e-9 of a spacing).
    """
    L = np.atleast_1d(np.asarray(length, dtype=float))
    if np.any(L <= 0) or np.any(L > h.end - h.eta0 - 1.0):
        raise ValueError(
            f"window length v*tau must be in (0, {h.end - h.eta0 - 1.0:g}] lattice "
            f"spacings for this history; got {L.min():g}..{L.max():g}"
        )
    I = antiderivative(h)
    x = h.eta
    Ix = I(x)

    def mean(e, LL):
        return (I(e + LL) - I(e)) / LL

    # every local maximum whose samples could hide a larger value between them is refined:
    # |m| exceeds its samples by at most step^2 max|m''|/8, and m'' is a window mean of
    # delta'', so |m''| <= max|delta''|
    margin = 0.125 * h.step**2 * float(np.max(np.abs(spline(h)(x, 2)))) + 1e-14
    best = np.empty(L.size)
    rows, args = [], []
    for j, LL in enumerate(L):  # one row per window length: memory stays O(grid)
        n = int(np.searchsorted(x, h.end - LL, side="right"))
        m = np.abs((I(x[:n] + LL) - Ix[:n]) / LL)
        best[j] = m.max()
        peaks = np.flatnonzero((m[1:-1] >= m[:-2]) & (m[1:-1] >= m[2:])) + 1
        peaks = peaks[m[peaks] >= best[j] - margin]
        if peaks.size == 0:
            peaks = np.array([int(np.argmax(m))])
        rows.append(np.full(peaks.size, j))
        args.append(x[peaks])
    row = np.concatenate(rows)
    arg = np.concatenate(args)
    LK = L[row]
    a = np.maximum(arg - h.step, h.eta0)
    b = np.minimum(arg + h.step, h.end - LK)
    g = 0.5 * (np.sqrt(5.0) - 1.0)
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = np.abs(mean(c, LK)), np.abs(mean(d, LK))
    for _ in range(40):
        left = fc > fd
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        c, d = b - g * (b - a), a + g * (b - a)
        fc, fd = np.abs(mean(c, LK)), np.abs(mean(d, LK))
    refined = np.full(L.size, -np.inf)
    np.maximum.at(refined, row, np.maximum(fc, fd))
    fc = fd = refined
    return np.maximum(best, np.maximum(fc, fd))


def damage_root(hist, D) -> np.ndarray:
    """x* with (1/v) int (|delta|/x - 1)_+^2 d eta = D (Tuler-Butcher on a link), per D.

    The near-field integral is the trapezoid rule on the spline resampled at step/8; where
    the far field's sup exceeds the root (or the damage at the far-field sup is already
    below D) x* is that sup: for any smaller x the far field accumulates damage forever.
    """
    DD = np.atleast_1d(np.asarray(D, dtype=float))
    fine = np.linspace(hist.eta0, hist.end, 8 * (hist.delta.size - 1) + 1)
    h = fine[1] - fine[0]
    a = np.abs(spline(hist)(fine))
    wt = np.full(a.size, h)
    wt[0] = wt[-1] = 0.5 * h
    order = np.argsort(-a, kind="stable")
    a, wt = a[order], wt[order]
    F = _squared_excess(a, wt)  # int (|delta| - x)_+^2 on the grid
    far = float(hist.far_sup(0.0)[0])
    top = max(float(a[0]), far)
    vD = hist.v * DD
    lo = np.full(DD.size, far)
    hi = np.full(DD.size, top)
    above = F(lo) / vD - lo * lo > 0  # the root lies above the far-field sup
    root = _bisect_root(lambda x: F(x) / vD - x * x, lo, hi)
    return np.where(above, root, far)


def _smoothed_history(history: LinkHistory, d: float) -> LinkHistory:
    """The history of delta_d(eta) = (1/d) int_0^d delta(eta + s) ds (structural length d
    ahead of the link) on the grid points whose window fits, its far field the waves
    averaged (amplitude |sinc(k d/2)|); reference path of the structural-temporal link."""
    x = history.eta
    n = int(np.searchsorted(x, history.end - d, side="right"))
    I = antiderivative(history)
    dd = (I(x[:n] + d) - I(x[:n])) / d

    def sinc(k):
        return np.abs(np.sinc(0.5 * k * d / np.pi))

    return LinkHistory(
        v=history.v,
        eta0=history.eta0,
        step=history.step,
        delta=dd,
        B=history.B,
        behind_k=history.behind_k,
        behind_amp=history.behind_amp * sinc(history.behind_k),
        ahead_k=history.ahead_k,
        ahead_amp=history.ahead_amp * sinc(history.ahead_k),
        remainder_behind=history.remainder_behind,
        remainder_ahead=history.remainder_ahead,
    )


def _generalised_tuler_butcher(history: LinkHistory, grid) -> np.ndarray:
    """x* with (1/v) int (|delta|/x - 1)_+^p d eta = D, per (D, p) (reference path: a
    bisection per point on the trapezoid rule of the spline resampled at step/8, as TB)."""
    fine = np.linspace(history.eta0, history.end, 8 * (history.delta.size - 1) + 1)
    h = fine[1] - fine[0]
    a = np.abs(spline(history)(fine))
    wt = np.full(a.size, h)
    wt[0] = wt[-1] = 0.5 * h
    far = float(history.far_sup(0.0)[0])
    top = max(float(a.max()), far)
    D, P = np.atleast_1d(grid["D"]), np.atleast_1d(grid["p"])
    out = np.empty((D.size, P.size))
    for i, dd in enumerate(D):
        for j, pp in enumerate(P):

            def g(x, dd=dd, pp=pp):
                return float(np.sum(wt * np.maximum(a - x, 0.0) ** pp)) / (history.v * dd) - x**pp

            if g(far) <= 0:
                out[i, j] = far
                continue
            out[i, j] = _bisect_root(g, np.float64(far), np.float64(top))
    return out


def _structural_temporal(history: LinkHistory, grid) -> np.ndarray:
    """x* = sup |double mean of delta over (v tau, d)|, far field included, per (tau, d)
    (reference path: the IT window sup of the d-smoothed history)."""
    L = history.v * np.atleast_1d(np.asarray(grid["tau"], dtype=float))
    dd = np.atleast_1d(np.asarray(grid["d"], dtype=float))
    out = np.empty((L.size, dd.size))
    for j, d in enumerate(dd):
        sm = _smoothed_history(history, float(d))
        out[:, j] = np.maximum(window_sup(sm, L), sm.far_sup(L))
    return out


def _brittle(history, grid):
    return np.float64(max(sup_abs(history), float(history.far_sup(0.0)[0])))


def _incubation(history, grid):
    L = history.v * np.atleast_1d(np.asarray(grid["tau"], dtype=float))
    return np.maximum(window_sup(history, L), history.far_sup(L))


def _tuler_butcher(history, grid):
    return damage_root(history, grid["D"])


#: criterion name -> the reference link demand x* = u_h*/u0 (history, grid)
REFERENCE = {
    "brittle": _brittle,
    "incubation": _incubation,
    "tuler_butcher": _tuler_butcher,
    "generalised_tuler_butcher": _generalised_tuler_butcher,
    "structural_temporal": _structural_temporal,
}


def reference_link_demand(name, history, grid):
    """x* of a built-in criterion by the reference path, on its validated grid."""
    from atlas.criteria import get_criterion

    crit = get_criterion(name)
    g = crit.validate_grid(grid) if crit.parameters else {}
    return np.asarray(REFERENCE[name](history, g), dtype=float)

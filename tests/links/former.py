"""The former NumPy form of the link window maxima (``_window_sup_fast`` before its compiled
pass): a (window, grid) table of window means by matrix products, the candidate search on the
table, a vectorised golden section. The reference that ``atlas.links.kernels.window_sup_rows``
must equal bit for bit (tests/links/test_link_kernels.py)."""

from __future__ import annotations

import numpy as np

from atlas.links.strength import GOLDEN_STEPS, _local_curvature, _overshoot, _Pieces


def shifted_difference(pc: _Pieces, offsets, stride: int = 1):
    """D[j, t] = |f(x_i + o_j) - f(x_i)| at i = t stride with x_i + o_j <= end, -inf beyond;
    and the number of valid grid points per offset."""
    o = np.asarray(offsets, dtype=float)
    q = np.floor(o / pc.h + 1e-9).astype(int)
    r = np.maximum(o - q * pc.h, 0.0)
    x = pc.eta0 + np.arange(pc.n) * pc.h
    n_valid = np.searchsorted(x, pc.end - o, side="right")
    base = pc.value[::stride]
    out = np.full((o.size, base.size), -np.inf)
    res = q % stride
    powers = np.arange(1, pc.coef.shape[0] + 1)[:, None]
    for rho in np.unique(res):
        rows = np.flatnonzero(res == rho)
        cols = np.arange(rho, pc.n, stride)
        table = (r[rows][None, :] ** powers).T @ pc.coef[:, cols]
        table += pc.value[cols][None, :]
        for jj, j in enumerate(rows):
            start = (q[j] - rho) // stride
            k = -(-int(n_valid[j]) // stride)
            seg = out[j, :k]
            np.subtract(table[jj, start : start + k], base[:k], out=seg)
            np.abs(seg, out=seg)
    return out, n_valid


def local_maxima(m, rows, low, last):
    """Interior local maxima of the rows ``rows`` of m that reach ``low``: (index into rows,
    column, value, left neighbour, right neighbour), row-major."""
    sub = m[rows]
    row, col = np.nonzero(sub >= low[:, None])
    lim = last[row]
    inner = (col >= 1) & (col <= lim - 1)
    row, col = row[inner], col[inner]
    val = sub[row, col]
    keep = (val >= sub[row, col - 1]) & (val >= sub[row, col + 1])
    return (row[keep], col[keep], val[keep], sub[row, col - 1][keep], sub[row, col + 1][keep])


def golden_maxima(pc: _Pieces, a, b, LK, steps):
    """The golden-section maximum of each |F(e + L) - F(e)|/L on its bracket [a, b]."""
    k = a.size

    def mean(e):
        both = pc.at(np.concatenate([e + LK, e]))
        return np.abs((both[:k] - both[k:]) / LK)

    g = 0.5 * (np.sqrt(5.0) - 1.0)
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = mean(c), mean(d)
    for _ in range(steps):
        left = fc > fd
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        new = np.where(left, b - g * (b - a), a + g * (b - a))
        fn = mean(new)
        c, d = np.where(left, new, d), np.where(left, c, new)
        fc, fd = np.where(left, fn, fd), np.where(left, fc, fn)
    return np.maximum(fc, fd)


def window_sup(F: _Pieces, L, second, floor=None, stride=1, golden_steps=GOLDEN_STEPS):
    """The former ``_window_sup_fast`` (its arguments and result)."""
    L = np.atleast_1d(np.asarray(L, dtype=float))
    m, n = shifted_difference(F, L, stride)
    m /= L[:, None]
    best = m.max(axis=1)
    step = stride * F.h
    slope = 2.0 * float(np.max(np.abs(F.coef[1, :-1]))) + F.h * second
    margin = 0.125 * step**2 * np.minimum(second, 2.0 * slope / L) + 1e-14
    todo = np.ones(L.size, bool) if floor is None else best + margin > np.asarray(floor)
    if not np.any(todo):
        return best
    rows = np.flatnonzero(todo)
    low = best[rows] - margin[rows]
    if floor is not None:
        low = np.maximum(low, np.broadcast_to(floor, L.shape)[rows] - margin[rows])
    last = -(-n[rows] // stride) - 1
    which, col, val, left, right = local_maxima(m, rows, low, last)
    sides = np.stack([left, right])
    row = rows[which]
    lonely = np.setdiff1d(rows, row)
    if row.size:
        local = val + _overshoot(val, sides, step, _local_curvature(F, L[row], col, stride))
        need = local >= best[row]
        if floor is not None:
            need &= local >= np.broadcast_to(floor, L.shape)[row]
        row, col = row[need], col[need]
    if lonely.size:
        row = np.concatenate([row, lonely])
        col = np.concatenate([col, np.argmax(m[lonely], axis=1)])
    arg = F.eta0 + col * step
    LK = L[row]
    a = np.maximum(arg - step, F.eta0)
    b = np.minimum(arg + step, F.end - LK)
    refined = np.full(L.size, -np.inf)
    np.maximum.at(refined, row, golden_maxima(F, a, b, LK, golden_steps))
    return np.maximum(best, refined)


def curvature_window(F: _Pieces, stride: int) -> np.ndarray:
    """The former NumPy form of ``atlas.links.strength._curvature_window``: the per-piece
    bounds of |f'| summed over the coefficient rows, padded, and their sliding-window maximum;
    the compiled ``atlas.links.kernels.curvature_window`` must equal it bit for bit."""
    deg = F.coef.shape[0]
    p = np.arange(1, deg)
    weight = ((p + 1) * p * F.h ** (p - 1))[:, None]
    per_piece = (weight * np.abs(F.coef[1:])).sum(axis=0)  # (n,): bound of |f'| on piece k
    span = 2 * stride + 2
    padded = np.concatenate(
        [per_piece, np.full(span, per_piece[-2] if per_piece.size > 1 else 0.0)]
    )
    return np.lib.stride_tricks.sliding_window_view(padded, span).max(axis=1)

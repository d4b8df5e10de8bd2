"""Failure-event location inside a Verlet step: the first root of a cubic Hermite interpolant.

A criterion functional g(t) (g >= 0: the bond fails) is known at both ends of a step with its
exact time derivative; the failure time is the first root of the cubic Hermite interpolant
through (g0, dg0) and (g1, dg1) on theta in [0, 1] (theta = fraction of the step). The cubic
is exact for a linear opening under the brittle criterion and O(dt^4) in general.

The compiled engine (``numba_kernels``) uses the same arithmetic compiled for scalars
(``atlas.criteria.compiled.hermite_scalar``), so both engines place failures at the same times
to round-off.
"""

from __future__ import annotations

import numpy as np

from atlas.criteria.kernels import hermite

__all__ = ["N_BISECT", "N_SCAN", "first_root", "hermite"]

N_SCAN = 16  # sub-intervals scanned for the first sign change (the cubic may overshoot)
N_BISECT = 50  # bisection halvings: 2^-50 of a step, ~1e-17 in time at dt = 0.01


def first_root(g0, d0, g1, d1, n_scan=N_SCAN, n_bisect=N_BISECT):
    """First theta in [0, 1] where the Hermite cubic through (g0, d0), (g1, d1) reaches 0.

    Vectorised over events. g0 < 0 <= g1 is the usual case; g0 >= 0 gives theta = 0. A scan
    over ``n_scan`` sub-intervals finds the first sign change, then bisection refines it.
    """
    g0, d0, g1, d1 = (np.atleast_1d(np.asarray(x, dtype=float)) for x in (g0, d0, g1, d1))
    theta = np.zeros_like(g0)
    todo = g0 < 0
    if not np.any(todo):
        return theta
    grid = np.linspace(0.0, 1.0, n_scan + 1)
    vals = hermite(grid[None, :], g0[:, None], d0[:, None], g1[:, None], d1[:, None])
    vals[:, -1] = np.maximum(vals[:, -1], 0.0)  # g1 >= 0 by construction of the event
    hit = vals >= 0
    first = np.argmax(hit, axis=1)  # first grid point with g >= 0 (>= 1 where todo)
    lo = grid[np.maximum(first - 1, 0)]
    hi = grid[first]
    for _ in range(n_bisect):
        mid = 0.5 * (lo + hi)
        pos = hermite(mid, g0, d0, g1, d1) >= 0
        hi = np.where(pos, mid, hi)
        lo = np.where(pos, lo, mid)
    theta[todo] = hi[todo]
    return theta

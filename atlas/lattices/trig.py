"""Sine and cosine of the grid passes (the solver's FFT grid: thousands of points per call).

``sin`` and ``sin_cos`` give NumPy's values to within 2 ulp, ~10x faster (compiled, vectorised
fdlibm kernels: atlas.lattices._trig_compiled); non-finite points give NaN as NumPy's do, and
an array with a point beyond TRIG_MAX (1e5) is left to NumPy. For the few-point evaluations
(roots, residues) the lattices keep NumPy's libm, whose doubles the scalar root search repeats.
"""

from __future__ import annotations

import numpy as np


def kernels():
    """atlas.lattices._trig_compiled, imported on first use."""
    # lazy: numba's import (~0.3 s) is paid by the first solve, never by the command line
    from atlas.lattices import _trig_compiled

    return _trig_compiled


def sin(x) -> np.ndarray:
    """sin x of a real array (within 2 ulp of np.sin)."""
    x = np.asarray(x, dtype=float)
    flat = np.ascontiguousarray(x).ravel()
    out = np.empty(flat.shape)
    kern = kernels()
    if not kern.sin_into(flat, out):  # a point beyond TRIG_MAX or NaN: NumPy decides
        return np.sin(x)
    return out.reshape(x.shape)


def sin_cos(x) -> tuple[np.ndarray, np.ndarray]:
    """(sin x, cos x) of a real array (within 2 ulp of np.sin, np.cos)."""
    x = np.asarray(x, dtype=float)
    flat = np.ascontiguousarray(x).ravel()
    s, c = np.empty(flat.shape), np.empty(flat.shape)
    kern = kernels()
    if not kern.sin_cos_into(flat, s, c):
        return np.sin(x), np.cos(x)
    return s.reshape(x.shape), c.reshape(x.shape)


def sinc(x) -> np.ndarray:
    """np.sinc(x) = sin(pi x)/(pi x) (1 at x = 0), with ``sin``."""
    x = np.asarray(x, dtype=float)
    y = np.pi * np.where(x == 0, 1.0e-20, x)
    return sin(y) / y

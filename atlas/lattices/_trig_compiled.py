"""Compiled sine and cosine for the passes over the solver's FFT grid (atlas.lattices.trig).

NumPy's float64 sin and cos are libm's scalar calls on this machine (~9 ns a point); these
loops are the fdlibm kernels (Cody-Waite reduction by pi/2 in three parts, the degree-13 sine
and degree-14 cosine polynomials on [-pi/4, pi/4]) written without branches, so that the
compiler vectorises them: ~1 ns a point, within 2 ulp of libm's doubles for |x| <= TRIG_MAX
(measured on 2e6 uniform points of [-1e4, 1e4]: 83 % of them equal, none off by more than
2 ulp; 1 ulp on [-200, 200]).

Imported lazily (numba costs ~0.3 s to import; the command line never needs it).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: beyond it the reduction's n pi/2 (33 bits of pi/2 times n) is no longer exact enough: the
#: callers fall back to NumPy's libm there (the grid's wavenumbers stay below ~1e4)
TRIG_MAX = 1.0e5

_INV_PIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e00  # the first 33 bits of pi/2
_PIO2_2 = 6.07710050630396597660e-11  # the next 33 bits
_PIO2_3 = 2.02226624871116645580e-21  # the rest
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


@njit(cache=True, inline="always")
def _sin_cos(x):
    """(sin x, cos x): x = n pi/2 + r, |r| <= pi/4, the kernels at r and the quadrant n mod 4."""
    fn = np.floor(x * _INV_PIO2 + 0.5)
    r = ((x - fn * _PIO2_1) - fn * _PIO2_2) - fn * _PIO2_3
    z = r * r
    s = r + (z * r) * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    rc = z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    c = w + (((1.0 - w) - hz) + z * rc)
    if abs(x) < 7.450580596923828e-09:  # |x| < 2^-27: sin x = x to the last bit (and -0 kept)
        s = x
    q = np.int64(fn) & 3
    odd = (q & 1) == 1
    s1 = c if odd else s
    c1 = s if odd else c
    return (-s1 if (q & 2) else s1), (-c1 if ((q + 1) & 2) else c1)


@njit(cache=True)
def sin_cos_into(x, s, c):
    """s, c = sin x, cos x (1-d float arrays); returns whether every |x| <= TRIG_MAX (NaN: no).
    (A count, not a max: an integer reduction keeps the loop vectorised.)"""
    out = 0
    for i in range(x.size):
        a, b = _sin_cos(x[i])
        s[i] = a
        c[i] = b
        out += abs(x[i]) <= TRIG_MAX
    return out == x.size


@njit(cache=True)
def sin_into(x, s):
    """s = sin x (1-d float arrays); returns whether every |x| <= TRIG_MAX (``sin_cos_into``)."""
    out = 0
    for i in range(x.size):
        a, _ = _sin_cos(x[i])
        s[i] = a
        out += abs(x[i]) <= TRIG_MAX
    return out == x.size


@njit(cache=True, inline="always")
def _sin(x):
    s, _ = _sin_cos(x)
    return s


@njit(cache=True, inline="always")
def _sinc(x):
    """np.sinc(x) = sin(pi x)/(pi x) as atlas.lattices.trig.sinc: pi max(x, 1e-20 at 0)."""
    y = np.pi * (1.0e-20 if x == 0 else x)
    return _sin(y) / y


@njit(cache=True, error_model="numpy")
def chain_f_grid(k, v, gamma, scale, shift, mode, near_root, out):
    """ChainBranch's f (mode 0: acoustic, gamma = 0, Omega = 2 sin(k/2) signed; 1: general,
    sqrt Omega^2) or f/k^2 (mode 2: acoustic, gamma = 0, a = sinc; 3: acoustic general) on the
    grid k, the operations of ``ChainBranch._f`` / ``_f_reduced`` in their order with this
    module's sine, into ``out``; returns how many points have |f| < near_root times the
    cancelling terms' size ((v k)^2, or v^2 for f/k^2), the caller redoing them with libm,
    and whether every |k| <= TRIG_MAX (otherwise the caller takes NumPy's route)."""
    sq = math.sqrt(scale)
    count = 0
    inside = 0
    for i in range(k.size):
        inside += abs(k[i]) <= TRIG_MAX
    if inside != k.size:
        return count, False
    if mode == 0:
        for i in range(k.size):
            x = k[i]
            s = 2.0 * _sin(0.5 * x)
            if scale != 1.0:
                s = sq * s
            f = (s - v * x) * (s + v * x)
            out[i] = f
            vx = v * x
            count += abs(f) < near_root * (vx * vx)
    elif mode == 1:
        for i in range(k.size):
            x = k[i]
            h = _sin(0.5 * x)
            om2 = 4.0 * (h * h)
            if gamma != 0.0:
                g = _sin(x)
                om2 = om2 + 4.0 * gamma * (g * g)
            if scale != 1.0:
                om2 = scale * om2
            if shift != 0.0:
                om2 = om2 + shift
            s = math.sqrt(om2)
            f = (s - v * x) * (s + v * x)
            out[i] = f
            vx = v * x
            count += abs(f) < near_root * (vx * vx)
    else:
        for i in range(k.size):
            x = k[i]
            if mode == 2:
                a = _sinc(x / (2.0 * np.pi))
                if scale != 1.0:
                    a = sq * a
            else:
                c1 = _sinc(x / (2.0 * np.pi))
                o = c1 * c1
                if gamma != 0.0:
                    c2 = _sinc(x / np.pi)
                    o = o + 4.0 * gamma * (c2 * c2)
                if scale != 1.0:
                    o = scale * o
                a = math.sqrt(o)
            f = (a - v) * (a + v)
            out[i] = f
            count += abs(f) < near_root * (v * v)
    return count, True

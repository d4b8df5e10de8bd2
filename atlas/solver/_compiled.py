"""Compiled loops of the Wiener-Hopf solve (atlas.solver.wiener_hopf): the per-speed passes over
the FFT grid that NumPy would make as a dozen small-array temporaries each.

Each kernel is the arithmetic of the NumPy code it replaces, point by point and in the same
order of operations where that order is cheap to keep; only the reductions (sums over the grid)
run sequentially instead of pairwise, which moves results by round-off (measured: w by
< 1e-13, G/G0 by < 1e-15; tests/solver/test_wiener_hopf.py against the frozen reference).

Imported lazily by the solver (numba costs ~0.3 s to import; the command line never needs it).
Units as in atlas.solver.wiener_hopf: lattice spacings, v_c = 1, w0 = 1.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def bump_remainder(U_sub, AQr, AQi, Er, Ei, zero_bad):
    """U_sub - sum_c e^{ick} (AQr_c + i AQi_c) on the positive half (the jump bumps'
    transforms, ``_BumpBasis.transform``: AQ = A @ Q by BLAS, e^{ick} = Er + i Ei cached per
    grid); ``zero_bad``: the non-finite points (on a pole) set to 0. One pass, no temporaries."""
    nc, nh = AQr.shape
    sr = np.zeros(nh)
    si = np.zeros(nh)
    for c in range(nc):  # centre-major: the inner loop runs along contiguous rows (SIMD)
        for j in range(nh):
            er = Er[c, j]
            ei = Ei[c, j]
            ar = AQr[c, j]
            ai = AQi[c, j]
            sr[j] += er * ar - ei * ai
            si[j] += er * ai + ei * ar
    out = np.empty(nh, dtype=np.complex128)
    for j in range(nh):
        ur = U_sub[j].real - sr[j]
        ui = U_sub[j].imag - si[j]
        if zero_bad and not (math.isfinite(ur) and math.isfinite(ui)):
            ur = 0.0
            ui = 0.0
        out[j] = complex(ur, ui)
    return out


@njit(cache=True)
def analytic_parts(eta, d, m, beta, pole_p, pole_amp, pole_side, B, C, bump_c, bump_q, bump_ell):
    """The analytically subtracted parts at eta (``AnalyticParts.analytic``): the waves and
    quasi-waves amp e^{-ip eta} x (the d-th derivative of the cut-off times the wave), 2 Re
    of their sum, the far field (C - B eta) g(eta) behind, and the bumps e^{-y} Q_d(y)/ell^d,
    y = (eta - c)/ell >= 0 (bump_q: the coefficients of Q_d, ascending). amp = weight side i R
    for the poles with Re p >= 0 (the others are their mirrors). Orders d >= 2 take the
    second-derivative formula for the waves and the far field, as the NumPy code does."""
    out = np.empty(eta.size)
    npole = pole_p.size
    nb, size = bump_q.shape
    for i in range(eta.size):
        x = eta[i]
        side = 1 if x < 0 else -1
        sb = side * beta
        E = math.exp(sb * x)
        one = 1.0 - E
        g0 = one**m
        g1 = -m * sb * E * one ** (m - 1)
        g2 = -m * beta**2 * E * one ** (m - 2) * (one - (m - 1) * E)
        acc = 0j
        for j in range(npole):
            if pole_side[j] != side:
                continue
            p = pole_p[j]
            if d == 0:
                shape = complex(g0, 0.0)
            elif d == 1:
                shape = g1 - 1j * p * g0
            else:
                shape = g2 - 2j * p * g1 - p * p * g0
            acc += pole_amp[j] * np.exp(-1j * p * x) * shape
        part = 2.0 * acc.real
        if side > 0:
            lin = C - B * x
            if d == 0:
                part += lin * g0
            elif d == 1:
                part += -B * g0 + lin * g1
            else:
                part += 2 * -B * g1 + lin * g2
        for b in range(nb):
            ell = bump_ell[b]
            y = (x - bump_c[b]) / ell
            if y >= 0.0:
                h = 0.0
                for n in range(size - 1, -1, -1):
                    h = h * y + bump_q[b, n]
                part += math.exp(-y) * h / ell**d
        out[i] = part
    return out


@njit(cache=True)
def inversion_inputs(U_reg, xi):
    """The three arrays whose FFTs give the remainder (``inversion_step``): (1 + k) U,
    -k^2 (1 + k) U and U/(-ik) = i U/k, stacked, and Re sum U/(-ik)."""
    n = U_reg.size
    out = np.empty((3, n), dtype=np.complex128)
    s = 0.0
    for j in range(n):
        k = xi[j]
        u = U_reg[j]
        p1 = (1.0 + k) * u
        out[0, j] = p1
        out[1, j] = p1 * -(k * k)
        ui = u * (1j / k)
        out[2, j] = ui
        s += ui.real
    return out, s

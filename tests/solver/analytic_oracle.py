"""The closed-form integral of the analytic parts in NumPy: the oracle of the compiled pass
``atlas.solver._compiled.analytic_integral`` (``AnalyticParts.analytic_integral``).

Every pole is summed on its own (the mirrors -conj(p) included, no 2 Re), each cut-off term
c_j (e^{a_j eta} - 1)/a_j by NumPy's complex expm1, the far field's and the bumps' integrals
term by term; the real part is taken at the end. The same closed forms in another order of
operations: the compiled pass must agree with it to rounding (tests/solver/test_compiled.py).
Units: lattice spacings, w0 = 1.
"""

from __future__ import annotations

from math import comb, factorial

import numpy as np


def bump_integral(x, coeffs) -> np.ndarray:
    """int_0^x H(t) e^{-t} sum_n a_n t^n dt = sum_n a_n n! (1 - e^{-x} sum_{k<=n} x^k/k!)."""
    x = np.maximum(np.asarray(x, dtype=float), 0.0)
    out = np.zeros_like(x)
    e = np.exp(-x)
    for n, a in enumerate(coeffs):
        if a == 0.0:
            continue
        partial = np.zeros_like(x)
        term = np.ones_like(x)
        for k in range(n + 1):
            if k:
                term = term * x / k
            partial += term
        out += a * factorial(n) * (1.0 - e * partial)
    return out


def analytic_integral(parts, eta) -> np.ndarray:
    """int_0^eta of ``parts.analytic`` (an ``atlas.solver.wiener_hopf.AnalyticParts``)."""
    eta = np.asarray(eta, dtype=float)
    out = np.zeros(eta.shape, dtype=complex)
    behind = eta < 0
    ahead = ~behind
    m, b = parts.order, parts.beta
    terms = [(comb(m, j) * (-1) ** j, j * b) for j in range(m + 1)]
    for pole in parts.poles + parts.quasi_poles:
        sel = behind if pole.side > 0 else ahead
        sgn = 1.0 if pole.side > 0 else -1.0
        x = eta[sel]
        acc = np.zeros(x.shape, dtype=complex)
        for c, jb in terms:
            a = -1j * pole.p + sgn * jb
            acc += c * np.expm1(a * x) / a
        out[sel] += sgn * 1j * pole.residue * acc
    x = eta[behind]
    acc = np.zeros(x.shape, dtype=complex)
    for c, jb in terms:
        if jb == 0.0:
            acc += c * (parts.C * x - 0.5 * parts.B * x**2)
        else:  # int_0^x (C - B t) e^{a t} dt
            a = jb
            ex = np.exp(a * x)
            acc += c * (((parts.C - parts.B * x) * ex - parts.C) / a + parts.B * (ex - 1.0) / a**2)
    out[behind] += acc
    for c, coeffs, ell in parts.bumps:
        base = bump_integral(np.array(-c / ell), coeffs)
        out += ell * (bump_integral((eta - c) / ell, coeffs) - base)
    return out.real


def reg_int_interp(state, eta) -> np.ndarray:
    """W_reg = int_0 u_reg at eta by quintic Hermite on (W_reg, u_reg, u_reg') of the stored
    grid (``SteadyState._reg_int_interp``), constant beyond the grid's ends: the NumPy form
    that the compiled ``_compiled.reg_int_interp`` replaced, the same operations in its order."""
    eta = np.asarray(eta, dtype=float)
    n = state.reg.shape[1]
    t = (eta - state.eta0) / state.deta
    inside = (t >= 0) & (t <= n - 1)
    out = np.zeros(eta.shape)
    out[t > n - 1] = state.reg_int[-1]
    out[t < 0] = state.reg_int[0]
    ti = t[inside]
    i0 = np.clip(np.floor(ti).astype(int), 0, n - 2)
    s = ti - i0
    hs = state.deta
    y0, y1 = state.reg_int[i0], state.reg_int[i0 + 1]
    d0, d1 = state.reg[0][i0] * hs, state.reg[0][i0 + 1] * hs
    c0, c1 = state.reg[1][i0] * hs**2, state.reg[1][i0 + 1] * hs**2
    s2, s3 = s * s, s * s * s
    s4, s5 = s3 * s, s3 * s * s
    out[inside] = (
        y0 * (1 - 10 * s3 + 15 * s4 - 6 * s5)
        + d0 * (s - 6 * s3 + 8 * s4 - 3 * s5)
        + c0 * 0.5 * (s2 - 3 * s3 + 3 * s4 - s5)
        + y1 * (10 * s3 - 15 * s4 + 6 * s5)
        + d1 * (-4 * s3 + 7 * s4 - 3 * s5)
        + c1 * 0.5 * (s3 - 2 * s4 + s5)
    )
    return out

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

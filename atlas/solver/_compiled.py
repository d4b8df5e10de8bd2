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

from atlas.lattices import _jumps_compiled, _trig_compiled  # warmed with these loops

#: points per block of the passes over the FFT grid that sweep it once per root or per power
#: (``root_product``, ``bump_basis_rows``): the grid at low speed (2^17 points on the positive
#: half at v = 0.005, 1 MB per array) does not stay in the cache over ~200 roots, a block of
#: 2048 points (16 kB per array) does. The loops run over views of the block indexed from 0:
#: an index offset by the block's start is not vectorised (the wrap-around of negative
#: indices cannot be ruled out)
ROOT_BLOCK = 2048


@njit(cache=True, error_model="numpy")
def bump_remainder(U_sub, AQr, AQi, Er, Ei, zero_bad, out):
    """U_sub - sum_c e^{ick} (AQr_c + i AQi_c) on the positive half (the jump bumps'
    transforms, ``_BumpBasis.transform``: AQ = A @ Q by BLAS, e^{ick} = Er + i Ei cached per
    grid); ``zero_bad``: the non-finite points (on a pole) set to 0. Per block of ROOT_BLOCK
    points, centre by centre along the block (SIMD, the sums in the cache), no temporaries.
    Written into ``out`` (complex, the size of U_sub; may be U_sub itself), returned."""
    nc, nh = AQr.shape
    sr = np.empty(ROOT_BLOCK)
    si = np.empty(ROOT_BLOCK)
    for i0 in range(0, nh, ROOT_BLOCK):
        m = min(ROOT_BLOCK, nh - i0)
        for j in range(m):
            sr[j] = 0.0
            si[j] = 0.0
        for c in range(nc):
            er_b = Er[c, i0 : i0 + m]
            ei_b = Ei[c, i0 : i0 + m]
            ar_b = AQr[c, i0 : i0 + m]
            ai_b = AQi[c, i0 : i0 + m]
            for j in range(m):
                er = er_b[j]
                ei = ei_b[j]
                ar = ar_b[j]
                ai = ai_b[j]
                sr[j] += er * ar - ei * ai
                si[j] += er * ai + ei * ar
        ub = U_sub[i0 : i0 + m]
        ob = out[i0 : i0 + m]
        for j in range(m):
            ur = ub[j].real - sr[j]
            ui = ub[j].imag - si[j]
            if zero_bad and not (math.isfinite(ur) and math.isfinite(ui)):
                ur = 0.0
                ui = 0.0
            ob[j] = complex(ur, ui)
    return out


@njit(cache=True, error_model="numpy")
def bump_basis_rows(xh, ell, Qr, Qi):
    """(Re, Im) of ell n! q^(n+1), q = 1/(1 - ik ell) = (1 + ik ell)/(1 + (k ell)^2), rows
    n = 0..size-1 (the rows of Qr and Qi, written in place and returned), on the positive half
    xh (``_BumpBasis``): per block of ROOT_BLOCK points q once per point, then the powers row
    by row along the block (vector instructions; the same operations per point as a pass point
    by point)."""
    nh = xh.size
    size = Qr.shape[0]
    fact = np.empty(size)
    f = 1.0
    for n in range(size):
        fact[n] = ell * f
        f *= n + 1.0
    qr = np.empty(ROOT_BLOCK)
    qi = np.empty(ROOT_BLOCK)
    ar = np.empty(ROOT_BLOCK)
    ai = np.empty(ROOT_BLOCK)
    for i0 in range(0, nh, ROOT_BLOCK):
        xb = xh[i0 : i0 + ROOT_BLOCK]  # blocks of points: the scratch rows stay in the cache
        m = xb.size
        for j in range(m):
            t = xb[j] * ell
            den = 1.0 / (1.0 + t * t)
            qr[j] = den
            qi[j] = t * den
            ar[j] = den
            ai[j] = t * den
        for n in range(size):
            fn = fact[n]
            rr = Qr[n, i0 : i0 + m]
            ri = Qi[n, i0 : i0 + m]
            for j in range(m):
                rr[j] = fn * ar[j]
                ri[j] = fn * ai[j]
                br = ar[j] * qr[j] - ai[j] * qi[j]
                ai[j] = ar[j] * qi[j] + ai[j] * qr[j]
                ar[j] = br
    return Qr, Qi


@njit(cache=True, error_model="numpy")
def _cutoff_derivatives(E, one, m, s):
    """g, g', g'', g''' of the cut-off g = (1 - E)^m, E = e^{s eta} (s = +-beta, one = 1 - E):
    g' = -m s E (1 - E)^(m-1), g'' = -m s^2 E (1 - E)^(m-2) (1 - mE),
    g''' = -m s^3 E (1 - E)^(m-3) (1 - (3m-1) E + m^2 E^2). For m < n the polynomial carries
    the missing factors of 1 - E (m = 1: g'' = -s^2 E, g''' = -s^3 E; m = 2: g''' = -2 s^3 E
    (1 - 4E)), written out so that eta = 0 (E = 1) never gives 0 * inf."""
    g0 = one**m
    g1 = -m * s * E * one ** (m - 1)
    if m >= 2:
        g2 = -m * s**2 * E * one ** (m - 2) * (one - (m - 1) * E)
    else:
        g2 = -m * s**2 * E
    if m >= 3:
        g3 = -m * s**3 * E * one ** (m - 3) * (1.0 - (3 * m - 1) * E + m * m * E * E)
    elif m == 2:
        g3 = -m * s**3 * E * (1.0 - 4.0 * E)
    else:
        g3 = -m * s**3 * E
    return g0, g1, g2, g3


@njit(cache=True, error_model="numpy", inline="always")
def _wave_shape(p, d, g0, g1, g2, g3):
    """d-th derivative of e^{-ip eta} (1 - E)^m over e^{-ip eta}, from the cut-off's
    derivatives g0..g3 (``_cutoff_derivatives``), d <= 3 (Leibniz)."""
    if d == 0:
        return complex(g0, 0.0)
    if d == 1:
        return g1 - 1j * p * g0
    if d == 2:
        return g2 - 2j * p * g1 - p * p * g0
    return g3 - 3j * p * g2 - 3.0 * p * p * g1 + 1j * p * p * p * g0


@njit(cache=True, error_model="numpy", inline="always")
def _far_derivative(d, x, B, C, g0, g1, g2, g3):
    """d-th derivative of the far field (C - B eta)(1 - E)^m behind the tip, d <= 3."""
    lin = C - B * x
    if d == 0:
        return lin * g0
    if d == 1:
        return -B * g0 + lin * g1
    if d == 2:
        return 2 * -B * g1 + lin * g2
    return 3 * -B * g2 + lin * g3


@njit(cache=True, error_model="numpy")
def analytic_parts(eta, d, m, beta, pole_p, pole_amp, pole_side, B, C, bump_c, bump_q, bump_ell):
    """The analytically subtracted parts at eta (``AnalyticParts.analytic``): the waves and
    quasi-waves amp e^{-ip eta} x (the d-th derivative of the cut-off times the wave), 2 Re
    of their sum, the far field (C - B eta) g(eta) behind, and the bumps e^{-y} Q_d(y)/ell^d,
    y = (eta - c)/ell >= 0 (bump_q: the coefficients of Q_d, ascending). amp = weight side i R
    for the poles with Re p >= 0 (the others are their mirrors). Orders d = 0..3, by Leibniz:
    the wave's d-th derivative is e^{-ip eta} sum_j C(d, j) (-ip)^j g^(d-j), the far field's
    (C - B eta) g^(d) - d B g^(d-1) (``_cutoff_derivatives``); the caller refuses others."""
    out = np.empty(eta.size)
    npole = pole_p.size
    nb, size = bump_q.shape
    for i in range(eta.size):
        x = eta[i]
        side = 1 if x < 0 else -1
        sb = side * beta
        E = math.exp(sb * x)
        one = 1.0 - E
        g0, g1, g2, g3 = _cutoff_derivatives(E, one, m, sb)
        acc = 0j
        for j in range(npole):
            if pole_side[j] != side:
                continue
            p = pole_p[j]
            shape = _wave_shape(p, d, g0, g1, g2, g3)
            acc += pole_amp[j] * np.exp(-1j * p * x) * shape
        part = 2.0 * acc.real
        if side > 0:
            part += _far_derivative(d, x, B, C, g0, g1, g2, g3)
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


@njit(cache=True, error_model="numpy")
def analytic_parts_orders(
    eta, m, beta, pole_p, pole_amp, pole_side, B, C, bump_c, bump_qs, bump_ell
):
    """``analytic_parts`` of the orders d = 0..len(bump_qs) - 1 at eta, one row each (bump_qs[d]:
    the bumps' coefficients of Q_d): one call for the jump iteration's few probe points instead
    of one per order, the same pass per order (the same doubles)."""
    out = np.empty((bump_qs.shape[0], eta.size))
    for d in range(bump_qs.shape[0]):
        out[d] = analytic_parts(
            eta, d, m, beta, pole_p, pole_amp, pole_side, B, C, bump_c, bump_qs[d], bump_ell
        )
    return out


#: a uniform-grid recurrence (``analytic_parts_uniform``, ``analytic_integral_uniform``) is
#: re-based on a direct exponential every REBASE points: after r < REBASE products by the step
#: factor e^{sh} the relative error is at most u_0 + r (u_s + u_x), u_0 <= 3u and u_s <= 3u the
#: errors of a direct complex exponential (e^{Re} by exp, cos and sin, each within 1 ulp, and
#: their product) and u_x <= sqrt(5) u that of one complex product (u = 2^-53): at most
#: 3u + 31 (3 + sqrt 5) u = 165u = 1.8e-14 for REBASE = 32 (tests/solver/test_uniform.py
#: checks 1e-13 against direct exponentials)
REBASE = 32
#: below this |a eta| the uniform integral takes e^{a eta} - 1 by expm1 (the direct form)
SMALL_EXPONENT = 0.5


#: points per block of the uniform kernels' bump sums: their scratch arrays stay small (fresh
#: large arrays cost a page fault per 4 kB, measured ~40 % of the sums at 61441 points)
BLOCK = 2048


@njit(cache=True, error_model="numpy")
def _bump_layout(eta0, h, n, bump_c, bump_ell):
    """Per bump on the grid eta0 + i h (i < n, dyadic): the first index with y = (eta - c)/ell
    >= 0 (n if none), whether it reads the shared table of e^{-K h/ell} (its centre a multiple
    of h and its ell the first such bump's: then eta - c = K h exactly, K = koff + i, so the
    table holds the same doubles exp(-((eta - c)/ell)) as the direct form), and koff."""
    nb = bump_c.size
    start = np.full(nb, n, dtype=np.int64)
    shared = np.zeros(nb, dtype=np.bool_)
    koff = np.zeros(nb, dtype=np.int64)
    k0 = eta0 / h
    ref = -1.0
    for b in range(nb):
        c = bump_c[b]
        ell = bump_ell[b]
        i = max(min(math.ceil((c - eta0) / h), n), 0)  # then the exact test decides
        while i > 0 and (eta0 + (i - 1) * h - c) / ell >= 0.0:
            i -= 1
        while i < n and not (eta0 + i * h - c) / ell >= 0.0:
            i += 1
        start[b] = i
        kc = c / h
        if kc == math.floor(kc) and abs(kc) < 2.0**51 and abs(k0) < 2.0**51:
            if ref < 0.0:
                ref = ell
            if ell == ref:
                shared[b] = True
                koff[b] = np.int64(k0) - np.int64(kc)
    return start, shared, koff, ref


@njit(cache=True, error_model="numpy")
def _bump_table(n, h, start, shared, koff, ref):
    """The shared table e^{-K h/ref} over every K that a shared bump reads on the grid (one exp
    per distinct K: the bumps at the integers share all but their offsets), and its first K."""
    lo = np.int64(2**62)
    hi = -lo
    for b in range(start.size):
        if shared[b] and start[b] < n:
            lo = min(lo, koff[b] + start[b])
            hi = max(hi, koff[b] + n - 1)
    if lo > hi:
        return np.empty(0), lo
    tab = np.empty(hi - lo + 1)
    for k in range(lo, hi + 1):
        tab[k - lo] = math.exp(-((k * h) / ref))
    return tab, lo


@njit(cache=True, error_model="numpy")
def _bump_exponentials(e, tab, lo, i0, m, eta0, h, bump_c, bump_ell, start, shared, koff):
    """Rows of e (columns 0..m-1: the points i0..i0+m-1): e^{-y} of each bump where y >= 0, 1
    before its start (what exp(-max(y, 0)) gives there); the shared bumps read the table of
    ``_bump_table`` (first K lo), the others take one exp per point."""
    for b in range(bump_c.size):
        c = bump_c[b]
        ell = bump_ell[b]
        a = min(max(start[b] - i0, 0), m)
        row = e[b]
        for j in range(a):
            row[j] = 1.0
        if shared[b]:
            # views from the bump's start: loops from 0 over them vectorise
            off = koff[b] + i0 - lo
            dst = row[a:m]
            src = tab[off + a : off + m]
            for j in range(dst.size):
                dst[j] = src[j]
        else:
            for j in range(a, m):
                row[j] = math.exp(-((eta0 + (i0 + j) * h - c) / ell))


@njit(cache=True, error_model="numpy")
def analytic_parts_uniform(
    eta0, h, n, d, m, beta, pole_p, pole_amp, pole_side, B, C, bump_c, bump_q, bump_ell
):
    """``analytic_parts`` on the uniform grid eta_i = eta0 + i h (i < n, h > 0, a dyadic grid:
    ``wiener_hopf._is_dyadic``). The waves' e^{-ip eta} and the cut-off's e^{sb eta} run by
    recurrence (e^{-ip(eta+h)} = e^{-ip eta} e^{-iph}, re-based every REBASE points and where
    the side of the tip changes: relative error <= 1.8e-14); the bumps are summed point by
    point in the same order as ``analytic_parts``, with the points innermost (vector
    instructions) and their e^{-y} from ``_bump_exponentials``: the bumps' part is the same
    numbers as the direct form's."""
    out = np.empty(n)
    _waves_uniform(out, eta0, h, d, m, beta, pole_p, pole_amp, pole_side, B, C)
    _add_bumps_uniform(out, eta0, h, d, bump_c, bump_q, bump_ell)
    return out


@njit(cache=True, error_model="numpy")
def _waves_uniform(out, eta0, h, d, m, beta, pole_p, pole_amp, pole_side, B, C):
    """The waves' and the far field's part of ``analytic_parts_uniform`` into out (its
    length: the number of points), by recurrence."""
    n = out.size
    npole = pole_p.size
    wave = np.zeros(npole, dtype=np.complex128)
    wstep = np.empty(npole, dtype=np.complex128)
    for j in range(npole):
        wstep[j] = np.exp(-1j * pole_p[j] * h)
    n_ahead = 0
    for j in range(npole):
        if pole_side[j] < 0:
            n_ahead += 1
    E = 0.0
    Estep = 0.0
    prev = 0
    for i in range(n):
        x = eta0 + i * h
        side = 1 if x < 0 else -1
        if side < 0 and n_ahead == 0:  # nothing but the bumps ahead
            out[i] = 0.0
            prev = 0
            continue
        sb = side * beta
        if i % REBASE == 0 or side != prev:
            E = math.exp(sb * x)
            Estep = math.exp(sb * h)
            for j in range(npole):
                if pole_side[j] == side:
                    wave[j] = np.exp(-1j * pole_p[j] * x)
        else:
            E *= Estep
            for j in range(npole):
                if pole_side[j] == side:
                    wave[j] *= wstep[j]
        prev = side
        one = 1.0 - E
        g0, g1, g2, g3 = _cutoff_derivatives(E, one, m, sb)
        acc = 0j
        for j in range(npole):
            if pole_side[j] != side:
                continue
            p = pole_p[j]
            shape = _wave_shape(p, d, g0, g1, g2, g3)
            acc += pole_amp[j] * wave[j] * shape
        part = 2.0 * acc.real
        if side > 0:
            part += _far_derivative(d, x, B, C, g0, g1, g2, g3)
        out[i] = part


@njit(cache=True, error_model="numpy")
def _add_bumps_uniform(out, eta0, h, d, bump_c, bump_q, bump_ell):
    """out += each bump's e^{-y} Q_d(y)/ell^d where y >= 0, in ``analytic_parts``' order per
    point, by blocks of BLOCK points with the points innermost (vector instructions) and e^{-y}
    from ``_bump_exponentials``: the same numbers as the direct form."""
    n = out.size
    nb, size = bump_q.shape
    start, shared, koff, ref = _bump_layout(eta0, h, n, bump_c, bump_ell)
    tab, lo = _bump_table(n, h, start, shared, koff, ref)
    e = np.empty((nb, BLOCK))
    y = np.empty(BLOCK)
    hq = np.empty(BLOCK)
    for i0 in range(0, n, BLOCK):
        m = min(BLOCK, n - i0)
        _bump_exponentials(e, tab, lo, i0, m, eta0, h, bump_c, bump_ell, start, shared, koff)
        for b in range(nb):
            a = min(max(start[b] - i0, 0), m)
            if a == m:
                continue
            ell = bump_ell[b]
            ell_d = ell**d
            c = bump_c[b]
            for j in range(m):
                y[j] = (eta0 + (i0 + j) * h - c) / ell
                hq[j] = 0.0
            for q in range(size - 1, -1, -1):
                cq = bump_q[b, q]
                for j in range(m):
                    hq[j] = hq[j] * y[j] + cq
            ob = out[i0 + a : i0 + m]  # views from the bump's start (loops from 0 vectorise)
            eb = e[b, a:m]
            hb = hq[a:m]
            if d == 0:  # ell^0 = 1: the division is exact, x / 1 = x
                for j in range(ob.size):
                    ob[j] += eb[j] * hb[j]
            else:
                for j in range(ob.size):
                    ob[j] += eb[j] * hb[j] / ell_d


@njit(cache=True, error_model="numpy")
def _complex_expm1(xr, cy, sy, sh):
    """e^z - 1 for z = xr + iy as NumPy writes it (Re = expm1(xr) cos y - 2 sin^2(y/2),
    Im = e^xr sin y), given cy = cos y, sy = sin y, sh = sin(y/2): accurate for small |z|."""
    return complex(math.expm1(xr) * cy - 2.0 * sh * sh, math.exp(xr) * sy)


@njit(cache=True, error_model="numpy")
def _bump_integral(x, a):
    """int_0^x H(t) e^{-t} sum_n a_n t^n dt = sum_n a_n n! (1 - e^{-x} sum_{k<=n} x^k/k!) for one
    bump (a: its coefficients, ascending). The NumPy form's sums in its order: the partial sums
    grow by one term x^n/n! = (x^{n-1}/(n-1)!) x / n per n (each the number NumPy adds up),
    then a_n n! (1 - e^{-x} partial) accumulate over n. The a_n n! are large (~10^3) and
    alternate, so W's last bits follow every rounding here: regrouping into one polynomial or
    products by 1/n would move W at the tip by ~5e-12 (measured), three times the spread that
    the exponential's last bit (NumPy's vs libm's) already leaves. x <= 0 gives exactly 0, as
    1 - 1 does there."""
    if not x > 0.0:
        return 0.0
    e = math.exp(-x)
    out = 0.0
    fact = 1.0
    term = 1.0
    partial = 1.0
    for n in range(a.size):
        if n:
            fact *= n
            term = term * x / n
            partial += term
        if a[n] != 0.0:
            out += a[n] * fact * (1.0 - e * partial)
    return out


@njit(cache=True, error_model="numpy")
def analytic_integral(eta, m, beta, pole_p, pole_amp, pole_side, B, C, bump_c, bump_a, bump_ell):
    """int_0^eta of the analytic parts (``AnalyticParts.analytic_integral``), closed form: each
    (quasi-)wave amp sum_j c_j (e^{a_j eta} - 1)/a_j, a_j = -ip + side j beta, c_j = C(m, j)(-1)^j
    (the binomial cut-off), 2 Re over the poles with Re p >= 0 (the others are their mirrors;
    amp as in ``analytic_parts``); the far field sum_j c_j int_0^eta (C - B t) e^{j beta t} dt
    behind; the bumps ell (I(y) - I(-c/ell)), I = ``_bump_integral`` (at all points at once:
    ``_add_bump_integrals``), y = (eta - c)/ell
    (bump_a: the coefficients a_n of each bump, rows padded with zeros). All a_j of one pole
    share Im a_j = -Re p, so cos, sin of (Im a_j) eta are computed once per pole and point."""
    out = np.empty(eta.size)
    coef, base, re_a, wgt = _integral_setup(m, beta, pole_p, pole_side, bump_c, bump_a, bump_ell)
    for i in range(eta.size):
        x = eta[i]
        side = 1 if x < 0 else -1
        out[i] = _integral_point(
            x, side, m, beta, coef, re_a, wgt, pole_p, pole_amp, pole_side, B, C
        )
    _add_bump_integrals(out, eta, bump_c, bump_a, bump_ell, base)
    return out


@njit(cache=True, error_model="numpy")
def _integral_setup(m, beta, pole_p, pole_side, bump_c, bump_a, bump_ell):
    """The per-speed tables of ``analytic_integral``: coef_j = C(m, j)(-1)^j (exact integers
    in float64), each bump's I(-c/ell), and per pole and cut-off term Re a_j = Im p + side j
    beta with the weight c_j / a_j."""
    npole = pole_p.size
    nb = bump_c.size
    coef = np.empty(m + 1)
    c = 1.0
    for j in range(m + 1):
        coef[j] = c
        c = -c * (m - j) / (j + 1)
    base = np.empty(nb)
    for b in range(nb):
        base[b] = _bump_integral(-bump_c[b] / bump_ell[b], bump_a[b])
    re_a = np.empty((npole, m + 1))
    wgt = np.empty((npole, m + 1), dtype=np.complex128)
    for q in range(npole):
        p = pole_p[q]
        for j in range(m + 1):
            re_a[q, j] = p.imag + pole_side[q] * (j * beta)
            wgt[q, j] = coef[j] / complex(re_a[q, j], -p.real)
    return coef, base, re_a, wgt


@njit(cache=True, error_model="numpy")
def _far_integral(cj, jb, x, e, B, C):
    """c_j int_0^x (C - B t) e^{jb t} dt, given e = e^{jb x} (jb != 0)."""
    return cj * (((C - B * x) * e - C) / jb + B * (e - 1.0) / (jb * jb))


# inlined: a call per point costs the pointwise kernel ~17 % at v = 0.3
@njit(cache=True, error_model="numpy", inline="always")
def _integral_point(x, side, m, beta, coef, re_a, wgt, pole_p, pole_amp, pole_side, B, C):
    """The waves' and the far field's part of ``analytic_integral`` at one point x on the
    given side of the tip, by complex expm1 (accurate at any |a x|, the tip included)."""
    acc = 0.0
    for q in range(pole_p.size):
        if pole_side[q] != side:
            continue
        y = -pole_p[q].real * x
        cy = math.cos(y)
        sy = math.sin(y)
        sh = math.sin(0.5 * y)
        s = 0j
        for j in range(m + 1):
            s += wgt[q, j] * _complex_expm1(re_a[q, j] * x, cy, sy, sh)
        acc += 2.0 * (pole_amp[q] * s).real
    if side > 0:
        far = 0.0
        for j in range(m + 1):
            jb = j * beta
            if jb == 0.0:
                far += coef[j] * (C * x - 0.5 * B * x * x)
            else:
                far += _far_integral(coef[j], jb, x, math.exp(jb * x), B, C)
        acc += far
    return acc


@njit(cache=True, error_model="numpy")
def _add_bump_integrals(out, eta, bump_c, bump_a, bump_ell, base):
    """out += ell (I(y) - base) per bump, y = (eta - c)/ell, I = ``_bump_integral`` with the
    points in the innermost loops (so the divisions x/n run as vector instructions, as
    NumPy's do): the same operations in the same order, point by point."""
    npt = eta.size
    x = np.empty(npt)
    e = np.empty(npt)
    term = np.empty(npt)
    partial = np.empty(npt)
    total = np.empty(npt)
    for b in range(bump_c.size):
        ell = bump_ell[b]
        c = bump_c[b]
        for i in range(npt):
            x[i] = max((eta[i] - c) / ell, 0.0)  # y <= 0: 1 - 1 * 1 = 0 exactly below
            e[i] = math.exp(-x[i])
            term[i] = 1.0
            partial[i] = 1.0
            total[i] = 0.0
        fact = 1.0
        for n in range(bump_a.shape[1]):
            if n:
                fact *= n
                for i in range(npt):
                    term[i] = term[i] * x[i] / n
                    partial[i] += term[i]
            a = bump_a[b, n]
            if a != 0.0:
                w = a * fact
                for i in range(npt):
                    total[i] += w * (1.0 - e[i] * partial[i])
        for i in range(npt):
            out[i] += ell * (total[i] - base[b])


@njit(cache=True, error_model="numpy")
def analytic_integral_uniform(
    eta0, h, n, m, beta, pole_p, pole_amp, pole_side, B, C, bump_c, bump_a, bump_ell
):
    """``analytic_integral`` on the uniform grid eta_i = eta0 + i h (i < n, h > 0, dyadic:
    ``wiener_hopf._is_dyadic``). The waves' e^{a eta} and the far field's e^{j beta eta} run
    by recurrence (e^{a(eta+h)} = e^{a eta} e^{ah}, re-based every REBASE points and where the
    side of the tip changes: relative error <= 1.8e-14): per pole one wave e^{a_0 eta} and the
    shared powers E^j of E = e^{side beta eta}, e^{a_j eta} = e^{a_0 eta} E^j, so that a wave's
    sum_j w_j (e^{a_j eta} - 1) is e^{a_0 eta} sum_j w_j E^j - sum_j w_j. Near the tip, where
    |a eta| < SMALL_EXPONENT for some a, the point is computed as ``analytic_integral``
    computes it (expm1: the differences would lose the relative accuracy there). The bumps:
    the direct form's sums with e^{-y} from ``_bump_exponentials`` (the same numbers,
    ``_add_bump_sums``)."""
    out = np.empty(n)
    coef, base, re_a, wgt = _integral_setup(m, beta, pole_p, pole_side, bump_c, bump_a, bump_ell)
    _wave_integrals_uniform(
        out, eta0, h, m, beta, pole_p, pole_amp, pole_side, B, C, coef, re_a, wgt
    )
    _add_bump_sums(out, eta0, h, bump_c, bump_a, bump_ell, base)
    return out


@njit(cache=True, error_model="numpy")
def _wave_integrals_uniform(
    out, eta0, h, m, beta, pole_p, pole_amp, pole_side, B, C, coef, re_a, wgt
):
    """The waves' and the far field's part of ``analytic_integral_uniform`` into out (its
    length: the number of points; coef, re_a, wgt from ``_integral_setup``)."""
    n = out.size
    npole = pole_p.size
    a = np.empty((npole, m + 1), dtype=np.complex128)
    z = np.zeros(npole, dtype=np.complex128)  # e^{a_0 eta} of each pole
    zstep = np.empty(npole, dtype=np.complex128)
    amax = m * beta
    for q in range(npole):
        for j in range(m + 1):
            a[q, j] = complex(re_a[q, j], -pole_p[q].real)
            amax = max(amax, abs(a[q, j]))
        zstep[q] = np.exp(a[q, 0] * h)
    ex = np.ones(m + 1)  # e^{j beta eta} behind
    exstep = np.empty(m + 1)
    for j in range(m + 1):
        exstep[j] = math.exp(j * beta * h)
    near = SMALL_EXPONENT / amax if amax > 0.0 else math.inf
    n_ahead = 0
    for q in range(npole):
        if pole_side[q] < 0:
            n_ahead += 1
    wsum = np.zeros(npole, dtype=np.complex128)
    for q in range(npole):
        for j in range(m + 1):
            wsum[q] += wgt[q, j]
    Ej = np.ones(m + 1)
    Ec = 1.0
    Estep = 1.0
    prev = 0
    valid = False
    for i in range(n):
        x = eta0 + i * h
        side = 1 if x < 0 else -1
        if side < 0 and n_ahead == 0:  # nothing but the bumps ahead
            out[i] = 0.0
            continue
        if abs(x) < near:  # the direct form (``analytic_integral``)
            valid = False
            out[i] = _integral_point(
                x, side, m, beta, coef, re_a, wgt, pole_p, pole_amp, pole_side, B, C
            )
            continue
        acc = 0.0
        rebase = i % REBASE == 0 or side != prev or not valid
        prev = side
        valid = True
        if rebase:
            Ec = math.exp(side * beta * x)
            Estep = math.exp(side * beta * h)
        else:
            Ec *= Estep
        Ej[0] = 1.0
        for j in range(1, m + 1):
            Ej[j] = Ej[j - 1] * Ec
        for q in range(npole):
            if pole_side[q] != side:
                continue
            # e^{a_j eta} = e^{a_0 eta} e^{side j beta eta}: one wave per pole, the powers of
            # E = e^{side beta eta} shared, and sum_j w_j (e^{a_j eta} - 1) =
            # e^{a_0 eta} sum_j w_j E^j - sum_j w_j
            if rebase:
                z[q] = np.exp(a[q, 0] * x)
            else:
                z[q] *= zstep[q]
            P = 0j
            for j in range(m + 1):
                P += wgt[q, j] * Ej[j]
            s = z[q] * P - wsum[q]
            acc += 2.0 * (pole_amp[q] * s).real
        if side > 0:
            far = 0.0
            for j in range(m + 1):
                jb = j * beta
                if jb == 0.0:
                    far += coef[j] * (C * x - 0.5 * B * x * x)
                else:
                    if rebase:
                        ex[j] = math.exp(jb * x)
                    else:
                        ex[j] *= exstep[j]
                    far += _far_integral(coef[j], jb, x, ex[j], B, C)
            acc += far
        out[i] = acc


@njit(cache=True, error_model="numpy")
def _add_bump_sums(out, eta0, h, bump_c, bump_a, bump_ell, base):
    """``_add_bump_integrals`` on the uniform grid eta0 + i h, by blocks of BLOCK points, with
    e^{-y} from ``_bump_exponentials`` (1 where y < 0: exp(-max(y, 0)) there): the same
    arithmetic in the same order, every loop over the block's points (vector instructions)."""
    npt = out.size
    start, shared, koff, ref = _bump_layout(eta0, h, npt, bump_c, bump_ell)
    tab, lo = _bump_table(npt, h, start, shared, koff, ref)
    e = np.empty((bump_c.size, BLOCK))
    x = np.empty(BLOCK)
    term = np.empty(BLOCK)
    partial = np.empty(BLOCK)
    total = np.empty(BLOCK)
    for i0 in range(0, npt, BLOCK):
        m = min(BLOCK, npt - i0)
        _bump_exponentials(e, tab, lo, i0, m, eta0, h, bump_c, bump_ell, start, shared, koff)
        for b in range(bump_c.size):
            ell = bump_ell[b]
            c = bump_c[b]
            for j in range(m):
                x[j] = max((eta0 + (i0 + j) * h - c) / ell, 0.0)
                term[j] = 1.0
                partial[j] = 1.0
                total[j] = 0.0
            fact = 1.0
            for nn in range(bump_a.shape[1]):
                if nn:
                    fact *= nn
                    if nn & (nn - 1) == 0:  # a power of two: / nn is * (1/nn) exactly
                        inv = 1.0 / nn
                        for j in range(m):
                            term[j] = term[j] * x[j] * inv
                            partial[j] += term[j]
                    else:
                        for j in range(m):
                            term[j] = term[j] * x[j] / nn
                            partial[j] += term[j]
                av = bump_a[b, nn]
                if av != 0.0:
                    w = av * fact
                    for j in range(m):
                        total[j] += w * (1.0 - e[b, j] * partial[j])
            for j in range(m):
                out[i0 + j] += ell * (total[j] - base[b])


@njit(cache=True, error_model="numpy")
def _add_bumps_and_sums(w, W, eta0, h, bump_c, bump_a, bump_ell, base):
    """``_add_bumps_uniform`` (d = 0) into w and ``_add_bump_sums`` into W in one pass: the
    layout, the table of shared exponentials, each block's e^{-y} and y are made once for both
    (W's x = max(y, 0)). Each sum is the same arithmetic in the same order as its own kernel's,
    so w and W are the same doubles. Every loop runs over the whole block, as in those kernels
    (a loop from a bump's start inside the block is not vectorised: measured 2.5 times slower)."""
    npt = w.size
    nb, size = bump_a.shape
    start, shared, koff, ref = _bump_layout(eta0, h, npt, bump_c, bump_ell)
    tab, lo = _bump_table(npt, h, start, shared, koff, ref)
    e = np.empty((nb, BLOCK))
    y = np.empty(BLOCK)
    hq = np.empty(BLOCK)
    x = np.empty(BLOCK)
    term = np.empty(BLOCK)
    partial = np.empty(BLOCK)
    total = np.empty(BLOCK)
    for i0 in range(0, npt, BLOCK):
        m = min(BLOCK, npt - i0)
        _bump_exponentials(e, tab, lo, i0, m, eta0, h, bump_c, bump_ell, start, shared, koff)
        for b in range(nb):
            a = min(max(start[b] - i0, 0), m)
            ell = bump_ell[b]
            c = bump_c[b]
            for j in range(m):
                y[j] = (eta0 + (i0 + j) * h - c) / ell
                hq[j] = 0.0
            for q in range(size - 1, -1, -1):
                cq = bump_a[b, q]
                for j in range(m):
                    hq[j] = hq[j] * y[j] + cq
            wb = w[i0 + a : i0 + m]  # views from the bump's start (loops from 0 vectorise)
            eb = e[b, a:m]
            hb = hq[a:m]
            for j in range(wb.size):
                wb[j] += eb[j] * hb[j]
            for j in range(m):
                x[j] = max(y[j], 0.0)
                term[j] = 1.0
                partial[j] = 1.0
                total[j] = 0.0
            fact = 1.0
            for nn in range(size):
                if nn:
                    fact *= nn
                    if nn & (nn - 1) == 0:  # a power of two: / nn is * (1/nn) exactly
                        inv = 1.0 / nn
                        for j in range(m):
                            term[j] = term[j] * x[j] * inv
                            partial[j] += term[j]
                    else:
                        for j in range(m):
                            term[j] = term[j] * x[j] / nn
                            partial[j] += term[j]
                av = bump_a[b, nn]
                if av != 0.0:
                    wa = av * fact
                    for j in range(m):
                        total[j] += wa * (1.0 - e[b, j] * partial[j])
            Wb = W[i0 : i0 + m]
            for j in range(m):
                Wb[j] += ell * (total[j] - base[b])


@njit(cache=True, error_model="numpy")
def _add_reg_both(w, W, eta0, h, r0, dr, reg, reg_int):
    """``_add_reg_uniform`` (d = 0) into w and ``_add_reg_int_uniform`` into W in one pass,
    cell by cell of the stored grid where r = dr/h >= 2 points share each cell (dyadic grids,
    ``_basis_table``): point i has the integer position g = i + off on the grid of step h
    from r0, cell g // r (the last cell holding its right end) and offset k = g - r i0, the
    exact t = (x - r0)/dr, floor and s = k/r of ``_cell`` (x - r0 = g h exactly); each cell's
    values are read once and the points inside run along the basis tables. The same doubles
    as the two passes; any other grid: those passes."""
    n = w.size
    nr = reg.shape[1]
    tab, r = _basis_table(eta0, h, r0, dr, 0)
    tab_int, _ = _basis_table(eta0, h, r0, dr, -1)
    if tab.shape[0] < 2:
        _add_reg_uniform(w, eta0, h, 0, r0, dr, reg)
        _add_reg_int_uniform(W, eta0, h, r0, dr, reg, reg_int)
        return
    rr = tab.shape[0]
    off = np.int64((eta0 - r0) / h)
    last = (nr - 1) * rr  # g of the stored grid's last point
    zero = _reg_int_at(0.0, r0, dr, reg, reg_int)
    hs = dr
    hs2 = hs * hs
    i = 0
    while i < n:
        g = i + off
        if g < 0 or g >= last:  # outside, or the last point (offset s = 1: no table row)
            x = eta0 + i * h
            w[i] += _reg_at(x, r0, dr, reg, 0)
            W[i] = (W[i] + _reg_int_at(x, r0, dr, reg, reg_int)) - zero
            i += 1
            continue
        i0 = g // rr
        k0 = g - i0 * rr
        cnt = min(rr - k0, n - i)
        y0, y1 = reg[0, i0], reg[0, i0 + 1]
        d0, d1 = reg[1, i0] * hs, reg[1, i0 + 1] * hs
        c0, c1 = reg[2, i0] * hs**2, reg[2, i0 + 1] * hs**2
        Y0, Y1 = reg_int[i0], reg_int[i0 + 1]
        D0, D1 = reg[0, i0] * hs, reg[0, i0 + 1] * hs
        C0, C1 = reg[1, i0] * hs2 * 0.5, reg[1, i0 + 1] * hs2 * 0.5
        for j in range(cnt):
            k = k0 + j
            w[i + j] += (
                y0 * tab[k, 0]
                + d0 * tab[k, 1]
                + c0 * tab[k, 2]
                + y1 * tab[k, 3]
                + d1 * tab[k, 4]
                + c1 * tab[k, 5]
            )
            val = (
                Y0 * tab_int[k, 0]
                + D0 * tab_int[k, 1]
                + C0 * tab_int[k, 2]
                + Y1 * tab_int[k, 3]
                + D1 * tab_int[k, 4]
                + C1 * tab_int[k, 5]
            )
            W[i + j] = (W[i + j] + val) - zero
        i += cnt


@njit(cache=True, error_model="numpy")
def samples_uniform(eta0, h, n, m, beta, p, amp, side, B, C, bc, ba, bell, r0, dr, reg, reg_int):
    """w and W on the uniform grid eta0 + i h in one call (``SteadyState.samples_uniform``):
    ``profile_uniform`` (d = 0) and ``integral_uniform`` with the bumps of both summed in one
    pass (``_add_bumps_and_sums``); the same doubles as the two calls."""
    w = np.empty(n)
    W = np.empty(n)
    _waves_uniform(w, eta0, h, 0, m, beta, p, amp, side, B, C)
    coef, base, re_a, wgt = _integral_setup(m, beta, p, side, bc, ba, bell)
    _wave_integrals_uniform(W, eta0, h, m, beta, p, amp, side, B, C, coef, re_a, wgt)
    _add_bumps_and_sums(w, W, eta0, h, bc, ba, bell, base)
    _add_reg_both(w, W, eta0, h, r0, dr, reg, reg_int)
    return w, W


@njit(cache=True, error_model="numpy")
def inversion_inputs(U, k, re, im):
    """The real and imaginary parts of (-ik)^q U, q = 0..3, and U/(-ik) on the positive half
    (rows 0..4 of re and im, shape (5, U.size), written in place and returned; ``invert_half``):
    with U = a + ib, a, b times powers of k."""
    n = U.size
    for j in range(n):
        a = U[j].real
        b = U[j].imag
        x = k[j]
        x2 = x * x
        ka = x * a
        kb = x * b
        re[0, j] = a
        im[0, j] = b
        re[1, j] = kb
        im[1, j] = -ka
        re[2, j] = -(x2 * a)
        im[2, j] = -(x2 * b)
        re[3, j] = -(x2 * kb)
        im[3, j] = x2 * ka
        re[4, j] = -(b / x)
        im[4, j] = a / x
    return re, im


@njit(cache=True, error_model="numpy")
def root_product(x2, r, e, lo, hi):
    """prod_{lo <= j < hi} (x2 - r_j^2)^e_j (e_j = +-1) in real arithmetic, a zero factor of
    a denominator taken as 1 (``_root_product``): the same operations in the same order per
    point, root by root along each block of ROOT_BLOCK points (SIMD, the block in the cache),
    without NumPy's temporaries."""
    n = x2.size
    prod = np.ones(n)
    for i0 in range(0, n, ROOT_BLOCK):
        # views of the block: loops from 0 over them vectorise (an index from i0 does not)
        pb = prod[i0 : i0 + ROOT_BLOCK]
        xb = x2[i0 : i0 + ROOT_BLOCK]
        m = pb.size
        for j in range(lo, hi):
            rr = r[j] * r[j]
            if e[j] > 0:
                for i in range(m):
                    pb[i] = pb[i] * (xb[i] - rr)
            else:
                for i in range(m):
                    f = xb[i] - rr
                    pb[i] = pb[i] / (1.0 if f == 0.0 else f)
    return prod


@njit(cache=True, error_model="numpy")
def root_product_abs(x2, r, e, lo, hi, sign):
    """|``root_product``| of the roots lo..hi-1, and sign *= its sign in place (np.sign: 0 at
    0, NaN at NaN): the chunks of ``_log_abs_root_product`` without NumPy's passes for abs and
    sign."""
    prod = root_product(x2, r, e, lo, hi)
    for i in range(prod.size):
        p = prod[i]
        if p > 0.0:
            s = 1.0
        elif p < 0.0:
            s = -1.0
        elif p == 0.0:
            s = 0.0
        else:
            s = p
        sign[i] = sign[i] * s
        prod[i] = abs(p)
    return prod


@njit(cache=True, error_model="numpy")
def complex_log_arguments(x2, a, c, quadruple):
    """Rows j: the argument of the logarithm of complex root j's share of ln|T| at x2 = k^2
    (``_complex_log_modulus``): (x2 - a_j)^2 + c_j for a quadruple (a = Re z^2, c = (Im z^2)^2),
    x2 + c_j for an imaginary pair (c = (Im z)^2); NumPy's operations per point."""
    out = np.empty((a.size, x2.size))
    for j in range(a.size):
        row = out[j]
        aj = a[j]
        cj = c[j]
        if quadruple[j]:
            for i in range(x2.size):
                t = x2[i] - aj
                row[i] = t * t + cj
        else:
            for i in range(x2.size):
                row[i] = x2[i] + cj
    return out


@njit(cache=True, error_model="numpy")
def complex_log_accumulate(out, logs, log1p_x2, e, quadruple):
    """out += e_j (logs_j - f_j ln(1 + x2)) root by root (f = 2 for a quadruple, 1 for an
    imaginary pair): ``_complex_log_modulus``' sum in its order, NumPy's operations per point."""
    for j in range(e.size):
        row = logs[j]
        ej = e[j]
        if quadruple[j]:
            for i in range(out.size):
                out[i] += ej * (row[i] - 2.0 * log1p_x2[i])
        else:
            for i in range(out.size):
                out[i] += ej * (row[i] - log1p_x2[i])


@njit(cache=True, error_model="numpy")
def complex_factor_product(x, z, e, imaginary, lo, hi):
    """(Re, Im) of prod_{lo <= j < hi} f_j(k)^e_j (e = +-1) on the real axis, f_j T+'s factor of
    a complex root (``t_plus_grid_step``): a quadruple's (k - conj z)(k + z) = k^2 - |z|^2 +
    2i Im(z) k, an imaginary pair's k + iy. Root by root along the grid (SIMD); a division is
    a product with conj(f)/|f|^2."""
    n = x.size
    pr = np.ones(n)
    pi = np.zeros(n)
    for j in range(lo, hi):
        zi = z[j].imag
        za = abs(z[j]) ** 2
        im = imaginary[j]
        num = e[j] > 0
        for i in range(n):
            k = x[i]
            if im:
                fr = k
                fi = zi
            else:
                fr = k * k - za
                fi = 2.0 * zi * k
            if not num:
                d = 1.0 / (fr * fr + fi * fi)
                fr = fr * d
                fi = -fi * d
            a = pr[i] * fr - pi[i] * fi
            pi[i] = pr[i] * fi + pi[i] * fr
            pr[i] = a
    return pr, pi


@njit(cache=True, error_model="numpy")
def subtract_poles(sub, near, xh, dxi, window, p, amp, side, cut_pos, cut_neg, m, beta):
    """sub += the transforms of the waves (real p) and quasi-waves (complex p) with the cut-off,
    on the positive half xh, each where |xh - Re p| < window (``subtraction_step``): for a wave
    amp / P(i (xi - p)), P the cut-off polynomial (its even and odd coefficients with the signs
    of i^n, rows 0 and 1 of cut_pos for b = beta, cut_neg for -beta) in real arithmetic, near
    marking |xi - p| < 1e-7 dxi; for a quasi-wave amp / prod_{j <= m} (z + j b), z = i (xi - p)."""
    nh = xh.size
    ne = cut_pos.shape[1]
    # a wave's window point by point as four passes along it (views indexed from 0: vector
    # instructions), each point's operations unchanged: x, t = x^2, the Horner sums of the
    # even and odd coefficients, then the quotient
    xs = np.empty(nh)
    ts = np.empty(nh)
    res_ = np.empty(nh)
    ims = np.empty(nh)
    for k in range(p.size):
        pr = p[k].real
        lo = max(int(math.floor((pr - window) / dxi - 0.5)) - 1, 0)
        hi = min(int(math.ceil((pr + window) / dxi - 0.5)) + 2, nh)
        while lo < hi and not abs(xh[lo] - pr) < window:
            lo += 1
        while hi > lo and not abs(xh[hi - 1] - pr) < window:
            hi -= 1
        cut = cut_pos if side[k] > 0 else cut_neg
        sgn = 1.0 if side[k] > 0 else -1.0
        a = amp[k]
        if p[k].imag == 0.0:
            ar, ai = a.real, a.imag
            L = max(hi - lo, 0)
            xw = xh[lo : lo + L]
            sw = sub[lo : lo + L]
            nw = near[lo : lo + L]
            c0 = cut[0, ne - 1]
            c1 = cut[1, ne - 1]
            for j in range(L):
                x = xw[j] - pr
                xs[j] = x
                ts[j] = x * x
                res_[j] = c0
                ims[j] = c1
            for q in range(ne - 2, -1, -1):
                c0 = cut[0, q]
                c1 = cut[1, q]
                for j in range(L):
                    res_[j] = res_[j] * ts[j] + c0
                    ims[j] = ims[j] * ts[j] + c1
            for j in range(L):
                re = res_[j]
                im = ims[j] * xs[j]
                inv = 1.0 / (re * re + im * im)
                br = re * inv
                bi = -(im * inv)
                sw[j] += complex(ar * br - ai * bi, ar * bi + ai * br)
            tiny = 1e-7 * dxi
            for j in range(L):
                if abs(xs[j]) < tiny:
                    nw[j] = True
        else:
            for j in range(lo, hi):
                zz = 1j * (xh[j] - p[k])
                den = 1.0 + 0j
                for jj in range(m + 1):
                    den *= zz + sgn * jj * beta
                sub[j] += a / den
    return sub


@njit(cache=True, error_model="numpy")
def split_outputs(re, im, deta, out):
    """out = the mirror of deta (re + i im) (``cauchy_split_step``'s rho_+: out[j] = F_j,
    out[n-1-j] = conj F_j): the doubles of NumPy's deta * (re + 1j * im) and its mirror."""
    half = re.size
    n = out.size
    for j in range(half):
        a = deta * re[j]
        b = deta * im[j]
        out[j] = complex(a, b)
        out[n - 1 - j] = complex(a, -b)
    return out


@njit(cache=True, error_model="numpy")
def bump_coefficients(J, w, taylor, exp_trunc):
    """``_bump_arrays`` in one pass: jw[n, c] = sum_a w[a] J[n, a, c], the centres c with a
    nonzero jump (as c - C) and a_n = sum_{k<=n} exp_trunc[n, k] jw[k, c] taylor[k] per centre
    (the sums in order)."""
    n_ord, n_comp, n_c = J.shape
    C = (n_c - 1) // 2
    jw = np.zeros((n_ord, n_c))
    keep = np.zeros(n_c, dtype=np.bool_)
    for n in range(n_ord):
        for c in range(n_c):
            acc = 0.0
            for a in range(n_comp):
                acc += w[a] * J[n, a, c]
            jw[n, c] = acc
            if acc != 0.0:
                keep[c] = True
    m = 0
    for c in range(n_c):
        m += keep[c]
    centres = np.empty(m, dtype=np.int64)
    A = np.empty((m, n_ord))
    i = 0
    for c in range(n_c):
        if not keep[c]:
            continue
        centres[i] = c - C
        for n in range(n_ord):
            acc = 0.0
            for k in range(n_ord):
                acc += exp_trunc[n, k] * (jw[k, c] * taylor[k])
            A[i, n] = acc
        i += 1
    return centres, A


@njit(cache=True, error_model="numpy")
def barycentric_rows(x, y, x0, out):
    """Barycentric Lagrange interpolation of each row (x[i] sorted, distinct; y[i] complex) at
    x0[i] (``CauchySplit.log_plus_at``'s windows): weights 1/prod_{l != j} (x_j - x_l) as
    NumPy's product, the two sums in order; a node hit exactly gives its value."""
    m, p = x.shape
    for i in range(m):
        hit = -1
        for j in range(p):
            if x0[i] - x[i, j] == 0.0:
                hit = j
                break
        if hit >= 0:
            out[i] = y[i, hit]
            continue
        num = 0.0 + 0.0j
        den = 0.0
        for j in range(p):
            w = 1.0
            for k in range(p):
                w *= (x[i, j] - x[i, k]) if k != j else 1.0
            t = (1.0 / w) / (x0[i] - x[i, j])
            num += t * y[i, j]
            den += t
        out[i] = num / den
    return out


@njit(cache=True, error_model="numpy")
def direct_points(sp, eta, deta, rel):
    """(eta_j, s_j deta) at the points with |s_j| > rel max |s| (``CauchySplit._direct``:
    NumPy's selection and products, without the full-length temporaries)."""
    big = 0.0
    for j in range(sp.size):
        a = abs(sp[j])
        if a > big:
            big = a
    cut = rel * big
    m = 0
    for j in range(sp.size):
        m += abs(sp[j]) > cut
    e_out = np.empty(m)
    v_out = np.empty(m)
    i = 0
    for j in range(sp.size):
        if abs(sp[j]) > cut:
            e_out[i] = eta[j]
            v_out[i] = sp[j] * deta
            i += 1
    return e_out, v_out


@njit(cache=True, error_model="numpy")
def tail_remainder(log_S, k, lam, a2, b4, rho):
    """rho = ln S - a2/den - b4/den^2, den = k^2 + lam^2 (``_tail_model_half``; its sum is
    NumPy's pairwise one: a sum in order over 1e5 points moved G/G0 by 2e-14 at low speed)."""
    lam2 = lam * lam
    for j in range(k.size):
        x = k[j]
        den = x * x + lam2
        rho[j] = (log_S[j] - a2 / den) - b4 / (den * den)


@njit(cache=True, error_model="numpy")
def tail_device(rho, k, lam, c6):
    """rho -= c6/den^3, den = k^2 + lam^2 (the device that zeroes sigma_rho(0))."""
    lam2 = lam * lam
    for j in range(k.size):
        x = k[j]
        den = x * x + lam2
        rho[j] -= c6 / (den * den * den)


@njit(cache=True, error_model="numpy")
def log_plus_real(k, rho_plus, lam, a2, b4, c6, c8):
    """ln S+ = P+[M](k) + rho_+ at real k (``TailModel.plus`` with q = 1/(lam - ik) =
    (lam + ik)/(lam^2 + k^2), no complex division; ``CauchySplit.log_plus_half``)."""
    n = k.size
    out = np.empty(n, dtype=np.complex128)
    w1 = a2 / (2 * lam)
    w2 = b4 / (4 * lam**3)
    w3 = c6 / (16 * lam**5)
    w4 = c8 / (96 * lam**7)
    for j in range(n):
        x = k[j]
        den = 1.0 / (lam * lam + x * x)
        q = complex(lam * den, x * den)
        q2 = q * q
        q3 = q2 * q
        val = w1 * q + w2 * (q + lam * q2) + w3 * (3 * q + 3 * lam * q2 + 2 * lam**2 * q3)
        if c8 != 0.0:
            val += w4 * (15 * q + 15 * lam * q2 + 12 * lam**2 * q3 + 6 * lam**3 * q3 * q)
        out[j] = val + rho_plus[j]
    return out


@njit(cache=True, error_model="numpy")
def u_half(mod, cs, sn, Tp, k, P, Q):
    """U = S+ T+ (1 + ik) P/(Q (1 + k^2)) on the positive half (``u_grid_step``), S+ =
    mod (cos + i sin) from e^{Re ln S+} and the cosine and sine of Im ln S+."""
    n = k.size
    out = np.empty(n, dtype=np.complex128)
    for j in range(n):
        x = k[j]
        scale = P[j] / (Q[j] * (1.0 + x * x))
        sp = complex(mod[j] * cs[j], mod[j] * sn[j])
        out[j] = (sp * Tp[j]) * (complex(1.0, x) * scale)
    return out


@njit(cache=True, inline="always", error_model="numpy")
def _reg_at(x, eta0, deta, reg, d):
    """One point of ``reg_interp`` (0 outside the stored grid)."""
    n = reg.shape[1]
    h = deta
    t = (x - eta0) / deta
    if not (t >= 0 and t <= n - 1):
        return 0.0
    i0 = min(max(int(math.floor(t)), 0), n - 2)
    s = t - i0
    if d <= 1:
        y0, y1 = reg[d, i0], reg[d, i0 + 1]
        d0, d1 = reg[d + 1, i0] * h, reg[d + 1, i0 + 1] * h
        c0, c1 = reg[d + 2, i0] * h**2, reg[d + 2, i0 + 1] * h**2
        s2 = s * s
        s3 = s * s * s
        s4 = s3 * s
        s5 = s3 * s * s
        h0 = 1 - 10 * s3 + 15 * s4 - 6 * s5
        h1 = s - 6 * s3 + 8 * s4 - 3 * s5
        h2 = 0.5 * (s2 - 3 * s3 + 3 * s4 - s5)
        h3 = 10 * s3 - 15 * s4 + 6 * s5
        h4 = -4 * s3 + 7 * s4 - 3 * s5
        h5 = 0.5 * (s3 - 2 * s4 + s5)
        return y0 * h0 + d0 * h1 + c0 * h2 + y1 * h3 + d1 * h4 + c1 * h5
    y0, y1 = reg[2, i0], reg[2, i0 + 1]
    d0, d1 = reg[3, i0] * h, reg[3, i0 + 1] * h
    s2 = s * s
    s3 = s * s * s
    return (
        y0 * (2 * s3 - 3 * s2 + 1)
        + d0 * (s3 - 2 * s2 + s)
        + y1 * (-2 * s3 + 3 * s2)
        + d1 * (s3 - s2)
    )


@njit(cache=True, error_model="numpy")
def reg_interp(eta, eta0, deta, reg, derivative):
    """Quintic (derivative <= 1) or cubic (2) Hermite interpolation of the stored remainder
    (``SteadyState._reg_interp``): rows of reg are its derivatives 0..3 on the grid eta0 +
    i deta; zero outside."""
    out = np.empty(eta.size)
    for p in range(eta.size):
        out[p] = _reg_at(eta[p], eta0, deta, reg, derivative)
    return out


@njit(cache=True, inline="always", error_model="numpy")
def _reg_int_at(x, eta0, deta, reg, reg_int):
    """One point of ``reg_int_interp``."""
    n = reg.shape[1]
    hs = deta
    hs2 = hs * hs
    t = (x - eta0) / deta
    if t > n - 1:
        return reg_int[n - 1]
    if t < 0:
        return reg_int[0]
    if not (t >= 0 and t <= n - 1):
        return 0.0
    i0 = min(max(int(math.floor(t)), 0), n - 2)
    s = t - i0
    y0, y1 = reg_int[i0], reg_int[i0 + 1]
    d0, d1 = reg[0, i0] * hs, reg[0, i0 + 1] * hs
    c0, c1 = reg[1, i0] * hs2, reg[1, i0 + 1] * hs2
    s2 = s * s
    s3 = s * s * s
    s4 = s3 * s
    s5 = s3 * s * s
    return (
        y0 * (1 - 10 * s3 + 15 * s4 - 6 * s5)
        + d0 * (s - 6 * s3 + 8 * s4 - 3 * s5)
        + c0 * 0.5 * (s2 - 3 * s3 + 3 * s4 - s5)
        + y1 * (10 * s3 - 15 * s4 + 6 * s5)
        + d1 * (-4 * s3 + 7 * s4 - 3 * s5)
        + c1 * 0.5 * (s3 - 2 * s4 + s5)
    )


@njit(cache=True, error_model="numpy")
def reg_int_interp(eta, eta0, deta, reg, reg_int):
    """Quintic Hermite interpolation of W_reg = int_0 u_reg on (W_reg, u_reg, u_reg')
    (``SteadyState._reg_int_interp``), the NumPy form's operations in its order: the end
    values beyond the stored grid (the remainder is negligible there), 0 at a NaN."""
    out = np.empty(eta.size)
    for p in range(eta.size):
        out[p] = _reg_int_at(eta[p], eta0, deta, reg, reg_int)
    return out


@njit(cache=True, inline="always", error_model="numpy")
def _hermite_basis(s, d):
    """The Hermite basis at the cell offset s as ``_reg_at`` (d <= 1: quintic h0..h5; d = 2:
    cubic, padded with zeros) and ``_reg_int_at`` (d = -1: the quintic's polynomials without
    the factor 0.5 of h2, h5, which it applies to the coefficient) compute it."""
    s2 = s * s
    s3 = s * s * s
    if d == 2:
        return (2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2, 0.0, 0.0)
    s4 = s3 * s
    s5 = s3 * s * s
    b2 = s2 - 3 * s3 + 3 * s4 - s5
    b5 = s3 - 2 * s4 + s5
    if d < 0:
        return (
            1 - 10 * s3 + 15 * s4 - 6 * s5,
            s - 6 * s3 + 8 * s4 - 3 * s5,
            b2,
            10 * s3 - 15 * s4 + 6 * s5,
            -4 * s3 + 7 * s4 - 3 * s5,
            b5,
        )
    return (
        1 - 10 * s3 + 15 * s4 - 6 * s5,
        s - 6 * s3 + 8 * s4 - 3 * s5,
        0.5 * b2,
        10 * s3 - 15 * s4 + 6 * s5,
        -4 * s3 + 7 * s4 - 3 * s5,
        0.5 * b5,
    )


@njit(cache=True, error_model="numpy")
def _basis_table(eta0, h, r0, deta, d):
    """The Hermite basis at every cell offset a uniform grid eta0 + i h meets on the stored grid
    r0 + j deta, when they are finitely many: deta/h = r a power of two <= 4096 and eta0 - r0 a
    multiple of h (dyadic grids), so that the offsets are exactly k/r; rows k = 0..r-1 (one row
    [0] when h >= deta with aligned grids). Empty otherwise. The same doubles as
    ``_hermite_basis`` at each point (k/r is the point's offset exactly)."""
    r = deta / h
    off = (eta0 - r0) / h
    if not (off == math.floor(off) and abs(off) < 2.0**51):
        return np.empty((0, 6)), 0.0
    if r < 1.0:
        r = 1.0 if (h / deta) == math.floor(h / deta) else 0.0
    if not (r >= 1.0 and r <= 4096.0 and r == math.floor(r) and math.frexp(r)[0] == 0.5):
        return np.empty((0, 6)), 0.0
    k = int(r)
    tab = np.empty((k, 6))
    for j in range(k):
        b = _hermite_basis(j / r, d)
        for q in range(6):
            tab[j, q] = b[q]
    return tab, r


@njit(cache=True, inline="always", error_model="numpy")
def _cell(x, eta0, deta, n):
    """(inside, i0, s) of x on the stored grid as ``_reg_at`` and ``_reg_int_at`` find them."""
    t = (x - eta0) / deta
    if not (t >= 0 and t <= n - 1):
        return False, 0, t
    i0 = min(max(int(math.floor(t)), 0), n - 2)
    return True, i0, t - i0


@njit(cache=True, error_model="numpy")
def profile_uniform(eta0, h, n, d, m, beta, p, amp, side, B, C, bc, bq, bell, r0, dr, reg):
    """w^(d) on the uniform grid eta0 + i h in one call (``SteadyState.w_uniform``): the
    analytic parts (``analytic_parts_uniform``) plus the remainder's interpolation at each
    point, added in place (the same sum as analytic + _reg_interp), its Hermite basis read
    from ``_basis_table`` where the grids align (the same doubles)."""
    out = analytic_parts_uniform(eta0, h, n, d, m, beta, p, amp, side, B, C, bc, bq, bell)
    _add_reg_uniform(out, eta0, h, d, r0, dr, reg)
    return out


@njit(cache=True, error_model="numpy")
def _add_reg_uniform(out, eta0, h, d, r0, dr, reg):
    """out += the remainder's interpolation (``_reg_at``) at eta0 + i h, i < out.size, its
    Hermite basis from ``_basis_table`` where the grids align (the same doubles)."""
    n = out.size
    tab, r = _basis_table(eta0, h, r0, dr, d)
    nk = tab.shape[0]
    nr = reg.shape[1]
    hh = dr
    for i in range(n):
        x = eta0 + i * h
        inside, i0, s = _cell(x, r0, dr, nr)
        if not inside:
            out[i] += 0.0
            continue
        k = int(s * r) if nk else 0
        if not (nk and k < nk and k / r == s):
            out[i] += _reg_at(x, r0, dr, reg, d)
            continue
        if d <= 1:
            y0, y1 = reg[d, i0], reg[d, i0 + 1]
            d0, d1 = reg[d + 1, i0] * hh, reg[d + 1, i0 + 1] * hh
            c0, c1 = reg[d + 2, i0] * hh**2, reg[d + 2, i0 + 1] * hh**2
            val = (
                y0 * tab[k, 0]
                + d0 * tab[k, 1]
                + c0 * tab[k, 2]
                + y1 * tab[k, 3]
                + d1 * tab[k, 4]
                + c1 * tab[k, 5]
            )
        else:
            y0, y1 = reg[2, i0], reg[2, i0 + 1]
            d0, d1 = reg[3, i0] * hh, reg[3, i0 + 1] * hh
            val = y0 * tab[k, 0] + d0 * tab[k, 1] + y1 * tab[k, 2] + d1 * tab[k, 3]
        out[i] += val


@njit(cache=True, error_model="numpy")
def integral_uniform(eta0, h, n, m, beta, p, amp, side, B, C, bc, ba, bell, r0, dr, reg, reg_int):
    """W on the uniform grid eta0 + i h in one call (``SteadyState.integral_uniform``): the
    analytic integral (``analytic_integral_uniform``) plus W_reg less W_reg(0), in the order
    of integral's (analytic + W_reg) - W_reg(0), the Hermite basis from ``_basis_table``."""
    out = analytic_integral_uniform(eta0, h, n, m, beta, p, amp, side, B, C, bc, ba, bell)
    _add_reg_int_uniform(out, eta0, h, r0, dr, reg, reg_int)
    return out


@njit(cache=True, error_model="numpy")
def _add_reg_int_uniform(out, eta0, h, r0, dr, reg, reg_int):
    """out = (out + W_reg) - W_reg(0) at eta0 + i h, i < out.size (``integral_uniform``), the
    Hermite basis from ``_basis_table`` where the grids align."""
    n = out.size
    zero = _reg_int_at(0.0, r0, dr, reg, reg_int)
    tab, r = _basis_table(eta0, h, r0, dr, -1)
    nk = tab.shape[0]
    nr = reg.shape[1]
    hs = dr
    hs2 = hs * hs
    for i in range(n):
        x = eta0 + i * h
        inside, i0, s = _cell(x, r0, dr, nr)
        k = int(s * r) if (nk and inside) else 0
        if not (inside and nk and k < nk and k / r == s):
            out[i] = (out[i] + _reg_int_at(x, r0, dr, reg, reg_int)) - zero
            continue
        y0, y1 = reg_int[i0], reg_int[i0 + 1]
        d0, d1 = reg[0, i0] * hs, reg[0, i0 + 1] * hs
        c0, c1 = reg[1, i0] * hs2, reg[1, i0 + 1] * hs2
        val = (
            y0 * tab[k, 0]
            + d0 * tab[k, 1]
            + c0 * 0.5 * tab[k, 2]
            + y1 * tab[k, 3]
            + d1 * tab[k, 4]
            + c1 * 0.5 * tab[k, 5]
        )
        out[i] = (out[i] + val) - zero


@njit(cache=True, error_model="numpy")
def inversion_outputs(C, D, wt, m, j0):
    """The profiles on eta = -m..m deta from the DCT-II C and DST-II D of each row
    (``invert_half``): wt (C_j + S_j) at +j and wt (C_j - S_j) at -j, S_j = D_{j-1}, S_0 = 0;
    and max |row 0| where |j| >= j0 (the aliasing), C_{n/2} = 0."""
    rows, half = C.shape
    out = np.empty((rows, 2 * m + 1))
    for r in range(rows):
        out[r, m] = wt * C[r, 0]
        for j in range(1, m + 1):
            c = C[r, j]
            s = D[r, j - 1]
            out[r, m + j] = wt * (c + s)
            out[r, m - j] = wt * (c - s)
    alias = 0.0
    for j in range(j0, half):
        c = C[0, j]
        s = D[0, j - 1]
        alias = max(alias, abs(c + s), abs(c - s))
    alias = max(alias, abs(D[0, half - 1]))
    return out, wt * alias


def warm_up_calls() -> dict:
    """Every kernel of this module with tiny arguments of the solver's types (float64, complex128,
    int64, bool arrays, C order; read-only where the solver passes the grid's shared arrays):
    {dotted name: (kernel, arguments)}, for ``atlas.pipeline.compiled`` to compile (or load)
    them ahead of the first solve."""
    x = np.linspace(0.5, 2.0, 4)
    xr = x.copy()
    xr.flags.writeable = False  # the grid's k (``_grid_arrays``) is read-only
    z = np.array([0.3 + 0.2j, 0.7j])
    u = x * (1.0 + 0.5j)
    two = np.zeros((2, 4))
    one_c = np.ones(1, dtype=np.complex128)
    cut = np.ones((2, 4))
    cut.flags.writeable = False  # ``_cutoff_parity_rows`` is cached read-only
    name = __name__
    return {
        f"{name}.bump_remainder": (bump_remainder, (u, two, two, two, two, True, u.copy())),
        f"{name}.analytic_parts": (
            analytic_parts,
            (x, 0, 6, 1.0, one_c, one_c, np.ones(1, np.int64), 1.0, 0.0, x[:2], two, x[:2]),
        ),
        f"{name}.analytic_parts_orders": (
            analytic_parts_orders,
            (x, 6, 1.0, one_c, one_c, np.ones(1, np.int64), 1.0, 0.0, x[:2], np.zeros((4, 2, 4)))
            + (x[:2],),
        ),
        f"{name}._cutoff_derivatives": (_cutoff_derivatives, (0.5, 0.5, 6, -1.0)),
        f"{name}._wave_shape": (_wave_shape, (0.5 + 0.1j, 2, 1.0, 0.5, 0.25, 0.125)),
        f"{name}._far_derivative": (_far_derivative, (2, 0.5, 1.0, 0.0, 1.0, 0.5, 0.25, 0.125)),
        f"{name}.analytic_integral": (
            analytic_integral,
            (x, 6, 1.0, one_c, one_c, np.ones(1, np.int64), 1.0, 0.0, x[:2], two, x[:2]),
        ),
        f"{name}._integral_setup": (
            _integral_setup,
            (6, 1.0, one_c, np.ones(1, np.int64), x[:2], two, x[:2]),
        ),
        f"{name}._far_integral": (_far_integral, (1.0, 1.0, 0.5, 1.5, 1.0, 0.0)),
        f"{name}._integral_point": (
            _integral_point,
            (0.5, -1, 6, 1.0, x, two, two.astype(np.complex128), one_c, one_c)
            + (np.ones(1, np.int64), 1.0, 0.0),
        ),
        f"{name}._bump_integral": (_bump_integral, (0.5, x)),
        f"{name}._add_bump_integrals": (
            _add_bump_integrals,
            (x.copy(), x, x[:2], two, x[:2], x[:2]),
        ),
        f"{name}._complex_expm1": (_complex_expm1, (0.5, 1.0, 0.0, 0.0)),
        f"{name}.inversion_inputs": (inversion_inputs, (u, xr, np.empty((5, 4)), np.empty((5, 4)))),
        f"{name}.bump_basis_rows": (bump_basis_rows, (xr, 0.5, np.empty((8, 4)), np.empty((8, 4)))),
        f"{name}.inversion_outputs": (inversion_outputs, (two, two, 0.1, 2, 3)),
        f"{name}.root_product": (root_product, (x, x, np.array([1.0, -1.0, 1.0, -1.0]), 0, 4)),
        f"{name}.root_product_abs": (
            root_product_abs,
            (x, x, np.array([1.0, -1.0, 1.0, -1.0]), 0, 4, np.ones(4)),
        ),
        f"{name}.complex_log_arguments": (
            complex_log_arguments,
            (xr, x[:2], x[:2], np.array([True, False])),
        ),
        f"{name}.complex_log_accumulate": (
            complex_log_accumulate,
            (np.zeros(4), two, xr, x[:2], np.array([True, False])),
        ),
        f"{name}.complex_factor_product": (
            complex_factor_product,
            (xr, z, np.array([1.0, -1.0]), np.array([False, True]), 0, 2),
        ),
        f"{name}.subtract_poles": (
            subtract_poles,
            (
                np.zeros(4, np.complex128),
                np.zeros(4, np.bool_),
                xr,
                0.5,
                1.0,
                np.array([1.0 + 0j, 1.0 + 0.1j]),
                np.ones(2, np.complex128),
                np.array([1, -1], np.int64),
                cut,
                cut,
                6,
                1.0,
            ),
        ),
        f"{name}.log_plus_real": (log_plus_real, (xr, u, 2.0, 1.0, 0.5, 0.1, 0.0)),
        f"{name}.split_outputs": (split_outputs, (x, x, 0.5, np.empty(8, np.complex128))),
        f"{name}.bump_coefficients": (
            bump_coefficients,
            (np.ones((8, 1, 7)), np.ones(1), np.ones(8), np.ones((8, 8))),
        ),
        f"{name}.barycentric_rows": (
            barycentric_rows,
            (np.ones((2, 4)), np.ones((2, 4), np.complex128), x[:2], np.empty(2, np.complex128)),
        ),
        f"{name}.direct_points": (direct_points, (x, xr, 0.5, 1e-17)),
        f"{name}.tail_remainder": (tail_remainder, (x, xr, 2.0, 1.0, 0.5, x.copy())),
        f"{name}.tail_device": (tail_device, (x.copy(), xr, 2.0, 1.0)),
        f"{_jumps_compiled.__name__}.jump_recursion": (
            _jumps_compiled.jump_recursion,
            (np.eye(2), x[:2], np.zeros(1, np.int64), x[:1], x[:1], np.zeros(0, np.int64), two),
        ),
        f"{_trig_compiled.__name__}._sin_cos": (_trig_compiled._sin_cos, (0.5,)),
        f"{_trig_compiled.__name__}._sin": (_trig_compiled._sin, (0.5,)),
        f"{_trig_compiled.__name__}._sinc": (_trig_compiled._sinc, (0.5,)),
        f"{_trig_compiled.__name__}.chain_f_grid": (
            _trig_compiled.chain_f_grid,
            (x, 0.5, 0.0, 1.0, 0.0, 0, 0.01, x.copy()),
        ),
        f"{_trig_compiled.__name__}.sin_into": (_trig_compiled.sin_into, (x, x.copy())),
        f"{_trig_compiled.__name__}.sin_cos_into": (
            _trig_compiled.sin_cos_into,
            (x, x.copy(), x.copy()),
        ),
        f"{name}.u_half": (u_half, (x, x, x, u, xr, x, x)),
        f"{name}.reg_interp": (reg_interp, (x, 0.5, 0.5, np.ones((4, 4)), 1)),
        f"{name}.reg_int_interp": (reg_int_interp, (x, 0.5, 0.5, np.ones((4, 4)), x)),
        f"{name}._reg_at": (_reg_at, (0.5, 0.5, 0.5, np.ones((4, 4)), 1)),
        f"{name}._reg_int_at": (_reg_int_at, (0.5, 0.5, 0.5, np.ones((4, 4)), x)),
        f"{name}._hermite_basis": (_hermite_basis, (0.5, 1)),
        f"{name}._basis_table": (_basis_table, (-0.5, 0.25, -1.0, 0.5, 1)),
        f"{name}._cell": (_cell, (0.5, 0.0, 0.25, 4)),
        f"{name}.profile_uniform": (
            profile_uniform,
            (-0.5, 0.25, 4, 0, 6, 1.0, one_c, one_c, np.ones(1, np.int64), 1.0, 0.0)
            + (x[:2], two, x[:2], -1.0, 0.5, np.ones((4, 4))),
        ),
        f"{name}.integral_uniform": (
            integral_uniform,
            (-0.5, 0.25, 4, 6, 1.0, one_c, one_c, np.ones(1, np.int64), 1.0, 0.0)
            + (x[:2], two, x[:2], -1.0, 0.5, np.ones((4, 4)), x),
        ),
        f"{name}.analytic_parts_uniform": (
            analytic_parts_uniform,
            (-0.5, 0.25, 4, 0, 6, 1.0, one_c, one_c, np.ones(1, np.int64), 1.0, 0.0)
            + (x[:2], two, x[:2]),
        ),
        f"{name}.analytic_integral_uniform": (
            analytic_integral_uniform,
            (-0.5, 0.25, 4, 6, 1.0, one_c, one_c, np.ones(1, np.int64), 1.0, 0.0)
            + (x[:2], two, x[:2]),
        ),
        f"{name}._waves_uniform": (
            _waves_uniform,
            (np.zeros(4), -0.5, 0.25, 0, 6, 1.0, one_c, one_c, np.ones(1, np.int64), 1.0, 0.0),
        ),
        f"{name}._wave_integrals_uniform": (
            _wave_integrals_uniform,
            (np.zeros(4), -0.5, 0.25, 6, 1.0, one_c, one_c, np.ones(1, np.int64), 1.0, 0.0)
            + (np.ones(7), np.ones((1, 7)), np.ones((1, 7), np.complex128)),
        ),
        f"{name}._add_reg_uniform": (
            _add_reg_uniform,
            (np.zeros(4), -0.5, 0.25, 0, -1.0, 0.5, np.ones((4, 4))),
        ),
        f"{name}._add_reg_int_uniform": (
            _add_reg_int_uniform,
            (np.zeros(4), -0.5, 0.25, -1.0, 0.5, np.ones((4, 4)), x),
        ),
        f"{name}._add_reg_both": (
            _add_reg_both,
            (np.zeros(4), np.zeros(4), -0.5, 0.25, -1.0, 0.5, np.ones((4, 4)), x),
        ),
        f"{name}._add_bumps_and_sums": (
            _add_bumps_and_sums,
            (np.zeros(4), np.zeros(4), -0.5, 0.25, x[:2], two, x[:2], x[:2]),
        ),
        f"{name}.samples_uniform": (
            samples_uniform,
            (-0.5, 0.25, 4, 6, 1.0, one_c, one_c, np.ones(1, np.int64), 1.0, 0.0)
            + (x[:2], two, x[:2], -1.0, 0.5, np.ones((4, 4)), x),
        ),
        f"{name}._add_bumps_uniform": (
            _add_bumps_uniform,
            (np.zeros(4), -0.5, 0.25, 0, x[:2], two, x[:2]),
        ),
        f"{name}._add_bump_sums": (
            _add_bump_sums,
            (np.zeros(4), -0.5, 0.25, x[:2], two, x[:2], x[:2]),
        ),
        f"{name}._bump_layout": (_bump_layout, (-0.5, 0.25, 4, x[:2], x[:2])),
        f"{name}._bump_table": (
            _bump_table,
            (4, 0.25, np.zeros(2, np.int64), np.ones(2, np.bool_), np.zeros(2, np.int64), 0.5),
        ),
        f"{name}._bump_exponentials": (
            _bump_exponentials,
            (np.ones((2, BLOCK)), np.ones(8), 0, 0, 4, -0.5, 0.25, x[:2], x[:2])
            + (np.zeros(2, np.int64), np.ones(2, np.bool_), np.zeros(2, np.int64)),
        ),
    }

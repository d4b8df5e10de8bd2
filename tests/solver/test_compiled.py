"""The solver's compiled loops (atlas.solver._compiled) against independent NumPy routes: the
half-grid inversion by DCT/DST against the complex FFT of the mirrored grid, the analytic parts
against their closed forms, the bump transforms against the general formula, the waves'
subtraction against the product form of the cut-off, the root products against np.prod.

Tolerances: each pair computes the same quantity by a different order of operations, so they
agree to rounding of the sums involved (measured <= 1e-14 relative unless stated); 1e-12
fails on any wrong index, sign or factor (those move results by O(1))."""

from __future__ import annotations

from math import comb, factorial

import numpy as np
import pytest
import scipy.fft

from atlas.lattices.chain import chain
from atlas.lattices.double_chain import double_chain
from atlas.lattices.strip import strip
from atlas.solver import _compiled
from atlas.solver import wiener_hopf as wh
from tests.solver import analytic_oracle
from tests.solver.steps import subtracted

RES = wh.DEFAULT_RESOLUTION


def _solve_parts(v):
    """The grid and the half-grid remainder of the solve at v (the steps chained by hand)."""
    s = subtracted(v, RES)
    bumps, U_reg, _ = wh.jump_iteration_step(
        s.kr, s.U_sub, s.near, s.grid, s.poles, s.quasi, s.B, s.C, s.tip, RES
    )
    return s.kr, s.grid, s.U, s.U_sub, s.poles + s.quasi, bumps, U_reg


@pytest.mark.parametrize("v", [0.05, 0.6])
def test_half_grid_inversion_matches_the_complex_fft(v):
    """invert_half (DCT-II/DST-II of length n/2) against (dxi/2pi) e^{-i dxi eta/2} FFT[F] of the
    mirrored F = (-ik)^q U and U/(-ik) on the full grid: the remainder's derivatives 0..3 and
    its integral on the kept eta range; relative to each row's largest value."""
    _, grid, _, _, _, _, U_reg = _solve_parts(v)
    inv = wh.invert_half(U_reg[: grid.n // 2], grid, RES)
    xi, eta = grid.xi, grid.eta
    shift = (grid.dxi / (2 * np.pi)) * np.exp(-0.5j * grid.dxi * eta)
    kept = np.abs(eta) <= min(RES.keep, 0.45 * grid.period) + 1e-9
    order = np.argsort(eta[kept])
    for q in range(4):
        ref = (shift * scipy.fft.fft((-1j * xi) ** q * U_reg)).real[kept][order]
        scale = np.max(np.abs(ref))
        np.testing.assert_allclose(inv.reg[q], ref, rtol=0, atol=1e-12 * scale)
    Uint = U_reg / (-1j * xi)
    ref = (shift * scipy.fft.fft(Uint)).real - np.sum(Uint).real * grid.dxi / (2 * np.pi)
    ref = ref[kept][order]
    np.testing.assert_allclose(inv.reg_int, ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))
    assert inv.eta0 == pytest.approx(float(np.min(eta[kept])), abs=0.0)


def test_analytic_parts_match_their_closed_forms():
    """AnalyticParts.analytic (compiled) against the closed forms written out in NumPy: a wave
    pair 2 Re[i R e^{-ip eta} (1 - e^{beta eta})^m] behind, a quasi-wave ahead with the cut-off
    (1 - e^{-beta eta})^m, the far field (C - B eta)(1 - e^{beta eta})^m and a bump
    e^{-y} P(y), y = (eta - c)/ell >= 0; the first derivative against the analytic one."""
    m, beta, ell = 6, 1.0, 0.7
    p, R = 0.9, 0.3 - 0.2j
    q, Rq = 1.1 - 0.4j, 0.05 + 0.1j
    B, C = 1.3, -0.4
    coeffs = (0.0, 0.0, 0.5, -0.2, 0.1, 0.0, 0.03, 0.0)
    parts = wh.AnalyticParts(
        poles=(wh.Pole(p, R, +1), wh.Pole(-p, -np.conj(R), +1)),
        B=B,
        C=C,
        beta=beta,
        order=m,
        bumps=((-1.0, coeffs, ell),),
        quasi_poles=(wh.Pole(q, Rq, -1), wh.Pole(-np.conj(q), -np.conj(Rq), -1)),
    )
    eta = np.linspace(-6.0, 6.0, 241)
    behind, ahead = eta < 0, eta >= 0
    g = np.where(behind, (1.0 - np.exp(beta * eta)) ** m, (1.0 - np.exp(-beta * eta)) ** m)
    wave = np.where(behind, 2.0 * np.real(1j * R * np.exp(-1j * p * eta)), 0.0)
    quasi = np.where(ahead, 2.0 * np.real(-1j * Rq * np.exp(-1j * q * eta)), 0.0)
    far = np.where(behind, C - B * eta, 0.0)
    y = (eta + 1.0) / ell
    bump = np.where(y >= 0, np.exp(-np.maximum(y, 0)) * np.polyval(coeffs[::-1], y), 0.0)
    ref = (wave + quasi + far) * g + bump
    np.testing.assert_allclose(parts.analytic(eta), ref, rtol=0, atol=1e-13)
    # first derivative: d/deta of the closed forms, by a centred difference of step 1e-5 whose
    # error (~h^2 |f'''|/6 ~ 1e-10) sets the tolerance
    h = 1e-5
    inner = np.abs(eta) > 2e-5  # the cut-off's kink at 0 and the bump's jump at -1 excluded
    inner &= np.abs(eta + 1.0) > 2e-5
    fd = (parts.analytic(eta + h) - parts.analytic(eta - h)) / (2 * h)
    np.testing.assert_allclose(parts.analytic(eta, 1)[inner], fd[inner], rtol=0, atol=1e-8)


def _synthetic_parts():
    """A wave pair behind, a quasi-wave pair ahead, an imaginary pole ahead (its own mirror),
    the far field and two bumps (one on each side of the tip)."""
    return wh.AnalyticParts(
        poles=(wh.Pole(0.9, 0.3 - 0.2j, +1), wh.Pole(-0.9, -(0.3 + 0.2j), +1)),
        B=1.3,
        C=-0.4,
        beta=1.0,
        order=6,
        bumps=(
            (-1.0, (0.0, 0.0, 0.5, -0.2, 0.1, 0.0, 0.03, 0.0), 0.7),
            (0.5, (0.2, -0.1, 0.0, 0.04), 0.4),
        ),
        quasi_poles=(
            wh.Pole(1.1 - 0.4j, 0.05 + 0.1j, -1),
            wh.Pole(-1.1 - 0.4j, -0.05 + 0.1j, -1),
            wh.Pole(-0.3j, 0.02 + 0.0j, -1, mirrored=False),
        ),
    )


def test_analytic_integral_oracle_is_the_integral_of_the_analytic_parts():
    """The NumPy closed form (tests/solver/analytic_oracle.py) against 20-point Gauss-Legendre
    of AnalyticParts.analytic from 0 on panels of length <= 1/8 split at the kinks and jumps
    (eta = 0, the bumps' starts; no node lies on them), exact to rounding for these entire
    functions on such panels: agreement to 1e-12 fails on any wrong term (a wrong sign,
    factor or cut-off coefficient moves the integral by > 1e-3)."""
    parts = _synthetic_parts()
    nodes, weights = np.polynomial.legendre.leggauss(20)
    for end in (-6.0, -1.0, -0.3, 0.5, 0.8, 6.0):
        inner = [c for c in (-1.0, 0.5) if min(0.0, end) < c < max(0.0, end)]
        cuts = sorted([0.0, end, *inner], reverse=end < 0)
        total = 0.0
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            edges = np.linspace(a, b, int(np.ceil(8 * abs(b - a))) + 1)
            for lo, hi in zip(edges[:-1], edges[1:], strict=True):
                t = 0.5 * (lo + hi) + 0.5 * (hi - lo) * nodes
                total += 0.5 * (hi - lo) * np.dot(weights, parts.analytic(t))
        got = analytic_oracle.analytic_integral(parts, np.array([end]))[0]
        assert got == pytest.approx(total, abs=1e-12)


def test_analytic_integral_matches_the_numpy_form_on_synthetic_parts():
    """The compiled pass (2 Re over the Re p >= 0 poles, the trig shared by the cut-off terms)
    against the NumPy oracle (every pole on its own, complex expm1): the same closed forms in
    another order, so they agree to rounding (1e-13 of max |W|); W(0) = 0 exactly."""
    parts = _synthetic_parts()
    eta = np.linspace(-8.0, 8.0, 1601)
    ref = analytic_oracle.analytic_integral(parts, eta)
    got = parts.analytic_integral(eta)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13 * np.max(np.abs(ref)))
    assert parts.analytic_integral(np.zeros((2, 1))).shape == (2, 1)
    assert np.all(parts.analytic_integral(np.zeros(3)) == 0.0)


INTEGRAL_CASES = [(chain(), v) for v in (0.005, 0.05, 0.3, 0.8)] + [
    (lat, v)
    for lat in (chain(0.1, 1.0), strip(3, 2.0), double_chain(0.5, 1.0, 1.0))
    for v in (0.05, 0.3, 0.9)
]


@pytest.mark.parametrize(
    ("lat", "v"), INTEGRAL_CASES, ids=[f"{lat.label}-{v}" for lat, v in INTEGRAL_CASES]
)
def test_steady_integral_matches_the_numpy_form(lat, v):
    """SteadyState.integral (W = int_0^eta w) with the compiled analytic integral against the
    same W with the NumPy oracle's, on the profiles stage's eta grid [-20, 40] step 1/32, for
    each lattice (0.005: the low-speed method with quasi-waves; 0.05: many waves; 0.9: above
    the double chain's intersonic gap): within
    1e-13 of max |W| (measured <= 1e-14: the exponential's last bit, NumPy's vs libm's, times
    the bumps' large alternating a_n n!).
    w does not use this path."""
    s = wh.steady_state(v, lattice=lat)
    eta = np.arange(-20.0, 40.0 + 1e-9, 1.0 / 32.0)
    reg = s._reg_int_interp(eta) - s._reg_int_interp(np.zeros(1))[0]
    ref = analytic_oracle.analytic_integral(s, eta) + reg
    np.testing.assert_allclose(s.integral(eta), ref, rtol=0, atol=1e-13 * np.max(np.abs(ref)))


def test_bump_remainder_matches_the_general_transform():
    """The bumps' transforms by A @ Q and the compiled pass with the grid's e^{ick} against the
    general formula ell e^{ick} sum_n a_n n! (1 - ik ell)^-(n+1), term by term."""
    v = 0.3
    kr = wh.kernel_roots_step(v, RES)
    grid = wh.grid_step(kr, RES)
    ell = min(1.0, 2.0 * v)
    rng = np.random.default_rng(3)
    bumps = [(float(c), tuple(rng.normal(size=8)), ell) for c in (-2, -1, 0, 1, 3)]
    got = wh._bump_basis(grid, v).transform(bumps)
    ref = sum(wh._bump_transform(grid.xh, c, co, el) for c, co, el in bumps)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13 * np.max(np.abs(ref)))
    # the remainder form zeroes what is not finite and leaves the rest
    U = np.ones(grid.xh.size, dtype=complex)
    U[5] = np.inf
    rem = wh._bump_basis(grid, v).remainder(U, bumps, zero_bad=True)
    assert rem[5] == 0.0 and np.all(np.isfinite(rem))
    np.testing.assert_allclose(rem[6:], 1.0 - ref[6:], rtol=0, atol=1e-13 * np.max(np.abs(ref)))


@pytest.mark.parametrize("side", [+1, -1])
def test_wave_subtraction_matches_the_cutoff_product(side):
    """The compiled wave term amp / P(i (xi - p)) in real arithmetic against the product form
    amp / prod_{j <= m} (i (xi - p) + j b) in complex arithmetic, b = side beta, and the
    partial fractions sum_j C(m, j) (-1)^j/(z + j b) = m! b^m / P(z) that P stands for."""
    m, beta = RES.order, RES.beta
    xh = (np.arange(4000) + 0.5) * 0.05
    p, R = 37.3, 0.2 + 0.7j
    b = side * beta
    amp = 1j * R * factorial(m) * b**m
    sub = np.zeros(xh.size, dtype=complex)
    near = np.zeros(xh.size, dtype=bool)
    window = (factorial(m) * 1e13) ** (1.0 / (m + 1)) * beta
    _compiled.subtract_poles(
        sub,
        near,
        xh,
        0.05,
        window,
        np.array([p + 0j]),
        np.array([amp]),
        np.array([side], dtype=np.int64),
        wh._cutoff_parity_rows(m, beta),
        wh._cutoff_parity_rows(m, -beta),
        m,
        beta,
    )
    z = 1j * (xh - p)
    inside = np.abs(xh - p) < window
    product = np.prod([z + j * b for j in range(m + 1)], axis=0)
    partial = sum(comb(m, j) * (-1) ** j / (z + j * b) for j in range(m + 1))
    # (the partial fractions cancel like |z|^-m: compared where |z| < 3, to 1e-9)
    close = np.abs(z) < 3.0
    np.testing.assert_allclose(
        partial[close], (factorial(m) * b**m / product)[close], rtol=1e-9, atol=0
    )
    np.testing.assert_allclose(sub[inside], (amp / product)[inside], rtol=1e-12)
    assert np.all(sub[~inside] == 0.0) and not np.any(near)


def test_root_products_match_numpy():
    """root_product: prod (x2 - r^2)^e with a zero denominator factor taken as 1, on more
    points than two blocks (ROOT_BLOCK) and on a sub-range of the roots: NumPy's operations
    in the same order, so the same doubles; the complex factors of T+ against the product of
    (k^2 - |z|^2 + 2i Im(z) k)^e and (k + iy)^e."""
    rng = np.random.default_rng(7)
    x2 = rng.uniform(0.0, 9.0, 2 * _compiled.ROOT_BLOCK + 301)
    r = rng.uniform(0.1, 3.0, 9)
    e = np.where(rng.random(9) < 0.5, 1.0, -1.0)
    x2[0] = r[np.flatnonzero(e < 0)[0]] ** 2  # a zero denominator factor
    for lo, hi in ((0, r.size), (2, 7)):
        ref = np.ones(x2.size)
        for rj, ej in zip(r[lo:hi], e[lo:hi], strict=True):
            f = x2 - rj * rj
            ref = ref * f if ej > 0 else ref / np.where(f == 0.0, 1.0, f)
        assert np.array_equal(_compiled.root_product(x2, r, e, lo, hi), ref)
    x2 = x2[:200]
    k = np.sqrt(x2)
    z = np.array([0.4 + 0.3j, 1.2 + 0.05j, 0.6j])
    ez = np.array([1.0, -1.0, 1.0])
    im = np.array([False, False, True])
    pr, pi = _compiled.complex_factor_product(k, z, ez, im, 0, z.size)
    ref = np.ones(k.size, dtype=complex)
    for zj, ej, ij in zip(z, ez, im, strict=True):
        f = k + 1j * zj.imag if ij else (k * k - abs(zj) ** 2) + 2j * zj.imag * k
        ref = ref * f**ej
    np.testing.assert_allclose(pr + 1j * pi, ref, rtol=1e-13)


def test_complex_log_modulus_is_the_sum_root_by_root():
    """_complex_log_modulus (log arguments and sums compiled, NumPy's log, by blocks of
    LOG_BLOCK points) against its sum over the roots in NumPy, quadruples and an imaginary
    pair, on more points than two blocks: the same doubles."""
    rng = np.random.default_rng(3)
    x2 = rng.uniform(0.0, 400.0, 2 * wh.LOG_BLOCK + 77) ** 2
    z = np.array([0.7 + 0.2j, 3.1 + 0.6j, 0.45j, 12.0 + 1.5j])
    e = np.array([1.0, -1.0, 1.0, -1.0])
    im = np.array([False, False, True, False])
    cplx = wh.ComplexRoots(z, e, factor=np.zeros(4, dtype=int), imaginary=im)
    log1p_x2 = np.log1p(x2)
    ref = np.zeros(x2.size)
    for zj, ej, ij in zip(z, e, im, strict=True):
        if ij:
            ref += ej * (np.log(x2 + zj.imag**2) - log1p_x2)
        else:
            z2 = zj * zj
            ref += ej * (np.log((x2 - z2.real) ** 2 + z2.imag**2) - 2.0 * log1p_x2)
    assert np.array_equal(wh._complex_log_modulus(x2, cplx), ref)


def test_bump_basis_rows_are_the_powers_of_q():
    """bump_basis_rows (by blocks of ROOT_BLOCK points) against ell n! q^(n+1), q = (1 + ik
    ell)/(1 + (k ell)^2), its powers by the same real products in NumPy: the same doubles."""
    xh = np.linspace(0.01, 300.0, 2 * _compiled.ROOT_BLOCK + 5)
    ell, size = 0.3, 8
    t = xh * ell
    den = 1.0 / (1.0 + t * t)
    qr, qi = den, t * den
    ar, ai = qr.copy(), qi.copy()
    Qr, Qi = _compiled.bump_basis_rows(
        xh, ell, np.empty((size, xh.size)), np.empty((size, xh.size))
    )
    f = 1.0
    for n in range(size):
        assert np.array_equal(Qr[n], (ell * f) * ar) and np.array_equal(Qi[n], (ell * f) * ai)
        ar, ai = ar * qr - ai * qi, ar * qi + ai * qr
        f *= n + 1.0


def test_warm_up_covers_every_kernel():
    """atlas.pipeline.compiled warms every compiled loop of the solve: the solver's and those
    of every ``*_compiled`` module of the lattices (the grid passes' sine, the jump-table
    recursion, ...): a kernel left out would compile inside the first profile of each fresh
    machine."""
    import importlib
    import pkgutil

    import atlas.lattices

    modules = [_compiled] + [
        importlib.import_module(f"atlas.lattices.{m.name}")
        for m in pkgutil.iter_modules(atlas.lattices.__path__)
        if m.name.endswith("_compiled")
    ]
    assert len(modules) >= 3  # the solver's, the sine's, the jump recursion's
    kernels = {
        f"{mod.__name__}.{name}"
        for mod in modules
        for name in dir(mod)
        if hasattr(getattr(mod, name), "signatures")
        and getattr(mod, name).__module__ == mod.__name__
    }
    assert kernels == set(_compiled.warm_up_calls())


def _cutoff_wave_derivative(x, p, s, m, d):
    """d-th derivative of e^{-ip x} (1 - e^{s x})^m by the binomial expansion: sum_j C(m, j)
    (-1)^j (-ip + js)^d e^{(-ip + js) x} (an independent closed form of the compiled Leibniz sum
    over g, g', g'', g''')."""
    out = np.zeros(np.shape(x), dtype=complex)
    for j in range(m + 1):
        a = -1j * p + j * s
        out += comb(m, j) * (-1) ** j * a**d * np.exp(a * x)
    return out


def _parts_for_derivatives(m):
    """A wave pair behind, a quasi-wave pair ahead, the far field and one bump (cut-off order m)."""
    p, R = 0.9, 0.3 - 0.2j
    q, Rq = 1.1 - 0.4j, 0.05 + 0.1j
    return wh.AnalyticParts(
        poles=(wh.Pole(p, R, +1), wh.Pole(-p, -np.conj(R), +1)),
        B=1.3,
        C=-0.4,
        beta=1.0,
        order=m,
        bumps=((-1.0, (0.0, 0.0, 0.5, -0.2, 0.1, 0.0, 0.03, 0.0), 0.7),),
        quasi_poles=(wh.Pole(q, Rq, -1), wh.Pole(-np.conj(q), -np.conj(Rq), -1)),
    )


@pytest.mark.parametrize("m", [1, 2, 6])
@pytest.mark.parametrize("d", [0, 1, 2, 3])
def test_analytic_derivatives_match_the_binomial_closed_form(m, d):
    """Derivatives 0..3 of the waves, quasi-waves and far field (the bump is its own test)
    against the binomial expansion of the cut-off, eta = 0 included: m < d (the factors of
    1 - E cancelled by hand) stays finite there. Both sides are short sums of O(1) terms:
    1e-12 of the scale is rounding (measured <= 9e-14), the old second-derivative formula for
    d = 3 is off by O(1)."""
    parts = _parts_for_derivatives(m)
    parts = wh.AnalyticParts(
        poles=parts.poles,
        B=parts.B,
        C=parts.C,
        beta=parts.beta,
        order=m,
        bumps=(),
        quasi_poles=parts.quasi_poles,
    )
    eta = np.linspace(-6.0, 6.0, 241)
    behind, ahead = eta < 0, eta >= 0
    p, R = parts.poles[0].p, parts.poles[0].residue
    q, Rq = parts.quasi_poles[0].p, parts.quasi_poles[0].residue
    wave = 2.0 * np.real(1j * R * _cutoff_wave_derivative(eta, p, 1.0, m, d))
    quasi = 2.0 * np.real(-1j * Rq * _cutoff_wave_derivative(eta, q, -1.0, m, d))
    # (C - B eta) g: (C - B eta) g^(d) - d B g^(d-1), g^(n) the p = 0 expansion
    g = [_cutoff_wave_derivative(eta, 0.0, 1.0, m, n).real for n in range(4)]
    far = (parts.C - parts.B * eta) * g[d] - (d * parts.B * g[d - 1] if d else 0.0)
    ref = np.where(behind, wave + far, 0.0) + np.where(ahead, quasi, 0.0)
    got = parts.analytic(eta, d)
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))


@pytest.mark.parametrize("d", [1, 2, 3])
def test_analytic_derivatives_match_finite_differences(d):
    """Derivatives 1..3 of all the analytic parts (waves, quasi-waves, far field, a bump)
    against centred differences of derivative 0 with the O(h^4) stencils, h = 0.01, away from
    the kinks at 0 and at the bump's centre -1 (3h): truncation 7/120 h^4 |f^(7)| and rounding
    ~ 20 eps |f|/h^d stay < 1e-6 of the scale (measured <= 1.6e-7, at d = 3); the second-derivative
    formula used for d = 3 before was off by O(1) of it."""
    parts = _parts_for_derivatives(6)
    h = 0.01
    eta = np.linspace(-6.0, 6.0, 241)
    eta = eta[(np.abs(eta) > 3.5 * h) & (np.abs(eta + 1.0) > 3.5 * h)]
    f = {k: parts.analytic(eta + k * h) for k in range(-3, 4)}
    stencils = {
        1: ((f[-2] - 8 * f[-1] + 8 * f[1] - f[2]) / 12, 1),
        2: ((-f[-2] + 16 * f[-1] - 30 * f[0] + 16 * f[1] - f[2]) / 12, 2),
        3: ((f[-3] - 8 * f[-2] + 13 * f[-1] - 13 * f[1] + 8 * f[2] - f[3]) / 8, 3),
    }
    num, power = stencils[d]
    fd = num / h**power
    got = parts.analytic(eta, d)
    np.testing.assert_allclose(got, fd, rtol=0, atol=1e-6 * np.max(np.abs(got)))


def test_analytic_derivative_order_out_of_range():
    """Orders beyond 3 (and w's beyond 2: its remainder is interpolated to order 2) are refused
    by name instead of being evaluated with a lower order's formula."""
    parts = _parts_for_derivatives(6)
    with pytest.raises(ValueError, match=r"derivative must be one of \(0, 1, 2, 3\); got 4"):
        parts.analytic(np.zeros(1), 4)
    s = wh.steady_state(0.6)
    with pytest.raises(ValueError, match=r"derivative must be one of \(0, 1, 2\); got 3"):
        s.w(np.zeros(1), 3)


def test_barycentric_rows_match_the_scalar_barycentric():
    """barycentric_rows (the 20-point windows of CauchySplit.log_plus_at) against
    wiener_hopf._barycentric row by row: the same weights, the sums in another order (1e-14 of
    the values), a node hit exactly returning its value."""
    rng = np.random.default_rng(11)
    x = np.sort(rng.uniform(0.0, 3.0, (6, 20)), axis=1)
    y = np.exp(1j * x) * (1.0 + x)
    x0 = x[:, 9] + 0.37 * (x[:, 10] - x[:, 9])
    x0[2] = x[2, 4]  # on a node
    got = _compiled.barycentric_rows(x, y, x0, np.empty(6, dtype=complex))
    want = np.array([wh._barycentric(x[i], y[i], x0[i]) for i in range(6)])
    assert np.max(np.abs(got - want)) <= 1e-14 * np.max(np.abs(want))
    assert got[2] == y[2, 4]

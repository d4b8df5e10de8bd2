"""The Lattice object and the chain family chain(gamma, beta).

v^2 u'' = u(eta+1) + u(eta-1) - 2u + gamma [u(eta+2) + u(eta-2) - 2u] - beta H(eta) u, units
k = M = 1, spacing 1, speeds in units of sqrt(k/M), c = sqrt(1 + 4 gamma), G0 = beta u0^2/2.
The accuracy contract of the chain holds for each: w within 1e-6 on eta in [-20, 40] (its own
advance-delay residual, doubled resolution), G/G0 by the closed form against the far field
within 1e-9, the energy balance, the tip slope against an adaptive quadrature.

Measured while writing: residual <= 3.3e-7, doubled resolution <= 2.5e-7 (v = 0.1 c, the
hardest), G/G0 routes <= 1.2e-14 relative, energy balance <= 4e-14, 30-50 ms per profile at
v = 0.5 c on this loaded machine.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

import atlas
from atlas import Resolution, steady_state
from atlas.lattices.chain import CHAIN, chain
from atlas.lattices.registry import lattice_from_mapping
from atlas.lattices.roots import real_roots

LATTICES = [chain(0.25, 1.0), chain(0.0, 2.0), chain(-0.1, 0.5)]
FRACTIONS = [0.1, 0.3, 0.5, 0.9]  # v/c
ETA = np.arange(-20.0, 40.0 + 1e-12, 1.0 / 32.0)
ETA = ETA[np.abs(ETA - np.round(ETA)) > 1e-9]  # its derivatives jump at the integers


def _residual(s, lat, v):
    # written out from the equation (not the Lattice's stencil, which is checked against it)
    w = s.w(ETA)
    rhs = (
        s.w(ETA + 1)
        + s.w(ETA - 1)
        - 2 * w
        + lat.gamma * (s.w(ETA + 2) + s.w(ETA - 2) - 2 * w)
        - lat.beta * (ETA > 0) * w
    )
    out = float(np.max(np.abs(v * v * s.w(ETA, 2) - rhs)))
    np.testing.assert_allclose(
        lat.residual(s.w, v, ETA), v * v * s.w(ETA, 2) - rhs, rtol=0, atol=1e-12
    )
    return out


@pytest.mark.parametrize("lat", LATTICES, ids=lambda L: L.label)
@pytest.mark.parametrize("frac", FRACTIONS)
def test_chain_family_accuracy_contract(lat, frac):
    v = frac * lat.c
    s = steady_state(v, lattice=lat)
    # its own advance-delay equation (the 1e-6 contract; a wrong beta, gamma or jump shows at
    # 1e-3 or worse); w(0) = 1 (u0 = u(0))
    assert _residual(s, lat, v) < 1e-6
    np.testing.assert_allclose(s.w(np.array([-1e-12, 0.0, 1e-12])), 1.0, rtol=0, atol=1e-7)
    # resolution study: every setting doubled changes w by < 1e-6 (measured <= 2.5e-7)
    fine = steady_state(v, Resolution().scaled(2), lattice=lat)
    np.testing.assert_allclose(fine.w(ETA), s.w(ETA), rtol=0, atol=1e-6)


@pytest.mark.parametrize("lat", LATTICES, ids=lambda L: L.label)
@pytest.mark.parametrize("frac", FRACTIONS)
def test_chain_family_energy(lat, frac):
    v = frac * lat.c
    gg = atlas.energy_ratio(v, lat)
    # closed form (product of (b/a)^2 over h < 0 < g) against G = (c^2 - v^2) B^2/2, G0 = beta/2
    # from the numerical factorisation: independent routes, 1e-9 (measured <= 1.2e-14)
    np.testing.assert_allclose(atlas.energy_ratio_numeric(v, lat), gg, rtol=1e-9)
    # energy balance G = G0 + radiated fluxes (group velocities of its own lattice)
    waves = atlas.radiated_waves(v, lat)
    np.testing.assert_allclose(1.0 + 2.0 * waves.total_flux / lat.beta, gg, rtol=1e-6)
    assert gg >= 1.0 - 1e-12  # the crack cannot release less than the bond energy


def _tip_slope_quad(lat, v):
    """u'(0)/u0 = (1/pi) int_0^inf ln|L0| - 1 (physics.md; lattice-independent form), by scipy
    quad between the real roots and every multiple of pi, with the tail (1 + beta/v^2)/X."""
    r = real_roots(v, lat)
    X = 400.0 / v
    br = np.unique(np.concatenate([[0.0], r.h_roots, r.g_roots, np.arange(np.pi, X, np.pi), [X]]))

    def m(x):
        return (
            np.log(abs(lat.numerator[0].f_reduced(x, v)))
            - np.log(abs(lat.g(x, v)))
            + np.log1p(x * x)
        )

    tot = sum(
        quad(m, a, b, epsabs=1e-13, epsrel=1e-12, limit=200)[0]
        for a, b in zip(br[:-1], br[1:], strict=True)
    )
    tot += (1.0 + lat.beta / v**2) / X  # m ~ (1 + beta/v^2)/x^2 (docs/lattices.md)
    return tot / np.pi - 1.0


@pytest.mark.parametrize("lat", LATTICES, ids=lambda L: L.label)
def test_chain_family_tip_slope_by_quadrature(lat):
    v = 0.5 * lat.c
    # the neglected O(X^-3 v^-4) tail of the quadrature is < 1e-8 at X = 400/v; 1e-7
    np.testing.assert_allclose(
        steady_state(v, lattice=lat).tip_slope, _tip_slope_quad(lat, v), rtol=0, atol=1e-7
    )


def test_gamma_to_zero_beta_to_one_is_the_chain():
    # chain(0, 1) is Slepyan's chain: the same object semantics and the same numbers exactly
    assert chain(0.0, 1.0) == CHAIN and chain(0.0, 1.0).to_mapping() == CHAIN.to_mapping()
    for v in (0.05, 0.3, 0.7):
        a, b = steady_state(v), steady_state(v, lattice=chain(0.0, 1.0))
        np.testing.assert_array_equal(a.w(ETA), b.w(ETA))
        assert atlas.energy_ratio(v, chain(0.0, 1.0)) == atlas.energy_ratio(v)
    # the family tends to the chain continuously: gamma = 1e-9 and beta = 1 + 1e-9 change w by
    # O(1e-9) relative (measured 3.9e-9 at eta = -20, v = 0.1, where w ~ 33 grows with the far
    # field) plus the family's measured grid rules (Chain.grid_hints; <= 1.4e-8 absolute, well
    # inside the 1e-6 contract)
    for lat in (chain(1e-9, 1.0), chain(0.0, 1.0 + 1e-9)):
        assert lat != CHAIN and lat.grid_hints(0.3)
        for v in (0.1, 0.3, 0.7):
            np.testing.assert_allclose(
                steady_state(v, lattice=lat).w(ETA), steady_state(v).w(ETA), rtol=1e-8, atol=1e-7
            )
            np.testing.assert_allclose(atlas.energy_ratio(v, lat), atlas.energy_ratio(v), rtol=1e-7)


@pytest.mark.parametrize(
    "lat", LATTICES + [chain(0.6, 1.0), chain(-0.24, 3.0)], ids=lambda L: L.label
)
def test_lattice_roots_found_without_sampling(lat):
    """The extrema come from the zeros of h'' (a quadratic in cos k), the roots from the
    monotone pieces between extrema: a dense sign-change count (step 2e-4) finds the same."""
    for frac in (0.1, min(0.5, 0.9 * lat.top_speed / lat.c)):  # chain(-0.24, 3): top 0.23 c
        v = frac * lat.c
        r = real_roots(v, lat)
        k = np.arange(1e-4, lat.root_bound(v) + 2.0, 2e-4)
        assert lat.root_bound(v) == np.sqrt(lat.denominator[0].omega2_max) / v
        for f, roots in ((lat.h, r.h_roots), (lat.g, r.g_roots)):
            y = f(k, v)
            i = np.flatnonzero(np.sign(y[:-1]) != np.sign(y[1:]))
            np.testing.assert_allclose(0.5 * (k[i] + k[i + 1]), roots, rtol=0, atol=1.5e-4)
        assert np.all(r.h_roots < lat.root_bound(v)) and np.all(r.g_roots < lat.root_bound(v))
    # omega^2 max (closed form) against a dense maximum
    k = np.linspace(0.0, np.pi, 200001)
    np.testing.assert_allclose(lat.numerator[0].omega2_max, np.max(lat.omega2(k)), rtol=1e-9)


def test_lattice_facts():
    lat = chain(0.25, 2.0)
    assert lat.c == pytest.approx(np.sqrt(2.0), rel=1e-15)  # c = sqrt(1 + 4 gamma)
    k = np.linspace(-3.0, 3.0, 13)
    # g - h = beta; h'(k) by central differences (step 1e-5: error ~1e-10)
    np.testing.assert_allclose(lat.g(k, 0.3) - lat.h(k, 0.3), 2.0, rtol=0, atol=1e-12)
    d = (lat.h(k + 1e-5, 0.3) - lat.h(k - 1e-5, 0.3)) / 2e-5
    np.testing.assert_allclose(lat.numerator[0].df(k, 0.3), d, rtol=0, atol=1e-8)
    # L0(0) = (c^2 - v^2)/beta: h/k^2 at 0 is c^2 - v^2
    assert float(lat.numerator[0].f_reduced(0.0, 0.3)) == pytest.approx(2.0 - 0.09, rel=1e-14)
    assert lat.L0_at_zero(0.3) == pytest.approx((2.0 - 0.09) / 2.0, rel=1e-14)
    # the tail coefficients of the chain in closed form: 1/v^2, 5/(2 v^4), 25/(3 v^6)
    for m, ref in ((1, 1.0), (2, 2.5), (3, 25.0 / 3.0), (4, 125.0 / 4.0)):
        np.testing.assert_allclose(
            chain(0.0, 1.0 + 1e-15).tail_coefficient(m, 1.0), ref, rtol=1e-12
        )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(gamma=-0.25), r"gamma must be finite and > -1/4"),
        (dict(gamma=-0.3), r"gamma must be finite and > -1/4"),
        (dict(gamma=float("nan")), r"gamma must be finite and > -1/4"),
        (dict(beta=0.0), r"beta must be finite and > 0"),
        (dict(beta=-1.0), r"beta must be finite and > 0"),
        (dict(beta=float("inf")), r"beta must be finite and > 0"),
        (dict(gamma="0.1"), r"gamma must be a real number"),
        (dict(beta=True), r"beta must be a real number"),
    ],
)
def test_bad_lattice_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        chain(**kwargs)


def test_bad_lattice_name_and_speed():
    with pytest.raises(ValueError, match=r"lattice name must be one of \['chain', .*'strip'"):
        lattice_from_mapping({"name": "honeycomb"})
    with pytest.raises(
        ValueError, match=r"unknown keys \['rows'\] for chain \(valid: name, gamma, beta"
    ):
        lattice_from_mapping({"name": "chain", "rows": 3})
    assert lattice_from_mapping({"gamma": 0.25}) == chain(0.25, 1.0)
    lat = chain(0.25, 1.0)  # c = sqrt(2)
    for bad, why in (
        (lat.c, "at or above the top speed 1.414072141"),
        (1.5, "at or above the top speed"),
        (0.001, "below the low-speed limit 0.0282843"),
        (float("nan"), "not a positive finite speed"),
    ):
        with pytest.raises(
            ValueError,
            match=rf"\bv = .* {why}.* of chain\(gamma=0.25, beta=1\).*supported: "
            r"0.0282842\d* <= v < 1.414072141",
        ):
            steady_state(bad, lattice=lat)
    with pytest.raises(ValueError, match=r"v = 1.5 is at or above the top speed"):
        atlas.energy_ratio(1.5, lat)
    # a speed above Slepyan's limit 1 but below c is fine
    assert steady_state(1.2, lattice=lat).v == 1.2
    for fn in (
        lambda: steady_state(0.3, lattice="chain"),
        lambda: atlas.profile(0.3, [1.0], lattice="chain"),
        lambda: atlas.energy_ratio(0.3, {"gamma": 0.1}),
        lambda: atlas.profile_summary([0.3], [0.0], lattice=None),
    ):
        with pytest.raises(ValueError, match="lattice must be an atlas.lattices.base.Lattice"):
            fn()


def test_brittle_threshold_moves_with_gamma():
    """The brittle threshold (last sign change of the tip slope, in v/c) tends to the chain's
    0.274137 as gamma -> 0 and moves with the non-local stiffness. Measured (brentq, 1e-9):
    gamma = -0.1: 0.33988, 1e-6: 0.27414, 0.1: 0.23959 (v/c)."""
    from scipy.optimize import brentq

    def threshold(lat, lo, hi):
        return brentq(lambda f: steady_state(f * lat.c, lattice=lat).tip_slope, lo, hi, xtol=1e-9)

    # gamma = 1e-6 moves the threshold by O(1e-6); the chain's value to 6 digits (science note 1)
    np.testing.assert_allclose(threshold(chain(1e-6, 1.0), 0.26, 0.29), 0.274137, atol=1e-5)
    # negative gamma raises it, positive lowers it (the tip slope's sign at the chain's value)
    t_neg, t_pos = threshold(chain(-0.1, 1.0), 0.30, 0.37), threshold(chain(0.1, 1.0), 0.22, 0.26)
    assert t_neg > 0.3 > 0.274137 > 0.25 > t_pos
    np.testing.assert_allclose([t_neg, t_pos], [0.33988, 0.23959], atol=2e-5)


def test_profile_functions_read_the_lattice():
    lat = chain(0.25, 1.0)
    v = np.array([0.15, 0.3]) * lat.c  # below / above its brittle threshold 0.20991 c
    d = atlas.profile_summary(v, [-1.0, 0.5], lattice=lat)
    for i, x in enumerate(v):
        s = steady_state(float(x), lattice=lat)
        np.testing.assert_array_equal(d["w"][i], s.w(np.array([-1.0, 0.5])))
        assert d["tip_slope"][i] == s.tip_slope
    assert list(d["brittle_admissible"]) == [False, True]
    np.testing.assert_array_equal(atlas.brittle_admissible(v, lattice=lat), [False, True])
    np.testing.assert_array_equal(atlas.profile(v[1], [0.5], lattice=lat), d["w"][1, 1:])
    np.testing.assert_allclose(atlas.tip_slope(v, lattice=lat), d["tip_slope"], rtol=0, atol=0)


def _strip_kernel_direct(N, k, v, beta=1.0):
    """The strip's kernel from its N x N row equations (antiplane, square cells, free top row
    N, row 1 bonded to the symmetry line with stiffness beta): with a wave e^{-ik eta},
    h U_n = U_{n+1} + U_{n-1} - 2 U_n (interior), h U_N = U_{N-1} - U_N (top),
    h U_1 - (U_2 - U_1) = -beta U_1+ (row 1). Solve the rows 2..N for U_2/U_1 by linear
    algebra, then L = H/(H + beta), H = h + [N > 1] (1 - U_2/U_1)."""
    h = 4.0 * np.sin(k / 2.0) ** 2 - v * v * k * k
    if N == 1:
        return h / (h + beta)
    # rows 2..N: A [U_2..U_N] = b U_1 with U_1 = 1
    A = np.zeros((N - 1, N - 1))
    b = np.zeros(N - 1)
    for i, n in enumerate(range(2, N + 1)):
        if n < N:
            A[i, i] = -(2.0 + h)
            if i + 1 < N - 1:
                A[i, i + 1] = 1.0
        else:
            A[i, i] = -(1.0 + h)
        if n - 1 >= 2:
            A[i, i - 1] = 1.0
        else:
            b[i] = -1.0  # U_{n-1} = U_1 = 1 on the right-hand side
    U = np.linalg.solve(A, b)
    H = h + 1.0 - U[0]
    return H / (H + beta)


@pytest.mark.parametrize("N", [1, 2, 3, 5, 20])
def test_strip_kernel_against_its_row_equations(N):
    """The closed form of docs/lattices.md (a ratio of polynomials of degree N in h) against a
    direct solve of the rows; N = 1 is Slepyan's chain h/(h + 1). Agreement to rounding of
    the recursion (measured <= 1e-12 relative away from the kernel's zeros and poles)."""
    from atlas.lattices.strip import strip_kernel, strip_polynomials

    rng = np.random.default_rng(N)
    k = rng.uniform(0.1, 12.0, 40)
    for v in (0.2, 0.6):
        h = 4.0 * np.sin(k / 2.0) ** 2 - v * v * k * k
        L = strip_kernel(N, h)
        ref = np.array([_strip_kernel_direct(N, kk, v) for kk in k])
        np.testing.assert_allclose(L, ref, rtol=1e-9)
        # closed form P_m = cos((m + 1/2) phi)/cos(phi/2), cos phi = 1 + h/2
        phi = np.arccos((1.0 + h / 2.0).astype(complex))
        pN, pN1 = strip_polynomials(N, h.astype(complex))
        np.testing.assert_allclose(pN, np.cos((N + 0.5) * phi) / np.cos(phi / 2), rtol=1e-8)
        np.testing.assert_allclose(pN1, np.cos((N - 0.5) * phi) / np.cos(phi / 2), rtol=1e-8)
    if N == 1:  # the chain's kernel, to rounding ((1 + h) - 1 is not h bit for bit)
        np.testing.assert_allclose(strip_kernel(1, h), h / (h + 1.0), rtol=1e-14)
    # long waves: L_N ~ N h (all N rows carry the far field: L0(0) = N (1 - v^2))
    np.testing.assert_allclose(strip_kernel(N, 1e-9) / 1e-9, N, rtol=1e-6 * N * N)
    with pytest.raises(ValueError, match="strip rows N must be an integer >= 1"):
        strip_kernel(0, h)


@pytest.mark.parametrize(
    ("gamma", "beta", "frac"),
    [(0.0, 4.0, 0.02), (0.0, 4.0, 0.05), (0.5, 4.0, 0.02), (0.3, 3.0, 0.05)],
)
def test_stiff_substrate_lowest_speeds_meet_the_contract(gamma, beta, frac):
    # the accuracy contract of every lattice: w within 1e-6 on eta in [-20, 40], measured as
    # default against doubled resolution (the resolution study). With the chain's Nyquist rule a
    # stiff substrate missed it at the lowest speeds (chain(0, 4), v/c = 0.02: 2.8e-6; chain(-0.2,
    # 4): 8.2e-6) while the solver's own estimate said ~1e-8; CHAIN_FAMILY_STIFF_NYQUIST_FACTOR
    # doubles the Nyquist wavenumber for beta > 1 below 0.1 c: measured <= 1.8e-7 here
    # (<= 5.4e-7 for chain(-0.2, 4), too slow for the suite: 10 s).
    lat = chain(gamma, beta)
    v = frac * lat.c
    eta = np.linspace(-20.0, 40.0, 1921)
    w1 = steady_state(v, lattice=lat).w(eta)
    w2 = steady_state(v, Resolution().scaled(2), lattice=lat).w(eta)
    assert np.max(np.abs(w1 - w2)) <= 1e-6

"""The strip of N rows: kernel, solver, energy, row equations, bad input.

Units: spacing 1, k = M = 1, speeds in units of sqrt(k/M) (c = 1 for every N), w = u_1/u_1(0).
Tolerances are the accuracy contract of the chain (w within 1e-6 on eta in [-20, 40], G/G0 by
two routes within 1e-9) unless a tighter measured level is stated.
"""

import numpy as np
import pytest

import atlas
from atlas.lattices.registry import lattice_from_mapping
from atlas.lattices.strip import MAX_ROWS, Strip, strip, strip_kernel, strip_polynomials
from atlas.solver.wiener_hopf import DEFAULT_RESOLUTION, steady_state, strip_row
from atlas.steady.energy import energy_ratio, energy_ratio_numeric, radiated_waves
from atlas.steady.loads import force_ratio as chain_force_ratio

ETA = np.linspace(-20.0, 40.0, 1201)


@pytest.mark.parametrize("v", [0.1, 0.3, 0.5, 0.9])
def test_one_row_is_slepyans_chain(v):
    # N = 1, beta = 1: the same kernel h/(h + 1) as the chain's, through the strip's own
    # pieces (its transfer-polynomial numerator, its tail means, its shifts). Measured: w within
    # 3.1e-13, so 1e-11 leaves room for round-off only.
    a, b = steady_state(v), steady_state(v, lattice=strip(1))
    assert np.max(np.abs(a.w(ETA) - b.w(ETA))) < 1e-11
    assert abs(a.tip_slope - b.tip_slope) < 1e-12
    assert abs(a.B - b.B) < 1e-12 * a.B
    assert abs(float(energy_ratio(v)) - float(energy_ratio(v, strip(1)))) < 1e-13


@pytest.mark.parametrize("N", [1, 2, 3, 5, 12, 20])
def test_kernel_is_a_product_of_chain_factors(N):
    lat = strip(N, beta=1.3)
    v = 0.4
    k = np.linspace(0.05, 30.0, 777)
    h = 4 * np.sin(k / 2) ** 2 - v * v * k * k
    prod = lat.kernel(k, v)
    assert [b.shift for b in lat.numerator] == list(lat.num_shifts)
    assert [b.shift for b in lat.denominator] == list(lat.den_shifts)
    # the transfer-polynomial form and the product form: ~N^2 eps cancellation in P_N - P_{N-1}
    np.testing.assert_allclose(prod, strip_kernel(N, h, 1.3), rtol=1e-9, atol=1e-12)
    # Q_N = P_N - P_{N-1} vanishes at h = -lambda_j, D_N = Q_N + beta P_{N-1} at h = -mu_j
    pN, pN1 = strip_polynomials(N, -lat.num_shifts)
    assert np.max(np.abs(pN - pN1)) < 1e-9 * N**2
    pN, pN1 = strip_polynomials(N, -lat.den_shifts)
    assert np.max(np.abs(pN - pN1 + 1.3 * pN1)) < 1e-9 * N**2
    # kappa = prod mu / prod_{j>=1} lambda = D(0)/Q'(0) = beta/N: L0(0) = (1 - v^2)/kappa and
    # every row's far field U_n ~ -kappa U+/h at 0
    kappa = np.prod(lat.den_shifts) / np.prod(lat.num_shifts[1:])
    assert abs(kappa - 1.3 / N) < 1e-11 * kappa
    assert lat.L0_at_zero(v) == pytest.approx((1 - v * v) / kappa, rel=1e-11)
    assert -lat.component_far_field(N - 1, v) * (1 - v * v) == pytest.approx(1.3 / N, rel=1e-15)


@pytest.mark.parametrize(
    "N,v", [(2, 0.1), (2, 0.5), (5, 0.1), (5, 0.3), (5, 0.5), (5, 0.9), (20, 0.3), (20, 0.9)]
)
def test_energy_two_routes_and_balance(N, v):
    lat = strip(N)
    closed = float(energy_ratio(v, lat))  # ln(G/G0) = 2 sum e sign(f'(r)) ln r over the roots
    far = float(energy_ratio_numeric(v, lat))  # G = N (1 - v^2) B^2/2 from the FFT solve
    assert abs(far / closed - 1.0) < 1e-9  # contract; measured <= 3e-14
    waves = radiated_waves(v, lat)  # each wave a column mode, energy summed over the rows
    assert abs(1.0 + 2.0 * waves.total_flux / lat.beta - closed) < 1e-10  # measured <= 5e-13
    assert np.all(waves.flux > 0)


@pytest.mark.parametrize("N,v", [(2, 0.3), (5, 0.1), (5, 0.5), (20, 0.5)])
def test_resolution_study(N, v):
    lat = strip(N)
    a = steady_state(v, lattice=lat)
    b = steady_state(v, DEFAULT_RESOLUTION.scaled(2.0), lattice=lat)
    # the contract: w within 1e-6 on [-20, 40] (measured <= 3.4e-8, at N = 5, v = 0.1)
    assert np.max(np.abs(a.w(ETA) - b.w(ETA))) < 1e-6
    assert abs(a.tip_slope - b.tip_slope) < 1e-7
    assert a.error_estimate < 1e-6
    # u_1(0) = u0 by construction of U+ (L0+ -> 1); the inversion returns it to the level of
    # the resolution study (measured 4.5e-9 at N = 5, v = 0.1)
    assert a.w(np.zeros(1))[0] == pytest.approx(1.0, abs=1e-7)


@pytest.mark.parametrize("N,v", [(2, 0.3), (2, 0.9), (5, 0.5), (5, 0.9)])
def test_row_equations(N, v):
    # Rows 2..N from row 1 by the transfer polynomials (U_n = -beta U+ P_{N-n}/Q_N), each
    # inverted on its own; then all N row equations in eta space (shifts +-1, the vertical
    # springs, the broken/intact bond of row 1). Points within 0.02 of the integers (the
    # derivative jumps) are left out. Measured <= 1.8e-8 (the quintic interpolation of w'').
    lat = strip(N)
    rows = [strip_row(v, n, lat) for n in range(1, N + 1)]
    eta = ETA[np.abs(ETA - np.round(ETA)) > 0.02]
    res = lat.row_residuals([r.w for r in rows], v, eta)
    assert np.max(np.abs(res)) < 1e-7


def test_lattice_object_and_force_relations():
    lat = lattice_from_mapping({"name": "strip", "rows": 5})
    assert lat == strip(5) and isinstance(lat, atlas.Lattice) and lat.c == 1.0
    assert lat.L0_at_zero(0.5) == pytest.approx(5 * 0.75)
    assert hash(lat) != hash(strip(4))
    # N = 1: the strip's force relations are the chain's (atlas.steady.loads)
    v = np.array([0.3, 0.6, 0.9])
    one = strip(1)
    for load in ("far_field_tension", "remote_point_force", "incident_wave"):
        np.testing.assert_allclose(
            one.force_ratio(v, load, energy_ratio(v, one)), chain_force_ratio(v, load), rtol=1e-13
        )
    # N rows: F = N (1 + v) B with B = sqrt[beta (G/G0)/(N (1 - v^2))]
    gg = energy_ratio(v, lat)
    np.testing.assert_allclose(
        lat.force_ratio(v, "remote_point_force", gg),
        np.sqrt(5 * gg * (1 + v) / (1 - v)),
        rtol=1e-14,
    )


@pytest.mark.parametrize(
    "bad,match",
    [
        (0, r"strip rows must be an integer with 1 <= rows <= 20; got 0"),
        (-3, r"1 <= rows <= 20; got -3"),
        (21, r"1 <= rows <= 20; got 21"),
        (2.5, r"1 <= rows <= 20; got 2.5"),
        (True, r"1 <= rows <= 20; got True"),
        ("5", r"1 <= rows <= 20; got '5'"),
    ],
)
def test_bad_rows(bad, match):
    with pytest.raises(ValueError, match=match):
        strip(bad)
    with pytest.raises(ValueError, match=match):
        lattice_from_mapping({"name": "strip", "rows": bad})


def test_bad_strip_input():
    assert MAX_ROWS == 20 and strip(20.0).rows == 20
    lat = strip(5)
    for v in (1.0, 1.2, 0.01, float("nan")):
        with pytest.raises(
            ValueError,
            match=r"v = .* of strip\(rows=5, beta=1\).*; supported: 0.02 <= v < 0.9999$",
        ):
            steady_state(v, lattice=lat)
        with pytest.raises(ValueError, match=r"v = .* supported: 0.02 <= v < 0.9999$"):
            atlas.profile(v, [0.0], lattice=lat)
    with pytest.raises(ValueError, match=r"strip beta must be finite and > 0"):
        strip(3, beta=0.0)
    with pytest.raises(
        ValueError, match=r"unknown keys \['gamma'\] for strip \(valid: name, rows, beta"
    ):
        lattice_from_mapping({"name": "strip", "rows": 3, "gamma": 0.1})
    with pytest.raises(ValueError, match=r"strip needs rows \(rows must be an integer"):
        lattice_from_mapping({"name": "strip"})
    with pytest.raises(ValueError, match=r"lattice name must be one of \['chain', .*'strip'\]"):
        lattice_from_mapping({"name": "square"})
    with pytest.raises(
        ValueError, match=r"component must be one of \['row1', .*'row5'\] or a position 1...5"
    ):
        strip_row(0.5, 6, lat)
    assert isinstance(Strip(rows=3), atlas.Lattice)


def test_half_lattice_kernel_is_the_limit_of_the_strip():
    from atlas.lattices.strip import half_lattice_energy_ratio, half_lattice_stiffness

    # e^theta = 1 + H solves e^theta + e^-theta = 2 + h on all three pieces (identity)
    h = np.array([3.0, 0.5, 1e-6, -1e-6, -1.0, -3.9, -4.2, -30.0])
    E = 1.0 + half_lattice_stiffness(h)
    np.testing.assert_allclose(E + 1.0 / E, 2.0 + h, rtol=1e-12, atol=1e-12)
    assert np.all(np.abs(E) >= 1.0 - 1e-12)  # decay into the bulk (or radiation, |E| = 1)
    # outside the band the strip's P_N/P_{N-1} -> e^theta (N = 60: error ~ e^{-2 N theta})
    for hv in (0.5, 3.0, -6.0):
        pN, pN1 = strip_polynomials(60, np.array(hv))
        assert abs(pN / pN1 - (1.0 + half_lattice_stiffness(hv))) < 1e-10
    # Observed (not derived): the strip's exact G/G0 reaches the half-lattice value
    # exp[(2/pi) int Arg L_inf/xi] at v = 0.5 already for N >= 5 (measured 3e-15 at N = 20);
    # at v = 0.9 it converges (N = 20: 3e-7), at v = 0.3 slowly (N = 20: 1%).
    assert abs(float(energy_ratio(0.5, strip(20))) / half_lattice_energy_ratio(0.5) - 1) < 1e-10
    assert abs(float(energy_ratio(0.9, strip(20))) / half_lattice_energy_ratio(0.9) - 1) < 1e-5


def test_profile_functions_read_the_strip():
    lat = strip(5)
    # tip slope at v = 0.3 is +0.26 (not brittle-admissible), at 0.5 -0.53 (admissible)
    np.testing.assert_array_equal(atlas.brittle_admissible([0.3, 0.5], lattice=lat), [False, True])
    ts = atlas.tip_slope([0.3, 0.5], lattice=lat)
    assert ts[0] > 0.2 and ts[1] < -0.5
    B, C = atlas.far_field(0.5, lattice=lat)
    # G/G0 = N (1 - v^2) B^2/beta
    assert abs(5 * 0.75 * float(B) ** 2 - float(energy_ratio(0.5, lat))) < 1e-12
    summ = atlas.profile_summary([0.5], [0.0, -3.0], lattice=lat)
    assert summ["w"][0, 0] == pytest.approx(1.0, abs=1e-7)

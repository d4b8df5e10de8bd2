"""The dissimilar double chain: kernel, speed bands, G/G0, profiles of w, u1, u2, loads, the
identical-chain limit, the cubes, bad input.

Units: chain 1 has k1 = m1 = 1, spacing 1, c1 = v_c = 1; w = u1 - u2 normalised by w0 = w(0)
(G0 = kappa w0^2/2); loads over k1 w0. Parameter sets (docs/lattices.md "The dissimilar double
chain"): A = (k2, m2, kappa) = (0.5, 1, 1), c2 = 0.7071, c+ = 0.8660; B = (2, 3, 0.5), c2 =
0.8165, c+ = 0.8660; C = (4, 1, 1), c2 = 2 > c1, c+ = 1.5811 (the mirror image). The frozen
numbers come from an independent solver of the same problem (products of the four branch
factors with its own root bookkeeping, Hilbert transform by sinc quadrature, singular parts
inverted in closed form; its own error <= 5e-9 on w): they are a second route, not this
package's output.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import atlas
from atlas.lattices.chain import chain
from atlas.lattices.double_chain import DoubleChain, double_chain
from atlas.lattices.registry import lattice_from_json, lattice_from_mapping
from atlas.solver.wiener_hopf import component_state, steady_state
from atlas.steady.energy import energy_ratio_numeric, radiated_waves

A = double_chain(0.5, 1.0, 1.0)
B = double_chain(2.0, 3.0, 0.5)
C = double_chain(4.0, 1.0, 1.0)
SETS = {"A": A, "B": B}

#: G/G0 of the independent solver (closed form over its roots, confirmed there by the energy
#: balance to <= 7.4e-14): subsonic and supersonic speeds of sets A and B
REFERENCE_G = {
    ("A", 0.4): 1.4881994519,
    ("A", 0.6): 2.2507481399,
    ("A", 0.7): 21.1328015368,
    ("A", 0.9): 2.5144549432,
    ("A", 0.93): 3.3064875120,
    ("A", 0.96): 5.3209219876,
    ("B", 0.4): 1.1139904678,
    ("B", 0.6): 1.1889173780,
    ("B", 0.75): 1.6478136265,
    ("B", 0.9): 1.7787496850,
    ("B", 0.96): 3.4298539375,
}

#: w, u1, u2 of the independent solver at these eta (10 decimals)
REF_ETA = np.array([-15.0, -7.5, -2.25, -0.5, 0.25, 1.5, 3.0, 6.5, 12.0, 25.0])
# fmt: off
REFERENCE_PROFILES = {
    ("A", 0.6): (
        [69.9934019475, 34.8370371408, 13.3869237319, 2.8407345828, 0.6223635815, 0.0504861350, 0.0025126865, 0.0000022856, 0.0, 0.0],  # noqa: E501
        [12.2119185647, 6.2186959425, 2.0313056919, 0.7102123378, 0.1542926541, 0.0123340849, 0.0006145499, 0.0000005590, 0.0, 0.0],  # noqa: E501
        [-57.7814833828, -28.6183411983, -11.3556180399, -2.1305222450, -0.4680709274, -0.0381520501, -0.0018981365, -0.0000017266, 0.0, 0.0],  # noqa: E501
    ),
    ("A", 0.93): (
        [59.1790791628, 36.0499772538, 14.3275386187, 2.2228108626, 0.7230748178, 0.1710954433, 0.0343467882, 0.0008315583, 0.0000024041, 0.0],  # noqa: E501
        [95.8744329982, 55.4347982004, 21.5952746370, 5.4801788269, 2.4355862437, 0.6427370630, 0.1304562002, 0.0031605797, 0.0000091375, 0.0],  # noqa: E501
        [36.6953538354, 19.3848209467, 7.2677360183, 3.2573679643, 1.7125114259, 0.4716416197, 0.0961094119, 0.0023290214, 0.0000067334, 0.0],  # noqa: E501
    ),
    ("B", 0.4): (
        [16.2353162124, 8.6785971531, 3.4788311870, 1.6385616120, 0.8095254660, 0.2537400962, 0.0637573585, 0.0025392502, 0.0000160335, 0.0000000001],  # noqa: E501
        [10.4555458037, 5.5385190377, 2.2532260116, 1.0615091723, 0.5239190919, 0.1639182578, 0.0411873935, 0.0016403037, 0.0000103573, 0.0000000001],  # noqa: E501
        [-5.7797704087, -3.1400781154, -1.2256051755, -0.5770524397, -0.2856063741, -0.0898218384, -0.0225699650, -0.0008989465, -0.0000056762, 0.0],  # noqa: E501
    ),
    ("B", 0.96): (
        [68.9267188182, 32.7729325147, 12.4254616450, 2.0159554794, 0.7175062051, 0.1447843287, 0.0229605197, 0.0003341867, 0.0000004408, 0.0],  # noqa: E501
        [76.9203066920, 36.9709283130, 13.9670208760, 2.6873251474, 1.0657810110, 0.2331941489, 0.0380696168, 0.0005591919, 0.0000007378, 0.0],  # noqa: E501
        [7.9935878738, 4.1979957984, 1.5415592310, 0.6713696681, 0.3482748059, 0.0884098203, 0.0151090971, 0.0002250053, 0.0000002970, 0.0],  # noqa: E501
    ),
}
# fmt: on


# ---------------------------------------------------------------------------------------------
# speeds and bands
# ---------------------------------------------------------------------------------------------
def test_characteristic_speeds_and_bands():
    for lat, (k2, m2) in ((A, (0.5, 1.0)), (B, (2.0, 3.0)), (C, (4.0, 1.0))):
        sp = lat.characteristic_speeds
        assert sp["c1"] == 1.0 and lat.c == 1.0
        assert sp["c2"] == pytest.approx(math.sqrt(k2 / m2), rel=1e-15)
        assert sp["c_plus"] == pytest.approx(math.sqrt((1 + k2) / (1 + m2)), rel=1e-15)
        lo, hi = sorted((1.0, sp["c2"]))
        assert lo < sp["c_plus"] < hi  # a weighted mean of c1^2 and c2^2
        names = [(b.name, b.steady, b.lo, b.hi) for b in lat.speed_bands]
        assert names == [
            ("subsonic", True, 0.0, lo),
            ("intersonic", False, lo, sp["c_plus"]),
            ("supersonic", True, sp["c_plus"], hi),
            ("above the chain speeds", False, hi, math.inf),
        ]
        # the protocol's gap below an acoustic edge: c (1 - 1e-4) (TOP_SPEED_GAP)
        assert lat.top_speed == pytest.approx(hi * (1 - 1e-4), rel=1e-15)
        assert lat.low_speed_limit == pytest.approx(0.02 * lo)
        assert lat.steady_bands[0].supported[1] == pytest.approx(lo * (1 - 1e-4), rel=1e-15)
    # identical chains: c1 = c2 = c+, one steady band
    same = double_chain(1.0, 1.0, 0.7)
    assert [b.name for b in same.speed_bands] == ["subsonic", "above the chain speeds"]


@pytest.mark.parametrize("name", ["A", "B"])
def test_index_and_L0_at_zero_decide_the_bands(name):
    """L0(0) = (c1^2 - v^2)(c2^2 - v^2)/(kappa mu (c+^2 - v^2)) (the product of the reduced
    factors, here against the closed form) is > 0 exactly where the bands say a steady state
    exists, and the real roots give index 0 there and a nonzero index (one net pair of roots on
    one side) in the forbidden bands."""
    lat = SETS[name]
    mu = 1.0 + 1.0 / lat.m2
    for v in np.linspace(0.05, 1.2, 47):
        want = (1 - v * v) * (lat.c2**2 - v * v) / (lat.kappa * mu * (lat.c_plus**2 - v * v))
        assert lat.L0_at_zero(v) == pytest.approx(want, rel=1e-12)
        assert (want > 0) == bool(lat.steady_exists(v))
        if v < 1.15:  # above, no root bracket is needed to see the sign
            assert (lat.real_roots(v).index == 0.0) == (want > 0)


def test_forbidden_speeds_are_refused_naming_the_band():
    for fn in (
        lambda: atlas.steady_state(0.8, lattice=A),
        lambda: atlas.profile(0.8, [0.0], lattice=A),
        lambda: atlas.force_ratio(0.8, lattice=A),
        lambda: atlas.energy_ratio(0.8, A),
    ):
        with pytest.raises(
            ValueError,
            match=r"^v = 0\.8 lies in the band intersonic \(0\.707107, 0\.866025\) of "
            r"double_chain\(k2=0\.5, m2=1, kappa=1\) where no steady state exists \(no steady "
            r"state between the slower chain speed c2 = 0\.707107 and the intact pair's speed "
            r"c\+ = 0\.866025: .* the kernel's index is -1\); supported: 0\.01414213562 <= v < "
            r"0\.7070360705 or 0\.8708831347 <= v < 0\.9999$",
        ):
            fn()
    with pytest.raises(ValueError, match=r"v = 1\.0 is at or above the top speed 0\.9999 of do"):
        A.check_speed(1.0)
    with pytest.raises(ValueError, match=r"v = 0\.01 is below the low-speed limit 0\.0141421"):
        A.check_speed(0.01)
    # next to c+: the supported range starts where the acoustic pair factor's imaginary roots
    # are 0.3 from the axis (closer, the numerical G/G0 leaves the 1e-9 contract: measured)
    with pytest.raises(ValueError, match=r"outside the supported range \[0\.8708831347, 0\.9999\)"):
        A.check_speed(0.868)
    # the mirror image (c2 > c1): the band (c1, c+) is named after c1
    with pytest.raises(ValueError, match=r"slower chain speed c1 = 1 and the intact pair's"):
        C.check_speed(1.2)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        ({"k2": 0.0}, r"double_chain k2 must be finite and > 0 \(chain 2's spring stiffness"),
        ({"m2": -1.0}, r"double_chain m2 must be finite and > 0 \(chain 2's mass"),
        ({"kappa": math.nan}, r"double_chain kappa must be finite and > 0 \(stiffness of the"),
        ({"k2": math.inf}, r"double_chain k2 must be finite and > 0"),
        ({"m2": "1"}, r"double_chain m2 must be a real number; got '1'"),
    ],
)
def test_bad_parameters_are_refused_in_one_line(kwargs, match):
    with pytest.raises(ValueError, match=match) as info:
        double_chain(**kwargs)
    assert "\n" not in str(info.value)


def test_identity_round_trips():
    m = A.to_mapping()
    assert m == {"name": "double_chain", "k2": 0.5, "m2": 1.0, "kappa": 1.0}
    assert lattice_from_mapping(m) == A and lattice_from_json(A.to_json()) == A
    assert lattice_from_json(A.cube_attributes()["atlas_lattice"]) == A
    assert A.label == "double_chain(k2=0.5, m2=1, kappa=1)"
    assert atlas.double_chain is DoubleChain and atlas.double_chain(0.5, 1, 1) == A
    assert len({A.sha256, B.sha256, double_chain(0.5, 1.0, 1.0000001).sha256}) == 3
    with pytest.raises(ValueError, match=r"unknown keys \['k1'\] for double_chain"):
        lattice_from_mapping({"name": "double_chain", "k1": 1.0})


# ---------------------------------------------------------------------------------------------
# the kernel pieces against the equations of motion
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("lat", [A, B, C], ids=["A", "B", "C"])
def test_branches_and_numerators_are_the_equations(lat):
    """N1 N2 = det D_broken/det M and D_a D_o = det D_intact/det M from the two chains' springs
    and the bonds (EquationSystem); U_a = -kappa (A^-1 e)_a W+ (A = D_broken); the branches'
    derivatives against central differences (step 1e-5: truncation ~1e-10)."""
    v = 0.37
    sysm = lat.system
    e = np.asarray(sysm.bond)
    for k in (0.3, 1.1, 2.7, 5.0, 9.4):
        kk = np.array(k)
        num = np.prod([b.f(kk, v) for b in lat.numerator])
        den = np.prod([b.f(kk, v) for b in lat.denominator])
        Db = np.linalg.det(sysm.dynamic_matrix(k, v, intact=False)) / lat.m2
        Di = np.linalg.det(sysm.dynamic_matrix(k, v, intact=True)) / lat.m2
        scale = np.prod([abs(b.omega2_max) + (v * k) ** 2 for b in lat.numerator])
        assert abs(num - Db) < 1e-12 * scale and abs(den - Di) < 1e-12 * scale
        want = -lat.kappa * np.linalg.solve(sysm.dynamic_matrix(k, v, intact=False), e)
        got = np.array([lat.component_numerator(a, kk, v) for a in (0, 1)]) / num
        np.testing.assert_allclose(got, want, rtol=1e-12)
        for b in lat.denominator:
            h = 1e-5
            d1 = (b.omega2(kk + h) - b.omega2(kk - h)) / (2 * h)
            d2 = (b.domega2(kk + h) - b.domega2(kk - h)) / (2 * h)
            assert abs(b.domega2(kk) - d1) < 1e-8 and abs(b.d2omega2(kk) - d2) < 1e-8
    # the acoustic pair branch: Omega_a^2/k^2 -> c+^2 at 0
    assert lat.denominator[0].long_wave_speed == pytest.approx(lat.c_plus, rel=1e-14)


@pytest.mark.parametrize("lat", [A, B, C], ids=["A", "B", "C"])
def test_roots_match_dense_sampling_and_tail_means_are_exact(lat):
    """Every root of every factor equals a sign change of f on a dense grid (step 2e-4), sides
    -sign f'(r); the 64-point tail means equal 4096-point means (a polynomial in s)."""
    top = max(1.0, lat.c2)
    for v in (0.1 * min(1.0, lat.c2), 0.6 * min(1.0, lat.c2), 0.5 * (lat.supersonic_start + top)):
        r = lat.real_roots(v)
        k = np.arange(1e-4, lat.root_bound(v) + 2.0, 2e-4)
        for j, (b, _) in enumerate(lat.factors):
            y = b.f(k, v)
            i = np.flatnonzero(np.sign(y[:-1]) != np.sign(y[1:]))
            mine = np.sort(r.r[r.factor == j])
            np.testing.assert_allclose(0.5 * (k[i] + k[i + 1]), mine, rtol=0, atol=1.5e-4)
            np.testing.assert_array_equal(r.side[r.factor == j], -np.sign(b.df(mine, v)))
        assert r.index == 0.0
    k = (np.arange(4096) + 0.5) * (2.0 * np.pi / 4096)
    fine = [float(np.mean(sum(e * b.omega2(k) ** m for b, e in lat.factors))) for m in (1, 2, 3, 4)]
    np.testing.assert_allclose(lat.tail_means(), fine, rtol=1e-13, atol=1e-12)
    # exact: C1 = kappa mu (derivation: sum_f e_f Omega_f^2 = -kappa mu, a constant)
    assert lat.tail_means()[0] == pytest.approx(-lat.kappa * (1 + 1 / lat.m2), rel=1e-14)


# ---------------------------------------------------------------------------------------------
# G/G0 and the profiles
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("key", sorted(REFERENCE_G))
def test_energy_ratio_both_routes_and_the_independent_solver(key):
    """G/G0 by the closed form over the signed roots, by the numerical factorisation
    (L0+(0)^2/L0(0)) and by the energy balance 1 + sum flux/G0 over both chains' waves: within
    1e-9 of each other (measured <= 7e-14) and of the independent solver (printed to 1e-10)."""
    lat, v = SETS[key[0]], key[1]
    closed = lat.energy_ratio(v)
    assert closed == pytest.approx(REFERENCE_G[key], rel=1e-10)
    assert float(energy_ratio_numeric(v, lat)) == pytest.approx(closed, rel=1e-9)
    waves = radiated_waves(v, lat)
    assert 1.0 + waves.total_flux / lat.G0 == pytest.approx(closed, rel=1e-9)


def test_energy_ratio_far_field_route():
    """G = sum_j (1/2) m_j (c_j^2 - v^2) B_j^2 (each detached chain's far field; chain 2's flux
    is negative in the supersonic range) with B_j the solver's far-field slopes of u1 and u2
    (Laurent coefficients of each component): G/G0 within 1e-9 of the closed form."""
    for lat, v in ((A, 0.5), (A, 0.93), (B, 0.6), (B, 0.96)):
        b1 = component_state(v, "u1", lat).B
        b2 = component_state(v, "u2", lat).B
        G = 0.5 * (1 - v * v) * b1**2 + 0.5 * lat.m2 * (lat.c2**2 - v * v) * b2**2
        assert G / lat.G0 == pytest.approx(lat.energy_ratio(v), rel=1e-9)
        np.testing.assert_allclose(
            [b1, b2], lat.far_field_slopes(v, lat.energy_ratio(v)), rtol=1e-9
        )
        assert (b2 > 0) == (v > lat.c2)  # chain 2 is dragged along when supersonic


@pytest.mark.parametrize("key", sorted(REFERENCE_PROFILES))
def test_profiles_match_the_independent_solver(key):
    """w, u1, u2 against the independent solver: within 1e-6 (the contract; measured <= 2e-9,
    the two solvers' own errors)."""
    lat, v = SETS[key[0]], key[1]
    w_ref, u1_ref, u2_ref = (np.array(x) for x in REFERENCE_PROFILES[key])
    np.testing.assert_allclose(atlas.profile(v, REF_ETA, lattice=lat), w_ref, rtol=0, atol=1e-6)
    u1 = atlas.displacement(v, REF_ETA, "u1", lattice=lat)
    u2 = atlas.displacement(v, REF_ETA, "u2", lattice=lat)
    np.testing.assert_allclose(u1, u1_ref, rtol=0, atol=1e-6)
    np.testing.assert_allclose(u2, u2_ref, rtol=0, atol=1e-6)
    # w = u1 - u2 from three separate inversions; w(0) = 1
    np.testing.assert_allclose(u1 - u2, atlas.profile(v, REF_ETA, lattice=lat), atol=1e-8)
    assert abs(float(atlas.profile(v, 0.0, lattice=lat)) - 1.0) < 1e-8


@pytest.mark.parametrize("lat,v", [(A, 0.3), (A, 0.6), (A, 0.93), (B, 0.5), (B, 0.9)])
def test_advance_delay_residuals(lat, v):
    """The residuals of the two chains' equations (EquationSystem.residuals with u1, u2) and of
    w's own equation v^2 w'' = Delta u1 - (k2/m2) Delta u2 - kappa mu H(eta) w (w from its own
    solve), at eta in [-20, 40] off the integers (the derivative jumps): <= 1e-7 (measured
    <= 4.3e-8 for u1, u2; the strip's bound)."""
    eta = np.linspace(-20.0, 40.0, 1201)
    eta = eta[np.abs(eta - np.round(eta)) > 0.02]
    u = [component_state(v, c, lat).w for c in ("u1", "u2")]
    assert np.max(np.abs(lat.system.residuals(u, v, eta))) < 1e-7
    w = steady_state(v, lattice=lat).w

    def lap(f):
        return f(eta + 1, 0) + f(eta - 1, 0) - 2 * f(eta, 0)

    mu = 1.0 + 1.0 / lat.m2
    rhs = lap(u[0]) - lat.k2 / lat.m2 * lap(u[1]) - lat.kappa * mu * (eta > 0) * w(eta, 0)
    assert np.max(np.abs(v * v * w(eta, 2) - rhs)) < 1e-7


# ---------------------------------------------------------------------------------------------
# loads
# ---------------------------------------------------------------------------------------------
def test_loads_per_chain():
    """The two chains' forces (units of k1 w0), from B_j: T_j = k_j B_j, F_j = k_j B_j (c_j +
    v)/c_j, a_j = (c_j + v) B_j/(2 c_j) = F_j/(2 k_j); F2/F1 = -c2 (c1 - v)/(c1 (c2 - v)), -1 at
    v -> 0 (statics). Against the independent solver's table (A 0.4, 0.6; B 0.9, 4 decimals)."""
    v = np.array([0.3, 0.5, 0.6, 0.9, 0.95])
    for lat in (A, B):
        gg = np.array([lat.energy_ratio(x) for x in v])
        F = atlas.force_ratio(v, "remote_point_force", lattice=lat)
        T = atlas.force_ratio(v, "far_field_tension", lattice=lat)
        a = atlas.force_ratio(v, "incident_wave", lattice=lat)
        assert F.shape == (5, 2)
        Bj = lat.far_field_slopes(v, gg)
        np.testing.assert_allclose(T, Bj * [1.0, lat.k2], rtol=1e-14)
        np.testing.assert_allclose(2 * a * [1.0, lat.k2], F, rtol=1e-14)
        c2 = lat.c2
        np.testing.assert_allclose(F[:, 1] / F[:, 0], -c2 * (1 - v) / (c2 - v), rtol=1e-13)
        np.testing.assert_allclose(
            atlas.force_ratio(v, "paper_eq5", lattice=lat), math.sqrt(2) * F, rtol=1e-15
        )
        sub = v < c2
        assert np.all(F[sub, 0] > 0) and np.all(F[sub, 1] < 0)  # subsonic: pulled apart
        assert np.all(F[~sub] > 0)  # supersonic: both along +u
    F = atlas.force_ratio([0.4, 0.6], "remote_point_force", lattice=A)
    np.testing.assert_allclose(F, [[1.0003, -1.3819], [1.2712, -3.3569]], atol=5e-5)
    np.testing.assert_allclose(
        atlas.force_ratio(0.9, "far_field_tension", lattice=B) / B.kappa,
        [5.7919, 5.1185],
        atol=5e-5,
    )


# ---------------------------------------------------------------------------------------------
# identical chains: chain(0, 2 kappa)
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("kappa", [1.0, 0.5])
def test_identical_chains_are_chain_0_2kappa(kappa):
    """k2 = m2 = 1: N2/D_a = 1 is cancelled, L = h/(h + 2 kappa). w and G/G0 equal chain(0,
    2 kappa)'s to 1e-12 (measured <= 6e-13 absolute on eta in [-20, 40], the same arithmetic
    on two components), u1 = -u2 = w/2, and the forces are the chain's over 2 (F/(k1 w0) =
    [F/(k u0)]_chain/2 with u0 = w0/2), opposite on chain 2."""
    dc, ch = double_chain(1.0, 1.0, kappa), chain(0.0, 2.0 * kappa)
    eta = np.linspace(-20.0, 40.0, 601)
    for v in (0.1, 0.3, 0.6, 0.9, 0.97):
        w = atlas.profile(v, eta, lattice=dc)
        np.testing.assert_allclose(w, atlas.profile(v, eta, lattice=ch), rtol=0, atol=1e-12)
        u1 = atlas.displacement(v, eta, "u1", lattice=dc)
        u2 = atlas.displacement(v, eta, "u2", lattice=dc)
        np.testing.assert_allclose(u1, 0.5 * w, rtol=0, atol=1e-12)
        np.testing.assert_allclose(u2, -u1, rtol=0, atol=1e-12)
        assert dc.energy_ratio(v) == pytest.approx(ch.energy_ratio(v), rel=1e-12)
        for load in ("far_field_tension", "remote_point_force", "incident_wave", "paper_eq5"):
            f = atlas.force_ratio(v, load, lattice=dc)
            half = 0.5 * float(atlas.force_ratio(v, load, lattice=ch))
            np.testing.assert_allclose(f, [half, -half], rtol=1e-12)


# ---------------------------------------------------------------------------------------------
# the cubes
# ---------------------------------------------------------------------------------------------
def test_cubes_flag_the_forbidden_band(tmp_path):
    """A configured grid crossing the intersonic band: there the profiles cube has
    steady_state_exists 0 and NaN quantities, every criterion cube admissible 0; elsewhere the
    API's numbers, two forces per load case."""
    import contextlib
    import io

    import xarray as xr

    from atlas.cli import commands as cli

    cfg = tmp_path / "dc.toml"
    cfg.write_text(
        'criteria = ["incubation"]\n[lattice]\nname = "double_chain"\nk2 = 0.5\nm2 = 1.0\n'
        "kappa = 1.0\n[grid.v]\nvalues = [0.5, 0.8, 0.93]\n"
        "[grid.eta]\nstart = -10.0\nstop = 20.0\nstep = 0.0625\n[grid.tau]\nvalues = [0.5, 1.0]\n"
    )
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        for stage in ("profiles", "incubation"):
            status = cli.main(
                ["stage", stage, "--config", str(cfg), "--output-dir", str(tmp_path), "--serial"]
            )
            assert status == 0, err.getvalue()
    prof = xr.load_dataset(tmp_path / "profiles.nc")
    np.testing.assert_array_equal(prof["steady_state_exists"].values, [1, 0, 1])
    assert np.isnan(prof["energy_ratio"].values[1])
    assert list(prof["load_component"].values) == ["chain1", "chain2"]
    np.testing.assert_allclose(
        prof["energy_ratio"].values[[0, 2]], [A.energy_ratio(0.5), A.energy_ratio(0.93)], rtol=1e-12
    )
    np.testing.assert_allclose(
        prof["force_ratio"].sel(load="remote_point_force").values[[0, 2]],
        atlas.force_ratio([0.5, 0.93], "remote_point_force", lattice=A),
        rtol=1e-12,
    )
    inc = xr.load_dataset(tmp_path / "incubation.nc")
    assert not inc["admissible"].values[1].any()
    assert lattice_from_json(prof.attrs["atlas_lattice"]) == A


def test_embedded_configuration():
    """atlas/configs/double_chain.toml: set A, a speed grid that crosses the intersonic band
    (its speeds flagged, never refused) with every steady speed inside the supported ranges."""
    from atlas.pipeline.config import load_config

    path = Path(atlas.__file__).parent / "configs" / "double_chain.toml"
    cfg = load_config(path, default=path.parent / "default.toml")
    assert cfg.lattice == A
    exists = A.steady_exists(cfg.v)
    band = (cfg.v > A.c2) & (cfg.v < A.c_plus)
    assert band.sum() == 32 and not exists[band].any() and exists[~band].all()
    for x in cfg.v[exists]:
        assert A.speed_problem(x) is None


def test_time_criteria_in_the_supersonic_range():
    """Science note 19 (set A): IT and TB keep every supported supersonic speed admissible (as
    brittle fracture does) and leave the band edges where the index puts them; they raise the
    supersonic load minimum and IT moves it towards c+, shrinking the falling branch. The
    brittle minimum F1 = 10.9895 at v = 0.907 is the independent solver's (10.9895 at 0.9071);
    speeds on a 0.003 grid, so v* is located to +-0.0015."""
    v = np.round(np.arange(A.supersonic_start + 1e-4, 0.95, 0.003), 6)
    Fb = atlas.force_ratio(v, lattice=A)[:, 0]
    assert Fb.min() == pytest.approx(10.9895, abs=2e-3) and abs(v[np.argmin(Fb)] - 0.907) < 2e-3
    it = atlas.incubation_force(v, [0.5, 10.0], lattice=A)[..., 0]
    tb = atlas.tuler_butcher_force(v, [0.1, 1.0], lattice=A)[..., 0]
    vstar_it = v[np.argmin(it, axis=0)]
    assert vstar_it[0] < 0.905 and vstar_it[1] < 0.876  # brittle 0.907 -> 0.902, 0.873
    assert np.all(np.abs(v[np.argmin(tb, axis=0)] - 0.902) < 3e-3)  # TB: hardly moves
    np.testing.assert_allclose(it.min(axis=0) / Fb.min(), [1.27, 6.53], rtol=5e-3)
    np.testing.assert_allclose(tb.min(axis=0) / Fb.min(), [1.78, 2.90], rtol=5e-3)
    assert atlas.incubation_admissible(v, [0.5, 10.0], lattice=A).all()
    assert atlas.tuler_butcher_admissible(v, [0.1, 1.0], lattice=A).all()

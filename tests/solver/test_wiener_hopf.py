"""Factorisation invariants of the Wiener-Hopf core (atlas.solver.wiener_hopf, atlas.steady.energy).

Units: u0 = 1, eta in lattice spacings, v in units of v_c. Reference values are closed forms
(physics.md), the paper's equation eq:orig, and the same code at doubled resolution.
"""

from __future__ import annotations

import warnings
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import atlas
from atlas import AccuracyWarning, Resolution, steady_state
from atlas.lattices.chain import g, h
from atlas.solver import wiener_hopf as wh
from atlas.steady.quadrature import kernel_log_modulus, tip_slope_quad
from tests.solver.steps import subtracted

GRID = np.round(np.concatenate([[0.02, 0.03, 0.05], np.arange(0.08, 0.98, 0.06), [0.98]]), 4)
# the default eta grid of the issue: [-20, 40] with step 1/32, without eta = 0 where w'' jumps
ETA = np.arange(-20.0, 40.0 + 1e-12, 1.0 / 32.0)
ETA = ETA[ETA != 0.0]
ED_SPEEDS = [0.02, 0.05, 0.1, 0.2, 0.27, 0.38, 0.5, 0.7, 0.9, 0.98]


@pytest.mark.parametrize("v", GRID)
def test_energy_ratio_closed_form_vs_far_field(v):
    # closed form (product over roots) vs G/G0 = B^2 (1 - v^2) from the computed far field;
    # measured agreement ~1e-15 to 1e-13 relative, the issue asks 1e-9
    np.testing.assert_allclose(atlas.energy_ratio_numeric(v), atlas.energy_ratio(v), rtol=1e-9)


@pytest.mark.parametrize("v", GRID)
def test_energy_balance(v):
    # G = G0 + radiated fluxes (G0 = 1/2 with u0 = 1, fluxes per unit advance in k u0^2):
    # G/G0 = 1 + 2 sum(flux). The wave amplitudes come from residues of the FFT factor; 1e-6
    # is the accuracy the issue asks (measured <= 1e-10)
    waves = atlas.radiated_waves(v)
    np.testing.assert_allclose(1.0 + 2.0 * waves.total_flux, atlas.energy_ratio(v), rtol=1e-6)
    assert np.all(waves.flux > 0)


@pytest.mark.parametrize("v", GRID)
def test_tip_value_is_one(v):
    # normalisation u0 = u(0): w(0) = 1 on both sides; measured |w(0) - 1| <= 9e-8 (v = 0.1),
    # inside the 1e-7 the profile docstring claims
    w = atlas.profile(v, [-1e-12, 0.0, 1e-12])
    np.testing.assert_allclose(w, 1.0, rtol=0, atol=1e-7)


@pytest.mark.parametrize("v", ED_SPEEDS)
def test_advance_delay_equation(v):
    """paper eq:orig: v^2 w'' = w(eta+1) + w(eta-1) - (2 + H(eta)) w, on [-20, 40]."""
    s = steady_state(v)
    w = s.w(ETA)
    lhs = v * v * s.w(ETA, 2)
    rhs = s.w(ETA + 1.0) + s.w(ETA - 1.0) - (2.0 + (ETA > 0)) * w
    # 1e-6 is the accuracy target (measured max residual 5e-7 at v = 0.1, 1e-9 at 0.5);
    # an error in the factorisation would show up at O(1e-3) or worse
    np.testing.assert_allclose(lhs, rhs, rtol=0, atol=1e-6)


@pytest.mark.parametrize("v", [0.02, 0.03, 0.1, 0.3, 0.7, 0.98])
def test_resolution_study(v):
    """Doubling every resolution changes w on [-20, 40] by < 1e-6 (the 1e-6 accuracy claim)."""
    w1 = steady_state(v).w(ETA)
    w2 = steady_state(v, Resolution().scaled(2)).w(ETA)
    # 1e-6 absolute is the accuracy contract for w
    np.testing.assert_allclose(w1, w2, rtol=0, atol=1e-6)


@pytest.mark.parametrize("v", [0.03, 0.05])
def test_resolution_convergence(v):
    """The change from refining falls as the resolution grows (x1 -> x2 -> x3).

    At low speed the default error is resolvable (~1e-7, measured 2.2e-7 -> 1.1e-9 at 0.03);
    at higher speeds both differences sit at rounding level, so the check is made here.
    """
    ws = [steady_state(v, Resolution().scaled(f)).w(ETA) for f in (1, 2, 3)]
    d12 = np.max(np.abs(ws[1] - ws[0]))
    d23 = np.max(np.abs(ws[2] - ws[1]))
    assert d23 < 0.5 * d12  # at least a factor 2 per refinement (measured > 10)
    assert d23 < 1e-7


@pytest.mark.parametrize("v", [0.1, 0.3, 0.8])
def test_far_field_slope(v):
    # behind the tip u ~ C - B eta + waves; B/u0 = sqrt[(G/G0)/(1 - v^2)] (physics.md). The
    # average of w' over a long window far behind removes the waves (they average to O(1/L))
    B, _ = atlas.far_field(v)
    np.testing.assert_allclose(B, np.sqrt(atlas.energy_ratio(v) / (1 - v * v)), rtol=1e-9)
    s = steady_state(v)
    x = np.linspace(-120.0, -100.0, 20001)
    slope = np.polyfit(x, s.w(x), 1)[0]
    # waves of amplitude ~0.1-1 and wavenumber >~ 1 bias a least-squares slope over a window
    # of 20 by ~ amplitude/20^2 ~ 1e-3 at most
    np.testing.assert_allclose(-slope, B, rtol=0, atol=5e-3)


# ---------------------------------------------------------------------------------------------
# property tests
# ---------------------------------------------------------------------------------------------
speeds = st.floats(min_value=0.05, max_value=0.95, allow_nan=False)


@settings(max_examples=6, deadline=None)
@given(speeds)
def test_property_tip_value(v):
    # w(0) = 1 (shape invariance: w = u/u0); 1e-7 as in test_tip_value_is_one
    np.testing.assert_allclose(atlas.profile(v, [0.0]), 1.0, rtol=0, atol=1e-7)


@settings(max_examples=6, deadline=None)
@given(speeds)
def test_property_energy(v):
    with warnings.catch_warnings():
        # a random speed may land near a tangency: a warning with an estimate is allowed, the
        # numbers must still satisfy the invariants (same tolerances as above)
        warnings.simplefilter("ignore", AccuracyWarning)
        gg = atlas.energy_ratio(v)
        np.testing.assert_allclose(atlas.energy_ratio_numeric(v), gg, rtol=1e-9)
        np.testing.assert_allclose(1 + 2 * atlas.radiated_waves(v).total_flux, gg, rtol=1e-6)


# ---------------------------------------------------------------------------------------------
# near a double root (tangency of the dispersion curves)
# ---------------------------------------------------------------------------------------------
# Found by scanning v in steps of 5e-4 for a change in the number of real roots and bisecting
# (60 steps): g has a double root between these two doubles (a pair of real roots on the low
# side, a complex pair on the high side). Tangencies found the same way below 0.25:
# 0.052977, 0.054833, 0.057972, 0.064842, 0.070913, 0.091325, 0.102212, 0.128375, 0.143830,
# 0.157173, 0.217234, 0.244415.
V_TANGENT_LO, V_TANGENT_HI = 0.1022124423994771, 0.10221244239947712


def _check_accurate_or_warned(v, tol=1e-6):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        s = steady_state(v)
        fine = steady_state(v, Resolution().scaled(2))
    diff = float(np.max(np.abs(s.w(ETA) - fine.w(ETA))))
    warned = [w for w in caught if issubclass(w.category, AccuracyWarning)]
    if warned:
        # the warning must carry an estimate, and the estimate must not understate the error
        assert "estimated error" in str(warned[0].message)
        assert s.error_estimate >= diff
    else:
        assert diff < tol  # silent means accurate to the 1e-6 contract
    return diff, bool(warned)


@pytest.mark.parametrize("dv", [-1e-6, -1e-10])
def test_near_tangency_real_pair_side(dv):
    # measured: two real roots 2e-4 apart (dv = -1e-10), no warning, |w - w(x2)| = 4.7e-8
    assert atlas.real_roots(V_TANGENT_LO + dv).tangency_distance() < 1e-2
    _check_accurate_or_warned(V_TANGENT_LO + dv)


@pytest.mark.slow
def test_near_tangency_complex_pair_side():
    # dv = +1e-6: complex pair at ~1e-2 from the real axis; measured no warning, diff 1e-8 and a
    # 2^20-point grid (~5 s). Closer (dv = 1e-8, 1e-10) it warns with estimates 5.7e-5, 3.1e-2
    # against actual differences 1.8e-5, 1.4e-3 (too slow to keep here: ~3 min each)
    v = V_TANGENT_HI + 1e-6
    assert atlas.real_roots(v).tangency_distance() < 2e-2
    _check_accurate_or_warned(v)


def test_exact_tangency_warns_and_stays_accurate():
    # v = 0.10221244239947712 is a double root of g to rounding: the causality side of the
    # merging pair is undefined there, so steady_state solves at v (1 +- 1e-12 .. 1e-10) on the
    # side with the smaller error estimate and says so in an AccuracyWarning. Near a tangency
    # the wave amplitudes vary like |v - v_t|^(-1/4) (finite flux with c_g -> v), so the
    # returned state is only meaningful for the speed it reports: check that speed and that
    # its profile is converged there (default vs doubled resolution within 1e-6).
    with pytest.warns(AccuracyWarning, match="double root"):
        s = steady_state(V_TANGENT_HI)
    assert s.v != V_TANGENT_HI and abs(s.v / V_TANGENT_HI - 1.0) <= 1.000001e-10
    eta = np.linspace(-10, 20, 301)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AccuracyWarning)
        fine = steady_state(s.v, Resolution().scaled(2))
    np.testing.assert_allclose(s.w(eta), fine.w(eta), rtol=0, atol=1e-6)


# ---------------------------------------------------------------------------------------------
# the solver's numbers frozen (regenerated once for the lattice protocol's general path)
# ---------------------------------------------------------------------------------------------
REFERENCE = np.load(Path(__file__).parents[1] / "data" / "solver_reference.npz")


@pytest.mark.parametrize("i", range(REFERENCE["v"].size))
def test_frozen_reference(i):
    """w, W, tip slope, B, C, G/G0 (both routes) and the waves equal the frozen values
    (tests/data/make_solver_reference.py) to 1e-12 relative to max(1, |x|).

    The refactors are meant to reorganise the same arithmetic, so the agreement is at rounding
    level (measured 0 or a few 1e-15); 1e-12 still catches any change of method, grid or
    subtraction, which moves w by >= 1e-10 (the default-vs-doubled-resolution gap is ~1e-9).
    """
    ref = {k: REFERENCE[k] for k in REFERENCE.files}
    v, eta = float(ref["v"][i]), ref["eta"]
    s = steady_state(v)

    def close(a, b):
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        worst = float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b))))
        assert worst <= 1e-12, f"v={v}: deviation {worst:.1e} from the frozen reference"

    close(s.w(eta), ref["w"][i])
    close(s.integral(eta), ref["W"][i])
    close([s.tip_slope, s.B, s.C], [ref["tip_slope"][i], ref["B"][i], ref["C"][i]])
    close(atlas.energy_ratio(v), ref["G_closed"][i])
    close(s.energy_ratio_numeric, ref["G_numeric"][i])
    k = ref["wave_k"][i]
    n = int(np.sum(np.isfinite(k)))
    assert len(s.waves) == n
    close([p.p for p in s.waves], k[:n])
    close([2.0 * abs(p.residue) for p in s.waves], ref["wave_amp"][i][:n])
    close([p.side for p in s.waves], ref["wave_side"][i][:n])


# ---------------------------------------------------------------------------------------------
# the solve's steps, one by one (atlas.solver.wiener_hopf *_step)
# ---------------------------------------------------------------------------------------------
STEP_SPEEDS = [0.005, 0.05, 0.3, 0.8]  # 0.005: the low-speed method (complex split)


@lru_cache(maxsize=8)
def _steps(v):
    """Run the steps as _steady_state_cached chains them; every intermediate result."""
    res = wh.DEFAULT_RESOLUTION
    kr = wh.kernel_roots_step(v, res)
    grid = wh.grid_step(kr, res)
    log_S = wh.log_S_step(kr, grid)
    model, rho, sigma0_rho = wh.tail_model_step(kr, grid, log_S)
    split = wh.cauchy_split_step(grid, model, rho)
    Tp = wh.t_plus_grid_step(kr, grid)
    U = wh.u_grid_step(kr, grid, split, Tp)
    poles = wh.poles_step(kr, split)
    quasi = wh.quasi_poles_step(kr, split)
    B, C, L0p0 = wh.far_field_step(kr, split)
    tip = wh.tip_slope_step(kr, grid, model, sigma0_rho)
    U_sub, near = wh.subtraction_step(U, grid, poles + quasi, B, C, res)
    bumps, U_reg, _ = wh.jump_iteration_step(kr, U_sub, near, grid, poles, quasi, B, C, tip, res)
    inv = wh.inversion_step(U_reg, grid, res)
    return dict(
        kr=kr,
        grid=grid,
        log_S=log_S,
        model=model,
        rho=rho,
        split=split,
        Tp=Tp,
        U=U,
        poles=poles,
        quasi=quasi,
        B=B,
        C=C,
        L0p0=L0p0,
        tip=tip,
        U_sub=U_sub,
        U_reg=U_reg,
        inv=inv,
    )


@pytest.mark.parametrize("v", STEP_SPEEDS)
def test_steps_chain_to_the_steady_state(v):
    # the steps chained by hand give the cached solver's numbers exactly (same arithmetic)
    st, s = _steps(v), steady_state(v)
    assert (st["B"], st["C"], st["tip"]) == (s.B, s.C, s.tip_slope)
    np.testing.assert_array_equal(st["inv"].reg, s.reg)


@pytest.mark.parametrize("v", STEP_SPEEDS)
def test_grid_step(v):
    st = _steps(v)
    grid, res = st["grid"], wh.DEFAULT_RESOLUTION
    xi = grid.xi
    np.testing.assert_array_equal(xi[::-1], -xi)  # xi[n-1-j] = -xi[j] exactly (mirroring)
    assert np.log2(grid.deta) == round(np.log2(grid.deta))  # eta grids nest
    k_over_v = res.low_k_over_v if v < res.low_speed else res.k_over_v
    assert np.pi / grid.deta >= max(res.xi_min, k_over_v / v)  # Nyquist
    assert grid.period >= max(res.period_min, 40.0 + res.decay_periods / grid.d_complex)
    assert grid.n == round(grid.period / grid.deta) and not grid.capped


@pytest.mark.parametrize("v", STEP_SPEEDS)
def test_log_S_step_against_its_definition(v):
    """ln S = ln|L0| - sum e ln|(k^2 - r^2)/(k^2 + 1)| (- the quadruples), with ln|L0| from
    atlas.steady.quadrature's own h and g; measured <= 6e-13 (v = 0.005, ~200 roots), 1e-10 allows
    the cancellation of ~200 logarithms of size up to ~20."""
    st = _steps(v)
    kr, grid = st["kr"], st["grid"]
    idx = np.linspace(0, grid.n // 2 - 1, 300).astype(int)
    x = grid.xi[idx]
    lt = sum(
        ej * (np.log(np.abs(x * x - rj * rj)) - np.log1p(x * x))
        for rj, ej in zip(kr.r, kr.e, strict=True)
    )
    lt = lt + sum(
        ej * (2.0 * np.log(np.abs(x * x - z * z)) - 2.0 * np.log1p(x * x))
        for z, ej, im in zip(kr.cplx.z, kr.cplx.e, kr.cplx.imaginary, strict=True)
        if not im
    )
    np.testing.assert_allclose(st["log_S"][idx], kernel_log_modulus(x, v) - lt, rtol=0, atol=1e-10)
    np.testing.assert_array_equal(st["log_S"], st["log_S"][::-1])  # even


@pytest.mark.parametrize("v", STEP_SPEEDS)
def test_tail_model_step(v):
    st = _steps(v)
    model, rho, grid = st["model"], st["rho"], st["grid"]
    x = np.linspace(-50.0, 50.0, 401) / v
    # P+ f(k) + P+ f(-k) = f(k) for an even f: the closed-form projections are those of the
    # model (measured <= 1.3e-15 relative)
    np.testing.assert_allclose(model.plus(x) + model.plus(-x), model.values(x), rtol=1e-12, atol=0)
    # rho = ln S - M: what is left at large k is the oscillating -2 cos k/(v k)^4 of ln S
    # (its expansion; the model carries the non-oscillating k^-2, k^-4): max |rho| (v k)^4 over
    # the top 10% of the grid tends to 2 (measured 2.007 at v = 0.3, 2.19 at 0.05, 4.7 at 0.005
    # where v k <= 32)
    top = np.abs(grid.xi) > 0.9 * np.max(np.abs(grid.xi))
    amp = float(np.max(np.abs(rho[top]) * (v * grid.xi[top]) ** 4))
    assert 1.9 < amp < (2.5 if v >= 0.05 else 6.0)
    if v < wh.DEFAULT_RESOLUTION.low_speed:
        # the devices c6, c8 zero sigma_rho(0) and sigma_rho''(0) of the grid sums
        w = grid.dxi / (2 * np.pi)
        assert abs(np.sum(rho).real * w) < 1e-12 * np.sum(np.abs(rho)) * w
        assert abs(np.sum(grid.xi**2 * rho).real) < 1e-12 * np.sum(np.abs(grid.xi**2 * rho))


@pytest.mark.parametrize("v", STEP_SPEEDS)
def test_cauchy_split_factors_the_kernel(v):
    """L0+ L0- = L0 on the real line: S+ S- = S (the split) and T+ T- = T (exact factors).

    S+ S- = S on the grid holds to rounding (measured <= 3e-14 in ln S); with T+ on the grid
    and T- from its own formula, L0+ L0- against L0 = L (1 + k^2)/k^2 from atlas.steady.quadrature's
    h and g to <= 6.4e-13 relative (1e-10: ~200 factors at v = 0.005)."""
    st = _steps(v)
    kr, grid, split = st["kr"], st["grid"], st["split"]
    np.testing.assert_allclose(
        split.log_plus_grid + split.log_minus_grid(), st["log_S"], rtol=0, atol=1e-12
    )
    idx = np.linspace(0, grid.n // 2 - 1, 300).astype(int)
    x = grid.xi[idx]
    L0p = np.exp(split.log_plus_grid[idx]) * st["Tp"][idx]
    L0m = np.exp(split.log_minus_grid()[idx] + wh._log_T_minus(x, kr))
    L0 = np.sign(h(x, v) * g(x, v)) * np.exp(kernel_log_modulus(x, v))
    np.testing.assert_allclose(L0p * L0m, L0, rtol=1e-10)
    # and the interpolated point values agree with the grid where they coincide
    np.testing.assert_allclose(
        split.log_plus_at(x[:20] + 1e-9), split.log_plus_grid[idx[:20]], rtol=0, atol=1e-7
    )


@pytest.mark.parametrize("v", STEP_SPEEDS)
def test_poles_step_residues_match_the_grid(v):
    """Each residue R of a real pole p against the grid values of U: (k - p) U(k) -> R, by a
    degree-6 polynomial through the 8 grid points nearest p (U is meromorphic there; the
    regular part is smooth on the grid step 2 pi/P). Measured <= 4e-8 relative (v = 0.005),
    <= 7e-10 otherwise; 1e-6."""
    st = _steps(v)
    xi, U = st["grid"].xi, st["U"]
    order = np.argsort(xi)
    xs, Us = xi[order], U[order]
    assert len(st["poles"]) > 0
    for pole in st["poles"]:
        c = int(np.searchsorted(xs, pole.p))
        d = xs[c - 4 : c + 4] - pole.p
        f = d * Us[c - 4 : c + 4]
        R = np.polyfit(d, f.real, 6)[-1] + 1j * np.polyfit(d, f.imag, 6)[-1]
        np.testing.assert_allclose(R, pole.residue, rtol=1e-6)
    # the mirror pole -p carries -conj(R) (u real)
    by_p = {round(p.p, 12): p.residue for p in st["poles"]}
    for p, R in by_p.items():
        np.testing.assert_allclose(by_p[round(-p, 12)], -np.conj(R), rtol=1e-12)


@pytest.mark.parametrize("v", STEP_SPEEDS)
def test_far_field_and_tip_slope_steps(v):
    st = _steps(v)
    # B = L0+(0)/(1 - v^2) exactly (the Laurent coefficient), and G/G0 = B^2 (1 - v^2)
    assert st["B"] == pytest.approx(st["L0p0"] / (1.0 - v * v), rel=1e-15)
    np.testing.assert_allclose(st["B"] ** 2 * (1 - v * v), atlas.energy_ratio(v), rtol=1e-9)
    # the tip slope against scipy quad of (1/pi) int ln|L0| - 1 (x_max 120/v: its own tail
    # below 1e-9); measured <= 1e-8
    np.testing.assert_allclose(
        st["tip"], tip_slope_quad(v, x_max=max(400.0, 120.0 / v)), rtol=0, atol=1e-7
    )


@pytest.mark.parametrize("v", STEP_SPEEDS)
def test_subtraction_and_jump_steps_regularise_U(v):
    st = _steps(v)
    xi = st["grid"].xi
    ax = np.abs(xi) * v
    # next to each pole U is ~R/(k - p); after the subtraction it is as small as 10 steps away
    order = np.argsort(xi)
    xs, Us, Ss = xi[order], st["U"][order], st["U_sub"][order]
    for pole in st["poles"][:10]:
        c = int(np.searchsorted(xs, pole.p))
        assert np.max(np.abs(Ss[c - 1 : c + 1])) <= 2.0 * np.max(np.abs(Ss[c - 20 : c + 20]))
        assert np.max(np.abs(Ss[c - 1 : c + 1])) < 0.1 * np.max(np.abs(Us[c - 1 : c + 1]))

    def env(a, b):
        return float(np.max(np.abs(st["U_reg"][(ax > a) & (ax < b)])))

    # the remainder after the jump bumps: small against U (measured 1.5e-2 of it at v = 0.8,
    # v k = 10) and decaying at least like k^-6
    # between v k = 6 and 12 (envelope exponents measured -6.8 (v = 0.3) to -9.5 (0.005);
    # k^-9 is the asymptotic rate, see the module docstring)
    assert env(12.0, 14.4) < 2.0**-6 * env(6.0, 7.2)
    assert env(10.0, 12.0) < 5e-2 * float(np.max(np.abs(st["U"][(ax > 10.0) & (ax < 12.0)])))


# ---------------------------------------------------------------------------------------------
# the grid rules of chain(gamma, beta) (CHAIN_FAMILY_*_FACTOR; docs/accuracy.md)
# ---------------------------------------------------------------------------------------------
def test_chain_family_period_rule_halves_the_grid_within_the_contract():
    from atlas.lattices.chain import chain

    lat = chain(-0.2, 1.0)
    v = 0.03 * lat.c  # d = 0.33: 40 + 40/d = 161 -> period 256; 40 + 24/d = 113 -> 128
    res = wh.DEFAULT_RESOLUTION
    kr = wh.kernel_roots_step(v, res, lat)
    short = wh.grid_step(kr, res)
    eta = np.linspace(-20.0, 40.0, 1921)
    w_short = wh._steady_state_cached(v, res, lat).w(eta)

    class Unhinted(type(lat)):  # the same chain without its measured grid rules
        name = "chain_unhinted"

        def grid_hints(self, v):
            return {}

    plain = Unhinted(-0.2, 1.0)
    long = wh.grid_step(wh.kernel_roots_step(v, res, plain), res)
    w_long = wh._steady_state_cached(v, res, plain).w(eta)
    assert (short.period, long.period) == (128.0, 256.0) and long.n == 2 * short.n
    # the aliasing of the shorter period is bounded by e^{-12} ~ 6e-6 at d = 0.33 (ln S decays
    # like e^{-d|eta|}; amplitude ~ 1e-5 measured: 2.7e-11); 1e-9 leaves margin below the 1e-6
    # contract and fails if the shorter period aliased visibly
    assert np.max(np.abs(w_short - w_long)) < 1e-9
    # Slepyan's chain keeps the solver's own rule: no hints
    assert atlas.chain().grid_hints(0.05) == {}


def _tip_values_by_both_routes(v, res_remainder):
    """The chain's one-sided tip values w^(q)(0+), q = 0..5, by the equation at 0+ (the chain's
    route, default resolution) and read off the remainder (the several-component route, at
    ``res_remainder``): the solve's steps chained by hand up to the jump iteration."""

    def pieces(res):
        s = subtracted(v, res)
        return s.kr, s.grid, s.U_sub[: s.grid.n // 2], s.poles, s.quasi, s.B, s.C, s.tip

    res = wh.DEFAULT_RESOLUTION
    kr, grid, U_h, poles, quasi, B, C, tip = pieces(res)
    by_equation = wh._jumps_from_equation(kr, U_h, grid, poles, quasi, B, C, tip, res)[2]
    kr, grid, U_h, _, _, _, _, tip = pieces(res_remainder)
    by_remainder = wh._jumps_from_remainder(kr, U_h, grid, tip, res_remainder)[2]
    return np.array(by_equation), np.array(by_remainder)


@pytest.mark.parametrize("v", [0.3, 0.6])
def test_tip_values_by_the_equation_match_the_remainder(v):
    """w^(q)(0+) for q <= 5 from the equation at 0+ (which needs the analytic parts' third
    derivative at the stencil offsets for q = 5) against the same values read off the
    remainder at doubled resolution. The remainder route is the less accurate one at the
    highest order: its w^(5)(0+) moves by 0.5-1.8 % from default to doubled resolution and
    sits within 0.4 % of the equation route there (measured 0.14 % at v = 0.3, 0.38 % at 0.6),
    so 1.5 % relative; a second-derivative formula in place of the third puts w^(5)(0+) off
    by 20 % and 16 %. Orders 2..4 to 1e-3 relative (measured <= 1.5e-4)."""
    eq, rem = _tip_values_by_both_routes(v, wh.DEFAULT_RESOLUTION.scaled(2))
    # 1, and the tip slope at the two resolutions (their gap ~1e-10)
    np.testing.assert_allclose(eq[:2], rem[:2], rtol=1e-9)
    np.testing.assert_allclose(eq[2:5], rem[2:5], rtol=1e-3)
    np.testing.assert_allclose(eq[5], rem[5], rtol=1.5e-2)


@pytest.mark.parametrize("v", [0.1, 0.6])
def test_analytic_orders_are_the_single_order_doubles(v):
    """AnalyticParts.analytic_orders (the jump iteration's probe values, every derivative order
    in one compiled call) against analytic one order at a time: equal bit for bit, with the
    waves, the far field and the bumps on both sides of the tip and at the integers."""
    st = steady_state(v)
    eta = np.array([-3.0, -1.0 + 1e-13, -0.25, 1e-13, 0.5, 1.0 + 1e-13, 2.75, 7.0])
    got = st.analytic_orders(eta, 4)
    assert got.shape == (4, eta.size)
    for d in range(4):
        np.testing.assert_array_equal(got[d], st.analytic(eta, d))
    np.testing.assert_array_equal(st.analytic_orders(eta, 2), got[:2])
    with pytest.raises(ValueError, match="n_orders"):
        st.analytic_orders(eta, 5)

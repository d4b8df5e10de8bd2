"""Generalised Tuler-Butcher criterion (exponent p): Lambda(v, D; p), D*(v; p), D**(v; p).

Units: k = M = 1, spacing 1, v_c = 1; D in 1/v_c; Lambda = u_s/u0 dimensionless;
F_p(L) = int_0^inf (w - L)_+^p d eta in lattice spacings.

Independent references used here:
- p = 2: the Tuler-Butcher module (atlas.criteria.tuler_butcher), bit for bit;
- a synthetic linear profile w = 1 - eta/ell (0 beyond ell), for which
  F_p(L) = ell (1 - L)^(p+1)/(p+1) in closed form;
- scipy quad of (w - L)_+^p on the exact Wiener-Hopf profile (never the samples) and brentq;
- the small-D law 1 - Lambda ~ ((p + 1) |w'(0)| v D)^(1/(p+1)) at brittle-admissible speeds.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

import atlas
from atlas.criteria import get_criterion
from atlas.criteria.generalised_tuler_butcher import (
    GENERALISED_TULER_BUTCHER,
    _solve_p,
    cells_of,
    generalised_overstretch_integral,
    generalised_tuler_butcher_from_samples,
    overstretch_levels,
)
from atlas.criteria.tuler_butcher import TULER_BUTCHER, sorted_samples
from atlas.solver.wiener_hopf import steady_state
from atlas.steady.samples import AheadSamples, ahead_samples
from tests.criteria.gtb_oracle import F_p, power_sums, solve_on_sums

D_GRID = np.arange(0.005, 1.0 + 1e-9, 0.005)
P_GRID = np.array([1.0, 1.5, 2.0, 3.0])


def _linear_samples(ell=2.0, v=0.3, step=1.0 / 1024.0, extent=12.0, amp=None):
    """AheadSamples of w = 1 - eta/ell on [0, ell], 0 beyond (W exact); optionally one wave
    of amplitude amp declared in the far field (its sup is then the root's lower bound)."""
    eta = np.arange(int(round(extent / step)) + 1) * step
    w = np.maximum(1.0 - eta / ell, 0.0)
    W = np.where(eta <= ell, eta - eta**2 / (2 * ell), ell / 2)
    k = np.array([5.0]) if amp is not None else np.array([])
    a = np.array([amp]) if amp is not None else np.array([])
    return AheadSamples(v, step, w, W, -1.0 / ell, k, a, 0.0)


def _F_linear(L, p, ell=2.0):
    return ell * np.maximum(1.0 - L, 0.0) ** (p + 1) / (p + 1)


# ---------------------------------------------------------------------------------------------
# p = 2 is the Tuler-Butcher criterion
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("v", (0.05, 0.14, 0.2, 0.26, 0.5, 0.9))
def test_p2_equals_tuler_butcher(v):
    """At p = 2 Lambda, admissible and D* equal the TB criterion's (the brief asks 1e-12; the
    p = 2 path is TB's own rule and solver, so they are identical)."""
    s = ahead_samples(v)
    tb = TULER_BUTCHER.evaluate(s, {"D": D_GRID})
    g = GENERALISED_TULER_BUTCHER.evaluate(s, {"D": D_GRID, "p": P_GRID})
    j = 2  # p = 2
    np.testing.assert_allclose(g.ratio[:, j], tb.ratio, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(g.admissible[:, j], tb.admissible)
    np.testing.assert_allclose(g.extras["D_star"][j], tb.extras["D_star"], rtol=1e-12)
    np.testing.assert_array_equal(g.extras["D_upper"][j], tb.extras["D_upper"])


@pytest.mark.parametrize("v", (0.14, 0.2, 0.5))
@pytest.mark.parametrize("p", (1.0, 2.0, 3.0))
def test_direct_sums_and_newton_agree_with_power_sums(v, p):
    """Three evaluations of the same trapezoid rule: the oracle's power sums + bisection
    (integer p) against the production solver's direct sums + safeguarded Newton (at p = 2
    without the crossing correction: TB's own solver). Both converge to rounding, and the sums
    differ by cancellation of <= ~1e-15 of the largest power sum (<= 60 here), so the roots
    agree to 1e-12."""
    s = ahead_samples(v)
    t = sorted_samples(s)
    for cells in (None, cells_of(s)):  # without and with the crossing correction
        lam_a, ok_a = solve_on_sums(t, D_GRID, p, cells)
        lam_b, ok_b = _solve_p(t, D_GRID, p, cells)
        np.testing.assert_array_equal(ok_a, ok_b)
        np.testing.assert_allclose(lam_a, lam_b, rtol=0, atol=1e-12)
        lam = np.linspace(max(t.lam_min, 0.0) + 1e-3, 1.2, 50)
        sums = power_sums(t, int(p))
        np.testing.assert_allclose(
            F_p(t, lam, p, sums=sums, cells=cells),
            F_p(t, lam, p, cells=cells),
            rtol=1e-12,
            atol=1e-13,
        )
        if cells is not None:  # the production rule, level by level
            np.testing.assert_allclose(
                overstretch_levels(t, lam, p, cells), F_p(t, lam, p, cells=cells), rtol=1e-13
            )


# ---------------------------------------------------------------------------------------------
# closed forms on a synthetic linear profile
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("p", (1.0, 1.5, 2.0, 3.0))
def test_linear_profile_closed_form(p):
    """w = 1 - eta/ell: F_p(L) = ell (1 - L)^(p+1)/(p+1), D* = 0 (w <= 1), and the root of
    ell (1 - L)^(p+1)/((p+1) v D) = L^p by brentq.

    The trapezoid rule with the tip end correction is exact up to O(h^4) on the smooth part;
    the kink (eta_c - eta)_+^p at the crossing errs by <= h^(p+1)/ell^p (h = 1/1024): 5e-7 for
    p = 1, less for larger p. F' ~ -ell (1 - L)^p > 0.05 here, so Lambda errs by < 1e-5 for
    p = 1; the measured errors are far smaller, 2e-7 bounds them all."""
    s = _linear_samples()
    t = sorted_samples(s)
    L = np.array([0.1, 0.3, 0.55, 0.8, 0.95])
    got = F_p(
        t,
        L,
        p,
        sums=power_sums(t, int(p)) if p == int(p) else None,
        cells=None if p == 2.0 else cells_of(s),
    )
    np.testing.assert_allclose(got, _F_linear(L, p), rtol=0, atol=h_bound(p))
    D = np.array([0.01, 0.1, 1.0, 10.0])
    lam, ok, d_star, d_upper = generalised_tuler_butcher_from_samples(s, D, [p])
    ref = [
        brentq(lambda x, D=D0: _F_linear(x, p) / (s.v * D) - x**p, 1e-9, 1.0, xtol=1e-15)
        for D0 in D
    ]
    np.testing.assert_allclose(lam[:, 0], ref, rtol=0, atol=2e-7)
    assert ok.all() and d_star[0] == 0.0 and np.isinf(d_upper[0])


def h_bound(p, h=1.0 / 1024.0, ell=2.0):
    """Kink error bound of the trapezoid rule at the crossing, h^(p+1)/ell^p, plus rounding."""
    return h ** (p + 1) / ell**p + 1e-13


@pytest.mark.parametrize("p", (1.0, 1.5, 2.0, 3.0))
def test_linear_profile_upper_bound_with_a_wave_ahead(p):
    """A wave of amplitude A ahead: D** = F_p(A+)/(v A^p) = ell (1 - A)^(p+1)/((p+1) v A^p);
    the root exists just below D** and not at or above it (Lambda NaN, not admissible)."""
    A = 0.3
    s = _linear_samples(amp=A)
    _, _, _, d_upper = generalised_tuler_butcher_from_samples(s, [1.0], [p])
    expected = _F_linear(A, p) / (s.v * A**p)
    # F_p(A) to h_bound (above) relative to F_p(A) ~ 0.2-0.5: 1e-5 relative covers it
    np.testing.assert_allclose(d_upper[0], expected, rtol=1e-5)
    D = d_upper[0] * np.array([1 - 1e-6, 1 + 1e-6, 10.0])
    lam, ok, _, _ = generalised_tuler_butcher_from_samples(s, D, [p])
    assert np.isfinite(lam[0, 0]) and lam[0, 0] > A
    assert np.isnan(lam[1:, 0]).all() and not ok[1:, 0].any()


# ---------------------------------------------------------------------------------------------
# the exact profile: independent quadrature, limits, thresholds
# ---------------------------------------------------------------------------------------------
def _F_quad(v, lam, p, top=60.0):
    """int_0^top (w - lam)_+^p by quad on the exact profile, split at the crossings w = lam."""
    st = steady_state(v)

    def g(e):
        return float(st.w(np.array([e]))[0]) - lam

    x = np.linspace(0.0, top, int(top * 256) + 1)
    idx = np.flatnonzero(np.diff(np.sign(st.w(x) - lam)) != 0)
    edges = [0.0] + [brentq(g, x[i], x[i + 1], xtol=1e-15) for i in idx] + [top]
    total = 0.0
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        if b > a and g(0.5 * (a + b)) > 0:
            total += quad(lambda e: g(e) ** p, a, b, epsabs=1e-15, epsrel=1e-12, limit=200)[0]
    return total


@pytest.mark.parametrize(
    ("v", "lam", "p"),
    [(0.2, 0.95, 1.5), (0.2, 0.9, 3.0), (0.14, 1.0, 1.0), (0.5, 0.8, 1.5), (0.5, 0.7, 1.0)],
)
def test_overstretch_integral_direct_quadrature(v, lam, p):
    """F_p from the samples (step 1/256 to eta = 60) against quad on the exact profile.

    The plain trapezoid's kink error at a crossing, O(h^(p+1) |w'|^p), would be up to
    ~2e-6 for p = 1 (h = 1/256); the crossing correction leaves O(h^3 w'') ~ 1e-8 per
    crossing (measured <= 4.3e-8 at these points, 1e-7 bounds it)."""
    got = float(generalised_overstretch_integral(v, [lam], p)[0, 0])
    np.testing.assert_allclose(got, _F_quad(v, lam, p), rtol=0, atol=1e-7)


@pytest.mark.parametrize(
    ("v", "D", "p"),
    [(0.2, 0.03, 1.5), (0.14, 0.3, 3.0), (0.5, 0.05, 1.5), (0.2, 0.005, 1.0), (0.5, 0.005, 1.0)],
)
def test_lambda_matches_quadrature_root(v, D, p):
    """Lambda against brentq on the quad F_p. F_p errs by <= ~5e-8 (above); at the smallest
    grid D the slope |d/dL (F_p/(vD) - L^p)| can be as small as ~0.1 (p = 1: the length where
    w > L), so Lambda errs by up to ~5e-7 (measured <= 1.5e-7 at v = 0.2, D = 0.005)."""
    lam = float(atlas.lambda_generalised(v, D, p)[0, 0, 0])
    hi = max(1.0, float(atlas.peak_ahead(v)))
    ref = brentq(lambda x: _F_quad(v, x, p) / (v * D) - x**p, 0.3, hi, xtol=1e-13)
    np.testing.assert_allclose(lam, ref, rtol=0, atol=5e-7)


@pytest.mark.parametrize("p", (1.0, 1.5, 3.0))
def test_small_D_brittle_limit(p):
    """D -> 0: Lambda -> 1 at a brittle-admissible speed (v = 0.5) like
    ((p+1) |w'(0)| v D)^(1/(p+1)) (integrate (eps + w'(0) eta)^p next to the tip), and
    Lambda -> peak_ahead at v = 0.2; the mask is the brittle one at D = 1e-9."""
    v = 0.5
    slope = float(atlas.tip_slope(v))
    # F_p = v D Lambda^p must stay well above the rule's O(h^3) residual error (~1e-9)
    D = np.array([1e-5, 1e-6])
    lam = atlas.lambda_generalised(v, D, p)[0, :, 0]
    eps = 1.0 - lam
    law = ((p + 1) * abs(slope) * v * D) ** (1.0 / (p + 1))
    # the next term of the expansion is relative O(eps) (curvature of w at the tip; eps <= 0.04)
    np.testing.assert_allclose(eps / law, 1.0, rtol=0, atol=3 * eps.max())
    peak = float(atlas.peak_ahead(0.2))
    lam02 = float(atlas.lambda_generalised(0.2, 1e-12, p)[0, 0, 0])
    # near a smooth maximum F_p ~ c (peak - L)^(p + 1/2): peak - L ~ (v D/c)^(1/(p+1/2))
    assert lam02 <= peak + 1e-12
    assert peak - lam02 < 0.02
    ok = generalised_tuler_butcher_from_samples(ahead_samples(0.2), [1e-9], [p])[1]
    assert not ok[0, 0]
    ok = generalised_tuler_butcher_from_samples(ahead_samples(0.5), [1e-9], [p])[1]
    assert ok[0, 0]


@pytest.mark.parametrize("v", (0.14, 0.2))
def test_admissible_set_is_D_star_to_D_upper(v):
    """Lambda(D*) = 1 for every p, admitted just above D*, and the root (and admission) is
    lost at D**: the admissible set is D* <= D < D** (D** ~ 17-2200 here)."""
    d_star = atlas.D_star_generalised(v, P_GRID)[0]
    d_upper = atlas.D_upper_generalised(v, P_GRID)[0]
    assert np.all((d_star > 0) & (d_star < 1) & (d_upper > 10) & np.isfinite(d_upper))
    for j, p in enumerate(P_GRID):
        # at p != 2 the crossing-corrected rule jumps by O(h^(p+1)) (<= ~5e-8 at p = 1.5)
        # where the level passes a sample value, so F_p/(v D) - Lambda^p is monotone only
        # up to that: Lambda(D*) = 1 within 1e-7 (|g'| >~ 0.5 here), and the D margins around
        # D* are 1e-4 relative (Lambda moves by ~1e-4 D* v/|g'|, well above the 1e-7)
        rel = 1e-6 if p == 2.0 else 1e-4
        D = np.array(
            [
                d_star[j] * (1 - rel),
                d_star[j] * (1 + rel),
                d_upper[j] * (1 - 1e-6),
                d_upper[j] * (1 + 1e-6),
            ]
        )
        lam, ok, _, _ = generalised_tuler_butcher_from_samples(ahead_samples(v), D, [p])
        assert ok[:, 0].tolist() == [False, True, True, False]
        np.testing.assert_allclose(
            atlas.lambda_generalised(v, d_star[j], p)[0, 0, 0],
            1.0,
            rtol=0,
            atol=1e-9 if p == 2.0 else 1e-7,
        )
        assert np.isnan(lam[3, 0])


def test_D_star_decreases_with_p_where_overshoot_is_small():
    """For an overshoot w - 1 < 1, (w - 1)^p decreases with p, so D*(v; p) = F_p(1)/v does:
    at v = 0.2 (peak 1.057)."""
    d = atlas.D_star_generalised(0.2, P_GRID)[0]
    assert np.all(np.diff(d) < 0)


def test_criterion_interface():
    """Registered, shapes as declared, bad p refused naming p."""
    crit = get_criterion("generalised_tuler_butcher")
    assert crit is GENERALISED_TULER_BUTCHER and crit.ratio_may_be_nan
    grid = crit.validate_grid({"D": [0.01, 0.1], "p": [1, 2, 3]})
    ev = crit.evaluate(ahead_samples(0.3), grid)
    assert ev.ratio.shape == ev.admissible.shape == ev.extras["Lambda_root_exists"].shape == (2, 3)
    assert ev.extras["D_star"].shape == ev.extras["D_upper"].shape == (3,)
    with pytest.raises(ValueError, match=r"\bp\b"):
        crit.validate_grid({"D": [0.1], "p": [0.5]})
    with pytest.raises(ValueError, match=r"\bp\b"):
        atlas.lambda_generalised(0.3, 0.1, 0.9)
    with pytest.raises(ValueError, match=r"\bD\b"):
        atlas.lambda_generalised(0.3, -0.1, 2.0)


@pytest.mark.parametrize("v", (0.05, 0.2, 0.26, 0.3, 0.6))
def test_brittle_limit_through_the_interface(v):
    """D -> 0 (the declared brittle_limit, any p): the brittle mask at every p of the default
    grid, away from the threshold 0.2741."""
    crit = GENERALISED_TULER_BUTCHER
    assert crit.brittle_limit == {"D": 0.0}
    ev = crit.evaluate(ahead_samples(v), crit.validate_grid({"D": [1e-9], "p": P_GRID}))
    np.testing.assert_array_equal(ev.admissible[0], bool(atlas.brittle_admissible(v)))


# --- other lattices (every public function takes lattice=) ---------------------------------------
def test_public_functions_take_the_lattice():
    """chain(0.2, 0.7): at p = 2 Lambda, D*, D** and F_p equal the Tuler-Butcher module's on
    the same lattice bit for bit (the same rule and solver); F_1 against an independent quad
    of (w - Lambda)_+ on the lattice's profile (the trapezoid with crossing correction:
    O(h^3 w'') ~ 1e-8, tolerance 1e-6); lattice=None is Slepyan's chain bit for bit."""
    from scipy.integrate import quad

    from atlas.criteria.generalised_tuler_butcher import (
        D_star_generalised,
        D_upper_generalised,
        generalised_overstretch_integral,
        lambda_generalised,
    )
    from atlas.criteria.tuler_butcher import D_star, D_upper, lambda_, overstretch_integral
    from atlas.lattices.chain import chain
    from atlas.solver.wiener_hopf import steady_state

    lat = chain(0.2, 0.7)
    v, D = np.array([0.3, 0.6]), np.array([0.05, 0.2])
    assert np.array_equal(
        lambda_generalised(v, D, 2.0, lattice=lat)[:, :, 0],
        lambda_(v, D, lattice=lat),
        equal_nan=True,
    )
    assert np.array_equal(D_star_generalised(v, 2.0, lattice=lat)[:, 0], D_star(v, lattice=lat))
    assert np.array_equal(D_upper_generalised(v, 2.0, lattice=lat)[:, 0], D_upper(v, lattice=lat))
    assert np.array_equal(
        generalised_overstretch_integral(v, [0.5, 0.9], 2.0, lattice=lat),
        overstretch_integral(v, [0.5, 0.9], lattice=lat),
    )
    s = steady_state(0.6, lattice=lat)
    lam = 0.5
    exact, _ = quad(
        lambda x: max(float(s.w(np.array([x]))[0]) - lam, 0.0), 0.0, 40.0, limit=400, epsabs=1e-11
    )
    got = generalised_overstretch_integral(0.6, [lam], 1.0, lattice=lat)[0, 0]
    assert abs(got - exact) < 1e-6
    assert np.array_equal(
        lambda_generalised(v, D, [1.0, 3.0], lattice=None),
        lambda_generalised(v, D, [1.0, 3.0]),
        equal_nan=True,
    )


@pytest.mark.parametrize("v", (0.14, 0.5))
@pytest.mark.parametrize("p", (1.0, 1.5, 2.5, 3.0))
def test_compiled_rule_equals_the_numpy_rule(v, p):
    """The compiled F_p (``_overstretch``, the production rule) is the oracle's ``F_p``
    direct-sum branch summed in sample order instead of by a matrix product: the same terms,
    so they agree to rounding (1e-13 relative: a few hundred terms of size <= 1), at levels
    crossing many cells and on both sides of the tip value w(0) = 1, orders p and p - 1."""
    from atlas.criteria.generalised_tuler_butcher import _overstretch

    s = ahead_samples(v)
    t, cells = sorted_samples(s), cells_of(s)
    lam = np.linspace(max(t.lam_min, 0.0) + 1e-3, 1.2, 61)
    for q in (p, p - 1.0):
        want = F_p(t, lam, p, order=q, cells=cells)
        got = np.array(
            [
                _overstretch(
                    t.w_desc,
                    np.diff(t.c),
                    cells.top,
                    cells.rise,
                    t.step,
                    cells.tip_rise / t.step,
                    t.lam_min,
                    x,
                    q,
                )
                for x in lam
            ]
        )
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-15)

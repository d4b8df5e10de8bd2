"""Tuler-Butcher criterion (atlas.criteria.tuler_butcher): Lambda (eq:tbcr, eq:lambda), D*.

Units: k = M = 1, spacing 1, v_c = 1; D in 1/v_c; Lambda = u_s/u0 dimensionless;
F(Lambda) = int_0^inf (w - Lambda)_+^2 d eta in lattice spacings.

Independent references used here:
- scipy quad of (w - Lambda)_+^2 with w from the Wiener-Hopf solution, between crossings found
  by brentq (never the stored samples), and brentq on that for the root Lambda;
- the small-D expansion at brittle-admissible speeds (w = 1 + s eta + a eta^2/2 near the tip,
  s = w'(0) < 0, a = w''(0+) from eq:orig): 1 - Lambda = eps with
  eps / (3|s| v D)^(1/3) = 1 - eps (2/3 + a/(12 s^2)) + O(eps^2);
- the paper's claims, section "Results", subsection "Tuler-Butcher criterion", and
  "Discussion and conclusions".
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.optimize import brentq

import atlas
from atlas.criteria import D_star, lambda_, overstretch_integral, tuler_butcher_table
from atlas.solver.wiener_hopf import steady_state
from atlas.steady.samples import ahead_samples


def _F_quad(v, lam, top=60.0):
    """int_0^top (w - lam)_+^2 by quad on the exact profile, split at the crossings w = lam."""
    s = steady_state(v)

    def g(e):
        return float(s.w(np.array([e]))[0]) - lam

    x = np.linspace(0.0, top, int(top * 256) + 1)
    w = s.w(x)
    idx = np.flatnonzero(np.diff(np.sign(w - lam)) != 0)
    edges = [0.0] + [brentq(g, x[i], x[i + 1], xtol=1e-15) for i in idx] + [top]
    total = 0.0
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        if b > a and g(0.5 * (a + b)) > 0:
            total += quad(lambda e: g(e) ** 2, a, b, epsabs=1e-16, epsrel=1e-12, limit=200)[0]
    return total


def _lambda_quad(v, D, top=60.0):
    """The root of F/(vD) = Lambda^2 with F by _F_quad (F decreasing, Lambda^2 increasing)."""
    hi = max(1.0, float(atlas.peak_ahead(v)))
    return brentq(lambda lam: _F_quad(v, lam, top) / (v * D) - lam * lam, 0.5, hi, xtol=1e-13)


# ---------------------------------------------------------------------------------------------
# the overstretch integral F and the root
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("v", "lam"), [(0.14, 1.0), (0.14, 0.5), (0.2, 1.0), (0.2, 0.9), (0.3, 0.9), (0.5, 0.8)]
)
def test_overstretch_integral_direct_quadrature(v, lam):
    """overstretch_integral (trapezoid on samples at 1/256 to eta = 60, end correction) vs quad."""
    got = float(overstretch_integral(v, [lam])[0, 0])
    # the trapezoid's error is O(step^3 w'^2) per crossing (~1e-8, tuler_butcher docstring);
    # measured <= 1.6e-8 at these points. 1e-7 is the brief's bound, still 100x below the
    # issue's 1e-6 accuracy target for Lambda's inputs
    np.testing.assert_allclose(got, _F_quad(v, lam), rtol=0, atol=1e-7)


@pytest.mark.parametrize(("v", "D"), [(0.14, 0.3), (0.2, 0.03), (0.5, 0.005)])
def test_lambda_matches_quadrature_root(v, D):
    """Lambda at pipeline D values (0.005..1) against the root found with quad + brentq."""
    # the issue asks 1e-6 absolute; the quadrature root is accurate to ~1e-12
    np.testing.assert_allclose(lambda_(v, D), _lambda_quad(v, D), rtol=0, atol=1e-6)


@pytest.mark.xfail(
    strict=True,
    reason="Lambda from samples at step 1/256 loses the 1e-6 accuracy for small D: the "
    "trapezoid's kink error O(step^3 w'^2) ~ 1e-8 is comparable to F = v D Lambda^2 once "
    "D < ~1e-5 (measured: error 5e-6 at D = 1e-6, 9e-5 at 1e-8, 7e-4 at 1e-10, v = 0.5)",
)
def test_lambda_small_D_accuracy():
    """The issue's accuracy 1e-6 "independent of any storage grid", at D = 1e-8 (outside the
    pipeline's D grid 0.005..1, but lambda_ accepts any D > 0)."""
    np.testing.assert_allclose(lambda_(0.5, 1e-8), _lambda_quad(0.5, 1e-8, 10.0), atol=1e-6)


@pytest.mark.parametrize("v", (0.05, 0.14, 0.2, 0.3, 0.6, 0.95))
@pytest.mark.parametrize("D", (0.005, 0.03, 0.3, 1.0))
def test_root_solves_the_defining_equation(v, D):
    """F(Lambda)/(v D) = Lambda^2 at the returned root (eq:tbcr)."""
    lam = float(lambda_(v, D))
    F = float(overstretch_integral(v, [lam])[0, 0])
    # 60 bisection halvings leave the root to ~1e-16 of the bracket; F is piecewise quadratic
    # and continuous in Lambda, so the residual is rounding-level: 1e-9 relative is safe
    np.testing.assert_allclose(F / (v * D), lam * lam, rtol=1e-9)


@pytest.mark.parametrize("v", (0.14, 0.2, 0.5))
def test_uniqueness_F_decreasing_rhs_increasing(v):
    """F is nonincreasing and Lambda^2 increasing: F/(vD) - Lambda^2 changes sign once."""
    s = ahead_samples(v)
    lo = s.far_sup + 1e-6 if s.wave_k.size else 1e-3
    lam = np.linspace(lo, max(1.0, float(atlas.peak_ahead(v))) + 0.01, 4000)
    F = overstretch_integral(v, lam)[0]
    assert np.all(np.diff(F) <= 0.0)
    for D in (0.005, 0.03, 1.0):
        g = F / (v * D) - lam**2
        assert np.all(np.diff(g) < 0.0)
        assert np.count_nonzero(np.diff(np.sign(g))) == 1


# ---------------------------------------------------------------------------------------------
# limits
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("v", (0.05, 0.14, 0.2))
def test_small_D_gives_peak_ahead_when_brittle_inadmissible(v):
    """D -> 0: Lambda -> max(1, sup_{eta>0} w) = peak_ahead (brittle limit, paper
    introduction: D = 0 retrieves ideal brittleness)."""
    peak = float(atlas.peak_ahead(v))
    lam = lambda_(v, np.array([1e-5, 1e-7, 1e-9]))
    # F(peak) = 0 so the root is below the peak, and approaches it: near a smooth maximum
    # F ~ c (peak - Lambda)^(5/2), so peak - Lambda ~ (v D / c)^(2/5): 3e-4 at D = 1e-9 here
    assert np.all(lam <= peak + 1e-9)
    assert np.all(np.diff(peak - lam) < 0)
    np.testing.assert_allclose(lam[-1], peak, rtol=0, atol=1e-3)


@pytest.mark.parametrize("v", (0.5, 0.9))
def test_small_D_law_cube_root_at_brittle_admissible_speeds(v):
    """Lambda(v, D) -> 1 like D^(1/3): 1 - Lambda = (3 |s| v D)^(1/3) (1 - eps c1 + O(eps^2)).

    (Integrate (eps + s eta + a eta^2/2)^2 over the region next to the tip where w > Lambda.)
    """
    s = steady_state(v)
    slope = s.tip_slope
    a = (float(s.w(np.array([1.0]))[0]) + float(s.w(np.array([-1.0]))[0]) - 3.0) / v**2
    assert slope < 0
    for D in (1e-5, 3e-6):
        eps = 1.0 - float(lambda_(v, D))
        ratio = eps / np.cbrt(3.0 * abs(slope) * v * D)
        predicted = 1.0 - eps * (2.0 / 3.0 + a / (12.0 * slope**2))
        # the neglected O(eps^2) term has a coefficient below 0.6 at these speeds (measured);
        # 2 eps^2 (<= 2.3e-3) bounds it, while the law's prefactor is tested to ~eps^2, and a
        # wrong exponent (say D^(1/2)) would miss by a factor (3|s|vD)^(1/6) ~ 0.1
        np.testing.assert_allclose(ratio, predicted, rtol=0, atol=2.0 * eps**2)


@pytest.mark.parametrize("v", (0.05, 0.14, 0.2, 0.25))
def test_lambda_at_D_star_is_one(v):
    """D*(v) = J(v)/v is exactly the D with Lambda = 1 (u0 = u_s)."""
    d = float(D_star(v))
    assert 0.0 < d < 1.0
    # bisection to rounding; D* and Lambda use the same F, so 1e-9 is generous
    np.testing.assert_allclose(lambda_(v, d), 1.0, rtol=0, atol=1e-9)
    assert not atlas.tuler_butcher_admissible(v, d * (1 - 1e-6))
    assert atlas.tuler_butcher_admissible(v, d * (1 + 1e-6))


def test_D_star_zero_at_brittle_admissible_speeds():
    """physics.md: brittle-admissible speeds have J = 0, so every D > 0 admits them."""
    v = np.array([0.28, 0.4, 0.7, 0.95])
    assert np.all(atlas.brittle_admissible(v))
    np.testing.assert_array_equal(D_star(v), 0.0)


# ---------------------------------------------------------------------------------------------
# divergence: waves ahead
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("v", (0.05, 0.14, 0.2))
def test_divergence_below_far_field_sup(v):
    """Lambda below the sup of the waves ahead: the damage integral diverges (infinite damage
    ahead), so no root there; for D >= D** no root at all: Lambda NaN, non-admissible."""
    s = ahead_samples(v)
    far = s.far_sup
    assert 0.1 < far < 1.0
    # the divergence is real, not an artefact of the samples: on the exact profile (fine
    # trapezoid on steady_state(v).w, no stored samples) the integrand has a positive mean far
    # ahead, so the integrals over [20, 40] and [40, 60] are of the same size (equal for one
    # wave; three beating waves at v = 0.05 make them differ by up to a factor ~2: measured
    # 1.2e-3 and 2.0e-3 there, 0.0149 / 0.0147 at 0.14, 0.0389 / 0.0392 at 0.2)
    lam = 0.5 * far
    x = np.linspace(20.0, 60.0, 40 * 128 + 1)
    f = np.maximum(steady_state(v).w(x) - lam, 0.0) ** 2
    F1 = np.trapezoid(f[: 20 * 128 + 1], x[: 20 * 128 + 1])
    F2 = np.trapezoid(f[20 * 128 :], x[20 * 128 :])
    assert F1 > 5e-4 and F2 > 5e-4
    assert 0.33 < F2 / F1 < 3.0  # same growth rate: F grows ~ linearly with the extent
    assert np.isinf(overstretch_integral(v, [lam])[0, 0])
    D = np.geomspace(0.005, 1e6, 40)
    L, A = tuler_butcher_table(v, D)
    # a root above the far sup exists exactly for D < D**(v) = F(A+)/(v A^2); beyond it
    # Lambda is NaN (no steady state: every bond ahead gathers damage without end), rejected
    d_upper = float(atlas.D_upper(v))
    has_root = D < d_upper
    assert has_root[0] and not has_root[-1]
    np.testing.assert_array_equal(np.isfinite(L[0]), has_root)
    assert np.all(L[0][has_root] > far)
    assert not A[0][~has_root].any()


@pytest.mark.parametrize("v", (0.05, 0.14, 0.2, 0.23))
def test_D_upper_bounds_the_admissible_set(v):
    """The admissible set is D* <= D < D** (science notes 6-7 once said D >= D*, growing without
    end): Lambda(D) decreases to the far sup A as D -> D**, and F(Lambda)/(v D) = Lambda^2
    still holds just below D**."""
    d_star, d_upper = float(D_star(v)), float(atlas.D_upper(v))
    assert d_star < 1.0 < 10.0 < d_upper < np.inf
    D = np.array([0.5 * (d_star + d_upper), d_upper * (1 - 1e-6), d_upper * (1 + 1e-6)])
    L, A = tuler_butcher_table(v, D)
    assert A[0].tolist() == [True, True, False]
    assert np.isnan(L[0, 2])
    far = ahead_samples(v).far_sup
    # Lambda(D** (1 - 1e-6)) - A: F(L) - F(A+) ~ -F'(A) (L - A) with F' = -2 int (w - A)_+ of
    # order 1, against v D (L^2 - A^2) ~ 2 v D** A (L - A): L - A ~ 1e-6 F(A+)/(...) << 1e-3
    assert far < L[0, 1] < far + 1e-3
    F = float(overstretch_integral(v, [L[0, 1]])[0, 0])
    np.testing.assert_allclose(F / (v * D[1]), L[0, 1] ** 2, rtol=1e-9)


def test_D_upper_infinite_without_waves_ahead():
    """Above v = 0.24441 no undamped wave runs ahead: F(0+) is finite, the root exists for
    every D, D** = +inf and Lambda is never NaN."""
    v = np.array([0.25, 0.3, 0.6])
    assert np.all(np.isinf(atlas.D_upper(v)))
    assert np.all(np.isfinite(lambda_(v, [1e-3, 1.0, 1e6])))


# ---------------------------------------------------------------------------------------------
# the paper's claims
# ---------------------------------------------------------------------------------------------
def test_paper_D003_v014_opening_below_us_rejected():
    """Fig. tbdipara: "at D = 0.03 [...] The result for v = 0.14 v_c shows how u0 < u_s means
    that the chain detaches ahead of eta = 0 making that crack speed non-admissible"."""
    lam = float(lambda_(0.14, 0.03))
    # Lambda = 1.083, a margin of 0.08 over 1 >> the 1e-6 accuracy
    assert lam > 1.05
    assert not atlas.tuler_butcher_admissible(0.14, 0.03)
    np.testing.assert_allclose(atlas.tuler_butcher_opening(0.14, 0.03), 1.0 / lam, rtol=1e-14)


def test_paper_threshold_is_near_013_not_unity():
    """Results says every subsonic speed is obtained "for D close to unity"; the conclusions
    say "if D >~ 0.13". The largest D* on the default grid is 0.1170 at v = 0.129, and
    0.11711 at v = 0.12941 off the grid (docs/criteria_findings.md, 961-speed scan and
    refinement): here its neighbourhood only."""
    v = np.array([0.129, 0.1294, 0.130])
    d = D_star(v)
    # 0.116 < D* < 0.118 with D* accurate to ~1e-7 (F(1) to 1.6e-8, divided by v)
    assert np.all((0.116 < d) & (d < 0.118))
    # D = 0.11 still rejects those speeds; D = 0.13 (the conclusions' value) admits them
    assert not atlas.tuler_butcher_admissible(v, 0.11).any()
    assert atlas.tuler_butcher_admissible(v, 0.13).all()


# ---------------------------------------------------------------------------------------------
# forces, properties, bad input
# ---------------------------------------------------------------------------------------------
def test_force_is_phi_over_lambda():
    """eq:TBforce: F/(k u_s) = Phi(v)/Lambda(v, D), for each load case of the core."""
    v = np.array([0.2, 0.5])
    D = np.array([0.01, 0.1])
    for load in atlas.LOAD_CASES:
        expected = atlas.force_ratio(v, load)[:, None] / lambda_(v, D)
        np.testing.assert_allclose(atlas.tuler_butcher_force(v, D, load), expected, rtol=1e-14)


@settings(max_examples=20, deadline=None)
@given(v=st.sampled_from((0.05, 0.14, 0.2, 0.3, 0.6)), D=st.floats(0.005, 1.0))
def test_lambda_bounded(v, D):
    """0 < Lambda < 2 for D in [0.005, 1]; in fact far-sup <= Lambda <= max(1, peak_ahead)."""
    lam = float(lambda_(v, D))
    assert 0.0 < lam < 2.0
    # F(max(1, peak)) = 0 < v D max(1, peak)^2: the root lies below max(1, peak)
    assert lam <= max(1.0, float(atlas.peak_ahead(v))) + 1e-12


@pytest.mark.parametrize("bad", (0.0, -0.1, np.nan, np.inf))
def test_bad_D_raises(bad):
    for fn in (
        lambda_,
        atlas.tuler_butcher_admissible,
        atlas.tuler_butcher_force,
        atlas.tuler_butcher_opening,
    ):
        with pytest.raises(ValueError, match=r"\bD\b"):
            fn(0.3, [0.1, bad])


@pytest.mark.parametrize("bad", (0.0, 1.0, np.nan))
def test_bad_speed_raises(bad):
    with pytest.raises(ValueError, match=r"\bv\b"):
        D_star(bad)
    with pytest.raises(ValueError, match=r"\bv\b"):
        lambda_(bad, 0.1)


def _solve_numpy(t, D):
    """The former vectorised NumPy bisection of ``_solve`` (the compiled one's reference)."""
    from atlas.criteria.tuler_butcher import _F

    lo = np.full(D.size, t.lam_min)
    hi = np.full(D.size, max(float(t.w_desc[0]), 1.0) + 1e-12)
    vD = t.v * D
    has_root = _F(t, lo + 1e-15) / vD - (lo + 1e-15) ** 2 > 0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        g = _F(t, mid) / vD - mid * mid
        lo = np.where(g > 0, mid, lo)
        hi = np.where(g > 0, hi, mid)
    return np.where(has_root, 0.5 * (lo + hi), np.nan), has_root


@pytest.mark.parametrize("v", [0.05, 0.14, 0.5, 0.9])
def test_compiled_bisection_equals_the_numpy_loop(v):
    # same operations in the same order (the binary search is searchsorted's rule, ties
    # included): the same numbers bit for bit, no tolerance; speeds with waves ahead (a far-
    # field floor, D beyond D** without a root) and without, D from 1e-4 to 10
    from atlas.criteria.tuler_butcher import _solve, sorted_samples

    t = sorted_samples(ahead_samples(v))
    D = np.geomspace(1e-4, 10.0, 97)
    lam, ok = _solve(t, D)
    want_lam, want_ok = _solve_numpy(t, D)
    np.testing.assert_array_equal(ok, want_ok)
    np.testing.assert_array_equal(lam, want_lam)
    # F at Lambda exactly on sample values (ties): the search counts only w > Lambda
    from atlas.criteria.tuler_butcher import _F, _F_one

    lam_at = np.concatenate([t.w_desc[:: max(1, t.w_desc.size // 50)], [t.lam_min, 2.0]])
    got = [_F_one(t.w_desc, t.c, t.s1, t.s2, t.w0, t.dw0, t.lam_min, t.step, x) for x in lam_at]
    np.testing.assert_array_equal(got, _F(t, lam_at))

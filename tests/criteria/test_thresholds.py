"""Exact thresholds from the samples: tau*(v), v_min(tau) (atlas.criteria.incubation) and D*(v),
D**(v) (atlas.criteria.generalised_tuler_butcher).

Units: tau, D in 1/v_c; v in v_c; lengths in lattice spacings.

Independent references used here:
- the admissibility indicator itself on both sides of each threshold;
- the closed-form-W window margin of tests/criteria/test_incubation.py (never the samples);
- samples at the pipeline's extent (40) against the API's (60): cube and API must agree;
- scipy quad of (w - A)_+^2 on the exact profile for D** = F(A+)/(v A^2).
"""

from __future__ import annotations

import numpy as np
import pytest

import atlas
from atlas.criteria.generalised_tuler_butcher import (
    D_star_from_samples,
    D_star_generalised,
    D_upper_from_samples,
    D_upper_generalised,
)
from atlas.criteria.incubation import (
    INCUBATION,
    incubation_from_samples,
    tau_max_from_samples,
    tau_star_from_samples,
    v_min_from_tau_star,
)
from atlas.criteria.tuler_butcher import TULER_BUTCHER
from atlas.solver.wiener_hopf import steady_state
from atlas.steady.samples import ahead_samples, samples_from_state
from tests.criteria.test_incubation import _exact_window_excess
from tests.criteria.test_tuler_butcher import _F_quad


def _cube_samples(v):
    """Samples as the profiles stage stores them: step 1/256 to eta = 40."""
    return samples_from_state(steady_state(v), 1.0 / 256.0, 40.0)


# ---------------------------------------------------------------------------------------------
# tau*
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("v", (0.05, 0.14, 0.2, 0.26))
def test_tau_star_is_the_edge_of_the_indicator(v):
    """Rejected just below tau*, admitted at and just above (relative 1e-8: the
    multisection stops at 1e-10 relative), and the closed-form-W margin changes sign across
    tau* (at +-1e-3 relative, where it is > 1e-6 in size, above its 1/512-grid error)."""
    s = ahead_samples(v)
    t = tau_star_from_samples(s)
    assert 0 < t < np.inf
    _, ok = incubation_from_samples(s, np.array([t * (1 - 1e-8), t, t * (1 + 1e-8)]))
    assert ok.tolist() == [False, True, True]
    assert _exact_window_excess(v, t * (1 - 1e-3)) > 0
    assert _exact_window_excess(v, t * (1 + 1e-3)) < 0


def test_tau_star_values_and_no_hidden_cap():
    """tau*(0.2) = 2.19594 (docs/science.md note 5) and tau*(0.05) = 17.436, which the old hidden
    tau_max = 10 reported as inf; an explicit tau_max below tau* gives inf, above the samples'
    range a ValueError naming tau_max."""
    np.testing.assert_allclose(atlas.tau_star(0.2), 2.19594, rtol=0, atol=5e-6)
    t05 = float(atlas.tau_star(0.05))
    np.testing.assert_allclose(t05, 17.436, rtol=0, atol=1e-3)
    assert np.isinf(atlas.tau_star(0.05, tau_max=10.0))
    assert float(atlas.tau_star(0.05, tau_max=20.0)) == t05
    assert atlas.tau_star(0.3) == 0.0  # brittle-admissible
    top = tau_max_from_samples(ahead_samples(0.05))  # (60 - 10)/0.05 = 1000
    np.testing.assert_allclose(top, 1000.0, rtol=1e-12)
    for bad in (top * 1.01, 0.0, -1.0, np.nan):
        with pytest.raises(ValueError, match="tau_max"):
            atlas.tau_star(0.05, tau_max=bad)


@pytest.mark.parametrize("v", (0.05, 0.14, 0.2, 0.26, 0.3))
def test_api_and_cube_agree(v):
    """The cube's tau_star (IncubationTime extra, samples to eta = 40) and atlas.tau_star
    (samples to 60) within 1e-6: the same scan points and multisection, on samples that agree
    at the same eta (their far-field remainder bounds differ, which tau* never reaches)."""
    ev = INCUBATION.evaluate(_cube_samples(v), {"tau": np.array([1.0, 5.0])})
    np.testing.assert_allclose(ev.extras["tau_star"], atlas.tau_star(v), rtol=0, atol=1e-6)
    tb = TULER_BUTCHER.evaluate(_cube_samples(v), {"D": np.array([0.1])})
    np.testing.assert_allclose(tb.extras["D_star"], atlas.D_star(v), rtol=0, atol=1e-6)
    # D** depends on the far field: F(A+) sums (w - A)_+^2 where the decaying non-wave
    # remainder still lifts w above A, which at v = 0.05 reaches beyond eta = 40 (remainder
    # 1.7e-4 at eta = 20): measured 1.1e-4 relative between extents 40 and 60 there, 8.7e-5
    # at 0.08, 6.8e-6 at 0.14, 0 at 0.1, 0.2, 0.23. So the cube's D** is good to ~1e-4.
    np.testing.assert_allclose(tb.extras["D_upper"], atlas.D_upper(v), rtol=2e-4)


@pytest.mark.parametrize("v", (0.1, 0.2, 0.24))
def test_no_large_tau_effect_for_incubation(v):
    """IT has no analogue of TB's D**: every tau from tau* to the samples' limit admits v
    (400 points up to v tau = 50). The reason: Psi ~ W(L)/L while a wave's window mean is
    <= 2A/(k L), and W(L) >= 1.1 > 10 sum 2A/k (<= 0.10 for every speed with waves)."""
    s = ahead_samples(v)
    t = tau_star_from_samples(s)
    taus = np.linspace(t * (1 + 1e-6), tau_max_from_samples(s), 400)
    _, ok = incubation_from_samples(s, taus)
    assert ok.all(), f"rejected at tau = {taus[~ok][:3]}"
    L = np.linspace(5.0, 50.0, 500)
    assert np.min(s.W_at(L)) > 10.0 * np.sum(2.0 * s.wave_amp / s.wave_k)


# ---------------------------------------------------------------------------------------------
# D*, D**
# ---------------------------------------------------------------------------------------------
def test_D_thresholds_one_code_path():
    """The *_from_samples thresholds equal the public functions and the criteria's extras (same
    code)."""
    for v in (0.14, 0.23):
        s = ahead_samples(v)
        assert D_star_from_samples(s) == float(atlas.D_star(v))
        assert D_upper_from_samples(s) == float(atlas.D_upper(v))
        assert D_star_from_samples(s, 1.5) == D_star_generalised(v, 1.5)[0, 0]
        assert D_upper_from_samples(s, 3.0) == D_upper_generalised(v, 3.0)[0, 0]
    assert np.isinf(atlas.D_upper(0.3))  # no waves ahead above 0.24441


def test_D_upper_against_quadrature():
    """D**(0.23) = F(A+)/(v A^2) with F by quad on the exact profile (to eta = 60): within
    1e-4 relative (F's trapezoid error ~1e-8 per crossing, over the ~15 crossings near the
    crests where w passes A, against F(A+) = 0.39). The issue's "D ~ 18" is this bound: 19.6."""
    v = 0.23
    s = ahead_samples(v)
    A = s.far_sup
    ref = _F_quad(v, A) / (v * A * A)
    np.testing.assert_allclose(atlas.D_upper(v), ref, rtol=1e-4)
    assert 18.0 < ref < 21.0


# ---------------------------------------------------------------------------------------------
# v_min(tau)
# ---------------------------------------------------------------------------------------------
def test_v_min_from_a_tau_star_curve():
    """Smallest grid speed with tau* <= tau, and the bracket width below it."""
    v = np.array([0.1, 0.2, 0.3])
    ts = np.array([np.inf, 3.0, 0.0])
    vmin, width = v_min_from_tau_star(v, ts, [1.0, 3.0, 5.0, 0.0])
    np.testing.assert_allclose(vmin, [0.3, 0.2, 0.2, 0.3])
    np.testing.assert_allclose(width, [0.1, 0.1, 0.1, 0.1])
    vmin, width = v_min_from_tau_star(v, np.array([np.inf, np.inf, np.inf]), [1.0])
    assert np.isinf(vmin[0]) and width[0] == 0.0
    with pytest.raises(ValueError, match="increasing"):
        v_min_from_tau_star(v[::-1], ts, [1.0])
    with pytest.raises(ValueError, match="tau_star"):
        v_min_from_tau_star(v, ts[:2], [1.0])


def test_v_min_incubation_exact_refinement():
    """tau = 2: the grid answer (step 0.005) is 0.225; the exact edge 0.22398 lies in
    (0.22, 0.225] and is the boundary of tau*(v) <= 2 to the bisection's 1e-6."""
    grid = np.array([0.215, 0.22, 0.225, 0.23])
    coarse = float(atlas.v_min_incubation(2.0, v=grid))
    exact = float(atlas.v_min_incubation(2.0, v=grid, exact=True, tol=1e-6))
    assert coarse == 0.225
    assert 0.22 < exact <= 0.225
    np.testing.assert_allclose(exact, 0.223984, rtol=0, atol=2e-6)
    assert atlas.tau_star(exact) <= 2.0 < atlas.tau_star(exact - 2e-6)
    with pytest.raises(ValueError, match="tau"):
        atlas.v_min_incubation(-1.0)


def test_bad_arguments_name_themselves():
    """Bad tau_max / tol / speed grids: a ValueError naming the argument, never a hang."""
    s = ahead_samples(0.2)
    for bad in ("x", [1.0, 2.0], 0.0, np.inf):
        with pytest.raises(ValueError, match="tau_max"):
            tau_star_from_samples(s, bad)
    for tol in (0.0, -1e-6, 1.0, np.nan):
        with pytest.raises(ValueError, match="tol"):
            tau_star_from_samples(s, tol=tol)
    with pytest.raises(ValueError, match=r"\bv\b"):
        atlas.v_min_incubation(2.0, v=[0.2, 0.1])
    with pytest.raises(ValueError, match="tol"):
        atlas.v_min_incubation(2.0, v=[0.2, 0.25], exact=True, tol=0.0)

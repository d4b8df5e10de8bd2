"""The paper's statements on the brittle profile (section "Ideally brittle links") and bad input.

Units: eta in lattice spacings, v in units of v_c, w = u/u0 dimensionless.
"""

from __future__ import annotations

import numpy as np
import pytest

import atlas


def test_paper_brittle_examples():
    # paper: "the speed 0.2 v_c does not fulfill such requirement ... 0.3 v_c and 0.47 v_c are
    # admissible": w > 1 somewhere ahead at 0.2, w < 1 for all eta > 0 at 0.3 and 0.47
    assert atlas.peak_ahead(0.2) > 1.0
    assert not atlas.brittle_admissible(0.2)
    for v in (0.3, 0.47):
        assert atlas.brittle_admissible(v)
        assert atlas.peak_ahead(v) < 1.0
        eta = np.linspace(1e-3, 60.0, 60001)
        assert np.max(atlas.profile(v, eta)) < 1.0  # directly on a grid, independent of peak_ahead
    # and at 0.2 the exceedance is visible on a plain grid too
    assert np.max(atlas.profile(0.2, np.linspace(1e-3, 60.0, 60001))) > 1.0


def test_brittle_threshold_two_ways():
    # paper: "the minimum velocity of the crack corresponds to about 0.27 v_c"; measured
    # 0.274137 by both the tip-slope sign change and the peak-ahead crossing
    a = atlas.brittle_threshold(method="tip_slope")
    b = atlas.brittle_threshold(method="peak")
    # both are brentq roots to xtol 1e-10 of functions accurate to ~1e-8 with slopes O(1):
    # 1e-6 is the agreement target
    assert abs(a - b) < 1e-6
    assert 0.26 < a < 0.28  # "about 0.27"
    np.testing.assert_allclose(a, 0.274137, atol=2e-6)  # the lead's measurement, 6 digits
    assert atlas.tip_slope(a - 1e-3) > 0 > atlas.tip_slope(a + 1e-3)


@pytest.mark.parametrize("v", [0.05, 0.2, 0.274, 0.38, 0.6, 0.9])
def test_shape_invariance_tip_value(v):
    # w = u/u0 is the same for every criterion (paper): w(0) = 1 to the 1e-7 the docstring claims
    np.testing.assert_allclose(atlas.profile(v, 0.0), 1.0, atol=1e-7)


def test_profile_shapes_and_integral():
    eta = np.array([-3.0, 0.0, 0.5, 2.0])
    assert atlas.profile(0.3, eta).shape == (4,)
    assert atlas.profile([0.3, 0.5], eta).shape == (2, 4)
    # W(eta) = int_0^eta w: Simpson on a fine grid; error ~ h^4 w'''' ~ 1e-13, so 1e-9
    x = np.linspace(0.0, 5.0, 4001)
    w = atlas.profile(0.4, x)
    simpson = (x[1] - x[0]) / 3 * (w[0] + w[-1] + 4 * w[1:-1:2].sum() + 2 * w[2:-1:2].sum())
    np.testing.assert_allclose(atlas.profile_integral(0.4, 5.0), simpson, atol=1e-9)


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.0, 1.5, float("nan"), float("inf")])
def test_bad_speed(bad):
    for fn in (
        atlas.energy_ratio,
        atlas.tip_slope,
        atlas.peak_ahead,
        atlas.radiated_waves,
        lambda v: atlas.profile(v, [1.0]),
        lambda v: atlas.force_ratio(v),
    ):
        with pytest.raises(ValueError, match=r"\bv\b.*0\.005 <= v < 0\.9999"):
            fn(bad)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_bad_eta(bad):
    with pytest.raises(ValueError, match="eta.*finite"):
        atlas.profile(0.3, [0.0, bad])
    with pytest.raises(ValueError, match="eta.*finite"):
        atlas.profile_integral(0.3, bad)


def test_bad_load():
    with pytest.raises(ValueError, match="load.*far_field_tension"):
        atlas.force_ratio(0.3, load="nonsense")


def _peak_by_brentq(s) -> float:
    """The former rule, as an oracle: the local maxima of w on the scan grid, best-sampled
    first, each refined by brentq on w' (xtol 1e-13) unless its bound (sample + step |w'|)
    cannot beat the best so far; the far field's supremum included."""
    from scipy.optimize import brentq

    from atlas.steady.profile import LOW_SPEED_SCAN, NEAR_FIELD

    far = float(sum(2.0 * abs(p.residue) for p in s.waves if p.side < 0))
    step = 1.0 / 64.0 if s.v >= LOW_SPEED_SCAN else s.v / 8.0
    x = np.arange(0.0, min(NEAR_FIELD, s.eta0 + (s.reg.shape[1] - 1) * s.deta), step)
    w0, d1 = s.w(x), s.w(x, 1)
    idx = np.flatnonzero((d1[:-1] > 0) & (d1[1:] <= 0))
    sampled = np.maximum(w0[idx], w0[idx + 1])
    bound = sampled + step * np.maximum(np.abs(d1[idx]), np.abs(d1[idx + 1]))
    best = far
    for j in np.argsort(-sampled):
        if bound[j] < best:
            continue
        i = idx[j]
        xm = brentq(lambda t: float(s.w(np.array([t]), 1)[0]), x[i], x[i + 1], xtol=1e-13)
        best = max(best, float(s.w(np.array([xm]))[0]))
    return best


@pytest.mark.parametrize("v", [0.005, 0.03, 0.085, 0.15, 0.267, 0.6, 0.93])
def test_peak_ahead_is_the_largest_refined_maximum(v):
    """The vectorised refinement (Newton on w', bracketed) finds the same largest maximum as
    brentq on each candidate. Tolerance 1e-11 absolute: w itself varies by ~1e-12 from one
    point to the next (the remainder's interpolation), so two roots of w' that agree to 1e-13
    give values that differ by that much; at a maximum the position matters only to second
    order."""
    from atlas.solver.wiener_hopf import steady_state
    from atlas.steady.profile import _peak_ahead_one

    s = steady_state(v)
    assert _peak_ahead_one(s) == pytest.approx(_peak_by_brentq(s), rel=0, abs=1e-11)


@pytest.mark.parametrize("v", [0.02, 0.03, 0.078, 0.085, 0.15, 0.267, 0.6, 0.93])
def test_peak_ahead_from_the_samples_is_the_scanned_one(v):
    """The profiles stage locates the maxima up to the samples' end from the w it stores
    (step 1/256) and scans w' only beyond: the same largest maximum as brentq on each
    candidate, to 1e-11 absolute (the point-to-point noise of w, as above), and so within
    2e-11 of the w' scan from the tip (each route within 1e-11 of the oracle; at v = 0.078
    the two differ by 1.4e-11, the largest difference on the default atlas's 961 speeds).
    The speeds include maxima next to the tip (0.02, 0.03), inside the samples (0.078 to
    0.15) and none at all but the round-off wiggles (0.6, 0.93: the value is that noise)."""
    from atlas.solver.wiener_hopf import steady_state
    from atlas.steady.profile import _peak_ahead_one
    from atlas.steady.samples import samples_from_state

    s = steady_state(v)
    smp = samples_from_state(s, 1.0 / 256.0, 40.0)
    got = _peak_ahead_one(s, smp)
    assert got == pytest.approx(_peak_by_brentq(s), rel=0, abs=1e-11)
    assert got == pytest.approx(_peak_ahead_one(s), rel=0, abs=2e-11)


def test_peak_ahead_from_samples_that_end_before_the_maximum():
    """Samples that stop short of the largest maximum (at v = 0.15 it sits near eta = 0.46):
    the w' scan beyond their end still finds it, to the same 1e-11; samples coarser than the
    scan step (1/32 > 1/64) are not used at all (the same bits as without them)."""
    from atlas.solver.wiener_hopf import steady_state
    from atlas.steady.profile import _peak_ahead_one
    from atlas.steady.samples import samples_from_state

    s = steady_state(0.15)
    short = samples_from_state(s, 1.0 / 256.0, 0.25)
    assert _peak_ahead_one(s, short) == pytest.approx(_peak_ahead_one(s), rel=0, abs=1e-11)
    assert _peak_ahead_one(s) > 1.2
    coarse = samples_from_state(s, 1.0 / 32.0, 40.0)
    assert _peak_ahead_one(s, coarse) == _peak_ahead_one(s)


@pytest.mark.parametrize(
    "eta",
    [
        np.arange(-20.0, 40.0 + 1e-9, 1.0 / 32.0),  # the default grid: 2/3 on the samples
        np.array([-1.0 / 256.0, 0.0, 1.0 / 256.0, 0.3, 40.0, 40.0 + 1.0 / 256.0]),
        np.linspace(-3.0, 5.0, 97),  # steps of 1/12: only the integers are sample points
    ],
)
def test_summary_profile_is_the_profile_and_the_samples(eta):
    """profile_summary takes w at the eta that are sample points from the samples it stores
    and evaluates the others: the stored profile equals the stored samples bit for bit where
    they meet, equals ``profile`` bit for bit elsewhere, and is within 1e-13 of max |w| of
    ``profile`` everywhere (the samples' uniform-grid recurrence against the direct
    exponentials: tests/solver/test_uniform.py), whichever grid, including points just
    outside the samples' range."""
    v = np.array([0.05, 0.3, 0.8])
    step = 1.0 / 256.0
    got = atlas.profile_summary(v, eta, ahead_step=step, ahead_extent=40.0)
    direct = atlas.profile(v, eta)
    k = eta / step
    on = (eta >= 0) & (k <= 40.0 / step) & (k == np.floor(k))
    assert np.array_equal(got["w"][:, on], got["w_ahead"][:, k[on].astype(int)])
    assert np.array_equal(got["w"][:, ~on], direct[:, ~on])
    scale = np.max(np.abs(direct), axis=1, keepdims=True)
    assert np.all(np.abs(got["w"] - direct) <= 1e-13 * scale)

"""Low crack speeds: MIN_SPEED <= v < 0.02, and the refusal below MIN_SPEED.

Below v = 0.02 the solver factors the complex roots of h and g next to the real axis out of S
exactly and subtracts their poles (decaying quasi-waves), with a Nyquist wavenumber of 32/v
(atlas.solver.wiener_hopf.Resolution.low_speed). Units: u0 = 1, eta in lattice spacings, v in units
of v_c. The accuracy contract is that of every speed: w within 1e-6 on eta in [-20, 40].

Measured while writing (this machine, loaded): eq:orig residual <= 2e-10, default against
doubled resolution <= 6.1e-9, tip slope against the adaptive quadrature (x_max = 120/v) within
1e-8, G/G0 far field against the closed form <= 6e-13 relative, energy balance <= 1.5e-12;
0.55 s CPU and 181 MB traced peak at v = 0.005 (make bench: profile_one_low_speed).
"""

from __future__ import annotations

import time
import tracemalloc
import warnings

import numpy as np
import pytest

import atlas
from atlas import MIN_SPEED, Resolution, steady_state
from atlas.pipeline.config import config_from_mapping
from atlas.steady.quadrature import tip_slope_quad

# 0.005: the lowest supported speed; 0.0072: complex pair at 0.068 from the axis (the old
# solver needed a 2^22-point grid); 0.01: the example; 0.0145: the old solver's limit
LOW = [0.005, 0.0072, 0.01, 0.0145]
ETA = np.arange(-20.0, 40.0 + 1e-12, 1.0 / 32.0)
ETA = ETA[ETA != 0.0]  # w'' jumps at the tip


def _residual(s, v):
    """paper eq:orig: v^2 w'' - [w(eta+1) + w(eta-1) - (2 + H(eta)) w] on ETA."""
    lhs = v * v * s.w(ETA, 2)
    rhs = s.w(ETA + 1.0) + s.w(ETA - 1.0) - (2.0 + (ETA > 0)) * s.w(ETA)
    return float(np.max(np.abs(lhs - rhs)))


@pytest.mark.parametrize("v", LOW)
def test_low_speed_equation_tip_value_and_tip_slope(v):
    with warnings.catch_warnings():
        warnings.simplefilter("error", atlas.AccuracyWarning)  # silent means accurate
        s = steady_state(v)
    # the advance-delay equation itself (independent of how w was computed): 1e-6 is the
    # contract, measured <= 2e-10; a wrong residue or factor shows at 1e-3 or worse
    assert _residual(s, v) < 1e-6
    # u0 = u(0): w(0) = 1 on both sides (measured <= 3e-10)
    np.testing.assert_allclose(s.w(np.array([-1e-12, 0.0, 1e-12])), 1.0, rtol=0, atol=1e-7)
    # u'(0)/u0 = (1/pi) int ln|L0| - 1 by scipy quad (atlas.steady.quadrature: no FFT, no split);
    # its neglected tail is ~1/(pi v x_max^5) ~ 1e-10 at x_max = 120/v; measured gap <= 1e-8
    np.testing.assert_allclose(s.tip_slope, tip_slope_quad(v, x_max=120.0 / v), rtol=0, atol=1e-7)


@pytest.mark.parametrize("v", LOW)
def test_low_speed_resolution_study(v):
    """Doubling every resolution changes w on [-20, 40] by < 1e-6 (measured <= 6.1e-9)."""
    w1 = steady_state(v).w(ETA)
    w2 = steady_state(v, Resolution().scaled(2)).w(ETA)
    np.testing.assert_allclose(w1, w2, rtol=0, atol=1e-6)


@pytest.mark.parametrize("v", LOW)
def test_low_speed_energy(v):
    # G/G0 from the numerical factor at 0 (far field) against the closed form over the real
    # roots: independent routes, 1e-9 as for every speed (measured <= 6e-13)
    np.testing.assert_allclose(atlas.energy_ratio_numeric(v), atlas.energy_ratio(v), rtol=1e-9)
    # energy balance G/G0 = 1 + 2 sum(flux): the decaying quasi-waves carry no flux, so only
    # the real poles count (measured <= 1.5e-12)
    np.testing.assert_allclose(
        1.0 + 2.0 * atlas.radiated_waves(v).total_flux, atlas.energy_ratio(v), rtol=1e-6
    )
    # and the static limit is approached from below, slowly: (3 + sqrt 5)/2 = 2.618
    assert atlas.energy_ratio(v) < (3.0 + np.sqrt(5.0)) / 2.0


@pytest.mark.parametrize("v", [0.02, 0.1022, 0.157])
def test_complex_split_against_todays_method(v):
    """The low-speed method (complex roots split off, quasi-poles subtracted, Nyquist 32/v)
    used above its range agrees with today's method at the same speed: two factorisations of
    the same kernel. 0.1022 and 0.157 sit next to tangencies (complex pairs 0.75 and 0.048
    from the axis). Measured 3e-7, 8e-7, 2e-7 (the low method's coarser Nyquist there); 1e-6
    is the contract."""
    a = steady_state(v)
    b = steady_state(v, Resolution(low_speed=1.0))
    np.testing.assert_allclose(b.w(ETA), a.w(ETA), rtol=0, atol=1e-6)
    np.testing.assert_allclose(b.tip_slope, a.tip_slope, rtol=0, atol=1e-7)
    np.testing.assert_allclose(b.energy_ratio_numeric, a.energy_ratio_numeric, rtol=1e-9)
    assert len(b.quasi_poles) > 0 and len(a.quasi_poles) == 0


def test_todays_method_at_low_speed_agrees():
    """At v = 0.01 today's method (no split; it works there since the overflow fix, with a
    period of 256 for the pair 0.33 from the axis) and the low-speed method agree."""
    v = 0.01
    old = steady_state(v, Resolution(low_speed=0.0))
    new = steady_state(v)
    assert len(old.quasi_poles) == 0 and len(new.quasi_poles) > 0
    # old default vs doubled was 3.2e-7 at 0.01 (its Nyquist 48/v error): 1e-6
    np.testing.assert_allclose(new.w(ETA), old.w(ETA), rtol=0, atol=1e-6)


# ---------------------------------------------------------------------------------------------
# below MIN_SPEED: refused up front, naming v and the limit, in bounded time and memory
# ---------------------------------------------------------------------------------------------
def test_min_speed_constant():
    assert MIN_SPEED == 0.005
    assert atlas.core.validation.MIN_SPEED is MIN_SPEED
    # the lowest supported speed is accepted
    assert float(atlas.core.validation.as_speeds(MIN_SPEED)) == MIN_SPEED


BELOW = [np.nextafter(MIN_SPEED, 0.0), 0.004, 1e-3, 1e-6, 1e-12]
PUBLIC = {
    "profile": lambda v: atlas.profile(v, [0.0, 1.0]),
    "profile_integral": lambda v: atlas.profile_integral(v, [1.0]),
    "tip_slope": atlas.tip_slope,
    "far_field": atlas.far_field,
    "peak_ahead": atlas.peak_ahead,
    "brittle_admissible": atlas.brittle_admissible,
    "energy_ratio": atlas.energy_ratio,
    "energy_ratio_numeric": atlas.energy_ratio_numeric,
    "radiated_waves": atlas.radiated_waves,
    "force_ratio": atlas.force_ratio,
    "steady_state": atlas.steady_state,
    "psi": lambda v: atlas.psi(v, [1.0]),
    "lambda_": lambda v: atlas.lambda_(v, [0.1]),
    "profile_summary": lambda v: atlas.profile_summary([0.3, v], [0.0]),
}


def test_refusal_below_min_speed_is_immediate():
    """Every entry point refuses v < MIN_SPEED with a ValueError naming v and the limit, before
    any allocation: the whole loop (70 refusals) must take well under 5 s (the old solver ran
    for minutes below 0.001) and allocate < 1 MB (one profile at MIN_SPEED: ~180 MB).

    One refusal per entry point runs first, untraced: the flat API loads its modules on first
    use (~19 MB of imports for psi), which is not the refusal's allocation."""
    for fn in PUBLIC.values():
        with pytest.raises(ValueError):
            fn(BELOW[0])
    t0 = time.perf_counter()
    tracemalloc.start()
    try:
        for name, fn in PUBLIC.items():
            for v in BELOW:
                with pytest.raises(
                    ValueError,
                    match=r"\bv = .* below the low-speed limit 0\.005 of "
                    r"chain\(gamma=0, beta=1\)",
                ) as info:
                    fn(v)
                assert "0.005 <= v < 0.9999" in str(info.value), name
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert time.perf_counter() - t0 < 5.0
    assert peak < 1_000_000


def test_config_refuses_below_min_speed():
    grid = {
        "v": {"start": 0.001, "stop": 0.301, "step": 0.1},
        "eta": {"start": -4.0, "stop": 8.0, "step": 0.25},
        "tau": {"start": 0.5, "stop": 2.0, "step": 0.5},
        "D": {"start": 0.1, "stop": 0.3, "step": 0.1},
    }
    t0 = time.perf_counter()
    with pytest.raises(
        ValueError,
        match=r"grid\.v = 0\.001 is below the low-speed limit 0\.005 of "
        r"chain\(gamma=0, beta=1\)",
    ):
        config_from_mapping({"grid": grid, "loads": "all", "numerics": {"chunk_v": 2}})
    assert time.perf_counter() - t0 < 5.0
    grid["v"] = {"values": [0.005, 0.01]}  # the limit itself is a valid grid speed
    cfg = config_from_mapping({"grid": grid, "loads": "all", "numerics": {"chunk_v": 2}})
    assert cfg.v[0] == MIN_SPEED


def test_peak_ahead_sees_the_overshoot_at_low_speed():
    """sup_{eta>0} w: the overshoot next to the tip has the scale v; the scan steps by v/8 below
    0.02 (at 0.005 the old step 1/64 returned 1.0270 instead of 1.1446). Against a dense grid
    (step v/40): the refined maximum is at least the sampled one and exceeds it by < 1e-4
    (a step of v/40 misses at most ~(v/40)^2 |w''|/8 ~ 2e-5 here)."""
    v = 0.005
    s = steady_state(v)
    x = np.arange(1e-4, 57.0, v / 40.0)
    dense = float(np.max(s.w(x)))
    peak = float(atlas.peak_ahead(v))
    assert dense - 1e-12 <= peak < dense + 1e-4
    assert not atlas.brittle_admissible(v)  # w > 1 ahead: not brittle-admissible

"""Near the sound speed: the documented top speed of each lattice, the refusal above it, the
accuracy below it, and the refusal of a profile whose estimated error is orders too large.

Closer to c than the top speed (Lattice.top_speed, atlas.lattices.base.TOP_SPEED_GAP; for chains
with gamma < -1/16 atlas.lattices.chain.TOP_DISTANCE) the transform loses its 1e-6 accuracy: at
v = 1 - 1e-11 Slepyan's chain gave w(0) = 6e6. Units: u0 = 1, eta in lattice spacings, v in
units of v_c.

Independent checks used here: w(0) = 1 (the normalisation, which the inversion recovers only to
its accuracy), G/G0 by the closed form over the roots against the far field's B (the solver's
numerical factorisation), and w from the contour quadrature (atlas.steady.quadrature, no FFT and
none of the solver's code). Measured while writing, just below each top: |w(0) - 1| = 2.6e-8
(Slepyan's chain), 2.3e-7 (chain(0.2, 0.7)), 3.4e-9 (chain(-0.1, 2)), 7.1e-9 (strip(3, 2)),
2.0e-8 (strip(20, 0.5)); G/G0 within 4e-12 of the closed form; the quadrature within 2.6e-8.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.optimize import brentq

import atlas
from atlas import AccuracyError
from atlas.lattices.base import TOP_SPEED_GAP
from atlas.lattices.chain import TOP_DISTANCE, chain
from atlas.lattices.strip import strip
from atlas.solver.wiener_hopf import AccuracyWarning, Resolution, steady_state
from atlas.steady.quadrature import profile_quad

LATTICES = [chain(), chain(0.2, 0.7), chain(-0.1, 2.0), strip(3, 2.0), strip(20, 0.5)]
IDS = [lat.label for lat in LATTICES]


def _speeds_below_top(lat):
    """1 - v/c = 1e-2 and 1e-3 where below the top, and the top itself less 1e-9 relative."""
    out = [lat.c * (1.0 - g) for g in (1e-2, 1e-3) if lat.c * (1.0 - g) < lat.top_speed]
    return out + [lat.top_speed * (1.0 - 1e-9)]


@pytest.mark.parametrize("lat", LATTICES, ids=IDS)
def test_top_speed_is_documented_below_c(lat):
    """The top of the supported range: c (1 - TOP_SPEED_GAP) where the long-wave root is real;
    for chain(gamma < -1/16) where its imaginary pair is TOP_DISTANCE from the real axis."""
    band = lat.steady_bands[-1]
    assert band.hi == pytest.approx(lat.c, rel=1e-15)
    assert lat.top_speed < lat.c
    if isinstance(lat.parameters.get("gamma"), float) and lat.parameters["gamma"] < -1 / 16:
        # the rule uses the k^4 expansion of Omega^2; the exact imaginary root k = i y of
        # Omega^2(k) = v^2 k^2 (4 sinh^2(y/2) + 4 gamma sinh^2 y = v^2 y^2), just below the
        # top, is within 10 % of TOP_DISTANCE (measured 0.391: the expansion's error at 0.4)
        g, v = lat.parameters["gamma"], lat.top_speed * (1 - 1e-9)
        y = brentq(
            lambda y: -4 * np.sinh(y / 2) ** 2 - 4 * g * np.sinh(y) ** 2 + v * v * y * y, 1e-3, 3.0
        )
        assert y == pytest.approx(TOP_DISTANCE, rel=0.1)
    else:
        assert lat.top_speed == pytest.approx(lat.c * (1.0 - TOP_SPEED_GAP), rel=1e-14)


@pytest.mark.parametrize("lat", LATTICES, ids=IDS)
def test_refused_at_and_above_the_top(lat):
    """At the top, between it and c, and 1e-11 below c: one-line ValueError naming the top speed
    and the supported range, before any work."""
    top = lat.top_speed
    for v in (top, 0.5 * (top + lat.c), lat.c * (1.0 - 1e-11)):
        with pytest.raises(ValueError, match=r"at or above the top speed .* cannot meet") as info:
            steady_state(v, lattice=lat)
        assert "\n" not in str(info.value)
        assert f"< {top:.10g}" in str(info.value)


def test_public_api_refuses_the_reported_speed():
    """atlas.psi(0.99999999999, 1.0) gave 5.9e6 (w(0) = 6e6): now a ValueError naming the top."""
    for fn in (
        lambda v: atlas.psi(v, 1.0),
        lambda v: atlas.profile(v, [0.0]),
        atlas.energy_ratio_numeric,
    ):
        with pytest.raises(ValueError, match=r"top speed 0\.9999 of chain\(gamma=0, beta=1\)"):
            fn(0.99999999999)


@pytest.mark.parametrize("lat", LATTICES, ids=IDS)
def test_accurate_up_to_the_top(lat):
    """Below the top: w(0) = 1 to the 1e-6 contract, G/G0 by the far field within 1e-9 of the
    closed form (the contract), no AccuracyWarning, and the error estimate at least the
    normalisation's residual (it folds |w(0) - 1| in: the 5-10x understatement near c)."""
    for v in _speeds_below_top(lat):
        with warnings.catch_warnings():
            warnings.simplefilter("error", AccuracyWarning)
            s = steady_state(v, lattice=lat)
        residual = abs(float(s.w(np.zeros(1))[0]) - 1.0)
        assert residual <= 1e-6, f"v/c = {v / lat.c:.10g}: |w(0) - 1| = {residual:.1e}"
        assert s.error_estimate >= residual
        assert s.error_estimate <= 1e-6
        assert s.energy_ratio_numeric == pytest.approx(lat.energy_ratio(v), rel=1e-9)


def test_error_estimate_bounds_the_quadrature_gap_at_the_top():
    """Slepyan's chain just below its top: the FFT profile against the contour quadrature on
    eta in [-20, 20]; the gap (measured 2.6e-8, a near-constant offset) is within the two
    routes' estimates added (2.6e-8 + 4e-9). Before the residual was folded in, the solver's
    estimate was 5.0e-9: 5x short."""
    v = atlas.chain().top_speed * (1.0 - 1e-9)
    eta = np.array([-20.0, -5.0, -1.5, -0.5, 0.25, 0.5, 1.5, 5.0, 20.0])
    s = steady_state(v)
    q = profile_quad(v, eta)
    gap = float(np.max(np.abs(s.w(eta) - q.w)))
    assert math.isfinite(gap)
    assert gap <= s.error_estimate + q.error_estimate
    assert gap <= 1e-6


def test_orders_of_magnitude_are_refused():
    """A grid far too short for the profile (4096 points at v = 0.3: estimated error 1.3e-2)
    raises AccuracyError in one line naming the lattice, the speed and the estimate, instead of
    returning a value with a warning."""
    with pytest.raises(AccuracyError, match=r"chain\(gamma=0, beta=1\) at v=0\.3: estimated") as e:
        steady_state(0.3, Resolution(max_points=2**12))
    assert "\n" not in str(e.value)
    assert isinstance(e.value, atlas.SolverError)

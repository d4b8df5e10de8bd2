"""Real roots of Slepyan's chain's dispersion functions h (broken chain) and g (intact chain),
atlas.lattices.roots (the generic root finder on its two branches).

Units: wavenumbers in 1/spacing, v in units of v_c. h = 4 sin^2(k/2) - v^2 k^2, g = 1 + h.
"""

from __future__ import annotations

import numpy as np
import pytest

from atlas.lattices.chain import dh, g, h
from atlas.lattices.roots import real_roots

SPEEDS = [0.03, 0.07, 0.1, 0.15, 0.2, 0.23, 0.27, 0.3, 0.38, 0.47, 0.6, 0.8, 0.95, 0.98]


@pytest.mark.parametrize("v", SPEEDS)
def test_roots_are_roots(v):
    r = real_roots(v)
    # |h|, |g| < 1e-12: brentq runs to xtol 1e-15 and |h'| <= 2 + 2 v^2 k <~ 10 near the roots,
    # so the residual is a few 1e-15; 1e-12 leaves room for rounding in sin at k ~ 100
    assert np.all(np.abs(h(r.h_roots, v)) < 1e-12)
    assert np.all(np.abs(g(r.g_roots, v)) < 1e-12)
    assert np.all(r.h_roots > 0) and np.all(r.g_roots > 0)


def _sign_change_roots(f, v, step):
    """Independent root count: sign changes of f on a uniform grid (dense sampling)."""
    x = np.arange(step, np.sqrt(5.0) / v + 2.0, step)
    y = f(x, v)
    i = np.flatnonzero(np.sign(y[:-1]) != np.sign(y[1:]))
    return 0.5 * (x[i] + x[i + 1])


@pytest.mark.parametrize("v", SPEEDS)
def test_no_root_missed(v):
    """Dense sampling (step 2e-4) finds exactly the same roots, to within the step."""
    r = real_roots(v)
    step = 2e-4
    for f, roots in ((h, r.h_roots), (g, r.g_roots)):
        sampled = _sign_change_roots(f, v, step)
        assert sampled.size == roots.size
        # each sampled sign change brackets the computed root: |difference| <= step/2
        np.testing.assert_allclose(sampled, roots, rtol=0, atol=step / 2 + 1e-12)


@pytest.mark.parametrize("v", SPEEDS)
def test_sides_and_index_balance(v):
    r = real_roots(v)
    # causality (physics.md): side = -sign(h') at the root (h' = g'), exactly +-1
    np.testing.assert_array_equal(r.h_side, -np.sign(dh(r.h_roots, v)))
    np.testing.assert_array_equal(r.g_side, -np.sign(dh(r.g_roots, v)))
    assert set(np.unique(np.concatenate([r.h_side, r.g_side]))) <= {-1, 1}
    # zero index of L: sum of exponents e (+1 for h, -1 for g) below equals that above
    lower = np.sum(r.h_side < 0) - np.sum(r.g_side < 0)
    upper = np.sum(r.h_side > 0) - np.sum(r.g_side > 0)
    assert lower == upper


@pytest.mark.parametrize("v", SPEEDS)
def test_waves_behind_and_ahead(v):
    """Behind: upper h-roots have c_g = cos(k/2) sign(sin(k/2)) < v (broken chain); ahead: lower
    g-roots have intact-chain group velocity sin k / omega > v."""
    r = real_roots(v)
    kb = r.waves_behind
    cg_b = np.cos(kb / 2) * np.sign(np.sin(kb / 2))
    assert np.all(cg_b < v)
    ka = r.waves_ahead
    cg_a = np.sin(ka) / np.sqrt(1 + 4 * np.sin(ka / 2) ** 2)
    assert np.all(cg_a > v)


def test_low_speed_has_waves_ahead_high_speed_none():
    # physics.md: below ~0.23 the intact chain radiates ahead; at 0.5 only the h root behind
    assert real_roots(0.2).waves_ahead.size > 0
    assert real_roots(0.5).waves_ahead.size == 0
    assert real_roots(0.5).h_roots.size == 1


@pytest.mark.parametrize("v", [0.005, 0.0072, 0.01, 0.157])
def test_complex_roots_near_axis(v):
    """The complex roots next to the real axis (the low-speed method's quadruples): each is a
    root of its function to rounding, in the first quadrant, near the extremum estimate
    k_c + i sqrt(2 f/f''); v = 0.0072 has the pair at 0.068 that forced 2^22 grid points."""
    from atlas.lattices.roots import complex_roots_near_axis

    r = real_roots(v)
    c = complex_roots_near_axis(r)
    assert c.size > 0
    for z, e in zip(c.z, c.e, strict=True):
        f = 4.0 * np.sin(0.5 * z) ** 2 - v * v * z * z + (0.0 if e > 0 else 1.0)
        # |f| <= 1e-13 (6 + (v k)^2) is the acceptance test of the Newton iteration; f ~ O(1-5)
        assert abs(f) < 1e-13 * (6.0 + (v * z.real) ** 2)
        assert z.real > 0 and 0 < z.imag < 1.5
    # the nearest one is the distance the grid used to need (tangency estimate, ~1% here)
    d_est = min(
        np.sqrt(2 * abs(fk) / abs(2 * np.cos(k) - 2 * v * v))
        for k, fk in zip(r.ext_k, r.ext_f, strict=True)
        if k > 0 and fk * (2 * np.cos(k) - 2 * v * v) > 0
    )
    np.testing.assert_allclose(np.min(c.z.imag), d_est, rtol=0.05)

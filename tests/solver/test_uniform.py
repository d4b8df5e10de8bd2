"""Sampling the steady state on a uniform grid (``SteadyState.w_uniform``,
``SteadyState.integral_uniform``, atlas.solver._compiled's ``*_uniform`` kernels) against the
per-point forms ``SteadyState.w`` and ``SteadyState.integral`` at the same points.

What is exact and what is not:
- the bumps' part (their exponentials shared between centres through one table, the sums by
  blocks with the points innermost) and the remainder's interpolation are the same operations
  in the same order: bit-identical (np.array_equal);
- the waves' and the cut-off's exponentials run by recurrence, re-based every REBASE = 32
  points, each within 1.8e-14 relative of the direct exponential (the bound written at
  _compiled.REBASE; checked here at 1e-13 on a single wave, where nothing else contributes).
  The direct form is itself no better: its phase p eta is rounded at each point (ulp(p eta)
  = 3.6e-12 at p = 449, eta = 60, v = 0.005), and a derivative multiplies each wave by p^d.
  Measured over the cases below (relative to the largest value on the grid): w <= 1.0e-13
  (the strip at v = 0.05; <= 5e-16 at v >= 0.3), w' and w'' <= 1.4e-12 (v = 0.005), W <=
  3.9e-14; asserted at 3e-13, 5e-12 and 1e-13;
- a grid that is not dyadic (step not a power of two, or start not a multiple of it) is
  evaluated point by point, the same numbers as ``w``.
Units: lattice spacings, w0 = 1."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from atlas.lattices.chain import chain
from atlas.lattices.double_chain import double_chain
from atlas.lattices.strip import strip
from atlas.solver import _compiled
from atlas.solver import wiener_hopf as wh
from tests.solver import analytic_oracle

#: (start, step, n): the exact query's samples, the profiles stage's eta grid, a start off the
#: tip, a coarse grid whose blocks cut the bumps
GRIDS = [(0.0, 1 / 1024, 61441), (-20.0, 1 / 32, 1921), (-7.5, 1 / 64, 5000), (-0.5, 1 / 8, 900)]

CASES = [(chain(), v) for v in (0.005, 0.1, 0.3, 0.9)] + [
    (lat, v)
    for lat in (chain(0.1, 1.0), strip(3, 2.0), double_chain(0.5, 1.0, 1.0))
    for v in (0.05, 0.6)
]
IDS = [f"{lat.label}-{v}" for lat, v in CASES]


def _grid(start, step, n):
    return start + np.arange(n) * step


@pytest.mark.parametrize(("lat", "v"), CASES, ids=IDS)
def test_uniform_samples_match_the_pointwise_forms(lat, v):
    """w, w', w'' and W on each grid, relative to the largest value on the grid: w within
    3e-13, its derivatives within 5e-12, W within 1e-13 (the module's docstring)."""
    s = wh.steady_state(v, lattice=lat)
    for start, step, n in GRIDS:
        eta = _grid(start, step, n)
        for d, tol in ((0, 3e-13), (1, 5e-12), (2, 5e-12)):
            ref = s._w_pointwise(eta, d)
            got = s.w_uniform(start, step, n, d)
            np.testing.assert_allclose(got, ref, rtol=0, atol=tol * np.max(np.abs(ref)))
        ref = s.integral(eta)
        got = s.integral_uniform(start, step, n)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13 * np.max(np.abs(ref)))


@pytest.mark.parametrize("v", [0.005, 0.3])
def test_the_bumps_part_is_bit_identical(v):
    """Without the poles and the far field, the uniform kernels' bumps (one exp per distinct
    eta - c through the shared table, the sums by blocks) give the direct form's doubles."""
    s = wh.steady_state(v)
    parts = wh.AnalyticParts(poles=(), B=0.0, C=0.0, beta=s.beta, order=s.order, bumps=s.bumps)
    for start, step, n in GRIDS:
        eta = _grid(start, step, n)
        for d in (0, 1, 2, 3):
            assert np.array_equal(parts.analytic_uniform(start, step, n, d), parts.analytic(eta, d))
        got = parts.analytic_integral_uniform(start, step, n)
        assert np.array_equal(got, parts.analytic_integral(eta))


def test_a_wave_by_recurrence_is_within_the_bound_of_the_direct_exponential():
    """One wave pair (R e^{-ip eta} and its mirror) and one decaying quasi-wave pair ahead, with
    the cut-off 1 - e^{-eta} (order 1; its exponential runs by recurrence too): the
    recurrence's w against the direct exponentials at each point, relative to the waves' size
    there (an upper bound of their sum), <= 1e-13 (each factor within the bound 165 u =
    1.8e-14 at REBASE = 32, and the sum of four such terms)."""
    parts = wh.AnalyticParts(
        poles=(wh.Pole(3.7, 0.3 - 0.2j, -1), wh.Pole(-3.7, -(0.3 + 0.2j), -1)),
        B=0.0,
        C=0.0,
        beta=1.0,
        order=1,
        bumps=(),
        quasi_poles=(wh.Pole(2.3 - 0.05j, 0.1 + 0.1j, -1), wh.Pole(-2.3 - 0.05j, -0.1 + 0.1j, -1)),
    )
    start, step, n = 0.0, 1 / 1024, 61441
    eta = _grid(start, step, n)
    size = 2 * abs(0.3 - 0.2j) + 2 * abs(0.1 + 0.1j) * np.exp(-0.05 * eta)
    err = np.abs(parts.analytic_uniform(start, step, n) - parts.analytic(eta)) / size
    assert np.max(err) <= 1e-13
    assert np.max(err) > 0.0  # the recurrence ran (a direct exp at every point would give 0)
    assert _compiled.REBASE == 32  # the bound in the docstrings is for this re-basing


def test_a_grid_that_is_not_dyadic_is_evaluated_point_by_point():
    """step 0.013 (not a power of two), and a start off the step's multiples: the same doubles
    as w and integral (each point's own rounding of eta, which the bumps amplify ~1e-11 at
    v = 0.005, is what the per-point form sees)."""
    s = wh.steady_state(0.3)
    for start, step, n in [(-3.3, 0.013, 400), (0.1, 1 / 64, 300)]:
        eta = _grid(start, step, n)
        assert np.array_equal(s.w_uniform(start, step, n), s.w(eta))
        assert np.array_equal(s.w(eta), s._w_pointwise(eta))
        assert np.array_equal(s.integral_uniform(start, step, n), s.integral(eta))


def test_the_compiled_reg_int_interp_is_the_numpy_form():
    """The remainder's integral interpolation (compiled) against its NumPy form, bit for bit,
    inside, beyond both ends of the stored grid and at NaN (0 there, as NumPy's mask leaves)."""
    for v in (0.05, 0.6):
        s = wh.steady_state(v)
        lo, hi = s.eta0, s.eta0 + (s.reg.shape[1] - 1) * s.deta
        rng = np.random.default_rng(3)
        eta = np.concatenate(
            [rng.uniform(lo - 5, hi + 5, 20000), [lo, hi, 0.0, np.nan], _grid(-20.0, 1 / 32, 1921)]
        )
        ref = analytic_oracle.reg_int_interp(s, eta)
        assert np.array_equal(s._reg_int_interp(eta), ref, equal_nan=True)


@pytest.mark.parametrize(
    ("start", "step", "n", "name"),
    [
        (0.0, 0.0, 10, "step"),
        (0.0, -1.0, 10, "step"),
        (0.0, np.nan, 10, "step"),
        (np.inf, 0.5, 10, "start"),
        (0.0, 0.5, 0, "n"),
        (0.0, 0.5, 2.5, "n"),
    ],
)
def test_bad_grids_are_refused(start, step, n, name):
    s = wh.steady_state(0.5)
    with pytest.raises(ValueError, match=f"^{name} "):
        s.w_uniform(start, step, n)
    with pytest.raises(ValueError, match=f"^{name} "):
        s.integral_uniform(start, step, n)


@pytest.mark.parametrize("v", [0.05, 0.6])
def test_the_remainder_part_is_bit_identical(v):
    """With the analytic parts removed, w_uniform and integral_uniform are the remainder's
    interpolation alone: bit for bit the per-point forms' (the Hermite basis read from one
    table per cell offset where the grids align, computed point by point elsewhere)."""
    s = dataclasses.replace(wh.steady_state(v), poles=(), quasi_poles=(), bumps=(), B=0.0, C=0.0)
    for start, step, n in GRIDS + [(-70.0, 1 / 2, 300)]:
        eta = _grid(start, step, n)
        for d in (0, 1, 2):
            assert np.array_equal(s.w_uniform(start, step, n, d), s._w_pointwise(eta, d))
        assert np.array_equal(s.integral_uniform(start, step, n), s.integral(eta))


#: grids for the one-pass samples: those above, a grid ending beyond the stored remainder, one
#: starting before it, one finer than the remainder's cells by 2^12 and one not dyadic
ONE_PASS_GRIDS = GRIDS + [(-70.0, 1 / 512, 80000), (-60.0, 1 / 256, 30721), (3.0, 1 / 4096, 9000)]


@pytest.mark.parametrize(("lat", "v"), CASES, ids=IDS)
def test_one_pass_samples_are_the_two_calls(lat, v):
    """``samples_uniform`` (w and W in one pass: the bumps' exponentials and y shared, the
    remainder read cell by cell) gives the doubles of ``w_uniform`` and ``integral_uniform``
    on every grid, inside, before and beyond the stored remainder; on a grid that is not dyadic
    those of ``w`` and ``integral``."""
    s = wh.steady_state(v, lattice=lat)
    for start, step, n in ONE_PASS_GRIDS + [(0.1, 0.013, 300)]:
        w, W = s.samples_uniform(start, step, n)
        assert np.array_equal(w, s.w_uniform(start, step, n))
        assert np.array_equal(W, s.integral_uniform(start, step, n))


def test_w_on_a_dyadic_grid_is_w_uniform():
    """``w`` recognises a dyadic uniform grid of >= UNIFORM_MIN points (the profiles' default
    eta -20..40 step 1/32, the samples' grid) and returns ``w_uniform``'s doubles; a shorter
    grid, a grid with one point moved, a 2-D eta and the derivatives stay point by point."""
    s = wh.steady_state(0.3)
    for start, step, n in GRIDS:
        eta = _grid(start, step, n)
        assert np.array_equal(s.w(eta), s.w_uniform(start, step, n))
    eta = np.arange(-20.0, 40.0 + 1e-9, 1.0 / 32.0)  # arange writes start + i step
    assert np.array_equal(s.w(eta), s.w_uniform(-20.0, 1 / 32, eta.size))
    assert not np.array_equal(s.w(eta), s._w_pointwise(eta))  # the recurrence ran
    short = _grid(-1.0, 1 / 32, wh.UNIFORM_MIN - 1)
    moved = _grid(-1.0, 1 / 32, 200)
    moved[150] += 1 / 64
    for eta in (short, moved, _grid(-1.0, 1 / 32, 256).reshape(16, 16)):
        assert np.array_equal(s.w(eta), s._w_pointwise(eta))
    eta = _grid(-20.0, 1 / 32, 1921)
    for d in (1, 2):
        assert np.array_equal(s.w(eta, d), s._w_pointwise(eta, d))

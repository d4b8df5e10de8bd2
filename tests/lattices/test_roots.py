"""The vectorised root refinement (atlas.lattices.roots._brentq_many) against scipy's brentq:
the same floating-point operations in the same order, so the roots are equal bit for bit
(tolerance 0, not a rounding allowance: a reordered step would move them by ulps)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from atlas.lattices import roots
from atlas.lattices.chain import ChainBranch, chain


def _scipy_roots(f, a, b, xtol=1e-15, rtol=1e-15):
    return np.array(
        [
            brentq(lambda x: float(f(x)), lo, hi, xtol=xtol, rtol=rtol)
            for lo, hi in zip(a, b, strict=True)
        ]
    )


def test_brentq_many_equals_scipy_bit_for_bit():
    """Brackets of sin(3x) + 0.3x - 0.5 with its zeros near the ends, the middle and one
    bracket ending close to a zero (the secant, inverse-quadratic and bisection steps all
    taken), and of a cubic with a nearly double zero."""

    def f(x):
        return np.sin(3.0 * np.asarray(x)) + 0.3 * np.asarray(x) - 0.5

    grid = np.linspace(-3.0, 3.0, 61)
    vals = f(grid)
    change = vals[:-1] * vals[1:] < 0
    a, b = grid[:-1][change], grid[1:][change]
    got = roots._brentq_many(f, a, b, f(a), f(b), 1e-15, 1e-15)
    np.testing.assert_array_equal(got, _scipy_roots(f, a, b))
    # a loose tolerance stops mid-way, so the root shows every step taken
    got = roots._brentq_many(f, a, b, f(a), f(b), 1e-4, 1e-12)
    np.testing.assert_array_equal(got, _scipy_roots(f, a, b, 1e-4, 1e-12))

    def g(x):
        x = np.asarray(x)
        return (x - 1.0) * (x - 1.0 - 1e-7) * (x + 2.0)

    a, b = np.array([0.5, -3.0, 1.00000005]), np.array([1.00000005, 0.0, 1.5])
    got = roots._brentq_many(g, a, b, g(a), g(b), 1e-15, 1e-15)
    np.testing.assert_array_equal(got, _scipy_roots(g, a, b))


def test_compiled_brent_call_equals_scipy_brentq_bit_for_bit():
    """_brent_scalar (scipy's compiled Brent loop without brentq's wrapper) gives brentq's
    root exactly on brackets of sin(3x) + 0.3x - 0.5, and a NaN falls back to brentq's error."""

    def f(x):
        return math.sin(3.0 * x) + 0.3 * x - 0.5

    grid = np.linspace(-3.0, 3.0, 61)
    vals = [f(float(x)) for x in grid]
    brackets = [(grid[i], grid[i + 1]) for i in range(60) if vals[i] * vals[i + 1] < 0]
    assert len(brackets) >= 5
    for lo, hi in brackets:
        got = roots._brent_scalar(f, float(lo), float(hi))
        assert got == brentq(f, float(lo), float(hi), xtol=1e-15, rtol=1e-15)
    with pytest.raises(ValueError, match="NaN"):
        roots._brent_scalar(lambda x: math.nan if x > 0.1 else x - 0.5, -1.0, 1.0)


def test_a_scipy_whose_private_brent_loop_changed_falls_back_to_brentq(monkeypatch):
    """SciPy's compiled loop is private: one that takes other arguments (TypeError) gives
    brentq's root, not an error."""

    def changed(f, a, b, xtol, rtol):  # another signature
        raise AssertionError("not reached: the call's arguments do not match")

    monkeypatch.setattr(roots, "_brentq_c", changed)
    f = math.cos
    assert roots._brent_scalar(f, 1.0, 2.0) == brentq(f, 1.0, 2.0, xtol=1e-15, rtol=1e-15)


@pytest.mark.parametrize(
    "lat, v_over_c",
    [(chain(), 0.005), (chain(), 0.3), (chain(gamma=0.1), 0.021), (chain(gamma=0.1), 0.3)],
)
def test_real_roots_are_scipy_brentq_roots(lat, v_over_c):
    """The lattice's real roots at v = 0.005 (hundreds of brackets: the vectorised path) and at
    the other speeds (a few dozen at most: scipy's brentq itself) equal one scipy brentq per
    bracket exactly."""
    v = lat.check_speed(v_over_c * lat.c)
    k_max = lat.root_bound(v) + np.pi
    for b, _ in lat.factors:
        pts = np.concatenate([[1e-8], roots.critical_points(b, v, k_max), [k_max]])
        f = lambda k, b=b: b.f(k, v)  # noqa: E731
        vals = f(pts)
        change = (vals[:-1] != 0.0) & (vals[:-1] * vals[1:] < 0.0)
        ref = _scipy_roots(f, pts[:-1][change], pts[1:][change])
        got = roots._roots_between(f, pts)
        np.testing.assert_array_equal(got, ref)
        # the vectorised path at the lowest speed of Slepyan's chain (~200 brackets)
        assert (ref.size >= roots._MANY_BRACKETS) == (v_over_c == 0.005)


def test_critical_points_are_scipy_brentq_roots(monkeypatch):
    """The extrema of Slepyan's chain's factor at v = 0.005 (~100 brackets of f', the
    vectorised path) equal those found with scipy's brentq on every bracket (the scalar path
    forced by raising the bracket threshold) exactly."""
    lat, v = chain(), 0.005
    b, _ = lat.factors[0]
    k_max = lat.root_bound(v) + np.pi
    got = roots.critical_points(b, v, k_max)
    assert got.size >= roots._MANY_BRACKETS
    monkeypatch.setattr(roots, "_MANY_BRACKETS", 10**9)
    np.testing.assert_array_equal(got, roots.critical_points(b, v, k_max))


def test_real_roots_shared_read_only_and_equal_to_a_fresh_search():
    """Lattice.real_roots remembers its result per (lattice, v): the same object for an equal
    lattice, arrays read-only (a caller cannot change another's roots), and bit-equal to a
    fresh ``lattice_real_roots`` (the G/G0 arithmetic unchanged)."""
    lat = chain(0.1, 1.0)
    a = lat.real_roots(0.3)
    assert chain(0.1, 1.0).real_roots(0.3) is a
    fresh = roots.lattice_real_roots(lat, 0.3)
    for name in ("r", "e", "side", "factor", "ext_k", "ext_f", "ext_f2", "ext_factor"):
        assert np.array_equal(getattr(a, name), getattr(fresh, name))
        assert not getattr(a, name).flags.writeable
    with pytest.raises(ValueError):
        a.r[0] = 0.0
    assert lat.energy_ratio(0.3) == float(
        np.exp(2.0 * np.sum(fresh.e * (-fresh.side) * np.log(fresh.r)))
    )


@pytest.mark.parametrize(
    "branch_args",
    [
        (0.0, 0.0, 1.0),
        (0.0, 0.0, 0.7),
        (0.1, 0.0, 1.0),
        (-0.05, 0.0, 2.0),
        (0.0, 1.5, 1.0),
        (0.3, 2.0, 0.5),
    ],
)
def test_scalar_forms_of_f_and_df_are_the_array_doubles(branch_args):
    """ChainBranch.f_scalar / df_scalar (the root search's brentq callbacks) against f / df
    on arrays, point by point: the same doubles (this machine's NumPy float64 sin is libm's)."""
    b = ChainBranch(*branch_args)
    k = np.random.default_rng(7).uniform(1e-8, 400.0, 4000)
    for v in (0.005, 0.1, 0.6, 0.97):
        f = b.f(k, v)
        df = b.df(k, v)
        assert all(b.f_scalar(float(x), v) == y for x, y in zip(k, f, strict=True))
        assert all(b.df_scalar(float(x), v) == y for x, y in zip(k, df, strict=True))


@pytest.mark.parametrize("branch_args", [(0.0, 1.0, 1.0), (0.1, 2.0, 1.0), (-0.1, 0.5, 0.7)])
def test_scalar_newton_is_the_array_iteration(branch_args):
    """roots._newton from one start (the imaginary pairs) runs in scalar complex arithmetic
    (ChainBranch.f_complex_scalar, cmath's sine): the iterate and verdict of the NumPy
    iteration (two equal starts take the array route), to round-off, on and off the imaginary
    axis; a start far off the axis (cmath overflows where NumPy gives inf) finds no root."""
    b = ChainBranch(*branch_args)
    for v in (0.05, 0.3, 0.8):
        for z0 in (0.9j, 0.4j, 1.3 + 0.2j, 400.0j):
            scale = np.array([b.omega2_max + 1.0])
            z1, ok1 = roots._newton(b, v, np.array([z0]), scale)
            with np.errstate(over="ignore", invalid="ignore"):  # NumPy's inf at the far start
                z2, ok2 = roots._newton(b, v, np.array([z0, z0]), np.repeat(scale, 2))
            assert ok1[0] == ok2[0]
            if ok1[0]:
                assert abs(z1[0] - z2[0]) <= 1e-14 * abs(z2[0])
    assert not roots._newton(b, 0.3, np.array([400.0j]), scale)[1][0]

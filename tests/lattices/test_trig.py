"""The grid passes' sine and cosine (atlas.lattices.trig) against NumPy's libm, and the chain
branches' grid forms of f against f."""

import numpy as np
import pytest

from atlas.lattices import trig
from atlas.lattices.chain import NEAR_ROOT, ChainBranch


def _ulps(a, b):
    """|a - b| in units of the last place of b (b's spacing; 1 for b = 0 at the tiny end)."""
    return np.abs(a - b) / np.spacing(np.maximum(np.abs(b), np.finfo(float).tiny))


@pytest.mark.parametrize("bound", [1.0, 200.0, 1.0e4])
def test_sin_cos_within_two_ulp_of_libm(bound):
    """The fdlibm kernels with a three-part reduction: at most 2 ulp from libm's doubles (both
    are within ~1 ulp of the exact value), most points equal, on |x| <= bound."""
    x = np.random.default_rng(3).uniform(-bound, bound, 200_000)
    s, c = trig.sin_cos(x)
    assert np.max(_ulps(s, np.sin(x))) <= 2.0
    assert np.max(_ulps(c, np.cos(x))) <= 2.0
    assert np.mean(s == np.sin(x)) > 0.75
    assert np.array_equal(trig.sin(x), s)


def test_sin_cos_special_points():
    """Exact at 0 (signed), NaN for non-finite points, and NumPy's own values for an array
    with a point beyond TRIG_MAX (where the reduction would lose digits)."""
    s, c = trig.sin_cos(np.array([0.0, -0.0]))
    assert np.array_equal(np.signbit(s), [False, True]) and np.all(s == 0.0) and np.all(c == 1.0)
    with np.errstate(invalid="ignore"):
        s, c = trig.sin_cos(np.array([np.nan, np.inf, 1.0]))
    assert np.isnan(s[:2]).all() and np.isnan(c[:2]).all()
    far = np.array([1.0, 3.0e7])
    assert np.array_equal(trig.sin(far), np.sin(far))
    assert np.array_equal(trig.sin_cos(far)[1], np.cos(far))
    x = np.linspace(-3.0, 3.0, 7).reshape(7, 1)  # any shape, values as np.sinc's
    assert trig.sinc(x).shape == x.shape
    assert np.max(np.abs(trig.sinc(x) - np.sinc(x))) <= 4e-16
    assert trig.sinc(np.zeros(1))[0] == 1.0


@pytest.mark.parametrize(
    "branch_args", [(0.0, 0.0, 1.0), (0.0, 1.0, 1.0), (0.1, 0.0, 1.0), (-0.05, 2.0, 0.7)]
)
def test_grid_forms_of_f_match_f(branch_args):
    """f_grid and f_reduced_grid: relative to f's terms (v k)^2 (resp. v^2) within a few ulp
    everywhere, and libm's very doubles where the terms cancel to NEAR_ROOT (next to a root,
    where an ulp of the sine is amplified)."""
    b = ChainBranch(*branch_args)
    k = np.random.default_rng(5).uniform(1e-6, 160.0, 20_000)
    for v in (0.1, 0.3, 0.6):
        f, fg = b.f(k, v), b.f_grid(k, v)
        scale = np.maximum(np.abs(f), (v * k) ** 2)
        assert np.max(np.abs(fg - f) / scale) < 1e-14
        near = np.abs(fg) < NEAR_ROOT * (v * k) ** 2
        assert np.array_equal(fg[near], f[near])
        fr, frg = b.f_reduced(k, v), b.f_reduced_grid(k, v)
        terms = v * v if b.acoustic else (v * k) ** 2  # f/k^2 = a^2 - v^2; else f itself
        assert np.max(np.abs(frg - fr) / np.maximum(np.abs(fr), terms)) < 1e-14

"""The stored bound on the error of w (``atlas.steady.w_error``) bounds the error of w.

The independent check is the same steady state solved at twice the resolution
(``Resolution.scaled(2)``: twice the Nyquist wavenumber, twice the period), whose own error is
far smaller than the default's; max over eta of |w - w at twice the resolution| is then the
default profile's error to within the finer one's. The bound checked is the value the profiles
cube stores (``w_error_estimate``, from the profiles stage's own chunk function), at speeds
from the low-speed regime to just below the top speed of each lattice (Slepyan's chain: v <
0.9999), where the solver's own estimate alone understated |w(0) - 1| several times.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from atlas.cubes.schema import attributes
from atlas.lattices.base import TOP_SPEED_GAP
from atlas.lattices.chain import CHAIN, chain
from atlas.lattices.strip import strip
from atlas.pipeline.stages.profiles import compute_chunk
from atlas.solver.wiener_hopf import DEFAULT_RESOLUTION, steady_state
from atlas.steady.w_error import W_ERROR_DEFINITION, W_SAFETY, w_error_bound

#: the profile's points compared: behind the tip (waves), the tip, ahead (decay)
ETA = np.linspace(-20.0, 40.0, 2401)

STRIP = strip(3)
CASES = [
    (CHAIN, 0.01),
    (CHAIN, 0.143),  # the default grid's largest bound, 1.1e-6: gap 2.0e-7, solver 3.7e-8
    (CHAIN, 0.3),
    (CHAIN, 0.9),
    (CHAIN, 0.999),
    (CHAIN, 1.0 - 1.5 * TOP_SPEED_GAP),  # 0.99985
    (CHAIN, 1.0 - 1.1 * TOP_SPEED_GAP),  # 0.99989, just below the top speed 0.9999
    (STRIP, STRIP.c * (1.0 - 1.2 * TOP_SPEED_GAP)),
    (chain(-0.1, 2.0), 0.5),
]


def _stored(lattice, v: float) -> dict:
    """The profiles stage's row for the one speed v (what the cube stores)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "above 0.995 of its band's edge": expected here
        return compute_chunk(np.array([v]), ETA, ("remote_point_force",), 1 / 256, 40.0, lattice)


@pytest.mark.parametrize(("lattice", "v"), CASES, ids=[f"{c[0].label}-v={c[1]:.6g}" for c in CASES])
def test_the_stored_w_error_estimate_bounds_the_error_of_w(lattice, v):
    row = _stored(lattice, v)
    bound = float(row["w_error_estimate"][0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        state = steady_state(v, lattice=lattice)
        finer = steady_state(v, DEFAULT_RESOLUTION.scaled(2.0), lattice)
    gap = float(np.max(np.abs(row["w"][0] - finer.w(ETA))))
    assert gap <= bound, (gap, bound)
    # the stored value is the bound's definition, one function for the cube and the query
    w0 = float(state.w(np.array([0.0]))[0])
    assert bound == w_error_bound(state.error_estimate, w0)
    assert bound >= W_SAFETY * abs(w0 - 1.0) and bound >= W_SAFETY * state.error_estimate
    # and not vacuous: within the numbers contract's 1e-6 on w times the few units that the
    # top speed's 2.7e-6 takes (measured 2.6e-10 to 2.7e-6 over these cases)
    assert 0.0 < bound < 1e-5


def test_the_bound_of_a_profile_that_does_not_exist_is_not_finite():
    assert math.isnan(w_error_bound(math.nan, 1.0))
    assert math.isnan(w_error_bound(1e-9, math.nan))
    assert w_error_bound(math.inf, 1.0) == math.inf
    assert w_error_bound(1e-9, 1.0 + 2e-9) == pytest.approx(W_SAFETY * 2e-9, rel=1e-6)


def test_the_cube_variable_says_what_it_holds():
    text = attributes("profiles", "w_error_estimate")["description"]
    assert W_ERROR_DEFINITION in text and f"{W_SAFETY:g} x max" in text

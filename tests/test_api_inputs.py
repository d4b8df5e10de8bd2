"""Every public name validates its inputs.

A table gives, for every name in ``atlas.__all__``, generators of valid and of invalid
arguments. Valid calls must return finite (or documented +inf) values of the documented shape,
never a silent NaN; invalid calls must raise ``ValueError`` naming the argument (or a public
``atlas.SolverError`` / ``atlas.AccuracyError``), never a private class, ``TypeError`` or
``AttributeError``. The table must cover ``atlas.__all__`` exactly: a new export fails
``test_the_table_covers_every_public_name`` until it gets an entry.

Bounded time: valid speeds come from a few values whose Wiener-Hopf solutions are cached
(``steady_state`` keeps 64), invalid calls fail before any solve, and each name runs a fixed,
derandomized number of examples (tests/conftest.py).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import atlas
from atlas import criteria as criteria_mod
from atlas.core.validation import MAX_WINDOW
from atlas.criteria import (
    incubation_from_samples,
    psi_from_samples,
    samples_from_state,
    tuler_butcher_from_samples,
)
from atlas.steady import samples as samples_mod

# ---- argument generators ------------------------------------------------------------------
#: speeds whose solutions are computed once (all above the brittle threshold 0.274, so tau*
#: and D* are 0 and cheap; the numbers themselves are tested in the criteria modules)
SPEEDS = (0.3, 0.5, 0.7)
speed = st.sampled_from(SPEEDS)
speeds = st.one_of(speed, st.lists(speed, min_size=1, max_size=3, unique=True))
positive = st.floats(0.05, 20.0)
positives = st.one_of(positive, st.lists(positive, min_size=1, max_size=3))

#: not a number: never coerced (a string "0.3" is refused, not parsed)
_NOT_NUMBER = [
    "0.3",
    b"0.3",
    None,
    True,
    False,
    0.3 + 0j,
    ["0.3", 0.5],
    [True, False],
    {"v": 0.3},
    object(),
]
_BAD_SHAPE = [[], [[0.3]], [[0.3, 0.5], [0.4, 0.6]]]
bad_speed = st.one_of(
    st.sampled_from(
        _NOT_NUMBER
        + _BAD_SHAPE
        + [math.nan, math.inf, -math.inf, 0.0, 1.0, [0.3, math.nan], [0.5, 1.2], [-0.1, 0.5]]
    ),
    st.floats(max_value=0.0),
    st.floats(min_value=1.0),
    st.text(max_size=3),
)
bad_positive = st.one_of(
    st.sampled_from(
        _NOT_NUMBER + _BAD_SHAPE + [math.nan, math.inf, 0.0, [1.0, math.nan], [1.0, -2.0]]
    ),
    st.floats(max_value=0.0),
    st.text(max_size=3),
)
bad_text = st.one_of(
    st.sampled_from([None, 5, 1.5, True, b"x", ["remote_point_force"]]),
    st.text(max_size=6).filter(lambda s: s not in atlas.LOAD_CASES),
)


@dataclass(frozen=True)
class Entry:
    """How to call one public name: ``valid(draw)`` calls it with valid arguments and checks
    the result; ``invalid(draw)`` returns (call, name of the offending argument)."""

    valid: Callable
    invalid: Callable | None = None


def _finite_or_inf(x) -> bool:
    a = np.asarray(x, dtype=float)
    return not np.any(np.isnan(a))


def _shape(v) -> tuple:
    return () if np.ndim(v) == 0 else (len(v),)


def _grid_shape(v, p) -> tuple:
    return _shape(v) + _shape(p)


def speed_fn(name, check_shape=True):
    f = getattr(atlas, name)

    def valid(draw):
        v = draw(speeds)
        out = f(v)
        if check_shape:
            assert np.shape(out) == _shape(v)
            assert _finite_or_inf(out)
        return out

    def invalid(draw):
        v = draw(bad_speed)
        return (lambda: f(v)), "v"

    return Entry(valid, invalid)


def grid_fn(name, par, extra=()):
    f = getattr(atlas, name)

    def valid(draw):
        v, p = draw(speeds), draw(positives)
        if par == "tau" and np.max(v) * np.max(p) > MAX_WINDOW:
            p = 1.0
        out = f(v, p, *extra)
        assert np.shape(out) == _grid_shape(v, p)
        assert _finite_or_inf(out)

    def invalid(draw):
        which = draw(
            st.sampled_from(
                ["v", par] + (["load"] if extra else []) + (["v*tau"] if par == "tau" else [])
            )
        )
        v, p, more = draw(speeds), draw(positives), list(extra)
        if which == "v":
            v = draw(bad_speed)
        elif which == par:
            p = draw(bad_positive)
        elif which == "load":
            more = [draw(bad_text)]
        else:  # a window longer than the samples ahead of the tip
            v, p = 0.7, MAX_WINDOW / 0.7 * draw(st.floats(1.01, 10.0))
        return (lambda: f(v, p, *more)), which

    return Entry(valid, invalid)


def constant(check):
    return Entry(lambda draw: check(), None)


# ---- the table: one entry per name in atlas.__all__ -----------------------------------------
def _valid_intervals(draw):
    n = draw(st.integers(1, 6))
    v = np.sort(
        np.array(draw(st.lists(st.floats(0.01, 0.99), min_size=n, max_size=n, unique=True)))
    )
    m = np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    out = atlas.admissible_intervals(m, v)
    # the runs cover exactly the admissible grid speeds
    covered = [x for x in v if any(a <= x <= b for a, b in out)]
    np.testing.assert_array_equal(covered, v[m])


def _invalid_intervals(draw):
    kind = draw(st.sampled_from(["mask_2d", "mask_values", "unsorted", "mismatch", "v_text"]))
    v, m = [0.1, 0.2, 0.3], [1, 0, 1]
    if kind == "mask_2d":
        return (lambda: atlas.admissible_intervals([m], v)), "mask"
    if kind == "mask_values":
        return (lambda: atlas.admissible_intervals([2, 0.5, 1], v)), "mask"
    if kind == "unsorted":
        return (lambda: atlas.admissible_intervals(m, [0.3, 0.2, 0.1])), "v"
    if kind == "mismatch":
        return (lambda: atlas.admissible_intervals(m, [0.1, 0.2])), "mask"
    return (lambda: atlas.admissible_intervals(m, ["a", "b", "c"])), "v"


def _valid_v_min(draw):
    nv, npar = draw(st.integers(1, 5)), draw(st.integers(1, 4))
    v = np.linspace(0.1, 0.9, nv)
    m = np.array(
        draw(
            st.lists(
                st.lists(st.booleans(), min_size=npar, max_size=npar), min_size=nv, max_size=nv
            )
        )
    )
    out = atlas.v_min(m, v)
    want = [v[m[:, j]][0] if m[:, j].any() else np.inf for j in range(npar)]
    np.testing.assert_array_equal(out, want)


def _invalid_v_min(draw):
    kind = draw(st.sampled_from(["mask_1d", "rows", "unsorted", "floats"]))
    v = [0.1, 0.2, 0.3]
    if kind == "mask_1d":  # the example: a 1-D mask where 2-D is needed
        return (lambda: atlas.v_min([1, 0, 1], v)), "mask2d"
    if kind == "rows":
        return (lambda: atlas.v_min(np.ones((2, 4), bool), v)), "mask2d"
    if kind == "unsorted":
        return (lambda: atlas.v_min(np.ones((3, 2), bool), [0.3, 0.1, 0.2])), "v"
    return (lambda: atlas.v_min(np.full((3, 2), 0.5), v)), "mask2d"


def _valid_ramp(draw):
    crit = draw(st.sampled_from(["brittle", "incubation", "tuler_butcher"]))
    r, us, p = draw(positive), draw(positive), draw(positive)
    kw = {"tau": p} if crit == "incubation" else {"D": p} if crit == "tuler_butcher" else {}
    t = atlas.ramp_failure_time(crit, r, us, **kw)
    # every criterion waits at least as long as the brittle one, u(t) = r t reaching u_s
    # (incubation: u_s/r + tau/2, or sqrt(2 u_s tau/r) > 2 u_s/r when r > 2 u_s/tau)
    assert np.isfinite(t) and t >= us / r * (1 - 1e-12)


def _invalid_ramp(draw):
    kind = draw(st.sampled_from(["criterion", "r", "u_s", "tau", "D", "missing", "lengths"]))
    f = atlas.ramp_failure_time
    if kind == "criterion":
        c = draw(bad_text)
        return (lambda: f(c, 1.0)), "criterion"
    if kind == "r":
        r = draw(bad_positive)
        return (lambda: f("brittle", r)), "r"
    if kind == "u_s":
        u = draw(bad_positive)
        return (lambda: f("brittle", 1.0, u)), "u_s"
    if kind == "tau":
        t = draw(bad_positive)
        return (lambda: f("incubation", 1.0, tau=t)), "tau"
    if kind == "D":
        d = draw(bad_positive)
        return (lambda: f("tuler_butcher", 1.0, D=d)), "D"
    if kind == "missing":
        return (lambda: f("incubation", 1.0)), "tau"
    return (lambda: f("incubation", [1.0, 2.0], tau=[1.0, 2.0, 3.0])), "mismatched"


def _valid_profile(draw):
    v = draw(speeds)
    eta = draw(st.one_of(st.floats(-20, 40), st.lists(st.floats(-20, 40), min_size=1, max_size=4)))
    d = draw(st.sampled_from([0, 1, 2]))
    out = atlas.profile(v, eta, derivative=d)
    assert np.shape(out) == _grid_shape(v, eta) and np.all(np.isfinite(out))
    if d == 0 and np.ndim(v) == 0:  # w(0) = 1: the tip bond is at the critical elongation
        assert abs(float(atlas.profile(v, 0.0)) - 1.0) < 1e-7


def _invalid_profile(draw):
    kind = draw(st.sampled_from(["v", "eta", "derivative"]))
    if kind == "v":
        v = draw(bad_speed)
        return (lambda: atlas.profile(v, [0.0])), "v"
    if kind == "eta":
        e = draw(
            st.one_of(
                st.sampled_from(_NOT_NUMBER + _BAD_SHAPE + [math.nan, math.inf]),
                st.text(max_size=2),
            )
        )
        return (lambda: atlas.profile(0.3, e)), "eta"
    d = draw(st.sampled_from([3, -1, "1", 1.0, True, None]))
    return (lambda: atlas.profile(0.3, [0.0], derivative=d)), "derivative"


def _valid_integral(draw):
    v, eta = draw(speeds), draw(st.lists(st.floats(-20, 40), min_size=1, max_size=4))
    out = atlas.profile_integral(v, eta)
    assert np.shape(out) == _grid_shape(v, eta) and np.all(np.isfinite(out))


def _invalid_integral(draw):
    if draw(st.booleans()):
        v = draw(bad_speed)
        return (lambda: atlas.profile_integral(v, [0.0])), "v"
    e = draw(st.sampled_from(["1", None, [math.nan], [[1.0]]]))
    return (lambda: atlas.profile_integral(0.3, e)), "eta"


def _valid_summary(draw):
    v = draw(speeds)
    out = atlas.profile_summary(v, [-1.0, 0.0, 1.0], ahead_step=0.25, ahead_extent=2.0)
    n = np.atleast_1d(v).size
    assert out["w"].shape == (n, 3) and out["w_ahead"].shape == (n, 9)
    np.testing.assert_allclose(out["w"][:, 1], 1.0, atol=1e-7)  # w(0) = 1


def _invalid_summary(draw):
    kind = draw(st.sampled_from(["v", "eta", "ahead_step", "ahead_extent"]))
    f = atlas.profile_summary
    if kind == "v":
        v = draw(bad_speed)
        return (lambda: f(v, [0.0])), "v"
    if kind == "eta":
        return (lambda: f(0.3, "0")), "eta"
    if kind == "ahead_step":
        s = draw(st.one_of(bad_positive, st.floats(0.26, 10.0)))
        return (lambda: f(0.3, [0.0], ahead_step=s)), "ahead_step"
    e = draw(st.one_of(bad_positive, st.sampled_from([0.1, 1.3, 0.0])))
    return (lambda: f(0.3, [0.0], ahead_step=0.25, ahead_extent=e)), "ahead_extent"


def _valid_force_ratio(draw):
    v, load = draw(speeds), draw(st.sampled_from(atlas.LOAD_CASES))
    out = atlas.force_ratio(v, load)
    assert np.shape(out) == _shape(v) and np.all(np.asarray(out) > 0)


def _invalid_force_ratio(draw):
    if draw(st.booleans()):
        v = draw(bad_speed)
        return (lambda: atlas.force_ratio(v)), "v"
    load = draw(bad_text)
    return (lambda: atlas.force_ratio(0.3, load)), "load"


def _valid_threshold(draw):
    method = draw(st.sampled_from(["tip_slope", "peak"]))
    # docs/science.md note 1: 0.274137 both ways, agreeing to 1e-7
    assert abs(atlas.brittle_threshold(method=method) - 0.274137) < 1e-6


def _invalid_threshold(draw):
    kind = draw(st.sampled_from(["lo", "hi", "order", "method"]))
    f = atlas.brittle_threshold
    if kind == "lo":
        lo = draw(bad_speed)
        return (lambda: f(lo, 0.32)), "lo"
    if kind == "hi":
        hi = draw(bad_speed)
        return (lambda: f(0.24, hi)), "hi"
    if kind == "order":
        return (lambda: f(0.32, 0.24)), "lo"
    m = draw(bad_text)
    return (lambda: f(method=m)), "method"


def _valid_steady(draw):
    s = atlas.steady_state(draw(speed))
    assert abs(float(s.w(np.array([0.0]))[0]) - 1.0) < 1e-7


def _invalid_steady(draw):
    kind = draw(st.sampled_from(["v", "array", "resolution"]))
    if kind == "v":
        v = draw(bad_speed)
        return (lambda: atlas.steady_state(v)), "v"
    if kind == "array":
        return (lambda: atlas.steady_state([0.3, 0.5])), "v"
    r = draw(st.sampled_from([5, "fine", None, {"xi_min": 256.0}]))
    return (lambda: atlas.steady_state(0.3, r)), "resolution"


def _valid_resolution(draw):
    f = draw(st.floats(0.5, 2.0))
    r = atlas.Resolution().scaled(f)
    assert r.xi_min == pytest.approx(256.0 * f)


def _invalid_resolution(draw):
    key = draw(
        st.sampled_from(
            [
                "xi_min",
                "k_over_v",
                "period_min",
                "decay_periods",
                "beta",
                "keep",
                "max_points",
                "order",
            ]
        )
    )
    bad = draw(st.sampled_from([-1.0, 0, math.nan, math.inf, "1", None, True]))
    if key in ("max_points", "order"):
        bad = draw(st.sampled_from([0, -3, 2.5, "6", None, True]))
    return (lambda: atlas.Resolution(**{key: bad})), key


def _valid_real_roots(draw):
    r = atlas.real_roots(draw(speed))
    assert np.all(np.isfinite(r.h_roots)) and np.all(r.h_roots > 0)


def _invalid_real_roots(draw):
    v = draw(st.one_of(bad_speed, st.just([0.3, 0.5])))
    return (lambda: atlas.real_roots(v)), "v"


def _valid_waves(draw):
    v = draw(speeds)
    out = atlas.radiated_waves(v)
    items = out if isinstance(out, list) else [out]
    assert len(items) == np.atleast_1d(v).size
    assert all(isinstance(w, atlas.RadiatedWaves) and np.all(w.flux >= 0) for w in items)


def _valid_far_field(draw):
    v = draw(speeds)
    B, C = atlas.far_field(v)
    assert np.shape(B) == np.shape(C) == _shape(v) and np.all(np.isfinite([B, C]))


def _error_classes():
    assert issubclass(atlas.AccuracyError, atlas.SolverError)
    assert issubclass(atlas.SolverError, ArithmeticError)
    assert not issubclass(atlas.SolverError, ValueError)  # valid input, failed numerics
    assert issubclass(atlas.AccuracyWarning, UserWarning)


# ---- the names added by the new criteria, the queries and the lattices ---------------------
exponent = st.floats(1.0, 4.0)
exponents = st.one_of(exponent, st.lists(exponent, min_size=1, max_size=2))
bad_exponent = st.one_of(bad_positive, st.floats(-5.0, 0.99), st.just("2.0"))
#: a structural length d (lattice spacings) with v*tau + d inside the samples ahead
length = st.floats(0.05, 5.0)
lengths = st.one_of(length, st.lists(length, min_size=1, max_size=2))
bad_lattice = st.sampled_from(["chain", 5, 0.1, {"gamma": 0.1}, (0.0, 1.0), [0.0]])


def _n(x) -> int:
    return int(np.atleast_1d(x).size)


def grid3_fn(name, pars):
    """f(v, a, b) -> (nv, na, nb) always (the generalised TB and the structural-temporal
    functions keep every axis); pars = ((name, valid, invalid), (name, valid, invalid))."""
    f = getattr(atlas, name)
    (pa, va, ba), (pb, vb, bb) = pars

    def valid(draw):
        v, a, b = draw(speeds), draw(va), draw(vb)
        out = f(v, a, b)
        assert np.shape(out) == (_n(v), _n(a), _n(b))
        assert _finite_or_inf(out) or name == "lambda_generalised"  # NaN: no root
        return out

    def invalid(draw):
        which = draw(st.sampled_from(["v", pa, pb]))
        v, a, b = draw(speeds), draw(va), draw(vb)
        if which == "v":
            v = draw(bad_speed)
        elif which == pa:
            a = draw(ba)
        else:
            b = draw(bb)
        return (lambda: f(v, a, b)), which

    return Entry(valid, invalid)


def _valid_lambda_generalised(draw):
    v, D = draw(speeds), draw(positives)
    out = atlas.lambda_generalised(v, D, [2.0, draw(exponent)])
    assert out.shape == (_n(v), _n(D), 2)
    # p = 2 is the paper's Tuler-Butcher Lambda (NaN exactly where lambda_ has no root)
    ref = np.reshape(atlas.lambda_(np.atleast_1d(v), np.atleast_1d(D)), (_n(v), _n(D)))
    np.testing.assert_allclose(out[:, :, 0], ref, rtol=1e-9, equal_nan=True)


def _valid_d_star_generalised(draw):
    v, p = draw(speeds), draw(exponents)
    out = atlas.D_star_generalised(v, p)
    assert out.shape == (_n(v), _n(p)) and np.all(out >= 0)
    # brittle-admissible speeds (all of SPEEDS) need no damage: D* = 0, as D_star says
    np.testing.assert_array_equal(out, 0.0)
    np.testing.assert_array_equal(atlas.D_star(v), 0.0)


def _valid_d_upper_generalised(draw):
    v, p = draw(speeds), draw(exponents)
    out = atlas.D_upper_generalised(v, p)
    assert out.shape == (_n(v), _n(p))
    # no undamped waves run ahead above v = 0.24441: the root exists for every D
    assert np.all(np.isposinf(out))


def _two_par_invalid(name, pa, va, ba):
    f = getattr(atlas, name)

    def invalid(draw):
        if draw(st.booleans()):
            v = draw(bad_speed)
            return (lambda: f(v, draw(va))), "v"
        a = draw(ba)
        return (lambda: f(0.3, a)), pa

    return invalid


def _valid_d_upper(draw):
    v = draw(speeds)
    out = atlas.D_upper(v)
    assert np.shape(out) == _shape(v) and np.all(np.isposinf(out))
    # below v = 0.24441 waves run ahead: a finite bound (docstring: D**(0.23) = 19.6)
    assert abs(float(atlas.D_upper(0.23)) - 19.6) < 0.05


def _valid_psi_structural(draw):
    v, tau, d = draw(speeds), draw(st.floats(0.05, 10.0)), draw(length)
    out = atlas.psi_structural(v, tau, d)
    assert out.shape == (_n(v), 1, 1) and _finite_or_inf(out)
    # d -> 0 is the incubation-time Psi (eq:itchain)
    small = atlas.psi_structural(v, tau, 1e-6)[:, 0, 0]
    ref = np.reshape(atlas.psi(np.atleast_1d(v), tau), -1)
    np.testing.assert_allclose(small, ref, rtol=1e-5)


def _invalid_structural(name):
    f = getattr(atlas, name)

    def invalid(draw):
        which = draw(st.sampled_from(["v", "tau", "d", "v*tau + d"]))
        v, tau, d = 0.3, 1.0, 0.5
        if which == "v":
            v = draw(bad_speed)
        elif which == "tau":
            tau = draw(bad_positive)
        elif which == "d":
            d = draw(bad_positive)
        else:  # the window and the length beyond the samples ahead of the tip
            v, tau, d = 0.7, 40.0, draw(st.floats(22.1, 100.0))
        return (lambda: f(v, tau, d)), which

    return invalid


def _valid_structural_admissible(draw):
    v, tau, d = draw(speeds), draw(positives), draw(lengths)
    out = atlas.structural_temporal_admissible(v, tau, d)
    assert out.dtype == bool and out.shape == (_n(v), _n(tau), _n(d))


def _valid_v_min_incubation(draw):
    tau = draw(positives)
    out = atlas.v_min_incubation(tau, v=list(SPEEDS))
    # every speed of SPEEDS is brittle-admissible (tau* = 0): the slowest is admitted
    assert np.shape(out) == _shape(tau)
    np.testing.assert_array_equal(out, SPEEDS[0])


def _invalid_v_min_incubation(draw):
    which = draw(st.sampled_from(["tau", "v", "tol", "exact"]))
    f = atlas.v_min_incubation
    if which == "tau":
        t = draw(bad_positive)
        return (lambda: f(t, v=list(SPEEDS))), "tau"
    if which == "v":
        v = draw(st.one_of(bad_speed, st.just([0.5, 0.3])))
        return (lambda: f(1.0, v=v)), "v"
    if which == "tol":
        t = draw(st.one_of(bad_positive, st.floats(0.1, 10.0)))
        return (lambda: f(1.0, v=list(SPEEDS), exact=True, tol=t)), "tol"
    e = draw(st.sampled_from(["yes", 1, None, 0.0]))
    return (lambda: f(1.0, v=list(SPEEDS), exact=e)), "exact"


def _valid_min_speed():
    assert atlas.MIN_SPEED == 0.005
    assert np.isfinite(atlas.energy_ratio(atlas.MIN_SPEED))  # the lowest speed is valid
    try:
        atlas.energy_ratio(0.99 * atlas.MIN_SPEED)
    except ValueError as exc:  # below it: refused, naming the bound
        return "low-speed limit 0.005" in str(exc)
    return False


def _valid_lattice(draw):
    gamma, beta = draw(st.floats(-0.24, 1.0)), draw(st.floats(0.05, 20.0))
    lat = atlas.chain(gamma, beta)
    assert isinstance(lat, atlas.Lattice) and hash(lat) == hash(atlas.chain(gamma, beta))
    assert (lat.gamma, lat.beta) == (gamma, beta)
    assert atlas.lattice_from_mapping(lat.to_mapping()) == lat
    # Slepyan's chain is the default lattice of every solver function
    assert atlas.chain() == atlas.lattice_from_mapping({})
    v = draw(speed)
    assert float(atlas.energy_ratio(v, lattice=atlas.chain())) == float(atlas.energy_ratio(v))


def _valid_strip(draw):
    rows, beta = draw(st.integers(1, 20)), draw(st.floats(0.05, 20.0))
    lat = atlas.strip(rows, beta)
    assert isinstance(lat, atlas.Lattice) and (lat.rows, lat.beta) == (rows, beta)
    assert atlas.lattice_from_mapping({"name": "strip", "rows": rows, "beta": beta}) == lat
    assert len(lat.components) == rows and lat.c == 1.0


def _invalid_strip(draw):
    which = draw(st.sampled_from(["rows", "beta"]))
    if which == "rows":
        n = draw(st.sampled_from([0, 21, 2.5, "3", True, None, -1]))
        return (lambda: atlas.strip(n)), "rows"
    b = draw(bad_positive)
    return (lambda: atlas.strip(2, b)), "beta"


def _valid_lattice_from_mapping(draw):
    m = draw(
        st.sampled_from(
            [
                {},
                {"gamma": 0.1},
                {"name": "chain", "beta": 2.0},
                {"name": "strip", "rows": 4},
                {"name": "strip", "rows": 2, "beta": 0.5},
            ]
        )
    )
    lat = atlas.lattice_from_mapping(m)
    assert atlas.lattice_from_mapping(lat.to_mapping()) == lat
    assert all(lat.to_mapping()[k] == val for k, val in m.items())


def _invalid_lattice_from_mapping(draw):
    m = draw(
        st.sampled_from(
            [
                {"name": "honeycomb"},
                {"name": "chain", "rows": 3},
                {"gama": 0.1},
                {"name": "strip"},
                {"name": 5},
                "chain",
                None,
            ]
        )
    )
    return (lambda: atlas.lattice_from_mapping(m)), "lattice"


def _valid_displacement(draw):
    v = draw(speed)
    eta = draw(st.lists(st.floats(-20, 40), min_size=1, max_size=4))
    # the chain has one component, u = w
    np.testing.assert_array_equal(atlas.displacement(v, eta, "u"), atlas.profile(v, eta))
    lat = atlas.strip(2)
    out = atlas.displacement(v, eta, draw(st.sampled_from(["row1", "row2", 1, 2])), lattice=lat)
    assert np.shape(out) == (len(eta),) and np.all(np.isfinite(out))


def _invalid_displacement(draw):
    which = draw(st.sampled_from(["component", "v"]))
    if which == "component":
        c = draw(st.sampled_from(["row3", 0, 3, None, 1.5]))
        return (lambda: atlas.displacement(0.5, [0.0], c, lattice=atlas.strip(2))), "component"
    v = draw(bad_speed)
    return (lambda: atlas.displacement(v, [0.0], "u")), "v"


def _invalid_lattice(draw):
    which = draw(st.sampled_from(["gamma", "beta", "name", "lattice"]))
    if which == "gamma":
        g = draw(
            st.one_of(
                bad_positive.filter(lambda x: not isinstance(x, float)),
                st.floats(max_value=-0.25),
                st.sampled_from([math.nan, math.inf]),
            )
        )
        return (lambda: atlas.chain(g, 1.0)), "gamma"
    if which == "beta":
        b = draw(bad_positive)
        return (lambda: atlas.chain(0.0, b)), "beta"
    if which == "name":
        n = draw(st.sampled_from(["square", "", 5, None]))
        return (lambda: atlas.lattice_from_mapping({"name": n})), "name"
    lat = draw(bad_lattice)
    f = draw(
        st.sampled_from(
            [
                atlas.energy_ratio,
                atlas.tip_slope,
                atlas.peak_ahead,
                atlas.far_field,
                atlas.brittle_admissible,
            ]
        )
    )
    return (lambda: f(0.3, lattice=lat)), "lattice"


def _valid_query(draw):
    v = draw(speed)
    crit = draw(st.sampled_from(["brittle", "incubation", "tuler_butcher"]))
    par = {
        "incubation": {"tau": draw(st.floats(0.05, 10.0))},
        "tuler_butcher": {"D": draw(st.floats(0.005, 1.0))},
    }.get(crit, {})
    r = atlas.query(v, crit, exact=True, **par)
    assert isinstance(r, atlas.QueryResult) and r.source == "exact"
    ref, adm = {
        "brittle": (1.0, atlas.brittle_admissible(v)),
        "incubation": (
            atlas.psi(v, par.get("tau", 1.0)),
            atlas.incubation_admissible(v, par.get("tau", 1.0)),
        ),
        "tuler_butcher": (
            atlas.lambda_(v, par.get("D", 0.1)),
            atlas.tuler_butcher_admissible(v, par.get("D", 0.1)),
        ),
    }[crit]
    # the exact answer samples the profile at step 1/1024, the public functions at 1/256:
    # they agree to the latter's documented accuracy (README "Accuracy": Psi 6e-8, Lambda 8e-7)
    assert r.ratio == pytest.approx(float(ref), abs=1e-6)
    assert r.opening == pytest.approx(1.0 / r.ratio, rel=1e-12)
    assert r.admissible == bool(adm) and r.parameters == par
    assert set(r.force) == set(atlas.LOAD_CASES)
    for load, f in r.force.items():  # F/(k u_s) = force_ratio/ratio
        assert f == pytest.approx(float(atlas.force_ratio(v, load)) / r.ratio, rel=1e-9)
    return r


def _invalid_query(draw):
    which = draw(st.sampled_from(["v", "criterion", "load", "tau", "D"]))
    f = atlas.query
    if which == "v":
        v = draw(bad_speed)
        return (lambda: f(v, exact=True)), "v"
    if which == "criterion":
        c = draw(bad_text.filter(lambda x: x is not None))
        return (lambda: f(0.3, c, exact=True)), "criterion"
    if which == "load":
        ld = draw(bad_text.filter(lambda x: x is not None))
        return (lambda: f(0.3, "incubation", ld, exact=True, tau=1.0)), "load"
    p = draw(bad_positive)
    if which == "tau":
        return (lambda: f(0.3, "incubation", exact=True, tau=p)), "tau"
    return (lambda: f(0.3, "tuler_butcher", exact=True, D=p)), "D"


def _valid_query_result(draw):
    r = _valid_query(draw)
    d = r.to_dict()
    assert set(d) == {
        "criterion",
        "v",
        "parameters",
        "opening",
        "ratio",
        "force",
        "admissible",
        "error_estimate",
        "source",
        "note",
        "lattice",
        "lattice_label",
    }
    assert d["ratio"] == r.ratio and isinstance(d["admissible"], bool)
    with pytest.raises(AttributeError):  # frozen
        r.ratio = 2.0  # type: ignore[misc]


#: synthetic measurements (v, F/k) of an incubation-time chain: tau = 2, u_s = 0.7, the
#: model F/k = u_s force_ratio(v)/Psi(v, tau) exactly, 1 % errors given
FIT_SPEEDS = np.array([0.3, 0.4, 0.5, 0.6, 0.7])


def _fit_data(tau=2.0, us=0.7):
    psi = atlas.psi(FIT_SPEEDS, tau)
    F = us * atlas.force_ratio(FIT_SPEEDS) / psi
    return F, 0.01 * F


def _valid_fit(draw):
    tau = draw(st.sampled_from([1.0, 2.0, 4.0]))
    F, err = _fit_data(tau)
    res, curve = atlas.fit(FIT_SPEEDS, F, err, criterion="incubation", with_curve=False)
    assert curve is None and res.parameter == "tau" and res.n_points == FIT_SPEEDS.size
    # exact data: the fit returns the parameters that made them, inside their intervals
    assert res.value == pytest.approx(tau, rel=1e-4) and res.us == pytest.approx(0.7, rel=1e-4)
    assert res.ci_low <= res.value <= res.ci_high
    assert res.us_ci_low <= res.us <= res.us_ci_high
    assert res.chi2 == pytest.approx(0.0, abs=1e-6)


def _invalid_fit(draw):
    which = draw(st.sampled_from(["speed", "force", "force_error", "criterion", "load", "us"]))
    F, err = _fit_data()
    v, kw = FIT_SPEEDS, {"with_curve": False}
    if which == "speed":
        v = draw(
            st.sampled_from(
                [[0.3, 0.4, 0.5, 0.6, 1.2], "0.3", None, [0.3, 0.4, 0.5, 0.6, math.nan]]
            )
        )
    elif which == "force":
        F = draw(st.sampled_from([-F, [1.0, 2.0], "1", [math.nan] * 5, None]))
    elif which == "force_error":
        err = draw(st.sampled_from([-err, err[:2], [math.inf] * 5, "0.01"]))
    elif which == "criterion":
        kw["criterion"] = draw(st.sampled_from(["nosuch", 5, ""]))
    elif which == "load":
        kw["load"] = draw(bad_text.filter(lambda x: x is not None))
    else:
        kw["us"] = draw(st.one_of(bad_positive.filter(lambda x: x is not None)))
    return (lambda: atlas.fit(v, F, err, **kw)), which


def _valid_link_strength(draw):
    v = draw(speed)
    rho = atlas.link_strength_needed(v)
    # the far field alone needs rho* >= B/u0 >= 1.118 (docs/science.md note 15); 1.5585 at v = 0.5
    assert np.ndim(rho) == 0 and 1.118 < float(rho) < 10.0
    assert abs(float(atlas.link_strength_needed(0.5)) - 1.5585) < 1e-4
    tau = draw(st.lists(st.floats(0.05, 10.0), min_size=1, max_size=3))
    out = atlas.link_strength_needed(v, "incubation", tau=tau)
    assert np.shape(out) == (len(tau),) and np.all(out > 1.118)


def _invalid_link_strength(draw):
    which = draw(st.sampled_from(["v", "criterion", "tau"]))
    f = atlas.link_strength_needed
    if which == "v":
        v = draw(st.one_of(bad_speed, st.just([0.3, 0.5])))  # one speed only
        return (lambda: f(v)), "v"
    if which == "criterion":
        c = draw(bad_text)
        return (lambda: f(0.3, c)), "criterion"
    t = draw(bad_positive)
    return (lambda: f(0.3, "incubation", tau=t)), "tau"


TABLE: dict[str, Entry] = {
    "__version__": constant(lambda: re.fullmatch(r"\d+\.\d+\.\d+", atlas.__version__)),
    "DEFAULT_LOAD": constant(lambda: atlas.DEFAULT_LOAD in atlas.LOAD_CASES),
    "LOAD_CASES": constant(lambda: all(isinstance(x, str) for x in atlas.LOAD_CASES)),
    "LOAD_DESCRIPTIONS": constant(lambda: set(atlas.LOAD_DESCRIPTIONS) == set(atlas.LOAD_CASES)),
    "AccuracyError": constant(_error_classes),
    "AccuracyWarning": constant(_error_classes),
    "SolverError": constant(_error_classes),
    "RadiatedWaves": Entry(_valid_waves, None),
    "Resolution": Entry(_valid_resolution, _invalid_resolution),
    "admissible_intervals": Entry(_valid_intervals, _invalid_intervals),
    "v_min": Entry(_valid_v_min, _invalid_v_min),
    "ramp_failure_time": Entry(_valid_ramp, _invalid_ramp),
    "profile": Entry(_valid_profile, _invalid_profile),
    "profile_integral": Entry(_valid_integral, _invalid_integral),
    "profile_summary": Entry(_valid_summary, _invalid_summary),
    "force_ratio": Entry(_valid_force_ratio, _invalid_force_ratio),
    "brittle_threshold": Entry(_valid_threshold, _invalid_threshold),
    "steady_state": Entry(_valid_steady, _invalid_steady),
    "real_roots": Entry(_valid_real_roots, _invalid_real_roots),
    "radiated_waves": Entry(_valid_waves, speed_fn("radiated_waves").invalid),
    "far_field": Entry(_valid_far_field, speed_fn("far_field").invalid),
    **{
        n: speed_fn(n)
        for n in (
            "energy_ratio",
            "energy_ratio_numeric",
            "tip_slope",
            "peak_ahead",
            "brittle_admissible",
            "D_star",
            "tau_star",
        )
    },
    **{n: grid_fn(n, "tau") for n in ("psi", "incubation_admissible", "incubation_opening")},
    **{
        n: grid_fn(n, "D") for n in ("lambda_", "tuler_butcher_admissible", "tuler_butcher_opening")
    },
    "incubation_force": grid_fn("incubation_force", "tau", extra=("remote_point_force",)),
    "tuler_butcher_force": grid_fn("tuler_butcher_force", "D", extra=("incident_wave",)),
    "D_upper": Entry(_valid_d_upper, speed_fn("D_upper").invalid),
    "D_star_generalised": Entry(
        _valid_d_star_generalised,
        _two_par_invalid("D_star_generalised", "p", exponents, bad_exponent),
    ),
    "D_upper_generalised": Entry(
        _valid_d_upper_generalised,
        _two_par_invalid("D_upper_generalised", "p", exponents, bad_exponent),
    ),
    "lambda_generalised": Entry(
        _valid_lambda_generalised,
        grid3_fn(
            "lambda_generalised", (("D", positives, bad_positive), ("p", exponents, bad_exponent))
        ).invalid,
    ),
    "psi_structural": Entry(_valid_psi_structural, _invalid_structural("psi_structural")),
    "structural_temporal_admissible": Entry(
        _valid_structural_admissible, _invalid_structural("structural_temporal_admissible")
    ),
    "v_min_incubation": Entry(_valid_v_min_incubation, _invalid_v_min_incubation),
    "MIN_SPEED": constant(_valid_min_speed),
    "Lattice": Entry(_valid_lattice, _invalid_lattice),
    "chain": Entry(_valid_lattice, _invalid_lattice),
    "strip": Entry(_valid_strip, _invalid_strip),
    "lattice_from_mapping": Entry(_valid_lattice_from_mapping, _invalid_lattice_from_mapping),
    "displacement": Entry(_valid_displacement, _invalid_displacement),
    "query": Entry(_valid_query, _invalid_query),
    "QueryResult": Entry(_valid_query_result, None),
    "fit": Entry(_valid_fit, _invalid_fit),
    "link_strength_needed": Entry(_valid_link_strength, _invalid_link_strength),
}

PUBLIC_ERRORS = (ValueError, atlas.SolverError)


def test_the_table_covers_every_public_name():
    missing = sorted(set(atlas.__all__) - set(TABLE))
    stale = sorted(set(TABLE) - set(atlas.__all__))
    assert not missing, f"add input generators for the new public names {missing}"
    assert not stale, f"names no longer exported: {stale}"


@pytest.mark.parametrize("name", sorted(TABLE))
@settings(max_examples=12)
@given(data=st.data())
def test_valid_inputs_give_documented_values(name, data):
    result = TABLE[name].valid(data.draw)
    if TABLE[name].invalid is None and result is not None and not callable(result):
        assert result  # constants: the check returns a truthy value


def _assert_refused(call, arg):
    try:
        call()
    except PUBLIC_ERRORS as exc:
        cls = type(exc)
        assert not cls.__name__.startswith("_"), f"private error class {cls!r}"
        assert cls.__module__ == "builtins" or cls.__module__.startswith("atlas"), cls
        msg = str(exc)
        assert re.search(rf"(?<![A-Za-z_]){re.escape(arg)}(?![A-Za-z_])", msg), (arg, msg)
        return
    except Exception as exc:  # TypeError, AttributeError, numpy errors: not a clear message
        name = type(exc).__name__
        raise AssertionError(f"{name} instead of ValueError naming {arg}: {exc}") from exc
    raise AssertionError(f"accepted an invalid {arg}")


@pytest.mark.parametrize("name", sorted(n for n, e in TABLE.items() if e.invalid))
@settings(max_examples=25)
@given(data=st.data())
def test_invalid_inputs_raise_value_error_naming_the_argument(name, data):
    call, arg = TABLE[name].invalid(data.draw)
    _assert_refused(call, arg)


# ---- the pipeline-facing *_from_samples functions -------------------------------------------
@pytest.fixture(scope="module")
def samp():
    return samples_mod.ahead_samples(0.3)


@given(tau=bad_positive)
@settings(max_examples=25)
def test_from_samples_refuse_bad_tau(samp, tau):
    _assert_refused(lambda: incubation_from_samples(samp, tau), "tau")
    _assert_refused(lambda: psi_from_samples(samp, tau), "tau")


@given(D=bad_positive)
@settings(max_examples=25)
def test_from_samples_refuse_bad_D(samp, D):  # noqa: N802, N803 - the paper's symbol
    _assert_refused(lambda: tuler_butcher_from_samples(samp, D), "D")


@pytest.mark.parametrize("bad", [None, 0.3, {"w": [1.0]}, np.ones(5)])
def test_from_samples_refuse_what_is_not_samples(bad):
    _assert_refused(lambda: incubation_from_samples(bad, 1.0), "s")
    _assert_refused(lambda: tuler_butcher_from_samples(bad, 0.1), "s")


@pytest.mark.parametrize(
    ("step", "extent", "arg"),
    [
        (0.0, 2.0, "step"),
        (-0.25, 2.0, "step"),
        (math.nan, 2.0, "step"),
        (0.25, 0.3, "extent"),
        (0.25, -1.0, "extent"),
    ],
)
def test_samples_from_state_refuses_bad_sampling(step, extent, arg):
    st_ = atlas.steady_state(0.3)
    _assert_refused(lambda: samples_from_state(st_, step, extent), arg)


def test_psi_and_incubation_admissible_share_the_window_bound():
    # the public functions sample w to atlas.steady.samples.EXTENT; the far-field check uses the
    # last 10 spacings, so the longest window is EXTENT - 10 (the bound both must enforce)
    assert MAX_WINDOW == samples_mod.EXTENT - 10.0


@given(v=speed, factor=st.floats(0.5, 1.5))
@settings(max_examples=20)
def test_psi_and_incubation_admissible_agree_on_valid_v_tau(v, factor):
    tau = factor * MAX_WINDOW / v
    outcomes = []
    for f in (atlas.psi, atlas.incubation_admissible, atlas.incubation_force):
        try:
            f(v, tau)
            outcomes.append("ok")
        except ValueError as exc:
            assert "v*tau" in str(exc)
            outcomes.append("refused")
    assert len(set(outcomes)) == 1, outcomes
    assert outcomes[0] == ("ok" if v * tau <= MAX_WINDOW else "refused")


# ---- the other names exported by atlas.criteria ----------------------------------------------
@pytest.mark.parametrize(
    ("call", "arg"),
    [
        (lambda: criteria_mod.overstretch_integral(0.3, "x"), "lam"),
        (lambda: criteria_mod.overstretch_integral(0.3, math.nan), "lam"),
        (lambda: criteria_mod.overstretch_integral(0.3, -1.0), "lam"),
        (lambda: criteria_mod.overstretch_integral("0.3", 1.0), "v"),
        (lambda: criteria_mod.failure_time_quadrature("bogus", 1.0), "criterion"),
        (lambda: criteria_mod.failure_time_quadrature("incubation", -1.0, tau=1.0), "r"),
        (lambda: criteria_mod.failure_time_quadrature("incubation", 1.0), "tau"),
        (lambda: criteria_mod.failure_time_quadrature("tuler_butcher", 1.0, D=math.nan), "D"),
        (lambda: criteria_mod.failure_time_quadrature("brittle", [1.0, 2.0]), "r"),
        (lambda: criteria_mod.paper_tb_ramp_time(-1.0, D=1.0), "r"),
        (lambda: criteria_mod.paper_tb_ramp_time(1.0, D="1"), "D"),
        (lambda: criteria_mod.incubation_table(0.3, [1.0, math.nan]), "tau"),
        (lambda: criteria_mod.tuler_butcher_table("0.3", 1.0), "v"),
        (lambda: criteria_mod.ahead_samples("0.3"), "v"),
        (lambda: criteria_mod.ahead_samples([0.3, 0.4]), "v"),
        (lambda: criteria_mod.get_criterion(5), "criterion"),
    ],
)
def test_criteria_module_functions_refuse_bad_input(call, arg):
    _assert_refused(call, arg)


def test_single_bond_quadrature_agrees_with_the_closed_forms():
    # independent methods (quad + brentq vs eq:itor0 / eq:TBcrit0), 1e-9 relative as in
    # tests/criteria/test_single_bond.py; here it guards that the validators pass valid input
    # through
    for crit, kw in (("brittle", {}), ("incubation", {"tau": 2.0}), ("tuler_butcher", {"D": 0.3})):
        q = criteria_mod.failure_time_quadrature(crit, 0.7, 1.3, **kw)
        c = float(atlas.ramp_failure_time(crit, 0.7, 1.3, **kw))
        assert abs(q - c) < 1e-9 * c


def test_an_unresolvable_double_root_raises_the_public_solver_error(monkeypatch):
    import atlas.solver.wiener_hopf as wh

    def on_a_double_root(v, res, lattice=None):  # every nudged speed fails too: the last resort
        raise wh._DoubleRoot(f"kernel index is not zero at v={v}")

    monkeypatch.setattr(wh, "_steady_state_cached", on_a_double_root)
    with pytest.raises(atlas.SolverError) as exc:
        atlas.steady_state(0.3)
    assert type(exc.value) is atlas.SolverError and "v=0.3" in str(exc.value)

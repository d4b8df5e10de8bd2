"""Every public name validates its inputs (issue 13, item 8).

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
from atlas import samples as samples_mod
from atlas.criteria import (
    incubation_from_samples,
    psi_from_samples,
    samples_from_state,
    tuler_butcher_from_samples,
)
from atlas.parameters import MAX_WINDOW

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
    "0.3", b"0.3", None, True, False, 0.3 + 0j, ["0.3", 0.5], [True, False], {"v": 0.3},
    object(),
]
_BAD_SHAPE = [[], [[0.3]], [[0.3, 0.5], [0.4, 0.6]]]
bad_speed = st.one_of(
    st.sampled_from(_NOT_NUMBER + _BAD_SHAPE + [math.nan, math.inf, -math.inf, 0.0, 1.0,
                                                [0.3, math.nan], [0.5, 1.2], [-0.1, 0.5]]),
    st.floats(max_value=0.0), st.floats(min_value=1.0), st.text(max_size=3),
)
bad_positive = st.one_of(
    st.sampled_from(_NOT_NUMBER + _BAD_SHAPE + [math.nan, math.inf, 0.0, [1.0, math.nan],
                                                [1.0, -2.0]]),
    st.floats(max_value=0.0), st.text(max_size=3),
)
bad_text = st.one_of(st.sampled_from([None, 5, 1.5, True, b"x", ["remote_point_force"]]),
                     st.text(max_size=6).filter(lambda s: s not in atlas.LOAD_CASES))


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
        which = draw(st.sampled_from(["v", par] + (["load"] if extra else [])
                                     + (["v*tau"] if par == "tau" else [])))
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
    v = np.sort(np.array(draw(st.lists(st.floats(0.01, 0.99), min_size=n, max_size=n,
                                       unique=True))))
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
    m = np.array(draw(st.lists(st.lists(st.booleans(), min_size=npar, max_size=npar),
                               min_size=nv, max_size=nv)))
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
    eta = draw(st.one_of(st.floats(-20, 40), st.lists(st.floats(-20, 40), min_size=1,
                                                       max_size=4)))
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
        e = draw(st.one_of(st.sampled_from(_NOT_NUMBER + _BAD_SHAPE + [math.nan, math.inf]),
                           st.text(max_size=2)))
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
    # README science note 1: 0.274137 both ways, agreeing to 1e-7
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
    key = draw(st.sampled_from(["xi_min", "k_over_v", "period_min", "decay_periods", "beta",
                                "keep", "max_points", "order"]))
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
    **{n: speed_fn(n) for n in ("energy_ratio", "energy_ratio_numeric", "tip_slope",
                                "peak_ahead", "brittle_admissible", "D_star", "tau_star")},
    **{n: grid_fn(n, "tau") for n in ("psi", "incubation_admissible", "incubation_opening")},
    **{n: grid_fn(n, "D") for n in ("lambda_", "tuler_butcher_admissible",
                                    "tuler_butcher_opening")},
    "incubation_force": grid_fn("incubation_force", "tau", extra=("remote_point_force",)),
    "tuler_butcher_force": grid_fn("tuler_butcher_force", "D", extra=("incident_wave",)),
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


@pytest.mark.parametrize(("step", "extent", "arg"), [(0.0, 2.0, "step"),
                                                     (-0.25, 2.0, "step"),
                                                     (math.nan, 2.0, "step"),
                                                     (0.25, 0.3, "extent"),
                                                     (0.25, -1.0, "extent")])
def test_samples_from_state_refuses_bad_sampling(step, extent, arg):
    st_ = atlas.steady_state(0.3)
    _assert_refused(lambda: samples_from_state(st_, step, extent), arg)


def test_psi_and_incubation_admissible_share_the_window_bound():
    # the public functions sample w to atlas.samples.EXTENT; the far-field check uses the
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
    # tests/test_single_bond.py; here it guards that the validators pass valid input through
    for crit, kw in (("brittle", {}), ("incubation", {"tau": 2.0}), ("tuler_butcher",
                                                                      {"D": 0.3})):
        q = criteria_mod.failure_time_quadrature(crit, 0.7, 1.3, **kw)
        c = float(atlas.ramp_failure_time(crit, 0.7, 1.3, **kw))
        assert abs(q - c) < 1e-9 * c


def test_an_unresolvable_double_root_raises_the_public_solver_error(monkeypatch):
    import atlas.wiener_hopf as wh

    def on_a_double_root(v, res):  # every nudged speed fails too: the last resort
        raise wh._DoubleRoot(f"kernel index is not zero at v={v}")

    monkeypatch.setattr(wh, "_steady_state_cached", on_a_double_root)
    with pytest.raises(atlas.SolverError) as exc:
        atlas.steady_state(0.3)
    assert type(exc.value) is atlas.SolverError and "v=0.3" in str(exc.value)

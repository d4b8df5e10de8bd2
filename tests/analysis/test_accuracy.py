"""Error estimates that bound the error: every ratio ``atlas query`` returns lies within its
error estimate of an independent value.

The independent values are quadratures of the exact profile, never the criteria's sampled
rules: Psi = W(v tau)/(v tau) from the closed-form W (``atlas.profile_integral``); Lambda of
(generalised) Tuler-Butcher by an adaptive quadrature of (w - Lambda)_+^p between the crossings
of w and Lambda (found to 1e-15 by root-finding) and a root-finder on Lambda; Psi_ST by one
quadrature of W(eta + d) - W(eta); a plug-in (the docs' Novozhilov criterion) by W(d)/d.
They share the Wiener-Hopf solution with the atlas, whose own error estimate (added to every
answer's) is the solver's to keep honest (tests/solver).

Covered: v from MIN_SPEED = 0.005 to 0.999, D from 1e-12 to 1, tau from 0.05 to 150, exponents
p = 1, 1.5, 3, exact answers and cube answers on and off the grid nodes.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.integrate import IntegrationWarning, quad
from scipy.optimize import brentq

import atlas
from atlas.analysis.accuracy import (
    P_MAX,
    ROUNDOFF,
    SAFETY,
    evaluate_with_error,
    richardson_error,
)
from atlas.analysis.query import query
from tests.analysis.test_query import ask_cubes


# ---- independent values ----------------------------------------------------------------------
def psi_reference(v: float, tau: float) -> float:
    L = v * tau
    return float(atlas.profile_integral(v, [L])[0]) / L


def lambda_reference(v: float, D: float, p: float = 2.0, extent: float = 40.0) -> float:
    """Lambda solving int_0^inf (w - Lambda)_+^p d eta = v D Lambda^p, by quadrature between
    the crossings of w and Lambda (w on a 1/4096 grid to find them, each refined by brentq)."""
    st = atlas.steady_state(v)
    eta = np.linspace(0.0, extent, int(extent * 4096) + 1)
    w = st.w(eta)

    def w_at(x: float) -> float:
        return float(st.w(np.array([x]))[0])

    def F(lam: float) -> float:
        above = w > lam
        cells = np.flatnonzero(np.diff(above.astype(np.int8)) != 0)
        edges = [brentq(lambda x: w_at(x) - lam, eta[i], eta[i + 1], xtol=1e-15) for i in cells]
        ends = ([0.0] if above[0] else []) + edges + ([extent] if above[-1] else [])
        return sum(
            quad(lambda x: max(w_at(x) - lam, 0.0) ** p, a, b, epsabs=1e-15, epsrel=1e-12)[0]
            for a, b in zip(ends[::2], ends[1::2], strict=True)
        )

    top = float(w.max())
    with warnings.catch_warnings():
        # (w - Lambda)_+^p has a singular derivative at the crossings for p < 2; quad's
        # warning there is about its own error estimate: the references agree with the
        # atlas' rules refined to step 1/4096 (tests below hold with margins of 2x or more)
        warnings.simplefilter("ignore", IntegrationWarning)
        return brentq(lambda lam: F(lam) - v * D * lam**p, 0.05, top * (1 - 1e-15), xtol=1e-15)


def psi_st_reference(v: float, tau: float, d: float) -> float:
    def W(x: float) -> float:
        return float(atlas.profile_integral(v, [x])[0])

    L = v * tau
    return quad(lambda e: W(e + d) - W(e), 0.0, L, epsabs=1e-16, epsrel=1e-14)[0] / (L * d)


def reference(criterion: str, v: float, params: dict) -> float:
    if criterion == "incubation":
        return psi_reference(v, params["tau"])
    if criterion == "tuler_butcher":
        return lambda_reference(v, params["D"])
    if criterion == "generalised_tuler_butcher":
        return lambda_reference(v, params["D"], params["p"])
    if criterion == "structural_temporal":
        return psi_st_reference(v, params["tau"], params["d"])
    raise AssertionError(criterion)


# ---- Richardson's estimate on known sequences -----------------------------------------------
@pytest.mark.parametrize("p", [1.0 / 3.0, 0.5, 1.0, 2.0, 4.0])
def test_richardson_bounds_a_sequence_of_known_order(p):
    """R(s) = R* + C s^p at s = 8, 4, 2, 1 (x 0.05): the estimate of the last level's error
    holds it, and is not vacuous (within SAFETY (2^4 - 1)/(2^P_MAX - 1) = 10 of it for the
    fastest order, which the clip at P_MAX = 2 slows down)."""
    s = 0.05 * np.array([8.0, 4.0, 2.0, 1.0])
    levels = 0.7 + 0.3 * s**p
    true = 0.3 * s[-1] ** p
    est = float(richardson_error(*levels))
    # plus the round-off allowance the estimate adds (ROUNDOFF times the value)
    bound = SAFETY * (2**4 - 1) / (2**P_MAX - 1) * true + ROUNDOFF * levels[-1]
    assert true <= est <= bound * (1 + 1e-12)


def test_an_accidental_zero_difference_still_reports_the_earlier_ones():
    """Levels whose last difference vanishes (an error changing sign): the earlier
    differences, carried to the finest level, keep the estimate away from zero."""
    est = float(richardson_error(1.0 + 4e-6, 1.0 + 1e-6, 1.0 - 1e-6, 1.0 - 1e-6))
    assert est > 1e-7


def test_non_finite_levels_give_an_infinite_estimate():
    est = richardson_error([1.0, np.nan], [1.0, 2.0], [1.0, 2.0], [1.0, 2.0])
    assert np.isfinite(est[0]) and np.isinf(est[1])


# ---- exact answers --------------------------------------------------------------------------
EXACT_CASES = [
    # v -> MIN_SPEED and v -> 1, short and long windows (v tau up to 45 of the 50 allowed)
    *[("incubation", v, {"tau": t}) for v in (0.005, 0.02, 0.3, 0.99, 0.999) for t in (0.05, 1.0)],
    ("incubation", 0.005, {"tau": 20.0}),
    ("incubation", 0.3, {"tau": 150.0}),
    ("incubation", 0.9, {"tau": 50.0}),
    # small D: the tip's overstretched stretch narrower than a sample step (Lambda ~ h^(1/3))
    *[("tuler_butcher", v, {"D": D}) for v in (0.3, 0.99) for D in (1e-12, 1e-8, 1e-4, 0.1, 1.0)],
    ("tuler_butcher", 0.9, {"D": 1e-12}),
    *[
        ("generalised_tuler_butcher", v, {"D": D, "p": p})
        for v in (0.3, 0.9)
        for p in (1.0, 1.5, 3.0)
        for D in (1e-8, 0.1)
    ],
    *[
        ("structural_temporal", v, {"tau": t, "d": d})
        for v in (0.02, 0.3, 0.9)
        for t, d in ((1.0, 0.5), (0.05, 2.0), (10.0, 0.25))
    ],
]


@pytest.mark.parametrize(("criterion", "v", "params"), EXACT_CASES, ids=str)
def test_exact_answers_hold_their_error_estimate(criterion, v, params):
    r = query(v, criterion, exact=True, **params)
    true = abs(r.ratio - reference(criterion, v, params))
    assert true <= r.error_estimate, (true, r.error_estimate)
    # and the estimate is useful: below 1e-5 on the default grids' ranges (D >= 0.005; the
    # largest, 6e-6, at v = MIN_SPEED, tau = 0.05: a window of 2.5e-4 spacings), below 1e-2 at
    # D = 1e-12 (measured there: 3e-5 to 4e-4, estimated 1.5e-4 to 1.1e-3)
    assert r.error_estimate < (1e-5 if params.get("D", 1.0) >= 5e-3 else 1e-2)


@pytest.mark.slow
@pytest.mark.parametrize("D", [1e-12, 1e-4, 1.0])
def test_exact_tuler_butcher_among_the_waves_ahead(D):
    """v = 0.02: undamped waves run ahead of the tip (many crossings of w and Lambda)."""
    r = query(0.02, "tuler_butcher", exact=True, D=D)
    assert abs(r.ratio - lambda_reference(0.02, D)) <= r.error_estimate


def test_the_reported_tuler_butcher_estimate_is_honest_now():
    """The report: TB at D = 1e-12 answered +-1e-6 (the floor), while the error is of order
    1e-4 (README: 7e-4 at D = 1e-10 on the cubes' samples)."""
    r = query(0.5, "tuler_butcher", exact=True, D=1e-12)
    true = abs(r.ratio - lambda_reference(0.5, 1e-12))
    assert 1e-5 < true <= r.error_estimate < 1e-2


# ---- cube answers ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def cubes(tmp_path_factory):
    return ask_cubes(tmp_path_factory.getbasetemp() / "ask")


def _grid(cubes, name):
    import xarray as xr

    with xr.open_dataset(cubes / f"{name}.nc") as ds:
        return {k: ds[k].values for k in ds.coords if k not in ("load",)}


CUBE_CRITERIA = {
    "incubation": ("tau",),
    "tuler_butcher": ("D",),
    "generalised_tuler_butcher": ("D", "p"),
    "structural_temporal": ("tau", "d"),
}


@pytest.mark.parametrize("criterion", list(CUBE_CRITERIA))
def test_cube_answers_hold_their_estimate(cubes, criterion):
    """Seeded points of each cube: 4 grid nodes, 8 cube speeds with parameters between their
    nodes (answered from the stored samples) and 4 speeds between the cube's (solved on its
    lattice). Against the exact answer (sampled 4 times finer, with its own estimate):
    |cube - exact| <= both estimates; from the cube the estimate is never 0.0 (before: exactly
    0.0 on the nodes of the generalised TB, structural-temporal and plug-in cubes)."""
    grid = _grid(cubes, criterion)
    rng = np.random.default_rng(sorted(CUBE_CRITERIA).index(criterion))
    for k in range(16):
        pt = {}
        for name in ("v", *CUBE_CRITERIA[criterion]):
            x = grid[name]
            node = k < 4 or (name == "v" and k < 12)
            if node:
                pt[name] = float(x[rng.integers(1, x.size - 1)])
            else:
                i = int(rng.integers(0, x.size - 1))
                pt[name] = float(x[i] + rng.uniform(0.2, 0.8) * (x[i + 1] - x[i]))
        v = pt.pop("v")
        c = query(v, criterion, cube_dir=cubes, **pt)
        e = query(v, criterion, exact=True, **pt)
        assert c.source == ("cube" if k < 12 else "exact"), (v, pt, c.note)
        assert abs(c.ratio - e.ratio) <= c.error_estimate + e.error_estimate, (v, pt)
        if c.source == "cube":
            assert 0.0 < c.error_estimate < 1e-4


def test_cube_answers_against_the_quadrature(cubes):
    """A few cube answers against the quadrature references directly."""
    for criterion, v, params in [
        ("incubation", 0.4, {"tau": 1.7}),
        ("tuler_butcher", 0.65, {"D": 0.27}),
        ("generalised_tuler_butcher", 0.55, {"D": 0.1, "p": 1.7}),
        ("structural_temporal", 0.7, {"tau": 1.3, "d": 0.5}),
        ("structural_temporal", 0.15, {"tau": 4.3, "d": 0.757}),  # waves ahead
    ]:
        c = query(v, criterion, cube_dir=cubes, **params)
        assert c.source == "cube"
        assert abs(c.ratio - reference(criterion, v, params)) <= c.error_estimate


NOVOZHILOV_TOML = """
criteria = ["novozhilov.py:NOVOZHILOV"]
loads = ["remote_point_force"]
[grid.v]
values = [0.3, 0.4, 0.5, 0.6, 0.7]
[grid.eta]
start = -4.0
stop = 8.0
step = 0.25
[grid.d]
values = [0.25, 0.5, 1.0, 2.0]
"""


def test_a_plug_in_answer_holds_its_estimate_on_a_node(tmp_path, capsys):
    """The docs' Novozhilov criterion (Psi_N = W(d)/d), built into a cube by `atlas run`: on a
    node and between the d nodes the estimate is positive and holds against W(d)/d."""
    from atlas.cli import commands as cli
    from atlas.criteria import get_criterion
    from tests.criteria.test_registry import doc_example

    (tmp_path / "novozhilov.py").write_text(doc_example())
    cfg = tmp_path / "n.toml"
    cfg.write_text(NOVOZHILOV_TOML)
    out = tmp_path / "cubes"
    assert cli.main(["run", "--config", str(cfg), "--output-dir", str(out), "--serial"]) == 0
    capsys.readouterr()
    crit = get_criterion(f"{tmp_path / 'novozhilov.py'}:NOVOZHILOV")
    for v, d in ((0.5, 1.0), (0.4, 0.7)):
        r = query(v, crit, cube_dir=out, d=d)
        assert r.source == "cube" and r.error_estimate > 0.0
        want = float(atlas.profile_integral(v, [d])[0]) / d
        assert abs(r.ratio - want) <= r.error_estimate


def test_the_estimate_adds_the_solvers_w_error():
    """evaluate_with_error adds the w error it is given, once, to every ratio."""
    from atlas.criteria import get_criterion
    from atlas.steady.samples import ahead_samples

    crit = get_criterion("incubation")
    s = ahead_samples(0.4)
    grid = {"tau": np.array([0.5, 1.0, 2.0])}
    _, base = evaluate_with_error(crit, s, grid)
    _, more = evaluate_with_error(crit, s, grid, w_error=1e-7)
    np.testing.assert_allclose(more - base, 1e-7, rtol=1e-12)


@pytest.mark.parametrize(
    "name, grid",
    [
        ("brittle", {}),
        ("incubation", {"tau": np.array([0.5, 1.0, 2.0])}),
        ("incubation_pseudo", {"tau": np.array([1.0])}),
        ("tuler_butcher", {"D": np.array([0.01, 0.3])}),
        ("generalised_tuler_butcher", {"D": np.array([0.01, 0.3]), "p": np.array([1.5, 3.0])}),
        ("structural_temporal", {"tau": np.array([0.5, 2.0]), "d": np.array([0.5, 1.0])}),
    ],
)
def test_the_coarse_levels_ratio_is_evaluates_ratio(name, grid):
    """Criterion.evaluate_ratio (the coarse strides' levels) gives evaluate's ratio bit for bit,
    and Criterion.evaluate_answer (a query's answer) its ratio and admissibility, on the full
    samples and on a stride (IT's ratio skips the window-mean screening and tau_star, its
    answer tau_star only), at a speed with waves ahead (0.2) and one without (0.4)."""
    from atlas.analysis.accuracy import strided
    from atlas.criteria import get_criterion
    from atlas.steady.samples import ahead_samples

    crit = get_criterion(name)
    grid = crit.validate_grid(grid) if crit.parameters else {}
    for v in (0.2, 0.4):
        for s in (ahead_samples(v), strided(ahead_samples(v), 4)):
            want = crit.evaluate(s, grid)
            ratio = np.asarray(want.ratio, dtype=float)
            assert np.array_equal(crit.evaluate_ratio(s, grid), ratio, equal_nan=True)
            answer = crit.evaluate_answer(s, grid)
            assert np.array_equal(np.asarray(answer.ratio, dtype=float), ratio, equal_nan=True)
            assert np.array_equal(answer.admissible, want.admissible)


def test_the_incubation_ratio_refuses_the_windows_its_evaluation_refuses():
    """A window v tau longer than the samples hold less the far-field margin: evaluate_ratio
    raises the ValueError that evaluate raises (the error estimate drops such a level), and
    a window that fits is accepted by both."""
    from atlas.criteria import get_criterion
    from atlas.steady.samples import ahead_samples

    crit = get_criterion("incubation")
    s = ahead_samples(0.4)
    top = (s.extent - 10.0) / s.v  # the longest tau (WINDOW_MARGIN = 10 spacings)
    for tau in (0.99 * top, 1.01 * top):
        grid = crit.validate_grid({"tau": np.array([1.0, tau])})
        try:
            want = crit.evaluate(s, grid).ratio
        except ValueError as exc:
            with pytest.raises(ValueError, match="v\\*tau must stay"):
                crit.evaluate_ratio(s, grid)
            assert "v*tau must stay" in str(exc)
            assert tau > top
        else:
            assert tau < top
            assert np.array_equal(crit.evaluate_ratio(s, grid), want)


# ---- next to the top speed: a refusal, never a value off by orders of magnitude -------------
def test_the_reported_answers_next_to_c_are_refused():
    """The report: atlas.psi(0.99999999999, 1.0) = 5.9e6, and `atlas query --v 0.99999999999
    --tau 1 --exact` printed 5918265 +- 6.4e+05 with status 0. Now the speed is above the
    lattice's documented top speed (0.9999 for Slepyan's chain, tests/solver/
    test_sound_speed.py): a ValueError from the public functions, one line and status 2 from
    the command, whose other lines are one-line warnings."""
    import contextlib
    import io

    from atlas.cli import commands as cli

    v = 0.99999999999
    with pytest.raises(ValueError, match="top speed 0.9999"):
        atlas.psi(v, 1.0)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        status = cli.main(["query", "--v", repr(v), "--tau", "1", "--exact"])
    lines = err.getvalue().splitlines()
    errors = [x for x in lines if x.startswith("atlas: error:")]
    assert status == 2 and len(errors) == 1, lines
    assert all(x.startswith("atlas: ") for x in lines), lines  # no two-line Python warnings


@pytest.mark.parametrize("v", [0.9998, 0.99989])
def test_answers_next_to_the_top_speed_hold_their_estimate(v):
    """The last supported speeds: the estimate holds the quadrature's error and the w error
    (the solver's estimate counts |w(0) - 1|; before: at v = 0.99998 the stored estimate said
    5.9e-6 while w(0) - 1 = 3.2e-5)."""
    from atlas.solver.wiener_hopf import steady_state

    dev = abs(float(steady_state(v).w(np.zeros(1))[0]) - 1.0)
    for criterion, params in (("incubation", {"tau": 1.0}), ("tuler_butcher", {"D": 0.1})):
        r = query(v, criterion, exact=True, **params)
        assert abs(r.ratio - reference(criterion, v, params)) <= r.error_estimate < 1e-4
        assert r.error_estimate >= dev

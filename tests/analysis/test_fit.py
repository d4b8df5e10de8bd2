"""Material characterisation (atlas.fit, ``atlas fit``): coverage, simulator data, warnings,
bad input.

Model F/k = u_s Phi_load(v)/R(v, theta); F/k in lattice spacings, v in v_c, tau and D in 1/v_c.
Coverage trials reuse one FitModel (R tabulated once on the data speeds).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import atlas
from atlas.analysis.fit import FitModel, fit, read_force_speed_csv
from atlas.cli import commands as cli

DATA = Path(__file__).parents[1] / "data"
SPEEDS = np.linspace(0.3, 0.8, 10)


def _coverage(criterion, true, us_true, *, errors_given, fix_us, trials=100):
    m = FitModel(criterion, SPEEDS)
    R = m._evaluate(np.array([true]))[0][:, 0]
    F = us_true * m.phi / R
    sig = 0.01 * F  # 1 % relative noise
    hit = hit_us = 0
    for seed in range(trials):
        rng = np.random.default_rng(seed)
        r = m.fit_data(
            F + rng.normal(0.0, sig), sig if errors_given else None, us_true if fix_us else None
        )
        hit += r.ci_low <= true <= r.ci_high
        if not fix_us:
            hit_us += r.us_ci_low <= us_true <= r.us_ci_high
    return hit, hit_us


@pytest.mark.parametrize(
    ("criterion", "true", "errors_given", "fix_us", "measured"),
    [
        ("incubation", 2.0, True, False, (95, 94)),
        ("tuler_butcher", 0.1, True, False, (94, 94)),
        ("incubation", 2.0, False, True, (96, None)),
        ("tuler_butcher", 0.1, False, False, (93, 93)),
    ],
)
def test_interval_covers_the_true_parameter(criterion, true, errors_given, fix_us, measured):
    # synthetic data from the atlas (u_s = 0.7, 10 speeds 0.3..0.8, 1 % Gaussian noise, seeds
    # 0..99): a 95 % interval must hold the truth in >= 90 trials (binomial: P(<= 89 | 0.95)
    # = 1.1 %). Measured coverage in the parametrisation (tau/D, u_s).
    hit, hit_us = _coverage(criterion, true, 0.7, errors_given=errors_given, fix_us=fix_us)
    assert hit >= 90
    assert hit == measured[0]  # deterministic seeds: a change of the estimator shows here
    if not fix_us:
        assert hit_us >= 90


@pytest.mark.slow
def test_coverage_with_data_reaching_into_the_non_admissible_range():
    """The report: IT tau = 3, 8 speeds 0.15..0.6, 1 % noise; the interval missed the truth in
    4 of 26 seeds (85 %) because it used the point at v = 0.15, not admissible at tau = 3.
    Quick variant of the 200-trial study of ``make bench`` (benchmarks/queries.py
    fit_coverage: 189/200 = 94.5 % for tau, 94 % for u_s, target >= 93 %): seeds 0..39 give
    35 (deterministic: a change of the estimator shows here); the floor 34 is the binomial
    tail of a 95 % interval (P(<= 33 | 40, 0.95) = 0.3 %). Every fit leaves v = 0.15 out and
    every interval holds its value."""
    from benchmarks.queries import fit_coverage

    res = fit_coverage(40)
    assert res["left_out"] == 40 and res["held"] == 40
    assert round(40 * res["tau"]) >= 34 and round(40 * res["us"]) >= 34
    assert round(40 * res["tau"]) == 35


def test_simulated_chain_gives_back_its_tau_and_us():
    # time-domain chain (IT, tau = 1, u_s = 1, point force; N = 400, dt = 0.02 as in
    # tests/simulation/test_simulate.py, steady speeds within 3.3e-4 of the atlas): the joint fit
    # holds tau = 1 and u_s = 1 inside its intervals and within 1 % of them. The compiled engine
    # (the NumPy engine's failures bit for bit: tests/simulation/test_simulation_engines.py)
    # takes ~0.07 s a run where the NumPy engine takes ~2 s
    from atlas.simulation import simulate_chain

    quick = dict(
        n_masses=400, n0=40, dt=0.02, left_layer=15, right_layer=30, stop_margin=40, engine="auto"
    )
    forces = [2.0, 2.5, 3.0, 4.0]
    speeds = []
    for F in forces:
        o = simulate_chain(F, criterion="incubation", tau=1.0, **quick).observables()
        assert o["regime"] == "steady"
        speeds.append(o["speed"])
    r, _ = fit(speeds, forces, criterion="incubation", with_curve=False)
    assert r.ci_low <= 1.0 <= r.ci_high and r.value == pytest.approx(1.0, rel=1e-2)
    assert r.us_ci_low <= 1.0 <= r.us_ci_high and r.us == pytest.approx(1.0, rel=1e-2)
    assert r.warnings == []


def test_parameter_beyond_the_atlas_grid_is_solved_and_flagged():
    # true tau = 14 lies beyond the atlas grid (0.05..10): the fit extends the table exactly
    # (v tau <= 50 inside the samples) and warns; the truth is recovered within its interval
    v = np.linspace(0.3, 0.6, 8)
    F = 0.7 * atlas.force_ratio(v) / atlas.psi(v, 14.0)
    r, _ = fit(v, F, 0.005 * F, criterion="incubation", with_curve=False)
    assert any("beyond the atlas grid" in w for w in r.warnings)
    assert r.ci_low <= 14.0 <= r.ci_high
    assert r.value == pytest.approx(14.0, rel=1e-3)  # noiseless data: the table's resolution


def test_non_admissible_points_are_left_out_unless_kept():
    # the stored data set (IT tau = 2, u_s = 0.7, 1 % noise) has points at v = 0.12, 0.15, 0.2
    # below v_min(2) = 0.224 (docs/science.md note 5): non-admissible at the fitted tau. The
    # headline fit uses the 7 admissible points (the steady relation is the model only there), names
    # the others and gives the fit with them; --keep-non-admissible fits all 10
    v, F, err = read_force_speed_csv(DATA / "it_tau2_us07.csv")
    r, cv = fit(v, F, err, criterion="incubation")
    assert r.admissible == [False, False, False] + [True] * 7
    assert r.used == r.admissible and r.n_points == 7 and r.n_data == 10
    left = [w for w in r.warnings if "left out of the fit" in w]
    assert len(left) == 1 and "v = 0.12, 0.15, 0.2;" in left[0]
    assert "with them (--keep-non-admissible): tau = " in left[0]
    assert any("not one-to-one" in w for w in r.warnings)
    assert r.ci_low <= 2.0 <= r.ci_high and r.ci_low <= r.value <= r.ci_high
    assert not cv["admissible"][0] and cv["admissible"][-1]
    sub, _ = fit(v[3:], F[3:], err[3:], criterion="incubation", with_curve=False)
    # the same 7 points, fitted on a table over other speeds: equal to round-off (1e-12)
    assert [r.value, r.ci_low, r.ci_high] == pytest.approx(
        [sub.value, sub.ci_low, sub.ci_high], rel=1e-12
    )
    kept, _ = fit(v, F, err, criterion="incubation", keep_non_admissible=True, with_curve=False)
    assert kept.used == [True] * 10 and kept.n_points == 10
    assert any("kept (--keep-non-admissible)" in w for w in kept.warnings)
    assert f"tau = {kept.value:.6g} [{kept.ci_low:.6g}, {kept.ci_high:.6g}]" in left[0]


def test_noise_free_data_give_an_interval_that_holds_the_value():
    # the report: 1.9999993 against [1.99999999926, 2.0000000007]. Noise-free IT data (tau = 2,
    # u_s = 0.7): the value and both ends come from one function, the interval holds the
    # value, and the value is the truth to the table interpolation's accuracy (1e-9)
    v = np.linspace(0.3, 0.8, 10)
    F = 0.7 * atlas.force_ratio(v) / atlas.psi(v, 2.0)
    for err in (None, 0.01 * F):
        r, _ = fit(v, F, err, criterion="incubation", with_curve=False)
        assert r.ci_low <= r.value <= r.ci_high
        assert r.us_ci_low <= r.us <= r.us_ci_high
        assert r.value == pytest.approx(2.0, abs=1e-9)
        if err is None:  # no noise: the interval is as narrow as the numbers allow
            assert r.ci_high - r.ci_low < 1e-8


def test_repeated_speeds_are_tabulated_once():
    # 50 copies of a 10-point data set at the same 10 speeds (500 rows, 10 distinct speeds):
    # R is evaluated at the 10 speeds only; the value is that of one copy (weights scale; both
    # minima are refined to 1e-6 of their interval's half-width), the interval shrinks by
    # sqrt(50) to first order (known errors: chi^2 scales by 50)
    v = np.linspace(0.3, 0.8, 10)
    rng = np.random.default_rng(3)
    F = 0.7 * atlas.force_ratio(v) / atlas.psi(v, 2.0) * (1 + 0.01 * rng.standard_normal(10))
    one, _ = fit(v, F, 0.01 * F, criterion="incubation", with_curve=False)
    m = FitModel("incubation", np.tile(v, 50))
    assert m.distinct.size == 10 and m.R.shape[0] == 10
    many = m.fit_data(np.tile(F, 50), np.tile(0.01 * F, 50))
    assert many.n_speeds == 10 and many.n_points == 500 and len(many.residuals) == 500
    assert abs(many.value - one.value) <= 1e-5 * (many.ci_high - many.ci_low)
    width = (one.ci_high - one.ci_low) / (many.ci_high - many.ci_low)
    assert width == pytest.approx(np.sqrt(50), rel=0.05)


def test_cli_json_and_plot(tmp_path, capsys):
    png = tmp_path / "fit.png"
    assert (
        cli.main(
            [
                "fit",
                "--criterion",
                "tuler_butcher",
                str(DATA / "tb_D01_us05.csv"),
                "--json",
                "--plot",
                str(png),
            ]
        )
        == 0
    )
    d = json.loads(capsys.readouterr().out)
    assert {
        "criterion",
        "load",
        "parameter",
        "value",
        "ci_low",
        "ci_high",
        "us",
        "us_ci_low",
        "us_ci_high",
        "n_points",
        "residuals",
        "warnings",
    } <= set(d)
    assert d["parameter"] == "D" and d["n_points"] == 10 and len(d["residuals"]) == 10
    assert d["ci_low"] <= 0.1 <= d["ci_high"] and d["us_ci_low"] <= 0.5 <= d["us_ci_high"]
    assert png.stat().st_size > 10_000 and not list(tmp_path.glob(".*tmp"))
    assert (
        cli.main(
            [
                "fit",
                "--criterion",
                "tuler_butcher",
                "--us",
                "0.5",
                str(DATA / "tb_D01_us05.csv"),
                "--json",
            ]
        )
        == 0
    )
    d = json.loads(capsys.readouterr().out)
    assert "us" not in d and d["ci_low"] <= 0.1 <= d["ci_high"]


def test_brittle_fits_us_only_with_the_exact_quadratic_interval():
    # brittle data from u_s = 0.8: R = 1, chi^2 quadratic in u_s, so the interval is
    # u_s +- sqrt(3.841/sum w g^2) exactly; noiseless data give u_s to round-off
    v = np.array([0.3, 0.5, 0.7])
    F = 0.8 * atlas.force_ratio(v)
    r, _ = fit(v, F, 0.01 * F, criterion="brittle", with_curve=False)
    assert r.parameter is None and r.us == pytest.approx(0.8, rel=1e-12)
    g = np.asarray(atlas.force_ratio(v))
    half = np.sqrt(3.841458820694124 / np.sum(g * g / (0.01 * F) ** 2))
    assert r.us_ci_high - r.us == pytest.approx(half, rel=1e-9)


@pytest.mark.parametrize(
    ("name", "extra", "match"),
    [
        ("bad_empty.csv", [], "is empty"),
        ("bad_malformed.csv", [], "is not a number"),
        ("bad_headerless.csv", [], "header"),
        ("bad_missing_column.csv", [], "missing column 'force'"),
        ("bad_speed.csv", [], "speed must lie in the open interval (0, 1)"),
        ("bad_negative_force.csv", [], "force must be finite and > 0"),
        ("bad_too_few.csv", [], "cannot fit 2 parameter"),
        ("tb_D01_us05.csv", ["--criterion", "griffith"], "unknown criterion"),
        ("tb_D01_us05.csv", ["--load", "gravity"], "load must be one of"),
        ("tb_D01_us05.csv", ["--us", "-1"], "us must be finite and > 0"),
        ("tb_D01_us05.csv", ["--param", "D=0.1"], "nothing to fit"),
        ("missing.csv", [], "cannot read"),
    ],
)
def test_bad_input_one_line_exit_2_nothing_written(tmp_path, capsys, name, extra, match):
    png = tmp_path / "out.png"
    argv = ["fit", "--criterion", "tuler_butcher", str(DATA / name), "--plot", str(png), *extra]
    if "--criterion" in extra:
        argv = ["fit", str(DATA / name), "--plot", str(png), *extra]
    if "--param" in extra:
        argv += ["--us", "0.5"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err, err
    assert list(tmp_path.iterdir()) == []


def test_all_parameters_fixed_fits_us_at_that_ratio():
    # --param tau=2 leaves u_s only: R is Psi(v, 2), not 1; noiseless data give u_s exactly
    v = np.array([0.3, 0.5, 0.7])
    F = 0.6 * atlas.force_ratio(v) / atlas.psi(v, 2.0)
    r, _ = fit(v, F, 0.01 * F, criterion="incubation", params={"tau": 2.0}, with_curve=False)
    assert r.parameter is None and r.us == pytest.approx(0.6, rel=1e-6)  # samples vs closed W
    assert r.fixed_parameters == {"tau": 2.0}

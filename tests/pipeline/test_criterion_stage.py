"""The generic criterion stage (atlas/pipeline/stages/criterion.py) and what follows from a
declaration: it reproduces the former per-criterion stage code bit for bit, checks every evaluation,
and a two-parameter criterion with extras gets a consistent cube, admissibility summary, metadata
and figures with no edit outside its own object.

Profiles come from the profiles stage on 3 speeds (about a second).
"""

from __future__ import annotations

import numpy as np
import pytest

import atlas
from atlas.core.parallel import executor
from atlas.criteria import (
    Criterion,
    Evaluation,
    ExtraVariable,
    Parameter,
    incubation_from_samples,
    register,
    tuler_butcher_from_samples,
)
from atlas.criteria.incubation import psi_from_samples
from atlas.criteria.intervals import admissible_intervals
from atlas.cubes import schema as md
from atlas.cubes.io import ahead_step, sample_arrays, samples_from_rows
from atlas.pipeline.config import config_from_mapping, load_config, merge_config
from atlas.pipeline.runner import default_config_path
from atlas.pipeline.stages import admissibility, criterion, profiles
from atlas.pipeline.stages.criterion import check_evaluation

SPEEDS = [0.2, 0.5, 0.8]


class ScaledMean(Criterion):
    """A two-parameter test criterion: ratio = c W(d)/d (spatial mean scaled by c), admissible
    where the ratio exceeds the largest w ahead; extras over (v, c) and over v alone."""

    name, label, long_name = "scaled_mean", "SM", "scaled spatial mean"
    ratio_name, ratio_long_name = "Phi_SM", "scaled spatial-mean ratio"
    ratio_description = "c (1/d) int_0^d w d eta"
    admissible_description = "1 where the ratio exceeds sup of w ahead"
    parameters = (
        Parameter(
            "d", "structural length", "length d in lattice spacings", {"values": [0.5, 1.0, 2.0]}
        ),
        Parameter(
            "c",
            "scale",
            "dimensionless scale",
            {"values": [1.0, 1.05, 2.0]},
            lower=1.0,
            lower_closed=True,
            upper=5.0,
        ),
    )
    extra_variables = {
        "best": ExtraVariable("largest ratio over d", "max_d ratio", dims=("v", "c")),
        "flag": ExtraVariable("ratio above 1 somewhere", "any ratio > 1", dims=("v",), kind="mask"),
    }

    def evaluate(self, samples, grid):
        mean = psi_from_samples(samples, grid["d"] / samples.v)  # W(d)/d
        ratio = mean[:, None] * grid["c"][None, :]
        peak = max(float(np.max(samples.w[1:])), samples.far_sup)
        return Evaluation(
            ratio=ratio,
            admissible=ratio > peak,
            extras={"best": ratio.max(axis=0), "flag": np.bool_(ratio.max() > 1)},
        )


SCALED = register(ScaledMean())


def small_mapping(**extra):
    base = load_config(None, default=default_config_path()).to_mapping()
    base.pop("criteria")
    # keep the grids default.toml writes out; the resolved default also holds the declared
    # grids of its other criteria (p, d), which would shadow the declared
    # defaults of this module's test criteria (ScaledMean's d)
    base["grid"] = {k: g for k, g in base["grid"].items() if k in ("v", "eta", "tau", "D")}
    small = {
        "grid": {
            "v": {"values": SPEEDS},
            "eta": {"start": -4.0, "stop": 8.0, "step": 0.0625},
            "tau": {"values": [0.5, 2.0, 5.0]},
            "D": {"values": [0.01, 0.1, 0.5]},
        },
        "numerics": {"chunk_v": 2},
    }
    return merge_config(merge_config(base, small), extra)


@pytest.fixture(scope="module")
def built():
    config = config_from_mapping(
        small_mapping(criteria=["incubation", "tuler_butcher", "scaled_mean"])
    )
    with executor(serial=True) as ex:
        cubes = {"profiles": profiles.build(config, {}, ex)}
        for crit in config.cube_criteria:
            cubes[crit.name] = criterion.build(config, {"profiles": cubes["profiles"]}, ex, crit)
        cubes["admissibility"] = admissibility.build(config, cubes, ex)
    return config, cubes


def stored_samples(prof):
    arrays = sample_arrays(prof)
    return [
        samples_from_rows(*(a[i] for a in arrays), ahead_step(prof)) for i in range(prof["v"].size)
    ]


def test_generic_stage_reproduces_the_former_stage_code(built):
    """The former incubation/tuler_butcher stages looped over incubation_from_samples and
    tuler_butcher_from_samples; the generic stage gives the same bits, and opening/force are
    the same single divisions (u0/u_s = 1/ratio, F/(k u_s) = (F/(k u0))/ratio)."""
    config, cubes = built
    samples = stored_samples(cubes["profiles"])
    fr = cubes["profiles"]["force_ratio"].values
    psi, it_ok = zip(*(incubation_from_samples(s, config.tau) for s in samples), strict=True)
    lam, tb_ok, dstar = zip(
        *(tuler_butcher_from_samples(s, config.D) for s in samples), strict=True
    )
    inc, tb = cubes["incubation"], cubes["tuler_butcher"]
    np.testing.assert_array_equal(inc["Psi"].values, np.array(psi))
    np.testing.assert_array_equal(inc["admissible"].values, np.array(it_ok))
    np.testing.assert_array_equal(tb["Lambda"].values, np.array(lam))
    np.testing.assert_array_equal(tb["admissible"].values, np.array(tb_ok))
    np.testing.assert_array_equal(tb["D_star"].values, np.array(dstar))
    lam = np.array(lam)
    np.testing.assert_array_equal(tb["opening"].values, 1.0 / lam)
    np.testing.assert_array_equal(tb["force"].values, fr[:, None, :] / lam[:, :, None])
    psi = np.array(psi)
    pos = psi > 0
    np.testing.assert_array_equal(inc["opening"].values[pos], 1.0 / psi[pos])
    assert np.all(np.isinf(inc["opening"].values[~pos]))


def test_metadata_of_the_builtin_cubes_is_unchanged(built):
    """The attribute text the per-criterion tables had, now generated from the declarations."""
    _, cubes = built
    inc, tb = cubes["incubation"], cubes["tuler_butcher"]
    assert inc["force"].attrs["description"] == (
        "F/(k u_s) = force_ratio/Psi for each load case, eq:itforce; +inf where Psi <= 0"
    )
    assert inc["opening"].attrs["description"] == (
        "u0/u_s = 1/Psi, eq:uous; +inf where Psi <= 0 (the criterion is never met)"
    )
    assert inc["admissible"].attrs["long_name"] == "incubation-time admissibility"
    assert tb["opening"].attrs == {
        "long_name": "crack-tip opening u0/u_s (Tuler-Butcher)",
        "description": "u0/u_s = 1/Lambda",
        "units": "1",
        "units_scale": "u_s",  # the opening u0 in units of u_s
    }
    assert tb["force"].attrs["description"] == (
        "F/(k u_s) = force_ratio/Lambda for each load case, eq:TBforce"
    )
    assert inc["tau"].attrs["long_name"] == "incubation time"
    assert tb.attrs["numerics_Lambda_bisection_tolerance"] == 2.0**-60
    assert inc.attrs["numerics_method"].startswith("Psi = W(v tau)/(v tau)")


def test_two_parameter_criterion_cube(built):
    config, cubes = built
    ds = cubes["scaled_mean"]
    v, d, c = ds["v"].values, ds["d"].values, ds["c"].values
    assert ds["Phi_SM"].dims == ("v", "d", "c")
    assert ds["force"].dims == ("v", "d", "c", "load")
    assert ds["best"].dims == ("v", "c") and ds["flag"].dims == ("v",)
    assert ds["flag"].dtype == np.int8 and "flag_values" in ds["flag"].attrs
    # the ratio is c W(d)/d: the stored samples against the closed-form integral (1e-8: the
    # transform's accuracy at these speeds; Hermite interpolation adds ~1e-11)
    exact = atlas.profile_integral(v, d) / d
    np.testing.assert_allclose(ds["Phi_SM"].values, exact[:, :, None] * c, rtol=0, atol=1e-8)
    np.testing.assert_array_equal(ds["best"].values, ds["Phi_SM"].values.max(axis=1))
    force = ds["force"].values
    fr = cubes["profiles"]["force_ratio"].values
    np.testing.assert_array_equal(force, fr[:, None, None, :] / ds["Phi_SM"].values[..., None])
    assert ds.attrs["history"].splitlines()[-1].endswith("(v, d, c) admissible")


def test_admissibility_follows_every_criterion(built):
    _, cubes = built
    adm, ds = cubes["admissibility"], cubes["scaled_mean"]
    v = adm["v"].values
    mask = ds["admissible"].values.astype(bool)
    np.testing.assert_array_equal(adm["scaled_mean"].values, mask)
    # its d differs from Tuler-Butcher's D only in case: the admissibility cube stores it as
    # scaled_mean_d (CF 2.3), the criterion's own cube keeps d
    d = "scaled_mean_d" if "D" in adm.dims else "d"
    assert adm["v_min_scaled_mean"].dims == (d, "c")
    assert adm["scaled_mean_interval_lo"].dims == (d, "c", "scaled_mean_interval")
    for j in range(ds.sizes["d"]):
        for k in range(ds.sizes["c"]):
            n = int(adm["scaled_mean_interval_count"].values[j, k])
            lo = adm["scaled_mean_interval_lo"].values[j, k, :n]
            hi = adm["scaled_mean_interval_hi"].values[j, k, :n]
            assert list(zip(lo, hi, strict=True)) == admissible_intervals(mask[:, j, k], v)
            col = mask[:, j, k]
            want = v[col][0] if col.any() else np.inf
            assert adm["v_min_scaled_mean"].values[j, k] == want
    # the (v)-only extra is copied; a two-parameter criterion gets no grid-snapped threshold
    np.testing.assert_array_equal(adm["flag"].values, ds["flag"].values)
    assert "d_star" not in adm and "c_star" not in adm
    # the one-parameter built-ins declare their exact thresholds over v: tau*(v) (incubation,
    # exact, not grid-snapped), D*(v) and D**(v) (Tuler-Butcher)
    # are copies of the criterion cubes' extras
    inc = cubes["incubation"]
    np.testing.assert_array_equal(adm["tau_star"].values, inc["tau_star"].values)
    for name in ("D_star", "D_upper"):
        np.testing.assert_array_equal(adm[name].values, cubes["tuler_butcher"][name].values)
    # the exact tau* lies at or below the smallest admitted grid tau (which would be the
    # grid-snapped threshold), and no grid tau below it is admitted
    mask = inc["admissible"].values.astype(bool)
    tau = inc["tau"].values
    snapped = np.array([tau[row][0] if row.any() else np.inf for row in mask])
    assert np.all(adm["tau_star"].values <= snapped)
    assert not np.any(mask & (tau[None, :] < adm["tau_star"].values[:, None]))
    np.testing.assert_allclose(adm["tau_star"].values, [2.195940, 0.0, 0.0], rtol=0, atol=1e-6)


def test_declared_tau_star_takes_precedence():
    class NoStar(Criterion):
        name, label, long_name = "no_star", "N", "without a declared threshold"
        ratio_name, ratio_long_name, ratio_description = "R", "ratio", "test"
        admissible_description = "test"
        parameters = (Parameter("tau", "time", "time", {"values": [1.0]}),)

    class WithStar(NoStar):
        name, label, long_name = "with_star", "W", "with a declared threshold"
        extra_variables = {"tau_star": ExtraVariable("exact threshold", "exact", ("v",))}

    extras = md.admissibility_extras([NoStar(), WithStar()])
    assert extras["tau_star"][0].name == "with_star"
    assert extras["tau_star"][1:] == ("extra", "tau_star")
    extras = md.admissibility_extras([NoStar()])
    assert extras["tau_star"][1] == "grid"
    # incubation declares its exact tau*(v): no grid-snapped one is derived for it
    extras = md.admissibility_extras([atlas.criteria.get_criterion("incubation")])
    assert extras["tau_star"][1:] == ("extra", "tau_star")


def test_two_parameter_figures_draw_one_panel_per_second_parameter(built):
    from atlas.plotting.registry import figures_for, get

    config, cubes = built
    specs = figures_for(config.cube_criteria)
    names = [s.name for s in specs]
    for stem in ("ratio_scaled_mean", "force_scaled_mean", "map_scaled_mean", "usu0it", "usu0tb"):
        assert stem in names
    fig = get("ratio_scaled_mean", specs).render(cubes)
    axes = [ax for ax in fig.axes if ax.get_ylabel()]
    assert len(axes) == cubes["scaled_mean"].sizes["c"]  # 3 values of c: 3 panels
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    # legend once: brittle reference plus one entry per drawn d
    assert len(labels) == 1 + cubes["scaled_mean"].sizes["d"]
    fig = get("admiss", specs).render(cubes)
    titles = [ax.get_title(loc="left") for ax in fig.axes]
    assert titles == [
        "ideally brittle",
        "incubation time (IT)",
        "Tuler-Butcher (TB)",
        "scaled spatial mean (SM)",
    ]
    get("map_scaled_mean", specs).render(cubes)


@pytest.mark.parametrize(
    ("result", "match"),
    [
        (Evaluation(np.ones(3), np.ones(2, bool)), r"ratio has shape \(3,\), expected .*\(2,\)"),
        (Evaluation(np.ones(2), np.ones(2)), "admissible must be boolean"),
        (Evaluation(np.array([1.0, np.nan]), np.zeros(2, bool)), "ratio is NaN at 1"),
        (Evaluation(np.array([1.0, np.inf]), np.zeros(2, bool)), "ratio is infinite"),
        (Evaluation(np.array([1.0, 0.0]), np.zeros(2, bool)), r"ratio = 0 <= 0"),
        (
            Evaluation(np.ones(2), np.ones(2, bool), {"x": 1.0}),
            r"evaluate returned undeclared extras \[.x.\]",
        ),
        ((np.ones(2), np.ones(2, bool)), "evaluate returned tuple, not an Evaluation"),
    ],
)
def test_check_evaluation_refuses(result, match):
    # a strict declaration (no NaN, no ratio <= 0 allowed; the built-in Tuler-Butcher now
    # allows NaN where no root exists, so it can no longer serve here)
    crit = STRICT
    with pytest.raises(ValueError, match=rf"criterion 'strict' at v = 0.3: {match}"):
        # STRICT declares D_star; give it so that only the fault under test is reported
        if isinstance(result, Evaluation):
            extras = {"D_star": np.float64(0.0), **result.extras}
            result = Evaluation(result.ratio, result.admissible, extras)
        check_evaluation(crit, 0.3, result, (2,))


class Strict(Criterion):
    """One parameter, one extra over v, neither NaN nor ratio <= 0 declared legitimate."""

    name, label, long_name = "strict", "S", "strict test criterion"
    ratio_name, ratio_long_name, ratio_description = "R", "ratio", "test"
    admissible_description = "test"
    parameters = (Parameter("D", "time", "time", {"values": [0.1, 0.2]}),)
    extra_variables = {"D_star": ExtraVariable("threshold", "threshold", ("v",))}


STRICT = Strict()


def _tb_extras(n: int, root=None) -> dict:
    return {
        "D_star": np.float64(0.1),
        "D_upper": np.float64(np.inf),
        "Lambda_root_exists": np.ones(n, bool) if root is None else root,
    }


def test_check_evaluation_accepts_what_is_declared():
    inc = atlas.criteria.get_criterion("incubation")  # ratio_may_be_nonpositive
    out = check_evaluation(
        inc,
        0.3,
        Evaluation(np.array([-0.5, 1.0]), np.array([False, True]), {"tau_star": np.float64(0.75)}),
        (2,),
    )
    np.testing.assert_array_equal(out.ratio, [-0.5, 1.0])
    assert out.extras["tau_star"] == 0.75
    tb = atlas.criteria.get_criterion("tuler_butcher")
    with pytest.raises(ValueError, match="did not return the declared extra 'D_star'"):
        check_evaluation(tb, 0.3, Evaluation(np.ones(2), np.ones(2, bool)), (2,))
    extras = _tb_extras(2)
    del extras["Lambda_root_exists"]
    with pytest.raises(ValueError, match="did not return the declared extra 'Lambda_root_exists'"):
        check_evaluation(tb, 0.3, Evaluation(np.ones(2), np.ones(2, bool), extras), (2,))
    with pytest.raises(ValueError, match=r"extra 'Lambda_root_exists' has shape \(3,\), .*\(2,\)"):
        check_evaluation(tb, 0.3, Evaluation(np.ones(2), np.ones(2, bool), _tb_extras(3)), (2,))
    # TB declares ratio_may_be_nan: NaN (no root) is accepted where not admissible only
    root = np.array([True, False])
    out = check_evaluation(
        tb, 0.3, Evaluation(np.array([1.5, np.nan]), root, _tb_extras(2, root)), (2,)
    )
    np.testing.assert_array_equal(out.ratio, [1.5, np.nan])
    np.testing.assert_array_equal(out.extras["Lambda_root_exists"], root)
    with pytest.raises(ValueError, match="ratio is NaN at an admissible parameter point"):
        check_evaluation(
            tb,
            0.3,
            Evaluation(np.array([1.5, np.nan]), np.ones(2, bool), _tb_extras(2, root)),
            (2,),
        )


def test_configuration_follows_the_registry(tmp_path):
    config = config_from_mapping(small_mapping(criteria=["scaled_mean"]))
    assert config.grid_names == ("v", "eta", "d", "c")  # tau and D are not configured
    np.testing.assert_array_equal(config.grid("c"), [1.0, 1.05, 2.0])  # declared default
    again = config_from_mapping(config.to_mapping())
    assert again == config and again.sha256 == config.sha256
    with pytest.raises(ValueError, match=r"grid name must be one of .*got 'tau'"):
        config.grid("tau")
    with pytest.raises(ValueError, match=r"grid.c = 0.5 is outside the valid range c in \[1, 5\)"):
        config_from_mapping(
            small_mapping(criteria=["scaled_mean"], grid={"c": {"values": [0.5, 1.0]}})
        )
    default = config_from_mapping(small_mapping())
    # every built-in with a cube, each parameter on its declared grid
    # unless configured
    assert default.criteria == (
        "incubation",
        "tuler_butcher",
        "generalised_tuler_butcher",
        "structural_temporal",
    )
    assert default.grid_names == ("v", "eta", "tau", "D", "p", "d")
    np.testing.assert_array_equal(default.grid("p"), [1.0, 1.5, 2.0, 3.0])
    np.testing.assert_array_equal(default.grid("d"), [0.25, 0.5, 1.0, 2.0])
    # a plug-in file named in a configuration file is found relative to that file
    sub = tmp_path / "conf"
    sub.mkdir()
    (sub / "plug.py").write_text(
        "from atlas.criteria import get_criterion\nINC = get_criterion('incubation')\n"
    )
    (sub / "c.toml").write_text('criteria = ["plug.py:INC"]\n')
    cfg = load_config(sub / "c.toml", default=default_config_path())
    assert cfg.criteria == (f"{sub / 'plug.py'}:INC",)
    assert cfg.cube_criteria[0].name == "incubation"


def test_info_lists_intervals_of_a_two_parameter_cube(built, tmp_path, capsys):
    from atlas.cli.commands import main
    from atlas.cubes.io import write_cube

    _, cubes = built
    ds = cubes["scaled_mean"]
    path = write_cube(ds, tmp_path / "scaled_mean.nc")
    assert main(["info", str(path)]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("  scaled_mean ")]
    assert len(lines) == ds.sizes["d"] * ds.sizes["c"]  # 3 x 3 points: all sampled
    mask = ds["admissible"].sel(d=1.0, c=2.0).values.astype(bool)
    iv = admissible_intervals(mask, ds["v"].values)
    want = " U ".join(f"[{a:.4g}, {b:.4g}]" for a, b in iv) or "none"
    assert f"  scaled_mean d=1 c=2: {want}" in lines


class Overshoot(Criterion):
    """A criterion without parameters: ratio = sup of w ahead (u_s must exceed the largest
    opening ahead), admissible where that is the tip's, i.e. brittle-admissible."""

    name, label, long_name = "overshoot", "O", "overshoot"
    ratio_name, ratio_long_name = "Omega", "largest opening ahead over the tip's"
    ratio_description = "max(1, sup_{eta > 0} w)"
    admissible_description = "1 where no bond ahead opens more than the tip"

    def evaluate(self, samples, grid):
        peak = max(float(np.max(samples.w[1:])), samples.far_sup)
        return Evaluation(ratio=np.float64(max(1.0, peak)), admissible=np.bool_(peak < 1.0))


def test_a_criterion_without_parameters_goes_through_every_step():
    from atlas.plotting.registry import figures_for, get

    register(Overshoot())
    config = config_from_mapping(small_mapping(criteria=["overshoot"]))
    with executor(serial=True) as ex:
        cubes = {"profiles": profiles.build(config, {}, ex)}
        cubes["overshoot"] = criterion.build(config, cubes, ex, "overshoot")
        cubes["admissibility"] = admissibility.build(config, cubes, ex)
    ds, adm = cubes["overshoot"], cubes["admissibility"]
    assert ds["Omega"].dims == ("v",) and ds["force"].dims == ("v", "load")
    # its mask is the brittle one (the same sup of w ahead as profiles' peak_ahead, from the
    # stored samples plus the waves ahead)
    np.testing.assert_array_equal(
        ds["admissible"].values, cubes["profiles"]["brittle_admissible"].values
    )
    np.testing.assert_array_equal(adm["overshoot"].values, ds["admissible"].values)
    assert adm["overshoot_interval_count"].dims == () and adm["v_min_overshoot"].dims == ()
    specs = figures_for(config.cube_criteria)
    assert [s.name for s in specs if "overshoot" in s.name] == [
        "ratio_overshoot",
        "force_overshoot",
    ]
    for name in ("ratio_overshoot", "force_overshoot", "admiss"):
        get(name, specs).render(cubes)

"""Point queries (atlas.query, ``atlas query``): answers from the cube against the exact solve.

The cubes are built once per session on a small grid (17 speeds 0.1..0.9, tau 0.5..5, D
0.05..0.5): coarser than the default grid.
Units: v in v_c, tau and D in 1/v_c, forces F/(k u_s).
"""

from __future__ import annotations

import json
import math

import pytest

import atlas
from atlas.analysis.query import QueryResult, query
from atlas.cli import commands as cli

ASK_TOML = """
title = "ask test atlas"
[grid.v]
start = 0.1
stop = 0.9
step = 0.05
[grid.eta]
start = -10.0
stop = 20.0
step = 0.0625
[grid.tau]
start = 0.5
stop = 5.0
step = 0.5
[grid.D]
start = 0.05
stop = 0.5
step = 0.05
[numerics]
chunk_v = 17
"""

_BUILT: dict = {}


def ask_cubes(base):
    """Build (once per session) the small atlas of these tests; returns its directory."""
    if "dir" not in _BUILT:
        base.mkdir(parents=True, exist_ok=True)
        cfg = base / "ask.toml"
        cfg.write_text(ASK_TOML)
        out = base / "cubes"
        assert cli.main(["run", "--config", str(cfg), "--output-dir", str(out), "--serial"]) == 0
        _BUILT["dir"] = out
    return _BUILT["dir"]


@pytest.fixture(scope="module")
def cubes(tmp_path_factory):
    return ask_cubes(tmp_path_factory.getbasetemp() / "ask")


@pytest.mark.parametrize(
    ("v", "params"),
    [
        (0.35, {"tau": 1.3}),
        (0.6, {"tau": 4.2}),
        (0.45, {"D": 0.12}),
        (0.7, {"D": 0.33}),
        (0.85, {"tau": 0.7}),
    ],
)
def test_cube_answer_at_a_cube_speed_within_its_estimate_of_the_exact_one(cubes, v, params):
    # at a speed of the cube's grid, parameters between its nodes: the criterion on the stored
    # samples (step 1/256) and the exact solve (step 1/1024) agree within the cube
    # answer's estimate (Richardson on the stored samples plus the w error)
    c = query(v, cube_dir=cubes, **params)
    e = query(v, exact=True, **params)
    assert c.source == "cube" and e.source == "exact"
    assert abs(c.ratio - e.ratio) <= c.error_estimate < 1e-4
    assert c.admissible == e.admissible
    for load, f in c.force.items():  # F/(k u_s) = (F/(k u0))/ratio, closed-form F/(k u0)
        assert f == pytest.approx(float(atlas.force_ratio(v, load)) / c.ratio, rel=1e-12)
    assert c.opening == pytest.approx(1.0 / c.ratio, rel=1e-14)


@pytest.mark.parametrize(("v", "params"), [(0.33, {"tau": 1.3}), (0.23, {"tau": 1.0})])
def test_between_the_cube_speeds_the_point_is_solved_on_its_lattice(cubes, v, params):
    # no profile between the cube's speeds: no bound on an interpolation; the exact answer
    # on the cube's lattice, saying so (v = 0.23: IT tau = 1 changes admissibility there)
    c = query(v, cube_dir=cubes, **params)
    e = query(v, exact=True, **params)
    assert c.source == "exact" and "between the cube's speeds" in c.note
    assert (c.ratio, c.admissible, c.error_estimate) == (e.ratio, e.admissible, e.error_estimate)
    assert c.lattice == e.lattice


def test_on_a_grid_node_the_cube_is_the_exact_answer(cubes):
    # the stages evaluated the same functional on the same samples (step 1/256 ahead): the
    # node's value within its estimate of the exact solve, the estimate not zero and small
    import xarray as xr

    for params, name in (({"tau": 2.0}, "incubation"), ({"D": 0.2}, "tuler_butcher")):
        c = query(0.4, cube_dir=cubes, **params)
        e = query(0.4, exact=True, **params)
        with xr.open_dataset(cubes / f"{name}.nc") as ds:
            ratio = "Psi" if name == "incubation" else "Lambda"
            stored = float(ds[ratio].sel(v=0.4, **params))
        assert c.source == "cube" and c.ratio == stored
        assert abs(c.ratio - e.ratio) <= c.error_estimate < 1e-6
        assert c.error_estimate > 0.0


def test_the_w_error_of_a_cube_answer_is_the_stored_bound_in_either_format(cubes, tmp_path):
    # the profiles cube stores the bound on |error in w| (atlas.steady.w_error, marked by the
    # global attribute numerics_w_error_safety); a cube written before it held the solver's
    # own estimate, and the query bounds that itself: the same answer from both formats
    import shutil

    import xarray as xr

    from atlas.cubes.schema import W_ERROR_SAFETY
    from atlas.steady.w_error import W_SAFETY

    old = tmp_path / "cubes"
    shutil.copytree(cubes, old)
    ds = xr.load_dataset(cubes / "profiles.nc")
    assert ds.attrs.pop(f"numerics_{W_ERROR_SAFETY}") == W_SAFETY
    solver = [atlas.steady_state(x).error_estimate for x in ds["v"].values]
    ds["w_error_estimate"].values[:] = solver
    (old / "profiles.nc").unlink()
    ds.to_netcdf(old / "profiles.nc")
    for params in ({"tau": 2.0}, {"D": 0.2}, {"tau": 1.3}):  # on the grid and between nodes
        now = query(0.4, cube_dir=cubes, **params)
        before = query(0.4, cube_dir=old, **params)
        assert now.source == before.source == "cube"
        assert before.error_estimate == pytest.approx(now.error_estimate, rel=1e-12)
        e = query(0.4, exact=True, **params)
        assert abs(now.ratio - e.ratio) <= now.error_estimate


LOW_TOML = """
title = "lowest speed test atlas"
criteria = ["tuler_butcher"]
loads = ["remote_point_force"]
[grid.v]
values = [0.02, 0.3]
[grid.eta]
start = -4.0
stop = 8.0
step = 0.25
[grid.D]
values = [0.1, 1.0]
"""


def test_a_cube_answer_with_a_large_estimate_is_checked_by_the_exact_solve(tmp_path):
    # at v = 0.02 the cube's samples (step 1/256, compared down to 1/32) do not resolve the
    # profile's scale v, and Richardson's estimate of TB at D = 1 sees the coarse levels'
    # error: 6.6e-3 where the error is 1e-6. Above CUBE_ESTIMATE_CHECKED the point is solved
    # exactly and the tighter answer returned, saying so; at D = 0.1 (estimate 2.9e-5) and at
    # v = 0.3 the cube's answer stands
    from atlas.analysis.query import CUBE_ESTIMATE_CHECKED

    cfg = tmp_path / "low.toml"
    cfg.write_text(LOW_TOML)
    out = tmp_path / "cubes"
    assert cli.main(["run", "--config", str(cfg), "--output-dir", str(out), "--serial"]) == 0
    r = query(0.02, cube_dir=out, D=1.0)
    e = query(0.02, exact=True, D=1.0)
    assert r.source == "exact" and "error estimate of 6.6e-03" in r.note
    assert (r.ratio, r.error_estimate) == (e.ratio, e.error_estimate)
    assert r.error_estimate < 1e-6
    for v, D in ((0.02, 0.1), (0.3, 1.0)):
        c = query(v, cube_dir=out, D=D)
        assert c.source == "cube" and c.error_estimate <= CUBE_ESTIMATE_CHECKED
        assert abs(c.ratio - query(v, exact=True, D=D).ratio) <= c.error_estimate


def test_exact_matches_the_public_functions():
    # psi from the closed-form W, lambda_ by its own bisection: within the samples' 1e-6
    assert query(0.3, exact=True, tau=1.0).ratio == pytest.approx(
        float(atlas.psi(0.3, 1.0)), abs=1e-6
    )
    assert query(0.3, exact=True, D=0.1).ratio == pytest.approx(
        float(atlas.lambda_(0.3, 0.1)), abs=1e-6
    )
    b = query(0.5, exact=True)
    assert (b.criterion, b.ratio, b.opening, b.admissible) == ("brittle", 1.0, 1.0, True)
    assert not query(0.2, exact=True).admissible  # docs/science.md note 1: peak 1.0571 ahead


def test_speed_outside_the_cube_range_is_solved(cubes):
    r = query(0.05, cube_dir=cubes, D=0.1)
    assert r.source == "exact" and "outside" in r.note


def test_brittle_query_reads_the_profiles_cube(cubes):
    assert query(0.5, cube_dir=cubes).admissible
    assert not query(0.15, cube_dir=cubes).admissible
    assert query(0.5, cube_dir=cubes).source == "cube"


def test_cli_json_has_the_documented_keys(cubes, capsys):
    assert cli.main(["query", "--v", "0.3", "--tau", "1", "--json", "--cube-dir", str(cubes)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d) >= {
        "criterion",
        "v",
        "parameters",
        "opening",
        "ratio",
        "force",
        "admissible",
        "error_estimate",
        "source",
    }
    assert d["criterion"] == "incubation" and d["parameters"] == {"tau": 1.0}
    assert set(d["force"]) == set(atlas.LOAD_CASES)
    assert (
        cli.main(
            [
                "query",
                "--v",
                "0.3",
                "--criterion",
                "tuler_butcher",
                "--param",
                "D=0.1",
                "--load",
                "incident_wave",
                "--json",
                "--cube-dir",
                str(cubes),
            ]
        )
        == 0
    )
    d = json.loads(capsys.readouterr().out)
    assert list(d["force"]) == ["incident_wave"] and d["source"] == "cube"
    assert d["force"]["incident_wave"] == pytest.approx(
        float(atlas.force_ratio(0.3, "incident_wave")) / d["ratio"], rel=1e-12
    )


def test_cli_human_output_names_units_and_loads(cubes, capsys):
    assert cli.main(["query", "--v", "0.3", "--D", "0.1", "--cube-dir", str(cubes)]) == 0
    out = capsys.readouterr().out
    assert "v_c" in out and "F/(k u_s)" in out and "remote_point_force" in out
    assert "Lambda" in out


def test_infinite_force_is_json_text():
    # Psi <= 0 would give opening and force +inf: JSON has no inf, the object says "inf"
    r = QueryResult(
        "incubation",
        0.3,
        {"tau": 1.0},
        math.inf,
        0.0,
        {"remote_point_force": math.inf},
        False,
        1e-6,
        "exact",
    )
    assert json.loads(json.dumps(r.to_dict()))["opening"] == "inf"


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--v", "0.3", "--tau", "20"], "tau = 20 is outside the cube's grid"),
        (["--v", "0.3", "--D", "0.01"], "D = 0.01 is outside the cube's grid"),
        (["--v", "1.2", "--tau", "1"], "v = 1.2 is at or above the top speed 0.9999 of chain"),
        (["--v", "0.3", "--criterion", "griffith"], "unknown criterion"),
        (["--v", "0.3", "--tau", "1", "--load", "gravity"], "load must be one of"),
        (["--v", "0.3", "--tau", "-1"], "tau"),
        (["--v", "0.3", "--tau", "1", "--D", "0.1"], "do not name a criterion"),
        (["--v", "0.3", "--criterion", "incubation", "--param", "D=1"], "unknown parameters"),
    ],
)
def test_bad_input_one_line_exit_2(cubes, capsys, argv, match):
    assert cli.main(["query", *argv, "--cube-dir", str(cubes)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err


def test_missing_cube_says_how_to_make_it(tmp_path, capsys):
    assert cli.main(["query", "--v", "0.3", "--tau", "1", "--cube-dir", str(tmp_path)]) == 2
    assert "--exact" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # nothing written
    assert (
        cli.main(["query", "--v", "0.3", "--tau", "20", "--exact", "--cube-dir", str(tmp_path)])
        == 0
    )


PLUGIN = '''
import numpy as np
from atlas.criteria.base import Criterion, Evaluation, Parameter
from atlas.criteria.incubation import incubation_from_samples


class TwoParam(Criterion):
    """A test criterion with two parameters: IT with tau = a * b (b dimensionless)."""
    name = "ask_two_param"
    label = "2P"
    long_name = "two-parameter test"
    ratio_name = "R2"
    ratio_long_name = ratio_description = admissible_description = "test"
    parameters = (Parameter("a", "a", "time", default_grid={"values": [1.0]}),
                  Parameter("b", "b", "factor", default_grid={"values": [1.0]}))

    def evaluate(self, samples, grid):
        a, b = np.meshgrid(grid["a"], grid["b"], indexing="ij")
        r, adm = incubation_from_samples(samples, (a * b).ravel())
        return Evaluation(ratio=r.reshape(a.shape), admissible=adm.reshape(a.shape))


CRITERION = TwoParam()
'''


PLUG_TOML = """
criteria = ["plug.py:CRITERION"]
loads = ["remote_point_force"]
[grid.v]
start = 0.3
stop = 0.7
step = 0.05
[grid.eta]
start = -4.0
stop = 8.0
step = 0.25
[grid.a]
values = [0.5, 1.0, 1.5, 2.0, 2.5]
[grid.b]
values = [0.8, 1.0, 1.2, 1.4]
"""


def test_two_parameter_plug_in_is_answered_between_its_nodes(tmp_path, capsys):
    # a plug-in criterion's cube <name>.nc with ratio R2(v, a, b), built by `atlas run`: any
    # number of parameters; the answer lies within its estimate of the exact solve, and the
    # CLI takes --criterion file.py:attr --param a=.. --param b=..
    from atlas.criteria import get_criterion

    plug = tmp_path / "plug.py"
    plug.write_text(PLUGIN)
    cfg = tmp_path / "plug.toml"
    cfg.write_text(PLUG_TOML)
    out = tmp_path / "cubes"
    assert cli.main(["run", "--config", str(cfg), "--output-dir", str(out), "--serial"]) == 0
    capsys.readouterr()
    crit = get_criterion(f"{plug}:CRITERION")
    c = query(0.5, crit, cube_dir=out, a=1.3, b=1.1)
    e = query(0.5, crit, exact=True, a=1.3, b=1.1)
    # a cube speed, both parameters between their nodes: the plug-in on the stored samples
    assert c.source == "cube" and abs(c.ratio - e.ratio) <= c.error_estimate < 1e-4
    assert (
        cli.main(
            [
                "query",
                "--v",
                "0.5",
                "--criterion",
                f"{plug}:CRITERION",
                "--param",
                "a=1.3",
                "--param",
                "b=1.1",
                "--json",
                "--cube-dir",
                str(out),
            ]
        )
        == 0
    )
    d = json.loads(capsys.readouterr().out)
    assert d["criterion"] == "ask_two_param" and d["parameters"] == {"a": 1.3, "b": 1.1}
    assert d["ratio"] == pytest.approx(c.ratio, rel=1e-12)

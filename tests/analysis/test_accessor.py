"""``ds.atlas`` on every cube kind of the tiny atlas: the same answers as ``atlas.query``, and
intervals, v_min and forces that agree with what the other cubes store independently (the
admissibility cube's interval lists and v_min, the profiles cube's force relation).

Units: v in v_c; tau, D in spacing/v_c; forces F/(k u_s).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import xarray as xr

import atlas
from atlas.cubes.io import make_cube, read_cube
from atlas.lattices.chain import CHAIN, chain
from atlas.lattices.strip import strip
from atlas.pipeline.config import config_from_mapping, load_config
from tests.cubes.test_io import synthetic_profiles, tiny_config
from tests.pipeline.test_pipeline import DEFAULT, STAGES, tiny_atlas

CRITERION_STAGES = [s for s in STAGES if s not in ("profiles", "admissibility")]


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out, cfg_path = tiny_atlas(tmp_path_factory.getbasetemp() / "tiny")
    cfg = load_config(cfg_path, default=DEFAULT)
    return out, {s: read_cube(out / f"{s}.nc", s, config=cfg) for s in STAGES}


def _points(ds, crit):
    """A few grid points of the criterion's parameters (first, middle, last of each axis)."""
    axes = [ds[p].values for p in crit.parameter_names]
    picks = [sorted({0, a.size // 2, a.size - 1}) for a in axes]
    out = [{}]
    for name, a, idx in zip(crit.parameter_names, axes, picks, strict=True):
        out = [{**o, name: float(a[i])} for o in out for i in idx]
    return out


def test_every_cube_knows_its_stage_lattice_and_criterion(built):
    _, cubes = built
    for stage, ds in cubes.items():
        assert ds.atlas.stage == stage
        assert ds.atlas.lattice == CHAIN
        names = [c.name for c in ds.atlas.criteria]
        assert names == CRITERION_STAGES  # the configured criteria, in order
        if stage == "admissibility":
            with pytest.raises(ValueError, match="summarises several criteria"):
                ds.atlas.criterion  # noqa: B018
        else:
            assert ds.atlas.criterion.name == ("brittle" if stage == "profiles" else stage)


@pytest.mark.parametrize("stage", ["profiles", *CRITERION_STAGES])
def test_query_is_atlas_query_on_the_cube(built, stage):
    out, cubes = built
    ds = cubes[stage]
    crit = ds.atlas.criterion
    node = float(ds.v.values[ds.v.size // 2])
    for v in (node, 0.33, 0.61, 0.83):  # a grid speed (read from the cube), between them
        for point in _points(ds, crit):
            mine = ds.atlas.query(v, **point)
            theirs = atlas.query(v, crit.name, cube_dir=out, **point)
            assert mine.to_dict() == theirs.to_dict(), (stage, v, point)
    assert ds.atlas.query(node, **_points(ds, crit)[0]).source == "cube"


@pytest.mark.parametrize("stage", CRITERION_STAGES)
def test_intervals_and_v_min_match_the_admissibility_cube(built, stage):
    _, cubes = built
    ds, adm = cubes[stage], cubes["admissibility"]
    crit = ds.atlas.criterion
    for point in _points(ds, crit):
        mine = ds.atlas.intervals(**point)
        assert adm.atlas.intervals(stage, **point) == mine  # the same mask, summarised there
        # the stored interval lists (an independent summary, written by the admissibility stage)
        view = atlas.cubes.schema.admissibility_view(adm, crit)
        sel = {p: point[p] for p in crit.parameter_names}
        n = int(view[f"{stage}_interval_count"].sel(**sel))
        lo = view[f"{stage}_interval_lo"].sel(**sel).values[:n]
        hi = view[f"{stage}_interval_hi"].sel(**sel).values[:n]
        assert mine == list(zip(lo.tolist(), hi.tolist(), strict=True))
        v_min = ds.atlas.v_min(**point)
        assert v_min == float(view[f"v_min_{stage}"].sel(**sel))
        assert v_min == (mine[0][0] if mine else math.inf)


def test_brittle_intervals_of_profiles_and_admissibility(built):
    _, cubes = built
    prof, adm = cubes["profiles"], cubes["admissibility"]
    iv = prof.atlas.intervals()
    assert iv == adm.atlas.intervals() == adm.atlas.intervals("brittle")
    n = int(adm["brittle_interval_count"])
    assert iv == list(
        zip(
            adm["brittle_interval_lo"].values[:n],
            adm["brittle_interval_hi"].values[:n],
            strict=True,
        )
    )
    assert iv and prof.atlas.v_min() == iv[0][0]


@pytest.mark.parametrize("stage", CRITERION_STAGES)
def test_force_curve_is_the_load_over_the_ratio(built, stage):
    _, cubes = built
    ds, prof = cubes[stage], cubes["profiles"]
    crit = ds.atlas.criterion
    point = _points(ds, crit)[-1]
    for load in [str(x) for x in ds["load"].values]:
        curve = ds.atlas.force(load, **point)
        assert curve.dims == ("v",)
        ratio = ds[crit.ratio_name].sel(**point).values
        fr = prof["force_ratio"].sel(load=load).values
        want = np.where(ratio > 0, fr / np.where(ratio > 0, ratio, 1), np.inf)
        np.testing.assert_array_equal(curve.values, want)  # eq:itforce, eq:TBforce
        # at a grid speed the interpolated force is the node's (cubic Lagrange through it:
        # exact up to rounding, 1e-12 relative)
        i = ds["v"].size // 2
        if np.isfinite(want[i]):
            at = ds.atlas.force(load, v=float(ds["v"][i]), **point)
            assert at == pytest.approx(want[i], rel=1e-12)


def test_brittle_force_is_the_profiles_force_ratio(built):
    prof = built[1]["profiles"]
    curve = prof.atlas.force("far_field_tension")
    np.testing.assert_array_equal(curve.values, prof["force_ratio"].sel(load="far_field_tension"))


def test_bad_questions_are_one_line_errors(built):
    _, cubes = built
    inc, adm = cubes["incubation"], cubes["admissibility"]
    tau = inc["tau"].values
    with pytest.raises(
        ValueError, match=r"tau = 0\.7 is not on the cube's grid \(nearest: 0\.5, 1\)"
    ):
        inc.atlas.intervals(tau=0.7)
    with pytest.raises(ValueError, match="give tau="):
        inc.atlas.v_min()
    with pytest.raises(ValueError, match=r"unknown \['D'\]"):
        inc.atlas.intervals(tau=float(tau[0]), D=0.1)
    with pytest.raises(ValueError, match="load must be one of"):
        inc.atlas.force("sideways", tau=float(tau[0]))
    with pytest.raises(ValueError, match="criterion must be one of"):
        adm.atlas.intervals("no_such")
    with pytest.raises(ValueError, match="stores masks only"):
        adm.atlas.query(0.3, tau=1.0)
    with pytest.raises(ValueError, match="not an atlas cube"):
        xr.Dataset({"x": ("t", [1.0])}).atlas.lattice  # noqa: B018


# --- the lattice from the stored configuration ----------------------------------------------


def _profiles_of(lattice_table):
    cfg = tiny_config()
    lat_cfg = config_from_mapping(
        {**cfg.to_mapping(), "lattice": lattice_table, "grid": cfg.to_mapping()["grid"]}
    )
    return synthetic_profiles(lat_cfg)


@pytest.mark.parametrize(
    ("table", "want"),
    [
        ({"name": "chain", "gamma": 0.1, "beta": 2.0}, chain(0.1, 2.0)),
        ({"name": "strip", "rows": 3}, strip(3)),
    ],
)
def test_lattice_is_rebuilt_from_the_cube(table, want):
    ds = _profiles_of(table)
    assert ds.atlas.lattice == want
    # the lattice's own record, where a cube has one, wins over the configuration's table
    ds.attrs["atlas_lattice"] = json.dumps({"name": "chain", "gamma": 0.2, "beta": 1.0})
    assert ds.atlas.lattice == chain(0.2, 1.0)
    ds.attrs["atlas_lattice"] = json.dumps({"name": "chain", "gamma": -1.0})
    with pytest.raises(ValueError, match="lattice record is not a valid lattice"):
        ds.atlas.lattice  # noqa: B018


def test_query_answers_on_the_cubes_lattice():
    """A profiles cube of chain(0.1, 2): the brittle answer at a grid speed is the cube's, with
    that lattice's force relation; exact answers are solved on that lattice, not on Slepyan's
    chain (tests/analysis/test_query_lattices.py asks real cubes of chain(-0.1, 2) and the
    strip)."""
    lat = chain(0.1, 2.0)
    ds = _profiles_of({"name": "chain", "gamma": 0.1, "beta": 2.0})
    v = float(ds.v.values[2])
    r = ds.atlas.query(v, load="remote_point_force")
    assert r.source == "cube" and r.lattice == lat.to_mapping()
    assert r.force["remote_point_force"] == pytest.approx(
        float(atlas.force_ratio(v, "remote_point_force", lattice=lat)), rel=1e-12
    )
    mine = ds.atlas.query(v, exact=True)
    assert mine.to_dict() == atlas.query(v, exact=True, lattice=lat).to_dict()
    assert mine.to_dict() != atlas.query(v, exact=True).to_dict()  # Slepyan's chain differs


def test_query_of_a_cube_in_memory():
    """A cube that never touched the disk has no profiles cube beside it to evaluate the
    criterion on: it is solved exactly on the cube's lattice, saying so (its stored values
    carry no error estimate of their own)."""
    cfg = tiny_config()
    v, tau = cfg.v, cfg.tau
    ratio = 1.0 + 0.1 * v[:, None] + 0.01 * tau[None, :]
    nl = len(cfg.loads)
    ds = make_cube(
        "incubation",
        {"v": v, "tau": tau, "load": list(cfg.loads)},
        {
            "Psi": ratio,
            "opening": 1.0 / ratio,
            "force": np.ones((v.size, tau.size, nl)),
            "admissible": np.ones_like(ratio, dtype=bool),
            "tau_star": np.zeros(v.size),
            "link_strength_needed": np.ones_like(ratio),
        },
        config=cfg,
    )
    r = ds.atlas.query(float(v[3]), tau=float(tau[1]))
    want = atlas.query(float(v[3]), "incubation", exact=True, tau=float(tau[1]))
    assert r.source == "exact" and "no profiles cube beside it" in r.note
    assert (r.ratio, r.admissible, r.error_estimate) == (
        want.ratio,
        want.admissible,
        want.error_estimate,
    )

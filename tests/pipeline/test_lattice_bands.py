"""The generic paths for lattices with a forbidden speed band and several forces, through the
API, the configuration and the stages (a test-only plug-in lattice, tests/lattices/
banded_lattice.py: chain(gamma, beta)'s physics with a declared band (0.4, 0.45) and two load
components, so every number has a reference in the chain's).

Checked: the API refuses a speed in the band naming it and its reason; the default speed grid
covers both supported bands and skips the gap; a configured grid may cross the band, whose
speeds the profiles cube flags (steady_state_exists 0, the profile quantities NaN, brittle and
every criterion not admissible) while the other speeds equal the chain's; the force relations
carry a load_component dimension in the profiles and criterion cubes.
"""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import atlas
from atlas.cli import commands as cli
from atlas.lattices.registry import get_lattice_class

PLUGIN = Path(__file__).resolve().parents[1] / "lattices" / "banded_lattice.py"
SPEC = f"{PLUGIN}:BandedChain"

CONFIG = f"""
title = "banded smoke"
criteria = ["incubation"]
loads = ["remote_point_force", "incident_wave"]
[lattice]
name = "{SPEC}"
[grid.v]
values = [0.3, 0.42, 0.5, 0.7]
[grid.eta]
start = -10.0
stop = 20.0
step = 0.0625
[grid.tau]
values = [0.5, 1.0]
"""


@pytest.fixture(scope="module")
def banded():
    return get_lattice_class(SPEC)()


def test_api_refuses_the_band_naming_it(banded):
    for fn in (
        lambda: atlas.steady_state(0.42, lattice=banded),
        lambda: atlas.profile(0.42, [0.0], lattice=banded),
        lambda: atlas.force_ratio(0.42, lattice=banded),
    ):
        with pytest.raises(
            ValueError,
            match=r"v = 0\.42 lies in the band test band \(0\.4, 0\.45\) of "
            r"banded_chain\(gamma=0, beta=1\) where no steady state exists \(declared for the "
            r"test: no steady state\); supported: 0\.02 <= v < 0\.4 or 0\.45 <= v < 1$",
        ):
            fn()
    # outside the band: the chain's numbers (the same branches), two forces of opposite sign
    v = np.array([0.3, 0.5])
    np.testing.assert_array_equal(atlas.energy_ratio(v, banded), atlas.energy_ratio(v))
    f = atlas.force_ratio(v, lattice=banded)
    assert f.shape == (2, 2)
    np.testing.assert_allclose(f[:, 0], atlas.force_ratio(v), rtol=4e-16)
    np.testing.assert_array_equal(f[:, 1], -f[:, 0])
    np.testing.assert_array_equal(
        banded.steady_exists([0.3, 0.4, 0.42, 0.45, 0.99, 1.2]),
        [True, False, False, True, True, False],
    )


def test_default_speed_grid_covers_both_bands(banded):
    from atlas.pipeline.config import GridSpec

    grid = banded.default_speed_grid()
    v = GridSpec.from_mapping("v", grid).values()
    assert set(grid) == {"values"}
    assert np.all(banded.steady_exists(v)) and not np.any((v >= 0.4) & (v < 0.45))
    banded.check_speeds(v)
    # each band from lo + 2 % to hi - 2 % of its width, inside its supported range
    assert v[0] == pytest.approx(0.02) and v[-1] == pytest.approx(0.98 + 0.45 * 0.02, abs=1e-12)


@pytest.fixture(scope="module")
def cubes(tmp_path_factory):
    d = tmp_path_factory.mktemp("banded")
    f = d / "banded.toml"
    f.write_text(CONFIG)
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        for stage in ("profiles", "incubation", "admissibility"):
            status = cli.main(
                ["stage", stage, "--config", str(f), "--output-dir", str(d), "--serial"]
            )
            assert status == 0, err.getvalue()
    return d


def test_profiles_cube_flags_the_band(cubes):
    ds = xr.load_dataset(cubes / "profiles.nc")
    exists = ds["steady_state_exists"].values.astype(bool)
    np.testing.assert_array_equal(exists, [True, False, True, True])
    assert ds.attrs["lattice_name"] == "banded_chain"
    assert not ds["brittle_admissible"].values[1]
    for name in ("w", "tip_slope", "energy_ratio", "force_ratio", "w_ahead", "peak_ahead"):
        assert np.all(np.isnan(ds[name].values[1])), name
        assert np.all(np.isfinite(ds[name].values[exists])), name
    # the solved speeds are the chain's
    v = ds["v"].values[exists]
    np.testing.assert_allclose(ds["energy_ratio"].values[exists], atlas.energy_ratio(v), rtol=1e-14)
    w = atlas.profile(v, ds["eta"].values)
    np.testing.assert_allclose(ds["w"].values[exists], w, rtol=0, atol=1e-14)
    # two forces per load case: the chain's and minus it
    fr = ds["force_ratio"]
    assert fr.dims == ("v", "load", "load_component")
    assert list(ds["load_component"].values) == ["upper", "lower"]
    up = fr.sel(load_component="upper", load="incident_wave").values[exists]
    np.testing.assert_allclose(up, atlas.force_ratio(v, "incident_wave"), rtol=4e-16)
    np.testing.assert_array_equal(
        fr.sel(load_component="lower").values, -fr.sel(load_component="upper").values
    )


def test_criterion_cube_is_not_admissible_in_the_band(cubes):
    inc = xr.load_dataset(cubes / "incubation.nc")
    assert not np.any(inc["admissible"].values[1])
    assert np.all(np.isnan(inc["Psi"].values[1]))
    assert inc["force"].dims == ("v", "tau", "load", "load_component")
    # elsewhere the chain's criterion: Psi and the admissibility by the public API
    exists = np.array([True, False, True, True])
    v, tau = inc["v"].values[exists], inc["tau"].values
    np.testing.assert_allclose(inc["Psi"].values[exists], atlas.psi(v, tau), atol=1e-7)
    np.testing.assert_array_equal(
        inc["admissible"].values[exists], atlas.incubation_admissible(v, tau)
    )
    force = inc["force"].sel(load="remote_point_force")
    np.testing.assert_array_equal(
        force.sel(load_component="lower").values[exists],
        -force.sel(load_component="upper").values[exists],
    )
    adm = xr.load_dataset(cubes / "admissibility.nc")
    assert not np.any(adm["incubation"].values[1])


def test_figures_draw_several_forces_and_shade_the_band(cubes):
    """The figures read a cube with a load_component dimension and a band without a steady
    state: fig:fvs1 draws one curve per load case and component (the two forces of opposite
    sign), fig:err1 and fig:fvs1 shade the band's grid speed (0.42, half a grid step each side),
    the criterion curves and maps draw the first component; the index lists the numeric grids
    only."""
    import matplotlib

    matplotlib.use("Agg")
    from atlas.pipeline.stages.figures import index_text
    from atlas.plotting import criteria, maps, steady

    profiles = xr.open_dataset(cubes / "profiles.nc")
    incubation = xr.open_dataset(cubes / "incubation.nc")
    for fig in (steady.fig_err1(profiles), steady.fig_fvs1(profiles)):
        ax = fig.axes[0]
        spans = [p for p in ax.patches if p.get_label() == "no steady state"]
        assert len(spans) == 1
        x0, x1 = spans[0].get_x(), spans[0].get_x() + spans[0].get_width()
        np.testing.assert_allclose([x0, x1], [0.36, 0.46], rtol=0, atol=1e-12)
    ax = steady.fig_fvs1(profiles).axes[0]
    labels = [ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_")]
    assert "remote point force, upper" in labels and "remote point force, lower" in labels
    lo, hi = ax.get_ylim()
    assert lo < 0.0 < hi  # the negative force is in range
    crit = criteria._criterion("incubation")
    fig = criteria.fig_force(crit, incubation, profiles, wanted=[0.5])
    drawn = np.concatenate([ln.get_ydata() for ln in fig.axes[0].get_lines()])
    assert np.nanmin(drawn) > 0.0  # the first component (upper): positive forces only
    maps.fig_map_incubation(incubation, xr.open_dataset(cubes / "admissibility.nc"))
    text = index_text({"profiles": profiles}, [], {})
    assert "load_component" not in text and "v = 0.3..0.7 (4)" in text


def test_admiss_bars_show_no_steady_state_apart_from_not_admissible(cubes):
    """fig:admiss of the banded run: in every bar the band's grid speed 0.42 (its cell from the
    midpoints 0.36 to 0.46) is drawn in the no-steady-state colour over the grey, the admissible
    runs never enter it, and the key names both; the (v, tau) map draws the band's column the
    same way. The flag is read from the profiles cube (given an admissibility cube alone, the
    figure draws grey only, as for a chain)."""
    import matplotlib
    from matplotlib.colors import to_rgb

    matplotlib.use("Agg")
    from atlas.pipeline.stages.figures import configured_criteria
    from atlas.plotting import style as st
    from atlas.plotting.registry import figures_for, get

    c = {s: xr.load_dataset(cubes / f"{s}.nc") for s in ("profiles", "admissibility")}
    fig = get("admiss", figures_for(configured_criteria(cubes))).render(c)
    sand, grey = to_rgb(st.COLORS["no_steady_state"]), to_rgb(st.COLORS["not_admissible"])

    def spans(coll):
        return [(p.get_extents().x0, p.get_extents().x1) for p in coll.get_paths()]

    n_bars = 0
    for ax in fig.axes:
        colls = ax.collections
        assert len(colls) % 3 == 0  # per bar: grey, no steady state, admissible
        for k in range(0, len(colls), 3):
            g, band, ok = colls[k : k + 3]
            assert np.allclose(to_rgb(g.get_facecolor()[0]), grey)
            assert np.allclose(to_rgb(band.get_facecolor()[0]), sand)
            np.testing.assert_allclose(spans(g), [(0.3, 0.7)], rtol=0, atol=1e-12)
            np.testing.assert_allclose(spans(band), [(0.36, 0.46)], rtol=0, atol=1e-12)
            assert all(x1 <= 0.36 + 1e-12 or x0 >= 0.46 - 1e-12 for x0, x1 in spans(ok))
            n_bars += 1
    assert n_bars == 1 + 2  # brittle, incubation at tau = 0.5 and 1
    legend = fig.axes[0].get_legend()
    assert [t.get_text() for t in legend.get_texts()] == ["not admissible", "no steady state"]
    # the (v, tau) map of the same run: one full-height column over the band's cell, keyed
    c["incubation"] = xr.load_dataset(cubes / "incubation.nc")
    ax = get("map_incubation", figures_for(configured_criteria(cubes))).render(c).axes[0]
    filled = [k for k in ax.collections if len(k.get_facecolor())]  # not the contour lines
    cols = [k for k in filled if np.allclose(to_rgb(k.get_facecolor()[0]), sand)]
    assert len(cols) == 1
    np.testing.assert_allclose(spans(cols[0]), [(0.36, 0.46)], rtol=0, atol=1e-12)
    keys = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "no steady state" in keys and "admissible" in keys
    # without the profiles cube the same figure has no band colour and no key
    from atlas.plotting import maps

    plain = maps.fig_admiss(c["admissibility"])
    assert all(len(ax.collections) % 2 == 0 for ax in plain.axes)
    assert plain.axes[0].get_legend() is None


def test_criterion_forces_of_several_components(banded):
    """incubation_force and tuler_butcher_force on a lattice with two forces: each speed's
    forces times its own opening (an outer product over the speeds once mixed them), the
    components last; equal to the chain's numbers with the second component negated."""
    v = np.array([0.3, 0.5, 0.7])
    for fn, par in ((atlas.incubation_force, [0.5, 2.0]), (atlas.tuler_butcher_force, [0.1, 0.3])):
        got = fn(v, par, lattice=banded)
        want = fn(v, par)
        assert got.shape == (3, 2, 2)
        np.testing.assert_array_equal(got[..., 0], want)
        np.testing.assert_array_equal(got[..., 1], -want)
        np.testing.assert_array_equal(fn(0.5, par[0], lattice=banded), got[1, 0])
        np.testing.assert_array_equal(fn(v, par[1], lattice=banded), got[:, 1])


def test_query_reads_the_cubes_lattice(cubes):
    """atlas query on a cube of a lattice with a band and two forces: the cube's lattice (its
    atlas_lattice attribute) decides the speed check (the band refused naming it), the forces
    (one per component, the chain's and its negative) and the exact solves; the criterion
    cube's numerics error is the largest over the solved speeds (never NaN from the band)."""
    from atlas.analysis.query import format_result, query, resolve_criterion

    inc = xr.load_dataset(cubes / "incubation.nc")
    assert np.isfinite(inc.attrs["numerics_Psi_error_estimate_max"])
    r = query(0.5, "incubation", cube_dir=cubes, tau=1.0)
    ref = query(0.5, "incubation", exact=True, tau=1.0)  # Slepyan's chain, no cube
    # on a node the cube's own stored samples answer (finite beside the band's NaN row)
    assert r.source == "cube" and np.isfinite(r.error_estimate)
    assert r.ratio == pytest.approx(ref.ratio, abs=r.error_estimate)
    # between a node and the band's row (0.46: between 0.42 and 0.5): solved exactly on the
    # cube's lattice, whose physics is the chain's
    b = query(0.46, "incubation", cube_dir=cubes, tau=1.0)
    assert b.source == "exact" and set(b.force["remote_point_force"]) == {"upper", "lower"}
    assert b.ratio == pytest.approx(query(0.46, "incubation", exact=True, tau=1.0).ratio, rel=1e-12)
    for load, f in r.force.items():
        assert set(f) == {"upper", "lower"} and f["lower"] == -f["upper"]
        assert f["upper"] == pytest.approx(ref.force[load], rel=r.error_estimate / r.ratio + 1e-12)
    ex = query(0.5, "incubation", cube_dir=cubes, exact=True, tau=1.0)
    assert ex.ratio == pytest.approx(ref.ratio, rel=1e-14) and set(ex.force[load]) == {
        "upper",
        "lower",
    }
    with pytest.raises(ValueError, match=r"v = 0\.42 lies in the band test band"):
        query(0.42, "incubation", cube_dir=cubes, tau=1.0)
    text = format_result(r, resolve_criterion("incubation", {"tau": 1.0}))
    assert "remote_point_force   upper" in text and "remote_point_force   lower" in text

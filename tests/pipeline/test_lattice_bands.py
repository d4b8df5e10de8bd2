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

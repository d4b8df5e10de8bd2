"""The strip of N rows through the configuration and the stages (`[lattice] name =
"strip"` with `rows`; the cubes carry the lattice).

Checked: the cubes of a `[lattice] name = "strip", rows = 3` configuration carry
lattice_name/lattice_rows, the profiles cube's G/G0 and force equal the API's for that strip
(same solver, same arithmetic: equal to 1e-12), and the incubation cube's Psi equals
atlas.criteria.incubation.psi(lattice=strip) to 1e-7 (the cube integrates the stored samples,
step 1/16 here, the API the closed-form W: the quick grid's documented accuracy is 1e-7 at these
speeds); N = 1 reproduces the chain's cube data to 1e-12.
"""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest
import xarray as xr

import atlas
from atlas.cli import commands as cli
from atlas.criteria import incubation
from atlas.lattices.strip import strip

CONFIG = """
title = "strip smoke"
criteria = ["incubation"]
loads = ["remote_point_force", "incident_wave"]
[lattice]
name = "strip"
rows = {rows}
[grid.v]
values = [0.3, 0.5, 0.7, 0.9]
[grid.eta]
start = -10.0
stop = 20.0
step = 0.0625
[grid.tau]
values = [0.5, 1.0, 5.0]
"""


def _build(tmp_path, rows: int):
    f = tmp_path / f"strip{rows}.toml"
    f.write_text(CONFIG.format(rows=rows))
    out = tmp_path / f"out{rows}"
    with contextlib.redirect_stderr(io.StringIO()):
        for stage in ("profiles", "incubation"):
            assert (
                cli.main(["stage", stage, "--config", str(f), "--output-dir", str(out), "--serial"])
                == 0
            )
    return out


@pytest.fixture(scope="module")
def strip3(tmp_path_factory):
    return _build(tmp_path_factory.mktemp("strip3"), 3)


def test_cubes_carry_the_strip(strip3):
    for name in ("profiles.nc", "incubation.nc"):
        ds = xr.load_dataset(strip3 / name)
        assert ds.attrs["lattice_name"] == "strip"
        assert int(ds.attrs["lattice_rows"]) == 3
        assert float(ds.attrs["lattice_c"]) == 1.0


def test_profiles_cube_equals_the_api(strip3):
    lat = strip(3)
    ds = xr.load_dataset(strip3 / "profiles.nc")
    v = ds.v.values
    np.testing.assert_allclose(ds.energy_ratio.values, atlas.energy_ratio(v, lat), rtol=1e-12)
    for load in ("remote_point_force", "incident_wave"):
        np.testing.assert_allclose(
            ds.force_ratio.sel(load=load).values,
            atlas.force_ratio(v, load, lattice=lat),
            rtol=1e-12,
        )
    # the strip's point-force relation (docs/lattices.md): F/(k u0) = sqrt[N beta G/G0 (1+v)/(1-v)]
    np.testing.assert_allclose(
        ds.force_ratio.sel(load="remote_point_force").values,
        np.sqrt(3 * ds.energy_ratio.values * (1 + v) / (1 - v)),
        rtol=1e-12,
    )


def test_incubation_cube_equals_the_api(strip3):
    ds = xr.load_dataset(strip3 / "incubation.nc")
    tau = ds.tau.values
    expected = incubation.psi(ds.v.values, tau, lattice=strip(3))
    np.testing.assert_allclose(ds.Psi.values, expected, rtol=0, atol=1e-7)


def test_one_row_strip_cube_is_the_chain(tmp_path):
    out = _build(tmp_path, 1)
    ds = xr.load_dataset(out / "incubation.nc")
    chain_psi = incubation.psi(ds.v.values, ds.tau.values)
    np.testing.assert_allclose(ds.Psi.values, chain_psi, rtol=0, atol=1e-7)
    prof = xr.load_dataset(out / "profiles.nc")
    np.testing.assert_allclose(
        prof.energy_ratio.values, atlas.energy_ratio(prof.v.values), rtol=1e-12
    )


def test_cubes_carry_their_lattice_and_refuse_another(strip3, tmp_path):
    """atlas_lattice holds the lattice's mapping (read back by lattice_from_mapping); v_over_c
    rides along v; read_cube refuses the cube under a configuration of another lattice (an
    incubation cube once got built silently from another lattice's profiles.nc), and a
    criterion stage run on such a configuration stops at its input."""
    import json

    from atlas.cubes.io import CubeError, read_cube
    from atlas.pipeline.config import load_config
    from atlas.pipeline.runner import default_config_path

    ds = xr.load_dataset(strip3 / "profiles.nc")
    assert atlas.lattice_from_mapping(json.loads(ds.attrs["atlas_lattice"])) == strip(3)
    np.testing.assert_array_equal(ds["v_over_c"].values, ds["v"].values / 1.0)
    f = tmp_path / "strip5.toml"
    f.write_text(CONFIG.format(rows=5))
    other = load_config(f, default=default_config_path())
    with pytest.raises(
        CubeError,
        match=r"built for the lattice strip\(rows=3, beta=1\), the "
        r"configuration has strip\(rows=5, beta=1\)",
    ):
        read_cube(strip3 / "profiles.nc", "profiles", config=other)
    # the configuration it was built with reads it
    f.write_text(CONFIG.format(rows=3))
    read_cube(
        strip3 / "profiles.nc", "profiles", config=load_config(f, default=default_config_path())
    )
    # a stage on the other lattice refuses the stale input cube: exit 1, one line, nothing written
    f.write_text(CONFIG.format(rows=5))
    err = io.StringIO()
    before = (strip3 / "incubation.nc").read_bytes()
    with contextlib.redirect_stderr(err):
        status = cli.main(
            ["stage", "incubation", "--config", str(f), "--output-dir", str(strip3), "--serial"]
        )
    assert status != 0 and "built for the lattice strip(rows=3" in err.getvalue()
    assert (strip3 / "incubation.nc").read_bytes() == before

"""``atlas simulate``: one run from the command line, against the simulator's public entry point
called directly, against the atlas (the measured speed's steady-state force is the applied
force), and its written run (stage "run") read back.

Small chains (400 masses, dt = 0.02) keep each run under a second with the compiled engine.
Units: forces F/(k u_s), speeds v/v_c, times spacing/v_c.
"""

from __future__ import annotations

import json
import os
import subprocess

import numpy as np
import pytest
import xarray as xr

from atlas.cli import commands as cli
from atlas.cubes.io import read_cube
from atlas.simulation import simulate_chain
from tests.cubes.test_io import CHECKER

SMALL = ["--n-masses", "400", "--n0", "60", "--dt", "0.02"]


def _json(capsys, *argv) -> dict:
    assert cli.main(["simulate", *argv, *SMALL, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_the_command_is_the_simulator(capsys, tmp_path):
    """The CLI's run is simulate_chain's with the same settings: identical failure history."""
    path = tmp_path / "run.nc"
    obs = _json(
        capsys, "--criterion", "incubation", "--tau", "1", "--force", "2.5", "--output", str(path)
    )
    direct = simulate_chain(
        2.5, criterion="incubation", tau=1.0, n_masses=400, n0=60, dt=0.02, engine="auto"
    )
    run = read_cube(path, "run")
    np.testing.assert_array_equal(run["fail_site"].values, direct.fail_index)
    np.testing.assert_array_equal(run["fail_time"].values, direct.fail_time)
    np.testing.assert_array_equal(run["displacement"].values, [direct.u])  # one row
    assert obs["n_failures"] == direct.fail_index.size == run.sizes["failure"]
    assert obs["speed"] == pytest.approx(direct.observables()["speed"], rel=1e-15)
    assert run.attrs["atlas_stage"] == "run" and str(run["criterion"].values) == "incubation"
    assert float(run["tau"]) == 1.0 and np.isnan(float(run["D"]))
    assert run.atlas.lattice.label == "chain(gamma=0, beta=1)"


@pytest.mark.parametrize(
    ("argv", "force"),
    [
        (["--criterion", "brittle"], 2.0),
        (["--criterion", "incubation", "--tau", "1"], 3.0),
        (["--criterion", "tuler_butcher", "--D", "0.1", "--load", "incident_wave"], 1.25),
    ],
)
def test_from_rest_the_crack_reaches_the_atlas_state_at_its_force(capsys, argv, force):
    """The measured speed's atlas force is the applied force: within 1 % (the quick verify's
    speed errors, < 5e-4 on 400 masses, times dF/dv <= 10 on these branches, over F >= 1.25)."""
    obs = _json(capsys, *argv, "--force", str(force))
    assert obs["regime"] == "steady"
    assert obs["force_atlas_at_speed"] == pytest.approx(force, rel=1e-2)


def test_a_steady_start_at_the_atlas_force_stays_at_its_speed(capsys):
    """Started in the Wiener-Hopf state at v = 0.5 with its past, at the atlas force F(0.5),
    the chain keeps v: within 2e-3 (the time-domain error of a 400-mass chain at dt = 0.02)."""
    obs = _json(
        capsys, "--criterion", "tuler_butcher", "--D", "0.1", "--speed", "0.5", "--start", "steady"
    )
    assert obs["start"] == "steady" and obs["start_speed"] == 0.5
    assert obs["speed"] == pytest.approx(0.5, abs=2e-3)
    # the force is the atlas force at 0.5: the same as asking the atlas
    import atlas

    want = atlas.query(0.5, "tuler_butcher", load="remote_point_force", exact=True, D=0.1)
    assert obs["force"] == pytest.approx(want.force["remote_point_force"], rel=1e-6)


def test_text_output_and_a_zarr_run(capsys, tmp_path):
    assert cli.main(["simulate", "--force", "2", *SMALL, "--output", str(tmp_path / "r.zarr")]) == 0
    text = capsys.readouterr().out
    assert "brittle on chain(gamma=0, beta=1)" in text and "speed v/v_c = 0." in text
    assert f"wrote {tmp_path / 'r.zarr'}" in text
    assert cli.main(["simulate", "--force", "2", *SMALL, "--output", str(tmp_path / "r.nc")]) == 0
    a, b = read_cube(tmp_path / "r.nc", "run"), read_cube(tmp_path / "r.zarr", "run")
    keep = [n for n in a.data_vars if n not in ("wall_time", "mass_steps_per_s")]  # the clock
    xr.testing.assert_equal(a[keep], b[keep])


@pytest.mark.skipif(not os.path.exists(CHECKER), reason="compliance-checker not installed")
def test_the_written_run_is_cf_compliant(capsys, tmp_path):
    path = tmp_path / "run.nc"
    argv = ["simulate", "--criterion", "structural_temporal", "--tau", "1", "--d", "0.5"]
    assert cli.main([*argv, "--force", "3", *SMALL, "--output", str(path)]) == 0
    r = subprocess.run([CHECKER, "--test=cf:1.11", str(path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout
    run = read_cube(path, "run")
    assert float(run["structural_temporal_d"]) == 0.5  # d next to D (CF 2.3)
    assert run["site"].attrs["cartesian_axis"] == "X"
    assert run["intact"].attrs["flag_meanings"] == "broken intact"


def test_bad_input_writes_nothing(capsys, tmp_path):
    out = tmp_path / "run.nc"
    assert cli.main(["simulate", "--force", "-1", *SMALL, "--output", str(out)]) == 2
    assert "force=-1.0 out of range" in capsys.readouterr().err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_the_lattice_is_any_lattice_by_its_label(capsys, tmp_path):
    """--lattice takes a lattice's label: the run is simulate_chain's on that lattice, bit for
    bit, and the written run records the lattice's mapping (read back as the same lattice)."""
    from atlas.lattices.strip import strip

    path = tmp_path / "run.nc"
    obs = _json(capsys, "--lattice", "strip(rows=2)", "--force", "3", "--output", str(path))
    direct = simulate_chain(3.0, lattice=strip(2), n_masses=400, n0=60, dt=0.02, engine="auto")
    run = read_cube(path, "run")
    np.testing.assert_array_equal(run["fail_site"].values, direct.fail_index)
    np.testing.assert_array_equal(run["fail_time"].values, direct.fail_time)
    assert obs["lattice"] == "strip(rows=2, beta=1)" == run.atlas.lattice.label
    np.testing.assert_array_equal(run["displacement"].values, direct.u)  # (row, site)
    assert run["displacement"].dims == ("row", "site") and direct.u.shape == (2, 400)
    again = _json(capsys, "--lattice", "chain(gamma=0.2, beta=0.7)", "--force", "3")
    assert again["lattice"] == "chain(gamma=0.2, beta=0.7)"


def test_the_lattice_of_a_configuration(capsys, tmp_path):
    """--config FILE takes the lattice from the configuration's [lattice] table."""
    cfg = tmp_path / "lat.toml"
    cfg.write_text('[lattice]\nname = "chain"\ngamma = 0.1\nbeta = 2.0\n')
    obs = _json(capsys, "--config", str(cfg), "--force", "3")
    assert obs["lattice"] == "chain(gamma=0.1, beta=2)"

"""The lattice in the configuration and as a swept dimension.

Checked: the [lattice] table (defaults, round trip, each lattice's default speed grid, speeds in
units of v_c everywhere), the stages' refusal of a swept configuration, the cubes' lattice
attributes, and a small sweep
(pipelines.lattice_sweep on a coarse grid): its gamma = 0 point reproduces the default scalars
(brittle threshold 0.2741371, G/G0 minimum at 0.380303) and the default lattice's profile data
bit for bit, and its other points agree with direct API calls.
"""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest
import xarray as xr
from scipy.optimize import brentq, minimize_scalar

import atlas
from atlas.lattices.chain import CHAIN, chain
from atlas.pipeline.config import config_from_mapping, load_config
from atlas.pipeline.runner import default_config_path

SMALL = """
title = "small sweep"
criteria = ["incubation", "tuler_butcher"]
[grid.v]
start = 0.05
stop = 0.95
step = 0.05
[grid.eta]
start = -10.0
stop = 20.0
step = 0.0625
[grid.tau]
values = [0.5, 1.0, 5.0]
[grid.D]
values = [0.1, 0.5]
[numerics]
chunk_v = 10
[lattice]
gamma = { values = [0.0, 0.25] }
"""


def _default():
    return load_config(None, default=default_config_path())


def _with(**lattice):
    """The default configuration on another lattice, with that lattice's default speed grid."""
    m = _default().to_mapping()
    m["lattice"] = lattice
    del m["grid"]["v"]
    return config_from_mapping(m)


def test_default_lattice_and_round_trip():
    cfg = _default()
    assert cfg.lattice == CHAIN and cfg.swept_parameter is None
    assert cfg.to_mapping()["lattice"] == {"name": "chain", "gamma": 0.0, "beta": 1.0}
    assert "lattice=chain(gamma=0, beta=1)" in cfg.describe()
    for c in (cfg, _with(gamma=0.25), _with(beta={"start": 0.5, "stop": 2.0, "step": 0.5})):
        again = config_from_mapping(c.to_mapping())
        assert again == c and again.sha256 == c.sha256


def test_default_speed_grid_scales_with_c():
    base = _default()
    # Slepyan's chain: the default grid 0.02, 0.021, ..., 0.98 (the same array, bit for bit)
    assert np.array_equal(_with(gamma=0.0, beta=1.0).v, base.v)
    assert base.to_mapping()["grid"]["v"] == {"start": 0.02, "stop": 0.98, "step": 0.001}
    for lat in (chain(0.25, 1.0), chain(-0.2, 1.0), chain(0.0, 3.0)):
        cfg = _with(gamma=lat.gamma, beta=lat.beta)
        assert cfg.lattice == lat and cfg.speed_grid_default
        # the same fractions of c as before speeds were v/v_c everywhere: the grids' 12-decimal
        # rounding of the ends and of every point, 5e-13 each; cut at the supported top speed
        # (chain(-0.2, 1): 0.924 c, where its imaginary long-wave pair nears the real axis)
        want = base.v * lat.c
        want = want[want < lat.top_speed]
        np.testing.assert_allclose(cfg.v, want, rtol=0, atol=2e-12)
        lat.check_speeds(cfg.v)  # every speed in 0.02 c <= v < top speed
    # the windows v tau must fit the samples with the larger absolute speeds of c > 1
    with pytest.raises(ValueError, match=r"numerics\.ahead_extent must be >="):
        _with(gamma=3.0)  # c = 3.61: v_max tau_max = 0.98 * 3.61 * 10 = 35.3 > 40 - 10


def test_a_given_speed_grid_is_in_units_of_v_c():
    """The same numbers given to the API and to the configuration mean the same crack: a
    grid.v is v/v_c for every lattice (it once meant v/c off Slepyan's chain)."""
    m = _default().to_mapping()
    m["grid"]["v"] = {"values": [0.3, 1.2]}
    m["lattice"] = {"name": "chain", "gamma": 0.25, "beta": 1.0}  # c = sqrt(2)
    cfg = config_from_mapping(m)
    np.testing.assert_array_equal(cfg.v, [0.3, 1.2])
    m["grid"]["v"] = {"values": [0.3, 1.5]}
    with pytest.raises(ValueError, match=r"grid\.v = 1\.5 is at or above the top speed 1\.414"):
        config_from_mapping(m)


def test_sweep_points():
    cfg = _with(gamma={"values": [-0.1, 0.0, 0.3]})
    assert cfg.swept_parameter == "gamma"
    pts = cfg.lattice_points()
    assert [x for x, _ in pts] == [-0.1, 0.0, 0.3]
    assert [p.lattice for _, p in pts] == [chain(-0.1), CHAIN, chain(0.3)]
    assert pts[1][1].title == f"{cfg.title} [chain(gamma=0, beta=1)]"
    with pytest.raises(ValueError, match=r"lattice\.gamma is a grid \(a swept lattice\)"):
        cfg.require_single_lattice()


def test_stage_refuses_a_swept_configuration(tmp_path):
    from atlas.cli import commands as cli

    f = tmp_path / "sweep.toml"
    f.write_text("[lattice]\ngamma = {values = [0.0, 0.1]}\n")
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        status = cli.main(
            [
                "stage",
                "profiles",
                "--config",
                str(f),
                "--output-dir",
                str(tmp_path / "out"),
                "--serial",
            ]
        )
    assert status == 2
    assert "pipelines.lattice_sweep" in err.getvalue().strip().splitlines()[-1]
    assert not list((tmp_path / "out").glob("*.nc")) if (tmp_path / "out").exists() else True


def test_lattice_sweep_cli_bad_input(tmp_path, capsys):
    from pipelines.lattice_sweep import main

    f = tmp_path / "plain.toml"
    f.write_text("[lattice]\ngamma = 0.1\n")
    assert main(["--config", str(f), "--output-dir", str(tmp_path / "o")]) == 2
    line = capsys.readouterr().err.strip().splitlines()
    assert len(line) == 1 and "sweeps no parameter" in line[0]
    f.write_text("[lattice]\nbeta = {values = [-1.0, 1.0]}\n")
    assert main(["--config", str(f), "--output-dir", str(tmp_path / "o")]) == 2
    assert "lattice beta must be finite and > 0" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    from pipelines.lattice_sweep import main

    d = tmp_path_factory.mktemp("sweep")
    (d / "small.toml").write_text(SMALL)
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        assert (
            main(["--config", str(d / "small.toml"), "--output-dir", str(d / "out"), "--serial"])
            == 0
        )
    return d / "out"


def test_sweep_cube_layout(small_sweep):
    ds = xr.load_dataset(small_sweep / "lattice_sweep.nc")
    assert list(ds["gamma"].values) == [0.0, 0.25]
    assert ds.attrs["Conventions"].startswith("CF-")
    assert ds.attrs["lattice_swept_parameter"] == "gamma"
    for name in ds.variables:
        assert "long_name" in ds[name].attrs and "units" in ds[name].attrs, name
    for g, sub in ((0.0, "lattice-gamma=0"), (0.25, "lattice-gamma=0.25")):
        for stage in ("profiles", "incubation", "tuler_butcher", "admissibility"):
            cube = xr.open_dataset(small_sweep / sub / f"{stage}.nc")
            assert cube.attrs["lattice_name"] == "chain"
            assert cube.attrs["lattice_gamma"] == g and cube.attrs["lattice_beta"] == 1.0
            assert f"chain(gamma={g:g}, beta=1)" in cube.attrs["history"]
            assert '"lattice":{"beta":1.0,"gamma":' in cube.attrs["atlas_config"]
            cube.close()


def test_sweep_slepyan_point_is_the_default(small_sweep):
    ds = xr.load_dataset(small_sweep / "lattice_sweep.nc").sel(gamma=0.0)
    # brentq to 1e-10 on the same tip slope: the default's threshold (docs: 0.2741371)
    assert float(ds["brittle_v_min"]) == pytest.approx(atlas.brittle_threshold(), abs=1e-9)
    assert float(ds["brittle_v_min"]) == pytest.approx(0.2741371, abs=1e-7)
    assert int(ds["brittle_interval_count"]) == 1
    # bounded minimisation (xatol 1e-9), science note 2: 0.380303, G/G0 = 1.146988
    assert float(ds["energy_ratio_min_speed"]) == pytest.approx(0.380303, abs=1e-6)
    assert float(ds["energy_ratio_min"]) == pytest.approx(1.146988, abs=1e-6)
    # the profiles cube of the gamma = 0 point holds exactly the default lattice's numbers
    from atlas.pipeline.stages.profiles import compute_chunk

    p = xr.load_dataset(small_sweep / "lattice-gamma=0" / "profiles.nc")
    v = p["v"].values[:3]
    want = compute_chunk(v, p["eta"].values, tuple(p["load"].values), 1 / 256, 40.0)
    assert np.array_equal(p["w"].values[:3], want["w"])
    assert np.array_equal(p["force_ratio"].values[:3], want["force_ratio"])


def test_sweep_point_against_direct_api(small_sweep):
    lat = chain(0.25, 1.0)
    ds = xr.load_dataset(small_sweep / "lattice_sweep.nc").sel(gamma=0.25)
    assert float(ds["lattice_c"]) == lat.c
    # brittle threshold: the tip-slope root by the public API (measured 0.20991 c)
    root = brentq(
        lambda x: float(atlas.tip_slope(x, lattice=lat)), 0.2 * lat.c, 0.25 * lat.c, xtol=1e-12
    )
    assert float(ds["brittle_v_min"]) == pytest.approx(root, abs=1e-9)
    assert float(ds["brittle_v_min"]) / lat.c == pytest.approx(0.20991, abs=1e-5)
    res = minimize_scalar(
        lambda x: float(atlas.energy_ratio(x, lat)),
        bounds=(0.15 * lat.c, 0.3 * lat.c),
        method="bounded",
        options={"xatol": 1e-10},
    )
    assert float(ds["energy_ratio_min_speed"]) == pytest.approx(res.x, abs=1e-7)
    # IT v_min(tau) against the criterion evaluated on freshly computed samples (extent 60,
    # not the cube's 40): the smallest admissible grid speed must be the same grid speed
    from atlas.criteria import incubation_from_samples
    from atlas.steady.samples import ahead_samples

    cfg = load_config(
        small_sweep.parent / "small.toml", default=default_config_path()
    ).lattice_points()[1][1]
    for k, tau in enumerate((1.0, 5.0)):
        adm = [bool(incubation_from_samples(ahead_samples(x, lat), tau)[1][0]) for x in cfg.v]
        want = cfg.v[adm.index(True)] if any(adm) else np.inf
        assert float(ds["incubation_v_min"].values[k]) == want


def test_sweep_figure(small_sweep, tmp_path):
    from atlas.plotting.registry import LATTICE_SWEEP_FIGURE
    from atlas.plotting.style import save_figure

    ds = xr.load_dataset(small_sweep / "lattice_sweep.nc")
    fig = LATTICE_SWEEP_FIGURE.render({"lattice_sweep_gamma": ds, "lattice_sweep_beta": ds})
    assert len(fig.axes) == 2
    # four quantities per panel: brittle, argmin G/G0, IT tau = 1 and 5
    assert len(fig.axes[0].lines) == 4
    np.testing.assert_allclose(
        fig.axes[0].lines[0].get_ydata(), ds["brittle_v_min"].values / ds["lattice_c"].values
    )
    (path,) = save_figure(fig, tmp_path / "sweep", formats=("png",))
    assert path.stat().st_size > 10_000


def test_criteria_api_takes_the_lattice(small_sweep):
    # the public criteria functions with lattice= against the sweep point's criterion cubes
    # (built by the stages from the stored samples, extent 40; the API samples reach 60):
    # Psi by the closed-form W against the Hermite W on step 1/256 (error ~1e-11 |w'''|:
    # 1e-8 is generous); the masks and Lambda come from the same functional on the same step.
    from atlas.criteria.incubation import incubation_admissible, incubation_force, psi
    from atlas.criteria.tuler_butcher import lambda_, tuler_butcher_admissible

    lat = chain(0.25, 1.0)
    inc = xr.load_dataset(small_sweep / "lattice-gamma=0.25" / "incubation.nc")
    tb = xr.load_dataset(small_sweep / "lattice-gamma=0.25" / "tuler_butcher.nc")
    v, tau, D = inc["v"].values, inc["tau"].values, tb["D"].values
    np.testing.assert_allclose(psi(v, tau, lattice=lat), inc["Psi"].values, atol=1e-8)
    assert np.array_equal(incubation_admissible(v, tau, lattice=lat), inc["admissible"].values)
    np.testing.assert_allclose(
        incubation_force(v, tau, "incident_wave", lattice=lat),
        inc["force"].sel(load="incident_wave").values,
        rtol=1e-8,
    )
    np.testing.assert_allclose(lambda_(v, D, lattice=lat), tb["Lambda"].values, rtol=1e-9)
    assert np.array_equal(tuler_butcher_admissible(v, D, lattice=lat), tb["admissible"].values)
    # Slepyan's chain: the default path, unchanged
    assert np.array_equal(psi(0.3, [1.0, 5.0]), psi(0.3, [1.0, 5.0], lattice=None))


def test_sweep_summary_jobs_equal_the_stage_summary(small_sweep):
    # the pipeline computes the points' summaries as executor jobs on the few variables they
    # read (pipelines.lattice_sweep.run_sweep); the stage's summarise reads the whole cubes:
    # the same values, bit for bit
    from atlas.pipeline.stages.lattice_sweep import point_dir, summarise

    cfg = load_config(small_sweep.parent / "small.toml", default=default_config_path())
    points = [(v, c, point_dir(small_sweep, "gamma", v)) for v, c in cfg.lattice_points()]
    want = summarise(cfg, points)
    with xr.open_dataset(small_sweep / "lattice_sweep.nc") as got:
        assert set(got.data_vars) == set(want.data_vars)
        for name in want.data_vars:
            np.testing.assert_array_equal(got[name].values, want[name].values)


def test_sweep_keeps_current_cubes_unless_forced(small_sweep, tmp_path):
    import shutil

    from pipelines.lattice_sweep import main

    out = tmp_path / "out"
    shutil.copytree(small_sweep, out)
    cube = out / "lattice-gamma=0.25" / "incubation.nc"
    stamp = cube.stat().st_mtime_ns
    argv = ["--config", str(small_sweep.parent / "small.toml"), "--output-dir", str(out)]
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        assert main([*argv, "--serial"]) == 0
        assert cube.stat().st_mtime_ns == stamp  # written with this configuration: kept
        assert main([*argv, "--serial", "--force"]) == 0
    assert cube.stat().st_mtime_ns != stamp  # --force recomputes every point's cubes

"""Cube I/O on synthetic data: CF encoding, schema and grid checks, atomic publication.

The arrays here are arbitrary numbers (not physics): these tests are about the file layer.
The cubes of the real stages are checked in test_pipeline.py.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time

import netCDF4
import numpy as np
import pytest
import xarray as xr

from atlas.cubes import schema as md
from atlas.cubes.io import CubeError, make_cube, read_cube, write_cube
from atlas.pipeline.config import config_from_mapping

CHECKER = shutil.which("compliance-checker") or os.path.join(
    os.path.dirname(sys.executable), "compliance-checker"
)


def tiny_config(**grid):
    g = {
        "v": {"start": 0.1, "stop": 0.9, "step": 0.1},
        "eta": {"start": -2.0, "stop": 6.0, "step": 0.5},
        "tau": {"values": [0.5, 1.0]},
        "D": {"values": [0.2]},
    }
    g.update(grid)
    numerics = {"chunk_v": 4, "ahead_step": 0.125, "ahead_extent": 12.0}
    return config_from_mapping({"grid": g, "loads": "all", "numerics": numerics})


def synthetic_profiles(cfg, seed=0):
    rng = np.random.default_rng(seed)
    nv, ne, nl = cfg.v.size, cfg.eta.size, len(cfg.loads)
    variables = {
        "w": rng.normal(size=(nv, ne)),
        "energy_ratio": rng.uniform(1, 3, nv),
        "force_ratio": rng.uniform(1, 3, (nv, nl)),
        "tip_slope": rng.normal(size=nv),
        "peak_ahead": rng.uniform(0, 2, nv),
        "brittle_admissible": rng.uniform(size=nv) > 0.5,
        "steady_state_exists": np.ones(nv, dtype=bool),
        "far_field_slope": rng.uniform(size=nv),
        "w_error_estimate": rng.uniform(size=nv),
        "w_ahead": rng.normal(size=(nv, cfg.eta_ahead.size)),
        "w_integral_ahead": rng.normal(size=(nv, cfg.eta_ahead.size)),
        "wave_number_ahead": rng.uniform(size=(nv, 2)),
        "wave_amplitude_ahead": rng.uniform(size=(nv, 2)),
        "wave_number_behind": rng.uniform(size=(nv, 3)),
        "wave_amplitude_behind": rng.uniform(size=(nv, 3)),
        "remainder_bound": rng.uniform(size=nv),
        "link_strength_needed": rng.uniform(1, 3, nv),
    }
    coords = {"v": cfg.v, "eta": cfg.eta, "load": list(cfg.loads), "eta_ahead": cfg.eta_ahead}
    return make_cube("profiles", coords, variables, config=cfg, numerics={"setting": 1.5})


def test_round_trip_and_encoding(tmp_path):
    cfg = tiny_config()
    ds = synthetic_profiles(cfg)
    path = write_cube(ds, tmp_path / "profiles.nc", chunk_v=4)
    back = read_cube(path, "profiles", config=cfg)
    # lossless: zlib/shuffle compress float64 exactly, so compare exactly
    for name in ds.data_vars:
        np.testing.assert_array_equal(back[name].values, ds[name].values)
    assert back["brittle_admissible"].dtype == np.int8
    assert list(back["load"].values) == list(cfg.loads)
    with netCDF4.Dataset(path) as nc:
        for c in ("v", "eta"):
            assert "_FillValue" not in nc[c].ncattrs()
        w = nc["w"]
        assert w.filters()["zlib"] and w.filters()["shuffle"]
        assert w.chunking() == [4, cfg.eta.size]  # chunked along v only
        mask = nc["brittle_admissible"]
        assert mask.dtype == np.int8 and "_FillValue" not in mask.ncattrs()
        np.testing.assert_array_equal(mask.flag_values, [0, 1])
        assert mask.flag_meanings == "not_admissible admissible"
        assert nc.Conventions == "CF-1.11" and "arXiv:1704.08222" in nc.references
        assert nc.atlas_stage == "profiles" and nc.numerics_setting == 1.5
        for name in nc.variables:
            assert nc[name].long_name
            if name != "load":
                assert nc[name].units == "1"


def test_every_variable_attributes_come_from_the_table(tmp_path):
    cfg = tiny_config()
    ds = synthetic_profiles(cfg)
    for name, var in ds.variables.items():
        want = md.attributes("profiles", name)
        assert set(want) <= set(var.attrs)
        assert var.attrs["long_name"] == want["long_name"]


@pytest.mark.skipif(not os.path.exists(CHECKER), reason="compliance-checker not installed")
def test_synthetic_cube_is_cf_compliant(tmp_path):
    path = write_cube(synthetic_profiles(tiny_config()), tmp_path / "profiles.nc")
    r = subprocess.run([CHECKER, "--test=cf:1.11", str(path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def _content(path):
    """Every variable's raw bytes and every attribute, as netCDF sees them."""
    with netCDF4.Dataset(path) as nc:
        nc.set_auto_mask(False)
        out = {"": {k: str(nc.getncattr(k)) for k in nc.ncattrs()}}
        for name, var in nc.variables.items():
            attrs = {k: str(var.getncattr(k)) for k in var.ncattrs()}
            out[name] = (np.asarray(var[...]).tobytes(), attrs, var.filters(), var.chunking())
    return out


def test_rewrite_is_identical_with_pinned_time(tmp_path, monkeypatch):
    # HDF5 object headers carry their own modification times, so whole files differ between
    # seconds; the data, attributes and encoding must not.
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    cfg = tiny_config()
    a = _content(write_cube(synthetic_profiles(cfg), tmp_path / "a.nc"))
    b = _content(write_cube(synthetic_profiles(cfg), tmp_path / "b.nc"))
    assert a == b
    assert a[""]["history"].startswith("2023-11-14T22:13:20Z")  # the pinned clock


def test_history_accumulates_one_line_per_stage():
    cfg = tiny_config()
    prof = synthetic_profiles(cfg)
    inc = make_cube(
        "incubation",
        {"v": cfg.v, "tau": cfg.tau, "load": list(cfg.loads)},
        {
            "Psi": np.ones((cfg.v.size, cfg.tau.size)),
            "opening": np.ones((cfg.v.size, cfg.tau.size)),
            "force": np.ones((cfg.v.size, cfg.tau.size, len(cfg.loads))),
            "admissible": np.ones((cfg.v.size, cfg.tau.size), bool),
            "tau_star": np.ones(cfg.v.size),  # the exact threshold incubation declares
            "link_strength_needed": np.ones((cfg.v.size, cfg.tau.size)),
        },
        config=cfg,
        inputs=[prof],
    )
    lines = inc.attrs["history"].splitlines()
    assert len(lines) == 2
    assert "stage profiles" in lines[0] and "stage incubation" in lines[1]
    assert inc.attrs["source"].startswith("admissibility-atlas 0.1.0")


def test_read_errors_name_the_problem(tmp_path):
    cfg = tiny_config()
    path = write_cube(synthetic_profiles(cfg), tmp_path / "profiles.nc")
    with pytest.raises(CubeError, match=r"does not exist: run stage 'profiles' first"):
        read_cube(tmp_path / "nothing.nc", "profiles")
    with pytest.raises(CubeError, match=r"written by stage 'profiles', expected .* 'incubation'"):
        read_cube(path, "incubation")
    other = tiny_config(v={"start": 0.1, "stop": 0.8, "step": 0.1})
    with pytest.raises(
        CubeError, match=r"grid 'v' \(9 points, 0\.1\.\.0\.9\) differs .*\(8 points"
    ):
        read_cube(path, "profiles", config=other)
    # a cube with a variable removed
    ds = xr.open_dataset(path).load().drop_vars("tip_slope")
    ds.to_netcdf(tmp_path / "cut.nc")
    with pytest.raises(CubeError, match=r"missing variable 'tip_slope'"):
        read_cube(tmp_path / "cut.nc", "profiles", config=cfg)
    (tmp_path / "junk.nc").write_bytes(b"not a netcdf file")
    with pytest.raises(CubeError, match="cannot read"):
        read_cube(tmp_path / "junk.nc", "profiles")


def test_make_and_write_refuse_bad_cubes(tmp_path):
    cfg = tiny_config()
    with pytest.raises(
        CubeError,
        match=r"missing \['energy_ratio', .*'remainder_bound', "
        r"'link_strength_needed'\]",
    ):
        make_cube(
            "profiles",
            {"v": cfg.v, "eta": cfg.eta, "load": list(cfg.loads), "eta_ahead": cfg.eta_ahead},
            {"w": np.zeros((cfg.v.size, cfg.eta.size))},
            config=cfg,
        )
    ds = synthetic_profiles(cfg)
    ds["w"].attrs.pop("units")
    with pytest.raises(CubeError, match=r"variable 'w' has no units"):
        write_cube(ds, tmp_path / "p.nc")
    assert not any(tmp_path.iterdir())  # nothing written
    with pytest.raises(CubeError, match="a mask must be boolean"):
        make_cube(
            "profiles",
            {"v": cfg.v, "eta": cfg.eta, "load": list(cfg.loads), "eta_ahead": cfg.eta_ahead},
            {**{k: ds[k].values for k in ds.data_vars}, "brittle_admissible": cfg.v},
            config=cfg,
        )


#: a process that imports the writer and builds the two cubes once, then, for each "go" line on
#: its stdin, forks a writer that rewrites the target in a loop (reporting each completed write)
#: and, when the test has SIGKILLed it, reaps it and says so; each writer is a fresh process
#: that the kill ends, without paying the imports five times
WRITER = textwrap.dedent(
    """
    import os, sys
    from tests.cubes.test_io import tiny_config, synthetic_profiles
    from atlas.cubes.io import write_cube
    cfg = tiny_config(eta={"start": -50.0, "stop": 200.0, "step": 0.005})
    cubes = [synthetic_profiles(cfg, seed=s) for s in (1, 2)]
    for line in sys.stdin:
        pid = os.fork()
        if pid == 0:
            i = 0
            while True:
                write_cube(cubes[i % 2], sys.argv[1])
                i += 1
                print("wrote", i, flush=True)
        print("writer", pid, flush=True)
        os.waitpid(pid, 0)
        print("reaped", flush=True)
    """
)


def _next_line(proc, prefix: str) -> list[str]:
    """The writer's next line that starts with ``prefix`` (a killed writer may leave a report of
    a completed write before the reaper's line)."""
    while True:
        words = proc.stdout.readline().split()
        assert words, f"the writer process ended before {prefix!r}"
        if words[0] == prefix:
            return words


def test_killed_writer_never_leaves_a_partial_file(tmp_path):
    """SIGKILL a process that rewrites a 3 MB cube in a loop, at random moments of a write.

    The writer reports each completed write; the kill lands a random fraction of one write
    period after a report, i.e. while the next cube is being encoded or written. After each
    kill the target must be one of the two complete cubes. The only other file allowed is the
    complete new cube under its hidden temporary name (a kill between naming it and renaming
    it over the target, the next system call; seen once in a suite run under load), and
    the next writer's first write must have swept it.
    """
    target = tmp_path / "profiles.nc"
    cfg = tiny_config(eta={"start": -50.0, "stop": 200.0, "step": 0.005})
    expected = [synthetic_profiles(cfg, seed=s)["w"].values for s in (1, 2)]
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    rng = np.random.default_rng(7)
    with subprocess.Popen(
        [sys.executable, "-c", WRITER, str(target)],
        cwd=root,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    ) as zygote:
        left: list = []
        for fraction in rng.uniform(0.0, 1.0, 5):
            zygote.stdin.write("go\n")
            zygote.stdin.flush()
            pid = int(_next_line(zygote, "writer")[1])
            assert _next_line(zygote, "wrote") == ["wrote", "1"]
            assert not any(p.exists() for p in left)  # swept by the new writer's first write
            t1 = time.perf_counter()
            assert _next_line(zygote, "wrote") == ["wrote", "2"]
            period = time.perf_counter() - t1
            time.sleep(fraction * period)
            os.kill(pid, signal.SIGKILL)
            _next_line(zygote, "reaped")
            left = [p for p in tmp_path.iterdir() if p != target]
            assert len(left) <= 1, left
            assert all(p.name.startswith(".profiles.nc.") for p in left), left
            assert all(p.name.endswith(f".{pid}.tmp") for p in left), left
            for path in [target, *left]:  # each one of the two complete cubes
                with xr.open_dataset(path) as ds:
                    w = ds["w"].values
                assert any(np.array_equal(w, e) for e in expected), path
        zygote.stdin.close()
        assert zygote.wait(timeout=60) == 0


def test_compression_is_chosen_by_the_data(tmp_path):
    # large variables are compressed only where zlib saves at least a third (sampled on the
    # first, middle and last chunks): an array zero beyond a front (as padded samples) yes,
    # incompressible noise no; masks and small variables always. Both read back exactly.
    from atlas.cubes.io import _encoding

    rng = np.random.default_rng(3)
    nv, ne = 96, 2048  # 1.5 MB per float variable: above ALWAYS_COMPRESSED_BYTES
    eta = np.linspace(0.0, 40.0, ne)
    v = np.linspace(0.02, 0.98, nv)
    smooth = np.where(eta[None, :] < 10.0 * v[:, None], np.exp(-eta[None, :]), 0.0)
    noise = rng.standard_normal((nv, ne))
    ds = xr.Dataset(
        {
            "smooth": (("v", "eta"), smooth),
            "noise": (("v", "eta"), noise),
            "mask": (("v", "eta"), (noise > 0).astype(np.int8)),
            "small": (("v",), rng.standard_normal(nv)),
        },
        coords={"v": v, "eta": eta},
    )
    enc = _encoding(ds, 32)
    assert enc["smooth"].get("zlib") and enc["mask"].get("zlib") and enc["small"].get("zlib")
    assert not enc["noise"].get("zlib")
    assert all(enc[k]["chunksizes"][0] == 32 for k in ("smooth", "noise", "mask"))
    path = tmp_path / "c.nc"
    ds.to_netcdf(path, encoding=enc)
    with xr.open_dataset(path) as back:
        for k in ds.data_vars:
            np.testing.assert_array_equal(back[k].values, ds[k].values)

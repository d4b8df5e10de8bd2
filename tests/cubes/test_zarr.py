"""Zarr stores: ``atlas run --store zarr`` writes every cube as ``<stage>.zarr``, chunked along v,
and every reader (``read_cube``, ``atlas info``, ``atlas.query``, ``ds.atlas``, the figures)
takes it; each cube reads back identical (values, dtypes, attributes) to the NetCDF cube of
the same run.
"""

from __future__ import annotations

import os
import subprocess

import numpy as np
import pytest
import xarray as xr
import zarr

import atlas
from atlas.cli import commands as cli
from atlas.cubes import io
from atlas.cubes.io import CubeError, read_cube, write_cube
from atlas.pipeline.config import config_from_mapping, load_config
from tests.cubes.test_io import synthetic_profiles, tiny_config
from tests.pipeline.test_pipeline import ATLAS, DEFAULT, STAGES, TINY_TOML, env, tiny_atlas

EPOCH = {"SOURCE_DATE_EPOCH": "1700000000"}  # the history timestamps: the only clock in a cube


def _run(config, out, *flags):
    r = subprocess.run(
        [ATLAS, "run", "--config", str(config), "--output-dir", str(out), *flags],
        capture_output=True,
        text=True,
        env=env(**EPOCH),
    )
    assert r.returncode == 0, r.stderr
    return r


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    """The tiny atlas as NetCDF (one run) and as Zarr (another run, --store zarr)."""
    _, cfg = tiny_atlas(tmp_path_factory.getbasetemp() / "tiny")
    base = tmp_path_factory.mktemp("stores")
    _run(cfg, base / "nc", "--processes", "2")
    _run(cfg, base / "zarr", "--processes", "2", "--store", "zarr")
    return base / "nc", base / "zarr", load_config(cfg, default=DEFAULT)


def _identical(a: xr.Dataset, b: xr.Dataset) -> None:
    xr.testing.assert_identical(a, b)  # values, dims, coordinates, every attribute
    for name in a.variables:
        assert a[name].dtype == b[name].dtype, name


def test_every_cube_kind_round_trips_identical_to_netcdf(both):
    nc, zr, cfg = both
    assert sorted(p.name for p in zr.iterdir() if not p.name.startswith(".")) == sorted(
        f"{s}.zarr" for s in STAGES
    )
    for stage in STAGES:
        a = read_cube(nc / f"{stage}.nc", stage, config=cfg)
        b = read_cube(zr / f"{stage}.zarr", stage, config=cfg)
        _identical(a, b)
        lazy = read_cube(zr / f"{stage}.zarr", stage, lazy=True)
        _identical(a, lazy.load())


def test_the_stores_are_chunked_along_v(both):
    _, zr, cfg = both
    group = zarr.open_group(str(zr / "incubation.zarr"), mode="r")
    nv, ntau = cfg.v.size, cfg.tau.size
    assert group["Psi"].shape == (nv, ntau)
    assert group["Psi"].chunks == (min(cfg.chunk_v, nv), ntau)  # the stages' own split
    assert group["force"].chunks[0] == cfg.chunk_v
    assert group.attrs["atlas_stage"] == "incubation"


def test_readers_take_either_store(both, capsys):
    nc, zr, _ = both
    # atlas info
    assert cli.main(["info", str(zr / "incubation.zarr")]) == 0
    text_z = capsys.readouterr().out
    assert cli.main(["info", str(nc / "incubation.nc")]) == 0
    text_n = capsys.readouterr().out
    assert text_z.split("\n", 1)[1] == text_n.split("\n", 1)[1]  # all but the path line
    # atlas.query from a directory of Zarr stores, and the accessor on a store
    for v, params in ((0.33, {"tau": 1.3}), (0.61, {"D": 0.07}), (0.45, {})):
        a = atlas.query(v, cube_dir=nc, **params).to_dict()
        b = atlas.query(v, cube_dir=zr, **params).to_dict()
        assert a == b
    ds = read_cube(zr / "tuler_butcher.zarr", "tuler_butcher")
    assert (
        ds.atlas.query(0.61, D=0.07).to_dict() == atlas.query(0.61, cube_dir=nc, D=0.07).to_dict()
    )
    assert ds.atlas.intervals(D=0.05) == read_cube(
        nc / "tuler_butcher.nc", "tuler_butcher"
    ).atlas.intervals(D=0.05)


def test_figures_from_zarr_stores(both, tmp_path):
    nc, zr, _ = both
    for out in (nc, zr):
        assert cli.main(["figures", "--output-dir", str(out), "--only", "err1", "fvsit"]) == 0
    for name in ("err1.png", "fvsit.png"):
        assert (zr / "figures" / name).stat().st_size > 1000
        # the same cubes, the same pixels (deterministic PNG metadata)
        assert (zr / "figures" / name).read_bytes() == (nc / "figures" / name).read_bytes()


def test_a_rebuild_in_the_other_store_replaces_the_cube(both, tmp_path):
    """A directory holds each cube once: writing one store removes the other's copy."""
    nc, _, cfg = both
    out = tmp_path / "switch"
    out.mkdir()
    for stage in ("profiles", "incubation"):
        (out / f"{stage}.nc").write_bytes((nc / f"{stage}.nc").read_bytes())
    cfg_path = tmp_path / "tiny_zarr.toml"
    cfg_path.write_text(TINY_TOML + '\n[output]\nstore = "zarr"\n')
    r = subprocess.run(
        [ATLAS, "stage", "incubation", "--config", str(cfg_path), "--output-dir", str(out)],
        capture_output=True,
        text=True,
        env=env(**EPOCH),
    )
    assert r.returncode == 0, r.stderr
    assert (out / "incubation.zarr").is_dir() and not (out / "incubation.nc").exists()
    assert (out / "profiles.nc").is_file()  # its input, read from the NetCDF file
    _identical(
        read_cube(nc / "incubation.nc", "incubation", config=cfg),
        read_cube(out / "incubation.zarr", "incubation", config=cfg),
    )


# --- the writer on synthetic data --------------------------------------------------------------


def test_configuration_names_the_store():
    base = tiny_config().to_mapping()
    cfg = config_from_mapping({**base, "output": {"store": "zarr"}})
    assert cfg.store == "zarr" and cfg.sha256 == tiny_config().sha256  # not part of the identity
    with pytest.raises(ValueError, match=r"output.store must be one of \['netcdf', 'zarr'\]"):
        config_from_mapping({**base, "output": {"store": "hdf4"}})
    with pytest.raises(ValueError, match=r"output: unknown keys \['format'\]"):
        config_from_mapping({**base, "output": {"format": "zarr"}})


def test_a_failed_write_leaves_the_previous_store(tmp_path, monkeypatch):
    cfg = tiny_config()
    path = write_cube(synthetic_profiles(cfg, seed=1), tmp_path / "profiles.zarr", chunk_v=4)
    before = read_cube(path, "profiles")

    def broken(*args):
        raise OSError("disk full")

    from atlas.core.parallel import executor

    monkeypatch.setattr(io, "_write_zarr_block", broken)  # the workers' blocks
    monkeypatch.setattr(io, "PARALLEL_WRITE_BYTES", 0)
    with executor(threads=2) as ex, pytest.raises(OSError, match="disk full"):
        write_cube(synthetic_profiles(cfg, seed=2), path, chunk_v=4, ex=ex)
    monkeypatch.setattr(io, "_write_zarr_whole", broken)  # the one-pass write
    with pytest.raises(OSError, match="disk full"):
        write_cube(synthetic_profiles(cfg, seed=2), path, chunk_v=4)
    _identical(before, read_cube(path, "profiles"))
    assert [p.name for p in tmp_path.iterdir()] == ["profiles.zarr"]  # no temporary left


@pytest.mark.parametrize("moment", ["writing", "between the renames"])
def test_what_a_killed_writer_leaves_is_swept_by_the_next_write(tmp_path, moment):
    """A writer SIGKILLed while it writes its temporary store, or between setting the old store
    aside and renaming the new one into place (the store then absent), leaves hidden
    directories; the next write of the store removes them and publishes the new store."""
    import signal

    cfg = tiny_config()
    path = write_cube(synthetic_profiles(cfg, seed=1), tmp_path / "profiles.zarr", chunk_v=4)
    pid = os.fork()
    if pid == 0:  # the writer, killed at that moment
        try:
            if moment == "writing":
                write = io._write_zarr_whole

                def half_written(tmp, ds, enc):
                    write(tmp, ds.isel(v=slice(0, 2)), enc)  # a part of the store on disk
                    os.kill(os.getpid(), signal.SIGKILL)

                io._write_zarr_whole = half_written
            else:
                rename = os.replace

                def replace(src, dst, *args, **kwargs):
                    rename(src, dst, *args, **kwargs)
                    if ".old" in str(dst):  # the old store set aside, the new not yet in place
                        os.kill(os.getpid(), signal.SIGKILL)

                os.replace = replace
            write_cube(synthetic_profiles(cfg, seed=2), path, chunk_v=4)
        finally:
            os._exit(1)  # not reached when killed
    _, status = os.waitpid(pid, 0)
    assert os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGKILL
    left = sorted(p.name for p in tmp_path.iterdir() if p.name != "profiles.zarr")
    assert left and all(n.startswith(".profiles.zarr.") and n.endswith(f".{pid}.tmp") for n in left)
    assert path.exists() == (moment == "writing")
    write_cube(synthetic_profiles(cfg, seed=3), path, chunk_v=4)
    assert sorted(os.listdir(tmp_path)) == ["profiles.zarr"]
    w = synthetic_profiles(cfg, seed=3)["w"].values
    np.testing.assert_array_equal(read_cube(path, "profiles")["w"].values, w)


def test_overwrite_and_the_cache_see_the_new_store(tmp_path):
    cfg = tiny_config()
    path = tmp_path / "profiles.zarr"
    with io.cube_cache():
        write_cube(synthetic_profiles(cfg, seed=1), path, chunk_v=4)
        a = read_cube(path, "profiles")
        write_cube(synthetic_profiles(cfg, seed=2), path, chunk_v=4)
        b = read_cube(path, "profiles")
    assert not np.array_equal(a["w"].values, b["w"].values)
    np.testing.assert_array_equal(b["w"].values, synthetic_profiles(cfg, seed=2)["w"].values)
    assert sorted(os.listdir(tmp_path)) == ["profiles.zarr"]


def test_blocks_written_by_the_executor_equal_the_serial_store(tmp_path, monkeypatch):
    from atlas.core.parallel import executor

    monkeypatch.setattr(io, "PARALLEL_WRITE_BYTES", 0)  # the workers write even this cube
    ds = synthetic_profiles(tiny_config())
    serial = read_cube(write_cube(ds, tmp_path / "a" / "profiles.zarr", chunk_v=2), "profiles")
    with executor(threads=2) as ex:
        path = write_cube(ds, tmp_path / "b" / "profiles.zarr", chunk_v=2, ex=ex)
    _identical(serial, read_cube(path, "profiles"))
    _identical(serial, read_cube(write_cube(ds, tmp_path / "profiles.nc"), "profiles"))


def test_bad_stores_are_one_line_errors(tmp_path):
    bad = tmp_path / "profiles.zarr"
    bad.mkdir()
    with pytest.raises(CubeError, match="cannot read .* as a Zarr cube"):
        read_cube(bad, "profiles")
    (tmp_path / "file.zarr").write_text("x")
    with pytest.raises(CubeError, match="a file of that name exists"):
        write_cube(synthetic_profiles(tiny_config()), tmp_path / "file.zarr")


def test_the_workers_get_absolute_store_paths(tmp_path, monkeypatch):
    """A relative store path reaches the block writers as an absolute one: workers of a
    cluster run in their own working directory (another host, another folder), where the
    relative path would name another store."""
    from atlas.core.parallel import executor

    monkeypatch.setattr(io, "PARALLEL_WRITE_BYTES", 0)  # the workers write even this cube
    monkeypatch.chdir(tmp_path)
    seen = []
    write_block = io._write_zarr_block

    def recording(tmp, *args):
        seen.append(tmp)
        return write_block(tmp, *args)

    monkeypatch.setattr(io, "_write_zarr_block", recording)
    ds = synthetic_profiles(tiny_config())
    with executor(threads=2) as ex:
        path = write_cube(ds, "profiles.zarr", chunk_v=2, ex=ex)
    assert str(path) == "profiles.zarr"  # the caller's path, as given
    assert seen and all(os.path.isabs(p) and p.startswith(str(tmp_path)) for p in seen)
    _identical(read_cube(tmp_path / "profiles.zarr", "profiles"), read_cube(path, "profiles"))

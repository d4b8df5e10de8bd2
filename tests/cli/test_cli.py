"""The ``atlas`` command line: info, config, error reporting, progress bars."""

from __future__ import annotations

import io
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import netCDF4
import numpy as np
import psutil
import pytest
import xarray as xr

import atlas
from atlas.cli import commands as cli
from atlas.core.parallel import Executor, progress_enabled
from atlas.pipeline import runner

# the shared small atlas (built once per session)
from tests.pipeline.test_pipeline import ROOT, data_bytes, env, tiny_atlas

ATLAS = str(Path(sys.executable).parent / "atlas")


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    return tiny_atlas(tmp_path_factory.getbasetemp() / "tiny")


def test_entry_point_is_installed():
    r = subprocess.run([ATLAS, "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and r.stdout.strip() == f"atlas {atlas.__version__}"


def test_info_summarises_a_profiles_cube(built, capsys):
    out, _ = built
    assert cli.main(["info", str(out / "profiles.nc")]) == 0
    text = capsys.readouterr().out
    assert "atlas_stage: profiles" in text
    assert "  v                             5  0.2 .. 0.9" in text
    assert "  eta                         385  -8 .. 16  step 0.0625" in text
    assert "w(v, eta) float64  normalised displacement profile [1]" in text
    assert "brittle_admissible(v) int8" in text
    assert "w_error_estimate_max:" in text
    assert "stage profiles:" in text and "arXiv:1704.08222" in text
    with xr.open_dataset(out / "profiles.nc") as ds:
        mask, v = ds["brittle_admissible"].values.astype(bool), ds["v"].values
    # the printed intervals are the maximal runs of the stored mask
    runs = []
    for i in np.flatnonzero(mask):
        if runs and runs[-1][1] == v[i - 1]:
            runs[-1][1] = v[i]
        else:
            runs.append([v[i], v[i]])
    printed = " U ".join(f"[{a:.4g}, {b:.4g}]" for a, b in runs) if runs else "none"
    assert f"  brittle: {printed}" in text


def test_info_lists_intervals_of_the_summary_cube(built, capsys):
    out, _ = built
    assert cli.main(["info", str(out / "admissibility.nc")]) == 0
    text = capsys.readouterr().out
    assert "admissible intervals of v/v_c:" in text
    with xr.open_dataset(out / "admissibility.nc") as ds:
        taus = ds["tau"].values
        n = int(ds["incubation_interval_count"].values[-1])
        lo = ds["incubation_interval_lo"].values[-1, :n]
        hi = ds["incubation_interval_hi"].values[-1, :n]
    expected = " U ".join(f"[{a:.4g}, {b:.4g}]" for a, b in zip(lo, hi, strict=True)) or "none"
    assert f"  incubation tau={taus[-1]:.4g}: {expected}" in text


def test_config_command_prints_the_resolved_configuration(capsys):
    assert cli.main(["config"]) == 0
    text = capsys.readouterr().out
    assert '"chunk_v": 32' in text and "v=[0.02..0.98]x961" in text
    assert "eta=[-20..40]x1921" in text and "tau=[0.05..10]x200" in text


def test_errors_exit_2_with_one_line(tmp_path, capsys):
    assert cli.main(["info", str(tmp_path / "none.nc")]) == 2
    assert "atlas: error:" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[grid.v]\nvalues = [0.5, 0.4]\n")
    assert cli.main(["run", "--config", str(bad), "--output-dir", str(tmp_path / "o")]) == 2
    assert "grid.v: values must be sorted" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    # any configured criterion is a stage name: an unknown one is one line, nothing written
    assert cli.main(["stage", "no_such_stage", "--output-dir", str(tmp_path / "o")]) == 2
    assert "got 'no_such_stage'" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    with pytest.raises(SystemExit):  # argparse: --workers and --serial are exclusive
        cli.main(["run", "--workers", "2", "--serial"])


def _double(x):
    return {"x": 2 * x}


def test_progress_bar_counts_speeds_only_on_a_terminal(monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    assert not progress_enabled()  # not a TTY
    fake_tty = io.StringIO()
    fake_tty.isatty = lambda: True
    monkeypatch.setattr(sys, "stderr", fake_tty)
    assert progress_enabled()
    ex = Executor("serial")
    res = ex.map(_double, [(np.arange(3),), (np.arange(2),)], sizes=[3, 2], desc="demo")
    np.testing.assert_array_equal(res[1]["x"], [0, 2])
    bar = fake_tty.getvalue()
    assert "demo" in bar and "5/5" in bar and "speed/s" in bar
    monkeypatch.setenv("CI", "true")
    assert not progress_enabled()  # never under CI


# --- one-line errors everywhere --------------------------------------------


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("atlas: error: ")
    return err[0]


def test_an_output_dir_that_is_a_file_is_refused_before_computing(
    built, tmp_path, capsys, monkeypatch
):
    _, cfg = built
    f = tmp_path / "cubes"
    f.write_text("not a directory")

    def no_compute(*a, **k):  # the check must come before any stage starts
        raise AssertionError("a stage ran")

    monkeypatch.setattr(runner, "run_stage", no_compute)
    monkeypatch.setattr(runner, "run_stages", no_compute)  # what `atlas run` calls
    for cmd in (["run"], ["stage", "profiles"]):
        assert cli.main([*cmd, "--config", str(cfg), "--output-dir", str(f)]) == 2
        assert f"--output-dir {f} is a file, not a directory" in _one_error_line(capsys)
    assert cli.main(["run", "--config", str(cfg), "--output-dir", str(f / "sub")]) == 2
    assert f"{f} is a file, not a directory" in _one_error_line(capsys)
    assert f.read_text() == "not a directory"


@pytest.mark.parametrize(
    ("flags", "other"),
    [
        (["--processes", "2"], "processes"),
        (["--workers", "2"], "workers"),
        (["--serial"], "serial"),
        (["--scheduler", "tcp://127.0.0.1:1"], "scheduler"),
    ],
)
def test_threads_with_another_scheduler_is_refused(built, tmp_path, capsys, flags, other):
    _, cfg = built
    out = tmp_path / "o"
    argv = ["run", "--config", str(cfg), "--output-dir", str(out), "--threads", "2", *flags]
    assert cli.main(argv) == 2
    assert f"threads cannot be combined with {other}" in _one_error_line(capsys)
    assert not out.exists()


def test_threads_with_a_cluster_from_the_environment_is_refused(
    built, tmp_path, capsys, monkeypatch
):
    _, cfg = built
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "tcp://127.0.0.1:1")
    argv = ["run", "--config", str(cfg), "--output-dir", str(tmp_path), "--threads", "2"]
    assert cli.main(argv) == 2
    assert "DASK_SCHEDULER_ADDRESS" in _one_error_line(capsys)


def _copy(built, tmp_path) -> tuple[Path, Path]:
    out, cfg = built
    dst = tmp_path / "atlas"
    shutil.copytree(out, dst)
    return dst, cfg


@pytest.mark.parametrize("damage", ["truncate", "garbage", "empty"])
def test_an_unreadable_input_cube_is_named_with_how_to_rebuild_it(built, tmp_path, capsys, damage):
    out, cfg = _copy(built, tmp_path)
    cube = out / "profiles.nc"
    data = cube.read_bytes()
    cube.write_bytes(
        {"truncate": data[: len(data) // 2], "garbage": b"\x00" * 4096, "empty": b""}[damage]
    )
    before = (out / "incubation.nc").read_bytes()
    assert (
        cli.main(
            ["stage", "incubation", "--config", str(cfg), "--output-dir", str(out), "--serial"]
        )
        == 2
    )
    line = _one_error_line(capsys)
    assert str(cube) in line and "rebuild it with `atlas stage profiles" in line
    assert (out / "incubation.nc").read_bytes() == before  # nothing written


@pytest.mark.slow
def test_make_rebuilds_a_truncated_cube_rather_than_trusting_its_timestamp(built, tmp_path):
    out, cfg = _copy(built, tmp_path)
    cube = out / "incubation.nc"
    cube.write_bytes(cube.read_bytes()[:5000])
    os.utime(cube)  # newer than everything it depends on
    cmd = [
        "make",
        "--no-print-directory",
        "-C",
        str(ROOT),
        "cubes",
        f"OUT={out}",
        f"CONFIG={cfg}",
        "VENV_DEP=",
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env())
    assert r.returncode == 0, r.stderr
    assert f"unreadable cube(s) {cube}" in r.stdout
    assert "stage incubation" in r.stdout and "stage profiles" not in r.stdout
    with netCDF4.Dataset(cube) as nc:  # readable again, same data as the original build
        assert nc.getncattr("atlas_stage") == "incubation"
    assert data_bytes(cube) == data_bytes(built[0] / "incubation.nc")


# --- Ctrl-C ------------------------------------------------------------------------------------

SLOW_TOML = """
title = "interrupt test"
[grid.v]
start = 0.3
stop = 0.9
step = 0.001
[grid.eta]
start = -4.0
stop = 8.0
step = 0.25
[grid.tau]
values = [1.0]
[grid.D]
values = [0.1]
[numerics]
chunk_v = 4
ahead_extent = 20.0
"""


def _group_alive(pgid: int) -> list[psutil.Process]:
    alive = []
    for p in psutil.process_iter(["pid", "status"]):
        try:
            if os.getpgid(p.pid) == pgid and p.status() != psutil.STATUS_ZOMBIE:
                alive.append(p)
        except (ProcessLookupError, psutil.NoSuchProcess):
            continue
    return alive


@pytest.mark.parametrize(
    "flags",
    [
        [],
        pytest.param(["--processes", "2"], marks=pytest.mark.slow),
        pytest.param(["--workers", "2"], marks=pytest.mark.slow),
    ],
    ids=["threads", "processes", "localcluster"],
)
def test_ctrl_c_prints_one_line_exits_130_and_stops_every_worker(built, tmp_path, flags):
    """SIGINT to the whole process group (what Ctrl-C in a terminal does) while the profiles
    stage computes: one line, status 130, the previous cubes byte-identical, no file added,
    and no process of the group left running."""
    out, _ = _copy(built, tmp_path)
    cfg = tmp_path / "slow.toml"
    cfg.write_text(SLOW_TOML)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    proc = subprocess.Popen(
        [ATLAS, "run", "--config", str(cfg), "--output-dir", str(out), *flags],
        stderr=subprocess.PIPE,
        text=True,
        env=env(),
        start_new_session=True,
    )
    first = proc.stderr.readline()  # printed when the first stage starts computing
    # 601 speeds: several seconds of work even on an idle machine, so the interrupt lands
    # mid-stage; only the chunks already running finish before the shutdown
    assert "atlas: stage profiles: 601 speeds" in first, first
    try:
        proc.wait(timeout=1.0)  # let the workers get busy
    except subprocess.TimeoutExpired:
        pass
    assert proc.returncode is None, "the stage finished before the interrupt"
    os.killpg(proc.pid, signal.SIGINT)
    rest = proc.stderr.read()
    assert proc.wait(timeout=60) == 130
    assert rest.strip().splitlines() == [cli.INTERRUPTED], rest
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert after == before
    # the executor has shut its workers down before the exit; allow the OS a moment to reap
    psutil.wait_procs(_group_alive(proc.pid), timeout=5)
    assert not _group_alive(proc.pid)


# --- atlas info on what is not one atlas cube ------------------------------------------------


def test_info_on_a_directory_says_so_and_lists_its_cubes(built, capsys):
    out, _ = built
    assert cli.main(["info", str(out)]) == 2
    line = _one_error_line(capsys)
    assert "is a directory" in line and "profiles.nc" in line


def test_info_on_several_files_prints_each(built, capsys):
    out, _ = built
    assert cli.main(["info", str(out / "profiles.nc"), str(out / "incubation.nc")]) == 0
    text = capsys.readouterr().out
    assert "atlas_stage: profiles" in text and "atlas_stage: incubation" in text
    assert text.index(str(out / "profiles.nc")) < text.index(str(out / "incubation.nc"))


def test_info_on_a_foreign_netcdf_file_and_on_a_non_netcdf_file(tmp_path, capsys):
    f = tmp_path / "foreign.nc"
    xr.Dataset(
        {"T": (("x",), np.arange(3.0), {"units": "K"})}, coords={"x": [0.0, 1.0, 2.0]}
    ).to_netcdf(f, engine="netcdf4")
    assert cli.main(["info", str(f)]) == 0
    text = capsys.readouterr().out
    assert "not an atlas cube" in text and "T(x) float64" in text and "scale: K" in text
    assert "admissible intervals" not in text
    g = tmp_path / "notes.nc"
    g.write_text("hello")
    assert cli.main(["info", str(g)]) == 2
    assert "cannot read" in _one_error_line(capsys)


def test_info_shows_units_and_scales(built, capsys):
    out, _ = built
    assert cli.main(["info", str(out / "incubation.nc"), str(out / "tuler_butcher.nc")]) == 0
    text = capsys.readouterr().out
    tau_line = next(x for x in text.splitlines() if x.startswith("  tau "))
    d_line = next(x for x in text.splitlines() if x.startswith("  D "))
    v_line = next(x for x in text.splitlines() if x.startswith("  v "))
    # the scales are the cubes' units_scale attributes, as the schema wrote them
    assert "[spacing / v_c]" in tau_line and "[spacing / v_c]" in d_line and "[v_c]" in v_line
    assert "units: dimensionless units" in text
    with xr.open_dataset(out / "incubation.nc") as ds:
        want = {
            n: ds[n].attrs["units_scale"] for n in ds.data_vars if "flag_values" not in ds[n].attrs
        }
    for line in text.splitlines():
        if line.startswith("  ") and "(v" in line and "float" in line:
            name = line.split("(")[0].strip()
            if name in want:
                shown = "1 (a pure number)" if want[name] == "1" else want[name]
                assert f"scale: {shown}" in line, line
    assert "admissible(v, tau) int8" in text
    assert "scale: flag 0 not_admissible, 1 admissible" in text


# --- configurations by name, figures from the CLI ---------------------------------------------


def test_embedded_configurations_by_name(capsys):
    assert cli.main(["config", "--config", "quick"]) == 0
    assert "quick, coarse grid" in capsys.readouterr().out
    assert cli.main(["config", "--config", "no_such_config"]) == 2
    line = _one_error_line(capsys)
    # every embedded configuration (atlas/configs/*.toml) is named, in order
    names = sorted(p.stem for p in (Path(cli.__file__).parents[1] / "configs").glob("*.toml"))
    assert {"beta_sweep", "default", "gamma_sweep", "quick"} <= set(names)
    assert f"not an embedded configuration ({', '.join(names)})" in line


def test_figures_subcommand(built, tmp_path, capsys):
    assert cli.main(["figures", "--list"]) == 0
    names = capsys.readouterr().out
    assert "err1" in names and "map_tuler_butcher" in names
    assert cli.main(["figures", "--output-dir", str(tmp_path / "none")]) == 2
    assert "not a directory of cubes" in _one_error_line(capsys)
    out, _ = _copy(built, tmp_path)
    assert cli.main(["figures", "--output-dir", str(out), "--only", "err1"]) == 0
    assert (out / "figures" / "err1.png").stat().st_size > 1000


# --- custom configurations get their own directory --------------------------


@pytest.mark.parametrize(
    ("args", "out"),
    [
        ([], "outputs"),
        (["CONFIG=/somewhere/my_study.toml"], "outputs/my_study"),
        (["CONFIG=/somewhere/my_study.toml", "OUT=/tmp/elsewhere"], "/tmp/elsewhere"),
        (["CONFIG=atlas/configs/default.toml"], "outputs"),
    ],
)
def test_make_atlas_writes_a_custom_configuration_to_its_own_directory(args, out):
    r = subprocess.run(
        ["make", "--no-print-directory", "-n", "-B", "-C", str(ROOT), "cubes", "VENV_DEP=", *args],
        capture_output=True,
        text=True,
        env=env(),
    )
    stages = [line for line in r.stdout.splitlines() if " stage profiles " in line]
    assert stages, r.stdout + r.stderr
    assert stages[0].split("--output-dir ")[1].split()[0] == out


# --- the same bytes without OMP_NUM_THREADS ---------------------------------


def _clean_env() -> dict:
    e = env()
    for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        e.pop(k, None)
    return e


def test_the_package_pins_its_blas_threads():
    code = (
        "from atlas.core.parallel import pin_blas_threads; pin_blas_threads(); "
        "from threadpoolctl import threadpool_info; "
        "print(sorted({(i['user_api'], i['num_threads']) for i in threadpool_info()}))"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=_clean_env()
    )
    assert r.returncode == 0, r.stderr
    pools = eval(r.stdout)  # noqa: S307 - our own printed list of tuples
    assert pools and all(n == 1 for _, n in pools), pools


@pytest.mark.slow
def test_a_plain_run_without_omp_num_threads_gives_the_same_bytes(built, tmp_path):
    """`atlas run` with its default threaded scheduler and with the process pool, without
    OMP_NUM_THREADS: the cubes' values have the bytes of those make built (the threaded and
    process-pool legs of the scheduler identity; tests/pipeline/test_pipeline.py has the
    serial and LocalCluster legs)."""
    ref, cfg = built  # built by make, which sets OMP_NUM_THREADS=1
    for flags in ([], ["--processes", "2"]):
        out = tmp_path / "_".join(flags or ["threads"])
        r = subprocess.run(
            [ATLAS, "run", "--config", str(cfg), "--output-dir", str(out), *flags],
            capture_output=True,
            text=True,
            env=_clean_env(),
            cwd=tmp_path,
        )
        assert r.returncode == 0, r.stderr
        for stage in ("profiles", "incubation", "tuler_butcher", "admissibility"):
            assert data_bytes(out / f"{stage}.nc") == data_bytes(ref / f"{stage}.nc"), stage


def test_machine_and_solver_failures_are_one_line_with_status_1(
    built, tmp_path, capsys, monkeypatch
):
    import atlas.core.errors

    _, cfg = built

    def fail(*a, **k):
        raise atlas.core.errors.SolverError("no solution at v=0.3")

    monkeypatch.setattr(runner, "run_stages", fail)
    assert cli.main(["run", "--config", str(cfg), "--output-dir", str(tmp_path)]) == 1
    assert _one_error_line(capsys) == "atlas: error: SolverError: no solution at v=0.3"

    def full(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(runner, "run_stages", full)
    assert cli.main(["run", "--config", str(cfg), "--output-dir", str(tmp_path)]) == 1
    assert "No space left on device" in _one_error_line(capsys)

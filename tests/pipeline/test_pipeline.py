"""The staged pipeline on a small grid: cube contents, provenance, determinism across
schedulers, make's incremental rebuilds, atomicity under SIGKILL, and refusal of bad input.

One small atlas is built once (through ``make cubes``, so the Makefile is exercised too) and
shared by the tests of this module and of test_cli.py.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import netCDF4
import numpy as np
import pytest
import xarray as xr

from atlas.cli.commands import main as cli_main
from atlas.cubes import schema as md
from atlas.cubes.io import read_cube, write_cube
from atlas.pipeline.config import load_config
from atlas.pipeline.runner import LOCK_NAME

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
ATLAS = str(BIN / "atlas")
CHECKER = str(BIN / "compliance-checker")
DEFAULT = ROOT / "atlas" / "configs" / "default.toml"

# Speeds on both sides of the brittle threshold (~0.27, paper section 2.1), two per task so
# every stage runs several chunks; tau and D span the paper's admissibility changes.
TINY_TOML = """
title = "test atlas (tiny grid)"
[grid.v]
values = [0.2, 0.3, 0.5, 0.7, 0.9]
[grid.eta]
start = -8.0
stop = 16.0
step = 0.0625
[grid.tau]
values = [0.5, 1.0, 3.0, 5.0]
[grid.D]
values = [0.01, 0.05, 0.13, 0.5]
[numerics]
chunk_v = 2
"""

_BUILT: dict[str, Path] = {}
#: the stages of the tiny atlas: profiles, the default criteria (one generic stage each),
#: admissibility
STAGES = md.stage_names(load_config(None, default=DEFAULT).cube_criteria)


def env(**extra) -> dict:
    e = {**os.environ, "CI": "1", "OMP_NUM_THREADS": "1", **extra}
    e.pop("DASK_SCHEDULER_ADDRESS", None)
    return e


def make(*args, out: Path, config: Path, check=True) -> subprocess.CompletedProcess:
    cmd = ["make", "--no-print-directory", "-C", str(ROOT), *args, f"OUT={out}", f"CONFIG={config}"]
    cmd.append("VENV_DEP=")  # the venv is the one running these tests: never reinstall it
    r = subprocess.run(cmd, capture_output=True, text=True, env=env())
    if check and r.returncode != 0:
        raise AssertionError(f"{cmd} failed:\n{r.stdout}\n{r.stderr}")
    return r


def tiny_atlas(base: Path) -> tuple[Path, Path]:
    """Build (once per session) the tiny atlas with make; return (output dir, config path)."""
    if "out" not in _BUILT:
        base.mkdir(parents=True, exist_ok=True)
        cfg = base / "tiny.toml"
        cfg.write_text(TINY_TOML)
        out = base / "atlas"
        make("cubes", out=out, config=cfg)
        _BUILT.update(out=out, config=cfg)
    return _BUILT["out"], _BUILT["config"]


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    return tiny_atlas(tmp_path_factory.getbasetemp() / "tiny")


@pytest.fixture(scope="module")
def cubes(built):
    out, cfg_path = built
    cfg = load_config(cfg_path, default=DEFAULT)
    return {s: read_cube(out / f"{s}.nc", s, config=cfg) for s in STAGES}, cfg


def run_atlas(*args, check=False, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        [ATLAS, *map(str, args)], capture_output=True, text=True, env=env(), cwd=ROOT, **kw
    )


def data_bytes(path: Path) -> dict[str, bytes]:
    """Raw bytes of every variable's values (timestamps live in attributes, not here)."""
    with netCDF4.Dataset(path) as nc:
        nc.set_auto_mask(False)
        return {name: np.asarray(var[...]).tobytes() for name, var in nc.variables.items()}


# --- contents ---------------------------------------------------------------------------------


def test_every_cube_passes_the_cf_checker(built, tmp_path):
    """One checker process for every cube: with one ``--output`` per cube it checks each cube on
    its own (its exit status is 0 only if every cube passes with no checker exception), and the
    per-cube reports name the failing stage. One start instead of one per cube (~1.2 CPU s each,
    its imports)."""
    out, _ = built
    reports = {stage: tmp_path / f"{stage}.txt" for stage in STAGES}
    argv = [CHECKER, "--test=cf:1.11", *(f"--output={p}" for p in reports.values())]
    r = subprocess.run(
        [*argv, *(str(out / f"{stage}.nc") for stage in STAGES)], capture_output=True, text=True
    )
    texts = {stage: p.read_text() for stage, p in reports.items()}
    assert r.returncode == 0, f"{r.stderr}\n" + "\n".join(f"{s}: {t}" for s, t in texts.items())
    for stage, text in texts.items():  # each cube was checked, with its own report
        assert f"dataset from: {out / stage}.nc" in r.stderr
        assert "All tests passed!" in text, (stage, text)


def test_schema_labels_and_provenance(cubes):
    ds_by_stage, cfg = cubes
    # profiles: its own line; a criterion cube: profiles' and its own; admissibility: every
    # upstream stage's line and its own
    criteria = [s for s in STAGES if s not in ("profiles", "admissibility")]
    upstream = {"profiles": 1, **dict.fromkeys(criteria, 2), "admissibility": 2 + len(criteria)}
    for stage, ds in ds_by_stage.items():
        for name, var in ds.variables.items():
            assert var.attrs.get("long_name"), (stage, name)
            if var.dtype != object:
                assert var.attrs.get("units") == "1", (stage, name)
            if md.is_mask(stage, name):
                assert var.dtype == np.int8
                np.testing.assert_array_equal(var.attrs["flag_values"], [0, 1])
                assert set(np.unique(var.values)) <= {0, 1}
        a = ds.attrs
        assert a["Conventions"] == "CF-1.11" and a["atlas_stage"] == stage
        assert "arXiv:1704.08222" in a["references"] and "Gorbushin" in a["references"]
        assert "admissibility-atlas 0.1.0" in a["source"]
        assert "v_c = sqrt(k/M) = 1" in a["unit_system"]
        assert a["atlas_config_sha256"] == cfg.sha256
        lines = a["history"].splitlines()
        # one line per stage that wrote or transformed the data, oldest first
        assert len(lines) == upstream[stage], lines
        assert f"stage {stage}:" in lines[-1]
        assert any(k.startswith("numerics_") for k in a), stage
    np.testing.assert_array_equal(ds_by_stage["profiles"]["v"].values, cfg.v)


def test_cubes_are_consistent_with_each_other(cubes):
    ds, _ = cubes
    prof, inc, tb, adm = (
        ds[s] for s in ("profiles", "incubation", "tuler_butcher", "admissibility")
    )
    # w = u/u0 is 1 at the tip by definition; the transform's error bound is < 1e-6
    i0 = int(np.flatnonzero(prof["eta"].values == 0.0)[0])
    np.testing.assert_allclose(prof["w"].values[:, i0], 1.0, rtol=0, atol=1e-6)
    # opening = 1/Psi and force = force_ratio/Psi are one floating-point division each
    psi = inc["Psi"].values
    pos = psi > 0
    np.testing.assert_allclose(inc["opening"].values[pos], 1 / psi[pos], rtol=1e-15)
    fr = prof["force_ratio"].values
    np.testing.assert_allclose(
        inc["force"].values[pos], (fr[:, None, :] / psi[:, :, None])[pos], rtol=1e-15
    )
    lam = tb["Lambda"].values
    np.testing.assert_allclose(tb["opening"].values, 1 / lam, rtol=1e-15)
    np.testing.assert_allclose(tb["force"].values, fr[:, None, :] / lam[:, :, None], rtol=1e-15)
    # the summary cube carries the stage masks unchanged
    np.testing.assert_array_equal(adm["brittle"].values, prof["brittle_admissible"].values)
    np.testing.assert_array_equal(adm["incubation"].values, inc["admissible"].values)
    np.testing.assert_array_equal(adm["tuler_butcher"].values, tb["admissible"].values)
    np.testing.assert_array_equal(adm["D_star"].values, tb["D_star"].values)
    np.testing.assert_array_equal(adm["D_upper"].values, tb["D_upper"].values)
    np.testing.assert_array_equal(adm["tau_star"].values, inc["tau_star"].values)
    # the tiny D grid (<= 0.5) lies below every D**(v) (>= 17.2, science note 6): TB has its root
    # everywhere, no NaN
    assert np.all(tb["Lambda_root_exists"].values == 1) and not np.isnan(lam).any()
    # generalised TB and structural-temporal: the same single divisions, masks copied unchanged; at
    # p = 2 the generalised Tuler-Butcher cube is TB's bit for bit (TB's own rule and solver)
    gtb, st = ds["generalised_tuler_butcher"], ds["structural_temporal"]
    for cube, ratio in ((gtb, "Lambda"), (st, "Psi")):
        r = cube[ratio].values
        ok = r > 0
        np.testing.assert_allclose(cube["opening"].values[ok], 1 / r[ok], rtol=1e-15)
        assert np.all(np.isinf(cube["opening"].values[~ok]))
        want = fr.reshape(fr.shape[0], 1, 1, -1) / r[..., None]
        np.testing.assert_allclose(cube["force"].values[ok], want[ok], rtol=1e-15)
        np.testing.assert_array_equal(
            adm[cube.attrs["atlas_stage"]].values, cube["admissible"].values
        )
    p2 = gtb.sel(p=2.0)
    np.testing.assert_array_equal(p2["Lambda"].values, lam)
    np.testing.assert_array_equal(p2["admissible"].values, tb["admissible"].values)
    np.testing.assert_array_equal(p2["D_star"].values, tb["D_star"].values)


def test_interval_lists_reproduce_the_masks(cubes):
    ds, _ = cubes
    adm = ds["admissibility"]
    v = adm["v"].values

    def mask_from(lo, hi, n):
        m = np.zeros(v.size, bool)
        for a, b in zip(lo[:n], hi[:n], strict=True):
            m |= (v >= a) & (v <= b)
        return m

    n = int(adm["brittle_interval_count"])
    got = mask_from(adm["brittle_interval_lo"].values, adm["brittle_interval_hi"].values, n)
    np.testing.assert_array_equal(got, adm["brittle"].values.astype(bool))
    for crit, par in (("incubation", "tau"), ("tuler_butcher", "D")):
        for i in range(adm.sizes[par]):
            n = int(adm[f"{crit}_interval_count"].values[i])
            lo = adm[f"{crit}_interval_lo"].values[i]
            hi = adm[f"{crit}_interval_hi"].values[i]
            assert np.all(np.isnan(lo[n:])) and np.all(np.isnan(hi[n:]))
            got = mask_from(lo, hi, n)
            np.testing.assert_array_equal(got, adm[crit].values[:, i].astype(bool))


# --- determinism and schedulers --------------------------------------------------------------


def test_serial_and_localcluster_cubes_equal_the_pool_built_ones(built, tmp_path):
    """`atlas run` (every stage) serially and on a LocalCluster, each in a fresh process (no
    shared caches): every variable of every cube has identical bytes, and equals the cubes make
    built earlier with the process pool, stage by stage; only the history timestamps may differ.
    The threaded and process-pool runs of `atlas run` are compared with the same cubes by
    tests/cli/test_cli.py::test_a_plain_run_without_omp_num_threads_gives_the_same_bytes
    (there without OMP_NUM_THREADS), so all four schedulers are covered."""
    out, cfg = built
    runs = {}
    for mode, flags in (
        ("serial", ["--serial"]),
        ("cluster", ["--workers", "2"]),
    ):
        r = run_atlas("run", "--config", cfg, "--output-dir", tmp_path / mode, *flags)
        assert r.returncode == 0, r.stderr
        runs[mode] = {s: data_bytes(tmp_path / mode / f"{s}.nc") for s in STAGES}
    reference = {s: data_bytes(out / f"{s}.nc") for s in STAGES}
    for stage in STAGES:
        for mode in runs:
            assert runs[mode][stage] == reference[stage], (mode, stage)


def test_existing_cluster_by_flag_and_by_environment(built, tmp_path):
    """--scheduler ADDRESS and DASK_SCHEDULER_ADDRESS run a stage on an existing cluster."""
    from distributed import LocalCluster

    out, cfg = built
    with LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        for how in ("flag", "env"):
            d = tmp_path / how
            d.mkdir()
            shutil.copy(out / "profiles.nc", d / "profiles.nc")
            args = [ATLAS, "stage", "tuler_butcher", "--config", str(cfg), "--output-dir", str(d)]
            e = env()
            if how == "flag":
                args += ["--scheduler", cluster.scheduler_address]
            else:
                e["DASK_SCHEDULER_ADDRESS"] = cluster.scheduler_address
            r = subprocess.run(args, capture_output=True, text=True, env=e, cwd=ROOT)
            assert r.returncode == 0, r.stderr
            assert f"dask cluster at {cluster.scheduler_address}" in r.stderr
            assert data_bytes(d / "tuler_butcher.nc") == data_bytes(out / "tuler_butcher.nc")


# --- make ------------------------------------------------------------------------------------


def test_make_rerun_does_nothing(built):
    out, cfg = built
    before = {p.name: p.stat().st_mtime_ns for p in out.glob("*.nc")}
    assert make("-q", "cubes", out=out, config=cfg, check=False).returncode == 0
    r = make("cubes", out=out, config=cfg)
    assert "atlas stage" not in r.stdout
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.nc")} == before
    # touching the configuration without editing it changes nothing either
    os.utime(cfg)
    assert make("-q", "cubes", out=out, config=cfg, check=False).returncode == 0


def _would_run(out, cfg, changed: str) -> set[str]:
    r = make("-n", "-W", changed, "cubes", out=out, config=cfg)
    return {s for s in STAGES if f"atlas stage {s} " in r.stdout}


@pytest.mark.parametrize(
    ("changed", "expected"),
    [
        ("atlas/criteria/incubation.py", {"incubation", "admissibility"}),
        # the generalised Tuler-Butcher criterion imports TB's root finder (_solve, _F): a
        # real dependency
        (
            "atlas/criteria/tuler_butcher.py",
            {"tuler_butcher", "generalised_tuler_butcher", "admissibility"},
        ),
        ("atlas/criteria/structural_temporal.py", {"structural_temporal", "admissibility"}),
        ("atlas/pipeline/stages/admissibility.py", {"admissibility"}),
        ("atlas/pipeline/stages/criterion.py", set(STAGES) - {"profiles"}),
        ("atlas/criteria/base.py", set(STAGES) - {"profiles"}),
        ("atlas/pipeline/stages/profiles.py", set(STAGES)),
        ("atlas/solver/wiener_hopf.py", set(STAGES)),
        ("atlas/cubes/io.py", set(STAGES)),
    ],
)
def test_make_rebuilds_only_what_depends_on_a_change(built, changed, expected):
    assert (ROOT / changed).is_file(), f"{changed} is missing: update this test"
    out, cfg = built
    assert _would_run(out, cfg, changed) == expected


def test_make_rebuilds_when_the_configuration_content_changes(built, tmp_path):
    out, cfg = built
    other = tmp_path / "other.toml"
    other.write_text(TINY_TOML.replace("[0.5, 1.0, 3.0, 5.0]", "[0.5, 2.0]"))
    r = make("-n", "cubes", out=out, config=other)
    assert all(f"atlas stage {s} " in r.stdout for s in STAGES)


def test_make_builds_the_cube_of_a_criterion_named_in_the_configuration(built, tmp_path):
    """A plug-in criterion listed in the configuration becomes a make target (rules generated
    by `atlas list-criteria --make`) that depends on its own file; the built-ins not listed
    are no longer built."""
    out, cfg = built
    (tmp_path / "mean.py").write_text(
        "from atlas.criteria.incubation import IncubationTime\n\n\n"
        "class Mean(IncubationTime):\n    name = 'window_mean'\n\n\nMEAN = Mean()\n"
    )
    plug = tmp_path / "plug.toml"
    plug.write_text('criteria = ["mean.py:MEAN", "tuler_butcher"]\n' + TINY_TOML)
    work = tmp_path / "atlas"
    shutil.copytree(out, work)
    r = make("-n", "cubes", out=work, config=plug)
    ran = [line for line in r.stdout.splitlines() if " stage " in line]
    assert any("atlas stage window_mean " in line for line in ran), r.stdout
    assert not any("atlas stage incubation " in line for line in ran), r.stdout
    rules = (work / ".criteria.mk").read_text()
    assert f"$(OUT)/window_mean.nc: {tmp_path / 'mean.py'}" in rules
    assert "atlas/criteria/incubation.py" in rules  # the module its class comes from


# --- atomicity -------------------------------------------------------------------------------


def test_killed_stage_leaves_the_previous_cube(built, tmp_path):
    """SIGKILL `atlas stage profiles` at several moments of its run (compute, encode, write):
    the previous cube stays byte-identical and nothing else appears in the directory."""
    out, cfg = built
    # The previous cube carries a marker, so a completed rewrite would be detected.
    old = read_cube(out / "profiles.nc", "profiles")
    old.attrs["test_marker"] = "previous cube"
    write_cube(old, tmp_path / "profiles.nc")
    before = (tmp_path / "profiles.nc").read_bytes()
    t0 = time.perf_counter()
    r = run_atlas("stage", "profiles", "--config", cfg, "--output-dir", tmp_path / "timing")
    assert r.returncode == 0, r.stderr
    duration = time.perf_counter() - t0
    for fraction in (0.3, 0.6, 0.8, 0.9, 0.95):
        proc = subprocess.Popen(
            [ATLAS, "stage", "profiles", "--config", str(cfg), "--output-dir", str(tmp_path)],
            env=env(),
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        time.sleep(fraction * duration)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        names = sorted(p.name for p in tmp_path.iterdir() if p.name != LOCK_NAME)
        assert names == ["profiles.nc", "timing"], names
        now = (tmp_path / "profiles.nc").read_bytes()
        if now != before:
            # the kill came after the rename: the new cube must then be complete and valid
            read_cube(
                tmp_path / "profiles.nc", "profiles", config=load_config(cfg, default=DEFAULT)
            )
            before = now


# --- bad input -------------------------------------------------------------------------------


def _outputs(d: Path) -> dict[str, bytes]:
    """The files of an output directory but its writer's lock (``LOCK_NAME``: it records who
    holds the directory, not a result)."""
    return {p.name: p.read_bytes() for p in d.iterdir() if p.name != LOCK_NAME}


def _fails_cleanly(args, d: Path, match: str, capsys):
    """``atlas ARGS`` exits 2 with ``match`` in its one error line and writes nothing. Run in
    this process (``atlas.cli.main``, what the ``atlas`` script calls): the refusals come before
    any stage starts, and the first one also runs as the installed command, so the exit status
    of the process is checked too."""
    snapshot = _outputs(d)
    capsys.readouterr()
    assert cli_main([str(a) for a in args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("atlas: error: ") and match in err[0], err
    assert _outputs(d) == snapshot  # nothing written


def test_bad_inputs_are_refused_and_nothing_is_written(built, tmp_path, capsys):
    out, cfg = built
    d = tmp_path / "work"
    d.mkdir()
    args = ("stage", "incubation", "--config", cfg, "--output-dir", d)
    missing = "profiles.nc does not exist: run stage 'profiles' first"
    r = run_atlas(*args)  # the installed command: exit status 2, nothing written
    assert r.returncode == 2 and missing in r.stderr, (r.stdout, r.stderr)
    assert _outputs(d) == {}
    _fails_cleanly(args, d, missing, capsys)
    # an input cube from the wrong stage
    shutil.copy(out / "incubation.nc", d / "profiles.nc")
    _fails_cleanly(
        args, d, "was written by stage 'incubation', expected a cube of stage 'profiles'", capsys
    )
    # an input cube missing a variable
    with xr.open_dataset(out / "profiles.nc") as ds:
        ds.load().drop_vars("w").to_netcdf(d / "profiles.nc")
    _fails_cleanly(args, d, "missing variable 'w' required for stage profiles", capsys)
    # an input cube on other grids than the configuration
    shutil.copy(out / "profiles.nc", d / "profiles.nc")
    other = tmp_path / "other.toml"
    other.write_text(TINY_TOML.replace("[0.2, 0.3, 0.5, 0.7, 0.9]", "[0.2, 0.3, 0.5]"))
    _fails_cleanly(
        ("stage", "incubation", "--config", other, "--output-dir", d),
        d,
        "grid 'v' (5 points, 0.2..0.9) differs from the configuration (3 points, 0.2..0.5)",
        capsys,
    )
    # an invalid configuration
    bad = tmp_path / "bad.toml"
    bad.write_text("[grid.tau]\nvalues = [0.0, 1.0]\n")
    _fails_cleanly(
        ("run", "--config", bad, "--output-dir", d), d, "grid.tau: values must satisfy", capsys
    )

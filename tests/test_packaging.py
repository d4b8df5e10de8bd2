"""Packaging: the wheel builds without a deprecation warning of the
project's own, installs nothing under a generic top-level name, carries its embedded
configurations, and `atlas run --config quick` works from the installed wheel in a fresh
virtual environment, from another directory.

The fresh environment gets the dependencies from this test environment's site-packages through
a plain path in a .pth file (no network; a plain path does not process that directory's .pth
files, so the editable install of the checkout stays out of it), and the wheel with
``pip --python NEW install --no-deps``.
"""

from __future__ import annotations

import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import netCDF4
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _env() -> dict:
    import os

    e = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    e["CI"] = "1"
    return e


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    r = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-v", "-w", str(out)],
        capture_output=True,
        text=True,
        env=_env(),
    )
    assert r.returncode == 0, r.stdout + r.stderr
    wheels = list(out.glob("admissibility_atlas-*.whl"))
    assert len(wheels) == 1
    return wheels[0], r.stdout + r.stderr


@pytest.mark.slow
def test_the_wheel_builds_without_deprecation_warnings(wheel):
    _, log = wheel
    bad = [line for line in log.splitlines() if "eprecat" in line]
    assert not bad, bad


@pytest.mark.slow
def test_the_wheel_installs_only_the_atlas_package_with_its_configs(wheel):
    path, _ = wheel
    names = zipfile.ZipFile(path).namelist()
    top = {n.split("/")[0] for n in names}
    assert top == {"atlas", f"{path.name.split('-')[0]}-{path.name.split('-')[1]}.dist-info"}
    assert "atlas/configs/default.toml" in names and "atlas/configs/quick.toml" in names
    assert "atlas/pipeline/stages/profiles.py" in names and "atlas/plotting/atlas.mplstyle" in names
    assert not any(n.startswith("pipelines/") for n in names)


@pytest.mark.slow
def test_atlas_run_quick_from_the_installed_wheel_in_a_fresh_venv(wheel, tmp_path):
    path, _ = wheel
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    site = subprocess.run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True,
        text=True,
        check=True,
    )
    deps = sysconfig.get_paths()["purelib"]  # numpy, xarray, dask, ... of this environment
    Path(site.stdout.strip(), "atlas_test_deps.pth").write_text(deps + "\n")
    r = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(py), "install", "-q", "--no-deps", str(path)],
        capture_output=True,
        text=True,
        env=_env(),
    )
    assert r.returncode == 0, r.stderr
    work = tmp_path / "elsewhere"  # not the checkout: nothing may come from the repository
    work.mkdir()
    probe = subprocess.run(
        [
            str(py),
            "-c",
            "import atlas, importlib.util; print(atlas.__file__);"
            " print(importlib.util.find_spec('pipelines'))",
        ],
        capture_output=True,
        text=True,
        cwd=work,
        env=_env(),
    )
    where, pipelines = probe.stdout.split()
    assert where.startswith(str(venv)), where  # the wheel, not the editable checkout
    assert pipelines == "None"
    r = subprocess.run(
        [
            str(venv / "bin" / "atlas"),
            "run",
            "--config",
            "quick",
            "--output-dir",
            "out",
            "--serial",
        ],
        capture_output=True,
        text=True,
        cwd=work,
        env=_env(),
    )
    assert r.returncode == 0, r.stderr
    for stage in ("profiles", "incubation", "tuler_butcher", "admissibility"):
        assert (work / "out" / f"{stage}.nc").is_file()
    with netCDF4.Dataset(work / "out" / "profiles.nc") as nc:
        v = nc["v"][:]
        eta = nc["eta"][:]
        w0 = nc["w"][:, int(np.flatnonzero(eta == 0.0)[0])]
        brittle = nc["brittle_admissible"][:].astype(bool)
        assert "quick" in nc.getncattr("title")
    # w(0) = 1 by definition (error bound 1e-6); the brittle set starts at the first grid
    # speed above the threshold 0.274137 (docs/science.md note 1): 0.3 on the quick grid
    np.testing.assert_allclose(w0, 1.0, atol=1e-6)
    np.testing.assert_array_equal(brittle, v > 0.274137)

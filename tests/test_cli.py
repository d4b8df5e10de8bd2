"""The ``atlas`` command line: info, config, error reporting, progress bars."""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import atlas
from atlas import cli
from atlas.parallel import Executor, progress_enabled

try:  # the shared small atlas (built once per session)
    from tests.test_pipeline import tiny_atlas
except ImportError:  # pytest's default rootdir-relative import of the tests folder
    from test_pipeline import tiny_atlas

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

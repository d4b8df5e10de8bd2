"""The criteria registry end to end: a user's criterion in a file of their own (the worked
example of docs/criteria.md, run exactly as printed there) gets a cube, admissibility entries and
figures through the configuration alone; entry points; and every kind of bad plug-in or bad grid
is refused in one line with nothing written.

Grids are tiny (3-4 speeds, a short eta grid) so each build takes about a second.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import re
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import atlas
from atlas.cli import commands as cli
from atlas.criteria import registry
from atlas.pipeline.runner import LOCK_NAME
from atlas.pipeline.stages import figures

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "criteria.md"

SMALL = """
title = "plug-in test atlas"
criteria = [{criteria}]
[grid.v]
values = [0.2, 0.3, 0.5, 0.8]
[grid.eta]
start = -4.0
stop = 8.0
step = 0.0625
[numerics]
chunk_v = 2
"""


def doc_example() -> str:
    """The first python block after the 'worked example' heading of docs/criteria.md."""
    text = DOC.read_text()
    section = text[text.index("## A worked example") :]
    match = re.search(r"```python\n(.*?)```", section, re.S)
    assert match, "docs/criteria.md lost its worked example"
    return match.group(1)


def write_config(d: Path, criteria: str, extra: str = "") -> Path:
    path = d / "atlas.toml"
    path.write_text(SMALL.format(criteria=criteria) + extra)
    return path


def run(*args) -> int:
    return cli.main([*map(str, args)])


def test_docs_example_is_about_twenty_lines():
    lines = [ln for ln in doc_example().splitlines() if ln.strip()]
    assert 15 <= len(lines) <= 30, len(lines)


def test_user_criterion_from_a_file_gets_cube_admissibility_and_figures(tmp_path, monkeypatch):
    monkeypatch.setenv("ATLAS_FIGURE_PROCESSES", "1")
    plugin_dir = tmp_path / "mine"
    plugin_dir.mkdir()
    (plugin_dir / "novozhilov.py").write_text(doc_example())
    # the plug-in path is relative to the configuration file, not to the working directory
    cfg = write_config(plugin_dir, '"incubation", "novozhilov.py:NOVOZHILOV"')
    out = tmp_path / "out"
    assert run("run", "--config", cfg, "--output-dir", out, "--serial") == 0
    ds = xr.open_dataset(out / "novozhilov.nc").load()
    v, d = ds["v"].values, ds["d"].values
    np.testing.assert_array_equal(d, [0.25, 0.5, 1.0, 2.0])  # the declared default grid
    assert ds["Psi_N"].dims == ("v", "d") and ds["force"].dims == ("v", "d", "load")
    # the strength ratio is the spatial mean W(d)/d: the stored samples (cubic Hermite on
    # step-1/256 samples, error ~1e-11) against the closed-form integral of the profile; the
    # transform's own error is < 1e-8 for these speeds (docs/accuracy.md)
    exact = atlas.profile_integral(v, d) / d
    np.testing.assert_allclose(ds["Psi_N"].values, exact, rtol=0, atol=1e-8)
    # opening and force are one division each
    np.testing.assert_array_equal(ds["opening"].values, 1.0 / ds["Psi_N"].values)
    # metadata from the declaration
    assert ds["Psi_N"].attrs["long_name"] == "spatial-mean strength ratio u_s/u0"
    assert ds["d"].attrs["long_name"] == "structural length"
    assert ds.attrs["atlas_stage"] == "novozhilov"
    # v = 0.8 is brittle-admissible (w < 1 ahead) and w decreases ahead of the tip, so every
    # window mean is below the first one: admissible for every d
    assert ds["admissible"].sel(v=0.8).values.all()
    # the admissibility summary: its mask, v_min per d, the grid-snapped d*(v), intervals
    adm = xr.open_dataset(out / "admissibility.nc").load()
    np.testing.assert_array_equal(adm["novozhilov"].values, ds["admissible"].values)
    mask = ds["admissible"].values.astype(bool)
    want_vmin = [v[mask[:, j]][0] if mask[:, j].any() else np.inf for j in range(d.size)]
    np.testing.assert_array_equal(adm["v_min_novozhilov"].values, want_vmin)
    want_star = [d[mask[i]][0] if mask[i].any() else np.inf for i in range(v.size)]
    np.testing.assert_array_equal(adm["d_star"].values, want_star)
    assert adm["novozhilov_interval_count"].dims == ("d",)
    assert "incubation" in adm and "tau_star" in adm  # the other criterion is still there
    # figures from the declaration, and their index entries
    drawn = ("ratio_novozhilov", "force_novozhilov", "map_novozhilov", "admiss")
    assert figures.main(["--output-dir", str(out), "--only", *drawn]) == 0
    assert figures.main(["--output-dir", str(out), "--index"]) == 0
    names = {p.name for p in (out / "figures").iterdir()}
    for stem in drawn:
        assert {f"{stem}.png", f"{stem}.pdf"} <= names, stem
    index = (out / "figures" / "index.md").read_text()
    assert "ratio_novozhilov.png" in index and "`novozhilov.nc`: `Psi_N`" in index
    # atlas info lists intervals for the plug-in's cube at its parameter points
    assert run("info", out / "novozhilov.nc") == 0


def test_list_criteria_and_make_rules(tmp_path, capsys):
    (tmp_path / "novozhilov.py").write_text(doc_example())
    cfg = write_config(tmp_path, '"novozhilov.py:NOVOZHILOV", "tuler_butcher"')
    assert run("list-criteria", "--config", cfg, "--cubes") == 0
    assert capsys.readouterr().out.split() == ["novozhilov", "tuler_butcher"]
    assert run("list-criteria", "--config", cfg, "--make") == 0
    text = capsys.readouterr().out
    assert "CRITERIA_CUBES := $(OUT)/novozhilov.nc $(OUT)/tuler_butcher.nc" in text
    # each cube depends on its criterion's own source file
    assert f"$(OUT)/novozhilov.nc: {tmp_path / 'novozhilov.py'}" in text
    assert "atlas/criteria/tuler_butcher.py" in text


def test_entry_point_criterion(tmp_path, monkeypatch):
    (tmp_path / "novozhilov_plugin.py").write_text(doc_example())
    monkeypatch.syspath_prepend(str(tmp_path))
    points = [
        importlib.metadata.EntryPoint(
            name="novo_ep", value="novozhilov_plugin:NOVOZHILOV", group=registry.ENTRY_POINT_GROUP
        ),
        importlib.metadata.EntryPoint(
            name="broken_ep", value="no_such_module_xyz:X", group=registry.ENTRY_POINT_GROUP
        ),
    ]

    def fake_entry_points(*, group):
        return [ep for ep in points if ep.group == group]

    monkeypatch.setattr(registry, "entry_points", fake_entry_points)
    crit = registry.get_criterion("novo_ep")
    assert crit.name == "novozhilov" and crit.parameter_names == ("d",)
    with pytest.raises(ValueError, match=r"criterion 'broken_ep': entry point cannot be loaded"):
        registry.get_criterion("broken_ep")


# --- bad input: one line, exit status 2, nothing written --------------------------------------

BAD_PLUGINS = """
import numpy as np
from atlas.criteria import Criterion, Evaluation, Parameter


class Base(Criterion):
    label, long_name = "X", "test criterion"
    ratio_name, ratio_long_name, ratio_description = "R", "ratio", "test"
    admissible_description = "test"
    parameters = (Parameter("q", "q", "test parameter", {"values": [1.0, 2.0]},
                            lower=0.0, upper=10.0),)

    def values(self, grid):
        return np.ones(grid["q"].size), np.ones(grid["q"].size, dtype=bool)

    def evaluate(self, samples, grid):
        ratio, ok = self.values(grid)
        return Evaluation(ratio=ratio, admissible=ok)


class Fine(Base):
    name = "fine"


class WrongShape(Base):
    name = "wrong_shape"

    def values(self, grid):
        return np.ones(grid["q"].size + 1), np.ones(grid["q"].size + 1, dtype=bool)


class Nan(Base):
    name = "nan_ratio"

    def values(self, grid):
        return np.full(grid["q"].size, np.nan), np.zeros(grid["q"].size, dtype=bool)


class Negative(Base):
    name = "negative_ratio"

    def values(self, grid):
        return -np.ones(grid["q"].size), np.zeros(grid["q"].size, dtype=bool)


class NanAdmissible(Base):
    name = "nan_admissible"
    ratio_may_be_nan = True

    def values(self, grid):
        return np.full(grid["q"].size, np.nan), np.ones(grid["q"].size, dtype=bool)


class Clash(Base):
    name = "clash"
    ratio_name = "opening"


class TakesBuiltinName(Base):
    name = "incubation"
"""


@pytest.fixture(scope="module")
def bad_dir(tmp_path_factory):
    """A plug-in file with faulty criteria and a profiles cube on the small grid."""
    d = tmp_path_factory.mktemp("bad")
    (d / "plugins.py").write_text(BAD_PLUGINS)
    cfg = write_config(d, '"plugins.py:Fine"')
    assert run("stage", "profiles", "--config", cfg, "--output-dir", d / "out", "--serial") == 0
    return d


def refused(bad_dir, capsys, criteria: str, match: str, extra: str = "", stage=None):
    out = bad_dir / "out"
    # the writer's lock (LOCK_NAME) records who holds the directory: not an output
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.name != LOCK_NAME}
    cfg = write_config(bad_dir, criteria, extra)
    args = ("stage", stage, "--config", cfg) if stage else ("run", "--config", cfg)
    assert run(*args, "--output-dir", out, "--serial") == 2
    # the stages that started computing said so (one status line each, which test_cli's
    # Ctrl-C test relies on); the refusal itself is one line, the last, and nothing else
    *started, err = capsys.readouterr().err.splitlines(keepends=True)
    for line in started:
        assert re.fullmatch(r"atlas: stage \w+: \d+ speeds \(.*\)\n", line), started
    assert err.count("\n") == 1 and err.startswith("atlas: error: "), err
    for part in match.split(" at v = *: "):  # the speed depends on the chunk order
        assert part in err, err
    after = {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.name != LOCK_NAME}
    assert after == before  # nothing written


def test_unknown_criterion_name(bad_dir, capsys):
    refused(bad_dir, capsys, '"no_such_criterion"', "unknown criterion 'no_such_criterion'")


def test_plugin_that_cannot_be_imported(bad_dir, capsys, tmp_path):
    (bad_dir / "broken.py").write_text("import no_such_module_xyz\n")
    refused(
        bad_dir,
        capsys,
        '"broken.py:X"',
        "cannot be imported: ModuleNotFoundError: No module named 'no_such_module_xyz'",
    )
    refused(bad_dir, capsys, '"no_such_module_xyz:X"', "cannot be imported")
    refused(bad_dir, capsys, '"missing.py:X"', "does not exist")
    refused(bad_dir, capsys, '"plugins.py:Nope"', "has no attribute 'Nope'")


@pytest.mark.parametrize(
    ("attribute", "match"),
    [
        (
            "WrongShape",
            "criterion 'wrong_shape' at v = *: ratio has shape (3,), expected the "
            "parameter grid (2,)",
        ),
        ("Nan", "criterion 'nan_ratio' at v = *: ratio is NaN at 2 parameter points"),
        ("Negative", "criterion 'negative_ratio' at v = *: ratio = -1 <= 0"),
        ("NanAdmissible", "criterion 'nan_admissible' at v = *: ratio is NaN at an admissible"),
    ],
)
def test_faulty_functional_is_refused(bad_dir, capsys, attribute, match):
    name = match.split("'")[1]
    refused(bad_dir, capsys, f'"plugins.py:{attribute}"', match, stage=name)
    assert not (bad_dir / "out" / f"{name}.nc").exists()


def test_bad_declarations(bad_dir, capsys):
    refused(bad_dir, capsys, '"plugins.py:Clash"', "names ['opening'] are repeated or reserved")
    refused(
        bad_dir,
        capsys,
        '"plugins.py:TakesBuiltinName"',
        "'incubation' is the name of a built-in criterion",
    )
    refused(bad_dir, capsys, '"brittle"', "'brittle' has no cube of its own")
    refused(bad_dir, capsys, '"plugins.py:Fine", "plugins.py:Fine"', "'fine' is listed twice")


def test_parameter_outside_its_declared_range(bad_dir, capsys):
    refused(
        bad_dir,
        capsys,
        '"plugins.py:Fine"',
        "grid.q = 11.0 is outside the valid range q in (0, 10)",
        extra="[grid.q]\nvalues = [1.0, 11.0]\n",
    )
    refused(
        bad_dir,
        capsys,
        '"incubation"',
        "grid.tau: values must satisfy tau > 0",
        extra="[grid.tau]\nvalues = [-1.0, 1.0]\n",
    )
    refused(
        bad_dir,
        capsys,
        '"plugins.py:Fine"',
        "grid: unknown grids ['qq']",
        extra="[grid.qq]\nvalues = [1.0]\n",
    )


def test_a_criterion_stage_must_be_configured(bad_dir, capsys):
    refused(
        bad_dir,
        capsys,
        '"plugins.py:Fine"',
        "a criterion stage must be in the configuration's criteria), got 'tuler_butcher'",
        stage="tuler_butcher",
    )


# --- every registered criterion reduces to the brittle one ------------------------------------

#: speeds at least 0.03 from the brittle threshold 0.274 (docs/science.md note 12: the limit is
#: not uniform right at the threshold), on both sides of it
LIMIT_SPEEDS = (0.1, 0.15, 0.2, 0.24, 0.3, 0.5, 0.8)


#: the built-in criteria (other test modules register test criteria of their own)
BUILTIN_NAMES = [crit.name for crit in registry.builtin_criteria()]
assert len(BUILTIN_NAMES) >= 5  # the paper's three, generalised TB and structural-temporal


@pytest.mark.parametrize("name", BUILTIN_NAMES)
def test_every_builtin_criterion_reduces_to_brittle(name):
    """At its declared ``brittle_limit`` (+1e-5, parameters outside it at their first default
    grid value) a criterion admits exactly the brittle-admissible speeds, and its ratio u_s/u0
    tends to 1 there: within 0.05, since Tuler-Butcher's Lambda converges like
    (v D |w'(0)|)^(1/3) (0.031 at v = 0.8, D = 1e-5)."""
    from atlas.steady.samples import ahead_samples

    crit = registry.get_criterion(name)
    grid = {}
    for p in crit.parameters:
        if p.name in crit.brittle_limit:
            grid[p.name] = np.array([crit.brittle_limit[p.name] + 1e-5])
        else:
            default = p.default_grid
            grid[p.name] = np.array(
                [default["values"][0] if "values" in default else default["start"]], dtype=float
            )
    brittle = atlas.brittle_admissible(np.array(LIMIT_SPEEDS))
    for v, want in zip(LIMIT_SPEEDS, brittle, strict=True):
        result = crit.evaluate(ahead_samples(v), grid)
        assert np.all(np.asarray(result.admissible) == want), (name, v)
        if want:
            np.testing.assert_allclose(np.asarray(result.ratio, dtype=float), 1.0, atol=0.05)

"""The benchmark machinery (benchmarks/): statistics, interleaving, the registry, the report's
arithmetic and tables, the before/after comparison in child processes, the base export.

These tests check the machinery, never that this machine is fast: speed targets are reported by
``make bench``, not asserted.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from benchmarks import TOPICS, before_after, harness, profiles, run
from benchmarks.report import Report, to_markdown

ROOT = Path(__file__).resolve().parents[2]


def test_stats_quartiles_and_spread():
    # linear-interpolation quartiles of 1..5 are exactly 2, 3, 4 (numpy's default method)
    s = harness.stats([5.0, 1.0, 3.0, 2.0, 4.0])
    assert (s["median"], s["q1"], s["q3"], s["iqr"]) == (3.0, 2.0, 4.0, 2.0)
    assert (s["min"], s["max"], s["n"]) == (1.0, 5.0, 5)
    with pytest.raises(ValueError, match="empty"):
        harness.stats([])


def test_fit_exponent_recovers_power_law():
    n = np.array([8, 16, 32, 64])
    # exact power laws: the log-log least-squares slope is exact up to rounding (1e-12)
    assert harness.fit_exponent(n, 3.0 * n**1.5) == pytest.approx(1.5, abs=1e-12)
    assert harness.fit_exponent(n, 0.2 + 0 * n) == pytest.approx(0.0, abs=1e-12)


def test_interleave_order_and_counts():
    calls = []
    r = harness.interleave({"a": lambda: calls.append("a"), "b": lambda: calls.append("b")}, 3)
    assert calls == ["a", "b"] * 3  # A, B, A, B, ...: both sides see the same load
    assert all(len(r[k]["wall"]) == len(r[k]["cpu"]) == 3 for k in "ab")


def test_registry_one_module_per_topic():
    reg = run.load_topics()
    assert {b.topic for b in reg.values()} == set(TOPICS)  # every topic registers something
    for b in reg.values():
        assert b.doc, f"{b.name}: a benchmark says what it measures (its docstring)"
        assert not (b.quick and b.long), b.name
    with pytest.raises(ValueError, match="registered twice"):
        harness.benchmark("profile_one")(lambda b: None)


def test_selection_by_mode_and_name():
    quick = {b.name for b in run.select("quick")}
    full = {b.name for b in run.select("full")}
    long = {b.name for b in run.select("full", long=True)}
    assert quick < full < long
    assert not any(b.long for b in run.select("full"))
    assert [b.name for b in run.select("full", only=("make_test",))] == ["make_test"]
    assert "scaling" not in {b.name for b in run.select("quick", skip=("scaling",))}


def test_bad_arguments_are_refused(tmp_path):
    with pytest.raises(ValueError, match="mode"):
        run.run("bogus", tmp_path)
    with pytest.raises(ValueError, match="unknown benchmark"):
        run.run("quick", tmp_path, only=("nonsense",))
    with pytest.raises(ValueError, match="runs"):
        run.run("quick", tmp_path, runs=0)
    assert not any(tmp_path.iterdir())  # nothing written


def test_targets_comparisons_and_markdown():
    rep = Report("full", 5)
    assert rep.ratio("x", 6.0, 2.0, "six over two") == 3.0
    rep.target("fast", "f", 0.02, 0.03)
    rep.target("slow", "f", 0.05, 0.03, measured_cpu=0.01)
    rep.target("big", "f", 12.0, 10.0, sense=">=", unit="1")
    t = {e["name"]: e for e in rep.data["targets"]}
    assert t["fast"]["met"] and not t["slow"]["met"] and t["slow"]["met_cpu"]
    assert t["big"]["met"]
    rep.compare("profile", "g", [4.0, 2.0, 3.0], [1.0, 1.5, 0.5], 1.2)
    rep.compare("rate", "g", None, [3e9], 2e9, sense=">=", unit="mass-steps/s")
    c = {e["name"]: e for e in rep.data["comparisons"]}
    # medians 3 and 1: after/before is the ratio of the medians
    assert c["profile"]["after_over_before"] == pytest.approx(1.0 / 3.0, rel=1e-15)
    assert c["profile"]["met"] and c["rate"]["met"] and c["rate"]["before"] is None
    md = to_markdown(rep.finish())
    assert "| quantity | before | after | after / before | target | met |" in md
    assert "| profile (wall median) | 3.00 s | 1.00 s | 0.333 | <= 1.20 s | yes |" in md
    assert "not measured" in md  # the rate's before


def test_sides_alternate_abba():
    a, b = object(), object()
    pair = before_after.Pair.__new__(before_after.Pair)
    pair.before, pair.after = a, b
    order = [t for _, t in pair.sides(4)]
    assert order == [a, b, b, a, a, b, b, a]
    pair.before = None
    assert [t for _, t in pair.sides(2)] == [b, b]


def test_probe_runs_against_each_tree(tmp_path):
    """A probe in child processes against two trees (the "before" one a copy of the package):
    each child imports the package of its own tree, not the editable install's."""
    fake = tmp_path / "tree"
    shutil.copytree(ROOT / "atlas", fake / "atlas", ignore=shutil.ignore_patterns("__pycache__"))
    after = before_after.current_tree()
    pair = before_after.Pair(before_after.Tree("before", fake, None, after.python), after)
    res = pair.probe(before_after.imported_package, 1)
    assert res == {"before": [str(fake / "atlas")], "after": [str(ROOT / "atlas")]}
    assert pair.check() == {"before": str(fake / "atlas"), "after": str(ROOT / "atlas")}


def test_probe_must_be_a_module_level_benchmarks_function():
    def local():
        return 1

    with pytest.raises(ValueError, match="module-level function of benchmarks"):
        before_after.run_child(before_after.current_tree(), local, {})


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_base_tree_is_an_export_of_the_commit(tmp_path):
    try:
        head = subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "HEAD"],
            capture_output=True,
            check=True,
            text=True,
        ).stdout.strip()
    except subprocess.CalledProcessError:
        pytest.skip("not a git checkout")
    tree = before_after.base_tree("HEAD", cache=tmp_path)
    assert tree.commit == head and tree.root == tmp_path / head
    committed = subprocess.run(
        ["git", "-C", str(ROOT), "show", "HEAD:atlas/__init__.py"],
        capture_output=True,
        check=True,
    ).stdout
    assert (tree.root / "atlas" / "__init__.py").read_bytes() == committed
    assert before_after.base_tree("HEAD", cache=tmp_path).root == tree.root  # reused


def test_quick_run_writes_the_report(tmp_path):
    """One quick benchmark end to end: a child process on the current tree, report.json and
    report.md written atomically (no temporary files left)."""
    data = run.run("quick", tmp_path, runs=1, only=("profile_targets",))
    assert data["errors"] == {}, data["errors"]
    (c,) = data["comparisons"]
    assert c["before"] is None and c["after"]["n"] == 1 and c["after"]["median"] > 0
    assert json.loads((tmp_path / "report.json").read_text())["schema"] == "atlas-bench/2"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.json", "report.md"]
    # the profile the probe timed is the solver's
    assert set(data["figures"]["profile_targets"]["after"][0]) == {"0.3"}
    assert profiles.PROFILE_TARGETS[0.3] == c["target"]


def test_command_line_lists_the_benchmarks():
    p = subprocess.run(
        [sys.executable, "-m", "benchmarks", "--list"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    names = [line.split("\t")[0] for line in p.stdout.splitlines()]
    assert names == list(run.load_topics())


def test_quick_sweep_config_is_the_sweep_on_the_quick_grids(tmp_path):
    """The quick gamma sweep of ``store_sweep_quick``: the sweep file's 8 lattice points, the
    quick file's tau, D and eta grids, and one speed grid that every point supports (the
    configuration validates each point's speeds against its lattice's range)."""
    import tomllib

    from atlas.pipeline.config import load_config
    from atlas.pipeline.runner import default_config_path
    from benchmarks import sweeps

    path = sweeps.quick_sweep_config(before_after.current_tree(), tmp_path / "q.toml")
    config = load_config(path, default=default_config_path())
    quick = tomllib.loads((ROOT / "atlas" / "configs" / "quick.toml").read_text())
    points = config.lattice_points()
    assert [g for g, _ in points] == [-0.2, -0.1, -0.05, 0.0, 0.1, 0.2, 0.3, 0.5]
    for _, point in points:
        np.testing.assert_allclose(point.v, np.arange(2, 17) * 0.025, rtol=0, atol=1e-12)
        assert point.v.max() < point.lattice.top_speed
        assert point.v.min() >= point.lattice.low_speed_limit
        for name in ("tau", "D", "eta"):
            g = quick["grid"][name]
            n = round((g["stop"] - g["start"]) / g["step"]) + 1
            assert point.grids[name].values().size == n, name


def test_same_data_ignores_provenance_and_the_machines_timings_only(tmp_path):
    """The executor comparison's identity: provenance attributes and the runs' wall time and
    throughput may differ (they time the machine); any other variable or attribute may not."""
    import xarray as xr

    from benchmarks.sweeps import same_data

    def cube(path, force=1.5, wall=2.0, history="run a"):
        ds = xr.Dataset(
            {
                "force": ("run", np.array([force, 2.0])),
                "wall_time": ("run", np.array([wall, 3.0])),
                "mass_steps_per_s": ("run", np.array([1e9 / wall, 1e9])),
            },
            attrs={"history": history, "title": "regimes"},
        )
        ds.to_netcdf(path)
        return path

    a = cube(tmp_path / "a.nc")
    assert same_data(a, cube(tmp_path / "b.nc", wall=2.5, history="run b")) == []
    assert same_data(a, cube(tmp_path / "c.nc", force=1.5 + 1e-15)) == ["force"]

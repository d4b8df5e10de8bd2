"""Configuration: the embedded defaults, overrides, and every kind of invalid grid."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import atlas
from atlas.pipeline.config import config_from_mapping, load_config, merge_config
from atlas.pipeline.runner import default_config_path

QUICK = Path(default_config_path()).with_name("quick.toml")


def small_mapping(**grid_overrides):
    grid = {
        "v": {"start": 0.2, "stop": 0.8, "step": 0.2},
        "eta": {"start": -4.0, "stop": 8.0, "step": 0.25},
        "tau": {"start": 0.5, "stop": 2.0, "step": 0.5},
        "D": {"start": 0.1, "stop": 0.3, "step": 0.1},
    }
    grid.update(grid_overrides)
    return {"grid": grid, "loads": "all", "numerics": {"chunk_v": 2}}


def test_default_config_is_the_issue_grid():
    cfg = load_config(None, default=default_config_path())
    # v = 0.020..0.980 step 0.001 (961), eta = -20..40 step 1/32, tau = 0.05..10 step
    # 0.05, D = 0.005..1 step 0.005, all load cases. Counts are exact integers.
    assert cfg.v.size == 961 and cfg.eta.size == 60 * 32 + 1
    assert cfg.tau.size == 200 and cfg.D.size == 200
    assert (cfg.v[0], cfg.v[-1]) == (0.02, 0.98)
    assert (cfg.eta[0], cfg.eta[-1]) == (-20.0, 40.0)
    assert (cfg.tau[0], cfg.tau[-1], cfg.D[0], cfg.D[-1]) == (0.05, 10.0, 0.005, 1.0)
    # 1/32 is a binary fraction: the eta grid is exact, so eta +- 1 are grid points
    np.testing.assert_array_equal(np.diff(cfg.eta), np.full(cfg.eta.size - 1, 1 / 32))
    assert cfg.loads == tuple(atlas.LOAD_CASES)


def test_grid_points_are_the_decimal_values():
    cfg = load_config(None, default=default_config_path())
    # 0.02 + 3 * 0.001 in floating point is 0.023000000000000003; the grid stores the double
    # nearest to 0.023 so that ds.sel(v=0.023) works. Exact comparison is the point here.
    assert cfg.v[3] == 0.023 and cfg.v[280] == 0.3
    assert cfg.tau[59] == 3.0


def test_quick_overrides_the_default_key_by_key():
    cfg = load_config(QUICK, default=default_config_path())
    base = load_config(None, default=default_config_path())
    assert cfg.v.size < 50 and cfg.eta.size < base.eta.size
    assert cfg.loads == base.loads  # not in quick.toml: inherited
    assert cfg.sha256 != base.sha256


def test_partial_override(tmp_path):
    f = tmp_path / "tau.toml"
    f.write_text("[grid.tau]\nvalues = [1.0, 2.5]\n")
    cfg = load_config(f, default=default_config_path())
    np.testing.assert_array_equal(cfg.tau, [1.0, 2.5])
    assert cfg.v.size == 961


def test_config_is_immutable_and_round_trips():
    cfg = config_from_mapping(small_mapping())
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.chunk_v = 3
    with pytest.raises(ValueError, match="read-only"):
        cfg.v[0] = 0.5
    again = config_from_mapping(cfg.to_mapping())
    assert again.sha256 == cfg.sha256
    np.testing.assert_array_equal(again.eta, cfg.eta)


def test_merge_replaces_a_grid_of_another_form():
    merged = merge_config(small_mapping(), {"grid": {"v": {"values": [0.5]}}})
    assert merged["grid"]["v"] == {"values": [0.5]}
    assert merged["grid"]["tau"]["step"] == 0.5


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ({"v": {"values": []}}, r"grid\.v: the grid is empty"),
        ({"v": {"values": [0.5, 0.3, 0.7]}}, r"grid\.v: values must be sorted"),
        ({"v": {"values": [0.5, 0.5]}}, r"grid\.v: values must be sorted"),
        ({"v": {"start": 0.8, "stop": 0.2, "step": 0.1}}, r"grid\.v: stop .* must be >= start"),
        (
            {"v": {"start": 0.2, "stop": 1.0, "step": 0.2}},
            r"grid\.v = 1\.0 is at or above the top speed 0\.9999 of chain\(gamma=0, beta=1\)",
        ),
        (
            {"v": {"start": 0.0, "stop": 0.5, "step": 0.1}},
            r"grid\.v = 0\.0 is not a positive finite speed .*"
            r"supported: 0\.005 <= grid\.v < 0\.9999",
        ),
        ({"v": {"values": [-0.1, 0.5]}}, r"grid\.v = -0\.1 is not a positive finite speed"),
        ({"tau": {"start": 0.0, "stop": 1.0, "step": 0.5}}, r"grid\.tau: .*tau > 0"),
        ({"tau": {"values": [-1.0, 1.0]}}, r"grid\.tau: .*tau > 0"),
        ({"D": {"start": -0.1, "stop": 0.3, "step": 0.1}}, r"grid\.D: .*D > 0"),
        ({"D": {"start": 0.1, "stop": 0.3, "step": 0.0}}, r"grid\.D\.step must be > 0"),
        ({"v": {"start": 0.01, "stop": 0.99, "step": 1e-9}}, r"grid\.v: .*exceeds the limit"),
        ({"eta": {"start": -1e4, "stop": 1e4, "step": 1e-3}}, r"grid\.eta: .*exceeds the limit"),
        ({"D": {"start": 0.1, "stop": 0.35, "step": 0.1}}, r"grid\.D: step 0\.1 does not divide"),
        (
            {"eta": {"start": 1.0, "stop": 8.0, "step": 0.25}},
            r"grid\.eta: must be finite values containing the tip",
        ),
        ({"v": {"values": [0.5, float("nan")]}}, r"grid\.v: values must be finite"),
        ({"v": {"start": 0.2, "stop": 0.8}}, r"grid\.v: expected keys"),
        ({"v": {"values": ["a"]}}, r"grid\.v\.values\[0\]: expected a number, got string"),
    ],
)
def test_invalid_grids_name_the_problem(override, match):
    with pytest.raises(ValueError, match=match):
        config_from_mapping(small_mapping(**override))


def test_too_many_profile_points():
    m = small_mapping(
        v={"start": 0.005, "stop": 0.999, "step": 0.0001},  # from MIN_SPEED (solver)
        eta={"start": -100.0, "stop": 100.0, "step": 0.001},
    )
    with pytest.raises(ValueError, match=r"v x eta = 9941 x 200001 profile points exceeds"):
        config_from_mapping(m)


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"loads": ["no_such_load"]}, r"loads: unknown load cases \['no_such_load'\]"),
        ({"loads": []}, r"loads: at least one"),
        ({"loads": ["paper_eq5", "paper_eq5"]}, r"loads: duplicate"),
        ({"numerics": {"chunk_v": 0}}, r"numerics\.chunk_v must be in \[1, 100000\]"),
        ({"numerics": {"chunk_v": 2.5}}, r"numerics\.chunk_v: expected an integer .*2\.5"),
        ({"numerics": {"fft": 3}}, r"numerics: unknown keys \['fft'\]"),
        # tau up to 2 at v = 0.8 needs samples to 1.6 + 10 spacings ahead of the tip
        (
            {"numerics": {"chunk_v": 2, "ahead_extent": 11.0}},
            r"numerics\.ahead_extent must be >= max\(v\) \* max\(tau\) \+ 10 = 11\.6",
        ),
        ({"numerics": {"ahead_step": 0.0}}, r"numerics\.ahead_step must be in \(0, 0\.25\]"),
        (
            {"numerics": {"ahead_step": 0.3}},
            r"numerics\.ahead_step must be in \(0, 0\.25\]",
        ),
        (
            {"numerics": {"ahead_step": 0.03, "ahead_extent": 40.0}},
            r"ahead_extent / ahead_step must be an integer",
        ),
        ({"colour": "red"}, r"config: unknown keys \['colour'\]"),
        ({"grid": {"v": {"values": [0.5]}}}, r"grid: missing grids \['eta'\]"),
    ],
)
def test_invalid_settings_name_the_problem(data, match):
    m = small_mapping()
    m.update(data)
    with pytest.raises(ValueError, match=match):
        config_from_mapping(m)


def test_bad_files(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_config(tmp_path / "missing.toml", default=default_config_path())
    bad = tmp_path / "bad.toml"
    bad.write_text("[grid.v\nstart = ")
    with pytest.raises(ValueError, match="is not valid TOML"):
        load_config(bad, default=default_config_path())


# --- strict types, never coerced; partial grid overrides merge -------------------------

_NUMBER = st.one_of(st.integers(-5, 5), st.floats(-5, 5, allow_nan=False))
_TEXT = st.text(max_size=5)
_BOOL = st.booleans()
_ARRAY = st.lists(st.integers(0, 3), max_size=3)
_TABLE = st.dictionaries(st.sampled_from(["a", "b"]), st.integers(), max_size=2)

#: every key of the configuration -> (a wrong-type strategy, the path to set it, what the
#: message must say was expected). Numbers are never strings or booleans, tables never
#: scalars, strings never numbers.
_NOT_NUMBER = st.one_of(_TEXT, _BOOL, _ARRAY, _TABLE)
_NOT_TABLE = st.one_of(_NUMBER, _TEXT, _BOOL, _ARRAY)
_WRONG = {
    "title": (st.one_of(_NUMBER, _BOOL, _ARRAY, _TABLE), ("title",), "a non-empty string"),
    "loads": (st.one_of(_NUMBER, _BOOL, _TABLE), ("loads",), '"all" or a list'),
    "loads[0]": (st.one_of(_NUMBER, _BOOL, _ARRAY, _TABLE), ("loads", 0), "a load case name"),
    "grid": (_NOT_TABLE, ("grid",), "a table of grids"),
    "numerics": (_NOT_TABLE, ("numerics",), "a table"),
    "numerics.chunk_v": (
        st.one_of(_TEXT, _BOOL, _ARRAY, _TABLE, st.floats(0.5, 9)),
        ("numerics", "chunk_v"),
        "an integer",
    ),
    "numerics.ahead_step": (_NOT_NUMBER, ("numerics", "ahead_step"), "a number"),
    "numerics.ahead_extent": (_NOT_NUMBER, ("numerics", "ahead_extent"), "a number"),
}
for _g in ("v", "eta", "tau", "D"):
    _WRONG[f"grid.{_g}"] = (_NOT_TABLE, ("grid", _g), "a table {start, stop, step}")
    for _k in ("start", "stop", "step"):
        _WRONG[f"grid.{_g}.{_k}"] = (_NOT_NUMBER, ("grid", _g, _k), "a number")
    _WRONG[f"grid.{_g}.values"] = (
        st.one_of(_NUMBER, _TEXT, _BOOL, _TABLE),
        ("grid", _g, "values"),
        "a list of numbers",
    )
    _WRONG[f"grid.{_g}.values[1]"] = (_NOT_NUMBER, ("grid", _g, "values", 1), "a number")


def _valid_mapping():
    m = small_mapping()
    m["title"] = "t"
    m["loads"] = ["remote_point_force"]
    m["numerics"].update(ahead_step=0.25, ahead_extent=20.0)
    for name, vals in (
        ("v", [0.2, 0.4]),
        ("eta", [-1.0, 0.0, 1.0]),
        ("tau", [0.5, 1.0]),
        ("D", [0.1, 0.2]),
    ):
        if name in ("v", "tau"):
            m["grid"][name] = {"values": vals}  # the *.values keys need the values form
    return m


def _set(m, path, value):
    for k in path[:-1]:
        m = m[k]
    m[path[-1]] = value


def test_the_wrong_type_table_covers_every_key():
    m = _valid_mapping()
    config_from_mapping(m)  # the base of the property test is valid
    keys = {"title", "loads", "loads[0]", "grid", "numerics"}
    keys |= {f"numerics.{k}" for k in ("chunk_v", "ahead_step", "ahead_extent")}
    for g in ("v", "eta", "tau", "D"):
        keys |= {f"grid.{g}", f"grid.{g}.values", f"grid.{g}.values[1]"}
        keys |= {f"grid.{g}.{k}" for k in ("start", "stop", "step")}
    assert set(_WRONG) == keys


@given(st.data())
def test_wrong_types_are_refused_naming_key_expected_and_given(data):
    key = data.draw(st.sampled_from(sorted(_WRONG)))
    strategy, path, expected = _WRONG[key]
    value = data.draw(strategy)
    m = _valid_mapping()
    g = path[1] if path[0] == "grid" and len(path) > 2 else None
    if g is not None:  # put the grid in the form the key belongs to
        m["grid"][g] = (
            {"values": [0.25, 0.5]}
            if "values" in path
            else {"start": 0.25, "stop": 0.5, "step": 0.25}
        )
    _set(m, path, value)
    with pytest.raises(ValueError) as exc:
        config_from_mapping(m)
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(f"{key}: expected {expected}"), msg
    assert "got " in msg


@pytest.mark.parametrize(
    ("toml", "match"),
    [
        ('[grid.v]\nstep = "0.1"\n', r"^grid\.v\.step: expected a number, got string '0\.1'$"),
        ("[grid.v]\nstart = true\n", r"^grid\.v\.start: expected a number, got boolean True$"),
        (
            '[grid.v]\nvalues = [0.1, "0.2", 0.3]\n',
            r"^grid\.v\.values\[1\]: expected a number, got string '0\.2'$",
        ),
        ("numerics = 5\n", r"^numerics: expected a table \[numerics\], got integer 5$"),
        ("grid = 5\n", r"^grid: expected a table of grids .*, got integer 5$"),
        ("title = 3\n", r"^title: expected a non-empty string, got integer 3$"),
        ("loads = [1, 2]\n", r"^loads\[0\]: expected a load case name from .*, got integer 1$"),
        ('loads = "some"\n', r'^loads: expected "all" or a list of names .*, got string .some.$'),
        ("[numerics]\nchunk_v = 4.0\n", r"^numerics\.chunk_v: expected an integer .*float 4\.0$"),
        ("[grid.v]\nvalues = [0.1]\nstep = 0.1\n", r"^grid\.v: expected keys"),
    ],
)
def test_the_issue_examples_are_refused_not_coerced(tmp_path, toml, match):
    f = tmp_path / "bad.toml"
    f.write_text(toml)
    with pytest.raises(ValueError, match=match):
        load_config(f, default=default_config_path())


def test_a_partial_grid_override_merges_with_the_default(tmp_path):
    f = tmp_path / "step.toml"
    f.write_text("[grid.v]\nstep = 0.01\n")
    cfg = load_config(f, default=default_config_path())
    # start 0.02 and stop 0.98 kept from the default: (0.98 - 0.02) / 0.01 + 1 = 97 speeds
    assert cfg.v.size == 97 and (cfg.v[0], cfg.v[-1]) == (0.02, 0.98)
    f.write_text("[grid.tau]\nstop = 2.0\n")
    cfg = load_config(f, default=default_config_path())
    assert (cfg.tau[0], cfg.tau[-1], cfg.tau.size) == (0.05, 2.0, 40)


def test_switching_the_form_of_a_grid_replaces_it_whole():
    base = small_mapping(v={"values": [0.3, 0.5]})
    merged = merge_config(base, {"grid": {"v": {"start": 0.2, "stop": 0.6, "step": 0.2}}})
    assert merged["grid"]["v"] == {"start": 0.2, "stop": 0.6, "step": 0.2}
    merged = merge_config(small_mapping(), {"grid": {"v": {"values": [0.5]}}})
    assert merged["grid"]["v"] == {"values": [0.5]}
    # a lone step on a {values} grid replaces it and is then refused as incomplete
    merged = merge_config(base, {"grid": {"v": {"step": 0.1}}})
    with pytest.raises(ValueError, match=r"grid\.v: expected keys \{start, stop, step\}"):
        config_from_mapping(merged)

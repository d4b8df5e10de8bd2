"""Configuration: the embedded defaults, overrides, and every kind of invalid grid."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import atlas
from atlas.cli import default_config_path
from atlas.config import config_from_mapping, load_config, merge_config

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
    # issue 4: v = 0.020..0.980 step 0.001 (961), eta = -20..40 step 1/32, tau = 0.05..10 step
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
            r"grid\.v: values must satisfy 0 < v < 1 .*; got 1\.0",
        ),
        ({"v": {"start": 0.0, "stop": 0.5, "step": 0.1}}, r"grid\.v: .*open interval \(0, 1\)"),
        ({"v": {"values": [-0.1, 0.5]}}, r"grid\.v: .*open interval"),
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
        ({"v": {"values": ["a"]}}, r"grid\.v\.values: expected a list of numbers"),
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
        ({"numerics": {"chunk_v": 2.5}}, r"numerics\.chunk_v must be an integer"),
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
        ({"grid": {"v": {"values": [0.5]}}}, r"grid: missing grids \['eta', 'tau', 'D'\]"),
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

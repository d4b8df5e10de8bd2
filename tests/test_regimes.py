"""Regime classification (atlas.simulation.observables.classify_regime) and the regime atlas.

Constructed failure histories with known regimes, then real runs with known outcomes (the
brittle F = 1.3 arrest, steady runs at forces whose speed the atlas predicts within 0.5 %), then
the quick regime campaign (pipelines.regimes): CF flags, resume, interrupted campaign.
Units: times 1/v_c, speeds v_c, forces F/(k u_s).
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from atlas.simulation import classify_regime, simulate_chain
from atlas.simulation.observables import REGIME_CODES


def _history(intervals, n=120):
    """Bonds 0..n-1 failing after the given repeating intervals."""
    d = np.resize(np.asarray(intervals, dtype=float), n - 1)
    t = np.concatenate([[10.0], 10.0 + np.cumsum(d)])
    return np.arange(n), t, float(t[-1] + np.mean(d))


def test_constructed_steady():
    i, t, T = _history([2.5])
    o = classify_regime(i, t, T)
    assert o["regime"] == "steady" and o["period"] == 0
    assert o["speed"] == pytest.approx(0.4, rel=1e-12)  # one bond per 2.5
    assert o["speed_spread"] == pytest.approx(0.0, abs=1e-12)


def test_constructed_period_two_alternation():
    # long/short alternation (the pseudo IT scheme at tau = 5, span 1): period 2, mean speed
    # 2 bonds per (3 + 1) = 0.5
    i, t, T = _history([3.0, 1.0])
    o = classify_regime(i, t, T)
    assert o["regime"] == "periodic" and o["period"] == 2
    assert o["speed"] == pytest.approx(0.5, rel=2e-2)  # the window may start mid-period


def test_constructed_clusters():
    # bursts of 3 quick failures, then a pause: period 3
    i, t, T = _history([0.2, 0.2, 5.6])
    o = classify_regime(i, t, T)
    assert o["regime"] == "periodic" and o["period"] == 3
    assert o["speed"] == pytest.approx(0.5, rel=3e-2)


def test_constructed_arrest():
    i, t, _ = _history([2.0], n=60)
    o = classify_regime(i, t, t[-1] + 500.0)  # nothing for 250 mean intervals
    assert o["regime"] == "arrest" and o["speed"] == 0.0
    o = classify_regime(np.arange(5), np.arange(5.0), 10.0)  # too few failures
    assert o["regime"] == "arrest"


def test_constructed_irregular():
    rng = np.random.default_rng(7)
    i, t, T = _history(rng.uniform(0.5, 4.0, size=119))
    assert classify_regime(i, t, T)["regime"] == "irregular"


def test_small_jitter_is_still_steady_and_codes():
    rng = np.random.default_rng(3)
    i, t, T = _history(2.0 * (1 + 0.002 * rng.standard_normal(119)))
    assert classify_regime(i, t, T)["regime"] == "steady"  # 0.2 % << the 2 % tolerance
    assert sorted(REGIME_CODES.values()) == [0, 1, 2, 3]


QUICK = dict(n_masses=400, n0=40, dt=0.02, left_layer=15, right_layer=30, stop_margin=40,
             engine="numba")


def test_real_brittle_arrest_at_f13():
    # brittle F = 1.3 < (1 + sqrt 5)/2: lattice trapping, the crack never runs
    r = simulate_chain(1.3, t_end=600.0, **QUICK)
    assert classify_regime(r.fail_index, r.fail_time, r.t_end)["regime"] == "arrest"


@pytest.mark.parametrize(("criterion", "params", "F"), [
    ("brittle", {}, 2.5),
    ("incubation", {"tau": 1.0}, 3.0),
    ("tuler_butcher", {"D": 0.1}, 3.0),
])
def test_real_steady_runs_at_the_atlas_speed(criterion, params, F):
    from atlas.simulation.steady_state import admissible_speeds, force_curve

    r = simulate_chain(F, criterion=criterion, **params, **QUICK)
    o = classify_regime(r.fail_index, r.fail_time, r.t_end)
    assert o["regime"] == "steady"
    v = np.arange(0.3, 0.9, 0.02)
    curve = force_curve(criterion, params, "remote_point_force", v)[0]
    roots = [x for x, ok in admissible_speeds(F, criterion, params, "remote_point_force", v,
                                              curve) if ok]
    assert o["speed"] == pytest.approx(roots[0], rel=5e-3)  # measured < 3e-4


@pytest.mark.slow
def test_quick_regime_campaign(tmp_path, monkeypatch):
    from pipelines import regimes

    out = tmp_path / "regimes.nc"
    assert regimes.main(["--quick", "--serial", "--out", str(out)]) == 0
    ds = xr.open_dataset(out).load()
    assert ds.attrs["atlas_stage"] == "regimes"
    assert list(ds.regime.attrs["flag_values"]) == [0, 1, 2, 3]
    assert ds.regime.attrs["flag_meanings"] == "arrest steady periodic irregular"
    for name, var in ds.variables.items():
        assert "long_name" in var.attrs, name
    # below the smallest admissible force every run arrests; from rest the others run steadily
    # at an admissible speed
    rest = ds.start.values == "rest"
    lowest = rest & (ds.n_admissible.values == 0)
    assert lowest.sum() >= 3 and np.all(ds.regime.values[lowest] == 0)
    running = rest & (ds.n_admissible.values > 0)
    assert np.all(ds.regime.values[running] == 1)
    assert np.all(ds.reached_admissible.values[running] == 1)
    # started from the Wiener-Hopf steady state, the steady runs stay at it (0.5 %)
    st = (ds.start.values == "steady") & (ds.regime.values == 1)
    assert st.sum() >= 3
    assert np.all(np.abs(ds.speed.values[st] / ds.nearest_steady_speed.values[st] - 1) < 5e-3)
    assert (tmp_path / "figures" / "regimes_incubation.png").is_file()
    stored = sorted((tmp_path / "regimes_runs").glob("*.npz"))
    assert len(stored) == ds.sizes["run"]

    # --resume reuses every stored run (no simulation runs at all)
    import atlas.simulation.campaign as campaign

    def no_run(task):
        raise AssertionError("a stored run was recomputed")

    monkeypatch.setattr(campaign, "run_task", no_run)
    before = out.read_bytes()
    again = regimes.run_regimes(regimes.QUICK_CONFIG, executor={"serial": True},
                                store=str(tmp_path / "regimes_runs"))
    np.testing.assert_array_equal(again.speed.values, ds.speed.values)
    np.testing.assert_array_equal(again.regime.values, ds.regime.values)

    # an interrupted campaign leaves the previous regimes.nc intact
    def crash(task):
        raise KeyboardInterrupt

    out.write_bytes(before)
    for f in stored[:2]:
        f.unlink()
    monkeypatch.setattr(campaign, "run_task", crash)
    with pytest.raises(KeyboardInterrupt):
        regimes.main(["--quick", "--serial", "--resume", "--out", str(out)])
    assert out.read_bytes() == before
    assert not list(tmp_path.glob(".*.tmp"))


def test_campaign_bad_input():
    from pipelines.regimes import QUICK_CONFIG, check_config

    with pytest.raises(ValueError, match="n_masses"):
        check_config({**QUICK_CONFIG, "sim": {**QUICK_CONFIG["sim"], "n_masses": 100}})
    with pytest.raises(ValueError, match="t_end"):
        check_config({**QUICK_CONFIG, "sim": {**QUICK_CONFIG["sim"], "t_end": 30.0}})
    with pytest.raises(ValueError, match="load"):
        check_config({**QUICK_CONFIG, "loads": ["gravity"]})

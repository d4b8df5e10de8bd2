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
    assert sorted(REGIME_CODES.values()) == [0, 1, 2, 3, 4]


QUICK = dict(
    n_masses=400, n0=40, dt=0.02, left_layer=15, right_layer=30, stop_margin=40, engine="numba"
)


def test_real_brittle_arrest_at_f13():
    # brittle F = 1.3 < (1 + sqrt 5)/2: lattice trapping, the crack never runs
    r = simulate_chain(1.3, t_end=600.0, **QUICK)
    assert classify_regime(r.fail_index, r.fail_time, r.t_end)["regime"] == "arrest"


@pytest.mark.parametrize(
    ("criterion", "params", "F"),
    [
        ("brittle", {}, 2.5),
        ("incubation", {"tau": 1.0}, 3.0),
        ("tuler_butcher", {"D": 0.1}, 3.0),
    ],
)
def test_real_steady_runs_at_the_atlas_speed(criterion, params, F):
    from atlas.simulation.steady_state import admissible_speeds, force_curve

    r = simulate_chain(F, criterion=criterion, **params, **QUICK)
    o = classify_regime(r.fail_index, r.fail_time, r.t_end)
    assert o["regime"] == "steady"
    v = np.arange(0.3, 0.9, 0.02)
    curve = force_curve(criterion, params, "remote_point_force", v)[0]
    roots = [
        x for x, ok in admissible_speeds(F, criterion, params, "remote_point_force", v, curve) if ok
    ]
    assert o["speed"] == pytest.approx(roots[0], rel=5e-3)  # measured < 3e-4


def test_period_averaged_speeds_of_constructed_histories():
    # over one whole period the local speed of a periodic history is constant: P bonds per
    # the period's duration (alternation 3, 1: 2/4; clusters 0.2, 0.2, 5.6: 3/6), so its
    # speed_min = speed_max = speed; a steady history has a zero spread
    cases = (([3.0, 1.0], 2, 0.5), ([0.2, 0.2, 5.6], 3, 0.5), ([1.0, 2.0, 1.5, 3.5], 4, 0.5))
    for d, P, s in cases:
        i, t, T = _history(d)
        o = classify_regime(i, t, T)
        assert (o["regime"], o["period"]) == ("periodic", P)
        assert o["speed_min"] == pytest.approx(s, rel=1e-9)
        assert o["speed_max"] == pytest.approx(s, rel=1e-9)
        assert o["speed"] == pytest.approx(s, rel=1e-9)  # whole periods: exact
        # spread: speed times the relative std of the intervals
        assert o["speed_spread"] == pytest.approx(s * np.std(d) / np.mean(d), rel=0.05)


def test_a_crack_that_stops_after_running_is_an_arrest():
    # 80 steady failures, then nothing for the last 40 % of the run: the crack stopped
    i, t, _ = _history([2.0], n=80)
    assert classify_regime(i, t, t[-1] / 0.6)["regime"] == "arrest"
    # the same history with the run ending 5 intervals after the last failure: still running
    assert classify_regime(i, t, t[-1] + 10.0)["regime"] == "steady"


def _synthetic_curve():
    """A non-monotone force-speed curve with two admissible stretches (v in [0.1, 0.2] and
    [0.3, 0.9]) and a force minimum 1.6 at v = 0.35, like the IT/TB curves at low speeds."""
    v = np.round(np.arange(0.05, 0.9501, 0.0025), 4)
    F = 1.6 + 4.0 * (v - 0.35) ** 2 + 0.05 * np.cos(40 * v)
    adm = ((v >= 0.1) & (v <= 0.2)) | ((v >= 0.3) & (v <= 0.9))
    return v, F, adm


def test_force_grid_is_spaced_in_speed_and_covers_the_low_speed_branch():
    from pipelines.regimes import force_grid, steady_speeds

    v, F, adm = _synthetic_curve()
    forces, targets = force_grid(F, adm, v, 0.9, 30, n_below=3)
    t = targets[np.isfinite(targets)]
    Fmin = F[adm].min()
    # three forces below the smallest admissible force, no target speed there
    assert np.sum(~np.isfinite(targets)) == 3
    assert np.all(forces[~np.isfinite(targets)] < Fmin)
    # every target is an admissible grid speed and a root of the tabulated curve at its force
    assert np.all(np.isin(t, v[adm]))
    for f, x in zip(forces, targets, strict=True):
        if np.isfinite(x):
            roots = steady_speeds(f, v, F, adm)
            assert min(abs(r - x) for r, ok in roots if ok) < 1e-9
    # the low-speed stretch [0.1, 0.2] gets its share (evenly in admissible length: 0.1 of
    # 0.7, ~3 of 27 targets, plus its midpoint) and the ends are the stretch ends
    assert np.sum(t <= 0.2) >= 3 and t.min() == pytest.approx(0.1)
    assert t.max() == pytest.approx(0.9)
    assert 0.35 in np.round(t, 4)  # the force minimum
    # spacing in v on the admissible part: at most twice the even spacing 0.7/26
    gaps = np.diff(np.sort(t))
    assert np.max(gaps[gaps < 0.09]) <= 2 * 0.7 / 26
    assert 26 <= forces.size <= 32


def test_refined_roots_find_the_root_a_coarse_curve_misses():
    # IT tau = 10, point force: F(v) dips by 0.1 % within one 0.0025 cell at v = 0.2175 (a
    # wave tangency). At F = F(0.2175) the tabulated curve brackets only the grid point
    # itself; the exact curve has two more roots, 0.21620 and 0.21723, and a steady run from
    # rest sits at 0.21619 (full campaign). refined_roots finds them (brentq, xtol 1e-10),
    # both admissible, and each is a root of the exact curve to 1e-9 in force
    from atlas.simulation.steady_state import force_curve
    from pipelines.regimes import refined_roots, steady_speeds

    params = {"tau": 10.0}
    v = np.round(np.arange(0.21, 0.2251, 0.0025), 4)
    F, adm = force_curve("incubation", params, "remote_point_force", v)
    f0 = float(F[np.argmin(np.abs(v - 0.2175))])
    coarse = steady_speeds(f0, v, F, adm)
    assert [round(r, 4) for r, _ in coarse] == [0.2175]
    task = {"criterion": "incubation", "params": params, "load": "remote_point_force", "force": f0}
    fine = refined_roots(task, 0.21619)
    assert len(fine) == 2 and all(ok for _, ok in fine)
    assert min(r for r, _ in fine) == pytest.approx(0.21620, abs=2e-5)
    for r, _ in fine:
        Fr = float(force_curve("incubation", params, "remote_point_force", r)[0][0])
        assert Fr == pytest.approx(f0, rel=1e-9)


@pytest.mark.slow
def test_quick_regime_campaign(tmp_path, monkeypatch):
    from pipelines import regimes

    out = tmp_path / "regimes.nc"
    assert regimes.main(["--quick", "--serial", "--out", str(out)]) == 0
    ds = xr.open_dataset(out).load()
    assert ds.attrs["atlas_stage"] == "regimes"
    assert list(ds.regime.attrs["flag_values"]) == [0, 1, 2, 3, 4]
    assert ds.regime.attrs["flag_meanings"] == "arrest steady periodic irregular unsettled"
    assert ds.stop_reason.attrs["flag_meanings"] == "t_end chain_end arrested settled"
    for name, var in ds.variables.items():
        assert "long_name" in var.attrs, name
    steady_start = ds.start.values == "steady"
    target = ds.target_speed.values
    crit = ds.criterion.values
    # (measured with the quick configuration: 26 runs, N = 300, t_end = 500)
    # below the smallest admissible force (no target): no steady state, every run arrests
    below = ~np.isfinite(target)
    assert below.sum() == 6 and np.all(ds.regime.values[below] == 0)
    # steady starts begin at the target speed (an admissible root of the force)
    np.testing.assert_allclose(ds.start_speed.values[steady_start], target[steady_start], atol=1e-6)
    # targets v >= 0.4 (forces above the static trapping force 1.618 by far): from rest and
    # from the steady state the chain runs steadily at the target speed within 0.5 %
    # (measured <= 7e-4)
    fast = np.isfinite(target) & (target >= 0.4)
    assert fast.sum() == 12
    assert np.all(ds.regime.values[fast] == 1)
    assert np.all(ds.reached_admissible.values[fast] == 1)
    np.testing.assert_allclose(ds.speed.values[fast], target[fast], rtol=5e-3)
    # brittle at its lowest admissible speed 0.28 (F = 1.436 < 1.618): admissible, but the
    # chain arrests from rest *and* from the steady state (not reached, not stable)
    low = (crit == "brittle") & np.isclose(target, 0.28)
    assert low.sum() == 2 and np.all(ds.regime.values[low] == 0)
    # TB D = 0.1 at F = 1.845 has two admissible speeds 0.2522 and 0.20: from rest the chain
    # runs at the upper one (measured 0.25135); the faded steady start at 0.20 holds it over
    # the quick run's 100 failures (0.20002; the historical start's pulse from the load site
    # used to knock it to the upper root)
    tb = (crit == "tuler_butcher") & np.isclose(target, 0.2)
    assert tb.sum() == 2 and np.all(ds.regime.values[tb] == 1)
    assert np.all(ds.n_admissible.values[tb] == 2)
    rest = tb & (ds.start.values == "rest")
    np.testing.assert_allclose(ds.nearest_steady_speed.values[rest], 0.2522, atol=2e-4)
    np.testing.assert_allclose(ds.speed.values[tb & steady_start], 0.2, atol=1e-4)
    assert np.all(ds.reached_admissible.values[tb] == 1)
    # the label's rule: every run labelled steady is settled to 2e-3 and within 2e-3 of an
    # atlas speed at its force (measured: offsets <= 3.0e-4 once the quick grid's roots are
    # refined on the exact curve, estimates <= 1.1e-3)
    on = ds.regime.values == 1
    assert np.all(np.abs(ds.atlas_speed_offset.values[on]) <= 2e-3)
    assert np.all(ds.speed_error_estimate.values[on] <= 2e-3)
    assert (tmp_path / "figures" / "regimes_speed_error.png").is_file()
    assert (tmp_path / "figures" / "regimes_incubation.png").is_file()
    stored = sorted((tmp_path / "regimes_runs").glob("*.npz"))
    assert len(stored) == ds.sizes["run"]

    # --resume reuses every stored run (no simulation runs at all)
    import atlas.simulation.campaign as campaign

    def no_run(task):
        raise AssertionError("a stored run was recomputed")

    monkeypatch.setattr(campaign, "run_task", no_run)
    before = out.read_bytes()
    again = regimes.run_regimes(
        regimes.QUICK_CONFIG, executor={"serial": True}, store=str(tmp_path / "regimes_runs")
    )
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


def _crossings_loop(force, v, F, adm):
    """The tabulated roots as one loop over the grid cells (the former form)."""
    out = []
    fc = F - force
    for j in range(v.size - 1):
        a, b = fc[j], fc[j + 1]
        if not (np.isfinite(a) and np.isfinite(b)) or a * b > 0 or (a == 0 and j > 0):
            continue
        frac = 0.0 if a == b else a / (a - b)
        r = v[j] + (v[j + 1] - v[j]) * frac
        if frac < 1e-9 or frac > 1 - 1e-9:
            ok = bool(adm[j] if frac < 0.5 else adm[j + 1])
        else:
            ok = bool(adm[j] and adm[j + 1])
        out.append((float(r), ok))
    return sorted(out, reverse=True)


def test_tabulated_roots_equal_the_loop_over_cells():
    from pipelines.regimes import steady_speeds

    rng = np.random.default_rng(7)
    v = np.round(np.arange(0.02, 0.9501, 0.0025), 4)
    for _ in range(20):
        F = 2.0 + 0.3 * np.cumsum(rng.normal(size=v.size)) / np.sqrt(v.size)
        F[rng.integers(0, v.size, 15)] = np.nan  # gaps: no root across them
        force = float(F[rng.integers(0, v.size)])  # a grid value: a root on a grid point
        if not np.isfinite(force):
            force = 2.0
        adm = rng.random(v.size) > 0.3
        want = _crossings_loop(force, v, F, adm)
        assert steady_speeds(force, v, F, adm) == want
        assert want  # the walk crosses its own grid value

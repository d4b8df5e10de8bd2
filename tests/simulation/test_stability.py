"""Stability of steady states by perturbation (``atlas.simulation.stability``).

The fits on constructed responses with known laws (geometric, algebraic, alternating), the
label's thresholds, the chain sizing rules against their formulas, and a few real states whose
numbers were measured (brittle v = 0.5 stable with an algebraic tail, brittle v = 0.28 and IT
tau = 1 at v = 0.245 unstable with period 2). Units: times 1/v_c, speeds v_c.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from atlas.simulation import stability as st
from atlas.simulation.campaign import run_task
from atlas.steady.energy import radiated_waves


def test_geometric_decay_is_recovered_exactly():
    # |r_n| = 0.3 * 0.97^n with alternating sign: every block maximum is its first value, so
    # log e is exactly linear in the block centre: mu to round-off, period 2, law geometric
    n = np.arange(300)
    r = 0.3 * 0.97**n * (-1.0) ** n
    f = st.decay_fit(r, 50, None, 10)
    assert f["mu"] == pytest.approx(0.97, rel=1e-12)
    assert f["mu_se"] < 1e-12
    assert f["period"] == pytest.approx(2.0, rel=1e-9)
    assert f["law"] == "geometric"
    assert f["decay"] == pytest.approx(0.97**240, rel=1e-9)


def test_algebraic_decay_is_recovered():
    # |r_n| = n^-1.5 cos(2 pi n/7): the block maxima sit near each block's start, so the fitted
    # exponent is that of n^-1.5 to the block offset: within 0.05 on [50, 800); the combined
    # fit separates the laws over such a window (K = 800)
    n = np.arange(1, 801, dtype=float)
    r = n**-1.5 * np.cos(2 * np.pi * n / 7)
    f = st.decay_fit(r, 50, None, 10)
    assert f["alpha"] == pytest.approx(1.5, abs=0.05)
    assert f["law"] == "algebraic"
    assert f["period"] == pytest.approx(7.0, rel=0.01)


def test_spectral_period():
    n = np.arange(200)
    assert st.spectral_period(np.cos(2 * np.pi * n / 5)) == pytest.approx(5.0, rel=0.01)
    assert st.spectral_period((-1.0) ** n) == pytest.approx(2.0, rel=1e-9)
    assert st.spectral_period(np.exp(-0.01 * n)) == 1.0
    assert math.isnan(st.spectral_period(np.ones(5)))


def test_classify_thresholds():
    def fit(mu=math.nan, mu_se=0.0, alpha=math.nan, alpha_se=0.0):
        return dict(mu=mu, mu_se=mu_se, alpha=alpha, alpha_se=alpha_se)

    assert st.classify(False, fit(mu=0.9)) == "unstable"  # the reference leaves
    assert st.classify(True, fit(mu=1.01, mu_se=0.002)) == "unstable"  # 1e-2 > 3 SE, 2e-3
    assert st.classify(True, fit(mu=1.01, mu_se=0.004)) == "marginal"  # within 3 SE
    assert st.classify(True, fit(mu=1.0015, mu_se=1e-5)) == "marginal"  # below GROWTH_MIN
    assert st.classify(True, fit(mu=0.99, mu_se=0.002, alpha=1.4, alpha_se=0.2)) == "stable"
    assert st.classify(True, fit(mu=0.999, mu_se=0.001, alpha=1.4, alpha_se=0.2)) == "stable"
    assert st.classify(True, fit(mu=0.99, mu_se=0.003, alpha=1.0, alpha_se=0.2)) == "marginal"
    assert st.classify(True, fit(mu=0.99, mu_se=0.002, alpha=1.0, alpha_se=0.2)) == "stable"


def test_aligned_and_response_on_constructed_histories():
    v, delta = 0.5, 0.02
    bonds = np.arange(100, 160)
    t_ref = (bonds - 99) / v
    change = 0.3 * delta * 0.9 ** np.arange(bonds.size)  # Delta t_n
    ref = {"fail_index": bonds, "fail_time": t_ref}
    pert = {"fail_index": bonds[:50], "fail_time": t_ref[:50] + change[:50]}  # arrests at 50
    b, tr, tp = st.aligned(ref, pert)
    np.testing.assert_array_equal(b, bonds[:50])
    r = st.response(ref, pert, delta)
    np.testing.assert_allclose(r, np.diff(change[:50]) / delta, rtol=1e-9, atol=1e-12)
    holds, n, dev = st.reference_holds(ref, v, 60)
    assert holds and n == 60 and dev < 1e-12
    assert not st.reference_holds(ref, v, 61)[0]


def test_reference_growth_of_an_alternating_seed():
    # d_n = 1e-5 (-3)^n: the short-window rule gives ratio 3 and period 2 exactly
    v = 0.28
    d = 1e-5 * (-3.0) ** np.arange(5)
    t = np.concatenate([[0.0], np.cumsum((1 + d) / v)])
    g = st.reference_growth({"fail_index": np.arange(t.size), "fail_time": t}, v)
    assert g["mu"] == pytest.approx(3.0, rel=1e-6)
    assert g["period"] == 2.0 and g["law"] == "geometric"


@pytest.mark.parametrize("v", [0.3, 0.5, 0.08])
def test_chain_sizing_rules(v):
    K = 200
    T = K / v
    waves = radiated_waves(v)
    behind = [-c for c, s in zip(waves.group_velocity, waves.side, strict=True) if s == "behind"]
    ahead = [c for c, s in zip(waves.group_velocity, waves.side, strict=True) if s == "ahead"]
    need = max([T * (1 - v)] + [T * (c - v) for c in behind if c > v])
    assert st.left_part(v, K) == max(60, math.ceil(need) + 40)
    far = max([0.0] + [T * (c + v) / 2 for c in ahead if c > v])
    assert st.right_part(v, K) == max(st.STOP_MARGIN, math.ceil(far) + 40 - K)
    assert st.waves_return(v) == (v < 0.44)  # trailing waves with c_g < -v below 0.44


def test_state_tasks_are_the_documented_perturbations():
    tasks = st.state_tasks("brittle", {}, 0.5)
    assert set(tasks) == {"reference", *st.PERTURBATIONS}
    assert tasks["reference"]["phase"] == 1.0
    assert tasks["advance"]["phase"] == pytest.approx(1 + st.ADVANCE, abs=1e-15)
    assert tasks["advance_half"]["phase"] == pytest.approx(1 + st.ADVANCE / 2, abs=1e-15)
    assert tasks["kick"]["kick"] == st.KICK and tasks["kick"]["phase"] == 1.0
    sim = tasks["reference"]["sim"]
    assert sim["max_failures"] == st.N_FAILURES and not sim.get("early_stop", False)
    assert sim["n_masses"] == sim["n0"] + st.N_FAILURES + st.RIGHT_LAYER + sim["stop_margin"] + 10
    with pytest.raises(ValueError, match="v=0.2"):
        st.state_tasks("brittle", {}, 0.2)  # below the brittle range: no positive force


def _measure(criterion, params, v):
    tasks = st.state_tasks(criterion, params, v)
    return st.measure_state({k: run_task(t) for k, t in tasks.items()}, v)


def test_brittle_half_speed_is_stable_with_an_algebraic_tail():
    m = _measure("brittle", {}, 0.5)
    # measured: holds (reference within 1.0e-5 of 1/v), tail alpha 1.42 +- 0.16, mu 0.9875 +-
    # 0.0017, early mu 0.938, period 4.59; delta and delta/2 agree (mu 0.0073 SE apart, 3.1 %)
    assert m["holds"] and m["reference_deviation"] < 1e-4
    assert m["label"] == "stable"
    assert 1.1 < m["tail"]["alpha"] < 1.8
    assert 0.98 < m["tail"]["mu"] < 0.995
    assert 0.9 < m["early"]["mu"] < 0.96
    assert m["tail"]["period"] == pytest.approx(4.59, abs=0.05)
    assert m["linearity"]["linear"]
    assert m["tail_kick"]["mu"] == pytest.approx(m["tail"]["mu"], abs=0.005)


def test_states_just_above_the_bottom_of_the_range_are_unstable_with_period_two():
    # brittle 0.28 (v_min 0.2741): the start's error grows x3 per failure with alternating
    # sign, the chain arrests after a few failures (measured ratio 3.0 +- 0.3 at dt = 0.02,
    # 4 failures; 3.2 +- 0.14 at dt = 0.01, 6 failures)
    m = _measure("brittle", {}, 0.28)
    assert not m["holds"] and m["label"] == "unstable"
    assert m["growth"]["period"] == 2.0
    assert 2.0 < m["growth"]["mu"] < 4.5
    # IT tau = 1 at 0.245 (v_min 0.2444), at the map's dt = 0.01: weakly unstable, 1.0577 +-
    # 0.0014 per failure with period 2 over the growth window, leaves after 184 failures. The
    # seed is the start's discretisation error and the number moves with dt (1.023 +- 0.0025,
    # 158 failures at dt = 0.02; at 0.005 it holds the 200 failures): a regression value of
    # the map's setting, +-0.005 (~3 SE), not a converged growth rate
    m = _measure("incubation", {"tau": 1.0}, 0.245)
    assert not m["holds"] and m["label"] == "unstable"
    assert m["growth"]["mu"] == pytest.approx(1.058, abs=0.005)
    assert m["growth"]["period"] == pytest.approx(2.0, abs=0.01)


def test_a_lattice_is_a_parameter():
    # chain(0.2, 0.7) at v/c = 0.6: the left part keeps the far field's reflection off the tip
    # (the lattice's dashpot end does not absorb it exactly); measured: holds within 1.7e-5,
    # tail alpha 1.69 +- 0.19, stable
    from atlas.lattices.chain import chain

    lat = chain(0.2, 0.7)
    v = 0.6 * lat.c
    tasks = st.state_tasks("brittle", {}, v, lattice=lat)
    assert tasks["reference"]["lattice"] == lat.to_mapping()
    assert "gamma" not in tasks["reference"]["sim"]
    assert tasks["reference"]["sim"]["n0"] == st.left_part(v, st.N_FAILURES, lattice=lat)
    m = st.measure_state({k: run_task(t) for k, t in tasks.items()}, v)
    assert m["holds"] and m["reference_deviation"] < 1e-4
    assert m["label"] == "stable" and 1.1 < m["tail"]["alpha"] < 2.2

"""Steady starts and prescribed-tip profiles of the simulator for chain(gamma, beta).

``steady_initial_state``, ``steady_past`` and ``prescribed_tip_profile`` take ``lattice=`` (an
``atlas.lattices.chain.chain(gamma, beta)``; default Slepyan's chain, whose arrays are today's bit
for bit). The lattice's own profile, force relation (``Lattice.force_ratio``) and speed range 0 < v
< c are used; left of a point load the detached chain carries the left-running wave of strain eps_L
= -F v/(c^2 (c + v)) and, for gamma != 0, the static correction A z^|i - site|, z = (1 - c)/(1 + c),
A = gamma F/c^3 (docs/lattices.md "Steady starts"; ``atlas.simulation.api.point_force_left_state``).

The pairs are those of pipelines/verify_lattice.py: chain(0.2, 0.7) (c = 1.342) and
chain(-0.1, 2) (c = 0.775). Runs: N = 800 masses, dt = 0.01, compiled engine (~0.2-0.4 s CPU
each).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import atlas
from atlas.lattices.chain import CHAIN, chain
from atlas.lattices.registry import lattice_from_mapping
from atlas.simulation import simulate_chain
from atlas.simulation.api import (
    point_force_left_state,
    prescribed_tip_profile,
    steady_initial_state,
)
from atlas.simulation.links import steady_past
from atlas.simulation.model import LatticeModel
from atlas.simulation.settings import SimulationSettings
from atlas.simulation.steady_state import force_curve, steady_ratio
from atlas.steady.profile import profile

LATTICES = [(0.2, 0.7), (-0.1, 2.0)]


# ---- the default is today's code, bit for bit --------------------------------------------------
def _todays_state(v, n, n0, u0, load_site=None, force=None):
    """The steady start as the simulator built it before the lattice keyword (the reference)."""
    eta = np.arange(n) - n0 + 0.5
    u = u0 * np.asarray(profile(v, eta), dtype=float)
    vel = -v * u0 * np.asarray(profile(v, eta, derivative=1), dtype=float)
    if load_site is not None:
        i = np.arange(load_site)
        u[:load_site] = u[load_site] + (-force * v / (1.0 + v)) * (load_site - i)
        vel[:load_site] = vel[load_site]
    return u, vel


@pytest.mark.parametrize("lattice", [None, CHAIN, chain(0.0, 1.0)])
@pytest.mark.parametrize("v", [0.3, 0.7])
def test_default_steady_start_is_todays(lattice, v):
    kw = {} if lattice is None else {"lattice": lattice}
    for extra in ({}, {"load_site": 40, "force": 2.3}):
        ref = _todays_state(v, 400, 100, 1.3, **extra)
        got = steady_initial_state(v, 400, 100, 1.3, **kw, **extra)
        for a, b in zip(ref, got, strict=True):
            np.testing.assert_array_equal(a, b)  # bit-identical
    past = steady_past(v, 1.3, 100, **kw)
    eta = np.arange(400) - 100 + 0.5 + 2.0 * v
    np.testing.assert_array_equal(past(-2.0, 400), 1.3 * profile(v, eta))


def test_default_prescribed_tip_profile_is_todays():
    # today's recipe for a short chain (n_masses <= 300: 60-mass margin, 15-mass layer)
    v, n, n0 = 0.5, 200, 50
    r = simulate_chain(
        1.0,
        load="incident_wave",
        n_masses=n,
        n0=n0,
        dt=0.01,
        t_end=(n - 60 - n0) / v + n0,
        prescribed_speed=v,
        left_layer=15,
        stop_margin=10,
    )
    eta = np.arange(n) - n0 - v * (r.t_end - n0)
    sel = np.abs(eta) <= 30.0
    for kw in ({}, {"lattice": CHAIN}):
        e, w, ms = prescribed_tip_profile(v, n_masses=n, n0=n0, **kw)
        np.testing.assert_array_equal(e, eta[sel])
        np.testing.assert_array_equal(w, r.u[sel] / r.opening[-1])
        assert ms == r.mass_steps


# ---- bad input --------------------------------------------------------------------------------
def test_strip_and_supersonic_speeds_are_refused():
    # the steady-start recipes' formulas are the chains' (one row on a substrate); the strip
    # runs in simulate_chain itself (tests/simulation/test_strip_simulation.py)
    from atlas.lattices.strip import strip

    s5 = strip(5)
    for call in (
        lambda: steady_initial_state(0.5, 400, 100, 1.0, lattice=s5),
        lambda: steady_past(0.5, 1.0, 100, lattice=s5),
        lambda: prescribed_tip_profile(0.5, lattice=s5),
    ):
        with pytest.raises(ValueError, match=r"^lattice=.*the steady-start recipes take the chain"):
            call()
    lat = chain(-0.1, 2.0)  # c = 0.7746
    for call in (
        lambda: steady_initial_state(0.8, 400, 100, 1.0, lattice=lat),
        lambda: steady_past(0.8, 1.0, 100, lattice=lat),
        lambda: prescribed_tip_profile(0.8, lattice=lat),
        lambda: steady_initial_state(0.0, 400, 100, 1.0, lattice=lat),
    ):
        with pytest.raises(ValueError, match=r"^v=0\.[08] out of range for chain.*c = 0\.774597"):
            call()


# ---- the point load's balance (docs/lattices.md "Steady starts") -------------------------------
def _accelerations(u, vel, F, lat, n, n0, site):
    s = SimulationSettings(force=F, n_masses=n, n0=n0, load_site=site, lattice=lat)
    a = np.empty((1, n))
    # the simulator's own force routine
    LatticeModel.from_settings(s).forces(u[None, :], vel[None, :], a)
    return a[0]


@pytest.mark.parametrize("gamma, beta", LATTICES)
def test_point_load_balance_mass_by_mass(gamma, beta):
    lat = chain(gamma, beta)
    v, u0, n, n0, site = 0.6 * lat.c, 1.3, 400, 150, 75
    F = float(np.ravel(atlas.force_ratio(v, "remote_point_force", lattice=lat))[0]) * u0
    eps_l, amp, z = point_force_left_state(F, v, lat)
    # the far-field strain between load and tip by the solver (an independent route to the
    # force relation's G/G0 closed form; they agree to ~1e-9, tests/lattices/test_lattice_loads.py):
    # velocity continuity at the load, eps_L = -v B/c
    Bw, Cw = atlas.far_field(v, lattice=lat)
    assert eps_l == pytest.approx(-v * Bw * u0 / lat.c, rel=1e-8)
    assert amp == pytest.approx(gamma * F / lat.c**3, rel=1e-14)
    assert gamma * z * z + (1 + 2 * gamma) * z + gamma == pytest.approx(0.0, abs=1e-15)
    # With the far field alone (u = u0 (C - B eta)) the steady state is static in the frame of
    # the load: every mass between the free end's neighbourhood and the tip must be balanced
    # (round-off: |u| ~ 1e2, so 1e-11)

    def far(vv, e, derivative=0):
        e = np.asarray(e, dtype=float)
        return Cw - Bw * e if derivative == 0 else np.full(e.shape, -Bw)

    inner = np.arange(5, n0 - 5)
    for left_waves in (False, True):
        u, vel = steady_initial_state(
            v, n, n0, u0, lattice=lat, load_site=site, force=F, profile=far, left_waves=left_waves
        )
        a = _accelerations(u, vel, F, lat, n, n0, site)
        assert np.max(np.abs(a[inner])) < 1e-11
    # ... which needs the correction: the kink alone leaves 2 gamma F/c^2 on the load mass and
    # -gamma F/c^2 on each neighbour (the two next-nearest bonds across the load)
    u_kink = u - amp * z ** np.abs(np.arange(n) - site)
    a = _accelerations(u_kink, vel, F, lat, n, n0, site)
    np.testing.assert_allclose(
        a[site - 1 : site + 2], np.array([-1.0, 2.0, -1.0]) * gamma * F / lat.c2, rtol=1e-9
    )
    # With the Wiener-Hopf profile and left_waves=True every mass near the load accelerates as
    # in the steady state, v^2 u0 w''(eta) (the waves radiated behind the tip pass the load):
    # measured 7e-14 and 1.6e-13
    u, vel = steady_initial_state(
        v, n, n0, u0, lattice=lat, load_site=site, force=F, left_waves=True
    )
    a = _accelerations(u, vel, F, lat, n, n0, site)
    eta = np.arange(n) - n0 + 0.5
    steady = v * v * u0 * profile(v, eta, derivative=2, lattice=lat)
    near = np.arange(site - 12, site + 13)
    np.testing.assert_allclose(a[near], steady[near], rtol=0, atol=1e-10)


# ---- steady starts hold their speed -----------------------------------------------------------
N, N0 = 800, 300
SIM = dict(
    n_masses=N, n0=N0, dt=0.01, left_layer=20, right_layer=30, stop_margin=40, engine="numba"
)


def _steady_run(gamma, beta, criterion, params, load, *, left_waves=True):
    lat = chain(gamma, beta)
    v = 0.6 * lat.c
    ratio, adm = steady_ratio(criterion, params, v, lattice=lat)
    assert adm[0]  # v/c = 0.6 is admissible for both criteria on both lattices
    u0 = 1.0 / float(ratio[0])  # u_s = 1: u0 = u_s (brittle), u_s/Psi (IT)
    F = float(np.ravel(atlas.force_ratio(v, load, lattice=lat))[0]) * u0
    # the same force by the verify campaign's curve (steady_state.force_curve with the lattice)
    assert float(force_curve(criterion, params, load, v, lattice=lat)[0][0]) == pytest.approx(
        F, rel=1e-12
    )
    site = N0 // 2
    kw = dict(load_site=site, force=F) if load == "remote_point_force" else {}
    u, vel = steady_initial_state(v, N, N0, u0, lattice=lat, left_waves=left_waves, **kw)
    past = steady_past(v, u0, N0, lattice=lat) if criterion != "brittle" else None
    room = N - SIM["right_layer"] - SIM["stop_margin"] - N0  # 430 bonds
    r = simulate_chain(
        F,
        criterion=criterion,
        load=load,
        lattice=lat,
        t_end=1.05 * room / v,
        initial_displacement=u,
        initial_velocity=vel,
        past=past,
        **({"load_site": site} if kw else {}),
        **SIM,
        **params,
    )
    return v, r


@pytest.mark.parametrize("load", ["incident_wave", "remote_point_force"])
@pytest.mark.parametrize("criterion, params", [("brittle", {}), ("incubation", {"tau": 1.0})])
@pytest.mark.parametrize("gamma, beta", LATTICES)
def test_lattice_steady_start_holds_its_speed(gamma, beta, criterion, params, load):
    # Started on the Wiener-Hopf state of chain(gamma, beta) at v/c = 0.6 (IT with its past),
    # the crack breaks one bond after the other at the steady speed. Measured: mean speed of
    # all 430 failures within 1.1e-4 of the atlas speed (chain(-0.1, 2), incident wave; the
    # others <= 4e-5), first failure 2 v t - 1 within 1.4e-5. What remains is not the start
    # state: with n0 = 300 the signal of the far left end (dashpot, layer) reaches the tip only
    # at the end of the run (chain(-0.1, 2) has anomalous dispersion, c_g > c at small k, so it
    # arrives slightly earlier); with n0 = 150 it arrives mid-run and costs up to 8.5e-4. The
    # tolerance 1e-3 is the steady-state resolution and 9x the largest measured value;
    # a wrong left state fails it by 20x (next test), so does a wrong force relation.
    v, r = _steady_run(gamma, beta, criterion, params, load)
    i, t = r.fail_index, r.fail_time
    assert i.size == 430 and np.array_equal(i, N0 + np.arange(i.size))  # in sequence
    assert r.settings["initial_past"] is (criterion != "brittle")
    assert abs(2 * v * t[0] - 1) < 2e-4  # bond n0 fails at t = 1/(2 v) (measured <= 1.4e-5)
    mean = (i[-1] - i[0]) / (t[-1] - t[0])
    assert abs(mean / v - 1) < 1e-3


@pytest.mark.parametrize("gamma, beta", LATTICES)
def test_left_state_without_the_radiated_waves_sends_a_transient(gamma, beta):
    # left_waves=False (the historical left state, the default): the waves radiated behind the
    # tip stop at the load site and the mismatch reaches the tip: measured mean speed 2.2e-2
    # (chain(0.2, 0.7)) and -3.6e-2 (chain(-0.1, 2)) off, against <= 4e-5 with left_waves=True
    v, r = _steady_run(gamma, beta, "brittle", {}, "remote_point_force", left_waves=False)
    i, t = r.fail_index, r.fail_time
    assert abs((i[-1] - i[0]) / (t[-1] - t[0]) / v - 1) > 1e-2


# ---- the prescribed-tip profile against the Wiener-Hopf profile of the lattice -----------------
def test_prescribed_tip_profile_of_a_lattice():
    # chain(0.2, 0.7) at v/c = 0.5 (v = 0.671): bond i fails at t = n0/c + (i - n0)/v under the
    # incident step wave; the late displacements over the opening are w(eta) of that lattice.
    # Measured max error over |eta| <= 30: 4.2e-4 (behind the tip; 2.3e-4 ahead); the chain's
    # test measures 3.7e-4 at v = 0.5 with the same dt = 0.01 (the Verlet phase error of the
    # waves behind the tip) and states 1e-3, kept here. (chain(-0.1, 2) at v/c = 0.6:
    # 5.1e-4; chain(0.2, 0.7) at v/c = 0.7: 2.9e-3, the shorter waves behind a faster tip.)
    lat = chain(0.2, 0.7)
    v = 0.5 * lat.c
    eta, w_sim, _ = prescribed_tip_profile(v, n_masses=800, n0=50, half_width=30.0, lattice=lat)
    assert eta.min() < -29 and eta.max() > 29
    np.testing.assert_allclose(w_sim, profile(v, eta, lattice=lat), rtol=0, atol=1e-3)
    # and it is not the chain's profile (the lattice matters at this tolerance)
    assert np.max(np.abs(w_sim - profile(min(v, 0.98), eta))) > 1e-2


# ---- pipelines.verify on a lattice: curves, roots, steady starts and rows take the lattice ------
def test_verify_campaign_on_a_lattice():
    # the main verify path with the runs' chain(0.2, 0.7) given as the configuration's lattice
    # mapping: the
    # curve is the lattice's force relation, the target speed's force and the roots come from
    # it, the steady starts are the lattice's (IT with its past; point force with the exact
    # left state, left_waves), and each row's atlas force at the measured speed is the lattice's
    from pipelines.verify import run_verify

    lat = chain(0.2, 0.7)
    v = 0.6 * lat.c
    room = N - SIM["right_layer"] - SIM["stop_margin"] - N0
    sim = {**SIM, "t_end": 1.05 * room / v}
    cases = [
        {
            "criterion": "brittle",
            "params": {},
            "load": "incident_wave",
            "speeds": [v],
            "start": "steady",
        },
        {
            "criterion": "brittle",
            "params": {},
            "load": "remote_point_force",
            "speeds": [v],
            "start": "steady",
            "left_waves": True,
        },
        {
            "criterion": "incubation",
            "params": {"tau": 1.0},
            "load": "remote_point_force",
            "speeds": [v],
            "start": "steady",
            "left_waves": True,
        },
    ]
    cv = [x * lat.c for x in (0.5, 0.55, 0.6, 0.65, 0.7)]
    config = {"cases": cases, "sim": sim, "curve_v": cv, "lattice": lat.to_mapping()}
    ds = run_verify(config, executor={"serial": True})
    # the brittle curves are Lattice.force_ratio itself (u0 = u_s): same arithmetic, 1e-14
    for k in range(ds.sizes["curve"]):
        if str(ds.curve_criterion.values[k]) == "brittle":
            load = str(ds.curve_load.values[k])
            ref = np.asarray(atlas.force_ratio(np.array(cv), load, lattice=lat), dtype=float)
            np.testing.assert_allclose(ds.curve_force.values[k], ref, rtol=1e-14)
    for j in range(ds.sizes["run"]):
        row = ds.isel(run=j)
        # the target speed is a steady speed of its own force (brentq xtol 1e-10)
        assert np.min(np.abs(row.steady_speed.values - v)) < 1e-8
        assert str(row.regime.values) == "steady"
        # the start holds its speed: 1e-3 as in test_lattice_steady_start_holds_its_speed
        assert abs(float(row.speed) / v - 1) < 1e-3
        # the lattice's force at the measured speed is the applied force (the slope of the
        # force curve is ~1-3 F/v here, so 1e-3 in speed is <= 3e-3 in force)
        assert float(row.force_atlas_at_speed) == pytest.approx(float(row.force), rel=3e-3)
    stored = json.loads(ds.attrs["atlas_config"])["lattice"]
    assert lattice_from_mapping(stored) == lat

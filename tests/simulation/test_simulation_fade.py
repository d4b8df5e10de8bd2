"""Steady starts with the radiated wave trains faded out towards the chain's ends (``fade``,
``fade_ahead`` and ``phase`` of ``atlas.simulation.steady_state.steady_initial_state``; the
campaigns' ``task["start_state"] = "faded"``).

The Wiener-Hopf state of the infinite chain carries the waves radiated behind the tip to the far
left end, which is not a state of that end (dashpot and Kelvin-Voigt layer): it sends a
long-wave signal that reaches the tip at n0/(c - v). The historical start cut the waves at the
load site instead, and the pulse from that cut kept point-force starts at v >= 0.85 0.4-3 % fast
on the regime atlas chain (N = 800, n0 = 60). The faded state is that of a crack that has run
for a finite time. Units: u0, v_c, lattice spacings.
"""

from __future__ import annotations

import numpy as np
import pytest

from atlas.simulation.campaign import START_STATES, run_task, start_state, task_key
from atlas.simulation.observables import classify_regime, speed_accuracy
from atlas.simulation.steady_state import force_curve, steady_initial_state
from atlas.steady.energy import radiated_waves
from atlas.steady.profile import far_field, profile

SIM = {
    "n_masses": 800,
    "n0": 60,
    "dt": 0.02,
    "left_layer": 20,
    "right_layer": 30,
    "stop_margin": 40,
    "t_end": 12000.0,
    "engine": "numba",
    "early_stop": True,
}


def test_fade_changes_only_the_wave_part_left_of_k():
    v, N, n0, u0, site, F = 0.9, 200, 60, 1.0, 30, 7.0
    u1, v1 = steady_initial_state(v, N, n0, u0, load_site=site, force=F, left_waves=True)
    u2, v2 = steady_initial_state(v, N, n0, u0, load_site=site, force=F, left_waves=True, fade=site)
    np.testing.assert_array_equal(u1[site:], u2[site:])
    np.testing.assert_array_equal(v1[site:], v2[site:])
    B, C = far_field(v)
    eta0 = -n0 + 0.5
    # mass 0 (envelope 0): the far field plus the static point-force response (slope F/c^2,
    # c = 1), moving with the far field's velocity v B; round-off only
    assert u2[0] == pytest.approx(u0 * (C - B * eta0) + F * (0 - site), abs=1e-12)
    assert v2[0] == pytest.approx(u0 * v * B, abs=1e-12)


def test_fade_keeps_the_masses_below_its_start_at_the_far_field():
    v, N, n0, u0 = 0.3, 200, 100, 1.0
    u, vel = steady_initial_state(v, N, n0, u0, fade=(20, 60))
    B, C = far_field(v)
    eta = np.arange(20) - n0 + 0.5
    np.testing.assert_allclose(u[:20], u0 * (C - B * eta), atol=1e-12)
    np.testing.assert_allclose(vel[:20], u0 * v * B, atol=1e-12)
    full = steady_initial_state(v, N, n0, u0)
    np.testing.assert_array_equal(u[60:], full[0][60:])


def test_faded_velocity_is_the_moving_packet():
    # on the ramp the velocity is E times the wave's velocity minus c_g E' times the wave
    # (the packet E(x - c_g t) a cos(q eta + p)): rebuilt here from the radiated waves and the
    # envelope, against the exact wave part (w minus the far field, ~1e-10)
    v, N, n0, u0, a, k = 0.3, 400, 300, 1.3, 50, 250
    u, vel = steady_initial_state(v, N, n0, u0, fade=(a, k))
    eta = np.arange(N) - n0 + 0.5
    B, C = far_field(v)
    i = np.arange(a, k)
    x = (i - a) / (k - a)
    E, dE = np.sin(0.5 * np.pi * x) ** 2, (0.5 * np.pi / (k - a)) * np.sin(np.pi * x)
    waves = radiated_waves(v)
    wave = np.zeros(i.size)
    wave_vel = np.zeros(i.size)
    moving = np.zeros(i.size)
    for q, amp, ph, side, cg in zip(
        waves.wavenumber,
        waves.amplitude,
        waves.phase,
        waves.side,
        waves.group_velocity,
        strict=True,
    ):
        if side == "behind":
            c = u0 * amp * np.cos(q * eta[i] + ph)
            wave += c
            wave_vel += u0 * amp * v * q * np.sin(q * eta[i] + ph)
            moving += cg * c
    far_u = u0 * (C - B * eta[i])
    np.testing.assert_allclose(u[i], far_u + E * wave, atol=1e-9)
    np.testing.assert_allclose(vel[i], u0 * v * B + E * wave_vel - dE * moving, atol=1e-9)
    assert np.max(np.abs(moving)) > 0.05 * u0  # the packet term is not negligible here


def test_fade_ahead_fades_the_waves_ahead_out():
    v, N, n0, u0 = 0.2, 600, 100, 1.0  # below the tangency speed 0.24441: a wave ahead
    assert np.any(radiated_waves(v).side == "ahead")
    u, vel = steady_initial_state(v, N, n0, u0, fade_ahead=(300, 450))
    full = steady_initial_state(v, N, n0, u0)
    np.testing.assert_array_equal(u[:300], full[0][:300])
    # beyond the ramp nothing is left of the waves (the evanescent part there is < 1e-8)
    assert np.max(np.abs(u[450:])) < 1e-8 and np.max(np.abs(vel[450:])) < 1e-8
    assert np.max(np.abs(full[0][450:])) > 1e-3


def test_phase_shifts_the_state_by_whole_masses():
    # eta_i = i - n0 + phase: (n0, phase 1.5) is (n0 - 1, phase 0.5), bit for bit
    v, N = 0.5, 300
    a = steady_initial_state(v, N, 120, 1.0, phase=1.5)
    b = steady_initial_state(v, N, 119, 1.0, phase=0.5)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    c = steady_initial_state(v, N, 120, 1.0, phase=1.0)
    eta = np.arange(N) - 120 + 1.0
    np.testing.assert_array_equal(c[0], np.asarray(profile(v, eta), dtype=float))


def test_fade_refused_where_undefined():
    with pytest.raises(ValueError, match="fade="):
        steady_initial_state(0.5, 200, 60, 1.0, fade=61)
    with pytest.raises(ValueError, match="fade start"):
        steady_initial_state(0.5, 200, 60, 1.0, fade=(30, 30))
    with pytest.raises(ValueError, match="left_waves"):
        steady_initial_state(0.5, 200, 60, 1.0, load_site=30, force=3.0, fade=30)
    with pytest.raises(ValueError, match="profile"):
        steady_initial_state(
            0.5, 200, 60, 1.0, fade=30, profile=lambda v, eta, derivative=0: np.zeros_like(eta)
        )
    with pytest.raises(ValueError, match="fade_ahead start"):
        steady_initial_state(0.2, 200, 60, 1.0, fade_ahead=(60, 100))
    with pytest.raises(ValueError, match="phase"):
        steady_initial_state(0.5, 200, 60, 1.0, phase=2.5)


@pytest.mark.parametrize("v", [0.875, 0.9])
def test_faded_point_force_start_holds_the_atlas_speed(v):
    F = float(force_curve("brittle", {}, "remote_point_force", np.array([v]))[0][0])
    out = {}
    for state in ("historical", "faded"):
        task = {
            "criterion": "brittle",
            "params": {},
            "load": "remote_point_force",
            "force": F,
            "start": "steady",
            "v_start": v,
            "sim": dict(SIM),
            "start_state": state,
        }
        r = run_task(task)
        o = classify_regime(r["fail_index"], r["fail_time"], r["t_end"])
        out[state] = (o["speed"] / v - 1, speed_accuracy(r["fail_index"], r["fail_time"]))
    # measured: historical +2.0e-2 / +3.2e-2, faded -3.3e-6 / -1.9e-6 (estimates < 1e-5): the
    # bounds leave a factor 5 to both
    assert abs(out["historical"][0]) > 1e-2
    assert abs(out["faded"][0]) < 2e-5
    assert out["faded"][1]["estimate"] < 2e-5
    assert out["historical"][1]["estimate"] > 2e-3


def test_start_state_in_the_task_key():
    base = {
        "criterion": "brittle",
        "params": {},
        "load": "remote_point_force",
        "force": 3.0,
        "start": "steady",
        "v_start": 0.7,
        "sim": dict(SIM),
    }
    variants = (
        {},
        {"start_state": "historical"},
        {"left_waves": True},
        {"start_state": "waves"},
        {"start_state": "faded"},
    )
    keys = {task_key({**base, **extra}) for extra in variants}
    assert len(keys) == 3  # historical (the stored keys of before) / waves (= left_waves) / faded
    assert task_key({**base, "start_state": "faded", "phase": 1.0}) not in keys
    states = [start_state({**base, **e}) for e in variants]
    assert states == ["historical", "historical", "waves", "waves", "faded"]
    assert set(states) == set(START_STATES)
    with pytest.raises(ValueError, match="start_state"):
        run_task({**base, "start_state": "nosuch"})

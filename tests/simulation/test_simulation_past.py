"""Steady starts with their past (kernel protocol ``build(n, u_init, dt, past=None)``).

A run started on the Wiener-Hopf steady state (``steady_initial_state``, tip half an interval
behind bond n0) with the state's past (``links.steady_past``: u_i(t) = u0 w(i - n0 + 1/2 - v t),
t <= 0) is the steady state itself: bond n0 fails at t = 1/(2 v), then one bond per 1/v. The
accuracy is that of the profile and the step: the measured deviations of the first failure
time and the first intervals from the steady ones (N = 400, dt = 0.01, incident wave) are
<= 4.2e-5 relative with the past (every case here), so the tolerance 2e-4 leaves a margin of
~5 and still fails for the constant past where it matters (7e-4 to 0.48 below).

Where the past is provably unused the two starts agree exactly: IT tau = 1 at v = 0.5 (the
window [t - tau, t] at the first failure t = 1/(2 v) = tau starts at t = 0) and TB D = 0.1 at
v = 0.5 (u0 w < u_s everywhere ahead of the tip at t <= 0: no damage before t = 0).
"""

from __future__ import annotations

import numpy as np
import pytest

from atlas.simulation import kernel_for, simulate_chain
from atlas.simulation.api import steady_initial_state
from atlas.simulation.campaign import run_task, task_key
from atlas.simulation.links import steady_past
from atlas.simulation.steady_state import steady_ratio
from atlas.steady.loads import force_ratio

N, N0 = 400, 150
RUN = dict(
    n_masses=N,
    n0=N0,
    dt=0.01,
    t_end=200.0,
    left_layer=20,
    right_layer=30,
    stop_margin=40,
    load="incident_wave",
)
# the steady state is reproduced to the profile's and the step's accuracy (module docstring:
# measured <= 4.2e-5)
TOL = 2e-4


def steady_start(criterion, params, v):
    """(force, initial arrays, past) of the steady state at speed v (incident wave)."""
    ratio, adm = steady_ratio(criterion, params, v)
    assert adm[0], (criterion, params, v)
    u0 = 1.0 / float(ratio[0])
    force = float(np.ravel(force_ratio(v, "incident_wave"))[0]) * u0
    u, vel = steady_initial_state(v, N, N0, u0)
    return force, dict(initial_displacement=u, initial_velocity=vel), steady_past(v, u0, N0)


def run(criterion, params, v, *, with_past, engine="numba", t_end=200.0):
    force, init, past = steady_start(criterion, params, v)
    return simulate_chain(
        force,
        criterion=criterion,
        engine=engine,
        **init,
        past=past if with_past else None,
        **{**RUN, "t_end": t_end},
        **params,
    )


def deviations(r, v, n=8):
    """(2 v t_first - 1, the first n intervals times v - 1, mean speed over 20 intervals/v - 1)."""
    assert np.array_equal(r.fail_index[:21], N0 + np.arange(21))  # one bond after the other
    t = r.fail_time
    return (2 * v * t[0] - 1, np.diff(t[: n + 1]) * v - 1, 20 / (t[20] - t[0]) / v - 1)


@pytest.mark.parametrize(
    "criterion, params", [("incubation", {"tau": 1.0}), ("tuler_butcher", {"D": 0.1})]
)
def test_steady_start_with_past_runs_at_the_steady_times(criterion, params):
    v = 0.5
    r = run(criterion, params, v, with_past=True)
    first, intervals, speed = deviations(r, v)
    assert r.settings["initial_past"] is True
    assert abs(first) < TOL  # bond n0 fails at t = 1/(2 v) (measured 5e-6 IT, 2.4e-5 TB)
    np.testing.assert_allclose(intervals, 0.0, atol=TOL)  # measured <= 6e-6 IT, 1.4e-5 TB
    assert abs(speed) < 1e-4  # the speed holds (measured 1e-6 IT, 1e-5 TB)
    # here the past is never used (module docstring): the constant past gives the same times
    # up to the round-off of the window sums (another order of the additions: measured 1.1e-11)
    r0 = run(criterion, params, v, with_past=False)
    np.testing.assert_array_equal(r0.fail_index, r.fail_index)
    np.testing.assert_allclose(r0.fail_time, r.fail_time, rtol=0, atol=1e-9)


def test_tb_past_is_zero_where_the_state_never_exceeds_u_s():
    # v = 0.5, D = 0.1: u0 w(eta) < u_s for eta >= 1/2, so the damage before t = 0 vanishes
    force, init, past = steady_start("tuler_butcher", {"D": 0.1}, 0.5)
    st = kernel_for("tuler_butcher", D=0.1).build(N, init["initial_displacement"], 0.01, past=past)
    np.testing.assert_array_equal(st.g[N0:], -0.1)


@pytest.mark.parametrize(
    "criterion, params, v, off",
    [
        # measured without the past: IT first failure 3.6 % early, first interval 7.5e-3 short;
        # TB first failure 4.2e-3 late, first interval 6.8e-4 short; ST first failure 48 % early
        # (with the past: <= 4.2e-5 on all of them)
        ("incubation", {"tau": 3.0}, 0.25, 5e-3),
        ("tuler_butcher", {"D": 0.1}, 0.2, 5e-4),
        ("structural_temporal", {"tau": 1.0, "d": 0.5}, 0.5, 1e-2),
    ],
)
def test_past_matters_where_the_history_reaches_before_t0(criterion, params, v, off):
    t_end = 2.0 + 24.0 / v
    r = run(criterion, params, v, with_past=True, t_end=t_end)
    first, intervals, speed = deviations(r, v)
    assert abs(first) < TOL and np.max(np.abs(intervals)) < TOL and abs(speed) < 1e-4
    r0 = run(criterion, params, v, with_past=False, t_end=t_end)
    first0, intervals0, _ = deviations(r0, v)
    # the constant past is measurably off: the first failure or the first interval
    assert max(abs(first0), abs(intervals0[0])) > off


@pytest.mark.parametrize(
    "criterion, params, v",
    [
        ("incubation", {"tau": 3.0}, 0.25),
        ("incubation_reintegrate", {"tau": 3.0}, 0.25),
        ("tuler_butcher", {"D": 0.1}, 0.2),
        ("generalised_tuler_butcher", {"D": 0.1, "p": 3.0}, 0.25),
        ("structural_temporal", {"tau": 1.0, "d": 0.5}, 0.5),
    ],
)
def test_engines_agree_with_past(criterion, params, v):
    # both engines build the past through the same helpers (kernels.incubation_past,
    # damage_past, structural_past): measured identical bits, 3.3e-12 for p = 3 (pow of the C
    # library against NumPy's); the engines' stated tolerance 1e-10
    a = run(criterion, params, v, with_past=True, engine="numpy", t_end=60.0)
    b = run(criterion, params, v, with_past=True, engine="numba", t_end=60.0)
    assert a.fail_index.size > 10
    np.testing.assert_array_equal(a.fail_index, b.fail_index)
    np.testing.assert_allclose(b.fail_time, a.fail_time, rtol=0, atol=1e-10)


def test_damage_integral_against_time_quadrature():
    # SteadyPast.integral (one trapezoid in eta on [0, 100]) against the direct time integral
    # of the rate along past(t) (trapezoid, step 1e-3 in t back to t = -20/v) for the bonds
    # near the tip; both approximate the same integral to ~2e-5 relative (their steps in eta:
    # 1/8192 and 2e-4 on a support ~0.05 wide)
    v, D = 0.2, 0.1
    force, init, past = steady_start("tuler_butcher", {"D": D}, v)

    def rate(u):
        return np.maximum(u - 1.0, 0.0) ** 2

    fast = past.integral(rate, N)
    h = 1e-3
    ts = -h * np.arange(int(20 / v / h) + 1)
    # past(t, N) at the 1e5 times, for the four bonds only: u_i(t) = u0 w(eta_i - v t), one
    # profile call on every (t, bond) point instead of one call per t over the whole chain
    # (the same values: checked at a few times)
    eta = np.arange(N)[N0 : N0 + 4] - N0 + 0.5
    u = past.u0 * past.profile(v, (eta[None, :] - v * ts[:, None]).ravel()).reshape(ts.size, 4)
    for k in (0, 137, ts.size - 1):
        np.testing.assert_array_equal(u[k], past(ts[k], N)[N0 : N0 + 4])
    vals = rate(u)
    slow = h * (vals.sum(axis=0) - 0.5 * (vals[0] + vals[-1]))
    assert slow[0] > 1e-4  # the bond at the tip has accumulated damage (measured 3.5e-4)
    np.testing.assert_allclose(fast[N0 : N0 + 4], slow, rtol=1e-4, atol=1e-9)
    assert np.all(fast[N0 : N0 + 4] < D)  # admissible: the intact bonds have not failed


def test_campaign_steady_start_passes_the_past():
    v, tau = 0.25, 3.0
    force, _, _ = steady_start("incubation", {"tau": tau}, v)
    sim = {k: val for k, val in RUN.items() if k != "load"}
    sim.update(t_end=2.0 + 10.0 / v, engine="numba")
    task = {
        "criterion": "incubation",
        "params": {"tau": tau},
        "load": "incident_wave",
        "force": force,
        "start": "steady",
        "v_start": v,
        "sim": sim,
    }
    new = run_task(task)
    old = run_task({**task, "steady_past": False})
    assert abs(2 * v * new["fail_time"][0] - 1) < TOL
    assert abs(2 * v * old["fail_time"][0] - 1) > 1e-2  # the constant past: 3.6 % early
    # a stored run of the constant-past start is not resumed as one with the past
    assert task_key(task) != task_key({**task, "steady_past": False})
    rest = {**task, "start": "rest", "v_start": float("nan")}
    assert task_key(rest) == task_key({**rest, "steady_past": False})

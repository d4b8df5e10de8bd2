"""Time-domain chain simulator (atlas.simulation): kernels, integrator, loads, and the atlas check.

Units: k = M = 1, spacing 1, v_c = 1, u_s = 1 (forces are F/(k u_s)).

Run lengths: N = 400 masses, dt = 0.02 unless stated. Measured while writing these tests
(brittle, remote point force): the fitted speed differs from the longer N = 800, dt = 0.01 run
by < 1.3e-4 (relative) at F = 3 and < 2e-5 at F = 1.7 and 2, and dt = 0.02 against dt = 0.01
changes it by < 1e-5, so 0.5% tolerances have a margin of > 30.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from atlas.simulation import (
    crack_observables,
    prescribed_tip_profile,
    simulate_chain,
    single_bond_failure_time,
    static_initial_state,
)

# engine "auto": the compiled engine, 30-50x faster than the NumPy reference engine on these runs
# (measured: 0.07 s against 1.9 s, incubation at F = 2.5) and with the same failures (the same
# bits: tests/simulation/test_simulation_engines.py compares the two engines for every criterion,
# load and lattice kind); the NumPy engine still runs what only it can (prescribed tip, snapshots)
QUICK = dict(
    n_masses=400, n0=40, dt=0.02, left_layer=15, right_layer=30, stop_margin=40, engine="auto"
)


# ---------------------------------------------------------------------------------------------
# independent closed form for G/G0 (physics.md: product over the intervals of xi > 0 where
# h < 0 < g of (b/a)^2), used only to cross-check the simulator before / besides the atlas
# ---------------------------------------------------------------------------------------------
def _gg0_reference(v: float) -> float:
    h = lambda x: 4 * np.sin(x / 2) ** 2 - v * v * x * x  # noqa: E731
    g = lambda x: 1 + h(x)  # noqa: E731
    # all roots lie below 2 sqrt(2)/v (beyond it h < -1 < 0 < ... no: g < 0 for good)
    x = np.linspace(1e-6, 2.0 * np.sqrt(2.0) / v + 1.0, 400_000)
    inside = (h(x) < 0) & (g(x) > 0)
    edges = np.flatnonzero(np.diff(inside.astype(int)))
    log = 0.0
    for j in range(0, edges.size, 2):
        lo, hi = edges[j], edges[j + 1]
        f_lo = h if h(x[lo]) * h(x[lo + 1]) < 0 else g
        f_hi = h if h(x[hi]) * h(x[hi + 1]) < 0 else g
        a = brentq(f_lo, x[lo], x[lo + 1], xtol=1e-15)
        b = brentq(f_hi, x[hi], x[hi + 1], xtol=1e-15)
        log += 2.0 * np.log(b / a)
    return float(np.exp(log))


def _point_force_reference(v):
    # physics.md: F/(k u0) = sqrt[(G/G0)(1 + v)/(1 - v)]
    return np.sqrt(_gg0_reference(v) * (1 + v) / (1 - v))


def test_reference_gg0_matches_atlas():
    # two independent routes to G/G0 (root product here, the atlas' own closed form); 1e-10
    # is round-off plus brentq tolerance on the roots
    atlas = pytest.importorskip("atlas")
    for v in (0.1, 0.3, 0.5, 0.8):
        assert _gg0_reference(v) == pytest.approx(
            float(np.squeeze(atlas.energy_ratio(v))), rel=1e-10
        )


# ---------------------------------------------------------------------------------------------
# single bond under a ramp: the criterion kernels against the closed forms
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("r", [0.05, 0.3, 1.0, 4.0])
def test_single_bond_brittle(r):
    # eq:idbrit0: t_f = u_s/r; the Hermite cubic is exact for a linear u, so round-off only
    assert single_bond_failure_time("brittle", r) == pytest.approx(1 / r, rel=1e-12)


@pytest.mark.parametrize("tau", [1.0, 5.0])
@pytest.mark.parametrize("r", [0.05, 0.3, 1.0, 4.0])
@pytest.mark.parametrize("kind", ["incubation", "incubation_reintegrate"])
def test_single_bond_incubation(kind, tau, r):
    # paper introduction: t_f = u_s/r + tau/2 if r < 2 u_s/tau, else sqrt(2 u_s tau/r).
    # The trapezoidal window integral is exact for a piecewise-linear u with its kink on the
    # grid (t = 0) and the window mean is quadratic/linear in t: the root is exact to round-off.
    expected = 1 / r + tau / 2 if r < 2 / tau else np.sqrt(2 * tau / r)
    assert single_bond_failure_time(kind, r, tau=tau) == pytest.approx(expected, rel=1e-11)


@pytest.mark.parametrize("D", [0.03, 0.1, 1.0])
@pytest.mark.parametrize("r", [0.3, 1.0, 4.0])
def test_single_bond_tuler_butcher(D, r):
    # eq:TBcrit0 with u = r t: int_{1/r}^{t} (r s - 1)^2 ds = (r t - 1)^3/(3 r) = D, so
    # t_f = 1/r + (3 D / r^2)^(1/3). (The paper prints u_s (3 D^2/r^2)^(1/3): dimensionally
    # wrong, D is a time.) Check the closed form by quadrature first, then the kernel.
    expected = 1 / r + (3 * D / r**2) ** (1 / 3)
    s = np.linspace(1 / r, expected, 200_001)
    damage = np.trapezoid((r * s - 1) ** 2, s)
    assert damage == pytest.approx(D, rel=1e-8)  # trapezoid error ~ (1/200000)^2
    # trapezoidal damage: error dt^2/12 * [f'(t_f) - f'(1/r)] with f = (r t - 1)^2, divided by
    # the damage rate f(t_f) gives the time error dt^2 r / (6 (3 D r)^(1/3)); allow 1.5x of it
    dt = 0.01
    got = single_bond_failure_time("tuler_butcher", r, D=D, dt=dt)
    err_model = dt**2 * r / (6 * (3 * D * r) ** (1 / 3))
    assert got == pytest.approx(expected, abs=1.5 * err_model)
    # and it converges at second order (ratio 4 per halving, allow 3.5 to 4.5)
    e1 = abs(single_bond_failure_time("tuler_butcher", r, D=D, dt=0.02) - expected)
    e2 = abs(single_bond_failure_time("tuler_butcher", r, D=D, dt=0.01) - expected)
    assert 3.5 < e1 / e2 < 4.5


def test_single_bond_bad_input():
    with pytest.raises(ValueError, match="rate"):
        single_bond_failure_time("brittle", -1.0)
    with pytest.raises(ValueError, match="tau"):
        single_bond_failure_time("incubation", 1.0)
    with pytest.raises(ValueError, match="criterion"):
        single_bond_failure_time("griffith", 1.0)


# ---------------------------------------------------------------------------------------------
# integrator
# ---------------------------------------------------------------------------------------------
def _energy(u, v, intact, free_left=True):
    du = np.diff(u)
    e = 0.5 * np.sum(v * v) + 0.5 * np.sum(du * du) + 0.5 * np.sum(intact * u * u)
    return e + 0.5 * u[-1] ** 2  # spring to the fixed wall beyond the right end


def test_energy_conserved_without_failures():
    # No load, no dashpots, no failures (amplitude 0.5 < u_s): velocity Verlet conserves a
    # shadow energy; the true energy oscillates by O(dt^2). A smooth bump, dt = 0.02: the
    # relative drift after 5000 steps stays below 1e-4 (measured ~1e-5) and drops ~4x at dt/2.
    N = 300
    x = np.arange(N)
    u0 = 0.5 * np.exp(-(((x - 150) / 12.0) ** 2))
    intact = np.ones(N)
    intact[:40] = 0
    e0 = _energy(u0, np.zeros(N), intact)
    errs = []
    for dt in (0.02, 0.01):
        r = simulate_chain(
            0.0,
            load="far_field_tension",
            tension_end="free",
            n_masses=N,
            n0=40,
            dt=dt,
            t_end=100.0,
            right_layer=0,
            initial_displacement=u0,
        )
        assert r.fail_index.size == 0
        errs.append(abs(_energy(r.u, r.v, intact) / e0 - 1))
    assert errs[0] < 1e-4
    assert errs[1] < errs[0] / 2.5


def test_static_initial_state_is_equilibrium():
    # the static solution solves the lattice equations; tip displacement F/phi, phi = 1.618...
    F = 1.0
    u = static_initial_state(300, 50, F)
    b = np.zeros(300)
    b[50:] = 1
    res = -(2 + b) * u
    res[1:] += u[:-1]
    res[:-1] += u[1:]
    res[0] += u[0] + F  # free end: one neighbour, force F
    assert np.max(np.abs(res)) < 1e-12
    assert u[50] == pytest.approx(F / ((1 + np.sqrt(5)) / 2), rel=1e-12)


def test_ring_buffer_equals_reintegration():
    # the O(1) running window sum and the re-summed window give the same failures (round-off)
    kw = dict(QUICK, criterion="incubation", tau=2.0, t_end=120.0)
    a = simulate_chain(3.0, **kw)
    b = simulate_chain(3.0, **dict(kw, criterion="incubation_reintegrate"))
    assert a.fail_index.size > 20
    np.testing.assert_array_equal(a.fail_index, b.fail_index)
    np.testing.assert_allclose(a.fail_time, b.fail_time, rtol=0, atol=1e-9)


def test_pseudo_with_unit_psi_is_brittle():
    # Psi = 1 everywhere makes the pseudo-instantaneous threshold u_s: the brittle run exactly
    kw = dict(QUICK, t_end=100.0)
    a = simulate_chain(2.0, **kw)
    b = simulate_chain(
        2.0, criterion="incubation_pseudo", tau=1.0, psi=lambda v, tau: np.ones_like(v), **kw
    )
    np.testing.assert_array_equal(a.fail_index, b.fail_index)
    np.testing.assert_allclose(a.fail_time, b.fail_time, rtol=0, atol=1e-12)


def test_failure_located_inside_step():
    # brittle openings are u_s to the interpolation accuracy (cubic Hermite: O(dt^4)), and the
    # speed hardly depends on dt: the failure time is resolved inside the step
    r1 = simulate_chain(2.0, **dict(QUICK, dt=0.02))
    r2 = simulate_chain(2.0, **dict(QUICK, dt=0.005))
    assert np.max(np.abs(r1.opening - 1)) < 1e-5
    v1, v2 = r1.observables()["speed"], r2.observables()["speed"]
    assert v1 == pytest.approx(v2, rel=1e-4)  # measured 3e-6


# ---------------------------------------------------------------------------------------------
# loads: wave amplitudes before the wave reaches the tip
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("load", "strain", "velocity"),
    [
        ("remote_point_force", 0.5, 0.5),  # F/2 each side of the load point
        ("incident_wave", 1.0, 1.0),  # strain a, velocity a (u = a (t - x))
        ("far_field_tension", 1.0, 1.0),  # free end under F, chain at rest: strain F
    ],
)
def test_load_wave_amplitude(load, strain, velocity):
    # F = 1 (or a = 1). At t = 100 the front (speed 1) is at x ~ 100 + source; sample the plateau
    # 30..60 masses behind the front. Lattice step response: oscillatory (Airy) tail behind the
    # front decays like t^(-1/3); 2e-2 absolute is its size at 30 spacings behind the front.
    N, n0 = 600, 500
    kw = dict(n_masses=N, n0=n0, dt=0.02, t_end=100.0, right_layer=30, stop_margin=10)
    if load == "far_field_tension":
        kw["tension_end"] = "free"
    if load == "remote_point_force":
        kw["load_site"] = 150
    r = simulate_chain(1.0, load=load, **kw)
    src = 150 if load == "remote_point_force" else 0
    sl = slice(src + 100 - 60, src + 100 - 30)
    eps = -np.diff(r.u)[sl]
    assert np.mean(eps) == pytest.approx(strain, abs=2e-2)
    assert np.mean(r.v[sl]) == pytest.approx(velocity, abs=2e-2)
    if load == "remote_point_force":
        # the half running left: uniform velocity 1/2 and strain -1/2 (compression)
        left = slice(150 - 60, 150 - 30)
        assert np.mean(-np.diff(r.u)[left]) == pytest.approx(-0.5, abs=2e-2)


def test_dashpot_end_absorbs():
    # point force F = 1 at mass 60, dashpot end at mass 0: after the left-running step wave has
    # been absorbed (t = 200 >> 60), the region left of the load is uniform (strain -1/2,
    # velocity 1/2) to the size of the lattice tail; a free end would have doubled the velocity
    r = simulate_chain(
        1.0,
        load="remote_point_force",
        n_masses=600,
        n0=500,
        load_site=60,
        dt=0.02,
        t_end=200.0,
        right_layer=30,
        stop_margin=10,
    )
    sl = slice(5, 50)
    assert np.mean(r.v[sl]) == pytest.approx(0.5, abs=1e-2)
    assert np.mean(-np.diff(r.u)[sl]) == pytest.approx(-0.5, abs=1e-2)


# ---------------------------------------------------------------------------------------------
# brittle runs against the independent closed form
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("F", [1.8, 2.5, 3.0])
def test_brittle_speed_point_force_reference(F):
    # physics.md point-force relation through the closed-form G/G0 computed here; 0.5%
    v = simulate_chain(F, **QUICK).observables()
    v_ref = brentq(lambda x: _point_force_reference(x) - F, 0.3, 0.97, xtol=1e-12)
    assert v["regime"] == "steady"
    assert v["speed"] == pytest.approx(v_ref, rel=5e-3)


def test_incident_wave_equals_point_force_of_twice_the_amplitude():
    # a point force F sends a step of strain F/2 towards the tip: same crack as a = F/2
    a = simulate_chain(1.25, load="incident_wave", **QUICK).observables()["speed"]
    b = simulate_chain(2.5, load="remote_point_force", **QUICK).observables()["speed"]
    assert a == pytest.approx(b, rel=1e-3)


def test_brittle_below_threshold_does_not_run_steadily():
    # F = 1.5 (point force): the relation gives v ~ 0.2 < 0.27 where the brittle steady state is
    # not admissible (a bond ahead would exceed u_s); the simulated crack arrests.
    o = simulate_chain(1.5, **dict(QUICK, t_end=600.0)).observables()
    assert o["regime"] == "arrested"


def test_observables_regimes():
    t = np.arange(40) / 0.5
    assert crack_observables(np.arange(40), t, t[-1] + 1)["regime"] == "steady"
    t2 = t.copy()
    t2[1::2] += 1.0  # alternating intervals 3, 1
    o = crack_observables(np.arange(40), t2, t2[-1] + 1)
    assert o["regime"] == "clustered"
    assert o["speed"] == pytest.approx(0.5, rel=1e-2)
    assert crack_observables(np.arange(40), t, 10 * t[-1])["regime"] == "arrested"
    ahead = np.zeros(40, bool)
    ahead[-3] = True
    assert crack_observables(np.arange(40), t, t[-1] + 1, ahead=ahead)["regime"] == "ahead"


def test_bad_input():
    with pytest.raises(ValueError, match="criterion"):
        simulate_chain(1.0, criterion="griffith")
    with pytest.raises(ValueError, match="load"):
        simulate_chain(1.0, load="gravity")
    with pytest.raises(ValueError, match="tau"):
        simulate_chain(1.0, criterion="incubation")
    with pytest.raises(ValueError, match="dt"):
        simulate_chain(1.0, dt=0.5)
    with pytest.raises(ValueError, match="force"):
        simulate_chain(float("nan"))


# ---------------------------------------------------------------------------------------------
# acceptance: the simulation against the atlas
# ---------------------------------------------------------------------------------------------
atlas = pytest.importorskip("atlas")
if not all(hasattr(atlas, n) for n in ("profile", "force_ratio", "energy_ratio")):
    pytest.skip("atlas core not available", allow_module_level=True)


@pytest.mark.parametrize("v", [0.3, 0.5])
def test_prescribed_tip_profile(v):
    # bond i fails at t_i = n0 + (i - n0)/v under an incident step wave; late in the run the
    # displacements, normalised by the opening at the last failure, are the Wiener-Hopf profile
    # w(eta), eta = i - n0 - v (t - n0). Measured max error over |eta| <= 30: 3.7e-4 (v = 0.5)
    # and 1.2e-4 (v = 0.3) at dt = 0.01 (dt = 0.02: 9e-4, Verlet phase error of the waves
    # trailing behind); tolerance 1e-3.
    eta, w_sim, _ = prescribed_tip_profile(v, n_masses=800, n0=50, half_width=30.0)
    np.testing.assert_allclose(w_sim, atlas.profile(v, eta), rtol=0, atol=1e-3)


BRITTLE_FORCES = {
    "remote_point_force": [1.7, 2.0, 2.5, 3.0, 3.5],
    "incident_wave": [0.85, 1.0, 1.25, 1.5, 1.75],
}


def _ratio(criterion, p, v):
    """u_s/u0 of the atlas: 1, Psi (eq:itchain) or Lambda (eq:tbcr)."""
    if criterion == "brittle":
        return 1.0
    if criterion.startswith("incubation"):
        return float(np.squeeze(atlas.psi(v, p)))
    return float(np.squeeze(atlas.lambda_(v, p)))


def _atlas_force(criterion, p, load, v):
    return float(np.squeeze(atlas.force_ratio(v, load))) / _ratio(criterion, p, v)


def _admissible(criterion, p, v):
    if criterion == "brittle":
        return bool(np.squeeze(atlas.brittle_admissible(v)))
    if criterion.startswith("incubation"):
        return bool(np.squeeze(atlas.incubation_admissible(v, p)))
    return bool(np.squeeze(atlas.tuler_butcher_admissible(v, p)))


def _predicted_speed(criterion, p, load, F, v_start):
    """Root of atlas force(v) = F next to v_start (secant iterations on the exact atlas).

    Cheaper than the grid search of atlas.simulation.steady_state.admissible_speeds (a few
    atlas evaluations instead of a curve); the root is accepted only on the admissible, rising
    branch (dF/dv > 0).
    """
    v0, v1 = v_start, v_start * (1 + 1e-3)
    f0, f1 = _atlas_force(criterion, p, load, v0) - F, _atlas_force(criterion, p, load, v1) - F
    for _ in range(6):
        if f1 == f0:
            break
        v0, v1, f0 = v1, v1 - f1 * (v1 - v0) / (f1 - f0), f1
        f1 = _atlas_force(criterion, p, load, v1) - F
        if abs(v1 - v0) < 1e-10:
            break
    assert f1 == pytest.approx(0.0, abs=1e-8)
    h = 1e-5
    slope = _atlas_force(criterion, p, load, v1 + h) - _atlas_force(criterion, p, load, v1 - h)
    assert slope > 0  # rising branch
    assert _admissible(criterion, p, v1), (criterion, p, load, F, v1)
    return v1


@pytest.mark.parametrize("load", list(BRITTLE_FORCES))
def test_brittle_speed_matches_atlas_force_relation(load):
    # acceptance: steady speeds within 0.5% of the atlas relation of the same load
    # case (measured: < 1.3e-4 at N = 400; errors shrink with N, see module docstring)
    for F in BRITTLE_FORCES[load]:
        o = simulate_chain(F, load=load, **QUICK).observables()
        assert o["regime"] == "steady", (F, o)
        vp = _predicted_speed("brittle", None, load, F, o["speed"])
        assert o["speed"] == pytest.approx(vp, rel=5e-3), (F, o["speed"], vp)


def test_paper_eq_fove0_is_sqrt2_too_large():
    # eq:fove0 (atlas load "paper_eq5") against the simulated point-force runs: it asks for
    # sqrt(2) times the force that actually drives the crack at the measured speed (the
    # physics.md point-force relation); measured ratio 1.41421 +- 2e-4 at F = 2, 3.
    for F in (2.0, 3.0):
        v = simulate_chain(F, **QUICK).observables()["speed"]
        paper = float(np.squeeze(atlas.force_ratio(v, load="paper_eq5")))
        point = float(np.squeeze(atlas.force_ratio(v, load="remote_point_force")))
        assert point == pytest.approx(F, rel=2e-3)
        assert paper / F == pytest.approx(np.sqrt(2), rel=2e-3)


def test_far_field_strain_gives_tension_relation():
    # far_field_tension: F = k B. Measure the strain B behind the tip in a point-force run (mean
    # over 100 masses between the load point and the tip, which averages out the trailing
    # lattice waves) and compare B/u0 with atlas.force_ratio(v, "far_field_tension"); also
    # F = k B (1 + v). Tolerance 1% (residual trailing-wave ripple in the average, measured
    # ~1e-3).
    F = 2.5
    r = simulate_chain(
        F,
        n_masses=900,
        n0=400,
        load_site=100,
        dt=0.02,
        left_layer=30,
        right_layer=30,
        stop_margin=40,
        t_end=1100.0,
    )
    v = r.observables()["speed"]
    tip = int(np.flatnonzero(r.intact)[0])
    sl = slice(max(tip - 200, 110), tip - 100)
    B = float(np.mean(-np.diff(r.u)[sl]))
    assert B * (1 + v) == pytest.approx(F, rel=1e-2)
    ff = float(np.squeeze(atlas.force_ratio(v, load="far_field_tension")))
    assert B == pytest.approx(ff, rel=1e-2)


def test_verify_quick_dataset(tmp_path):
    from pipelines.verify import QUICK_CONFIG, run_verify, write_dataset

    ds = run_verify(QUICK_CONFIG, executor={"serial": True})
    assert ds.sizes["run"] == 9
    for name, var in ds.variables.items():
        assert "long_name" in var.attrs, name
        if var.dtype.kind == "f":
            assert var.attrs["units"] in ("1", "s", "s-1"), name
    assert ds.attrs["Conventions"] == "CF-1.11" and ds.attrs["atlas_stage"] == "simulation"
    assert set(ds.criterion.values) == {
        "brittle",
        "incubation",
        "incubation_pseudo",
        "tuler_butcher",
        "generalised_tuler_butcher",
        "structural_temporal",
    }
    assert ds.attrs["numerics_sim_n_masses"] == 400 and "atlas_config" in ds.attrs
    # the stored curves are the atlas relation: at the predicted speed the curve interpolates
    # to the applied force (curve step 0.025, curvature error < 2%)
    for j in range(ds.sizes["run"]):
        vp = float(ds.predicted_speed[j])
        if not np.isfinite(vp):
            continue
        crit = str(ds.criterion.values[j])
        fam = "incubation" if crit == "incubation_pseudo" else crit
        k = [
            i
            for i in range(ds.sizes["curve"])
            if ds.curve_criterion.values[i] == fam
            and ds.curve_load.values[i] == ds["load"].values[j]
            and ds.curve_parameters.values[i] == ds.parameters.values[j]
        ][0]
        f_int = np.interp(vp, ds.curve_v.values, ds.curve_force.values[k])
        assert f_int == pytest.approx(float(ds.force[j]), rel=2e-2)
        # every stored steady speed is a root of the curve at that force (same 2 %)
        n = int(np.sum(np.isfinite(ds.steady_speed.values[j])))
        for r in ds.steady_speed.values[j][:n]:
            f_r = np.interp(r, ds.curve_v.values, ds.curve_force.values[k])
            assert f_r == pytest.approx(float(ds.force[j]), rel=2e-2)
    # F = 1.5 point force from rest: arrested although the atlas predicts 0.3232 (trapping)
    r0 = ds.isel(run=0)
    assert str(r0.regime.values) == "arrested"
    assert float(r0.predicted_speed) == pytest.approx(0.3232, abs=1e-3)
    steady = ds.regime.values == "steady"
    assert steady.sum() == 8
    # all steady runs, the two new criteria included, within 0.5 % of the atlas (measured
    # < 5e-4 at N = 400)
    rel = np.abs(ds.speed.values[steady] / ds.predicted_speed.values[steady] - 1)
    assert np.all(rel < 5e-3)
    out = write_dataset(ds, tmp_path / "simulation.nc")
    import xarray as xr

    back = xr.open_dataset(out)
    np.testing.assert_array_equal(back.speed.values, ds.speed.values)
    np.testing.assert_array_equal(back.curve_admissible.values, ds.curve_admissible.values)
    assert not list(tmp_path.glob("*.tmp")) and not list(tmp_path.glob(".*.tmp"))
    # the same runs on 2 processes: identical data (machine-dependent timing aside)
    par = run_verify(QUICK_CONFIG, executor={"processes": 2})
    for name in ds.data_vars:
        if name in ("wall_time", "mass_steps_per_s"):
            continue
        a, b = ds[name].values, par[name].values
        if a.dtype.kind == "f":
            np.testing.assert_array_equal(a, b, err_msg=name)
        else:
            assert list(a.ravel()) == list(b.ravel()), name


# ---------------------------------------------------------------------------------------------
# acceptance: incubation time and Tuler-Butcher against the atlas criteria
# ---------------------------------------------------------------------------------------------
# Point forces F/(k u_s); the incident_wave amplitudes are a = F/2 (same crack, see
# test_incident_wave_equals_point_force_of_twice_the_amplitude). Speeds 0.26 .. 0.70.
# N = 400 (QUICK) is accurate enough: measured against the atlas while writing these tests,
# |v_sim/v_atlas - 1| < 3.5e-5 for all of them at v <= 0.65 and 3e-4 at v = 0.70 (IT, tau = 1,
# F = 4), so the 0.5% tolerance has a margin > 15; N = 250 is not (-3e-3 at v = 0.76: the
# crack is still accelerating when the fit window starts).
CRITERION_FORCES = {
    ("incubation", 1.0): [1.8, 2.0, 2.5, 3.0, 4.0],
    ("incubation", 5.0): [2.5, 3.0, 4.0, 5.0, 6.0],
    ("tuler_butcher", 0.1): [1.9, 2.2, 2.5, 3.0, 4.0],
}


def _kw(criterion, p):
    return {"tau": p} if criterion.startswith("incubation") else {"D": p}


@pytest.mark.parametrize("load", ["remote_point_force", "incident_wave"])
@pytest.mark.parametrize(("criterion", "p"), list(CRITERION_FORCES))
def test_criterion_speed_matches_atlas_force_relation(criterion, p, load):
    # F/(k u_s) = Phi_load(v)/Psi(v, tau) (eq:itforce) and Phi_load/Lambda(v, D)
    # (eq:TBforce); simulated steady speed within 0.5% of the admissible root
    scale = 0.5 if load == "incident_wave" else 1.0
    for F in CRITERION_FORCES[(criterion, p)]:
        o = simulate_chain(F * scale, criterion=criterion, load=load, **_kw(criterion, p), **QUICK)
        o = o.observables()
        assert o["regime"] == "steady", (F, o)
        vp = _predicted_speed(criterion, p, load, F * scale, o["speed"])
        assert o["speed"] == pytest.approx(vp, rel=5e-3), (F, o["speed"], vp)


@pytest.fixture(scope="module")
def psi_tables():
    from atlas.simulation import psi_table

    return {tau: psi_table(atlas.psi, tau) for tau in (1.0, 5.0)}


@pytest.mark.parametrize(("tau", "F"), [(1.0, 2.0), (1.0, 3.0), (5.0, 5.0)])
def test_pseudo_scheme_speed_equals_integral_scheme(psi_tables, tau, F):
    # paper, section "Incubation time criterion": the pseudo-instantaneous threshold
    # u_s/Psi(v~, tau) gives the same steady states as the integral criterion. With v~ over the
    # last two intervals (pseudo_span = 2) it does to < 1e-5 (measured); 0.5% is the claim.
    ref = simulate_chain(F, criterion="incubation", tau=tau, **QUICK).observables()
    o = simulate_chain(
        F, criterion="incubation_pseudo", tau=tau, psi=psi_tables[tau], pseudo_span=2, **QUICK
    ).observables()
    assert ref["regime"] == o["regime"] == "steady"
    assert o["speed"] == pytest.approx(ref["speed"], rel=5e-3)


def test_pseudo_scheme_last_two_failures(psi_tables):
    # the paper's literal estimate (v~ from the last two failures, pseudo_span = 1): steady and
    # equal to the integral scheme at tau = 1, but period-2 unstable at tau = 5 (alternating
    # intervals 2.69/1.46 at F = 5: interval CV ~ 0.3, measured) -> regime "clustered"
    o1 = simulate_chain(2.0, criterion="incubation_pseudo", tau=1.0, psi=psi_tables[1.0], **QUICK)
    ref = simulate_chain(2.0, criterion="incubation", tau=1.0, **QUICK)
    assert o1.observables()["speed"] == pytest.approx(ref.observables()["speed"], rel=5e-3)
    o5 = simulate_chain(5.0, criterion="incubation_pseudo", tau=5.0, psi=psi_tables[5.0], **QUICK)
    obs = o5.observables()
    assert obs["regime"] == "clustered"
    d = np.diff(o5.fail_time)[-20:]
    assert np.all(np.abs(np.diff(d)) > 0.5)  # successive intervals alternate long/short


def test_incubation_trapped_from_rest():
    # tau = 1, point force 1.5: the atlas root v = 0.268 is IT-admissible (the IT admissible
    # range starts near 0.25), but the run from rest arrests, like the brittle F = 1.5 run:
    # static lattice trapping (v -> 0 force 1.618 > 1.5) stops the crack before it runs.
    from atlas.simulation.steady_state import admissible_speeds, force_curve

    v = np.arange(0.1, 0.9701, 0.01)
    params = {"tau": 1.0}
    curve = force_curve("incubation", params, "remote_point_force", v)[0]
    roots = admissible_speeds(1.5, "incubation", params, "remote_point_force", v, curve)
    vp = [r for r, ok in roots if ok][0]  # the highest admissible root
    assert vp == pytest.approx(0.2684, abs=1e-3)
    o = simulate_chain(1.5, criterion="incubation", tau=1.0, **dict(QUICK, t_end=600.0))
    assert o.observables()["regime"] == "arrested"


def test_brittle_f15_steady_state_exists_but_not_reached_from_rest():
    # point force 1.5 (= incident wave a = 0.75): the atlas steady speed 0.3232 is brittle-
    # admissible, yet from rest the crack arrests (test_brittle_below_threshold...): from rest
    # it must first overcome static lattice trapping, F > (1 + sqrt5)/2 = 1.618 (the v -> 0
    # limit of the point-force relation). Started from the Wiener-Hopf steady state it keeps
    # running at the predicted speed (measured rel. error 5.6e-6 over 430 failures, N = 600).
    from atlas.simulation import steady_initial_state

    vp = _predicted_speed("brittle", None, "incident_wave", 0.75, 0.323)
    assert vp == pytest.approx(0.3232, abs=1e-4)
    N, n0 = 400, 100
    u0 = 0.75 / float(np.squeeze(atlas.force_ratio(vp, "incident_wave")))
    assert u0 == pytest.approx(1.0, rel=1e-9)  # brittle: u0 = u_s
    u, vel = steady_initial_state(vp, N, n0, u0)
    kw = dict(QUICK, n0=n0, left_layer=40, initial_displacement=u, initial_velocity=vel)
    o = simulate_chain(0.75, load="incident_wave", **kw).observables()
    assert o["regime"] == "steady"
    assert o["speed"] == pytest.approx(vp, rel=1e-3)
    rest = simulate_chain(1.5, **dict(QUICK, t_end=600.0)).observables()  # point force 1.5
    assert rest["regime"] == "arrested"
    # ... but the same steady state IS reached from rest under the incident step wave a = 0.75
    # (measured 0.323205, 180 failures by t = 600): which start reaches it depends on the
    # loading history (the point-force wave arrives after a 2:1 split and a free-flight of the
    # load site), not only on the static trapping bound: a history-dependent (bistable) regime
    iw = simulate_chain(0.75, load="incident_wave", **dict(QUICK, t_end=600.0)).observables()
    assert iw["regime"] == "steady"
    assert iw["speed"] == pytest.approx(vp, rel=1e-3)


@pytest.mark.parametrize("F", [1.25, 1.4])
def test_far_field_tension_from_steady_state(F):
    # far_field_tension: F/(k u0) = sqrt[(G/G0)/(1 - v^2)]. Start from the steady state at the
    # predicted speed, free end under F, Kelvin-Voigt layer (acts on relative motion only, so
    # the uniformly moving far field is untouched): the speed stays at the prediction within
    # 0.5% (measured 4e-6 at F = 1.25, 5e-5 at F = 1.4, N = 500).
    from atlas.simulation import steady_initial_state

    v_guess = {1.25: 0.5057, 1.4: 0.6184}[F]
    vp = _predicted_speed("brittle", None, "far_field_tension", F, v_guess)
    N, n0 = 400, 100
    u, vel = steady_initial_state(vp, N, n0, 1.0)
    kw = dict(QUICK, n0=n0, left_layer=40, initial_displacement=u, initial_velocity=vel)
    r = simulate_chain(F, load="far_field_tension", tension_end="free", **kw)
    o = r.observables()
    assert o["regime"] == "steady"
    assert o["speed"] == pytest.approx(vp, rel=5e-3)

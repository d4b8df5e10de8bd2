"""Criterion kernels, the kernel protocol, the chain model (gamma, beta) and bad input.

Units: k = M = 1, spacing 1, v_c = 1, u_s = 1.
"""

from __future__ import annotations

import numpy as np
import pytest

from atlas.criteria._compiled import brittle as compiled_brittle
from atlas.criteria.brittle import Brittle, BrittleKernel, BrittleState
from atlas.lattices.chain import chain
from atlas.simulation import (
    kernel_for,
    simulate_chain,
    single_bond_failure_time,
)

QUICK = dict(n_masses=400, n0=40, dt=0.02, left_layer=15, right_layer=30, stop_margin=40)


# ---------------------------------------------------------------------------------------------
# single bond: generalised Tuler-Butcher against its closed form
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("p", [1.0, 1.5, 3.0])
@pytest.mark.parametrize("r", [0.3, 4.0])
def test_single_bond_generalised_tuler_butcher(p, r):
    # u = r t: int_{1/r}^{t} (r s - 1)^p ds = (r t - 1)^(p+1)/(r (p+1)) = D, so
    # t_f = 1/r + ((p + 1) D / r^p)^(1/(p+1)). The trapezoidal damage is second order in dt:
    # the error at dt = 0.01 is below 1e-4 here (measured <= 1.4e-5) and at most a quarter of
    # the dt = 0.02 error plus round-off (the trapezoid error constant, 4 +- 0.5 per halving,
    # where the error is not already at round-off).
    D = 0.1
    expected = 1 / r + ((p + 1) * D / r**p) ** (1 / (p + 1))
    e1 = single_bond_failure_time("generalised_tuler_butcher", r, D=D, p=p, dt=0.02) - expected
    e2 = single_bond_failure_time("generalised_tuler_butcher", r, D=D, p=p, dt=0.01) - expected
    assert abs(e2) < 1e-4
    if abs(e2) > 1e-12:
        assert 3.5 < e1 / e2 < 4.5


def test_generalised_tb_at_p2_is_tuler_butcher():
    a = simulate_chain(3.0, criterion="tuler_butcher", D=0.1, t_end=300.0, **QUICK)
    b = simulate_chain(
        3.0, criterion="generalised_tuler_butcher", D=0.1, p=2.0, t_end=300.0, **QUICK
    )
    np.testing.assert_array_equal(a.fail_index, b.fail_index)
    np.testing.assert_array_equal(a.fail_time, b.fail_time)  # same operations at p = 2


def test_structural_temporal_small_d_is_incubation():
    # d -> 0: the mean over d ahead is the bond's own opening. The steady-state double mean
    # tends to Psi (eq:itchain) at first order in d: at d = 1e-6 within 2e-6 relative
    # (measured 4e-7 and 5e-7 at v = 0.3, 0.5). The simulated speed differs from IT's likewise,
    # ~ (d/2)/(v tau) = 5e-3 at d = 0.01, tau = 2 (measured 4.1e-3): tolerance 1e-2.
    import atlas

    for v in (0.3, 0.5):
        st = float(np.squeeze(atlas.psi_structural(v, 1.0, 1e-6)))
        assert st == pytest.approx(float(np.squeeze(atlas.psi(v, 1.0))), rel=2e-6)
    kw = dict(QUICK, t_end=800.0, engine="numba")
    a = simulate_chain(3.0, criterion="incubation", tau=2.0, **kw).observables()
    b = simulate_chain(3.0, criterion="structural_temporal", tau=2.0, d=0.01, **kw).observables()
    assert a["regime"] == b["regime"] == "steady"
    assert b["speed"] == pytest.approx(a["speed"], rel=1e-2)
    assert b["speed"] < a["speed"]  # the mean over d ahead is lower than the tip opening


# ---------------------------------------------------------------------------------------------
# the kernel protocol: a criterion's kernel() hook is the simulator's only way to it
# ---------------------------------------------------------------------------------------------
class _HalfStrength(BrittleState):
    """Brittle at u = 1/2 u_s (a user's kernel state: NumPy only)."""

    def __init__(self, n, u_init, dt):
        self.threshold = 0.5


class _SoftBrittle(Brittle):
    name = "soft_brittle"

    def kernel(self, **params):
        return type(
            "Spec",
            (),
            {
                "name": "soft_brittle",
                "params": {},
                "step_multiple": None,
                "build": staticmethod(_HalfStrength),
            },
        )()


def test_the_criterion_kernel_hook_decides():
    assert isinstance(kernel_for("brittle"), BrittleKernel)
    own = kernel_for(_SoftBrittle())
    assert own.name == "soft_brittle"
    # openings at failure are u_s/2 (Hermite root of a linear-in-time g: round-off)
    r = simulate_chain(1.5, criterion=_SoftBrittle(), engine="auto", t_end=200.0, **QUICK)
    assert r.settings["engine"] == "numpy" and r.fail_index.size > 20
    np.testing.assert_allclose(r.opening, 0.5, atol=1e-5)
    with pytest.raises(ValueError, match="no compiled kernel"):
        simulate_chain(1.5, criterion=_SoftBrittle(), engine="numba", t_end=50.0, **QUICK)

    # a criterion without a kernel is refused by name
    class _NoKernel(Brittle):
        name = "no_kernel"

        def kernel(self, **params):
            return None

    with pytest.raises(ValueError, match="no_kernel.*no simulator kernel"):
        kernel_for(_NoKernel())


# ---------------------------------------------------------------------------------------------
# the chain model: next-nearest neighbours gamma, substrate beta
# ---------------------------------------------------------------------------------------------
def _energy(u, v, intact, gamma, beta):
    du = np.diff(u)
    d2 = u[2:] - u[:-2]
    e = 0.5 * np.sum(v * v) + 0.5 * np.sum(du * du) + 0.5 * gamma * np.sum(d2 * d2)
    e += 0.5 * beta * np.sum(intact * u * u)
    # springs to the fixed wall beyond the right end (u_N = u_{N+1} = 0)
    return e + 0.5 * u[-1] ** 2 + 0.5 * gamma * (u[-1] ** 2 + u[-2] ** 2)


@pytest.mark.parametrize(("gamma", "beta"), [(0.0, 1.0), (0.3, 0.5)])
def test_energy_conserved_with_gamma_beta(gamma, beta):
    # no load, no dashpots, no failures: the equations of motion derive from _energy, so
    # velocity Verlet keeps it to O(dt^2) (relative drift < 1e-4 at dt = 0.02, measured < 2e-5)
    # in both engines. An error in a gamma or beta term shows up as an O(1) drift.
    N = 300
    x = np.arange(N)
    u0 = 0.5 * np.exp(-(((x - 150) / 12.0) ** 2))
    intact = np.ones(N)
    intact[:40] = 0
    e0 = _energy(u0, np.zeros(N), intact, gamma, beta)
    for engine in ("numpy", "numba"):
        r = simulate_chain(
            0.0,
            load="far_field_tension",
            tension_end="free",
            n_masses=N,
            n0=40,
            dt=0.02,
            t_end=100.0,
            right_layer=0,
            initial_displacement=u0,
            lattice=chain(gamma, beta),
            engine=engine,
        )
        assert r.fail_index.size == 0
        assert abs(_energy(r.u, r.v, intact, gamma, beta) / e0 - 1) < 1e-4


def test_next_nearest_neighbours_speed_up_the_load_wave():
    # long-wave speed c = sqrt(1 + 4 gamma): the incident step front reaches mass x at x/c.
    # gamma = 0.75 doubles c; the displacement at mass 150 at t = 100 is 0 for gamma = 0 (front
    # at 100) and a (c t - x) = 200 - 150 = 50 for c = 2 (strain a = 1): 10 % for the
    # lattice tail near the front.
    kw = dict(
        load="incident_wave",
        n_masses=600,
        n0=500,
        dt=0.02,
        t_end=100.0,
        right_layer=30,
        stop_margin=10,
    )
    slow = simulate_chain(1.0, **kw)
    fast = simulate_chain(1.0, lattice=chain(0.75, 1.0), **kw)
    assert abs(slow.u[150]) < 1e-3
    assert fast.u[150] == pytest.approx(50.0, rel=0.1)


# ---------------------------------------------------------------------------------------------
# bad input: ValueError naming the parameter
# ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kw", "name"),
    [
        (dict(dt=0.0), "dt"),
        (dict(dt=0.2), "dt"),
        (dict(force=-1.0), "force"),
        (dict(criterion="incubation", tau=0.0), "tau"),
        (dict(criterion="tuler_butcher", D=-1.0), "D"),
        (dict(criterion="generalised_tuler_butcher", D=0.1, p=0.5), "p"),
        (dict(criterion="structural_temporal", tau=1.0, d=-1.0), "d"),
        (dict(criterion="griffith"), "criterion"),
        (dict(load="gravity"), "load"),
        (dict(n_masses=120, n0=40, right_layer=40, stop_margin=40), "n_masses"),
        (dict(max_failures=10**6), "max_failures"),
        (dict(gamma=0.1), "gamma"),  # the lattice's parameters go with it: lattice=chain(...)
        (dict(lattice="chain"), "lattice"),
        (dict(engine="gpu"), "engine"),
    ],
)
def test_bad_input_names_the_parameter(kw, name):
    kw = dict(kw)
    force = kw.pop("force", 1.0)
    with pytest.raises(ValueError, match=name):
        simulate_chain(force, **kw)


def test_running_window_sum_is_the_window_rounded_once():
    # the re-integrating IT kernel's window sum, a compensated pair advanced by the newest
    # sample and the one leaving the window, equals the exact sum of the window's samples
    # rounded once (math.fsum) at every step of a long history with a large offset (|S| ~ 51
    # in a window of 51 samples; 30,000 steps, so a plain running sum drifts by many ulp);
    # asserted to one ulp, measured 0 ulp. The plain running sum is checked to drift: the
    # test could not pass on an uncompensated sum
    import math

    from atlas.criteria.incubation_reintegrate import window_add, window_pair

    rng = np.random.default_rng(3)
    m, steps = 50, 30_000
    s = 1.0 + 1e-3 * rng.standard_normal(steps + m + 1)
    ring = np.empty((m + 1, 1))  # the ring's layout: row (-q) mod (m + 1) holds s[m - q]
    for q in range(m + 1):
        ring[(-q) % (m + 1), 0] = s[m - q]
    hi, lo = window_pair(ring)
    hi, lo = float(hi[0]), float(lo[0])
    assert hi == math.fsum(s[: m + 1])
    plain = math.fsum(s[: m + 1])
    worst = plain_worst = 0.0
    for j in range(m + 1, steps + m + 1):
        hi, lo = window_add(hi, lo, s[j], s[j - m - 1])
        plain = plain + s[j] - s[j - m - 1]
        if j % 97 == 0:
            exact = math.fsum(s[j - m : j + 1])
            worst = max(worst, abs(hi - exact) / math.ulp(exact))
            plain_worst = max(plain_worst, abs(plain - exact) / math.ulp(exact))
    assert worst <= 1.0
    assert plain_worst > 10.0


def test_compiled_reintegrating_trial_is_the_numpy_state_bit_for_bit():
    """The compiled re-integrating IT trial and commit against the NumPy state, step by step
    on a random history: g on the window [lo, hi) and the window sums on [lo, top), the
    moving bonds beyond the window (hi < top) included, the same bits; the flag is 0 exactly
    when some g >= 0 on [lo, hi)."""
    from numba import njit

    from atlas.criteria._compiled import incubation_reintegrate as compiled
    from atlas.criteria.incubation_reintegrate import ReintegrateState, window_pair

    @njit
    def step(cs, lo, hi, top, u):
        hit, g = compiled.trial(cs, lo, hi, top, u)
        return hit, g.copy(), compiled.commit(cs, lo, hi, top, u)

    n, dt, tau = 40, 0.1, 0.7  # m = 7
    rng = np.random.default_rng(5)
    u0 = np.zeros(n)
    u0[:30] = 0.2 * rng.random(30)
    ref = ReintegrateState(n, u0, dt, tau)
    cs = compiled.state(ref.buf.copy(), *window_pair(ref.buf), ref.g.copy(), ref.m)
    hits = 0
    for k in range(200):
        lo, top = 3 + k // 50, 30
        hi = lo + 20  # < top: the sums of [hi, top) advance without g
        u = np.zeros(n)
        u[:top] = 0.9 + 0.3 * rng.standard_normal(top)  # about a third of g >= 0
        g_ref = ref.trial(u, None, lo, hi).copy()
        hit, g, cs = step(cs, lo, hi, top, u)
        np.testing.assert_array_equal(g[lo:hi], g_ref)
        assert hit == (0.0 if np.any(g_ref >= 0) else -1.0)
        hits += hit == 0.0
        ref.commit(u, None, lo, hi)  # the trial's sums are the committed ones now
        np.testing.assert_array_equal(cs.Sh[lo:top], ref.Sh[lo:top])
        np.testing.assert_array_equal(cs.Sl[lo:top], ref.Sl[lo:top])
    assert 0 < hits < 200  # both branches of the flag were taken


def test_compiled_brittle_trial_flags_and_writes_g_only_on_a_crossing():
    """The compiled brittle trial: flag -1 and g untouched when every u < threshold on
    [lo, hi); flag 0 and g = u - threshold exactly on [lo, hi) (nowhere else) when some
    u >= threshold, u = threshold itself included (g = 0 fails, as in the NumPy state)."""
    Compiled, trial = compiled_brittle.BrittleState, compiled_brittle.trial
    u = np.linspace(0.0, 0.9, 12)
    cs = Compiled(1.0, np.full(12, 7.0))
    hit, g = trial(cs, 2, 10, 12, u)
    assert hit == -1.0 and np.all(g == 7.0)
    u[9] = 1.0  # exactly at the threshold
    hit, g = trial(cs, 2, 10, 12, u)
    assert hit == 0.0
    np.testing.assert_array_equal(g[2:10], u[2:10] - 1.0)
    assert np.all(g[:2] == 7.0) and np.all(g[10:] == 7.0)
    u[9] = 1.0 + 1e-12
    assert trial(cs, 2, 9, 12, u)[0] == -1.0  # the crossing bond outside the window


def test_structural_temporal_ring_widens_keeping_every_value():
    # the compiled ST ring holds the first width[0] bonds of each row; widening it (the active
    # extent passed the width) must keep every stored C, D of every row bit for bit and give
    # the bonds beyond the old width C = D = 0 (they have never moved)
    from atlas.criteria._compiled import structural_temporal as compiled_st

    n, rows = 1500, 37
    cs = compiled_st.state(n, np.zeros(n), 0.01, 5, 0.05, 0.02, 2, rows, grace=1.5, v_floor=0.05)
    w0 = int(cs.width[0])
    assert w0 == compiled_st.ring_width(n, 0) < n
    rng = np.random.default_rng(3)
    C0, D0 = rng.standard_normal((rows, w0)), rng.standard_normal((rows, w0))
    cs.C[: rows * w0] = C0.ravel()
    cs.D[: rows * w0] = D0.ravel()
    cs.C[rows * w0 :] = np.nan  # stale memory beyond the ring's head must not leak in
    cs.D[rows * w0 :] = np.nan
    compiled_st.widen(cs, w0 + 1)
    w1 = int(cs.width[0])
    assert w1 == compiled_st.ring_width(n, w0 + 1) and w0 < w1 <= n
    C1 = cs.C[: rows * w1].reshape(rows, w1)
    D1 = cs.D[: rows * w1].reshape(rows, w1)
    np.testing.assert_array_equal(C1[:, :w0], C0)
    np.testing.assert_array_equal(D1[:, :w0], D0)
    assert not np.any(C1[:, w0:]) and not np.any(D1[:, w0:])

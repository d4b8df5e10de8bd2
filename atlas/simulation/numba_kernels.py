"""The compiled engine: the NumPy reference algorithm (``stepper.run_numpy``), operation for
operation, as one numba function (``cache=True``: compiled once per machine, then loaded).

What is compiled: the velocity-Verlet step (one fused pass for the kick and drift, one for the
forces and the second kick; the branch-free bulk of the chain is a tight loop), the failure-event
location (scan + bisection of the cubic Hermite interpolant, ``events.first_root`` in scalar
form), the replay of a step as sub-steps ending at the failures, and the criterion kernels of the
built-in families (``kernels.FAMILY_CODES``): brittle, incubation ring buffer and its
re-integrating reference, Tuler-Butcher with any exponent p >= 1, structural-temporal, and the
pseudo-instantaneous IT scheme. Failure times agree with the NumPy engine to round-off
(tests/simulation/test_simulation_engines.py states the measured differences per criterion).

Not compiled (the NumPy engine runs them): the prescribed-tip mode and snapshots.
Units: as in ``atlas.simulation`` (u_s = 1, spacing 1, v_c = 1).
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from atlas.criteria import compiled as protocol
from atlas.criteria.compiled import hermite_scalar as _hermite
from atlas.simulation.events import N_BISECT, N_SCAN
from atlas.simulation.model import ChainModel
from atlas.simulation.settings import SimulationSettings
from atlas.simulation.stepper import finish_result, initial_state, step_for_kernel
from atlas.simulation.stopping import ARREST_EVERY, STOP_REASONS, arrested, settled, stop_parameters

_settled = njit(cache=True)(settled)  # the NumPy engine's own source, compiled
_arrested = njit(cache=True)(arrested)

__all__ = ["compile_all", "run_numba"]

# Flush to zero: |u|, |v|, |a| below TINY (in u_s, u_s v_c, ...) are set to 0 in the band of
# FLUSH_BAND masses below the active extent after every step (and on the whole active part
# every FLUSH_EVERY steps). The precursor ahead of the physical wave front decays by orders of
# magnitude per mass, so some masses there always hold subnormal numbers (< 2.2e-308), and
# subnormal arithmetic costs ~100 cycles per operation: measured 7 us of a 9 us step at N = 2000
# (engine at 1/6 of the bare Verlet loop). A value below 1e-200 changes no bit of any value of
# order 1e-184 or more, so the failure times (O(1) openings) are those of the NumPy reference
# bit for bit (tests/simulation/test_simulation_engines.py); the final states agree to ~1e-200.
TINY = 1e-200
FLUSH_BAND = 64
FLUSH_EVERY = 1024


@njit(cache=True)
def _first_root(g0, d0, g1, d1):
    if not g0 < 0:
        return 0.0
    first = N_SCAN
    for k in range(N_SCAN + 1):
        th = k * (1.0 / N_SCAN)
        val = _hermite(th, g0, d0, g1, d1)
        if k == N_SCAN:
            val = max(val, 0.0)
        if val >= 0:
            first = k
            break
    lo = max(first - 1, 0) * (1.0 / N_SCAN)
    hi = first * (1.0 / N_SCAN)
    for _ in range(N_BISECT):
        mid = 0.5 * (lo + hi)
        if _hermite(mid, g0, d0, g1, d1) >= 0:
            hi = mid
        else:
            lo = mid
    return hi


@njit(cache=True)
def _edge_force(u, diag, gamma, i):
    N = u.size
    f = diag[i] * u[i]
    if i > 0:
        f += u[i - 1]
    if i < N - 1:
        f += u[i + 1]
    if gamma != 0.0:
        if i > 1:
            f += gamma * u[i - 2]
        if i < N - 2:
            f += gamma * u[i + 2]
    return f


@njit(cache=True)
def _substep(us, vs, as_, u, v, a, diag, gamma, site, fload, kv, fk, g_idx, g_c, h, C):
    """Velocity Verlet of length h from the state (us, vs, as_) into (u, v, a) (the same
    arrays for an in-place step): model.ChainModel.substep, the same operations in the same
    order for every mass. Writing the step into the other of two buffers keeps the state at
    the step's start without copying it (a copy per step halved the throughput here).

    Active extent C: every mass i >= C is exactly at rest (u = v = a = 0) in both buffers; the
    step computes masses [0, C') only, C' = C grown by the stencil's reach where the masses
    just below C move. Masses ahead of the precursor get exactly zero in the reference too
    (0 * diag + 0 + 0), so the result is bit for bit the full step's. Returns C'.

    One loop per operation with two or three arrays each: LLVM vectorises these (with run-time
    alias checks); fusing the kick-drift and the force-kick loops ran 1.4x slower (measured:
    2.7 against 2.0 us per step at N = 2000), the many-array loop did not vectorise."""
    N = u.size
    reach = 1 if gamma == 0.0 else 2
    for k in range(1, reach + 1):
        j = C - k
        if j >= 0 and (us[j] != 0.0 or vs[j] != 0.0 or as_[j] != 0.0):
            C = min(N, j + 1 + reach)
            break
    hh = 0.5 * h
    for i in range(C):
        v[i] = vs[i] + as_[i] * hh
    for i in range(C):
        u[i] = us[i] + v[i] * h
    L = kv.size
    for j in range(L):
        fk[j] = kv[j] * (v[j + 1] - v[j])
    # bulk loops: range(1, ...)-style bounds vectorise here (range(2, N - 2) ran 2.3x slower)
    a[0] = _edge_force(u, diag, gamma, 0)
    if gamma == 0.0:
        top = min(C, N - 1)
        for i in range(1, top):
            a[i] = diag[i] * u[i] + u[i - 1] + u[i + 1]
    else:
        a[1] = _edge_force(u, diag, gamma, 1)
        top = min(C, N - 2)
        for i in range(2, top):
            a[i] = diag[i] * u[i] + u[i - 1] + u[i + 1] + gamma * u[i - 2] + gamma * u[i + 2]
    for i in range(max(top, reach), C):  # the right end's masses (no neighbours beyond N)
        a[i] = _edge_force(u, diag, gamma, i)
    a[site] += fload
    for j in range(L):
        a[j] += fk[j]
    for j in range(L):
        a[j + 1] -= fk[j]
    for i in range(C):
        v[i] += a[i] * hh
    for k in range(g_idx.size):
        i = g_idx[k]
        if i >= C:
            continue  # at rest: v = 0 / (1 + hh c) = 0, a -= c 0
        vg = v[i] / (1.0 + hh * g_c[k])
        v[i] = vg
        a[i] -= g_c[k] * vg
    return C


@njit(cache=True)
def _flush(u, v, a, lo, hi):
    """Set |x| < TINY to 0 on [lo, hi) (see TINY)."""
    for i in range(lo, hi):
        if abs(u[i]) < TINY:
            u[i] = 0.0
        if abs(v[i]) < TINY:
            v[i] = 0.0
        if abs(a[i]) < TINY:
            a[i] = 0.0


def _initial_extent(u, v, a):
    """1 + the last mass that is not exactly at rest (0 if none)."""
    nz = np.flatnonzero((u != 0.0) | (v != 0.0) | (a != 0.0))
    return int(nz[-1]) + 1 if nz.size else 0


@njit(cache=True)
def _loop(
    u,
    v,
    a,
    diag,
    intact,
    beta,
    gamma,
    site,
    fload0,
    matched,
    base_force,
    kv,
    g_idx,
    g_c,
    n0,
    dt,
    n_steps,
    win,
    right_stop,
    max_failures,
    cs,
    C,
    early,
    settle_tol,
    settle_min,
    quiet_min,
    u_fail,
    site_stop,
    echo0,
    c_w,
):
    N = u.size
    fload = fload0
    # the spare buffers (double buffering: the step's start state); zero beyond the active
    # extent C like the state (see _substep)
    u0b = np.zeros(N)
    v0b = np.zeros(N)
    a0b = np.zeros(N)
    stop = 0  # index into stopping.STOP_REASONS
    n_checked = 0
    active_steps = 0
    fk = np.empty(kv.size)
    fail_i = np.empty(N, dtype=np.int64)
    fail_t = np.empty(N)
    fail_u = np.empty(N)
    fail_ahead = np.zeros(N, dtype=np.bool_)
    n_fail = 0
    ev_bond = np.empty(N, dtype=np.int64)
    ev_theta = np.empty(N)
    order = np.empty(N, dtype=np.int64)
    cross = np.empty(N, dtype=np.int64)
    tip = n0
    t = 0.0
    beyond = 0.0
    mass_steps = 0
    for step in range(n_steps):
        lo = tip
        hi = min(N, lo + win)
        cs = protocol.advance(cs, t + dt)
        # the step goes into the spare buffers; after the swap u0b, v0b, a0b hold its start
        C = _substep(u, v, a, u0b, v0b, a0b, diag, gamma, site, fload, kv, fk, g_idx, g_c, dt, C)
        active_steps += C
        u, u0b = u0b, u
        v, v0b = v0b, v
        a, a0b = a0b, a
        _flush(u, v, a, 0 if step % FLUSH_EVERY == 0 else max(C - FLUSH_BAND, 0), C)
        if hi < N and step % 50 == 0:
            m = 0.0
            for i in range(hi, C):  # at rest beyond C
                x = abs(u[i])
                if x > m:
                    m = x
            beyond = max(beyond, m)
        # the criterion on [lo, hc): a bond at rest that has never moved keeps its initial
        # criterion state in the reference too (g = u - u_s, the window sums and the damage of
        # u = 0 do not change), so skipping it is exact
        hc = min(hi, C)
        gmax, g = protocol.trial(cs, lo, hc, C, u)
        n_cross = 0
        if hc > lo and gmax >= 0:
            for i in range(lo, hc):
                if g[i] >= 0 and intact[i]:
                    cross[n_cross] = i
                    n_cross += 1
        n_ev = 0
        placed_n = -1
        placed_tip = 0
        cs0 = cs  # the criterion state at the step's start (a replay restores from it)
        while n_cross > 0:
            theta_max = -1.0
            for e in range(n_ev):
                if ev_theta[e] > theta_max:
                    theta_max = ev_theta[e]
            n_before = n_ev
            for c in range(n_cross):
                i = cross[c]
                known = False
                for e in range(n_before):
                    if ev_bond[e] == i:
                        known = True
                        break
                if known:
                    continue
                g0, d0, d1 = protocol.start_end(cs, i, u0b, v0b, u, v, dt)
                th = _first_root(g0, d0, g[i], d1)
                if n_before > 0 and th < theta_max:
                    th = theta_max
                ev_bond[n_ev] = i
                ev_theta[n_ev] = th
                n_ev += 1
            if n_ev == n_before:
                break
            if placed_n >= 0:  # undo the failures placed by the previous pass
                for f in range(placed_n, n_fail):
                    j = fail_i[f]
                    intact[j] = True
                    diag[j] -= beta
                n_fail = placed_n
                tip = placed_tip
            placed_n = n_fail
            placed_tip = tip
            cs = protocol.restore(cs, cs0)
            # stable sort of the events by theta (ties keep the order of discovery)
            for e in range(n_ev):
                order[e] = e
            for e in range(1, n_ev):
                key = order[e]
                q = e - 1
                while q >= 0 and ev_theta[order[q]] > ev_theta[key]:
                    order[q + 1] = order[q]
                    q -= 1
                order[q + 1] = key
            # replay the step as sub-steps ending at the failures
            for i in range(C):
                u[i] = u0b[i]
                v[i] = v0b[i]
                a[i] = a0b[i]
            done = 0.0
            for e in range(n_ev):
                th = ev_theta[order[e]]
                i = ev_bond[order[e]]
                if th > done:
                    C = _substep(
                        u,
                        v,
                        a,
                        u,
                        v,
                        a,
                        diag,
                        gamma,
                        site,
                        fload,
                        kv,
                        fk,
                        g_idx,
                        g_c,
                        (th - done) * dt,
                        C,
                    )
                    done = th
                tf = t + th * dt
                fail_ahead[n_fail] = tip < i
                intact[i] = False
                diag[i] += beta
                a[i] += beta * u[i]
                fail_i[n_fail] = i
                fail_t[n_fail] = tf
                fail_u[n_fail] = u[i]
                n_fail += 1
                while tip < N and not intact[tip]:
                    tip += 1
                cs = protocol.on_failure(cs, i, tf, fail_i, fail_t, n_fail)
                if matched and n_fail > 10:
                    i1 = fail_i[n_fail - 11]
                    t1 = fail_t[n_fail - 11]
                    if tf > t1:
                        fload = base_force * (1.0 + min(abs(i - i1) / (tf - t1), 1.0))
            if done < 1.0:
                C = _substep(
                    u,
                    v,
                    a,
                    u,
                    v,
                    a,
                    diag,
                    gamma,
                    site,
                    fload,
                    kv,
                    fk,
                    g_idx,
                    g_c,
                    (1.0 - done) * dt,
                    C,
                )
            hc = min(hi, C)
            gmax, g = protocol.trial(cs, lo, hc, C, u)
            n_cross = 0
            for i in range(lo, hc):
                if g[i] >= 0 and intact[i]:
                    cross[n_cross] = i
                    n_cross += 1
        cs = protocol.commit(cs, lo, hi, C, u)
        t = (step + 1) * dt
        mass_steps += N
        if tip >= right_stop:
            stop = 1
            break
        if max_failures > 0 and n_fail >= max_failures:
            stop = 2
            break
        if early:  # atlas.simulation.stopping, the same checks at the same steps as NumPy
            if n_fail > n_checked and n_fail >= settle_min:
                n_checked = n_fail
                if _settled(fail_i, fail_t, n_fail, settle_tol, echo0, c_w):
                    stop = 3
                    break
            if (step + 1) % ARREST_EVERY == 0 and _arrested(
                t, fail_t, n_fail, u, v, intact, tip, site_stop, quiet_min, u_fail
            ):
                stop = 4
                break
    return (
        fail_i[:n_fail].copy(),
        fail_t[:n_fail].copy(),
        fail_u[:n_fail].copy(),
        fail_ahead[:n_fail].copy(),
        t,
        beyond,
        mass_steps,
        u,
        v,
        stop,
        active_steps,
    )


def run_numba(s: SimulationSettings, kernel, past=None):
    """Run one simulation with the compiled engine (``s.dt`` already fits the kernel);
    ``past(t, n)``: the displacements before t = 0 (kernels module docstring), None: rest."""
    N, dt = s.n_masses, s.dt
    model = ChainModel.from_settings(s)
    u, v = initial_state(s)
    a = model.initial_acceleration(u, v)
    cs = kernel.compiled_state(N, u, dt, past)
    n_steps = int(math.ceil(s.steps_end / dt - 1e-9))
    win = N if s.window is None else int(s.window)
    quiet_min, u_fail, site_stop, echo0, c_w = stop_parameters(s, kernel)
    extent = _initial_extent(u, v, a)
    wall0 = time.perf_counter()
    cpu0 = time.process_time()
    fi, ft, fu, fa, t, beyond, mass_steps, u, v, stop, active = _loop(
        u,
        v,
        a,
        model.diag,
        model.intact,
        model.beta,
        model.gamma,
        model.load_site,
        float(model.load_force[0]),
        model.matched,
        model.base_force,
        model.kv,
        model.ground_index,
        model.ground_coef,
        s.n0,
        dt,
        n_steps,
        win,
        N - s.right_layer - s.stop_margin,
        int(s.max_failures or 0),
        cs,
        extent,
        bool(s.early_stop),
        float(s.settle_tol),
        int(s.settle_min_failures),
        quiet_min,
        u_fail,
        site_stop,
        echo0,
        c_w,
    )
    wall = time.perf_counter() - wall0
    cpu = time.process_time() - cpu0
    return finish_result(
        s,
        kernel,
        list(fi),
        list(ft),
        list(fu),
        list(fa),
        t,
        u,
        v,
        model.intact,
        wall=wall,
        mass_steps=int(mass_steps),
        beyond=float(beyond),
        crit_time=math.nan,
        snapshots={},
        engine="numba",
        stop_reason=STOP_REASONS[stop],
        active_mass_steps=int(active),
        cpu=cpu,
        past=past is not None,
    )


def compile_all() -> None:
    """Compile (or load from the cache) the engine for every registered criterion with a
    compiled kernel: a tiny run of each at its ``kernel_example()``."""
    from atlas.criteria.registry import get_criterion, registered

    kw = dict(
        force=3.0,
        n_masses=60,
        n0=10,
        dt=0.02,
        t_end=1.0,
        right_layer=5,
        stop_margin=5,
        left_layer=2,
        engine="numba",
    )
    for name in registered():
        kernel = get_criterion(name).kernel_example()
        if kernel is not None and callable(getattr(kernel, "compiled_state", None)):
            settings = SimulationSettings(**kw)
            run_numba(settings.with_dt(step_for_kernel(settings.dt, kernel)), kernel)


@njit(cache=True)
def _bare_loop(n_steps, u, v, a, h):
    N = u.size
    hh = 0.5 * h
    for _ in range(n_steps):
        for i in range(N):
            v[i] += a[i] * hh
            u[i] += v[i] * h
        for i in range(1, N - 1):
            a[i] = -3.0 * u[i] + u[i - 1] + u[i + 1]
        for i in range(N):
            v[i] += a[i] * hh


def bare_verlet_rate(n_masses: int = 2000, n_steps: int = 20000) -> float:
    """Mass-steps/s of a bare compiled Verlet loop (no loads, layers or criterion): the
    ceiling the engine is compared with in the same bench run (the machine's load moves both)."""
    rng = np.random.default_rng(0)
    u = 1e-3 * rng.standard_normal(n_masses)
    v, a = np.zeros(n_masses), np.zeros(n_masses)
    _bare_loop(1, u, v, a, 0.01)
    t0 = time.perf_counter()
    _bare_loop(n_steps, u, v, a, 0.01)
    return n_masses * n_steps / (time.perf_counter() - t0)

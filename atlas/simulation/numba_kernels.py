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

from atlas.simulation.events import N_BISECT, N_SCAN
from atlas.simulation.kernels import FAMILY_CODES, damage_past, incubation_past, structural_past
from atlas.simulation.model import ChainModel
from atlas.simulation.settings import SimulationSettings
from atlas.simulation.stepper import finish_result, initial_state
from atlas.simulation.stopping import ARREST_EVERY, STOP_REASONS, arrested, settled, stop_parameters

_settled = njit(cache=True)(settled)  # the NumPy engine's own source, compiled
_arrested = njit(cache=True)(arrested)

__all__ = ["compile_all", "run_numba"]

BRITTLE, INCUBATION, REINTEGRATE, TULER_BUTCHER, STRUCTURAL, PSEUDO = (
    FAMILY_CODES[k]
    for k in (
        "brittle",
        "incubation",
        "incubation_reintegrate",
        "tuler_butcher",
        "structural_temporal",
        "incubation_pseudo",
    )
)
RESUM = 4096  # ring-buffer window sums are re-summed this often (round-off), as in NumPy
V_FLOOR = 0.05  # structural_temporal: lowest speed estimate (kernels.StructuralTemporalState)
GRACE = 1.5  # pseudo scheme: relaxation of the speed estimate (kernels.PseudoState.advance)
PSI_FLOOR = 1e-3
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


@njit(cache=True, inline="always")
def _hermite(theta, g0, d0, g1, d1):
    t2 = theta * theta
    t3 = t2 * theta
    return (
        (2 * t3 - 3 * t2 + 1) * g0
        + (t3 - 2 * t2 + theta) * d0
        + (-2 * t3 + 3 * t2) * g1
        + (t3 - t2) * d1
    )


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


@njit(cache=True, inline="always")
def _signal(family, weights, u, i):
    return u[i]


@njit(cache=True)
def _st_row(j, want_d, lo, hi, step, C, D, C_new, D_new, u_init, pC, pD, dt, tmp):
    """C or D at grid time t_j as a 1-D array over the bonds (kernels.StructuralTemporalState
    ._row): a buffer row, the trial values (j = step + 1), or the rest history before t = 0
    (written into ``tmp`` on [lo, hi)) or the given past (pC, pD at t = -q dt, rows q; a 1 x 1
    dummy when the run has none)."""
    if j < 0:
        if pC.shape[0] > 1:  # the given past (kernels.structural_past): row -j
            return pD[-j] if want_d else pC[-j]
        t = j * dt
        c = 0.5 * t * t if want_d else t
        for i in range(lo, hi):
            tmp[i] = u_init[i] * c
        return tmp
    if j == step + 1:
        return D_new if want_d else C_new
    R = C.shape[0]
    return D[j % R] if want_d else C[j % R]


@njit(cache=True)
def _st_add_at(
    time_, want_d, sign, lo, hi, acc, step, C, D, C_new, D_new, u_init, pC, pD, dt, tmps
):
    """acc += sign * (D by Hermite on (D, C), or C linearly) at an arbitrary past time."""
    q = time_ / dt
    j = math.floor(q + 1e-12)
    f = q - j
    if abs(f) < 1e-12:
        r = _st_row(j, want_d, lo, hi, step, C, D, C_new, D_new, u_init, pC, pD, dt, tmps[0])
        for i in range(lo, hi):
            acc[i] += sign * r[i]
        return
    c0 = _st_row(j, False, lo, hi, step, C, D, C_new, D_new, u_init, pC, pD, dt, tmps[0])
    c1 = _st_row(j + 1, False, lo, hi, step, C, D, C_new, D_new, u_init, pC, pD, dt, tmps[1])
    if not want_d:
        for i in range(lo, hi):
            acc[i] += sign * (c0[i] + f * (c1[i] - c0[i]))
        return
    d0 = _st_row(j, True, lo, hi, step, C, D, C_new, D_new, u_init, pC, pD, dt, tmps[2])
    d1 = _st_row(j + 1, True, lo, hi, step, C, D, C_new, D_new, u_init, pC, pD, dt, tmps[3])
    for i in range(lo, hi):
        acc[i] += sign * _hermite(f, d0[i], c0[i] * dt, d1[i], c1[i] * dt)


@njit(cache=True)
def _st_window(
    n_end, want_d, lo, hi, acc, step, C, D, C_new, D_new, u_init, pC, pD, dt, m, tau, ell, tmps
):
    """acc[lo:hi] = D(t) - D(t - tau) - D(t - l) + D(t - tau - l) (or the same of C), in the
    order of the NumPy kernel's operations, t = t_{n_end}."""
    t = n_end * dt
    r0 = _st_row(n_end, want_d, lo, hi, step, C, D, C_new, D_new, u_init, pC, pD, dt, tmps[0])
    for i in range(lo, hi):
        acc[i] = r0[i]
    r1 = _st_row(n_end - m, want_d, lo, hi, step, C, D, C_new, D_new, u_init, pC, pD, dt, tmps[1])
    for i in range(lo, hi):
        acc[i] -= r1[i]
    _st_add_at(
        t - ell, want_d, -1.0, lo, hi, acc, step, C, D, C_new, D_new, u_init, pC, pD, dt, tmps
    )
    _st_add_at(
        t - tau - ell, want_d, 1.0, lo, hi, acc, step, C, D, C_new, D_new, u_init, pC, pD, dt, tmps
    )


@njit(cache=True)
def _st_trial(
    lo,
    hi,
    u,
    g_new,
    C,
    D,
    C_new,
    D_new,
    u_prev,
    u_init,
    pC,
    pD,
    step,
    dt,
    m,
    tau,
    d,
    v_est,
    tmps,
    top,
):
    """top: the active extent (the running integrals of masses at rest stay 0)."""
    N = top
    R = C.shape[0]
    k = step % R
    for i in range(lo, N):
        C0 = C[k, i]
        D0 = D[k, i]
        up = u_prev[i]
        un = u[i]
        cn = C0 + 0.5 * dt * (up + un)
        C_new[i] = cn
        D_new[i] = D0 + 0.5 * dt * (C0 + cn) + (dt * dt / 12.0) * (up - un)
    ell = d / v_est
    scale = tau * ell
    _st_window(
        step + 1,
        True,
        lo,
        hi,
        g_new,
        step,
        C,
        D,
        C_new,
        D_new,
        u_init,
        pC,
        pD,
        dt,
        m,
        tau,
        ell,
        tmps,
    )
    gmax = -np.inf
    for i in range(lo, hi):
        x = g_new[i] / scale - 1.0
        g_new[i] = x
        if x > gmax:
            gmax = x
    return gmax


@njit(cache=True)
def _st_start_end(i, C, D, C_new, D_new, u_init, pC, pD, step, dt, m, tau, d, v_est, tmps, acc):
    ell = d / v_est
    scale = tau * ell
    _st_window(
        step, True, i, i + 1, acc, step, C, D, C_new, D_new, u_init, pC, pD, dt, m, tau, ell, tmps
    )
    x = acc[i]
    _st_window(
        step, False, i, i + 1, acc, step, C, D, C_new, D_new, u_init, pC, pD, dt, m, tau, ell, tmps
    )
    dx = acc[i]
    _st_window(
        step + 1,
        False,
        i,
        i + 1,
        acc,
        step,
        C,
        D,
        C_new,
        D_new,
        u_init,
        pC,
        pD,
        dt,
        m,
        tau,
        ell,
        tmps,
    )
    dx1 = acc[i]
    return x / scale - 1.0, dx / scale * dt, dx1 / scale * dt


@njit(cache=True, inline="always")
def _rate(p, x):
    r = x - 1.0
    if r < 0.0:
        r = 0.0
    if p == 2.0:
        return r * r
    return r**p


@njit(cache=True)
def _trial(
    family,
    lo,
    hi,
    u,
    g_new,
    threshold,
    buf,
    k_row,
    S,
    S_new,
    g,
    c_m,
    weights,
    sig,
    p,
    half_dt,
    rate,
    rate_new,
):
    """g at the end of the step on [lo, hi) into g_new[lo:hi]; returns 0 if some g >= 0, else
    -1 (a flag, not the max: the max reduction of floats does not vectorise, the flag does)."""
    gmax = -1.0
    if family == BRITTLE or family == PSEUDO:
        for i in range(lo, hi):
            x = u[i] - threshold
            g_new[i] = x
            if x >= 0.0:
                gmax = 0.0
    elif family == TULER_BUTCHER:
        for i in range(lo, hi):
            r = _rate(p, u[i])
            rate_new[i] = r
            x = (rate[i] + r) * half_dt + g[i]
            g_new[i] = x
            if x >= 0.0:
                gmax = 0.0
    else:
        R = buf.shape[0]
        out_k = (k_row + 1) % R
        end_k = (k_row + 2) % R
        if family == REINTEGRATE:
            # re-sum the window row by row (the order of np.sum over axis 0), O(m) per bond
            for i in range(lo, hi):
                S_new[i] = buf[0, i]
            for r in range(1, R):
                for i in range(lo, hi):
                    S_new[i] += buf[r, i]
        for i in range(lo, hi):
            s = _signal(family, weights, u, i)
            sig[i] = s
            Sn = S_new[i] if family == REINTEGRATE else S[i]
            Sn -= buf[out_k, i]
            Sn += s
            S_new[i] = Sn
            x = (s + buf[end_k, i]) * -0.5
            x += Sn
            x -= c_m
            g_new[i] = x
            if x >= 0.0:
                gmax = 0.0
    return gmax


@njit(cache=True)
def _start_end(family, i, u0b, v0b, u, v, dt, threshold, buf, k_row, g, weights, p, rate):
    """(g0, dg0, dg1) of bond i: functional and derivatives (times dt) at the step's ends."""
    if family == BRITTLE or family == PSEUDO:
        return u0b[i] - threshold, v0b[i] * dt, v[i] * dt
    if family == TULER_BUTCHER:
        return g[i], rate[i] * dt, _rate(p, u[i]) * dt
    R = buf.shape[0]
    s0 = _signal(family, weights, u0b, i)
    s1 = _signal(family, weights, u, i)
    return g[i], s0 - buf[(k_row + 1) % R, i], s1 - buf[(k_row + 2) % R, i]


@njit(cache=True)
def _set_speed(speed, v_grid, psi_grid):
    if speed < v_grid[0]:
        speed = v_grid[0]
    if speed > v_grid[-1]:
        speed = v_grid[-1]
    q = np.interp(speed, v_grid, psi_grid)
    return 1.0 / max(q, PSI_FLOOR)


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
    family,
    fparams,
    weights,
    v_grid,
    psi_grid,
    span,
    buf,
    S,
    S_new,
    g,
    g_new,
    rate,
    rate_new,
    st_C,
    st_D,
    st_Cn,
    st_Dn,
    st_up,
    st_ui,
    st_pC,
    st_pD,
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
    sig = np.zeros(N)
    fail_i = np.empty(N, dtype=np.int64)
    fail_t = np.empty(N)
    fail_u = np.empty(N)
    fail_ahead = np.zeros(N, dtype=np.bool_)
    n_fail = 0
    ev_bond = np.empty(N, dtype=np.int64)
    ev_theta = np.empty(N)
    order = np.empty(N, dtype=np.int64)
    cross = np.empty(N, dtype=np.int64)
    threshold = 1.0
    v_last = -1.0  # pseudo: < 0 means no estimate yet
    t_last = 0.0
    p = fparams[1]
    half_dt = 0.5 * dt
    c_m = fparams[2]
    k_row = 0
    count = 0
    st_tau, st_d, st_m = fparams[0], fparams[3], int(fparams[4])
    st_step = 0
    v_est = fparams[5]  # structural_temporal: crack speed estimate (1, or the past's speed)
    st_tmp = np.zeros((4, N))  # rest-history rows (_st_row)
    st_acc = np.zeros(N)
    tip = n0
    t = 0.0
    beyond = 0.0
    mass_steps = 0
    for step in range(n_steps):
        lo = tip
        hi = min(N, lo + win)
        if (family == PSEUDO or family == STRUCTURAL) and v_last >= 0.0:
            wait = (t + dt) - t_last
            if wait * v_last > GRACE:
                if family == PSEUDO:
                    threshold = _set_speed(GRACE / wait, v_grid, psi_grid)
                else:
                    v_est = min(max(GRACE / wait, V_FLOOR), 1.0)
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
        if family == STRUCTURAL:
            gmax = _st_trial(
                lo,
                hc,
                u,
                g_new,
                st_C,
                st_D,
                st_Cn,
                st_Dn,
                st_up,
                st_ui,
                st_pC,
                st_pD,
                st_step,
                dt,
                st_m,
                st_tau,
                st_d,
                v_est,
                st_tmp,
                C,
            )
        else:
            gmax = _trial(
                family,
                lo,
                hc,
                u,
                g_new,
                threshold,
                buf,
                k_row,
                S,
                S_new,
                g,
                c_m,
                weights,
                sig,
                p,
                half_dt,
                rate,
                rate_new,
            )
        n_cross = 0
        if hc > lo and gmax >= 0:
            for i in range(lo, hc):
                if g_new[i] >= 0 and intact[i]:
                    cross[n_cross] = i
                    n_cross += 1
        n_ev = 0
        placed_n = -1
        placed_tip = 0
        threshold0 = threshold
        v_est0 = v_est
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
                if family == STRUCTURAL:
                    g0, d0, d1 = _st_start_end(
                        i,
                        st_C,
                        st_D,
                        st_Cn,
                        st_Dn,
                        st_ui,
                        st_pC,
                        st_pD,
                        st_step,
                        dt,
                        st_m,
                        st_tau,
                        st_d,
                        v_est,
                        st_tmp,
                        st_acc,
                    )
                else:
                    g0, d0, d1 = _start_end(
                        family, i, u0b, v0b, u, v, dt, threshold, buf, k_row, g, weights, p, rate
                    )
                th = _first_root(g0, d0, g_new[i], d1)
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
            threshold = threshold0
            v_est = v_est0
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
                if (family == PSEUDO or family == STRUCTURAL) and n_fail >= 2:
                    nn = min(span, n_fail - 1)
                    i1 = fail_i[n_fail - 1 - nn]
                    t1 = fail_t[n_fail - 1 - nn]
                    t_last = tf
                    if tf > t1:
                        v_last = abs(i - i1) / (tf - t1)
                        if family == PSEUDO:
                            threshold = _set_speed(v_last, v_grid, psi_grid)
                        else:
                            v_est = min(max(v_last, V_FLOOR), 1.0)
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
            if family == STRUCTURAL:
                gmax = _st_trial(
                    lo,
                    hc,
                    u,
                    g_new,
                    st_C,
                    st_D,
                    st_Cn,
                    st_Dn,
                    st_up,
                    st_ui,
                    st_pC,
                    st_pD,
                    st_step,
                    dt,
                    st_m,
                    st_tau,
                    st_d,
                    v_est,
                    st_tmp,
                    C,
                )
            else:
                gmax = _trial(
                    family,
                    lo,
                    hc,
                    u,
                    g_new,
                    threshold,
                    buf,
                    k_row,
                    S,
                    S_new,
                    g,
                    c_m,
                    weights,
                    sig,
                    p,
                    half_dt,
                    rate,
                    rate_new,
                )
            n_cross = 0
            for i in range(lo, hc):
                if g_new[i] >= 0 and intact[i]:
                    cross[n_cross] = i
                    n_cross += 1
        # commit the step
        if family == TULER_BUTCHER:
            rate, rate_new = rate_new, rate
            g, g_new = g_new, g
        elif family == STRUCTURAL:
            R = st_C.shape[0]
            k1 = (st_step + 1) % R
            for i in range(lo, C):
                st_C[k1, i] = st_Cn[i]
                st_D[k1, i] = st_Dn[i]
                st_up[i] = u[i]
            st_step += 1
        elif family == INCUBATION or family == REINTEGRATE:
            R = buf.shape[0]
            k1 = (k_row + 1) % R
            for i in range(lo, hi):
                buf[k1, i] = sig[i]
            S, S_new = S_new, S
            g, g_new = g_new, g
            k_row = k1
            count += 1
            if family != REINTEGRATE and count % RESUM == 0:
                for i in range(lo, hi):
                    acc = buf[0, i]
                    for r in range(1, R):
                        acc += buf[r, i]
                    S[i] = acc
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
                t, fail_t, n_fail, u, v, intact, tip, site_stop, quiet_min, u_fail, c_w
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


def _kernel_arrays(kernel, N, u_init, dt, past=None):
    """Family code, float parameters and the state arrays of the compiled kernel; ``past``:
    the displacements at t <= 0 (kernels module docstring), through the same helpers as the
    NumPy states (``kernels.incubation_past``, ``damage_past``, ``structural_past``), so the
    two engines start from the same bits."""
    family, params = kernel.compiled
    dummy2 = np.zeros((1, 1))
    dummy = np.zeros(1)
    fparams = np.zeros(6)  # [tau, p, m u_s, d, m, first speed estimate (structural)]
    fparams[5] = 1.0
    weights = np.ones(1)
    v_grid, psi_grid = np.array([0.0, 1.0]), np.array([1.0, 1.0])
    span = int(params.get("span", 1))
    buf, S, S_new, g, g_new = dummy2, dummy, dummy, np.zeros(N), np.zeros(N)
    rate, rate_new = dummy, dummy
    st = (dummy2, dummy2, dummy, dummy, dummy, dummy, dummy2, dummy2)
    if family in (INCUBATION, REINTEGRATE, STRUCTURAL):
        tau = float(params["tau"])
        m = int(round(tau / dt))
        if m < 1 or abs(m * dt - tau) > 1e-9 * max(tau, 1.0):
            raise ValueError(f"tau={tau} must be a positive multiple of dt={dt}")
        fparams[0], fparams[4] = tau, m
    if family in (INCUBATION, REINTEGRATE):
        fparams[2] = m * 1.0
        if past is None:
            s_init = np.array(u_init, dtype=float)
            buf = np.tile(s_init, (m + 1, 1))
            S = (m + 1) * s_init
            g = S - s_init - fparams[2]
        else:
            buf, S, g = incubation_past(past, N, u_init, dt, m)
        S_new = S.copy()
        g_new = g.copy()
    elif family == STRUCTURAL:
        d = float(params["d"])
        fparams[3] = d
        rows = m + int(math.ceil(d / (V_FLOOR * dt))) + 4  # as StructuralTemporalState
        u0 = np.array(u_init, dtype=float)
        pC = pD = dummy2
        if past is not None:
            pC, pD = structural_past(past, N, u0, dt, rows)
            if getattr(past, "speed", None) is not None:
                fparams[5] = min(max(float(past.speed), V_FLOOR), 1.0)
        st = (
            np.zeros((rows, N)),
            np.zeros((rows, N)),
            np.zeros(N),
            np.zeros(N),
            u0.copy(),
            u0,
            pC,
            pD,
        )
    elif family == TULER_BUTCHER:
        p = float(params.get("p", 2.0))
        fparams[1] = p
        g = np.full(N, -float(params["D"]))
        if past is not None:
            g = damage_past(past, N, u_init, p) - float(params["D"])
        g_new = g.copy()
        r = np.maximum(np.asarray(u_init, dtype=float) - 1.0, 0.0)
        rate = r * r if p == 2.0 else np.power(r, p)
        rate_new = rate.copy()
    elif family == PSEUDO:
        v_grid, psi_grid = (np.ascontiguousarray(x, dtype=float) for x in kernel.table)
    return (
        family,
        fparams,
        weights,
        v_grid,
        psi_grid,
        span,
        buf,
        S,
        S_new,
        g,
        g_new,
        rate,
        rate_new,
        *st,
    )


def run_numba(s: SimulationSettings, kernel, past=None):
    """Run one simulation with the compiled engine (``s.dt`` already fits the kernel);
    ``past(t, n)``: the displacements before t = 0 (kernels module docstring), None: rest."""
    N, dt = s.n_masses, s.dt
    model = ChainModel.from_settings(s)
    u, v = initial_state(s)
    a = model.initial_acceleration(u, v)
    state = _kernel_arrays(kernel, N, u, dt, past)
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
        *state,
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
    """Compile (or load from the cache) the engine for every family: a tiny run of each."""
    from atlas.simulation.kernels import kernel_for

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
    for k in (
        kernel_for("brittle"),
        kernel_for("incubation", tau=0.1),
        kernel_for("incubation_reintegrate", tau=0.1),
        kernel_for("generalised_tuler_butcher", D=0.1, p=3.0),
        kernel_for("structural_temporal", tau=0.1, d=0.5),
        kernel_for("incubation_pseudo", tau=1.0, psi=(np.array([0.1, 0.9]), np.ones(2))),
    ):
        run_numba(SimulationSettings(**kw), k)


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

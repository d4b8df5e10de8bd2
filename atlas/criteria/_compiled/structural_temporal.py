"""Compiled structural-temporal kernel: the running integrals C = int u, D = int C per bond and
the window combination of D at t, t - tau, t - l, t - tau - l, l = d/v~
(``atlas.criteria.structural_temporal.StructuralTemporalState``, operation for operation)."""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from atlas.criteria._compiled import crack_speed
from atlas.criteria.compiled import hermite_scalar, register_compiled

#: C, D: ring of the integrals, row j % rows at t_j, as rows of the first ``width[0]`` bonds in
#: the head of a buffer of rows * n (``ring``; ``widen`` lays it out wider as the active extent
#: grows: a bond beyond the width has never moved, its C = D = 0 at every time). The ring is
#: sized for the slowest speed estimate (2504 rows at tau = 5, d = 1, dt = 0.01) while a run
#: writes the bonds below its active extent only: in rows of all n bonds every page held some
#: written bond and the whole ring was faulted in during the run. The trial values (j = step + 1)
#: are written into their row in place (the ring holds 4 rows more than the longest look-back,
#: so that row is no longer read: no copy at commit); u_prev: u at the step's
#: start; u_init: u at t = 0 (the rest history before it); pC, pD: the
#: given past at t = -q dt (rows q; 1 x 1 when the run has none); tmp (4, n), acc (n): scratch;
#: g: the trial functional; k = [committed steps] (changed in place by commit: a new tuple per
#: step would cost an atomic reference count per array); m = tau/dt; speed: the crack-speed
#: estimate's state, changed in place for the same reason (measured 20 % of the compiled
#: samples were reference counts while a new tuple was made per relaxed step): [v_est the
#: estimate, v_last (< 0: none yet) and t_last its last failure, v_est at the step's start (what
#: a replayed step restores)]; rest: the run starts from rest with no given past (C = D = 0
#: before t = 0); span: failure intervals of the estimate;
#: grace, v_floor: the estimate's relaxation constants (``atlas.criteria.structural_temporal``
#: GRACE, V_FLOOR, given by the criterion so that these pieces do not import it)
STState = namedtuple(
    "STState",
    [
        "C",
        "D",
        "rows",
        "width",
        "u_prev",
        "u_init",
        "pC",
        "pD",
        "tmp",
        "acc",
        "g",
        "k",
        "dt",
        "m",
        "tau",
        "d",
        "speed",
        "rest",
        "span",
        "grace",
        "v_floor",
    ],
)


def state(
    n, u_init, dt, m, tau, d, span, rows, pC=None, pD=None, speed=1.0, *, grace, v_floor
) -> STState:
    dummy = np.zeros((1, 1))
    return STState(
        np.zeros(rows * n),
        np.zeros(rows * n),
        int(rows),
        np.array([ring_width.py_func(n, 0)], dtype=np.int64),
        u_init.copy(),
        u_init,
        dummy if pC is None else pC,
        dummy if pD is None else pD,
        np.zeros((4, n)),
        np.zeros(n),
        np.zeros(n),
        np.zeros(1, dtype=np.int64),
        float(dt),
        int(m),
        float(tau),
        float(d),
        np.array([float(speed), -1.0, 0.0, float(speed)]),
        bool(pC is None and not np.any(u_init)),
        int(span),
        float(grace),
        float(v_floor),
    )


#: the ring's narrowest width (bonds); widths are a multiple of 64 plus 8, so that rows are not
#: a multiple of 4 KB apart (rows 4 KB apart share their L1 sets: measured 1.1x slower)
RING_MIN = 512


@njit(cache=True, error_model="numpy", inline="always")
def ring_width(n, need):
    """The ring's width for ``need`` moving bonds: at least twice need (a widening copies the
    ring: doubling keeps the copies to about one ring), capped at n. ``state`` calls its
    Python form (``ring_width.py_func``), ``widen`` the compiled one."""
    w = max(RING_MIN, 2 * need)
    return min(n, ((w + 63) // 64) * 64 + 8)


@njit(cache=True, error_model="numpy", _nrt=False)
def widen(cs, top):
    """Lay the ring out on at least ``top`` bonds in place (rows from the last: a row's new
    place starts at or after its old one; within a row from its end), the new bonds' C = D = 0."""
    W = cs.width[0]
    W1 = ring_width(cs.u_prev.size, top)
    for X in (cs.C, cs.D):
        for r in range(cs.rows - 1, -1, -1):
            src, dst = r * W, r * W1
            for q in range(W - 1, -1, -1):
                X[dst + q] = X[src + q]
            for q in range(W, W1):
                X[dst + q] = 0.0
    cs.width[0] = W1


@njit(cache=True, error_model="numpy", inline="always")
def ring(cs, want_d):
    """C (or D) as rows (rows, width): a view of the buffer's head."""
    W = cs.width[0]
    X = cs.D if want_d else cs.C
    return X[: cs.rows * W].reshape((cs.rows, W))


@njit(cache=True, error_model="numpy", inline="always")
def _source(cs, Cr, Dr, j, want_d, lo, hi, slot):
    """(X, r): C or D at grid time t_j is row r of the 2-D array X: a ring row (the trial
    values at j = step + 1), the given past (row -j of pC, pD), or the rest history before
    t = 0 (written into row ``slot`` of ``tmp`` on [lo, hi)). A row index, not a view: no
    array is made per look-up. Cr, Dr: the ring as rows (``ring``), made once by the caller
    (made here, at each inlined look-up, the cold compile took 1.5x longer)."""
    if j < 0:
        if cs.pC.shape[0] > 1:  # the given past (structural_past): row -j
            return (cs.pD if want_d else cs.pC), -j
        t = j * cs.dt
        c = 0.5 * t * t if want_d else t
        u_init, tmp = cs.u_init, cs.tmp
        for i in range(lo, hi):
            tmp[slot, i] = u_init[i] * c
        return tmp, slot
    return (Dr if want_d else Cr), j % cs.rows


@njit(cache=True, error_model="numpy", inline="always")
def _grid(time_, dt):
    """(j, f): time_ = (j + f) dt, f in [0, 1) (f < 1e-12: the grid time t_j itself)."""
    q = time_ / dt
    j = math.floor(q + 1e-12)
    return j, q - j


@njit(cache=True, error_model="numpy", _nrt=False)  # see _fused
def _add_at(cs, Cr, Dr, time_, want_d, sign, lo, hi, acc):
    """acc += sign * (D by Hermite on (D, C), or C linearly) at an arbitrary past time."""
    dt = cs.dt
    j, f = _grid(time_, dt)
    if abs(f) < 1e-12:
        X, r = _source(cs, Cr, Dr, j, want_d, lo, hi, 0)
        for i in range(lo, hi):
            acc[i] += sign * X[r, i]
        return
    C0, r0 = _source(cs, Cr, Dr, j, False, lo, hi, 0)
    C1, r1 = _source(cs, Cr, Dr, j + 1, False, lo, hi, 1)
    if not want_d:
        for i in range(lo, hi):
            acc[i] += sign * (C0[r0, i] + f * (C1[r1, i] - C0[r0, i]))
        return
    D0, q0 = _source(cs, Cr, Dr, j, True, lo, hi, 2)
    D1, q1 = _source(cs, Cr, Dr, j + 1, True, lo, hi, 3)
    for i in range(lo, hi):
        acc[i] += sign * hermite_scalar(f, D0[q0, i], C0[r0, i] * dt, D1[q1, i], C1[r1, i] * dt)


@njit(cache=True, error_model="numpy", _nrt=False)  # see _fused
def _window(cs, Cr, Dr, n_end, want_d, lo, hi, acc, ell):
    """acc[lo:hi] = D(t) - D(t - tau) - D(t - l) + D(t - tau - l) (or the same of C), in the
    order of the NumPy state's operations, t = t_{n_end}. Compiled once, called (not inlined)
    by the trial and the start values: inlined at each site, its look-ups made the engine's
    first compile ~5x longer. want_d is passed as np.bool_, not a literal True/False: a literal
    compiles this and ``_add_at`` once per value."""
    t = n_end * cs.dt
    X, r = _source(cs, Cr, Dr, n_end, want_d, lo, hi, 0)
    for i in range(lo, hi):
        acc[i] = X[r, i]
    X, r = _source(cs, Cr, Dr, n_end - cs.m, want_d, lo, hi, 1)
    for i in range(lo, hi):
        acc[i] -= X[r, i]
    _add_at(cs, Cr, Dr, t - ell, want_d, -1.0, lo, hi, acc)
    _add_at(cs, Cr, Dr, t - cs.tau - ell, want_d, 1.0, lo, hi, acc)


@njit(cache=True, error_model="numpy", inline="always")
def _integrate(C, D, u_prev, u, k, k1, i, dt):
    """C, D of bond i at the trial time into ring row k1 (from row k, trapezoid with the end
    correction: D exact for a cubic C); returns the new D."""
    C0 = C[k, i]
    up = u_prev[i]
    un = u[i]
    cn = C0 + 0.5 * dt * (up + un)
    C[k1, i] = cn
    dn = D[k, i] + 0.5 * dt * (C0 + cn) + (dt * dt / 12.0) * (up - un)
    D[k1, i] = dn
    return dn


@njit(cache=True, error_model="numpy", inline="always")
def _between_rows(C, D, x, i, r1, fa, a0, a1, fb, b0, b1, dt, scale):
    """g of bond i from x = D(t): ``_window``'s operations in its order, every look-up between
    two ring rows (rows a0, a1 at fraction fa; b0, b1 at fb; r1 at t - tau)."""
    x -= D[r1, i]
    x += -1.0 * hermite_scalar(fa, D[a0, i], C[a0, i] * dt, D[a1, i], C[a1, i] * dt)
    x += 1.0 * hermite_scalar(fb, D[b0, i], C[b0, i] * dt, D[b1, i], C[b1, i] * dt)
    return x / scale - 1.0


@njit(cache=True, error_model="numpy", _nrt=False)
def _fused(C, D, u_prev, u, g, lo, mid, top, hi, k, k1, r1, fa, a0, a1, fb, b0, b1, dt, scale):
    """The one pass of ``trial`` over the n = mid - lo moving bonds of the window: per bond
    ``_integrate`` then ``_between_rows``, their operations in their order (the same bits),
    on views of the ring rows that start at lo (a loop from 0: numba's wrap-around of a
    possibly negative index, on 16 look-ups per bond, otherwise stays in the loop). Returns
    the number of bonds with g >= 0 (an integer count; the engine asks only whether some
    g >= 0). Rows may coincide (a look-back row is the one written): each bond's writes come
    before its reads, as in the reference. Then the moving bonds ahead of the window
    [mid, top) are integrated and the window's bonds at rest [mid, hi) (their ring rows hold
    0) evaluated, as separate loops in that order. Compiled without reference counts
    (``_nrt=False``): its 19 views and its array arguments were an atomic increment and
    decrement each per step; it returns an integer and no view outlives it."""
    n = mid - lo
    Ck, Ck1, Dk, Dk1 = C[k, lo : lo + n], C[k1, lo : lo + n], D[k, lo : lo + n], D[k1, lo : lo + n]
    Dr1 = D[r1, lo : lo + n]
    Da0, Ca0, Da1, Ca1 = (
        D[a0, lo : lo + n],
        C[a0, lo : lo + n],
        D[a1, lo : lo + n],
        C[a1, lo : lo + n],
    )
    Db0, Cb0, Db1, Cb1 = (
        D[b0, lo : lo + n],
        C[b0, lo : lo + n],
        D[b1, lo : lo + n],
        C[b1, lo : lo + n],
    )
    up_, u_, g_ = u_prev[lo : lo + n], u[lo : lo + n], g[lo : lo + n]
    count = 0
    for q in range(n):
        C0 = Ck[q]
        up = up_[q]
        un = u_[q]
        cn = C0 + 0.5 * dt * (up + un)
        Ck1[q] = cn
        x = Dk[q] + 0.5 * dt * (C0 + cn) + (dt * dt / 12.0) * (up - un)
        Dk1[q] = x
        x -= Dr1[q]
        x += -1.0 * hermite_scalar(fa, Da0[q], Ca0[q] * dt, Da1[q], Ca1[q] * dt)
        x += 1.0 * hermite_scalar(fb, Db0[q], Cb0[q] * dt, Db1[q], Cb1[q] * dt)
        x = x / scale - 1.0
        g_[q] = x
        count += x >= 0.0
    for i in range(mid, top):  # moving bonds ahead of the window
        _integrate(C, D, u_prev, u, k, k1, i, dt)
    for i in range(mid, hi):  # bonds of the window at rest
        x = _between_rows(C, D, D[k1, i], i, r1, fa, a0, a1, fb, b0, b1, dt, scale)
        g[i] = x
        count += x >= 0.0
    return count


@njit(cache=True, error_model="numpy", _nrt=False)  # see _fused
def _general(cs, lo, hi, top, u, k, k1, n_end, ell, scale):
    """``trial`` while a look-up falls on the rest history, the given past or a grid time
    (t < tau + l, coincidences): the integrals of the moving bonds, then the window's general
    form; returns the number of bonds with g >= 0."""
    C, D, g = ring(cs, False), ring(cs, True), cs.g
    for i in range(lo, top):
        _integrate(C, D, cs.u_prev, u, k, k1, i, cs.dt)
    # the rest or the given past, grid times
    _window(cs, C, D, n_end, np.bool_(True), lo, hi, g, ell)
    count = 0
    for i in range(lo, hi):
        x = g[i] / scale - 1.0
        g[i] = x
        count += x >= 0.0
    return count


@njit(cache=True, error_model="numpy", _nrt=False)
def _trial_count(cs, lo, hi, top, u):
    """``trial``'s passes; returns the number of bonds with g >= 0. A call compiled without
    reference counts: inlined into the engine, each field taken from the state was an atomic
    increment and decrement per step."""
    dt = cs.dt
    if top > cs.width[0]:
        widen(cs, top)
    C, D, u_prev = ring(cs, False), ring(cs, True), cs.u_prev
    R = cs.rows
    k = cs.k[0] % R
    k1 = (cs.k[0] + 1) % R
    ell = cs.d / cs.speed[0]
    scale = cs.tau * ell
    g = cs.g
    n_end = cs.k[0] + 1
    t = n_end * dt
    ja, fa = _grid(t - ell, dt)
    jb, fb = _grid(t - cs.tau - ell, dt)
    # The fused pass also takes, with the same g bit for bit (measured: the general form ran
    # on 17 % of the compiled samples): a look-up at a grid time t_j (|f| < 1e-12, every step
    # while v~ = 1 or d/v~ is a multiple of dt), as the Hermite cubic at f = 0, which is D_j
    # itself (1 D_j + 0 C_j dt + 0 D_(j+1) + 0 C_(j+1) dt) up to the sign of a zero; and from
    # rest, a look-up before t = 0 (C = D = 0 there) on a ring row not yet written (row j % R,
    # j < 0, stays 0 until step R + j), where the general form has u_init t = -0.0 for C. A
    # zero's sign changes no nonzero sum, and g = M - 1 is -1.0 for either zero.
    if abs(fa) < 1e-12:
        fa = 0.0
    if abs(fb) < 1e-12:
        fb = 0.0
    if (jb < 0 or n_end - cs.m < 0) and not (cs.rest and jb > n_end - R):
        count = _general(cs, lo, hi, top, u, k, k1, n_end, ell, scale)
    else:
        r1 = (n_end - cs.m) % R
        a0, a1, b0, b1 = ja % R, (ja + 1) % R, jb % R, (jb + 1) % R
        mid = max(lo, min(hi, top))
        count = _fused(
            C, D, u_prev, u, g, lo, mid, top, hi, k, k1, r1, fa, a0, a1, fb, b0, b1, dt, scale
        )
    return count


@njit(cache=True, error_model="numpy", inline="always")
def trial(cs, lo, hi, top, u):
    """The integrals of every mass moving (to the active extent ``top``: those at rest stay 0)
    and g on [lo, hi). Inlined into the engine (and its failure search), so it is kept small:
    its two passes are calls (inlined, the general form made the structural-temporal engine's
    cold compile 1.3x longer). When its four look-ups fall on ring rows (every step but those
    before t = tau + l with a given past or a moving start: ``_trial_count``) one pass per bond
    integrates and evaluates the window, the same operations in the same order per bond (the
    same bits; measured 1.4x faster per run than the five passes of the general form)."""
    count = _trial_count(cs, lo, hi, top, u)
    # a flag, not the max (the engine asks only whether some g >= 0)
    return (0.0 if count > 0 else -1.0), cs.g


@njit(cache=True, error_model="numpy")
def start_end(cs, i, u0, v0, u, v, dt):
    ell = cs.d / cs.speed[0]
    scale = cs.tau * ell
    acc = cs.acc
    C, D = ring(cs, False), ring(cs, True)
    _window(cs, C, D, cs.k[0], np.bool_(True), i, i + 1, acc, ell)
    x = acc[i]
    _window(cs, C, D, cs.k[0], np.bool_(False), i, i + 1, acc, ell)
    dx = acc[i]
    _window(cs, C, D, cs.k[0] + 1, np.bool_(False), i, i + 1, acc, ell)
    dx1 = acc[i]
    return x / scale - 1.0, dx / scale * dt, dx1 / scale * dt


@njit(cache=True, error_model="numpy", inline="always")
def commit(cs, lo, hi, top, u):
    _commit(cs, lo, top, u)  # the trial's C, D are in their ring row already
    return cs


@njit(cache=True, error_model="numpy", _nrt=False)
def _commit(cs, lo, top, u):
    """u_prev = u on the moving bonds, one more step committed; a call without reference
    counts (see ``_trial_count``)."""
    n = max(top - lo, 0)
    p_, u_ = cs.u_prev[lo : lo + n], u[lo : lo + n]  # views: a loop from 0 (see _fused)
    for q in range(n):
        p_[q] = u_[q]
    cs.k[0] += 1


@njit(cache=True, error_model="numpy", inline="always")
def _clipped(cs, speed):
    return min(max(speed, cs.v_floor), 1.0)


@njit(cache=True, error_model="numpy", inline="always")
def advance(cs, t):
    """Relax v~ while no bond fails (``crack_speed.relaxed``); v~ at the step's start kept."""
    sp = cs.speed
    speed = crack_speed.relaxed(sp[1], sp[2], t, cs.grace)
    if speed >= 0.0:
        sp[0] = _clipped(cs, speed)
    sp[3] = sp[0]
    return cs


@njit(cache=True, error_model="numpy", inline="always")
def on_failure(cs, i, t, fail_i, fail_t, n_fail):
    """v~ over the last ``span`` failure intervals (``crack_speed.after_failure``)."""
    what, v_last = crack_speed.after_failure(cs.span, i, t, fail_i, fail_t, n_fail)
    sp = cs.speed
    if what == crack_speed.NEW_SPEED:
        sp[0] = _clipped(cs, v_last)
        sp[1] = v_last
        sp[2] = t
    elif what == crack_speed.SAME_SPEED:
        sp[2] = t
    return cs


@njit(cache=True, error_model="numpy", inline="always")
def restore(cs, saved):
    """A replayed step starts from the speed estimate of the step's start (kept by
    ``advance``: ``saved`` is the same state, changed in place since)."""
    sp = cs.speed
    sp[0] = sp[3]
    return cs


register_compiled(
    STState,
    trial=trial,
    start_end=start_end,
    commit=commit,
    advance=advance,
    on_failure=on_failure,
    restore=restore,
)

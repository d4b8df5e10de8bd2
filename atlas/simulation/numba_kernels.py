"""The compiled engine: the NumPy reference algorithm (``stepper.NumpyStepper``), operation for
operation, in numba functions (``cache=True``: compiled once per machine, then loaded).

One engine for every lattice's time-domain model (``atlas.lattices.time_domain``): rows of
masses per site, row springs at offsets, intact springs between rows, the breakable bond to the
substrate or between two rows. Its pieces, each a function of named tuples:

- ``Model`` (coefficients, bond states, absorbing layers), ``Load`` (site and per-row forces),
  ``Stopping`` (the run's end and the early-stopping rule), ``Buffers`` (the step's start
  state, the bond elongations), ``Failures`` (the history) and ``Events`` (the failures inside
  one step); the criterion's own state (``atlas.criteria.compiled``: the criterion's trial,
  start and commit steps in its ``_compiled`` module, dispatched on the state's class);
- ``substep`` (velocity Verlet; the branch-free bulk of each row is a tight loop), ``flush``,
  ``elongation`` (what the criterion reads), ``first_root`` (the failure-event location, scan
  + bisection of the cubic Hermite interpolant), ``locate_failures`` (the replay of a step as
  sub-steps ending at the failures), ``break_bond``, ``step`` (one full step), ``run_loop``.

Failure times agree with the NumPy engine to round-off (tests/simulation/
test_simulation_engines.py states the measured differences per criterion). Not compiled (the
NumPy engine runs them): the prescribed-tip mode and snapshots.
Units: as in ``atlas.simulation`` (u_s = 1, spacing 1, v_c = 1).
"""

from __future__ import annotations

import math
import os
import time
from collections import namedtuple
from pathlib import Path

import numpy as np
from numba import njit
from numba.core import caching
from numba.extending import overload

from atlas.criteria import compiled as protocol
from atlas.criteria.compiled import hermite_scalar as _hermite
from atlas.criteria.registry import get_criterion, registered
from atlas.simulation.events import N_BISECT, N_SCAN
from atlas.simulation.model import LatticeModel
from atlas.simulation.settings import SimulationSettings
from atlas.simulation.stepper import finish_result, initial_state, step_for_kernel
from atlas.simulation.stopping import ARREST_EVERY, STOP_REASONS, arrested, settled, stop_parameters


class EngineCacheLocator(caching.InTreeCacheLocator):
    """The engine's numba cache is valid only while every compiled piece it links is: numba
    checks a cached function's own source file only, so a changed criterion kernel
    (``atlas/criteria/_compiled/``), protocol or stopping rule would otherwise run from a stale
    engine. The source stamp of this module's functions covers those files too."""

    DEPENDS = (
        Path(__file__),
        Path(__file__).with_name("stopping.py"),
        Path(__file__).with_name("events.py"),
        *sorted((Path(__file__).parents[1] / "criteria").rglob("*.py")),
    )

    @classmethod
    def from_function(cls, py_func, py_file):
        if os.path.abspath(py_file) != os.path.abspath(__file__):
            return None
        return super().from_function(py_func, py_file)

    def get_source_stamp(self):
        stamps = []
        for path in self.DEPENDS:
            st = os.stat(path)
            stamps.append(caching._hash_source_file(str(path), st.st_mtime, st.st_size))
        return tuple(stamps)


if EngineCacheLocator not in caching.CacheImpl._locator_classes:
    caching.CacheImpl._locator_classes.insert(0, EngineCacheLocator)

_settled = njit(cache=True, error_model="numpy")(settled)  # the NumPy engine's own source, compiled
_arrested = njit(cache=True, error_model="numpy")(arrested)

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

# NONLITERAL: an integer constant passed to a compiled function (directly or in a tuple) is
# typed Literal[int], and numba compiles the callee once for the literal and once more for
# int64 when the variable later unifies: the failure search was compiled twice per criterion
# (a third of the engine's cold compile). np.int64(0) is typed int64 from the start.

#: the lattice laid out on N sites (``LatticeModel``): diag (R, N); row springs as offsets and
#: stiffnesses (R, O), O the most springs of a row (stiffness 0 pads); intact springs within a
#: column (pairs (P, 2) and stiffnesses (P,)); the breakable bond's rows (b = -1: the substrate),
#: stiffness kappa and per-site coupling bondk (N,) (kappa while intact, two-row bonds); the bond
#: states; 1/m per row; the Kelvin-Voigt layer kv (L,) and the ground dashpots (sites (G,),
#: coefficients over the mass (R, G); g_run: the first k of the run g_idx[k:] of consecutive
#: sites, the absorbing layer); reach: the longest spring offset
Model = namedtuple(
    "Model",
    [
        "diag",
        "offsets",
        "stiff",
        "n_springs",
        "pairs",
        "pair_k",
        "bond_a",
        "bond_b",
        "kappa",
        "bondk",
        "intact",
        "inv_mass",
        "kv",
        "g_idx",
        "g_c",
        "g_run",
        "reach",
    ],
)
#: the load: its site, the per-row forces (mutable: the matched tension end raises them), the
#: base forces and whether the tension end is matched
Load = namedtuple("Load", ["site", "force", "base", "matched"])
#: when a run ends: steps, the criterion window, the right end's stop, max failures (0: none),
#: and the early-stopping rule (``atlas.simulation.stopping``)
Stopping = namedtuple(
    "Stopping",
    [
        "n_steps",
        "window",
        "right_stop",
        "max_failures",
        "early",
        "settle_tol",
        "settle_min",
        "quiet_min",
        "u_fail",
        "site",
        "echo0",
        "wave_speed",
    ],
)
#: the Kelvin-Voigt forces (R, L) and the bond elongations w, w' at the step's end and start
#: (N,) (two-row bonds; the substrate bond reads row a itself)
Buffers = namedtuple("Buffers", ["fk", "w", "wv", "w0", "wv0"])
#: the failure history (N,): bond, time, opening, whether a bond behind was still intact
Failures = namedtuple("Failures", ["index", "time", "opening", "ahead"])
#: the failures inside one step: bond, fraction of the step, their order, the crossing bonds
Events = namedtuple("Events", ["bond", "theta", "order", "cross"])


# ---- the equations of motion -------------------------------------------------------------------
def row(x, r):
    """Row r of a per-row array: the array itself when it has one row dimension less (the
    one-row lattices run on 1-D arrays: no view per row and step, which cost more than the
    loops at a small active extent), x[r] otherwise."""
    return x if x.ndim == 1 else x[r]


@overload(row, inline="always", jit_options={"cache": True})
def _row_impl(x, r):
    if x.ndim == 1:
        return lambda x, r: x
    return lambda x, r: x[r]


def rows(x):
    """The number of rows of a per-row array (1 for a 1-D array)."""
    return 1 if x.ndim == 1 else x.shape[0]


@overload(rows, inline="always", jit_options={"cache": True})
def _rows_impl(x):
    if x.ndim == 1:
        return lambda x: 1
    return lambda x: x.shape[0]


@njit(cache=True, error_model="numpy", inline="always")
def _edge_force(u, diag, offsets, stiff, n_off, i):
    """The spring force on mass i of a row near an end (a neighbour missing beyond 0 or N-1).
    Inlined: a call at each end cost ~25 ns of the 0.39 us step at N = 400."""
    N = u.size
    f = diag[i] * u[i]
    for q in range(n_off):
        d = offsets[q]
        k = stiff[q]
        if i >= d:
            f += k * u[i - d]
        if i < N - d:
            f += k * u[i + d]
    return f


@njit(cache=True, error_model="numpy", inline="always")
def _row_springs(u, a, diag, offsets, stiff, n_off, reach, C):
    """a = diag u + sum_d k_d (u_(i-d) + u_(i+d)) on [0, C) of one row. Bulk loops for unit
    nearest springs with and without a second offset (the chains; 1 u = u exactly, so skipping
    the multiplication changes no bit) and for one spring of any stiffness: LLVM vectorises
    them (range(reach, ...) bounds; range(2, N - 2) ran 2.3x slower than a literal offset)."""
    N = u.size
    for i in range(min(reach, C)):
        a[i] = _edge_force(u, diag, offsets, stiff, n_off, i)
    top = min(C, N - reach)
    k1 = stiff[0]
    if n_off == 1 and k1 == 1.0:  # unit springs (the chains, the strip): no multiplications
        for i in range(1, top):
            a[i] = diag[i] * u[i] + u[i - 1] + u[i + 1]
    elif n_off == 1:
        for i in range(1, top):
            a[i] = diag[i] * u[i] + k1 * u[i - 1] + k1 * u[i + 1]
    elif n_off == 2 and offsets[0] == 1 and offsets[1] == 2 and k1 == 1.0:
        k2 = stiff[1]
        for i in range(2, top):
            a[i] = diag[i] * u[i] + u[i - 1] + u[i + 1] + k2 * u[i - 2] + k2 * u[i + 2]
    else:
        for i in range(reach, top):
            a[i] = _edge_force(u, diag, offsets, stiff, n_off, i)
    for i in range(max(top, reach), C):  # the right end's masses (no neighbours beyond N)
        a[i] = _edge_force(u, diag, offsets, stiff, n_off, i)


@njit(cache=True, error_model="numpy")
def _grow_extent(M, us, vs, as_, C):
    """The active extent after a step: C grown by the stencil's reach where the masses just
    below C move (in any row). Every mass i >= C is exactly at rest (u = v = a = 0)."""
    reach = M.reach
    for k in range(1, reach + 1):
        j = C - k
        if j < 0:
            continue
        for r in range(rows(us)):
            ur, vr, ar = row(us, r), row(vs, r), row(as_, r)
            if ur[j] != 0.0 or vr[j] != 0.0 or ar[j] != 0.0:
                return min(ur.size, j + 1 + reach)
    return C


@njit(cache=True, error_model="numpy", _nrt=False)
def substep(M, load, us, vs, as_, u, v, a, fk, h, C):
    """Velocity Verlet of length h from the state (us, vs, as_) into (u, v, a) (the same
    arrays for an in-place step): ``LatticeModel.substep``, the same operations in the same
    order for every mass. Writing the step into the other of two buffers keeps the state at
    the step's start without copying it (a copy per step halved the throughput here).

    Active extent C: the step computes masses [0, C') only, C' = ``_grow_extent``. Masses ahead
    of the precursor get exactly zero in the reference too (0 * diag + 0 + 0), so the result is
    bit for bit the full step's. Returns C'.

    Few arrays per loop: LLVM vectorises these (with run-time alias checks). The kick and the
    drift are one loop (two stores; 0.28 against 0.34 us per substep at 400 masses with the
    layers' passes below); the springs, the load and the layers, the second kick are not
    fused: fusing the springs with the kick ran 2.5x slower, fusing everything 1.4x slower
    (2.7 against 2.0 us per step at N = 2000).

    One row (1-D arrays, the chains): the row's step in one call with its arrays passed one by
    one (``_substep_row``); several rows: ``_substep_rows``. Compiled without reference
    counts (``_nrt=False``, as ``_substep_row``: they return an integer and make no array that
    outlives them): numba counts a reference per array argument on entry and per field taken
    from the model's tuples, each an atomic increment and decrement, measured 21 % of the
    brittle engine's time with every mass moving, 10 % after."""
    if u.ndim == 1:  # a constant of the argument's type: the other branch is not compiled
        return _substep_row(
            us,
            vs,
            as_,
            u,
            v,
            a,
            M.diag,
            M.offsets,
            M.stiff,
            M.n_springs[0],
            M.reach,
            load.site,
            load.force[0],
            M.inv_mass[0],
            M.kv,
            fk,
            M.g_idx,
            M.g_c,
            M.g_run,
            h,
            C,
        )
    return _substep_rows(M, load, us, vs, as_, u, v, a, fk, h, C)


@njit(cache=True, error_model="numpy", inline="always")
def _kv_forces(a, fk, L):
    """The Kelvin-Voigt layer's forces on a: + fk_j on mass j, - fk_j on mass j + 1, one pass
    (each a_j gets + fk_j before - fk_(j-1), the order of the two loops it replaces)."""
    if L > 0:
        a[0] += fk[0]
        for j in range(1, L):
            a[j] = (a[j] + fk[j]) - fk[j - 1]
        a[L] -= fk[L - 1]


@njit(cache=True, error_model="numpy", inline="always")
def _dashpots(v, a, g_idx, g_c, g_run, hh, C):
    """The ground dashpots' implicit half kick of one row: v_i / (1 + hh c), then their force
    on a. The scattered ones (k < g_run) one by one; the run of consecutive sites g_idx[g_run:]
    (the right absorbing layer) as a loop over views of its sites, which LLVM vectorises: its
    ~40 divisions as 5 vector divisions instead of one after the other (each dashpot is on its
    own site: the same operations, the same bits). Sites at or beyond C are at rest (v = 0 /
    (1 + hh c) = 0, a -= c 0): skipped."""
    for k in range(g_run):
        i = g_idx[k]
        if i >= C:
            continue
        vg = v[i] / (1.0 + hh * g_c[k])
        v[i] = vg
        a[i] -= g_c[k] * vg
    if g_run < g_idx.size:
        i0 = g_idx[g_run]
        n = max(min(g_idx.size - g_run, C - i0), 0)
        v_, a_, c_ = v[i0 : i0 + n], a[i0 : i0 + n], g_c[g_run : g_run + n]
        for q in range(n):
            vg = v_[q] / (1.0 + hh * c_[q])
            v_[q] = vg
            a_[q] -= c_[q] * vg


@njit(cache=True, error_model="numpy", _nrt=True)  # not inherited from substep: views per row
def _substep_rows(M, load, us, vs, as_, u, v, a, fk, h, C):
    """``substep`` of several rows: each row's kick, drift and springs, the couplings between
    rows, then each row's loads, dashpots and second kick."""
    R = rows(u)
    C = _grow_extent(M, us, vs, as_, C)
    hh = 0.5 * h
    kv = M.kv
    L = kv.size
    for r in range(R):
        ur, vr, ar, usr, vsr, asr, fkr = (
            row(u, r),
            row(v, r),
            row(a, r),
            row(us, r),
            row(vs, r),
            row(as_, r),
            row(fk, r),
        )
        for i in range(C):  # kick and drift in one pass (see substep)
            vi = vsr[i] + asr[i] * hh
            vr[i] = vi
            ur[i] = usr[i] + vi * h
        for j in range(L):
            fkr[j] = kv[j] * (vr[j + 1] - vr[j])
        _row_springs(
            ur,
            ar,
            row(M.diag, r),
            row(M.offsets, r),
            row(M.stiff, r),
            M.n_springs[r],
            M.reach,
            C,
        )
    if R > 1:
        _couplings(M, u, a, C)
    g_idx = M.g_idx
    for r in range(R):
        ur, vr, ar, fkr, g_c = row(u, r), row(v, r), row(a, r), row(fk, r), row(M.g_c, r)
        ar[load.site] += load.force[r]
        _kv_forces(ar, fkr, L)
        im = M.inv_mass[r]
        if im != 1.0:
            for i in range(C):
                ar[i] *= im
        for i in range(C):
            vr[i] += ar[i] * hh
        _dashpots(vr, ar, g_idx, g_c, M.g_run, hh, C)
    return C


@njit(cache=True, error_model="numpy", _nrt=False)
def _substep_row(
    us,
    vs,
    as_,
    u,
    v,
    a,
    diag,
    offsets,
    stiff,
    n_off,
    reach,
    site,
    fload,
    im,
    kv,
    fk,
    g_idx,
    g_c,
    g_run,
    h,
    C,
):
    """``substep`` of a one-row lattice, its arrays passed one by one (1-D): the multi-row
    step's operations in its order, in one function (measured 0.23 against 0.40 us per step
    at an active extent of 270 masses, the per-row form's fixed cost)."""
    N = u.size
    for k in range(1, reach + 1 if C < N else 1):  # at C = N there is nothing to grow into
        j = C - k
        if j >= 0 and (us[j] != 0.0 or vs[j] != 0.0 or as_[j] != 0.0):
            C = min(N, j + 1 + reach)
            break
    hh = 0.5 * h
    for i in range(C):  # kick and drift in one pass (two stores: still vectorised)
        vi = vs[i] + as_[i] * hh
        v[i] = vi
        u[i] = us[i] + vi * h
    L = kv.size
    for j in range(L):
        fk[j] = kv[j] * (v[j + 1] - v[j])
    _row_springs(u, a, diag, offsets, stiff, n_off, reach, C)
    a[site] += fload
    _kv_forces(a, fk, L)
    if im != 1.0:
        for i in range(C):
            a[i] *= im
    for i in range(C):
        v[i] += a[i] * hh
    _dashpots(v, a, g_idx, g_c, g_run, hh, C)
    return C


@njit(cache=True, error_model="numpy")
def _couplings(M, u, a, C):
    """The intact springs between rows of a column and the two-row bond (its kappa b_i; the
    diagonal holds their -k x_(r,i) terms)."""
    for p in range(M.pair_k.size):
        k = M.pair_k[p]
        ar, us_ = row(a, M.pairs[p, 0]), row(u, M.pairs[p, 1])
        for i in range(C):
            ar[i] += k * us_[i]
        ar, us_ = row(a, M.pairs[p, 1]), row(u, M.pairs[p, 0])
        for i in range(C):
            ar[i] += k * us_[i]
    if M.bond_b >= 0:
        bk = M.bondk
        ar, ub = row(a, M.bond_a), row(u, M.bond_b)
        for i in range(C):
            ar[i] += bk[i] * ub[i]
        ar, ub = row(a, M.bond_b), row(u, M.bond_a)
        for i in range(C):
            ar[i] += bk[i] * ub[i]


@njit(cache=True, error_model="numpy", _nrt=False)
def flush(u, v, a, lo, hi):
    """Set |x| < TINY to 0 on [lo, hi) of every row (see TINY). Without reference counts (as
    ``substep``: it runs every step while the extent grows)."""
    if u.ndim == 1:  # a constant of the argument's type
        _flush_row(u, v, a, lo, hi)
    else:
        for r in range(u.shape[0]):
            _flush_row(u[r], v[r], a[r], lo, hi)


@njit(cache=True, error_model="numpy", inline="always")
def _flush_row(u, v, a, lo, hi):
    for i in range(lo, hi):
        if abs(u[i]) < TINY:
            u[i] = 0.0
        if abs(v[i]) < TINY:
            v[i] = 0.0
        if abs(a[i]) < TINY:
            a[i] = 0.0


@njit(cache=True, error_model="numpy", inline="always")
def elongation(M, x, out, C):
    """The bond elongation the criterion reads: row a itself for the substrate bond (a view),
    x_a - x_b on [0, C) for a two-row bond (into ``out``; zero beyond C, at rest)."""
    if M.bond_b < 0:
        return row(x, M.bond_a)
    xa, xb = row(x, M.bond_a), row(x, M.bond_b)
    for i in range(C):
        out[i] = xa[i] - xb[i]
    return out


@njit(cache=True, error_model="numpy")
def break_bond(M, i, u, a):
    """Bond i fails: its stiffness leaves the diagonal (and the coupling), and its force leaves
    the acceleration computed at this instant."""
    M.intact[i] = False
    ra, rb, kappa = M.bond_a, M.bond_b, M.kappa
    row(M.diag, ra)[i] += kappa
    if rb < 0:
        row(a, ra)[i] += kappa * row(u, ra)[i] * M.inv_mass[ra]
        return
    w = row(u, ra)[i] - row(u, rb)[i]
    row(M.diag, rb)[i] += kappa
    M.bondk[i] = 0.0
    row(a, ra)[i] += kappa * w * M.inv_mass[ra]
    row(a, rb)[i] -= kappa * w * M.inv_mass[rb]


@njit(cache=True, error_model="numpy")
def restore_bond(M, i):
    M.intact[i] = True
    row(M.diag, M.bond_a)[i] -= M.kappa
    if M.bond_b >= 0:
        row(M.diag, M.bond_b)[i] -= M.kappa
        M.bondk[i] = M.kappa


@njit(cache=True, error_model="numpy", inline="always")
def opening(M, u, i):
    """w_i of the state u."""
    if M.bond_b < 0:
        return row(u, M.bond_a)[i]
    return row(u, M.bond_a)[i] - row(u, M.bond_b)[i]


# ---- the failure events ------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def first_root(g0, d0, g1, d1):
    """``events.first_root`` for one event: scan, then bisection of the Hermite cubic."""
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


@njit(cache=True, error_model="numpy", inline="always")
def _crossings(M, g, lo, hc, cross):
    """The intact bonds of [lo, hc) whose functional is >= 0, into ``cross``; their number."""
    n = 0
    for i in range(lo, hc):
        if g[i] >= 0 and M.intact[i]:
            cross[n] = i
            n += 1
    return n


@njit(cache=True, error_model="numpy")
def _sort_events(ev, n_ev):
    """Stable sort of the events by theta into ev.order (ties keep the order of discovery)."""
    order, theta = ev.order, ev.theta
    for e in range(n_ev):
        order[e] = e
    for e in range(1, n_ev):
        key = order[e]
        q = e - 1
        while q >= 0 and theta[order[q]] > theta[key]:
            order[q + 1] = order[q]
            q -= 1
        order[q + 1] = key


@njit(cache=True, error_model="numpy")
def _record_failure(M, load, fails, n_fail, tip, i, tf, u, a):
    """Bond i fails at tf (the state u, a at that instant): history, bond state, the tip (the
    first intact bond), the matched tension end's force. Returns (n_fail, tip)."""
    N = M.intact.size
    fails.ahead[n_fail] = tip < i
    fails.opening[n_fail] = opening(M, u, i)
    break_bond(M, i, u, a)
    fails.index[n_fail] = i
    fails.time[n_fail] = tf
    n_fail += 1
    while tip < N and not M.intact[tip]:
        tip += 1
    if load.matched and n_fail > 10:
        i1 = fails.index[n_fail - 11]
        t1 = fails.time[n_fail - 11]
        if tf > t1:
            for r in range(load.force.size):
                load.force[r] = load.base[r] * (1.0 + min(abs(i - i1) / (tf - t1), 1.0))
    return n_fail, tip


@njit(cache=True, error_model="numpy")
def locate_failures(M, load, cs, g, u, v, a, u0, v0, a0, buf, fails, ev, state, t, dt):
    """Failures inside the step just taken (from u0, v0, a0 to u, v, a; g the criterion's trial
    there, its crossing bonds in ev.cross): each crossing bond's failure time by the first root
    of the Hermite cubic of its functional, the step replayed from its start as sub-steps ending
    at the failures, and the failures that replay induces found by iterating. ``state``: (n_cross,
    n_fail, tip, lo, hi, C). Returns (cs, n_fail, tip, C)."""
    n_cross, n_fail, tip, lo, hi, C = state
    n_ev = np.int64(0)  # not a literal 0: see NONLITERAL
    placed_n = -1
    placed_tip = 0
    cs0 = cs  # the criterion state at the step's start (a replay restores from it)
    w0 = elongation(M, u0, buf.w0, C)
    wv0 = elongation(M, v0, buf.wv0, C)
    w = elongation(M, u, buf.w, C)
    wv = elongation(M, v, buf.wv, C)
    while n_cross > 0:
        theta_max = -1.0
        for e in range(n_ev):
            if ev.theta[e] > theta_max:
                theta_max = ev.theta[e]
        n_before = n_ev
        for c in range(n_cross):
            i = ev.cross[c]
            known = False
            for e in range(n_before):
                if ev.bond[e] == i:
                    known = True
                    break
            if known:
                continue
            g0, d0, d1 = protocol.start_end(cs, i, w0, wv0, w, wv, dt)
            th = first_root(g0, d0, g[i], d1)
            if n_before > 0 and th < theta_max:
                th = theta_max
            ev.bond[n_ev] = i
            ev.theta[n_ev] = th
            n_ev += 1
        if n_ev == n_before:
            break
        if placed_n >= 0:  # undo the failures placed by the previous pass
            for f in range(placed_n, n_fail):
                restore_bond(M, fails.index[f])
            n_fail = placed_n
            tip = placed_tip
        placed_n = n_fail
        placed_tip = tip
        cs = protocol.restore(cs, cs0)
        _sort_events(ev, n_ev)
        # replay the step as sub-steps ending at the failures
        for r in range(rows(u)):
            ur, vr, ar = row(u, r), row(v, r), row(a, r)
            u0r, v0r, a0r = row(u0, r), row(v0, r), row(a0, r)
            for i in range(C):
                ur[i] = u0r[i]
                vr[i] = v0r[i]
                ar[i] = a0r[i]
        done = 0.0
        for e in range(n_ev):
            th = ev.theta[ev.order[e]]
            i = ev.bond[ev.order[e]]
            if th > done:
                C = substep(M, load, u, v, a, u, v, a, buf.fk, (th - done) * dt, C)
                done = th
            tf = t + th * dt
            n_fail, tip = _record_failure(M, load, fails, n_fail, tip, i, tf, u, a)
            cs = protocol.on_failure(cs, i, tf, fails.index, fails.time, n_fail)
        if done < 1.0:
            C = substep(M, load, u, v, a, u, v, a, buf.fk, (1.0 - done) * dt, C)
        hc = min(hi, C)
        w = elongation(M, u, buf.w, C)
        wv = elongation(M, v, buf.wv, C)
        gmax, g = protocol.trial(cs, lo, hc, C, w)
        n_cross = _crossings(M, g, lo, hc, ev.cross) if hc > lo and gmax >= 0 else 0
    return cs, n_fail, tip, C


# ---- the run -------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def run_loop(M, load, stop, cs, u, v, a, u0, v0, a0, buf, fails, ev, n0, dt, C):
    """Every step of the run: advance the criterion, step the lattice (into the spare buffers
    u0, v0, a0: after the swap they hold the step's start), flush, the criterion's trial on the
    window [tip, tip + window) and the failures it finds, commit, the stopping rules.
    Returns (cs, n_fail, t, beyond, mass_steps, u, v, stop code, active mass-steps)."""
    N = M.intact.size
    n_fail = np.int64(0)  # not a literal 0 (NONLITERAL)
    n_checked = 0
    active_steps = 0
    code = 0  # index into stopping.STOP_REASONS
    tip = n0
    t = 0.0
    beyond = 0.0
    mass_steps = 0
    for step in range(stop.n_steps):
        lo = tip
        hi = min(N, lo + stop.window)
        cs = protocol.advance(cs, t + dt)
        C = substep(M, load, u, v, a, u0, v0, a0, buf.fk, dt, C)
        active_steps += C
        u, u0 = u0, u
        v, v0 = v0, v
        a, a0 = a0, a
        if step % FLUSH_EVERY == 0:
            flush(u, v, a, np.int64(0), C)  # NONLITERAL
        elif C < N:  # the band guards the extent's growth: at C = N there is none (see TINY)
            flush(u, v, a, max(C - FLUSH_BAND, 0), C)
        w = elongation(M, u, buf.w, C)
        if hi < N and step % 50 == 0:
            m = 0.0
            for i in range(hi, C):  # at rest beyond C
                x = abs(w[i])
                if x > m:
                    m = x
            beyond = max(beyond, m)
        # the criterion on [lo, hc): a bond at rest that has never moved keeps its initial
        # criterion state in the reference too (g = u - u_s, the window sums and the damage of
        # u = 0 do not change), so skipping it is exact
        hc = min(hi, C)
        gmax, g = protocol.trial(cs, lo, hc, C, w)
        n_cross = np.int64(0)  # NONLITERAL
        if hc > lo and gmax >= 0:
            n_cross = _crossings(M, g, lo, hc, ev.cross)
        if n_cross > 0:
            cs, n_fail, tip, C = locate_failures(
                M,
                load,
                cs,
                g,
                u,
                v,
                a,
                u0,
                v0,
                a0,
                buf,
                fails,
                ev,
                (n_cross, n_fail, tip, lo, hi, C),
                t,
                dt,
            )
            w = elongation(M, u, buf.w, C)
        cs = protocol.commit(cs, lo, hi, C, w)
        t = (step + 1) * dt
        mass_steps += N
        if tip >= stop.right_stop:
            code = 1
            break
        if stop.max_failures > 0 and n_fail >= stop.max_failures:
            code = 2
            break
        if stop.early:  # atlas.simulation.stopping, the same checks at the same steps as NumPy
            if n_fail > n_checked and n_fail >= stop.settle_min:
                n_checked = n_fail
                if _settled(
                    fails.index, fails.time, n_fail, stop.settle_tol, stop.echo0, stop.wave_speed
                ):
                    code = 3
                    break
            if (step + 1) % ARREST_EVERY == 0 and _arrested(
                t,
                fails.time,
                n_fail,
                w,
                elongation(M, v, buf.wv, C),
                M.intact,
                tip,
                stop.site,
                stop.quiet_min,
                stop.u_fail,
                stop.wave_speed,
            ):
                code = 4
                break
    return cs, n_fail, t, beyond, mass_steps, u, v, code, active_steps


# ---- from the settings -------------------------------------------------------------------------
def compiled_model(model: LatticeModel) -> Model:
    """The compiled engine's ``Model`` of a ``LatticeModel`` (the same arrays: the engine
    changes its bond states and diagonal in place)."""
    R = model.rows
    O = max(len(s) for s in model.springs)
    offsets = np.ones((R, O), dtype=np.int64)
    stiff = np.zeros((R, O))
    n_springs = np.zeros(R, dtype=np.int64)
    for r, row in enumerate(model.springs):
        for d, k in row:
            if k == 0.0:
                continue  # a spring of stiffness 0 is none (stiffness 0 pads the table)
            offsets[r, n_springs[r]], stiff[r, n_springs[r]] = d, k
            n_springs[r] += 1
    pairs = np.array([(p, q) for p, q, _ in model.couplings], dtype=np.int64).reshape(-1, 2)
    pair_k = np.array([k for _, _, k in model.couplings], dtype=float)
    one = _one_row  # the one-row lattices run on 1-D arrays (``row``)
    return Model(
        one(model.diag),
        one(offsets),
        one(stiff),
        n_springs,
        pairs,
        pair_k,
        int(model.bond_a),
        -1 if model.bond_b is None else int(model.bond_b),
        float(model.kappa),
        model.bondk,
        model.intact,
        np.asarray(model.inv_mass, dtype=float),
        model.kv,
        model.ground_index,
        one(np.ascontiguousarray(model.ground_coef)),
        _run_start(model.ground_index),
        int(offsets.max()),
    )


def _run_start(idx):
    """The first k from which idx[k:] are consecutive sites (idx.size when it is empty)."""
    k = idx.size
    while k > 0 and (k == idx.size or idx[k - 1] == idx[k] - 1):
        k -= 1
    return k if idx.size else 0


def _one_row(x):
    """x[0] (a view: the engine changes it in place) for an array of one row, else x."""
    return x[0] if x.shape[0] == 1 else x


def _initial_extent(u, v, a):
    """1 + the last site where some row is not exactly at rest (0 if none)."""
    nz = np.flatnonzero(np.any((u != 0.0) | (v != 0.0) | (a != 0.0), axis=0))
    return int(nz[-1]) + 1 if nz.size else 0


def run_numba(s: SimulationSettings, kernel, past=None):
    """Run one simulation with the compiled engine (``s.dt`` already fits the kernel);
    ``past(t, n)``: the bond elongations before t = 0 (``atlas.criteria.kernels``), None: rest."""
    N, dt = s.n_masses, s.dt
    model = LatticeModel.from_settings(s)
    u, v = initial_state(s)
    a = model.initial_acceleration(u, v)
    cs = kernel.compiled_state(N, model.elongation(u, np.empty(N)), dt, past)
    M = compiled_model(model)
    load = Load(int(model.load_site), model.load_force, model.base_force, bool(model.matched))
    quiet_min, u_fail, site_stop, echo0, c_w = stop_parameters(s, kernel)
    stop = Stopping(
        int(math.ceil(s.steps_end / dt - 1e-9)),
        N if s.window is None else int(s.window),
        N - s.right_layer - s.stop_margin,
        int(s.max_failures or 0),
        bool(s.early_stop),
        float(s.settle_tol),
        int(s.settle_min_failures),
        quiet_min,
        u_fail,
        site_stop,
        echo0,
        c_w,
    )
    # the spare buffers: zero beyond the active extent like the state (see substep)
    shape = u.shape
    spare = (np.zeros(shape), np.zeros(shape), np.zeros(shape))
    buf = Buffers(
        _one_row(np.empty((shape[0], model.kv.size))),
        np.zeros(N),
        np.zeros(N),
        np.zeros(N),
        np.zeros(N),
    )
    fails = Failures(
        np.empty(N, dtype=np.int64), np.empty(N), np.empty(N), np.zeros(N, dtype=np.bool_)
    )
    ev = Events(
        np.empty(N, dtype=np.int64),
        np.empty(N),
        np.empty(N, dtype=np.int64),
        np.empty(N, dtype=np.int64),
    )
    extent = _initial_extent(u, v, a)
    wall0 = time.perf_counter()
    cpu0 = time.process_time()
    state = tuple(_one_row(x) for x in (u, v, a, *spare))
    cs, n, t, beyond, mass_steps, u, v, code, active = run_loop(
        M, load, stop, cs, *state, buf, fails, ev, s.n0, dt, extent
    )
    wall = time.perf_counter() - wall0
    cpu = time.process_time() - cpu0
    return finish_result(
        s,
        kernel,
        list(fails.index[:n]),
        list(fails.time[:n]),
        list(fails.opening[:n]),
        list(fails.ahead[:n]),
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
        stop_reason=STOP_REASONS[code],
        active_mass_steps=int(active),
        cpu=cpu,
        past=past is not None,
    )


def compile_all() -> None:
    """Compile (or load from the cache) the engine for every registered criterion with a
    compiled kernel: a tiny run of each at its ``kernel_example()``."""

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


@njit(cache=True, error_model="numpy")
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

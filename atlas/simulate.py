"""Time-domain simulation of Slepyan's chain: the direct check of the steady-state atlas.

Units: lattice spacing 1, k = M = 1, v_c = 1; times (t, dt, tau, D) in units of 1/v_c;
displacements in units of the static strength u_s (the simulator uses u_s = 1, so forces are
F/(k u_s) and openings are u/u_s).

Equation of motion (paper eq:dorig, k = M = 1)::

    u_i'' = u_{i+1} + u_{i-1} - 2 u_i - b_i u_i,

with b_i = 1 while the bond of mass i to the substrate is intact and 0 after it fails. The crack
runs to the right; masses 0 .. n0-1 start detached.

Integrator: velocity Verlet (kick-drift-kick) with step ``dt``. A step in which some bond fails is
redone as sub-steps that end exactly at the interpolated failure times (cubic Hermite in the
criterion's functional, using its exact time derivative), so the bond force acts for precisely
the part of the step before failure. The grid of full steps stays uniform, which keeps the
incubation-time ring buffer exact.

Criteria (``criterion=``):

- ``brittle``: u_i >= u_s (eq:idbrit0).
- ``incubation``: (1/tau) int_{t-tau}^{t} u_i dtheta >= u_s (eq:itor0), trapezoidal window sum
  kept in a ring buffer and updated in O(1) per bond per step. ``incubation_reintegrate`` is the
  reference implementation that re-sums the whole window every step (for the benchmark).
- ``incubation_pseudo``: u_i >= u_s / Psi(v~, tau) (the paper's second scheme, eq:uous), with v~
  from the last two failures and Psi a callable supplied by the caller.
- ``tuler_butcher``: int H(u - u_s) (u/u_s - 1)^2 dt >= D (eq:TBcrit0), trapezoidal, O(1).

Loads (``load=``):

- ``remote_point_force``: constant force F at mass ``load_site`` on the detached chain, a dashpot of
  impedance sqrt(kM) = 1 at the left end absorbs the half of the load wave that runs left.
- ``far_field_tension``: force F at the free left end (mass 0).
- ``incident_wave``: dashpot end (impedance 1) fed by a step wave of strain a = ``force``: the end
  mass gets the force 2a - u_0', which is exactly what a semi-infinite string carrying the
  incoming wave a(t - x) exerts (non-reflecting for the outgoing waves).

Absorbing layers: a graded Kelvin-Voigt layer (inter-mass dashpots, which do not act on a uniform
motion or a uniform strain, so the load is not disturbed) at the left end, against the waves
radiated behind the tip; graded dashpots to the substrate at the right end, where the intact
chain is at rest.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "CRITERIA",
    "LOADS",
    "REGIMES",
    "SimulationResult",
    "simulate_chain",
    "crack_observables",
    "single_bond_failure_time",
    "static_initial_state",
    "bench_simulation",
]

CRITERIA = (
    "brittle",
    "incubation",
    "incubation_reintegrate",
    "incubation_pseudo",
    "tuler_butcher",
)
LOADS = ("remote_point_force", "far_field_tension", "incident_wave")
REGIMES = ("steady", "clustered", "arrested", "ahead")

_U_S = 1.0  # static strength; the simulator works in units of u_s


# ----------------------------------------------------------------------------------------------
# Interpolation of a failure inside a step
# ----------------------------------------------------------------------------------------------
def _hermite(theta, g0, d0, g1, d1):
    """Cubic Hermite interpolant on [0, 1]; d0, d1 are derivatives times the step."""
    t2 = theta * theta
    t3 = t2 * theta
    return (
        (2 * t3 - 3 * t2 + 1) * g0
        + (t3 - 2 * t2 + theta) * d0
        + (-2 * t3 + 3 * t2) * g1
        + (t3 - t2) * d1
    )


def _first_root(g0, d0, g1, d1, n_scan=16, n_bisect=50):
    """First theta in [0, 1] where the Hermite cubic through (g0, d0), (g1, d1) reaches 0.

    Vectorised over events. g0 < 0 <= g1 is the usual case; g0 >= 0 gives theta = 0. A scan
    over ``n_scan`` sub-intervals finds the first sign change (the cubic may overshoot), then
    bisection refines it to ~1e-15.
    """
    g0, d0, g1, d1 = (np.atleast_1d(np.asarray(x, dtype=float)) for x in (g0, d0, g1, d1))
    theta = np.zeros_like(g0)
    todo = g0 < 0
    if not np.any(todo):
        return theta
    grid = np.linspace(0.0, 1.0, n_scan + 1)
    vals = _hermite(grid[None, :], g0[:, None], d0[:, None], g1[:, None], d1[:, None])
    vals[:, -1] = np.maximum(vals[:, -1], 0.0)  # g1 >= 0 by construction of the event
    hit = vals >= 0
    first = np.argmax(hit, axis=1)  # first grid point with g >= 0 (>= 1 where todo)
    lo = grid[np.maximum(first - 1, 0)]
    hi = grid[first]
    for _ in range(n_bisect):
        mid = 0.5 * (lo + hi)
        pos = _hermite(mid, g0, d0, g1, d1) >= 0
        hi = np.where(pos, mid, hi)
        lo = np.where(pos, lo, mid)
    theta[todo] = hi[todo]
    return theta


# ----------------------------------------------------------------------------------------------
# Criterion kernels: trial value at the end of a step, commit, derivative for interpolation
# ----------------------------------------------------------------------------------------------
class _Brittle:
    """g = u - u_s (eq:idbrit0)."""

    name = "brittle"

    def __init__(self, n, u_init, dt):
        self.thr = _U_S

    def trial(self, u, v, lo, hi):
        return u[lo:hi] - self.thr

    def start(self, idx, u0, v0, dt):
        return u0[idx] - self.thr, v0[idx] * dt

    def end_deriv(self, idx, u, v, dt):
        return v[idx] * dt

    def commit(self, u, v, lo, hi):
        pass

    def on_failure(self, i, t, history):
        pass


class _Pseudo(_Brittle):
    """g = u - u_s/Psi(v~, tau): the paper's pseudo-instantaneous IT scheme (eq:uous).

    v~ = (i_last - i_prev)/(t_last - t_prev) from the last two failures. Until two failures have
    happened beyond the initial crack the threshold is u_s (the brittle limit, tau -> 0 in
    eq:itchain). v~ is clipped to [v_lo, v_hi] of the tabulated Psi; where Psi <= psi_floor the
    steady state does not exist and the threshold is u_s/psi_floor (practically no failure).
    """

    name = "incubation_pseudo"

    def __init__(self, n, u_init, dt, psi_table, psi_floor=1e-3):
        self.vgrid, self.psigrid = psi_table
        self.psi_floor = psi_floor
        self.thr = _U_S

    def on_failure(self, i, t, history):
        if len(history) < 2:
            return
        (i1, t1), (i2, t2) = history[-2], history[-1]
        if t2 <= t1:
            return  # simultaneous failures: keep the previous estimate
        vt = abs(i2 - i1) / (t2 - t1)
        vt = min(max(vt, self.vgrid[0]), self.vgrid[-1])
        p = float(np.interp(vt, self.vgrid, self.psigrid))
        self.thr = _U_S / max(p, self.psi_floor)


class _Incubation:
    """g = (1/tau) int_{t-tau}^{t} u dtheta - u_s (eq:itor0), ring buffer, O(1) per bond per step.

    The window [t - tau, t] holds m + 1 grid samples (tau = m dt); the trapezoidal integral is
    dt (S - (u(t) + u(t - tau))/2), S the sum of the m + 1 samples, updated by adding the newest
    sample and dropping the oldest. The history before t = 0 is the initial state (the chain was
    at rest there forever). S is re-summed every ``resum`` steps to keep round-off bounded.
    """

    name = "incubation"
    reintegrate = False

    def __init__(self, n, u_init, dt, tau, resum=4096):
        m = int(round(tau / dt))
        if m < 1 or abs(m * dt - tau) > 1e-9 * max(tau, 1.0):
            raise ValueError(f"tau={tau} must be a positive multiple of dt={dt}")
        self.m, self.tau, self.dt = m, tau, dt
        self.R = m + 1
        self.buf = np.tile(np.asarray(u_init, dtype=float), (self.R, 1))
        self.S = self.R * np.asarray(u_init, dtype=float)
        self.k = 0  # row of the newest sample
        self.resum, self.count = resum, 0
        self.g = self._value(self.S, u_init, self.buf[(self.k + 1) % self.R])
        self._Snew = None

    def _value(self, S, u_new, u_old):
        return (self.dt * (S - 0.5 * (u_new + u_old))) / self.tau - _U_S

    def trial(self, u, v, lo, hi):
        out_row = self.buf[(self.k + 1) % self.R, lo:hi]  # sample t_{n-m}, leaves the window
        end_row = self.buf[(self.k + 2) % self.R, lo:hi]  # sample t_{n+1-m} = t_{n+1} - tau
        un = u[lo:hi]
        if self.reintegrate:
            # reference: re-sum the whole window every step, O(m) per bond
            S_new = self.buf[:, lo:hi].sum(axis=0) - out_row + un
        else:
            S_new = self.S[lo:hi] - out_row + un
        self._Snew = (lo, hi, S_new)
        return self._value(S_new, un, end_row)

    def start(self, idx, u0, v0, dt):
        # value and derivative at t_n from the committed window: d/dt = (u(t) - u(t - tau))/tau
        u_old = self.buf[(self.k + 1) % self.R, idx]
        return self.g[idx], (u0[idx] - u_old) / self.tau * dt

    def end_deriv(self, idx, u, v, dt):
        return (u[idx] - self.buf[(self.k + 2) % self.R, idx]) / self.tau * dt

    def commit(self, u, v, lo, hi):
        lo_t, hi_t, S_new = self._Snew
        assert (lo_t, hi_t) == (lo, hi)
        k1 = (self.k + 1) % self.R
        end_row = self.buf[(self.k + 2) % self.R, lo:hi]
        self.g[lo:hi] = self._value(S_new, u[lo:hi], end_row)
        self.buf[k1, lo:hi] = u[lo:hi]
        self.S[lo:hi] = S_new
        self.k = k1
        self.count += 1
        if not self.reintegrate and self.count % self.resum == 0:
            self.S[lo:hi] = self.buf[:, lo:hi].sum(axis=0)

    def on_failure(self, i, t, history):
        pass


class _IncubationReintegrate(_Incubation):
    name = "incubation_reintegrate"
    reintegrate = True


class _TulerButcher:
    """g = int_0^t H(u - u_s)(u/u_s - 1)^2 dtheta - D (eq:TBcrit0), trapezoidal, O(1)."""

    name = "tuler_butcher"

    def __init__(self, n, u_init, dt, D):
        self.D, self.dt = D, dt
        self.dmg = np.zeros(n)
        self.rate = self._rate(np.asarray(u_init, dtype=float))
        self._new = None

    @staticmethod
    def _rate(u):
        r = np.maximum(u / _U_S - 1.0, 0.0)
        return r * r

    def trial(self, u, v, lo, hi):
        r = self._rate(u[lo:hi])
        d = self.dmg[lo:hi] + (0.5 * self.dt) * (self.rate[lo:hi] + r)
        self._new = (lo, hi, r, d)
        return d - self.D

    def start(self, idx, u0, v0, dt):
        return self.dmg[idx] - self.D, self.rate[idx] * dt

    def end_deriv(self, idx, u, v, dt):
        return self._rate(u[idx]) * dt

    def commit(self, u, v, lo, hi):
        lo_t, hi_t, r, d = self._new
        assert (lo_t, hi_t) == (lo, hi)
        self.rate[lo:hi] = r
        self.dmg[lo:hi] = d

    def on_failure(self, i, t, history):
        pass


def _tabulate_psi(psi, tau, v_lo=0.02, v_hi=0.98, n=400):
    """Tabulate Psi(v, tau) once, so the pseudo scheme interpolates instead of calling the atlas."""
    vg = np.linspace(v_lo, v_hi, n)
    try:
        p = np.asarray(psi(vg, tau), dtype=float).reshape(-1)
        if p.size != vg.size:
            raise ValueError
    except (ValueError, TypeError):
        p = np.array([float(np.squeeze(psi(float(x), tau))) for x in vg])
    p = np.where(np.isfinite(p), p, 0.0)
    return vg, p


# ----------------------------------------------------------------------------------------------
# Result and observables
# ----------------------------------------------------------------------------------------------
@dataclass
class SimulationResult:
    """Failure history and final state of one run (units: u_s, 1/v_c, lattice spacing)."""

    fail_index: np.ndarray  # bond (mass) index of each failure, in order of failure time
    fail_time: np.ndarray  # failure time, 1/v_c
    opening: np.ndarray  # u_i at failure, u_s
    ahead: np.ndarray  # bool: a bond to the left was still intact at that failure
    t_end: float
    u: np.ndarray  # displacements at t_end
    v: np.ndarray  # velocities at t_end
    intact: np.ndarray  # bool bond states at t_end
    settings: dict = field(default_factory=dict)
    wall_time: float = 0.0
    mass_steps: int = 0

    def observables(self, **kw) -> dict:
        return crack_observables(
            self.fail_index, self.fail_time, self.t_end, ahead=self.ahead, opening=self.opening, **kw
        )


def crack_observables(
    fail_index,
    fail_time,
    t_end,
    *,
    ahead=None,
    opening=None,
    fit_fraction=0.5,
    steady_tol=0.02,
    min_failures=8,
) -> dict:
    """Crack speed and regime from a failure history.

    speed: slope of a least-squares line of failure index against failure time over the last
    ``fit_fraction`` of the failures (the steady part). speed_spread: speed times the relative
    standard deviation of the failure intervals in that window (~ the std of the local speed).
    regime:
      ``arrested``  fewer than ``min_failures`` failures, or no failure during the last quarter of
                    the run or for more than 10 mean intervals;
      ``ahead``     some failure in the window happened while a bond to its left was intact;
      ``steady``    relative spread of the intervals below ``steady_tol``;
      ``clustered`` otherwise (alternating/periodic or irregular intervals; the mean speed is
                    still the fitted one).
    """
    idx = np.asarray(fail_index, dtype=float)
    t = np.asarray(fail_time, dtype=float)
    out = dict(speed=np.nan, speed_spread=np.nan, regime="arrested", n_fit=0, interval_cv=np.nan,
               opening=np.nan, n_failures=int(t.size))
    if t.size < min_failures:
        return out
    n_fit = max(int(math.ceil(fit_fraction * t.size)), 4)
    sl = slice(t.size - n_fit, t.size)
    tf, xf = t[sl], idx[sl]
    A = np.vstack([tf, np.ones_like(tf)]).T
    speed = float(np.linalg.lstsq(A, xf, rcond=None)[0][0])
    order = np.argsort(xf, kind="stable")
    # intervals between successive bonds (by position), robust to out-of-order failures
    dtv = np.diff(tf[order])
    mean_dt = float(np.mean(dtv)) if dtv.size else np.nan
    cv = float(np.std(dtv) / mean_dt) if dtv.size and mean_dt > 0 else np.inf
    out.update(speed=speed, speed_spread=abs(speed) * cv, n_fit=n_fit, interval_cv=cv)
    if opening is not None:
        out["opening"] = float(np.mean(np.asarray(opening)[sl]))
    quiet = t_end - t[-1]
    if speed <= 0 or quiet > max(0.25 * t_end, 10.0 * (mean_dt if np.isfinite(mean_dt) else 0)):
        out["regime"] = "arrested"
        out["speed"] = speed if speed > 0 else 0.0
        return out
    if ahead is not None and np.any(np.asarray(ahead)[sl]):
        out["regime"] = "ahead"
    elif cv < steady_tol:
        out["regime"] = "steady"
    else:
        out["regime"] = "clustered"
    return out


# ----------------------------------------------------------------------------------------------
# Initial state
# ----------------------------------------------------------------------------------------------
def static_initial_state(n_masses: int, n0: int, force: float) -> np.ndarray:
    """Static equilibrium of the pre-cracked chain under a force at its free left end.

    Solves the tridiagonal system (2 + b_i) u_i - u_{i-1} - u_{i+1} = F delta_{i0}, free left end
    (mass 0 has one neighbour), fixed beyond the right end. The tip displacement is
    F/((1 + sqrt 5)/2) for a long chain (the static lattice-trapping value).
    """
    from scipy.linalg import solve_banded

    b = np.zeros(n_masses)
    b[n0:] = 1.0
    diag = 2.0 + b
    diag[0] -= 1.0  # free end
    ab = np.zeros((3, n_masses))
    ab[0, 1:] = -1.0
    ab[1] = diag
    ab[2, :-1] = -1.0
    rhs = np.zeros(n_masses)
    rhs[0] = force
    return solve_banded((1, 1), ab, rhs)


# ----------------------------------------------------------------------------------------------
# The simulator
# ----------------------------------------------------------------------------------------------
def _check(name, value, lo, hi, *, lo_open=False, integer=False):
    ok = np.isfinite(value) and (value > lo if lo_open else value >= lo) and value <= hi
    if integer:
        ok = ok and float(value).is_integer()
    if not ok:
        br = "(" if lo_open else "["
        raise ValueError(f"{name}={value!r} out of range: valid {br}{lo}, {hi}]")


def simulate_chain(
    force: float,
    *,
    criterion: str = "brittle",
    load: str = "remote_point_force",
    tau: float | None = None,
    D: float | None = None,
    psi: Callable | None = None,
    n_masses: int = 2000,
    n0: int = 200,
    load_site: int | None = None,
    dt: float = 0.01,
    t_end: float | None = None,
    max_failures: int | None = None,
    stop_margin: int = 80,
    left_layer: int = 0,
    left_layer_strength: float = 0.5,
    right_layer: int = 40,
    right_layer_strength: float = 0.5,
    initial: str = "rest",
    prescribed_speed: float | None = None,
    prescribed_start: float | None = None,
    window: int | None = None,
    snapshot_times=(),
) -> SimulationResult:
    """Simulate the chain (eq:dorig) with a running crack and return the failure history.

    Parameters
    ----------
    force : float
        F/(k u_s) for ``remote_point_force`` and ``far_field_tension``; the strain amplitude
        a/u_s of the incident step wave for ``incident_wave`` (reported as force = k a).
    criterion : {"brittle", "incubation", "incubation_reintegrate", "incubation_pseudo",
        "tuler_butcher"}
    load : {"remote_point_force", "far_field_tension", "incident_wave"}
    tau : float
        Incubation time (1/v_c) for the incubation criteria; must be a multiple of dt for the
        integral form (dt is reduced to tau/ceil(tau/dt) automatically).
    D : float
        Tuler-Butcher damage threshold (1/v_c).
    psi : callable
        ``psi(v, tau)`` (e.g. ``atlas.psi``) for ``incubation_pseudo``; tabulated once.
    n_masses, n0 : int
        Chain length and number of initially broken bonds (masses 0 .. n0-1 detached).
    load_site : int
        Mass carrying the point force (remote_point_force); default n0 // 2.
    dt : float
        Verlet step (1/v_c), in (0, 0.1].
    t_end : float
        Simulated time; default: until the tip is ``stop_margin`` masses from the right layer
        or t = 4 n_masses.
    max_failures : int
        Stop after this many failures (beyond the initial crack).
    left_layer, left_layer_strength : int, float
        Graded Kelvin-Voigt absorbing layer of that many masses at the left end; the inter-mass
        dashpot coefficient grows quadratically to ``left_layer_strength`` at mass 0.
    right_layer, right_layer_strength : int, float
        Graded dashpots to the substrate over the last ``right_layer`` masses.
    initial : {"rest", "static"}
        Chain at rest with zero displacement, or (far_field_tension only) at rest in the static
        equilibrium under F with the initial crack (see ``static_initial_state``).
    prescribed_speed : float
        If given, the criterion is ignored and bond i fails at
        t_i = prescribed_start + (i - n0)/prescribed_speed (prescribed-tip mode).
    prescribed_start : float
        Time of the first prescribed failure; default: the arrival time of the load wave at the
        tip (n0 - load_site for the point force, n0 for the end loads).
    window : int
        Criterion work is done on the bonds [tip, tip + window) only (tip = first intact bond);
        default: all intact bonds. With a window, bonds further ahead are assumed to carry no
        history (exact when the intact chain ahead is at rest).
    snapshot_times : sequence of float
        Times (rounded to the grid) at which u is recorded in ``settings["snapshots"]``.

    Returns
    -------
    SimulationResult

    Notes
    -----
    Velocity Verlet; ground dashpots are implicit (exact for the diagonal term), Kelvin-Voigt
    dashpots use the half-step velocity. A step in which bonds fail is redone as sub-steps ending
    at the failure times found by cubic Hermite interpolation of the criterion functional g
    (g = u - u_s, the window mean - u_s, or the damage - D) with its exact time derivative;
    failures induced within the same step are found by iterating.
    """
    if criterion not in CRITERIA:
        raise ValueError(f"criterion={criterion!r}: valid {CRITERIA}")
    if load not in LOADS:
        raise ValueError(f"load={load!r}: valid {LOADS}")
    _check("force", force, 0.0, 1e6)
    _check("n_masses", n_masses, 50, 10**7, integer=True)
    _check("n0", n0, 1, n_masses - 10, integer=True)
    _check("dt", dt, 0.0, 0.1, lo_open=True)
    if initial not in ("rest", "static"):
        raise ValueError(f"initial={initial!r}: valid ('rest', 'static')")
    if initial == "static" and load != "far_field_tension":
        raise ValueError("initial='static' is only defined for load='far_field_tension'")
    N, n0 = int(n_masses), int(n0)
    if criterion in ("incubation", "incubation_reintegrate", "incubation_pseudo"):
        if tau is None:
            raise ValueError(f"tau is required for criterion={criterion!r}: valid (0, 1e3]")
        _check("tau", tau, 0.0, 1e3, lo_open=True)
    if criterion in ("incubation", "incubation_reintegrate"):
        dt = tau / math.ceil(tau / dt - 1e-9)  # tau must be a whole number of steps
    if criterion == "tuler_butcher":
        if D is None:
            raise ValueError("D is required for criterion='tuler_butcher': valid (0, 1e3]")
        _check("D", D, 0.0, 1e3, lo_open=True)
    if criterion == "incubation_pseudo" and psi is None and prescribed_speed is None:
        raise ValueError("psi (callable psi(v, tau)) is required for criterion='incubation_pseudo'")
    if load == "remote_point_force":
        load_site = n0 // 2 if load_site is None else int(load_site)
        _check("load_site", load_site, 0, n0 - 1, integer=True)
    if prescribed_speed is not None:
        _check("prescribed_speed", prescribed_speed, 0.0, 1.0, lo_open=True)
    _check("left_layer", left_layer, 0, n0, integer=True)
    _check("right_layer", right_layer, 0, N - n0 - 1, integer=True)

    # ---- state -------------------------------------------------------------------------------
    intact = np.zeros(N, dtype=bool)
    intact[n0:] = True
    diag = -(2.0 + intact.astype(float))  # u_i'' = diag_i u_i + u_{i-1} + u_{i+1} + ...
    free_left = load == "far_field_tension"
    if free_left or load in ("remote_point_force", "incident_wave"):
        diag[0] += 1.0  # mass 0 has no left neighbour (free end, or the end of the dashpot chain)
    u = static_initial_state(N, n0, force) if initial == "static" else np.zeros(N)
    v = np.zeros(N)

    f_site, f_val = 0, 0.0
    ground = {}  # index -> dashpot coefficient to the substrate (implicit)
    if load == "remote_point_force":
        f_site, f_val = load_site, float(force)
        ground[0] = 1.0
    elif load == "far_field_tension":
        f_site, f_val = 0, float(force)
    else:  # incident_wave: force 2a - u_0' on mass 0
        f_site, f_val = 0, 2.0 * float(force)
        ground[0] = 1.0
    if right_layer > 0:
        x = (np.arange(N - right_layer, N) - (N - right_layer) + 1) / right_layer
        for i, c in zip(range(N - right_layer, N), right_layer_strength * x**2, strict=True):
            ground[i] = ground.get(i, 0.0) + float(c)
    g_idx = np.array(sorted(ground), dtype=int)
    g_c = np.array([ground[i] for i in g_idx])
    # Kelvin-Voigt layer: dashpot between masses j and j+1 for j < left_layer
    if left_layer > 0:
        kv = left_layer_strength * ((left_layer - np.arange(left_layer)) / left_layer) ** 2
    else:
        kv = np.zeros(0)
    L = int(left_layer)

    def forces(uu, vh, out):
        np.multiply(diag, uu, out=out)
        out[1:] += uu[:-1]
        out[:-1] += uu[1:]
        out[f_site] += f_val
        if L:
            dv = vh[1 : L + 1] - vh[:L]  # relative velocity across dashpot j
            fk = kv * dv
            out[:L] += fk
            out[1 : L + 1] -= fk
        return out

    a = np.empty(N)
    forces(u, v, a)
    a[g_idx] -= g_c * v[g_idx]
    tmp = np.empty(N)

    def substep(h):
        hh = 0.5 * h
        np.multiply(a, hh, out=tmp)
        v.__iadd__(tmp)  # v -> v_{n+1/2}
        np.multiply(v, h, out=tmp)
        u.__iadd__(tmp)
        forces(u, v, a)
        np.multiply(a, hh, out=tmp)
        v.__iadd__(tmp)
        # implicit ground dashpots: v_new (1 + hh c) = v_half + hh f
        vg = v[g_idx] / (1.0 + hh * g_c)
        v[g_idx] = vg
        a[g_idx] -= g_c * vg

    # ---- criterion -------------------------------------------------------------------------
    if criterion == "brittle":
        crit = _Brittle(N, u, dt)
    elif criterion == "incubation":
        crit = _Incubation(N, u, dt, tau)
    elif criterion == "incubation_reintegrate":
        crit = _IncubationReintegrate(N, u, dt, tau)
    elif criterion == "incubation_pseudo":
        table = _tabulate_psi(psi, tau) if psi is not None else (np.array([0.5]), np.array([1.0]))
        crit = _Pseudo(N, u, dt, table)
    else:
        crit = _TulerButcher(N, u, dt, D)

    if prescribed_speed is not None and prescribed_start is None:
        if load == "remote_point_force":
            prescribed_start = float(n0 - load_site)
        else:
            prescribed_start = float(n0)

    # ---- time loop -------------------------------------------------------------------------
    right_stop = N - right_layer - stop_margin
    if t_end is None:
        t_end = 4.0 * N
    n_steps = int(math.ceil(t_end / dt - 1e-9))
    snap_steps = {int(round(ts / dt)): ts for ts in snapshot_times}
    snapshots = {}
    u0b, v0b, a0b = np.empty(N), np.empty(N), np.empty(N)
    fail_i, fail_t, fail_u, fail_ahead = [], [], [], []
    history = []  # (index, time) for the pseudo scheme
    tip = n0  # first intact bond
    win = N if window is None else int(window)
    t = 0.0
    n_done = 0
    wall0 = time.perf_counter()
    mass_steps = 0

    def _undo(state):
        nonlocal tip
        n_before, tip_before, _ = state
        for i in fail_i[n_before:]:
            intact[i] = True
            diag[i] -= 1.0
        del fail_i[n_before:], fail_t[n_before:], fail_u[n_before:]
        del fail_ahead[n_before:], history[n_before:]
        tip = tip_before

    def break_bond(i, tf):
        nonlocal tip
        ahead = tip < i  # tip is the first intact bond
        intact[i] = False
        diag[i] += 1.0
        a[i] += u[i]  # the substrate force -u_i is gone from now on
        fail_i.append(int(i))
        fail_t.append(tf)
        fail_u.append(float(u[i]))
        fail_ahead.append(ahead)
        history.append((int(i), tf))
        while tip < N and not intact[tip]:
            tip += 1
        crit.on_failure(i, tf, history)

    next_presc = n0
    for step in range(n_steps):
        lo = tip
        hi = min(N, lo + win)
        np.copyto(u0b, u)
        np.copyto(v0b, v)
        np.copyto(a0b, a)
        substep(dt)
        if prescribed_speed is not None:
            events = []
            while next_presc < N:
                tf = prescribed_start + (next_presc - n0) / prescribed_speed
                if tf > t + dt * (1 + 1e-12):
                    break
                events.append((max(tf - t, 0.0) / dt, next_presc))
                next_presc += 1
            if events:
                np.copyto(u, u0b)
                np.copyto(v, v0b)
                np.copyto(a, a0b)
                done = 0.0
                for th, i in events:
                    if th > done:
                        substep((th - done) * dt)
                        done = th
                    break_bond(i, t + th * dt)
                if done < 1.0:
                    substep((1.0 - done) * dt)
            g = crit.trial(u, v, lo, hi)
        else:
            g = crit.trial(u, v, lo, hi)
            cross = np.flatnonzero((g >= 0) & intact[lo:hi]) + lo
            events = {}  # bond -> theta in [0, 1] (fraction of the step)
            undo = None
            thr0 = getattr(crit, "thr", None)
            while cross.size:
                new = [int(i) for i in cross if int(i) not in events]
                if not new:
                    break
                idx = np.array(new)
                g0, d0 = crit.start(idx, u0b, v0b, dt)
                d1 = crit.end_deriv(idx, u, v, dt)
                th = _first_root(g0, d0, g[idx - lo], d1)
                if events:
                    # induced by the failures already placed in this step: not before them
                    th = np.maximum(th, max(events.values()))
                events.update({i: float(x) for i, x in zip(new, th, strict=True)})
                if undo is not None:
                    _undo(undo)
                undo = (len(fail_i), tip, list(events))
                # redo the step as sub-steps that end at the failure times
                np.copyto(u, u0b)
                np.copyto(v, v0b)
                np.copyto(a, a0b)
                if thr0 is not None:
                    crit.thr = thr0
                done = 0.0
                for i, x in sorted(events.items(), key=lambda e: e[1]):
                    if x > done:
                        substep((x - done) * dt)
                        done = x
                    break_bond(i, t + x * dt)
                if done < 1.0:
                    substep((1.0 - done) * dt)
                g = crit.trial(u, v, lo, hi)
                cross = np.flatnonzero((g >= 0) & intact[lo:hi]) + lo
        crit.commit(u, v, lo, hi)
        t = (step + 1) * dt
        mass_steps += N
        if step + 1 in snap_steps:
            snapshots[snap_steps[step + 1]] = u.copy()
        n_done = len(fail_i)
        if tip >= right_stop or (max_failures is not None and n_done >= max_failures):
            break

    wall = time.perf_counter() - wall0
    settings = dict(
        criterion=criterion, load=load, force=float(force), tau=tau, D=D, n_masses=N, n0=n0,
        load_site=load_site, dt=dt, t_end=t, left_layer=L, right_layer=right_layer,
        initial=initial, prescribed_speed=prescribed_speed, prescribed_start=prescribed_start,
        window=window, snapshots=snapshots,
    )
    order = np.argsort(np.asarray(fail_t), kind="stable")
    return SimulationResult(
        fail_index=np.asarray(fail_i, dtype=int)[order],
        fail_time=np.asarray(fail_t, dtype=float)[order],
        opening=np.asarray(fail_u, dtype=float)[order],
        ahead=np.asarray(fail_ahead, dtype=bool)[order],
        t_end=t,
        u=u.copy(),
        v=v.copy(),
        intact=intact.copy(),
        settings=settings,
        wall_time=wall,
        mass_steps=mass_steps,
    )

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
    "prescribed_tip_profile",
    "crack_observables",
    "single_bond_failure_time",
    "static_initial_state",
    "steady_initial_state",
    "psi_table",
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
    GRACE = 1.5  # see advance()

    def __init__(self, n, u_init, dt, psi_table, psi_floor=1e-3, span=1):
        self.span = int(span)
        self.vgrid, self.psigrid = psi_table
        self.psi_floor = psi_floor
        self.thr = _U_S
        self.v_last, self.t_last, self.grace = None, None, self.GRACE

    def _set_speed(self, vt):
        vt = min(max(vt, self.vgrid[0]), self.vgrid[-1])
        p = float(np.interp(vt, self.vgrid, self.psigrid))
        self.thr = _U_S / max(p, self.psi_floor)

    def on_failure(self, i, t, history):
        if len(history) < 2:
            return
        n = min(self.span, len(history) - 1)  # speed over the last n intervals (paper: n = 1)
        (i1, t1), (i2, t2) = history[-1 - n], history[-1]
        self.t_last = t2
        if t2 <= t1:
            return  # simultaneous failures: keep the previous estimate
        self.v_last = abs(i2 - i1) / (t2 - t1)
        self._set_speed(self.v_last)

    def advance(self, t):
        """Relax v~ while no bond fails: v~(t) = min(v~, grace/(t - t_last)).

        Without it the scheme can deadlock: from rest the first failures come in quick
        succession, v~ is near 1, Psi(v~, tau) small, the threshold u_s/Psi is out of reach and
        no later failure ever corrects v~. The time since the last failure bounds the current
        interval from below; the ``grace`` factor (1.5) leaves a steady sequence, whose next
        failure comes after exactly one interval, untouched.
        """
        if self.v_last is None:
            return
        wait = t - self.t_last
        if wait * self.v_last > self.grace:
            self._set_speed(self.grace / wait)


class _Incubation:
    """Window mean of eq:itor0, ring buffer, O(1) per bond per step.

    The window [t - tau, t] holds m + 1 grid samples (tau = m dt); the trapezoidal integral is
    dt (S - (u(t) + u(t - tau))/2), S the sum of the m + 1 samples, updated by adding the newest
    sample and dropping the oldest. The history before t = 0 is the initial state (the chain was
    at rest there forever). S is re-summed every ``resum`` steps to keep round-off bounded.

    The functional handed to the event finder is scaled by m = tau/dt to save array passes:
    g = S - (u(t) + u(t - tau))/2 - m u_s = m [(1/tau) int u dtheta - u_s]; the root is the same.
    """

    name = "incubation"
    reintegrate = False

    def __init__(self, n, u_init, dt, tau, resum=4096):
        m = int(round(tau / dt))
        if m < 1 or abs(m * dt - tau) > 1e-9 * max(tau, 1.0):
            raise ValueError(f"tau={tau} must be a positive multiple of dt={dt}")
        self.m, self.tau, self.dt = m, tau, dt
        self.R = m + 1
        u_init = np.asarray(u_init, dtype=float)
        self.buf = np.tile(u_init, (self.R, 1))
        self.S = self.R * u_init
        self.S_new = self.S.copy()
        self.k = 0  # row of the newest sample
        self.resum, self.count = resum, 0
        self.c = m * _U_S
        self.g = self.S - u_init - self.c  # committed functional at t_n (all bonds)
        self.g_new = self.g.copy()

    def trial(self, u, v, lo, hi):
        out_row = self.buf[(self.k + 1) % self.R, lo:hi]  # sample t_{n-m}, leaves the window
        end_row = self.buf[(self.k + 2) % self.R, lo:hi]  # sample t_{n+1-m} = t_{n+1} - tau
        un = u[lo:hi]
        Sn = self.S_new[lo:hi]
        if self.reintegrate:
            # reference implementation: re-sum the whole window every step, O(m) per bond
            np.sum(self.buf[:, lo:hi], axis=0, out=Sn)
        else:
            np.copyto(Sn, self.S[lo:hi])
        Sn -= out_row
        Sn += un
        gn = self.g_new[lo:hi]
        np.add(un, end_row, out=gn)
        gn *= -0.5
        gn += Sn
        gn -= self.c
        return gn

    def start(self, idx, u0, v0, dt):
        # derivative of the window sum: (u(t) - u(t - tau))/dt per unit time, times dt
        u_old = self.buf[(self.k + 1) % self.R, idx]
        return self.g[idx], u0[idx] - u_old

    def end_deriv(self, idx, u, v, dt):
        return u[idx] - self.buf[(self.k + 2) % self.R, idx]

    def commit(self, u, v, lo, hi):
        k1 = (self.k + 1) % self.R
        self.buf[k1, lo:hi] = u[lo:hi]
        self.S, self.S_new = self.S_new, self.S
        self.g, self.g_new = self.g_new, self.g
        self.k = k1
        self.count += 1
        if not self.reintegrate and self.count % self.resum == 0:
            np.sum(self.buf[:, lo:hi], axis=0, out=self.S[lo:hi])

    def on_failure(self, i, t, history):
        pass


class _IncubationReintegrate(_Incubation):
    name = "incubation_reintegrate"
    reintegrate = True


class _TulerButcher:
    """g = int_0^t H(u - u_s)(u/u_s - 1)^2 dtheta - D (eq:TBcrit0), trapezoidal, O(1)."""

    name = "tuler_butcher"

    def __init__(self, n, u_init, dt, D):
        self.D, self.hdt = D, 0.5 * dt
        self.g = np.full(n, -float(D))  # damage - D, committed
        self.g_new = self.g.copy()
        self.rate = self._rate(np.asarray(u_init, dtype=float))
        self.rate_new = self.rate.copy()

    @staticmethod
    def _rate(u, out=None):
        r = np.subtract(u, _U_S, out=out)
        np.maximum(r, 0.0, out=r)
        r *= r
        return r

    def trial(self, u, v, lo, hi):
        r = self._rate(u[lo:hi], out=self.rate_new[lo:hi])
        gn = self.g_new[lo:hi]
        np.add(self.rate[lo:hi], r, out=gn)
        gn *= self.hdt
        gn += self.g[lo:hi]
        return gn

    def start(self, idx, u0, v0, dt):
        return self.g[idx], self.rate[idx] * dt

    def end_deriv(self, idx, u, v, dt):
        return self._rate(u[idx]) * dt

    def commit(self, u, v, lo, hi):
        # swap instead of copy: outside [lo, hi) both arrays hold the same values (bonds ahead
        # of the window were never touched; bonds behind it are broken and never read again)
        self.rate, self.rate_new = self.rate_new, self.rate
        self.g, self.g_new = self.g_new, self.g

    def on_failure(self, i, t, history):
        pass


def psi_table(psi, tau, v_grid=None, n_fine=4000):
    """Tabulate Psi(v, tau) once for the pseudo-instantaneous scheme (v in units of v_c).

    ``psi(v, tau)`` (e.g. ``atlas.psi``) is evaluated on ``v_grid`` (default: step 0.01 on
    [0.2, 0.45], where Psi varies fastest, then 14 points up to 0.98) and a cubic spline through
    those values is sampled on ``n_fine`` points, which the simulator interpolates linearly
    (np.interp, one call per failure). Below about 0.26 Psi oscillates with the waves ahead
    (the steady states there are mostly not admissible) and v~ is clipped to the grid.
    Evaluating the atlas is the expensive part (~0.1 s per speed): build the table once per
    tau and pass it as ``psi=`` to every run. Returns (v_fine, psi_fine).
    """
    from scipy.interpolate import CubicSpline

    _check("tau", tau, 0.0, 1e3, lo_open=True)
    if v_grid is None:
        v_grid = np.concatenate([np.arange(0.2, 0.445, 0.01), np.linspace(0.45, 0.98, 14)])
    vg = np.asarray(v_grid, dtype=float)
    v_lo, v_hi = float(vg[0]), float(vg[-1])
    try:
        p = np.asarray(psi(vg, tau), dtype=float).reshape(-1)
        if p.size != vg.size:
            raise ValueError
    except (ValueError, TypeError):
        p = np.array([float(np.squeeze(psi(float(x), tau))) for x in vg])
    if not np.all(np.isfinite(p)):
        raise ValueError(f"psi(v, tau={tau}) is not finite on [{v_lo}, {v_hi}]")
    vf = np.linspace(v_lo, v_hi, n_fine)
    return vf, CubicSpline(vg, p)(vf)


def _as_table(psi, tau):
    if callable(psi):
        return psi_table(psi, tau)
    vg, p = (np.asarray(x, dtype=float) for x in psi)
    if vg.ndim != 1 or vg.shape != p.shape or vg.size < 2 or np.any(np.diff(vg) <= 0):
        raise ValueError("psi table must be (v_grid increasing, psi_values) of equal 1-D shape")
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
            self.fail_index,
            self.fail_time,
            self.t_end,
            ahead=self.ahead,
            opening=self.opening,
            **kw,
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
    out = dict(
        speed=np.nan,
        speed_spread=np.nan,
        regime="arrested",
        n_fit=0,
        interval_cv=np.nan,
        opening=np.nan,
        n_failures=int(t.size),
    )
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


def steady_initial_state(v: float, n_masses: int, n0: int, u0: float, *, profile=None):
    """Displacements and velocities of the steady crack at speed v, tip between n0-1 and n0.

    u_i = u0 w(eta_i), du_i/dt = -v u0 w'(eta_i), eta_i = i - n0 + 1/2 (half an interval after
    bond n0 - 1 failed), w = u/u0 the Wiener-Hopf profile (eq:orig; ``atlas.profile`` by
    default, or a callable ``profile(v, eta, derivative=0|1)``). u0 = u_s for the brittle
    criterion, u_s/Psi (IT), u_s/Lambda (TB). Units: u_s, v_c, lattice spacing.
    Started this way, a run isolates the stability of the steady state from the transient
    that leads to it from rest.
    """
    _check("v", v, 0.0, 1.0, lo_open=True)
    if profile is None:
        from .profile import profile
    eta = np.arange(int(n_masses)) - int(n0) + 0.5
    w = np.asarray(profile(float(v), eta), dtype=float).reshape(-1)
    dw = np.asarray(profile(float(v), eta, derivative=1), dtype=float).reshape(-1)
    return u0 * w, -float(v) * u0 * dw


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
    pseudo_span: int = 1,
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
    initial_displacement=None,
    initial_velocity=None,
    tension_end: str = "matched",
    prescribed_speed: float | None = None,
    prescribed_start: float | None = None,
    window: int | None = 256,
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
    psi : callable or (v_grid, psi_values)
        ``psi(v, tau)`` (e.g. ``atlas.psi``) for ``incubation_pseudo``, tabulated at the start
        of the run by ``psi_table``; or such a table (build it once per tau for many runs).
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
    initial_displacement : array of shape (n_masses,), optional
        Start from this displacement instead (overrides ``initial``).
    initial_velocity : array of shape (n_masses,), optional
        Initial velocities (default 0). With ``initial_displacement`` and ``n0`` this starts a
        running crack, e.g. from the Wiener-Hopf steady state.
    tension_end : {"matched", "free"}
        far_field_tension only. ``free``: a free end under the force F; the steady state needs
        the reverberations between the tip and the end to die out, and each round trip takes
        (1 + v)/(1 - v) times longer than the previous one. ``matched``: the end also carries a
        dashpot (impedance 1) relative to the steady far-field velocity v~ F, v~ the crack
        speed over the last 10 failures: the end force is F + v~ F - u_0', non-reflecting for
        the waves coming from the tip, and exactly F once the far field moves steadily
        (u_0' = v F). Before 11 failures v~ = 0.
    initial : {"rest", "static"}
        Chain at rest with zero displacement, or (far_field_tension only) at rest in the static
        equilibrium under F with the initial crack (see ``static_initial_state``).
    prescribed_speed : float
        If given, the criterion is ignored and bond i fails at
        t_i = prescribed_start + (i - n0)/prescribed_speed (prescribed-tip mode).
    prescribed_start : float
        Time of the first prescribed failure; default: the arrival time of the load wave at the
        tip (n0 - load_site for the point force, n0 for the end loads).
    window : int or None
        Criterion work is done on the bonds [tip, tip + window) only (tip = first intact bond);
        None: all intact bonds. Bonds further ahead are assumed to carry no history (exact when
        the intact chain ahead is at rest, as it is to round-off for v > 0.23 where the field
        ahead decays exponentially). ``settings["max_u_beyond_window"]`` (max |u| beyond the
        window, sampled every 50 steps) tells whether that held; rerun with a larger window or
        None if it is not small against u_s.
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
    if tension_end not in ("matched", "free"):
        raise ValueError(f"tension_end={tension_end!r}: valid ('matched', 'free')")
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
    if initial_displacement is not None:
        u = np.array(initial_displacement, dtype=float)
        if u.shape != (N,) or not np.all(np.isfinite(u)):
            raise ValueError(f"initial_displacement must be finite with shape ({N},)")
    v = np.zeros(N)
    if initial_velocity is not None:
        v = np.array(initial_velocity, dtype=float)
        if v.shape != (N,) or not np.all(np.isfinite(v)):
            raise ValueError(f"initial_velocity must be finite with shape ({N},)")

    f_site, f_val = 0, 0.0
    matched = load == "far_field_tension" and tension_end == "matched"
    ground = {}  # index -> dashpot coefficient to the substrate (implicit)
    if load == "remote_point_force":
        f_site, f_val = load_site, float(force)
        ground[0] = 1.0
    elif load == "far_field_tension":
        f_site, f_val = 0, float(force)
        if matched:
            ground[0] = 1.0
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

    f_load = [f_val]  # mutable: the matched tension end adapts it

    def forces(uu, vh, out):
        np.multiply(diag, uu, out=out)
        out[1:] += uu[:-1]
        out[:-1] += uu[1:]
        out[f_site] += f_load[0]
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
        table = _as_table(psi, tau) if psi is not None else (np.array([0.5]), np.array([1.0]))
        _check("pseudo_span", pseudo_span, 1, 100, integer=True)
        crit = _Pseudo(N, u, dt, table, span=pseudo_span)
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
    crit_time = 0.0
    beyond = 0.0
    perf = time.perf_counter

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
        if matched and len(history) > 10:
            (i1, t1), (i2, t2) = history[-11], history[-1]
            if t2 > t1:
                f_load[0] = float(force) * (1.0 + min(abs(i2 - i1) / (t2 - t1), 1.0))

    def replay_step(t, events):
        """Redo the step from its start as sub-steps ending at each failure (theta, bond),
        theta in [0, 1] sorted, so a bond's force acts only before it fails."""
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

    next_presc = n0
    advance = getattr(crit, "advance", None) if prescribed_speed is None else None
    for step in range(n_steps):
        lo = tip
        hi = min(N, lo + win)
        np.copyto(u0b, u)
        np.copyto(v0b, v)
        np.copyto(a0b, a)
        if advance is not None:
            advance(t + dt)  # pseudo scheme: threshold for this step (constant within it)
        substep(dt)
        if hi < N and step % 50 == 0:
            beyond = max(beyond, float(np.max(np.abs(u[hi:]))))
        if prescribed_speed is not None:
            events = []
            while next_presc < N:
                tf = prescribed_start + (next_presc - n0) / prescribed_speed
                if tf > t + dt * (1 + 1e-12):
                    break
                events.append((max(tf - t, 0.0) / dt, next_presc))
                next_presc += 1
            if events:
                replay_step(t, events)
            g = crit.trial(u, v, lo, hi)
        else:
            c0 = perf()
            g = crit.trial(u, v, lo, hi)
            crit_time += perf() - c0
            if g.size and g.max() >= 0:  # fast path: no crossing anywhere in the window
                cross = np.flatnonzero((g >= 0) & intact[lo:hi]) + lo
            else:
                cross = np.zeros(0, dtype=int)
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
                if thr0 is not None:
                    crit.thr = thr0
                replay_step(t, sorted(((x, i) for i, x in events.items()), key=lambda e: e[0]))
                g = crit.trial(u, v, lo, hi)
                cross = np.flatnonzero((g >= 0) & intact[lo:hi]) + lo
        c0 = perf()
        crit.commit(u, v, lo, hi)
        crit_time += perf() - c0
        t = (step + 1) * dt
        mass_steps += N
        if step + 1 in snap_steps:
            snapshots[snap_steps[step + 1]] = u.copy()
        n_done = len(fail_i)
        if tip >= right_stop or (max_failures is not None and n_done >= max_failures):
            break

    wall = time.perf_counter() - wall0
    settings = dict(
        criterion=criterion,
        load=load,
        force=float(force),
        tau=tau,
        D=D,
        n_masses=N,
        n0=n0,
        load_site=load_site,
        dt=dt,
        t_end=t,
        left_layer=L,
        right_layer=right_layer,
        initial=initial,
        tension_end=tension_end if load == "far_field_tension" else None,
        prescribed_speed=prescribed_speed,
        prescribed_start=prescribed_start,
        window=window,
        pseudo_span=pseudo_span if criterion == "incubation_pseudo" else None,
        snapshots=snapshots,
        max_u_beyond_window=beyond,
        criterion_wall_s=crit_time,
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


def prescribed_tip_profile(v: float, n_masses: int = 800, n0: int = 50, half_width: float = 30.0):
    """Time-domain steady profile: bond i fails at t_i = n0 + (i - n0)/v under an incident
    step wave; late in the run the displacements normalised by the opening at the last failure
    are w(eta), eta = i - n0 - v (t - n0). Returns (eta, w, mass_steps) for |eta| <= half_width.
    Accuracy against the Wiener-Hopf profile at N = 800, dt = 0.01: 1.2e-4 (v = 0.3), 3.7e-4
    (v = 0.5) (tests).
    """
    big = n_masses > 300  # small chains (benchmark scaling) need a shorter run and layer
    T = (n_masses - (150 if big else 60) - n0) / v + n0
    r = simulate_chain(
        1.0,
        load="incident_wave",
        n_masses=n_masses,
        n0=n0,
        dt=0.01,
        t_end=T,
        prescribed_speed=v,
        left_layer=30 if big else 15,
        stop_margin=10,
    )
    eta = np.arange(n_masses) - n0 - v * (r.t_end - n0)
    sel = np.abs(eta) <= half_width
    return eta[sel], r.u[sel] / r.opening[-1], r.mass_steps


# ----------------------------------------------------------------------------------------------
# Single bond under a ramp, through the same criterion kernels
# ----------------------------------------------------------------------------------------------
def single_bond_failure_time(
    criterion: str,
    rate: float,
    *,
    tau: float | None = None,
    D: float | None = None,
    dt: float = 0.01,
    t_max: float | None = None,
) -> float:
    """Failure time of one bond with the prescribed ramp u = rate * t (u = 0 for t < 0).

    Runs the simulator's criterion kernels (ring buffer, damage integral, Hermite event
    location) on a single bond. Closed forms (paper introduction; u_s = 1):
    brittle t_f = 1/r; incubation t_f = 1/r + tau/2 if r < 2/tau, else sqrt(2 tau / r);
    Tuler-Butcher, from eq:TBcrit0, int_{1/r}^{t} (r theta - 1)^2 dtheta = (r t - 1)^3/(3 r) = D,
    t_f = 1/r + (3 D / r^2)^(1/3) (the paper prints (3 D^2/r^2)^(1/3), which is not even
    dimensionally consistent).
    """
    _check("rate", rate, 0.0, 1e6, lo_open=True)
    _check("dt", dt, 0.0, 0.1, lo_open=True)
    u = np.zeros(1)
    if criterion == "brittle":
        crit = _Brittle(1, u, dt)
    elif criterion in ("incubation", "incubation_reintegrate"):
        if tau is None:
            raise ValueError("tau is required for the incubation criterion: valid (0, 1e3]")
        _check("tau", tau, 0.0, 1e3, lo_open=True)
        dt = tau / math.ceil(tau / dt - 1e-9)
        cls = _Incubation if criterion == "incubation" else _IncubationReintegrate
        crit = cls(1, u, dt, tau)
    elif criterion == "tuler_butcher":
        if D is None:
            raise ValueError("D is required for criterion='tuler_butcher': valid (0, 1e3]")
        _check("D", D, 0.0, 1e3, lo_open=True)
        crit = _TulerButcher(1, u, dt, D)
    else:
        raise ValueError(
            f"criterion={criterion!r}: valid ('brittle', 'incubation', "
            "'incubation_reintegrate', 'tuler_butcher')"
        )
    if t_max is None:
        t_max = 10.0 / rate + 10.0 * (tau or 0.0) + 10.0 * (D or 0.0) ** (1 / 3) + 10.0
    vel = np.array([float(rate)])
    n = 0
    while n * dt < t_max:
        u0 = u.copy()
        u = np.array([rate * (n + 1) * dt])
        g = crit.trial(u, vel, 0, 1)
        if g[0] >= 0:
            idx = np.array([0])
            g0, d0 = crit.start(idx, u0, vel, dt)
            d1 = crit.end_deriv(idx, u, vel, dt)
            return float((n + _first_root(g0, d0, g[0:1], d1)[0]) * dt)
        crit.commit(u, vel, 0, 1)
        n += 1
    return float("inf")


# ----------------------------------------------------------------------------------------------
# Benchmark
# ----------------------------------------------------------------------------------------------
def bench_simulation(
    n_masses: int = 2000,
    t_end: float = 150.0,
    force: float = 3.0,
    tau: float = 5.0,
    D: float = 0.1,
    dt: float = 0.01,
    repeat: int = 2,
    psi: Callable | None = None,
    window: int | None = 256,
) -> dict:
    """Mass-steps per second per criterion and the incubation-time overheads.

    Same chain, load (remote point force), step and duration for every criterion; best of
    ``repeat`` runs. Returns mass_steps_per_s[criterion], it_over_brittle (wall-time ratio of the
    ring-buffer IT to brittle; target <= 1.5) and reintegrate_over_ring (re-integrating the
    window every step against the ring buffer at the same tau, whole run; target >= 10),
    reintegrate_over_ring_kernel (the same for the time spent in the criterion kernels only)
    and, if ``psi`` is given, pseudo_over_ring. ``window`` is the criterion window of
    ``simulate_chain`` (None: every intact bond, as in the paper's integral scheme).
    """
    cases = {
        "brittle": {},
        "incubation": {"tau": tau},
        "incubation_reintegrate": {"tau": tau},
        "tuler_butcher": {"D": D},
    }
    if psi is not None:
        cases["incubation_pseudo"] = {"tau": tau, "psi": psi}
    out = {
        "mass_steps_per_s": {},
        "wall_s": {},
        "criterion_wall_s": {},
        "settings": dict(
            n_masses=n_masses, t_end=t_end, force=force, tau=tau, D=D, dt=dt, repeat=repeat
        ),
    }
    for name, kw in cases.items():
        best = np.inf
        ms = 0
        for _ in range(repeat):
            r = simulate_chain(
                force,
                criterion=name,
                n_masses=n_masses,
                n0=60,
                dt=dt,
                t_end=t_end,
                left_layer=20,
                window=window,
                **kw,
            )
            if r.wall_time < best:
                best, ms = r.wall_time, r.mass_steps
                kern = r.settings["criterion_wall_s"]
        out["wall_s"][name] = best
        out["criterion_wall_s"][name] = kern
        out["mass_steps_per_s"][name] = ms / best
    w = out["wall_s"]
    out["it_over_brittle"] = w["incubation"] / w["brittle"]
    out["reintegrate_over_ring"] = w["incubation_reintegrate"] / w["incubation"]
    k = out["criterion_wall_s"]
    out["reintegrate_over_ring_kernel"] = k["incubation_reintegrate"] / k["incubation"]
    out["tb_over_brittle"] = w["tuler_butcher"] / w["brittle"]
    if psi is not None:
        out["pseudo_over_ring"] = w["incubation_pseudo"] / w["incubation"]
    return out

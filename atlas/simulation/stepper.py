"""The NumPy reference engine: velocity Verlet with failures located inside the step.

A step in which some bond fails is redone as sub-steps that end exactly at the interpolated
failure times (``events.first_root`` on the criterion functional with its exact derivative), so
the bond force acts for precisely the part of the step before failure; failures induced within
the same step are found by iterating. The grid of full steps stays uniform, which keeps the
incubation-time ring buffer exact. The compiled engine (``numba_kernels``) is the same algorithm.

The criterion reads the bond elongation w (``LatticeModel.elongation``: the row x_a itself for
the substrate bond of the chains, x_a - x_b for a bond between two rows) and its rate.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from atlas.simulation.events import first_root
from atlas.simulation.model import LatticeModel, static_initial_state
from atlas.simulation.settings import SimulationSettings
from atlas.simulation.stopping import ARREST_EVERY, arrested, settled, stop_parameters

__all__ = ["NumpyStepper", "SimulationResult", "initial_state", "run_numpy", "step_for_kernel"]


@dataclass
class SimulationResult:
    """Failure history and final state of one run (units: u_s, 1/v_c, lattice spacing)."""

    fail_index: np.ndarray  # bond (site) index of each failure, in order of failure time
    fail_time: np.ndarray  # failure time, 1/v_c
    opening: np.ndarray  # bond elongation w_i at failure, u_s
    ahead: np.ndarray  # bool: a bond to the left was still intact at that failure
    t_end: float
    u: np.ndarray  # displacements at t_end ((N,) for one row, (rows, N) otherwise)
    v: np.ndarray  # velocities at t_end
    intact: np.ndarray  # bool bond states at t_end
    settings: dict = field(default_factory=dict)
    wall_time: float = 0.0
    mass_steps: int = 0

    def observables(self, **kw) -> dict:
        # lazy: cycle: atlas.simulation.observables imports atlas.simulation.stepper
        from atlas.simulation.observables import crack_observables

        return crack_observables(
            self.fail_index,
            self.fail_time,
            self.t_end,
            ahead=self.ahead,
            opening=self.opening,
            **kw,
        )


def step_for_kernel(dt: float, kernel) -> float:
    """dt reduced so that the kernel's ``step_multiple`` (tau) is a whole number of steps."""
    m = getattr(kernel, "step_multiple", None)
    if m:
        return m / math.ceil(m / dt - 1e-9)
    return dt


def initial_state(s: SimulationSettings):
    """(u, v) at t = 0, shape (rows, N): rest, the static solution, or the given arrays."""
    N, R = s.n_masses, s.model.rows
    u = np.zeros((R, N))
    if s.initial == "static":
        u[0] = static_initial_state(N, s.n0, s.force)
    if s.initial_displacement is not None:
        u = np.array(s.initial_displacement, dtype=float).reshape(R, N)
    v = np.zeros((R, N))
    if s.initial_velocity is not None:
        v = np.array(s.initial_velocity, dtype=float).reshape(R, N)
    return u, v


def prescribed_start_time(s: SimulationSettings) -> float:
    if s.prescribed_start is not None:
        return float(s.prescribed_start)
    if s.load == "remote_point_force":
        return float(s.n0 - s.load_site)
    return float(s.n0)


class NumpyStepper:
    """One run of the NumPy engine: the lattice model, the criterion state and the failure
    history, advanced a step at a time (``run``). ``past(t, n)``: the bond elongations before
    t = 0 (``atlas.criteria.kernels``; e.g. the steady state's, ``links.steady_past``), handed
    to ``kernel.build``; None: the lattice rested at its initial state."""

    def __init__(self, s: SimulationSettings, kernel, past=None):
        N, dt = s.n_masses, s.dt
        self.s, self.kernel, self.dt, self.N = s, kernel, dt, N
        self.model = model = LatticeModel.from_settings(s)
        self.intact = model.intact
        self.u, self.v = initial_state(s)
        self.a = model.initial_acceleration(self.u, self.v)
        self.tmp = np.empty(self.u.shape)
        self.u0b, self.v0b, self.a0b = (np.empty(self.u.shape) for _ in range(3))
        two_rows = model.bond_b is not None
        self._wbuf = [np.empty(N) for _ in range(4)] if two_rows else [None] * 4
        w = self.w(self.u)
        self.crit = kernel.build(N, w, dt) if past is None else kernel.build(N, w, dt, past=past)
        self.fail_i, self.fail_t, self.fail_u, self.fail_ahead = [], [], [], []
        self.history = []  # (index, time): the criteria's speed estimates
        self.tip = s.n0  # first intact bond
        self.crit_time = 0.0
        self.has_past = past is not None

    # ---- the bond elongation -----------------------------------------------------------------
    def w(self, u, slot=0):
        return self.model.elongation(u, self._wbuf[slot])

    # ---- failures ------------------------------------------------------------------------------
    def break_bond(self, i, tf):
        s, model = self.s, self.model
        ahead = self.tip < i  # tip is the first intact bond
        opening = float(self.w(self.u)[i])
        model.break_bond(i, self.u, self.a)
        self.fail_i.append(int(i))
        self.fail_t.append(tf)
        self.fail_u.append(opening)
        self.fail_ahead.append(ahead)
        self.history.append((int(i), tf))
        while self.tip < s.n_masses and not self.intact[self.tip]:
            self.tip += 1
        self.crit.on_failure(i, tf, self.history)
        if model.matched and len(self.history) > 10:
            (i1, t1), (i2, t2) = self.history[-11], self.history[-1]
            if t2 > t1:
                model.load_force[:] = model.base_force * (1.0 + min(abs(i2 - i1) / (t2 - t1), 1.0))

    def undo(self, placed):
        n_before, tip_before = placed
        for i in self.fail_i[n_before:]:
            self.model.restore_bond(i)
        for h in (self.fail_i, self.fail_t, self.fail_u, self.fail_ahead, self.history):
            del h[n_before:]
        self.tip = tip_before

    def replay(self, t, events):
        """Redo the step from its start as sub-steps ending at each failure (theta, bond),
        theta in [0, 1] sorted, so a bond's force acts only before it fails."""
        np.copyto(self.u, self.u0b)
        np.copyto(self.v, self.v0b)
        np.copyto(self.a, self.a0b)
        done = 0.0
        for th, i in events:
            if th > done:
                self.model.substep(self.u, self.v, self.a, self.tmp, (th - done) * self.dt)
                done = th
            self.break_bond(i, t + th * self.dt)
        if done < 1.0:
            self.model.substep(self.u, self.v, self.a, self.tmp, (1.0 - done) * self.dt)

    def trial(self, lo, hi):
        c0 = time.perf_counter()
        g = self.crit.trial(self.w(self.u), self.w(self.v, 1), lo, hi)
        self.crit_time += time.perf_counter() - c0
        return g

    def locate_failures(self, t, lo, hi, g):
        """Failures inside the step just taken (events: bond -> theta), the step replayed as
        sub-steps ending at them; failures induced by those found by iterating."""
        crit = self.crit
        if g.size and g.max() >= 0:  # fast path: no crossing anywhere in the window
            cross = np.flatnonzero((g >= 0) & self.intact[lo:hi]) + lo
        else:
            return
        events = {}  # bond -> theta in [0, 1] (fraction of the step)
        placed = None
        threshold0 = getattr(crit, "threshold", None)
        w0, wv0 = self.w(self.u0b, 2), self.w(self.v0b, 3)
        while cross.size:
            new = [int(i) for i in cross if int(i) not in events]
            if not new:
                break
            idx = np.array(new)
            g0, d0 = crit.start(idx, w0, wv0, self.dt)
            d1 = crit.end_deriv(idx, self.w(self.u), self.w(self.v, 1), self.dt)
            th = first_root(g0, d0, g[idx - lo], d1)
            if events:
                # induced by the failures already placed in this step: not before them
                th = np.maximum(th, max(events.values()))
            events.update({i: float(x) for i, x in zip(new, th, strict=True)})
            if placed is not None:
                self.undo(placed)
            placed = (len(self.fail_i), self.tip)
            if threshold0 is not None:
                crit.threshold = threshold0
            self.replay(t, sorted(((x, i) for i, x in events.items()), key=lambda e: e[0]))
            g = self.trial(lo, hi)
            cross = np.flatnonzero((g >= 0) & self.intact[lo:hi]) + lo

    def prescribed_failures(self, t, t_presc, next_presc):
        """The prescribed tip: bond i fails at t_presc + (i - n0)/v; returns the next bond."""
        s, events = self.s, []
        while next_presc < self.N:
            tf = t_presc + (next_presc - s.n0) / s.prescribed_speed
            if tf > t + self.dt * (1 + 1e-12):
                break
            events.append((max(tf - t, 0.0) / self.dt, next_presc))
            next_presc += 1
        if events:
            self.replay(t, events)
        return next_presc

    def commit(self, lo, hi):
        c0 = time.perf_counter()
        self.crit.commit(self.w(self.u), self.w(self.v, 1), lo, hi)
        self.crit_time += time.perf_counter() - c0

    # ---- the run ---------------------------------------------------------------------------------
    def run(self) -> SimulationResult:
        s, N, dt, model = self.s, self.N, self.dt, self.model
        prescribed = s.prescribed_speed
        t_presc = prescribed_start_time(s) if prescribed is not None else None
        right_stop = N - s.right_layer - s.stop_margin
        n_steps = int(math.ceil(s.steps_end / dt - 1e-9))
        snap_steps = {int(round(ts / dt)): ts for ts in s.snapshot_times}
        snapshots = {}
        win = N if s.window is None else int(s.window)
        t = 0.0
        wall0 = time.perf_counter()
        cpu0 = time.process_time()
        mass_steps = 0
        beyond = 0.0
        quiet_min, u_fail, site, echo0, c_w = stop_parameters(s, self.kernel)
        early = bool(s.early_stop) and prescribed is None
        n_checked = 0
        stop = "t_end"
        next_presc = s.n0
        advance = getattr(self.crit, "advance", None) if prescribed is None else None
        for step in range(n_steps):
            lo = self.tip
            hi = min(N, lo + win)
            np.copyto(self.u0b, self.u)
            np.copyto(self.v0b, self.v)
            np.copyto(self.a0b, self.a)
            if advance is not None:
                advance(t + dt)  # the speed estimates: threshold for this step (constant in it)
            model.substep(self.u, self.v, self.a, self.tmp, dt)
            if hi < N and step % 50 == 0:
                beyond = max(beyond, float(np.max(np.abs(self.w(self.u)[hi:]))))
            if prescribed is not None:
                next_presc = self.prescribed_failures(t, t_presc, next_presc)
                self.crit.trial(self.w(self.u), self.w(self.v, 1), lo, hi)
            else:
                self.locate_failures(t, lo, hi, self.trial(lo, hi))
            self.commit(lo, hi)
            t = (step + 1) * dt
            mass_steps += N
            if step + 1 in snap_steps:
                snapshots[snap_steps[step + 1]] = _rows_out(self.u)
            if self.tip >= right_stop:
                stop = "right_end"
                break
            if s.max_failures is not None and len(self.fail_i) >= s.max_failures:
                stop = "max_failures"
                break
            if early:  # atlas.simulation.stopping: the same checks, at the same steps, as numba
                nf = len(self.fail_i)
                if nf > n_checked and nf >= s.settle_min_failures:
                    n_checked = nf
                    if settled(self.fail_i, self.fail_t, nf, s.settle_tol, echo0, c_w):
                        stop = "settled"
                        break
                if (step + 1) % ARREST_EVERY == 0 and arrested(
                    t,
                    self.fail_t,
                    nf,
                    self.w(self.u),
                    self.w(self.v, 1),
                    self.intact,
                    self.tip,
                    site,
                    quiet_min,
                    u_fail,
                    c_w,
                ):
                    stop = "arrested"
                    break
        return finish_result(
            s,
            self.kernel,
            self.fail_i,
            self.fail_t,
            self.fail_u,
            self.fail_ahead,
            t,
            self.u,
            self.v,
            self.intact,
            wall=time.perf_counter() - wall0,
            mass_steps=mass_steps,
            beyond=beyond,
            crit_time=self.crit_time,
            snapshots=snapshots,
            engine="numpy",
            prescribed_start=t_presc,
            stop_reason=stop,
            cpu=time.process_time() - cpu0,
            past=self.has_past,
        )


def run_numpy(s: SimulationSettings, kernel, past=None) -> SimulationResult:
    """Run one simulation with the NumPy engine (``s.dt`` already fits the kernel)."""
    return NumpyStepper(s, kernel, past).run()


def _rows_out(x):
    """(N,) for a one-row lattice (the chains), (rows, N) otherwise; a copy."""
    return x[0].copy() if x.ndim == 2 and x.shape[0] == 1 else x.copy()


def finish_result(
    s,
    kernel,
    fail_i,
    fail_t,
    fail_u,
    fail_ahead,
    t,
    u,
    v,
    intact,
    *,
    wall,
    mass_steps,
    beyond,
    crit_time,
    snapshots,
    engine,
    prescribed_start=None,
    stop_reason="t_end",
    active_mass_steps=None,
    cpu=float("nan"),
    past=False,
):
    """The SimulationResult with the run's settings record (failures in time order)."""
    params = dict(getattr(kernel, "params", {}) or {})
    settings = s.record()
    settings.update(
        criterion=kernel.name,
        tau=params.get("tau"),
        D=params.get("D"),
        criterion_params=params,
        t_end=t,
        tension_end=s.tension_end if s.load == "far_field_tension" else None,
        prescribed_start=prescribed_start,
        pseudo_span=params.get("span"),
        snapshots=snapshots,
        max_u_beyond_window=beyond,
        criterion_wall_s=crit_time,
        engine=engine,
        stop_reason=stop_reason,  # t_end, right_end, max_failures, settled, arrested
        # masses actually stepped (the compiled engine skips the masses still at rest ahead
        # of the precursor); mass_steps counts the whole chain for every step
        active_mass_steps=mass_steps if active_mass_steps is None else active_mass_steps,
        cpu_s=cpu,  # process CPU time of the run (the wall time counts other processes' load)
        initial_past=bool(past),  # the criterion state was built with a past before t = 0
    )
    order = np.argsort(np.asarray(fail_t, dtype=float), kind="stable")
    return SimulationResult(
        fail_index=np.asarray(fail_i, dtype=int)[order],
        fail_time=np.asarray(fail_t, dtype=float)[order],
        opening=np.asarray(fail_u, dtype=float)[order],
        ahead=np.asarray(fail_ahead, dtype=bool)[order],
        t_end=t,
        u=_rows_out(u),
        v=_rows_out(v),
        intact=np.array(intact, dtype=bool),
        settings=settings,
        wall_time=wall,
        mass_steps=mass_steps,
    )

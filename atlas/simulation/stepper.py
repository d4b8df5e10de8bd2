"""The NumPy reference engine: velocity Verlet with failures located inside the step.

A step in which some bond fails is redone as sub-steps that end exactly at the interpolated
failure times (``events.first_root`` on the criterion functional with its exact derivative), so
the bond force acts for precisely the part of the step before failure; failures induced within
the same step are found by iterating. The grid of full steps stays uniform, which keeps the
incubation-time ring buffer exact. The compiled engine (``numba_kernels``) is the same algorithm.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from atlas.simulation.events import first_root
from atlas.simulation.model import ChainModel, static_initial_state
from atlas.simulation.settings import SimulationSettings
from atlas.simulation.stopping import ARREST_EVERY, arrested, settled, stop_parameters

__all__ = ["SimulationResult", "initial_state", "run_numpy", "step_for_kernel"]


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
    """(u, v) at t = 0: rest, the static solution, or the given arrays."""
    N = s.n_masses
    u = static_initial_state(N, s.n0, s.force) if s.initial == "static" else np.zeros(N)
    if s.initial_displacement is not None:
        u = np.array(s.initial_displacement, dtype=float)
    v = np.zeros(N)
    if s.initial_velocity is not None:
        v = np.array(s.initial_velocity, dtype=float)
    return u, v


def prescribed_start_time(s: SimulationSettings) -> float:
    if s.prescribed_start is not None:
        return float(s.prescribed_start)
    if s.load == "remote_point_force":
        return float(s.n0 - s.load_site)
    return float(s.n0)


def run_numpy(s: SimulationSettings, kernel, past=None) -> SimulationResult:
    """Run one simulation with the NumPy engine (``s.dt`` already fits the kernel).

    ``past(t, n)``: the displacements before t = 0 (``kernels`` module docstring; e.g. the
    steady state's, ``links.steady_past``), handed to ``kernel.build``; None: the chain rested
    at the initial displacement (the kernel's default)."""
    N, n0, dt = s.n_masses, s.n0, s.dt
    model = ChainModel.from_settings(s)
    intact = model.intact
    u, v = initial_state(s)
    a = model.initial_acceleration(u, v)
    tmp = np.empty(N)
    crit = kernel.build(N, u, dt) if past is None else kernel.build(N, u, dt, past=past)
    prescribed = s.prescribed_speed
    t_presc = prescribed_start_time(s) if prescribed is not None else None

    right_stop = N - s.right_layer - s.stop_margin
    n_steps = int(math.ceil(s.steps_end / dt - 1e-9))
    snap_steps = {int(round(ts / dt)): ts for ts in s.snapshot_times}
    snapshots = {}
    u0b, v0b, a0b = np.empty(N), np.empty(N), np.empty(N)
    fail_i, fail_t, fail_u, fail_ahead = [], [], [], []
    history = []  # (index, time) for the pseudo scheme
    tip = n0  # first intact bond
    win = N if s.window is None else int(s.window)
    t = 0.0
    wall0 = time.perf_counter()
    cpu0 = time.process_time()
    mass_steps = 0
    crit_time = 0.0
    beyond = 0.0
    perf = time.perf_counter

    def undo(state):
        nonlocal tip
        n_before, tip_before, _ = state
        for i in fail_i[n_before:]:
            model.restore_bond(i)
        del fail_i[n_before:], fail_t[n_before:], fail_u[n_before:]
        del fail_ahead[n_before:], history[n_before:]
        tip = tip_before

    def break_bond(i, tf):
        nonlocal tip
        ahead = tip < i  # tip is the first intact bond
        model.break_bond(i, u, a)
        fail_i.append(int(i))
        fail_t.append(tf)
        fail_u.append(float(u[i]))
        fail_ahead.append(ahead)
        history.append((int(i), tf))
        while tip < N and not intact[tip]:
            tip += 1
        crit.on_failure(i, tf, history)
        if model.matched and len(history) > 10:
            (i1, t1), (i2, t2) = history[-11], history[-1]
            if t2 > t1:
                model.load_force[0] = model.base_force * (1.0 + min(abs(i2 - i1) / (t2 - t1), 1.0))

    def replay_step(t, events):
        """Redo the step from its start as sub-steps ending at each failure (theta, bond),
        theta in [0, 1] sorted, so a bond's force acts only before it fails."""
        np.copyto(u, u0b)
        np.copyto(v, v0b)
        np.copyto(a, a0b)
        done = 0.0
        for th, i in events:
            if th > done:
                model.substep(u, v, a, tmp, (th - done) * dt)
                done = th
            break_bond(i, t + th * dt)
        if done < 1.0:
            model.substep(u, v, a, tmp, (1.0 - done) * dt)

    quiet_min, u_fail, site, echo0, c_w = stop_parameters(s, kernel)
    early = bool(s.early_stop) and prescribed is None
    n_checked = 0
    stop = "t_end"
    next_presc = n0
    advance = getattr(crit, "advance", None) if prescribed is None else None
    for step in range(n_steps):
        lo = tip
        hi = min(N, lo + win)
        np.copyto(u0b, u)
        np.copyto(v0b, v)
        np.copyto(a0b, a)
        if advance is not None:
            advance(t + dt)  # pseudo scheme: threshold for this step (constant within it)
        model.substep(u, v, a, tmp, dt)
        if hi < N and step % 50 == 0:
            beyond = max(beyond, float(np.max(np.abs(u[hi:]))))
        if prescribed is not None:
            events = []
            while next_presc < N:
                tf = t_presc + (next_presc - n0) / prescribed
                if tf > t + dt * (1 + 1e-12):
                    break
                events.append((max(tf - t, 0.0) / dt, next_presc))
                next_presc += 1
            if events:
                replay_step(t, events)
            crit.trial(u, v, lo, hi)
        else:
            c0 = perf()
            g = crit.trial(u, v, lo, hi)
            crit_time += perf() - c0
            if g.size and g.max() >= 0:  # fast path: no crossing anywhere in the window
                cross = np.flatnonzero((g >= 0) & intact[lo:hi]) + lo
            else:
                cross = np.zeros(0, dtype=int)
            events = {}  # bond -> theta in [0, 1] (fraction of the step)
            placed = None
            threshold0 = getattr(crit, "threshold", None)
            while cross.size:
                new = [int(i) for i in cross if int(i) not in events]
                if not new:
                    break
                idx = np.array(new)
                g0, d0 = crit.start(idx, u0b, v0b, dt)
                d1 = crit.end_deriv(idx, u, v, dt)
                th = first_root(g0, d0, g[idx - lo], d1)
                if events:
                    # induced by the failures already placed in this step: not before them
                    th = np.maximum(th, max(events.values()))
                events.update({i: float(x) for i, x in zip(new, th, strict=True)})
                if placed is not None:
                    undo(placed)
                placed = (len(fail_i), tip, list(events))
                if threshold0 is not None:
                    crit.threshold = threshold0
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
        if tip >= right_stop:
            stop = "right_end"
            break
        if s.max_failures is not None and len(fail_i) >= s.max_failures:
            stop = "max_failures"
            break
        if early:  # atlas.simulation.stopping: the same checks, at the same steps, as numba
            nf = len(fail_i)
            if nf > n_checked and nf >= s.settle_min_failures:
                n_checked = nf
                if settled(fail_i, fail_t, nf, s.settle_tol, echo0, c_w):
                    stop = "settled"
                    break
            if (step + 1) % ARREST_EVERY == 0 and arrested(
                t, fail_t, nf, u, v, intact, tip, site, quiet_min, u_fail, c_w
            ):
                stop = "arrested"
                break

    wall = time.perf_counter() - wall0
    return finish_result(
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
        wall=wall,
        mass_steps=mass_steps,
        beyond=beyond,
        crit_time=crit_time,
        snapshots=snapshots,
        engine="numpy",
        prescribed_start=t_presc,
        stop_reason=stop,
        cpu=time.process_time() - cpu0,
        past=past is not None,
    )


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
        pseudo_span=params.get("span") if kernel.name == "incubation_pseudo" else None,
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
        u=u.copy(),
        v=v.copy(),
        intact=np.array(intact, dtype=bool),
        settings=settings,
        wall_time=wall,
        mass_steps=mass_steps,
    )

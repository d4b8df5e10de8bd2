"""Link monitor: which fails first along a run, a bond or a horizontal link?

The horizontal links (``atlas.links.strength``) get the bonds' criterion: the same kind
and tau or D, static strength u_h = rho u_s, symmetric in +-x_j with the link elongation x_j(t) =
u_{j+1}(t) - u_j(t) (mass j to mass j + 1). Each criterion's kernel defines its functional on
a link (``kernel.link_functional``, ``atlas.criteria.kernels``), e.g.

- brittle (eq:idbrit0 on a link): |x_j(t)| >= u_h;
- incubation time (eq:itor0 on a link): |(1/tau) int_{t - tau}^{t} x_j dtheta| >= u_h
  (trapezoid rule on the step grid, tau = m dt, as the bonds' ring buffer);
- Tuler-Butcher (eq:TBcrit0 on a link; generalised: exponent p):
  int_0^t (|x_j|/u_h - 1)_+^p dtheta >= D (trapezoid rule per step).

The monitor only *evaluates* these functionals on every link (ahead of the tip and behind it,
the absorbing layers excepted) at the end of every full Verlet step; it does not break links.
Until the first link meets its criterion the chain with breakable links and the monitored chain
are the same, so the monitor is exact for "which fails first": the first link event it records
is the first link failure of the chain with links (up to the step resolution of its time,
interpolated linearly inside the step).

It works by wrapping the bond criterion's kernel spec (``monitor_links``): the wrapped state
forwards the bond protocol (``atlas.criteria.kernels``) unchanged and runs the link
functionals in ``commit``, which sees the whole chain. The wrapper has no compiled form, so
monitored runs use the NumPy reference engine (``engine="auto"`` or ``"numpy"``).

A run started on the Wiener-Hopf steady state (``steady_initial_state``) had a past: the
integral criteria need it over the last tau (IT) for the links and for the bonds, otherwise the
window means of t < tau see a constant past, which overestimates them (a link behind the tip
would meet |x| instead of its window mean). ``steady_past`` gives that past from the profile,
and ``monitor_links(..., past=...)`` loads it into the link windows and, through the kernel
protocol's ``build(..., past=)``, into the bonds' criterion states (IT window, TB damage).

Units: displacements in u_s, times in 1/v_c, rho in units of u_s, link indices = the left mass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from atlas.simulation.api import (
    check_lattice_speed,
    lattice_profile,
    make_kernel,
    simulate_chain,
    simulator_lattice,
)
from atlas.simulation.settings import time_domain_model_of
from atlas.simulation.steady_state import steady_initial_state
from atlas.steady.loads import force_ratio
from atlas.steady.profile import profile as steady_profile

__all__ = [
    "LinkEvent",
    "LinkMonitor",
    "MonitoredKernel",
    "SteadyPast",
    "monitor_links",
    "simulate_with_links",
    "steady_past",
]


@dataclass
class LinkEvent:
    """What the monitor saw along a run (units u_s, 1/v_c).

    ``time``/``link``: the first time a link met its criterion and that link (the left mass'
    index), NaN/-1 if none did; ``tip``: the first intact bond at that time (``link < tip``:
    behind the tip); ``peak``: the largest value over the run and the monitored links of the
    link functional relative to its threshold (brittle, IT: max |x| or |window mean| over u_h;
    TB: max damage over D), with ``peak_link``, ``peak_time``, ``peak_tip``. A link fails iff
    peak >= 1; ``peak * rho`` is the smallest rho that would have held (brittle, IT).
    """

    time: float = math.nan
    link: int = -1
    tip: int = -1
    peak: float = 0.0
    peak_link: int = -1
    peak_time: float = math.nan
    peak_tip: int = -1

    @property
    def failed(self) -> bool:
        return self.link >= 0


class SteadyPast:
    """The past of the steady state that ``steady_initial_state(v, n, n0, u0, phase=phase)``
    starts: u_i(t) = u0 w(i - n0 + phase - v t) for t <= 0 (eta measured from the tip, which was
    v|t| further left; phase 1/2 by default). ``past(t, n) -> u`` (t a float <= 0, n masses), the
    kernel protocol's past (``atlas.criteria.kernels``); ``speed`` = v. Units u_s, 1/v_c."""

    #: the damage integral's reach ahead of the tip (lattice spacings); see ``integral``
    REACH = 100.0
    #: its steps in eta: a coarse grid finds where the rate is positive, those cells (and
    #: their neighbours) are integrated on the fine step. The support near the tip can be
    #: short (~0.05 at TB D = 0.1, v = 0.2), and the trapezoid error at its ends is
    #: ~(step/width)^2: 2 % with the coarse step alone, ~1e-5 with the fine one (tests)
    STEP = 1.0 / 128.0
    FINE = 64  # sub-intervals per coarse cell

    def __init__(self, v, u0, n0, profile=None, phase=0.5):
        if profile is None:
            profile = steady_profile
        self.speed, self.u0, self.n0, self.profile = float(v), float(u0), int(n0), profile
        self.phase = float(phase)

    def _eta(self, n):
        return np.arange(int(n)) - self.n0 + self.phase

    def __call__(self, t, n):
        eta = self._eta(n) - self.speed * float(t)
        return self.u0 * np.asarray(self.profile(self.speed, eta), dtype=float).reshape(-1)

    def integral(self, fn, n):
        """int_{-inf}^0 fn(u_i(t)) dt = (1/v) int_{eta_i}^inf fn(u0 w(s)) ds per bond, for a
        rate fn that vanishes at u0 w < u_s (the TB damage of eq:TBcrit0). One trapezoid on
        [0, REACH] in s (steps STEP and STEP/FINE), shared by all bonds: fn(u0 w) vanishes
        beyond REACH for an admissible state (u0 w < u_s in the far field, the TB
        admissibility condition).
        Bonds behind the tip (eta_i < 0, broken) get the value at eta = 0 (their damage is
        never used); bonds beyond REACH get 0."""
        eta = self._eta(n)
        k_max = int(round(self.REACH / self.STEP))
        s = self.STEP * np.arange(k_max + 1)

        def rate(x):
            w = np.asarray(self.profile(self.speed, x), dtype=float).reshape(-1)
            return np.asarray(fn(self.u0 * w), dtype=float).reshape(-1)

        f = rate(s)
        seg = 0.5 * self.STEP * (f[1:] + f[:-1])
        hot = (f[1:] > 0) | (f[:-1] > 0)
        hot[1:] |= hot[:-1].copy()
        hot[:-1] |= hot[1:].copy()
        cells = np.flatnonzero(hot)
        if cells.size:  # the cells where the rate is positive: trapezoid on the fine step
            q = np.arange(self.FINE + 1) / self.FINE
            x = (s[cells][:, None] + self.STEP * q[None, :]).reshape(-1)
            fv = rate(x).reshape(cells.size, self.FINE + 1)
            h = self.STEP / self.FINE
            seg[cells] = h * (fv.sum(axis=1) - 0.5 * (fv[:, 0] + fv[:, -1]))
        tail = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])  # int_{s_k}^{REACH}
        return np.interp(np.clip(eta, 0.0, None), s, tail, right=0.0) / self.speed


def steady_past(
    v: float, u0: float, n0: int, *, profile=None, lattice=None, phase: float = 0.5
) -> SteadyPast:
    """The past of the steady state that ``steady_initial_state(v, n, n0, u0, phase=phase)``
    starts: u_i(t) = u0 w(i - n0 + phase - v t) for t <= 0 (``SteadyPast``; pass it as ``past=``
    to ``simulate_chain``). Units u_s, 1/v_c.

    ``lattice``: ``atlas.lattices.chain.chain(gamma, beta)`` (default Slepyan's chain; the strip is
    refused: the 1-D simulator runs chains only): w is that lattice's Wiener-Hopf profile
    (``atlas.profile(..., lattice=)``) and 0 < v < c; give ``steady_initial_state`` and the run
    the same lattice. ``profile``: any callable ``profile(v, eta, derivative=0)`` instead."""

    lat = simulator_lattice(lattice)
    if lattice is not None or profile is not None:
        check_lattice_speed(v, lat)
    if profile is None and lattice is not None:
        profile = lattice_profile(lat)
    return SteadyPast(v, u0, n0, profile, phase)


class LinkMonitor:
    """The link functional of one run on links ``lo .. hi-1`` (see the module docstring):
    ``kernel.link_functional(rho, x_init, dt, past_x)`` gives per link a value and its level;
    the monitor records the first event and the peak."""

    def __init__(self, kernel, rho, n, u_init, dt, *, lo, hi, past=None, cone=None):
        make = getattr(kernel, "link_functional", None)
        if make is None:
            raise ValueError(
                f"criterion={kernel.name!r}: its kernel has no link functional "
                "(kernel.link_functional, atlas.criteria.kernels)"
            )
        if not (np.isfinite(rho) and rho > 0):
            raise ValueError(f"rho={rho!r} out of range: valid (0, inf)")
        if not (0 <= lo < hi <= n - 1):
            raise ValueError(f"links {lo}..{hi} out of range: valid 0 <= lo < hi <= {n - 1}")
        self.rho = float(rho)
        self.lo, self.hi, self.dt = int(lo), int(hi), float(dt)
        self.cone = cone  # (speed, margin): ignore links the chain's ends have reached
        self.j = np.arange(self.lo, self.hi)
        self.event = LinkEvent()
        x0 = self._x(np.asarray(u_init, dtype=float))
        past_x = None if past is None else (lambda t: self._x(past(t, n)))
        self.functional = make(self.rho, x0, self.dt, past_x)
        self.value_prev = self.functional.value

    def _x(self, u):
        return u[self.lo + 1 : self.hi + 1] - u[self.lo : self.hi]

    @property
    def threshold(self) -> float:
        """Failure level of the monitored value (u_h = rho u_s for brittle and IT, D for TB)."""
        return self.functional.level

    def update(self, u, t, tip):
        """The state at the end of a full step (time t); records the first event and the peak."""
        value = self.functional.update(self._x(u))
        level = self.threshold
        prev_all, self.value_prev = self.value_prev, value
        if self.cone is not None:
            # links the ends' influence has reached (a disturbance from an end travels at
            # most at the long-wave speed c, plus a margin for the discrete chain's
            # exponentially small precursor) do not belong to the infinite chain any more
            c, margin = self.cone
            reach = c * t + margin
            value = np.where((self.j >= self.lo + reach) & (self.j < self.hi - reach), value, 0.0)
        j = int(np.argmax(value))
        rel = float(value[j]) / level
        ev = self.event
        if rel > ev.peak:
            ev.peak, ev.peak_link, ev.peak_time, ev.peak_tip = rel, self.lo + j, t, int(tip)
        if not ev.failed and rel >= 1.0:
            hit = np.flatnonzero(value >= level)
            # the first crossing inside the step (linear interpolation of each link's value)
            prev = prev_all[hit]
            frac = np.clip(
                (level - prev) / np.where(value[hit] > prev, value[hit] - prev, 1.0), 0.0, 1.0
            )
            first = int(np.argmin(frac))
            ev.time = t - self.dt + float(frac[first]) * self.dt
            ev.link, ev.tip = self.lo + int(hit[first]), int(tip)


class _MonitoredState:
    """A bond kernel state that also runs a ``LinkMonitor`` in ``commit`` (whole chain)."""

    def __init__(self, inner, monitor, dt):
        object.__setattr__(self, "_inner", inner)
        object.__setattr__(self, "monitor", monitor)
        object.__setattr__(self, "_n", 0)
        object.__setattr__(self, "_dt", dt)

    def __getattr__(self, name):  # trial, start, end_deriv, on_failure, advance, threshold
        return getattr(self._inner, name)

    def __setattr__(self, name, value):  # the engine restores ``threshold`` before replays
        setattr(self._inner, name, value)

    def commit(self, u, v, lo, hi):
        self._inner.commit(u, v, lo, hi)
        object.__setattr__(self, "_n", self._n + 1)
        # the engine's criterion window starts at the tip (the first intact bond): lo
        self.monitor.update(u, self._n * self._dt, lo)


@dataclass(eq=False)
class MonitoredKernel:
    """Kernel spec (``atlas.simulation.kernels`` protocol) of a bond criterion with a link
    monitor; ``monitor`` is the last run's ``LinkMonitor`` (``monitor.event``)."""

    inner: object
    rho: float
    links: tuple | None = None  # (lo, hi) link range; None: between the absorbing layers
    past: object = None  # past(t, n) -> u for t <= 0 (``steady_past``) or None: at rest
    layers: tuple = (0, 0)  # (left_layer, right_layer) of the run, excluded by default
    cone: tuple | None = None  # (speed, margin): links reached from the ends are ignored
    monitor: LinkMonitor | None = field(default=None, init=False)

    @property
    def name(self):
        return self.inner.name

    @property
    def params(self):
        return self.inner.params

    @property
    def step_multiple(self):
        return self.inner.step_multiple

    @property
    def memory(self):
        return getattr(self.inner, "memory", 0.0)

    @property
    def failure_opening_floor(self):
        return getattr(self.inner, "failure_opening_floor", None)

    # no compiled_state: the NumPy engine runs it

    def build(self, n, u_init, dt, past=None):
        past = self.past if past is None else past
        # the bonds' criterion state gets the same past (kernel protocol: IT window, TB damage)
        state = (
            self.inner.build(n, u_init, dt)
            if past is None
            else self.inner.build(n, u_init, dt, past=past)
        )
        lo, hi = self.links if self.links is not None else (self.layers[0], n - 1 - self.layers[1])
        self.monitor = LinkMonitor(
            self.inner,
            self.rho,
            n,
            u_init,
            dt,
            lo=lo,
            hi=hi,
            past=past,
            cone=self.cone,
        )
        return _MonitoredState(state, self.monitor, dt)


def monitor_links(
    kernel, rho, *, links=None, past=None, layers=(0, 0), cone=None
) -> MonitoredKernel:
    """Wrap a bond kernel spec (``kernel_for(...)``) with a link monitor at u_h = rho u_s."""
    return MonitoredKernel(
        kernel, float(rho), links=links, past=past, layers=tuple(layers), cone=cone
    )


def simulate_with_links(
    force,
    rho,
    *,
    criterion="brittle",
    tau=None,
    D=None,
    p=None,
    start_speed=None,
    links=None,
    cone_margin=10.0,
    **options,
):
    """``simulate_chain`` with a link monitor: returns (SimulationResult, LinkEvent).

    ``start_speed``: start on the Wiener-Hopf steady state at that speed (u0 from
    F = Phi_load(v) u0), with its past loaded into the link windows and the bonds' criterion
    states (``steady_past``); None: from rest (or the given initial arrays). ``options``: the
    fields of ``SimulationSettings`` (the engine is the NumPy one). The monitor ignores the links
    that the chain's ends can have influenced by time t (closer than c t + ``cone_margin`` to
    the end of the layers, c the long-wave speed): there the finite chain's boundaries (the
    dashpot end is exact for long waves only; the layers) have changed the infinite chain's
    state, whose links are the question; ``cone_margin=None`` monitors every link.
    """

    kernel = make_kernel(criterion, tau=tau, D=D, p=p)
    past = None
    if start_speed is not None:
        load = options.get("load", "remote_point_force")
        if load != "incident_wave":
            raise ValueError(
                f"start_speed needs load='incident_wave' (a uniform past behind "
                f"the tip); got load={load!r}"
            )
        n, n0 = int(options.get("n_masses", 2000)), int(options.get("n0", 200))
        u0 = float(force) / float(np.asarray(force_ratio(start_speed, load)).ravel()[0])
        u, vel = steady_initial_state(start_speed, n, n0, u0)
        options.update(initial_displacement=u, initial_velocity=vel)
        past = steady_past(start_speed, u0, n0)
    layers = (int(options.get("left_layer", 0)), int(options.get("right_layer", 40)))
    c = time_domain_model_of(options.get("lattice")).max_wave_speed
    cone = None if cone_margin is None else (c, float(cone_margin))
    mk = monitor_links(kernel, rho, links=links, past=past, layers=layers, cone=cone)
    options.setdefault("engine", "numpy")
    r = simulate_chain(force, kernel=mk, **options)
    return r, mk.monitor.event

"""The time-domain kernel protocol: how the simulator asks a criterion whether a bond has failed.

A criterion's ``kernel(**params)`` hook (``atlas.criteria.base.Criterion``) returns a *kernel
spec*; the simulator (``atlas.simulation``) reaches the criterion through it and nothing else.
``KernelSpec`` below is a base class with the defaults; any object with the same attributes
works.

The kernel spec
---------------
- ``name`` (str) and ``params`` (dict of floats): recorded in the run's settings;
- ``step_multiple`` (float or None): a time the Verlet step must divide (the incubation time
  tau of a ring-buffer window); the simulator reduces dt to ``step_multiple/ceil(...)``;
- ``memory`` (float): how long the criterion remembers the past (tau; 0 for brittle and the
  damage criteria): the arrest rule waits that much longer (``atlas.simulation.stopping``);
- ``failure_opening_floor`` (float): the lowest opening at which a bond can fail (u_s = 1, the
  pseudo-instantaneous IT scheme u_s/max Psi): the arrest rule's energy margin;
- ``build(n, u_init, dt, past=None)``: a fresh NumPy *kernel state* (below) for n bonds whose
  history before t = 0 is the displacement ``u_init`` (at rest there forever), or, with
  ``past``, the displacements ``past(t, n)`` at t <= 0 (``past(0, n)`` = u_init; e.g. the steady
  state's u_i(t) = u0 w(i - n0 + 1/2 - v t), ``atlas.simulation.links.steady_past``). ``past``
  may carry ``speed`` (the steady speed) and ``integral(fn, n)`` = int_{-inf}^0 fn(u_i(t)) dt
  per bond (the damage criteria need it: their memory has no finite window). Kernels of
  plug-in criteria get ``past`` (a keyword) only when a run has one;
- ``compiled_state(n, u_init, dt, past=None)`` (optional): the compiled engine's state, a
  namedtuple of arrays and scalars whose class was registered with
  ``atlas.criteria.compiled.register_compiled``. A kernel without it runs on the NumPy engine only;
- ``link_functional(rho, x_init, dt, past_x=None)`` (optional): the same criterion on the
  horizontal links in the time domain (``atlas.simulation.links``): an object with ``level``
  and ``update(x) -> value`` per link (x the link elongations at the end of a step); a link
  meets its criterion where value >= level.

The NumPy kernel state
----------------------
Five methods, in units u_s = 1 (the simulator works in units of the static strength), on the
bonds ``lo .. hi-1`` (the criterion window ahead of the tip):

- ``trial(u, v, lo, hi) -> g``: the functional g at the end of the step just taken, from the
  committed state (g >= 0: the bond meets the criterion). Must not change the committed state.
- ``start(idx, u0, v0, dt) -> (g0, dg0)`` and ``end_deriv(idx, u, v, dt) -> dg1``: g and its
  exact time derivative (times dt) at the start and end of the step for the bonds ``idx``;
  the event locator interpolates between them (cubic Hermite, ``hermite``).
- ``commit(u, v, lo, hi)``: accept the step (history, damage, ring buffers advance).
- ``on_failure(i, t, history)``: bond i failed at t (``history``: list of (bond, time)).
  Optional ``advance(t)``: called before each step; optional ``threshold`` attribute: restored
  by the engine before it replays a step.

The compiled state
------------------
The compiled engine calls six functions of the state (``trial``, ``start_end``, ``commit``,
``advance``, ``on_failure``, ``restore``: the stubs of ``atlas.criteria.compiled``), which
dispatch on the state's namedtuple class to the functions its criterion registered
(``atlas.criteria.compiled.register_compiled``; numba ``overload``, so each criterion gets its
own specialisation of the engine, cached per machine for the built-ins). They are the NumPy
state's rules, operation for operation, so both engines place failures at the same times:

- ``trial(state, lo, hi, top, u) -> (hit, g)``: g at the end of the step on [lo, hi) written
  into the array g (returned); hit >= 0 if some g >= 0 there (a flag). The engine reads g
  only where hit >= 0, so a trial may leave g unwritten when hit < 0. ``top``: the active
  extent (masses >= top are exactly at rest, their criterion state is their initial one);
- ``start_end(state, i, u0, v0, u, v, dt) -> (g0, dg0, dg1)``: bond i's functional at the
  step's start and the derivatives (times dt) at both ends;
- ``commit(state, lo, hi, top, u) -> state``: accept the step (may return a new namedtuple, e.g.
  with swapped buffers);
- ``advance(state, t) -> state``, ``on_failure(state, i, t, fail_i, fail_t, n_fail) -> state``,
  ``restore(state, saved) -> state``: the crack-speed estimate of the criteria that keep one
  (the default returns the state unchanged); ``restore`` gets the state at the step's start
  before the engine replays the step.

Units: u in u_s, t in 1/v_c, bonds and masses indexed along the chain.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "U_S",
    "FailureSpeedEstimate",
    "KernelSpec",
    "hermite",
    "no_extra",
    "past_samples",
    "positive",
    "span_of",
    "steps_per",
]

U_S = 1.0  # static strength; the simulator works in units of u_s


class KernelSpec:
    """Defaults of the kernel-spec protocol (module docstring); subclasses set ``name``,
    ``params`` and ``build``."""

    name: str = ""
    params: dict = {}
    step_multiple: float | None = None
    memory: float = 0.0
    failure_opening_floor: float = U_S

    def build(self, n, u_init, dt, past=None):
        raise NotImplementedError

    def __repr__(self) -> str:
        text = ", ".join(f"{k}={v!r}" for k, v in self.params.items())
        return f"<kernel {self.name}({text})>"


# ----------------------------------------------------------------------------------------------
# parameters
# ----------------------------------------------------------------------------------------------
def positive(name, value, hi=1e3):
    """A float in (0, hi], else a ValueError naming ``name`` and the range."""
    if value is None:
        raise ValueError(f"{name} is required: valid (0, {hi:g}]")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r} out of range: valid (0, {hi:g}]") from None
    if not (np.isfinite(x) and 0 < x <= hi):
        raise ValueError(f"{name}={value!r} out of range: valid (0, {hi:g}]")
    return x


def no_extra(name, kw, allowed):
    """ValueError if ``kw`` holds a parameter (not None) that the kernel of ``name`` lacks."""
    extra = [k for k, v in kw.items() if v is not None]
    if extra:
        raise ValueError(f"criterion {name!r} takes {list(allowed)}, not {extra}")


def steps_per(tau, dt) -> int:
    """m = tau/dt, the whole number of steps in a window (the simulator chose dt so)."""
    m = int(round(tau / dt))
    if m < 1 or abs(m * dt - tau) > 1e-9 * max(tau, 1.0):
        raise ValueError(f"tau={tau} must be a positive multiple of dt={dt}")
    return m


def span_of(value, name="span"):
    """The number of failure intervals of a crack-speed estimate: an integer in [1, 100]."""
    if not (float(value).is_integer() and 1 <= value <= 100):
        raise ValueError(f"{name}={value!r} out of range: valid [1, 100] (integer)")
    return int(value)


# ----------------------------------------------------------------------------------------------
# the past before t = 0 (shared by both engines: the same arrays, so the same bits)
# ----------------------------------------------------------------------------------------------
def past_samples(past, n, u_init, dt, count):
    """rows[q] = u(t = -q dt), q = 0..count (rows[0] = u_init exactly). Bonds beyond the last
    nonzero u_init get 0 (the compiled engine skips masses exactly at rest: their criterion
    state must be that of a bond that never moved)."""
    u_init = np.asarray(u_init, dtype=float)
    rows = np.empty((count + 1, n))
    rows[0] = u_init
    for q in range(1, count + 1):
        rows[q] = np.asarray(past(-q * dt, n), dtype=float).reshape(-1)
    nz = np.flatnonzero(u_init)
    rows[:, (int(nz[-1]) + 1 if nz.size else 0) :] = 0.0
    if not np.all(np.isfinite(rows)):
        raise ValueError("past(t, n) is not finite on [-tau, 0]")
    return rows


# ----------------------------------------------------------------------------------------------
# the crack-speed estimate of the kernels that keep one
# ----------------------------------------------------------------------------------------------
class FailureSpeedEstimate:
    """The crack-speed estimate v~ of the kernels that need one (pseudo-instantaneous IT,
    structural-temporal): from the failures, relaxed while none happens. A state using it
    sets ``span``, ``v_last``, ``t_last``, ``GRACE`` and ``_set_speed(speed)``."""

    def on_failure(self, i, t, history):
        """v~ = |i_last - i_first|/(t_last - t_first) over the last ``span`` intervals."""
        if len(history) < 2:
            return
        n = min(self.span, len(history) - 1)
        (i1, t1), (i2, t2) = history[-1 - n], history[-1]
        self.t_last = t2
        if t2 <= t1:
            return  # simultaneous failures: keep the previous estimate
        self.v_last = abs(i2 - i1) / (t2 - t1)
        self._set_speed(self.v_last)

    def advance(self, t):
        """Relax v~ while no bond fails: v~(t) = min(v~, grace/(t - t_last)).

        Without it the scheme can deadlock: from rest the first failures come in quick
        succession, v~ is near 1, Psi(v~, tau) small, the threshold u_s/Psi out of reach and no
        later failure ever corrects v~. The time since the last failure bounds the current
        interval from below; ``GRACE`` = 1.5 leaves a steady sequence untouched.
        """
        if self.v_last is None:
            return
        wait = t - self.t_last
        if wait * self.v_last > self.GRACE:
            self._set_speed(self.GRACE / wait)


# ----------------------------------------------------------------------------------------------
# the cubic Hermite interpolant (event location, the structural-temporal history)
# ----------------------------------------------------------------------------------------------
def hermite(theta, g0, d0, g1, d1):
    """Cubic Hermite interpolant on [0, 1]; d0, d1 are the derivatives times the step."""
    t2 = theta * theta
    t3 = t2 * theta
    return (
        (2 * t3 - 3 * t2 + 1) * g0
        + (t3 - 2 * t2 + theta) * d0
        + (-2 * t3 + 3 * t2) * g1
        + (t3 - t2) * d1
    )

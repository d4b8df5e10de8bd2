"""The compiled side of the kernel protocol (``atlas.criteria.kernels``): the six functions the
compiled engine calls on a criterion state, dispatched on the state's namedtuple class.

A criterion registers its compiled functions for its state class (``register_compiled``); the
stubs below are numba ``overload``s that look the class up while the engine is compiled, so the
engine gets one specialisation per criterion (cached per machine for the built-ins' states,
compiled once per process for a plug-in loaded from a file). See ``atlas.criteria.kernels`` for
what each function does. This module imports numba: the criteria import it only where they
build a compiled state.
"""

from __future__ import annotations

from numba import njit
from numba.extending import overload

from atlas.criteria.kernels import hermite

__all__ = [
    "advance",
    "commit",
    "hermite_scalar",
    "on_failure",
    "register_compiled",
    "restore",
    "start_end",
    "trial",
]

#: ``hermite`` compiled for scalars (the same operations)
hermite_scalar = njit(cache=True, error_model="numpy", inline="always")(hermite)


_IMPLS: dict[str, dict[type, object]] = {
    "trial": {},
    "start_end": {},
    "commit": {},
    "advance": {},
    "on_failure": {},
    "restore": {},
}


def trial(state, lo, hi, top, u):
    """(hit, g): the functional at the end of the step on [lo, hi) (compiled protocol)."""
    raise NotImplementedError("compiled protocol: call it from a numba function")


def start_end(state, i, u0, v0, u, v, dt):
    """(g0, dg0, dg1) of bond i (compiled protocol)."""
    raise NotImplementedError("compiled protocol: call it from a numba function")


def commit(state, lo, hi, top, u):
    """The state after the step is accepted (compiled protocol)."""
    raise NotImplementedError("compiled protocol: call it from a numba function")


def advance(state, t):
    """The state before the step that ends at t (compiled protocol)."""
    raise NotImplementedError("compiled protocol: call it from a numba function")


def on_failure(state, i, t, fail_i, fail_t, n_fail):
    """The state after bond i failed at t, the n_fail-th failure (compiled protocol)."""
    raise NotImplementedError("compiled protocol: call it from a numba function")


def restore(state, saved):
    """The state to replay a step from, given ``saved`` at its start (compiled protocol)."""
    raise NotImplementedError("compiled protocol: call it from a numba function")


@njit(cache=True, error_model="numpy", inline="always")
def _same_advance(state, t):
    return state


@njit(cache=True, error_model="numpy", inline="always")
def _same_on_failure(state, i, t, fail_i, fail_t, n_fail):
    return state


@njit(cache=True, error_model="numpy", inline="always")
def _same_restore(state, saved):
    return state


def register_compiled(
    state_class, *, trial, start_end, commit, advance=None, on_failure=None, restore=None
) -> None:
    """Register the compiled functions (numba dispatchers) of a criterion state class (a
    namedtuple): the compiled engine then runs states of that class. The optional three
    default to returning the state unchanged."""
    impls = {
        "trial": trial,
        "start_end": start_end,
        "commit": commit,
        "advance": advance or _same_advance,
        "on_failure": on_failure or _same_on_failure,
        "restore": restore or _same_restore,
    }
    for stub, impl in impls.items():
        _IMPLS[stub][state_class] = impl


def _impl(stub, state_type):
    return _IMPLS[stub].get(getattr(state_type, "instance_class", None))


@overload(trial, jit_options={"cache": True}, inline="always")
def _trial_impl(state, lo, hi, top, u):
    f = _impl("trial", state)
    if f is not None:
        return lambda state, lo, hi, top, u: f(state, lo, hi, top, u)


@overload(start_end, jit_options={"cache": True}, inline="always")
def _start_end_impl(state, i, u0, v0, u, v, dt):
    f = _impl("start_end", state)
    if f is not None:
        return lambda state, i, u0, v0, u, v, dt: f(state, i, u0, v0, u, v, dt)


@overload(commit, jit_options={"cache": True}, inline="always")
def _commit_impl(state, lo, hi, top, u):
    f = _impl("commit", state)
    if f is not None:
        return lambda state, lo, hi, top, u: f(state, lo, hi, top, u)


@overload(advance, jit_options={"cache": True}, inline="always")
def _advance_impl(state, t):
    f = _impl("advance", state)
    if f is not None:
        return lambda state, t: f(state, t)


@overload(on_failure, jit_options={"cache": True}, inline="always")
def _on_failure_impl(state, i, t, fail_i, fail_t, n_fail):
    f = _impl("on_failure", state)
    if f is not None:
        return lambda state, i, t, fail_i, fail_t, n_fail: f(state, i, t, fail_i, fail_t, n_fail)


@overload(restore, jit_options={"cache": True}, inline="always")
def _restore_impl(state, saved):
    f = _impl("restore", state)
    if f is not None:
        return lambda state, saved: f(state, saved)

"""Compiled re-integrating incubation-time kernel: the ring buffer's window re-summed row by row
every step (the order of ``np.sum`` over axis 0), O(m) per bond-step: the reference against
which the running sums of ``_compiled.incubation`` are measured."""

from __future__ import annotations

from collections import namedtuple

from numba import njit

from atlas.criteria._compiled.incubation import IncubationState, start_end, update
from atlas.criteria.compiled import register_compiled

#: the fields of ``IncubationState`` (a class of its own: the compiled engine dispatches on it)
ReintegrateState = namedtuple("ReintegrateState", IncubationState._fields)


def state(cs: IncubationState) -> ReintegrateState:
    return ReintegrateState(*cs)


@njit(cache=True, inline="always")
def trial(cs, lo, hi, top, u):
    buf, S_new = cs.buf, cs.S_new
    R = buf.shape[0]
    for i in range(lo, hi):
        S_new[i] = buf[0, i]
    for r in range(1, R):
        for i in range(lo, hi):
            S_new[i] += buf[r, i]
    return update(cs, lo, hi, u, S_new), cs.g_new


@njit(cache=True, inline="always")
def commit(cs, lo, hi, top, u):
    buf, sig = cs.buf, cs.sig
    R = buf.shape[0]
    k1 = (cs.k_row + 1) % R
    for i in range(lo, hi):
        buf[k1, i] = sig[i]
    return ReintegrateState(buf, cs.S_new, cs.S, cs.g_new, cs.g, sig, cs.c_m, k1, cs.count + 1)


register_compiled(ReintegrateState, trial=trial, start_end=start_end, commit=commit)

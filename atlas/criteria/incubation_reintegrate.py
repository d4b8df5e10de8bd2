"""The incubation-time criterion with a re-integrating simulator kernel: the reference of the
ring buffer.

Its steady states are the incubation-time criterion's (``atlas.criteria.incubation``: the same
functional, cube and link functional); what differs is the time-domain kernel, which re-sums the
whole window of the last tau every step (O(m) per bond-step, m = tau/dt) instead of updating a
running sum. The two place failures at the same times to round-off (the ring buffer is re-summed
every 4096 steps); this kernel measures what the running sums cost in accuracy and the ring
buffer gains in speed. No cube of its own.

Units: tau in 1/v_c.
"""

from __future__ import annotations

from atlas.criteria._compiled import incubation, incubation_reintegrate  # lazy: numba
from atlas.criteria.incubation import (
    INCUBATION,
    IncubationKernel,
    IncubationState,
    IncubationTime,
)
from atlas.criteria.kernels import no_extra

__all__ = ["INCUBATION_REINTEGRATE", "IncubationReintegrate", "ReintegrateKernel"]


class ReintegrateState(IncubationState):
    """``IncubationState`` re-summing its window every step."""

    reintegrate = True


class ReintegrateKernel(IncubationKernel):
    name = "incubation_reintegrate"
    state_class = ReintegrateState

    def compiled_state(self, n, u_init, dt, past=None):

        return incubation_reintegrate.state(incubation.state(*self.window(n, u_init, dt, past)))


class IncubationReintegrate(IncubationTime):
    """The incubation-time criterion, simulated with the re-integrating kernel."""

    name = "incubation_reintegrate"
    label = "IT (re-integrated)"
    long_name = "incubation time, re-integrating simulator kernel"
    has_cube = False

    @property
    def steady_criterion(self):
        return INCUBATION

    def kernel(self, tau=None, **params):
        no_extra(self.name, params, ("tau",))
        return ReintegrateKernel(tau)


INCUBATION_REINTEGRATE = IncubationReintegrate()

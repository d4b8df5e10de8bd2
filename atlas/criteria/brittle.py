"""The ideally brittle criterion as an atlas criterion: a bond breaks when u reaches u_s.

The tip bond breaks at u0 = u_s, so the strength ratio is 1; the steady state is admissible iff w <
1 everywhere ahead of the tip (eta > 0), the undamped waves ahead included. It has no parameter, and
its mask is the profiles cube's ``brittle_admissible`` (refined there by
``atlas.steady.profile.peak_ahead``); this object serves the registry-driven tools (queries, fits,
the simulator) and the brittle limits of the other criteria.

Its simulator kernel (eq:idbrit0 in time: g = u - u_s, ``BrittleKernel``), its link functional
(x* = sup |delta| over the whole line, far field included) and its time-domain link functional
(|x_j| against u_h) live here; the compiled kernel in ``atlas.criteria._compiled.brittle``.
"""

from __future__ import annotations

import numpy as np

from atlas.criteria._compiled import brittle  # lazy on purpose: numba
from atlas.criteria.base import Criterion, Evaluation
from atlas.criteria.kernels import U_S, KernelSpec, no_extra

__all__ = ["BRITTLE", "Brittle", "BrittleKernel", "BrittleLinks", "BrittleState"]


class Brittle(Criterion):
    name = "brittle"
    label = "brittle"
    long_name = "ideally brittle"
    references = "the paper's section on the ideally brittle chain (eq:orig, fig:dispb)"
    ratio_name = "ratio"
    ratio_long_name = "brittle strength ratio u_s/u0 (= 1)"
    ratio_description = "u0 = u_s: the tip bond breaks when its elongation reaches u_s"
    admissible_description = "1 where w < 1 for all eta > 0 (no bond ahead reaches u_s first)"
    parameters = ()
    #: its mask lives in profiles.nc (brittle_admissible): no cube of its own
    has_cube = False
    mask_source = ("profiles", "brittle_admissible")

    def evaluate(self, samples, grid) -> Evaluation:
        # sup of w ahead on the samples (w(0) = 1 is the tip itself) and in the far field
        peak = max(float(np.max(samples.w[1:])), samples.far_sup if samples.wave_k.size else 0.0)
        return Evaluation(ratio=np.float64(1.0), admissible=np.bool_(peak < 1.0))

    def link_demand(self, history, grid):
        """x* = sup |delta| over the whole line (the far field's sup included)."""
        return np.float64(max(history.sup_abs(), float(history.far_sup(0.0)[0])))

    def kernel(self, **params):
        no_extra(self.name, params, ())
        return BrittleKernel()


class BrittleState:
    """The NumPy kernel state: g = u - threshold (eq:idbrit0, threshold u_s)."""

    def __init__(self, n, u_init, dt):
        self.threshold = U_S

    def trial(self, u, v, lo, hi):
        return u[lo:hi] - self.threshold

    def start(self, idx, u0, v0, dt):
        return u0[idx] - self.threshold, v0[idx] * dt

    def end_deriv(self, idx, u, v, dt):
        return v[idx] * dt

    def commit(self, u, v, lo, hi):
        pass

    def on_failure(self, i, t, history):
        pass


class BrittleLinks:
    """The brittle criterion on the horizontal links in time: |x_j| against u_h = rho u_s."""

    def __init__(self, rho, x_init, dt, past_x=None):
        self.level = float(rho)
        self.value = np.abs(x_init)

    def update(self, x):
        return np.abs(x)


class BrittleKernel(KernelSpec):
    """The simulator kernel of the brittle criterion (``atlas.criteria.kernels`` protocol)."""

    name = "brittle"

    def __init__(self):
        self.params = {}

    def build(self, n, u_init, dt, past=None):
        return BrittleState(n, u_init, dt)  # no memory: the past does not matter

    def compiled_state(self, n, u_init, dt, past=None):

        return brittle.state(n)

    def link_functional(self, rho, x_init, dt, past_x=None):
        return BrittleLinks(rho, x_init, dt, past_x)


BRITTLE = Brittle()

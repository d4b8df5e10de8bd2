"""The bound on the error of a computed profile w = u/u0 that the atlas stores and reports.

The solver's own estimate (``SteadyState.error_estimate``: neglected spectral tail and
aliasing, atlas.solver.wiener_hopf) alone understates the error next to the top speed, where
the deviation of the computed w(0) from its exact value 1 (the normalisation u0 = u(0)) was
5-8 times larger. The bound is therefore W_SAFETY times the larger of the two:

    w_error_bound = W_SAFETY * max(solver estimate, |w(0) - 1|).

W_SAFETY = 30: max over eta of |w - w at twice the resolution| (``Resolution.scaled(2)``) was
measured at up to 24 times the larger of the two, at levels of 1e-10 (v = 0.005, 0.99), and 4
times at 1e-7 (v = 0.9999); where the ratio came out larger, 51 and 60 next to the top speed,
the finer solve was the worse one, its own |w(0) - 1| as large as the difference
(tests/steady/test_w_error.py checks the bound against the finer solve). The profiles cube
stores this bound as ``w_error_estimate`` and ``atlas query`` adds it to every answer's error.
"""

from __future__ import annotations

import math

__all__ = ["W_ERROR_DEFINITION", "W_SAFETY", "w_error_bound"]

#: the factor on the larger of the solver's estimate and |w(0) - 1| (module docstring)
W_SAFETY = 30.0
#: the bound's definition in words (the cube variable's description, the docs)
W_ERROR_DEFINITION = (
    f"{W_SAFETY:g} x max(the solver's own estimate of the neglected spectral tail and aliasing, "
    "|w(0) - 1|), w(0) = 1 being exact by the normalisation u0 = u(0)"
)


def w_error_bound(solver_estimate: float, w0: float) -> float:
    """Bound on max over eta of |error in w| (units of u0) of a profile whose solver estimate
    is ``solver_estimate`` and whose computed value at the tip is ``w0`` (module docstring).
    Not finite (NaN where no steady state exists) stays not finite."""
    est, dev = float(solver_estimate), abs(float(w0) - 1.0)
    if not (math.isfinite(est) and math.isfinite(dev)):
        return math.nan if math.isnan(est) or math.isnan(dev) else math.inf
    return W_SAFETY * max(est, dev)

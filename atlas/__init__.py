"""Admissibility Atlas: steady crack propagation in Slepyan's chain.

Units throughout: lattice spacing 1, k = M = 1, v_c = sqrt(k/M) = 1; speeds are v/v_c,
lengths are in lattice spacings, times (tau, D) are in units of 1/v_c.
"""

__version__ = "0.1.0"

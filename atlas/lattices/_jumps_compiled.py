"""Compiled recursion of ``EquationSystem.jump_table`` (atlas.lattices.base): six small
matrix-vector steps that NumPy makes as ~30 calls on arrays of a few entries (~40 us a table,
three tables a solve).

Imported lazily (numba costs ~0.3 s to import; the command line never needs it).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def jump_recursion(op, scale, tip_cols, bte, tip_values, bonded, J):
    """J[n + 2] = scale (op J[n] - bte tip_values[n] at tip_cols), n = 0..len(J) - 3, with
    the entries ``bonded`` of J[n + 2] zeroed where tip_values[n] is unknown
    (n >= len(tip_values)); J[0], J[1] as given (zero: u in C^1)."""
    size = op.shape[0]
    acc = np.empty(size)
    known = tip_values.size
    for n in range(J.shape[0] - 2):
        for i in range(size):
            s = 0.0
            for j in range(size):
                s += op[i, j] * J[n, j]
            acc[i] = s
        if n < known:
            for t in range(tip_cols.size):
                acc[tip_cols[t]] -= bte[t] * tip_values[n]
        for i in range(size):
            J[n + 2, i] = acc[i] * scale[i]
        if n >= known:
            for t in range(bonded.size):
                J[n + 2, bonded[t]] = 0.0
    return J

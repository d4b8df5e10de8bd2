"""Admissibility summaries: intervals of admissible speeds, v_min(tau), interval bookkeeping.

Masks come from the criteria modules; this module only summarises them. Speeds in units of
v_c; tau in 1/v_c.
"""

from __future__ import annotations

import numpy as np

from .parameters import as_increasing, as_mask

__all__ = ["admissible_intervals", "v_min", "first_true"]


def admissible_intervals(mask, v) -> list[tuple[float, float]]:
    """Maximal runs of admissible grid speeds as [(v_lo, v_hi), ...] (inclusive grid values).

    >>> admissible_intervals([0, 1, 1, 0, 1], [0.1, 0.2, 0.3, 0.4, 0.5])
    [(0.2, 0.3), (0.5, 0.5)]
    """
    v = as_increasing(v, "v")
    m = as_mask(mask, "mask", 1)
    if m.shape != v.shape:
        raise ValueError(f"mask and v must have the same shape; got {m.shape} and {v.shape}")
    edges = np.diff(np.concatenate([[0], m.astype(int), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return [(float(v[a]), float(v[b])) for a, b in zip(starts, ends, strict=True)]


def first_true(mask2d, axis_values, axis: int = 1) -> np.ndarray:
    """For each row (axis=1) the first axis value where the mask is True; +inf if none."""
    m = np.asarray(mask2d, dtype=bool)
    vals = np.asarray(axis_values, dtype=float)
    if axis == 0:
        m = m.T
    any_ = m.any(axis=1)
    idx = np.argmax(m, axis=1)
    return np.where(any_, vals[idx], np.inf)


def v_min(mask2d, v) -> np.ndarray:
    """Smallest admissible grid speed for each parameter column of mask2d (nv, np); inf if none."""
    v = as_increasing(v, "v")
    mask2d = as_mask(mask2d, "mask2d", 2, v.size)
    return first_true(mask2d, v, axis=0)

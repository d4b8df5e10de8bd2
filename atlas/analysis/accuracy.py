"""Error estimates of the atlas' answers: how far a returned ratio u_s/u0 may be from the true
one, for any criterion (built-in or plug-in), from the criterion's own functional.

A criterion reads the profile through samples of w and W = int_0 w at a step h
(``AheadSamples``). Its quadrature error at h is estimated by Richardson's comparison of the
same functional on the samples at steps 8s, 4s, 2s and s (every eighth, fourth, second and
every sample of one set, ``strided``: W is exact at every sample, so each stride is a valid
sample set): with d_k the differences of consecutive levels and an error ~ C s^p, the observed
order is p = log2(d_k/d_(k+1)), taken as the smallest over the pairs (a convergence that slows
down, as the generalised TB's at D -> 0 does, is not taken at its early rate) and clipped to
[P_MIN, P_MAX]: P_MIN = 1/3 is the slowest convergence seen (Tuler-Butcher at D -> 0, where
the overstretched stretch near the tip is narrower than a sample step and Lambda converges like
h^(1/3)), P_MAX = 2 keeps a fast, noisy sequence from promising too much (the Hermite rules
are 4th order). The error of R(s) is then d_last/(2^p - 1); each earlier difference is carried
to the finest level at the observed order (not capped at P_MAX: a fast 4th-order sequence is
not inflated 80-fold), so that a sequence whose last difference vanishes by accident still
reports its size; the largest is taken, times SAFETY = 2. Measured against an independent
quadrature of the exact profile (tests/analysis/test_accuracy.py): IT, TB, generalised TB,
structural-temporal from v = 0.005 to 0.999, D = 1e-12 to 1, tau = 0.05 to 150.

To the quadrature error the error of w is added (``atlas.steady.w_error.w_error_bound``: W_SAFETY
= 30 times the larger of the solver's own estimate and |w(0) - 1|, measured against the solve
at twice the resolution; the profiles cube stores the same bound as ``w_error_estimate``).
Above each lattice's documented top speed the speed is refused, and above an estimate of 1e-3
the solver raises ``atlas.AccuracyError`` (atlas.solver.wiener_hopf). The w error counts
times 1 in the ratio: every built-in ratio is a mean of w (IT, structural-temporal) or moves
by at most max |dw| when w moves (TB and generalised TB: F(Lambda) = int (w - Lambda)_+^p,
dLambda <= max |dw|); plug-ins are assumed to be such functionals too (docs/criteria.md).
Round-off adds ROUNDOFF relative.
"""

from __future__ import annotations

import numpy as np

from atlas.steady.w_error import W_SAFETY, w_error_bound

__all__ = [
    "P_MAX",
    "P_MIN",
    "ROUNDOFF",
    "SAFETY",
    "W_SAFETY",
    "evaluate_with_error",
    "richardson_error",
    "strided",
    "w_error_bound",
]

P_MIN = 1.0 / 3.0
P_MAX = 2.0
#: the order at which earlier differences are carried to the finest level, at most
P_CARRY = 8.0
SAFETY = 2.0
#: relative round-off of a ratio (a few hundred operations in double precision)
ROUNDOFF = 1e-13
#: the strides of one sample set compared by Richardson's estimate (coarsest first)
STRIDES = (8, 4, 2, 1)


def strided(samples, k: int):
    """The samples ``samples`` at every k-th point: the same profile at step k * step (the
    last point is kept only when it falls on the stride; W stays exact at every sample)."""
    # lazy: keeps numba, scipy off this module's import
    from atlas.steady.samples import AheadSamples

    if k == 1:
        return samples
    return AheadSamples(
        v=samples.v,
        step=samples.step * k,
        w=samples.w[::k],
        W=samples.W[::k],
        tip_slope=samples.tip_slope,
        wave_k=samples.wave_k,
        wave_amp=samples.wave_amp,
        remainder_bound=samples.remainder_bound,
    )


def richardson_error(*levels) -> np.ndarray:
    """Error estimate of the last of ``levels``, the values at steps 2^(m-1) s, ..., 2s, s
    (m >= 3; module docstring): the observed order is the smallest over consecutive pairs of
    differences (a convergence that slows down is not taken at its early, faster rate). Where
    any level is not finite the estimate is +inf."""
    r = [np.asarray(x, dtype=float) for x in levels]
    if len(r) < 3:
        raise ValueError("Richardson's estimate needs at least three levels")
    d = [np.abs(a - b) for a, b in zip(r[:-1], r[1:], strict=True)]
    with np.errstate(divide="ignore", invalid="ignore"):
        orders = [np.log2(a / b) for a, b in zip(d[:-1], d[1:], strict=True)]
    orders = [np.nan_to_num(o, nan=P_CARRY, posinf=P_CARRY, neginf=P_MIN) for o in orders]
    observed = np.clip(np.minimum.reduce(orders), P_MIN, P_CARRY)
    p = np.minimum(observed, P_MAX)
    factor = 1.0 / (2.0**p - 1.0)
    # the last difference at the (capped) order, and each earlier one carried to the finest
    # level at the observed order (capped at P_CARRY only)
    last = d[-1] * factor
    carry = 1.0 / (2.0**observed - 1.0)
    carried = [dk * carry / 2.0 ** (observed * (len(d) - 1 - k)) for k, dk in enumerate(d)]
    est = SAFETY * np.maximum(last, np.maximum.reduce(carried)) + ROUNDOFF * np.abs(r[-1])
    finite = np.logical_and.reduce([np.isfinite(x) for x in r])
    return np.where(finite, est, np.inf)


def evaluate_with_error(crit, samples, grid: dict, w_error: float = 0.0, *, extras: bool = True):
    """``crit.evaluate(samples, grid)`` and the error estimate of its ratio (same shape):
    Richardson over the strides STRIDES of ``samples`` plus ``w_error`` (the solver's bound on
    |w error|). The coarse strides need the ratio only (``Criterion.evaluate_ratio``: no
    extras); those the criterion cannot evaluate (a window beyond their samples) are dropped;
    with fewer than three levels the estimate is +inf. ``extras=False``: the evaluation
    without its extras (``Criterion.evaluate_answer``, the same ratio and admissibility)."""
    fine = crit.evaluate(samples, grid) if extras else crit.evaluate_answer(samples, grid)
    levels = []
    for k in STRIDES[:-1]:
        try:
            levels.append(np.asarray(crit.evaluate_ratio(strided(samples, k), grid), dtype=float))
        except ValueError:
            continue
    levels.append(np.asarray(fine.ratio, dtype=float))
    if len(levels) >= 3:
        err = richardson_error(*levels)
    else:
        err = np.full(levels[-1].shape, np.inf)
    return fine, err + float(w_error)

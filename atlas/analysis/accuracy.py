"""Error estimates of the atlas' answers: how far a returned ratio u_s/u0 may be from the true
one, for any criterion (built-in or plug-in), from the criterion's own functional.

A criterion reads the profile through samples of w and W = int_0 w at a step h
(``AheadSamples``). Its quadrature error at h is estimated by Richardson's comparison of the
same functional on the samples at steps 4s, 2s and s (every fourth, every second and every
sample of one set, ``strided``: W is exact at every sample, so each stride is a valid sample
set): with d1 = |R(4s) - R(2s)|, d2 = |R(2s) - R(s)| and an error ~ C s^p,
p = log2(d1/d2) and the error of R(s) is d2/(2^p - 1). The observed order is clipped to
[P_MIN, P_MAX]: P_MIN = 1/3 is the slowest convergence seen (Tuler-Butcher at D -> 0, where
the overstretched stretch near the tip is narrower than a sample step and Lambda converges like
h^(1/3)), P_MAX = 2 keeps a fast, noisy sequence from promising too much (the Hermite rules
are 4th order). The estimate is the larger of d2/(2^p - 1) and d1 2^-p/(2^p - 1) (d1 carried to
the finest level: a sequence whose last difference vanishes by accident still reports its
size), times SAFETY = 2. Measured against an independent quadrature of the exact profile
(tests/analysis/test_accuracy.py): the error is 0.04 to 0.44 of the estimate for TB from
D = 1e-12 to 0.1 at v = 0.3, 0.6, 0.9.

To the quadrature error the solver's own error estimate of w is added, times 1: every
built-in ratio is a mean of w (IT, structural-temporal) or moves by at most max |dw| when w
moves (TB and generalised TB: F(Lambda) = int (w - Lambda)_+^p, dLambda <= max |dw|);
plug-ins are assumed to be such functionals too (docs/criteria.md). Round-off adds ROUNDOFF
relative.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "P_MAX",
    "P_MIN",
    "ROUNDOFF",
    "SAFETY",
    "evaluate_with_error",
    "richardson_error",
    "strided",
]

P_MIN = 1.0 / 3.0
P_MAX = 2.0
SAFETY = 2.0
#: relative round-off of a ratio (a few hundred operations in double precision)
ROUNDOFF = 1e-13
#: the strides of one sample set compared by Richardson's estimate (coarsest first)
STRIDES = (4, 2, 1)


def strided(samples, k: int):
    """The samples ``samples`` at every k-th point: the same profile at step k * step (the
    last point is kept only when it falls on the stride; W stays exact at every sample)."""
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


def richardson_error(coarse, middle, fine) -> np.ndarray:
    """Error estimate of ``fine`` from the values at steps 4s, 2s, s (module docstring).
    Where any of them is not finite the estimate is +inf."""
    r1, r2, r3 = (np.asarray(x, dtype=float) for x in (coarse, middle, fine))
    d1, d2 = np.abs(r1 - r2), np.abs(r2 - r3)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.log2(d1 / d2)
    p = np.clip(np.nan_to_num(p, nan=P_MAX, posinf=P_MAX, neginf=P_MIN), P_MIN, P_MAX)
    factor = 1.0 / (2.0**p - 1.0)
    est = SAFETY * np.maximum(d2 * factor, d1 * factor / 2.0**p)
    est = est + ROUNDOFF * np.abs(r3)
    finite = np.isfinite(r1) & np.isfinite(r2) & np.isfinite(r3)
    return np.where(finite, est, np.inf)


def evaluate_with_error(crit, samples, grid: dict, w_error: float = 0.0):
    """``crit.evaluate(samples, grid)`` and the error estimate of its ratio (same shape):
    Richardson over the strides 4, 2, 1 of ``samples`` plus ``w_error`` (the solver's bound on
    |w error|). Where a coarser stride cannot be evaluated (a window beyond its samples) the
    estimate falls back to the strides that can, and to +inf with one level only."""
    fine = crit.evaluate(samples, grid)
    ratio = np.asarray(fine.ratio, dtype=float)
    coarser = []
    for k in STRIDES[:-1]:
        try:
            coarser.append(np.asarray(crit.evaluate(strided(samples, k), grid).ratio, dtype=float))
        except ValueError:
            coarser.append(None)
    if all(c is not None for c in coarser):
        err = richardson_error(coarser[0], coarser[1], ratio)
    elif coarser[1] is not None:  # two levels: the difference, at the slowest order
        d = np.abs(coarser[1] - ratio)
        err = SAFETY * d / (2.0**P_MIN - 1.0) + ROUNDOFF * np.abs(ratio)
        err = np.where(np.isfinite(d), err, np.inf)
    else:
        err = np.full(ratio.shape, np.inf)
    return fine, err + float(w_error)

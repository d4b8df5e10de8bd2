"""Samples of the invariant profile ahead of the tip: the input of every criterion functional.

An `AheadSamples` holds w and W = int_0 w on a uniform grid eta = 0, step, ..., extent, the tip
slope, and the radiated waves that fill the far field beyond `extent`. It is built either from
the Wiener-Hopf solution (`ahead_samples(v)`, used by the public functions) or from the arrays
stored in the profiles cube (the pipeline stages), so that the criteria never recompute the
profile. Units: eta in lattice spacings, w dimensionless.

Accuracy of the functionals built on it (step = 1/128 in the cube, 1/256 by default here):
W between samples by cubic Hermite on (W, w): error <= step^4 max|w'''|/384 (~1e-11 |w'''| at
1/128); the trapezoid rule on (w - Lambda)_+^2 errs by O(step^3 w'^2) per crossing (~4e-8 w'^2
at 1/128); both are checked against the exact closed-form W in the tests.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

from atlas.core.blas import one_blas_thread
from atlas.core.validation import as_positive_scalar, as_sampling, as_speed
from atlas.solver.wiener_hopf import SteadyState, steady_state

#: defaults for samples built from the Wiener-Hopf solution
STEP = 1.0 / 256.0
EXTENT = 60.0
#: the far-field remainder bound is measured over [extent - TAIL, extent]
TAIL = 10.0


@dataclass(frozen=True, eq=False)
class AheadSamples:
    """w and W on a uniform grid eta = 0..extent, and the far field beyond it."""

    v: float
    step: float
    w: np.ndarray
    W: np.ndarray
    tip_slope: float
    wave_k: np.ndarray  # wavenumbers of the waves ahead (1/spacing)
    wave_amp: np.ndarray  # their amplitudes (units of u0)
    remainder_bound: float  # bound on |w - waves| beyond extent

    def __post_init__(self):
        as_positive_scalar(self.step, "step", "lattice spacings")
        if self.w.shape != self.W.shape or self.w.ndim != 1 or self.w.size < 3:
            raise ValueError("w and W must be 1-D arrays of the same length (>= 3)")
        if not (np.all(np.isfinite(self.w)) and np.all(np.isfinite(self.W))):
            raise ValueError("profile samples w, W must be finite")

    @property
    def eta(self) -> np.ndarray:
        return np.arange(self.w.size) * self.step

    @property
    def extent(self) -> float:
        return (self.w.size - 1) * self.step

    @property
    def far_sup(self) -> float:
        """sup of w in the far field: the waves' amplitudes add up (quasi-periodic sum)."""
        return float(np.sum(self.wave_amp)) + self.remainder_bound

    def window_far_sup(self, length) -> np.ndarray:
        """sup over far eta' of the window mean (1/L) int_{eta'}^{eta'+L} w: each wave
        A cos(k eta + phi) averages to at most A |sin(kL/2)/(kL/2)|."""
        L = np.atleast_1d(np.asarray(length, dtype=float))
        if self.wave_k.size == 0:
            return np.full(L.shape, self.remainder_bound)
        x = 0.5 * np.outer(L, self.wave_k)
        return np.abs(np.sinc(x / np.pi)) @ self.wave_amp + self.remainder_bound

    # ---- interpolation between samples ------------------------------------------------------
    def _locate(self, x):
        t = np.clip(np.asarray(x, dtype=float) / self.step, 0.0, self.w.size - 1 - 1e-9)
        i = np.floor(t).astype(np.intp)
        return i, t - i

    def _hermite(self, x):
        """Cell offset u and the Horner coefficients of the cubic Hermite interpolant of W
        on (W, w): W(x) = ((a u + b) u + d0) u + y0 inside each cell."""
        i, u = self._locate(x)
        y0, y1 = self.W[i], self.W[i + 1]
        d0, d1 = self.w[i] * self.step, self.w[i + 1] * self.step
        a = 2 * (y0 - y1) + d0 + d1
        b = 3 * (y1 - y0) - 2 * d0 - d1
        return u, a, b, d0, y0

    def W_at(self, x) -> np.ndarray:
        """W at 0 <= x <= extent by cubic Hermite on (W, w)."""
        u, a, b, d0, y0 = self._hermite(x)
        return ((a * u + b) * u + d0) * u + y0

    def w_at(self, x) -> np.ndarray:
        """w at 0 <= x <= extent: derivative of the Hermite interpolant of W (error O(step^3))."""
        u, a, b, d0, _ = self._hermite(x)
        return ((3 * a * u + 2 * b) * u + d0) / self.step


@njit(cache=True, inline="always")
def hermite_W_at(W, w, step, x):
    """``AheadSamples.W_at`` at one point, compiled: the same operations (the cell from the
    clipped x/step, then the Hermite cell's Horner form)."""
    t = min(max(x / step, 0.0), w.size - 1 - 1e-9)
    i = np.int64(np.floor(t))
    u = t - i
    y0, y1 = W[i], W[i + 1]
    d0, d1 = w[i] * step, w[i + 1] * step
    a = 2 * (y0 - y1) + d0 + d1
    b = 3 * (y1 - y0) - 2 * d0 - d1
    return ((a * u + b) * u + d0) * u + y0


@njit(cache=True)
def golden_window_means(W, w, step, a, b, L, steps, g):
    """max of the window mean (W(e + L) - W(e))/L found by golden section on each bracket
    [a, b] (both interior points re-evaluated every step, ``steps`` steps; g = (sqrt 5 - 1)/2):
    the compiled form of the incubation criterion's refinement, the same numbers."""
    out = np.empty(a.size)
    for r in range(a.size):
        lo, hi, Lr = a[r], b[r], L[r]
        c, d = hi - g * (hi - lo), lo + g * (hi - lo)
        fc = (hermite_W_at(W, w, step, c + Lr) - hermite_W_at(W, w, step, c)) / Lr
        fd = (hermite_W_at(W, w, step, d + Lr) - hermite_W_at(W, w, step, d)) / Lr
        for _ in range(steps):
            if fc > fd:
                hi = d
            else:
                lo = c
            c, d = hi - g * (hi - lo), lo + g * (hi - lo)
            fc = (hermite_W_at(W, w, step, c + Lr) - hermite_W_at(W, w, step, c)) / Lr
            fd = (hermite_W_at(W, w, step, d + Lr) - hermite_W_at(W, w, step, d)) / Lr
        out[r] = np.nan if (fc != fc or fd != fd) else (fc if fc >= fd else fd)
    return out


def samples_from_state(state: SteadyState, step: float = STEP, extent: float = EXTENT):
    """Build AheadSamples from the Wiener-Hopf solution at one speed: w and W at eta = i step
    (``SteadyState.samples_uniform``, one pass for both: on a dyadic step the analytic parts'
    waves by recurrence in eta, within 1e-13 of max |w| of ``SteadyState.w``)."""
    step, extent = as_sampling(step, extent, names=("step", "extent"))
    n = int(round(extent / step)) + 1
    waves = [p for p in state.waves if p.side < 0]
    x = np.linspace(extent - TAIL, extent, 256)
    tail = np.abs(state.w(x) - waves_ahead_only(state, x))
    bound = float(max(np.max(tail), state.error_estimate, 1e-12))
    w, W = state.samples_uniform(0.0, step, n)
    return AheadSamples(
        v=state.v,
        step=step,
        w=w,
        W=W,
        tip_slope=state.tip_slope,
        wave_k=np.array([p.p for p in waves]),
        wave_amp=np.array([2.0 * abs(p.residue) for p in waves]),
        remainder_bound=bound,
    )


def waves_ahead_only(state: SteadyState, x: np.ndarray) -> np.ndarray:
    """The undamped waves ahead, sum over +-k of -i R e^{-ik eta} (eta > 0)."""
    out = np.zeros_like(np.asarray(x, dtype=float))
    for p in state.waves:
        if p.side < 0:
            out += (-2.0 * (1j * p.residue) * np.exp(-1j * p.p * x)).real
    return out


def ahead_samples(v: float, lattice=None) -> AheadSamples:
    """Samples for one speed (cached: the public functions reuse them across parameters);
    `lattice`: an atlas.lattices.chain.Lattice (None: Slepyan's chain)."""
    return _ahead_samples(as_speed(v) if lattice is None else float(v), lattice)


@lru_cache(maxsize=16)
@one_blas_thread  # small BLAS products (samples times amplitudes): atlas/core/blas.py
def _ahead_samples(v: float, lattice) -> AheadSamples:
    if lattice is None:
        return samples_from_state(steady_state(v))
    return samples_from_state(steady_state(v, lattice=lattice))


ahead_samples.cache_clear = _ahead_samples.cache_clear  # the benchmarks time cold caches


def as_samples(s, name: str = "s"):
    """An ``atlas.steady.samples.AheadSamples`` (the criteria's input), nothing else."""
    if not isinstance(s, AheadSamples):
        raise ValueError(
            f"{name} must be an atlas.steady.samples.AheadSamples (from samples_from_state or "
            f"ahead_samples), got {type(s).__name__}"
        )
    return s

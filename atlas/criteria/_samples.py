"""Fine samples of the invariant profile ahead of the tip, shared by the criteria functionals.

One `AheadSamples` per speed holds w and W = int_0 w on a uniform grid over [0, X] fine enough
that every functional below is accurate to ~1e-9 (the trapezoid error of a kinked integrand
is O(delta^3 w'^2), delta = 1/256), plus the radiated waves that fill the far field beyond X.
Units: eta in lattice spacings, w dimensionless.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..wiener_hopf import SteadyState, steady_state

#: sampling step (lattice spacings) and extent of the explicitly sampled near field
STEP = 1.0 / 256.0
EXTENT = 60.0


@dataclass(frozen=True, eq=False)
class AheadSamples:
    """w and W on eta = 0, STEP, ..., EXTENT, and the far field's description."""

    state: SteadyState
    eta: np.ndarray
    w: np.ndarray
    dw: np.ndarray
    W: np.ndarray
    wave_k: np.ndarray  # wavenumbers of the waves ahead (1/spacing)
    wave_amp: np.ndarray  # their amplitudes (units of u0)
    remainder_bound: float  # bound on |w - waves| beyond EXTENT

    @property
    def v(self) -> float:
        return self.state.v

    @property
    def far_sup(self) -> float:
        """sup of w in the far field: the waves' amplitudes add up (quasi-periodic sum)."""
        return float(np.sum(self.wave_amp)) + self.remainder_bound

    def window_far_sup(self, length: np.ndarray) -> np.ndarray:
        """sup over far eta' of the window mean (1/L) int_{eta'}^{eta'+L} w: each wave
        A cos(k eta + phi) averages to at most A |sin(kL/2)/(kL/2)|."""
        L = np.atleast_1d(np.asarray(length, dtype=float))
        if self.wave_k.size == 0:
            return np.full(L.shape, self.remainder_bound)
        x = 0.5 * np.outer(L, self.wave_k)
        return np.abs(np.sinc(x / np.pi)) @ self.wave_amp + self.remainder_bound


def _build(state: SteadyState) -> AheadSamples:
    n = int(round(EXTENT / STEP)) + 1
    eta = np.arange(n) * STEP
    waves = [p for p in state.waves if p.side < 0]
    # beyond EXTENT only the decaying remainder is left besides the waves: its bound is the
    # stored remainder's size there, never below the profile's own error estimate
    tail = np.abs(state.w(np.linspace(EXTENT - 5.0, EXTENT, 64)) - _waves_only(state, waves,
                  np.linspace(EXTENT - 5.0, EXTENT, 64)))
    bound = float(max(np.max(tail), state.error_estimate, 1e-12))
    return AheadSamples(
        state=state,
        eta=eta,
        w=state.w(eta),
        dw=state.w(eta, 1),
        W=state.integral(eta),
        wave_k=np.array([p.p for p in waves]),
        wave_amp=np.array([2.0 * abs(p.residue) for p in waves]),
        remainder_bound=bound,
    )


def _waves_only(state: SteadyState, waves, x: np.ndarray) -> np.ndarray:
    out = np.zeros_like(x)
    for p in waves:
        out += (-2.0 * (1j * p.residue) * np.exp(-1j * p.p * x)).real
    return out


@lru_cache(maxsize=16)
def ahead_samples(v: float) -> AheadSamples:
    """Samples for one speed (cached: the criteria stages reuse them across parameters)."""
    return _build(steady_state(float(v)))


def hermite_W(s: AheadSamples, x: np.ndarray) -> np.ndarray:
    """W at arbitrary 0 <= x <= EXTENT by cubic Hermite on (W, w): error <= STEP^4 |w'''|/384."""
    t = np.clip(x / STEP, 0.0, s.eta.size - 1 - 1e-9)
    i = np.floor(t).astype(int)
    u = t - i
    y0, y1 = s.W[i], s.W[i + 1]
    d0, d1 = s.w[i] * STEP, s.w[i + 1] * STEP
    u2, u3 = u * u, u * u * u
    return (2 * u3 - 3 * u2 + 1) * y0 + (u3 - 2 * u2 + u) * d0 + (-2 * u3 + 3 * u2) * y1 + (
        u3 - u2
    ) * d1

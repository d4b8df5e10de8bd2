"""The invariant steady profile w(eta, v) = u(eta, v)/u0 and the brittle criterion on it.

The shape does not depend on the fracture criterion or the load (paper, section "Incubation
time criterion"): every criterion only fixes u0. Units: eta in lattice spacings (tip at 0,
intact chain for eta > 0), v in units of v_c, w dimensionless.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from atlas.core.validation import (
    as_derivative_order,
    as_finite,
    as_sampling,
    as_speed_bracket,
)
from atlas.lattices.base import Lattice
from atlas.lattices.chain import CHAIN
from atlas.solver.wiener_hopf import component_state, steady_state
from atlas.steady.energy import lattice_speeds
from atlas.steady.w_error import w_error_bound

__all__ = [
    "profile",
    "displacement",
    "profile_integral",
    "tip_slope",
    "far_field",
    "peak_ahead",
    "brittle_admissible",
    "brittle_threshold",
    "NEAR_FIELD",
    "profile_summary",
]

#: largest eta (lattice spacings) scanned for maxima of w ahead; the scan also stops where the
#: stored remainder ends (0.45 of the FFT period); beyond, only the radiated waves remain.
NEAR_FIELD = 120.0
#: below this speed (the solver's low-speed method) the scan for maxima ahead steps by v/8
LOW_SPEED_SCAN = 0.02


def _per_speed(v, fn, lattice: Lattice = CHAIN):
    vv = lattice_speeds(v, lattice)
    rows = [fn(steady_state(float(x), lattice=lattice)) for x in np.atleast_1d(vv)]
    return vv, rows


def profile(v, eta, *, derivative: int = 0, lattice: Lattice = CHAIN) -> np.ndarray:
    """Steady profile w = u/u0 (paper eq:orig solved by Wiener-Hopf), or its derivative.

    Parameters
    ----------
    v : speed(s) in (0, 1), units of v_c.
    eta : positions (lattice spacings) relative to the tip, any finite values.
    derivative : 0, 1 or 2 (d^n w / d eta^n).
    lattice : atlas.lattices.base.Lattice (default Slepyan's chain); e.g. chain(gamma, beta).

    Returns
    -------
    ndarray of shape (len(v), len(eta)); a scalar v gives shape (len(eta),).

    Notes
    -----
    Accuracy (tests): |w error| < 1e-7 on eta in [-20, 40] for v in [0.02, 0.98] (the
    equation residual v^2 w'' - [w(eta+1) + w(eta-1) - (2 + H) w] is below 1e-6 there, and
    doubling every resolution changes w by < 1e-7). w(0) = 1 to 1e-7.

    Examples
    --------
    >>> round(float(profile(0.3, [0.0])[0]), 7)
    1.0
    """
    derivative = as_derivative_order(derivative)
    e = as_finite(eta, "eta")
    vv, rows = _per_speed(v, lambda s: s.w(np.atleast_1d(e), derivative), lattice)
    out = np.array(rows)
    if e.ndim == 0:
        out = out[:, 0]
    return out[0] if vv.ndim == 0 else out


def displacement(v, eta, component, *, derivative: int = 0, lattice: Lattice = CHAIN) -> np.ndarray:
    """The displacement u_a/w0 of one component of ``lattice`` (a name of
    ``lattice.components``, e.g. a strip's "row2", or a 1-based position), or its derivative.

    Same shape rules as `profile`; for a one-component lattice (the chain family) u = w/e.
    """
    derivative = as_derivative_order(derivative)
    e = as_finite(eta, "eta")
    lattice.component_index(component)
    vv = lattice_speeds(v, lattice)
    rows = [
        component_state(float(x), component, lattice).w(np.atleast_1d(e), derivative)
        for x in np.atleast_1d(vv)
    ]
    out = np.array(rows)
    if e.ndim == 0:
        out = out[:, 0]
    return out[0] if vv.ndim == 0 else out


def profile_integral(v, eta, *, lattice: Lattice = CHAIN) -> np.ndarray:
    """W(eta) = int_0^eta w d eta' (lattice spacings), in closed form plus a spectral remainder.

    Same shape rules as `profile`. Used by the incubation-time functional Psi = W(v tau)/(v tau)
    (paper eq:itchain).
    """
    e = as_finite(eta, "eta")
    vv, rows = _per_speed(v, lambda s: s.integral(np.atleast_1d(e)), lattice)
    out = np.array(rows)
    if e.ndim == 0:
        out = out[:, 0]
    return out[0] if vv.ndim == 0 else out


def tip_slope(v, *, lattice: Lattice = CHAIN) -> np.ndarray:
    """u'(0)/u0 (1/spacing; u is C^1 at the tip so the two sides agree).

    Notes
    -----
    u'(0)/u0 = (1/pi) int_0^inf ln|L0(xi)| dxi - 1 (physics.md), evaluated from the large-k
    behaviour of the numerical factor L0+ ~ 1 + iA/k; an independent adaptive quadrature of the
    integral agrees to 5e-8 (tests). The brittle threshold is where it changes sign.
    """
    vv, rows = _per_speed(v, lambda s: s.tip_slope, lattice)
    out = np.array(rows)
    return out[0] if vv.ndim == 0 else out


def far_field(v, *, lattice: Lattice = CHAIN) -> tuple[np.ndarray, np.ndarray]:
    """(B/u0, C/u0): the profile behind the tip tends to (C - B eta)/u0 plus waves."""
    vv, rows = _per_speed(v, lambda s: (s.B, s.C), lattice)
    arr = np.array(rows)
    if vv.ndim == 0:
        return arr[0, 0], arr[0, 1]
    return arr[:, 0], arr[:, 1]


def _peak_ahead_one(s, samples=None) -> float:
    """Largest local maximum of w on eta > 0, the far field included.

    ``samples`` (optional): w on eta = 0, h, 2h, ... (an ``AheadSamples`` of this state, or
    any object with ``w`` and ``step``). Where h is no coarser than the scan step, the
    maxima up to the samples' end are located from them (three samples rising then falling;
    w' at the middle one picks its half-cell), and w' is scanned only beyond; otherwise w' is
    scanned from the tip. Either way each candidate is refined by ``_maxima``."""
    waves_ahead = [p for p in s.waves if p.side < 0]
    far = float(sum(2.0 * abs(p.residue) for p in waves_ahead))  # sup of the quasi-periodic sum
    step = 1.0 / 64.0
    if s.v < LOW_SPEED_SCAN:
        # below 0.02 the overshoot next to the tip has the scale v (at v = 0.005 the step 1/64
        # missed the maximum 1.1446, returning 1.0270): sample at v/8 (speeds >= 0.02 unchanged)
        step = s.v / 8.0
    # scan as far as the remainder is stored (0.45 of the FFT period, >= 57.6); w'(0) is the
    # tip slope, so a maximum next to the tip counts
    reach = min(NEAR_FIELD, s.eta0 + (s.reg.shape[1] - 1) * s.deta)
    parts = []
    start = 0.0
    if samples is not None and samples.step <= step and samples.w.size >= 3:
        parts.append(_sampled_brackets(s, np.asarray(samples.w), float(samples.step)))
        # the scan overlaps the samples' last cell of its own step (a maximum there is seen
        # twice; the best counts once)
        start = max(0.0, (samples.w.size - 1) * samples.step - step)
    if start < reach:
        parts.append(_scanned_brackets(s, start, reach, step))
    lo, hi, sampled, bound = (np.concatenate(a) for a in zip(*parts, strict=True))
    if lo.size == 0:
        return far
    # a maximum inside a bracket exceeds the sampled values by at most its width times |w'|:
    # refine the best-sampled candidate, then only those that could beat it or the far field
    top = int(np.argmax(sampled))
    best = max(far, float(s.w(_maxima(s, lo[[top]], hi[[top]]))[0]))
    rest = np.flatnonzero((bound >= best) & (np.arange(lo.size) != top))
    if rest.size:
        best = max(best, float(np.max(s.w(_maxima(s, lo[rest], hi[rest])))))
    return best


def _scanned_brackets(s, start: float, stop: float, step: float):
    """Brackets [x_i, x_i+1] of the grid start, start + step, ... (< stop) where w' changes
    sign from + to -: (lo, hi, the larger w at the ends, that plus step * the larger |w'|)."""
    x = start + np.arange(0.0, stop - start, step)
    d1 = s.w(x, 1)
    idx = np.flatnonzero((d1[:-1] > 0) & (d1[1:] <= 0))
    ends = np.concatenate([idx, idx + 1])
    w_ends = s.w(x[ends]).reshape(2, -1)  # w only where it is used (pointwise the same values)
    sampled = np.max(w_ends, axis=0)
    bound = sampled + step * np.maximum(np.abs(d1[idx]), np.abs(d1[idx + 1]))
    return x[idx], x[idx + 1], sampled, bound


def _sampled_brackets(s, w: np.ndarray, h: float):
    """Brackets of the maxima of w among samples w_i = w(i h): w_i-1 < w_i >= w_i+1 puts a
    root of w' in [x_i-1, x_i+1], in its right half where w'(x_i) > 0; and a maximum next
    to the tip where w'(0) > 0 and w_0 >= w_1. Returned as in ``_scanned_brackets``."""
    i = 1 + np.flatnonzero((w[1:-1] > w[:-2]) & (w[1:-1] >= w[2:]))
    if s.tip_slope > 0 and w[0] >= w[1]:
        i = np.concatenate([[0], i])
    d_mid = s.w(i * h, 1)
    right = (d_mid > 0) | (i == 0)
    a = np.where(right, i, i - 1)
    lo, hi = a * h, (a + 1) * h
    d_other = s.w(np.where(right, i + 1, i - 1) * h, 1)
    sampled = np.maximum(w[a], w[a + 1])
    bound = sampled + h * np.maximum(np.abs(d_mid), np.abs(d_other))
    return lo, hi, sampled, bound


def _maxima(s, lo: np.ndarray, hi: np.ndarray, wtol: float = 1e-16) -> np.ndarray:
    """The maximum of w in each bracket [lo, hi] (w' > 0 at lo, <= 0 at hi; a root of w'), all
    brackets at once: Newton's step on w' (w'' from the solution) where it stays inside the
    shrinking bracket, bisection elsewhere. Each stops once w(x) is within ``wtol`` of the
    maximum: w there exceeds w(x) by at most w'^2/(2|w''|) (Newton's model) and by at most
    |w'| (b - a) (the bracket), both far below the solution's own point-to-point noise
    (~1e-12) at 1e-16."""
    a, b = lo.astype(float), hi.astype(float)
    x = 0.5 * (a + b)
    for _ in range(60):  # Newton: ~4 steps from a bracket of 1/64; bisection: <= 50
        d1, d2 = s.w(x, 1), s.w(x, 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            gain = np.minimum(d1 * d1 / (2.0 * np.abs(d2)), np.abs(d1) * (b - a))
        if np.all(gain <= wtol):
            break
        right = d1 > 0  # the root lies to the right of x
        a, b = np.where(right, x, a), np.where(right, b, x)
        with np.errstate(divide="ignore", invalid="ignore"):
            xn = x - d1 / d2
        xn = np.where(np.isfinite(xn) & (xn > a) & (xn < b), xn, 0.5 * (a + b))
        x = np.where(gain <= wtol, x, xn)
    return x


def peak_ahead(v, *, lattice: Lattice = CHAIN) -> np.ndarray:
    """sup of w over eta > 0 away from the tip value (dimensionless).

    The largest local maximum of w on eta > 0, with the far field's supremum (the sum of the
    amplitudes of the waves running ahead) included; w(0) = 1 itself is excluded, so a value
    below 1 together with a negative tip slope means w < 1 for every eta > 0.
    """
    vv, rows = _per_speed(v, _peak_ahead_one, lattice)
    out = np.array(rows)
    return out[0] if vv.ndim == 0 else out


def brittle_admissible(v, *, lattice: Lattice = CHAIN) -> np.ndarray:
    """Ideally brittle admissibility (paper eq:idbrit): w(eta) < 1 for every eta > 0.

    True iff the tip slope is negative (w drops below 1 just ahead of the tip) and no local
    maximum ahead, far field included, reaches 1.
    """
    vv, rows = _per_speed(v, lambda s: s.tip_slope < 0 and _peak_ahead_one(s) < 1.0, lattice)
    out = np.array(rows, dtype=bool)
    return out[0] if vv.ndim == 0 else out


def brittle_threshold(lo: float = 0.24, hi: float = 0.32, *, method: str = "tip_slope") -> float:
    """Speed (units of v_c) above which the brittle steady state is admissible.

    method="tip_slope": the sign change of u'(0) (physics.md); method="peak": where the
    largest maximum ahead crosses 1. The paper quotes "about 0.27".
    """
    lo, hi = as_speed_bracket(lo, hi)
    if method == "tip_slope":
        return brentq(lambda x: float(tip_slope(x)), lo, hi, xtol=1e-10)
    if method == "peak":
        return brentq(lambda x: float(peak_ahead(x)) - 1.0, lo, hi, xtol=1e-10)
    raise ValueError(f"method must be 'tip_slope' or 'peak'; got {method!r}")


def _w_on(s, eta: np.ndarray, samples) -> np.ndarray:
    """w at ``eta``, taken from ``samples`` (w at 0, h, 2h, ... of the same state) where a
    point is one of theirs, ``s.w`` elsewhere: each value computed once (on the default grids
    two thirds of the profile's eta lie on the samples' 1/256 grid), and the stored profile
    and samples the same numbers where they meet. The samples come from the uniform-grid
    recurrence (``SteadyState.w_uniform``: within 1e-13 of max |w| of ``s.w``)."""
    k = eta / samples.step
    on = (eta >= 0.0) & (k <= samples.w.size - 1) & (k == np.floor(k))
    out = np.empty(eta.shape)
    out[on] = samples.w[k[on].astype(np.intp)]
    out[~on] = s.w(eta[~on])
    return out


def profile_summary(
    v, eta, *, ahead_step: float = 1.0 / 256.0, ahead_extent: float = 40.0, lattice: Lattice = CHAIN
) -> dict:
    """Everything the profiles stage stores, from one Wiener-Hopf solution per speed.

    Returns arrays with speeds along the first axis: w (profile on eta), tip_slope,
    peak_ahead, brittle_admissible, error_estimate (the bound on |error in w|,
    ``atlas.steady.w_error.w_error_bound``: W_SAFETY x max(the solver's own estimate,
    |w(0) - 1|)), B (far-field slope), and the samples the
    criteria stages read (`w_ahead`, `W_ahead` on 0..ahead_extent with step ahead_step,
    `wave_number_ahead`, `wave_amplitude_ahead` padded with zeros along a wave axis,
    `remainder_bound`) and the waves behind (`wave_number_behind`, `wave_amplitude_behind`).
    Wavenumbers in 1/spacing, amplitudes in units of u0; other units as in `profile`.
    `lattice`: any atlas.lattices.base.Lattice (default Slepyan's chain).
    """
    # lazy: keeps numba off this module's import
    from atlas.steady.samples import samples_from_state

    e = np.atleast_1d(as_finite(eta, "eta"))
    vv = np.atleast_1d(lattice_speeds(v, lattice))
    ahead_step, ahead_extent = as_sampling(ahead_step, ahead_extent)
    rows = []
    for x in vv:
        s = steady_state(float(x), lattice=lattice)
        smp = samples_from_state(s, ahead_step, ahead_extent)
        peak = _peak_ahead_one(s, smp)
        rows.append(
            dict(
                w=_w_on(s, e, smp),
                tip_slope=s.tip_slope,
                peak_ahead=peak,
                brittle_admissible=bool(s.tip_slope < 0 and peak < 1.0),
                error_estimate=w_error_bound(s.error_estimate, smp.w[0]),
                B=s.B,
                w_ahead=smp.w,
                W_ahead=smp.W,
                wave_number_ahead=smp.wave_k,
                wave_amplitude_ahead=smp.wave_amp,
                wave_number_behind=np.array([p.p for p in s.waves if p.side > 0]),
                wave_amplitude_behind=np.array([2 * abs(p.residue) for p in s.waves if p.side > 0]),
                remainder_bound=smp.remainder_bound,
            )
        )
    out = {}
    for key in rows[0]:
        if key.startswith("wave_"):
            side = key.rsplit("_", 1)[1]
            nwave = max(1, max(r[f"wave_number_{side}"].size for r in rows))
            arr = np.zeros((vv.size, nwave))
            for i, r in enumerate(rows):
                arr[i, : r[key].size] = r[key]
            out[key] = arr
        else:
            out[key] = np.array([r[key] for r in rows])
    return out

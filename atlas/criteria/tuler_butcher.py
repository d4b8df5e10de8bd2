"""Tuler-Butcher criterion on the steady profile (paper eq:TBcrit0 -> eq:tbcr, eq:lambda).

A bond breaks when its cumulated overstretch damage int H(u - u_s)(u/u_s - 1)^2 dt reaches D.
In the steady state the tip bond has collected (1/v) int_0^inf (w/Lambda - 1)_+^2 d eta with
Lambda = u_s/u0, so Lambda(v, D) solves

    F(Lambda)/(v D) = Lambda^2,   F(Lambda) = int_0^inf (w - Lambda)_+^2 d eta      (eq:tbcr)

F decreases and Lambda^2 increases: at most one root. F is infinite for Lambda below the sup of
the waves running ahead (v < ~0.23): infinite damage ahead of the tip. Admissible iff the root
exists and Lambda <= 1 (u0 >= u_s: otherwise the bond completed its damage while still ahead of
the tip), i.e. D >= D*(v) = J(v)/v with J = F(1). Units: D in 1/v_c.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..loads import force_ratio
from ..parameters import as_positive, as_samples, as_speeds, squeeze_grid
from ..samples import AheadSamples, ahead_samples
from .base import Criterion, Evaluation, ExtraVariable, Parameter

__all__ = [
    "lambda_",
    "tuler_butcher_table",
    "tuler_butcher_admissible",
    "tuler_butcher_opening",
    "tuler_butcher_force",
    "overstretch_integral",
    "D_star",
    "sorted_samples",
    "tuler_butcher_from_samples",
]


@dataclass(frozen=True, eq=False)
class _Sorted:
    """Samples sorted by w (descending) with trapezoid-weighted cumulative sums."""

    w_desc: np.ndarray
    c: np.ndarray  # cumulative trapezoid weights
    s1: np.ndarray  # cumulative sum of weight * w
    s2: np.ndarray  # cumulative sum of weight * w^2
    w0: float
    dw0: float
    lam_min: float  # far-field sup: F = inf below it
    v: float
    step: float


def sorted_samples(s: AheadSamples) -> _Sorted:
    """Prepare one speed's samples for fast evaluation of F at many Lambda."""
    wt = np.full(s.w.size, s.step)
    wt[0] = wt[-1] = 0.5 * s.step
    w_eta = s.w.copy()
    w_eta[0] = 1.0  # w(0) = 1 by the normalisation u0 = u(0); the sample's 1e-10 is round-off
    order = np.argsort(-w_eta, kind="stable")
    w = w_eta[order]
    wt = wt[order]
    return _Sorted(
        w_desc=w,
        c=np.concatenate([[0.0], np.cumsum(wt)]),
        s1=np.concatenate([[0.0], np.cumsum(wt * w)]),
        s2=np.concatenate([[0.0], np.cumsum(wt * w * w)]),
        w0=1.0,
        dw0=float(s.tip_slope),
        lam_min=s.far_sup if s.wave_k.size else 0.0,
        v=s.v,
        step=s.step,
    )


@lru_cache(maxsize=16)
def _sorted(v: float) -> _Sorted:
    return sorted_samples(ahead_samples(v))


def _F(t: _Sorted, lam: np.ndarray) -> np.ndarray:
    """F(Lambda) = int_0^inf (w - Lambda)_+^2 by the trapezoid rule on the fine samples, with
    the Euler-Maclaurin end correction at eta = 0 (the integrand's slope there is
    2 (1 - Lambda)_+ w'(0)); +inf below the far-field sup."""
    lam = np.asarray(lam, dtype=float)
    k = np.searchsorted(-t.w_desc, -lam, side="left")  # number of samples with w > lam
    F = t.s2[k] - 2 * lam * t.s1[k] + lam * lam * t.c[k]
    F = F + t.step**2 / 12.0 * 2.0 * np.maximum(t.w0 - lam, 0.0) * t.dw0
    return np.where(lam < t.lam_min, np.inf, np.maximum(F, 0.0))


def overstretch_integral(v, lam) -> np.ndarray:
    """F(v, Lambda) = int_0^inf (w - Lambda)_+^2 d eta (lattice spacings), shape (nv, nlam)."""
    vv = as_speeds(v)
    ll = np.atleast_1d(as_positive(lam, "lam", "u0 (Lambda = u_s/u0)"))
    return np.array([_F(_sorted(float(x)), ll) for x in np.atleast_1d(vv)])


def _solve(t: _Sorted, D: np.ndarray):
    """Root Lambda of F/(vD) = Lambda^2 for every D (vectorised bisection, 60 halvings)."""
    lo = np.full(D.size, t.lam_min)
    hi = np.full(D.size, max(float(t.w_desc[0]), 1.0) + 1e-12)
    vD = t.v * D
    g_lo = _F(t, lo + 1e-15) / vD - (lo + 1e-15) ** 2
    has_root = g_lo > 0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        g = _F(t, mid) / vD - mid * mid
        lo = np.where(g > 0, mid, lo)
        hi = np.where(g > 0, hi, mid)
    lam = 0.5 * (lo + hi)
    # no root above the far-field sup: the damage ahead diverges for every smaller Lambda
    lam = np.where(has_root, lam, t.lam_min)
    return lam, has_root


def tuler_butcher_from_samples(s: AheadSamples, D) -> tuple[np.ndarray, np.ndarray, float]:
    """(Lambda, admissible, D*) for one speed from its profile samples (pipeline entry point)."""
    s, dd = as_samples(s), np.atleast_1d(as_positive(D, "D"))
    t = sorted_samples(s)
    lam, ok = _solve(t, dd)
    return lam, ok & (lam <= 1.0), float(_F(t, np.array([1.0]))[0]) / s.v


def tuler_butcher_table(v, D) -> tuple[np.ndarray, np.ndarray]:
    """(Lambda, admissible) on the grid (len(v), len(D)) in one pass over the speeds.

    Where no root exists (waves ahead, damage diverges), Lambda is reported as the far-field
    sup (the limit of finite damage) and the mask says non-admissible: never NaN.
    """
    vv = as_speeds(v)
    dd = np.atleast_1d(as_positive(D, "D"))
    L, A = [], []
    for x in np.atleast_1d(vv):
        lam, ok = _solve(_sorted(float(x)), dd)
        L.append(lam)
        A.append(ok & (lam <= 1.0))
    return np.array(L), np.array(A, dtype=bool)


def lambda_(v, D) -> np.ndarray:
    """Lambda(v, D) = u_s/u0 for the Tuler-Butcher criterion (eq:tbcr), dimensionless.

    Shape (len(v), len(D)). D -> 0 gives Lambda -> max(1, sup_{eta>0} w) (the brittle limit);
    D = D*(v) gives Lambda = 1.

    Examples
    --------
    >>> round(float(lambda_(0.5, 1e-9)), 6)
    1.0
    """
    vv = as_speeds(v)
    dd = as_positive(D, "D")
    return squeeze_grid(tuler_butcher_table(vv, dd)[0], vv, dd)


def tuler_butcher_admissible(v, D) -> np.ndarray:
    """TB admissibility mask: the root exists and Lambda <= 1 (equivalently D >= D*(v))."""
    vv = as_speeds(v)
    dd = as_positive(D, "D")
    return squeeze_grid(tuler_butcher_table(vv, dd)[1], vv, dd)


def tuler_butcher_opening(v, D) -> np.ndarray:
    """u0/u_s = 1/Lambda."""
    return 1.0 / lambda_(v, D)


def tuler_butcher_force(v, D, load: str = "remote_point_force") -> np.ndarray:
    """F/(k u_s) = Phi(v)/Lambda(v, D) (eq:TBforce) for the named load case."""
    vv = as_speeds(v)
    dd = as_positive(D, "D")
    lam = np.atleast_1d(tuler_butcher_table(vv, dd)[0]).reshape(np.atleast_1d(vv).size, -1)
    out = np.atleast_1d(force_ratio(vv, load))[:, None] / lam
    return squeeze_grid(out, vv, dd)


def D_star(v) -> np.ndarray:
    """D*(v) = J(v)/v, J = int_0^inf (w - 1)_+^2 d eta: smallest D admitting speed v (1/v_c).

    0 where the brittle criterion already admits v; +inf if the waves ahead alone reach 1.
    """
    vv = as_speeds(v)
    out = np.array([float(_F(_sorted(float(x)), np.array([1.0]))[0]) / x
                    for x in np.atleast_1d(vv)])
    return out[0] if vv.ndim == 0 else out


class TulerButcher(Criterion):
    """The Tuler-Butcher criterion (paper eq:TBcrit0 -> eq:tbcr) as an atlas criterion."""

    name = "tuler_butcher"
    label = "TB"
    long_name = "Tuler-Butcher"
    references = "Tuler & Butcher (1968); the paper's eq:TBcrit0, eq:tbcr"
    ratio_name = "Lambda"
    ratio_long_name = "Tuler-Butcher strength ratio Lambda = u_s/u0"
    ratio_description = (
        "root of (1/(v D)) int_0^inf (w - Lambda)_+^2 d eta = Lambda^2, eq:tbcr; where no "
        "root exists (undamped waves ahead make the damage diverge) the far-field sup of w, "
        "with admissible = 0"
    )
    admissible_description = "1 where Lambda <= 1, i.e. D >= D_star(v) (u0 >= u_s)"
    parameters = (
        Parameter(
            "D",
            "Tuler-Butcher damage parameter",
            "maximum overstretch work D of eq:TBcrit0, in units of spacing/v_c",
            default_grid={"start": 0.005, "stop": 1.0, "step": 0.005},
        ),
    )
    extra_variables = {
        "D_star": ExtraVariable(
            "critical Tuler-Butcher parameter",
            "D*(v) = J(v)/v, J = int_0^inf (w - 1)_+^2 d eta; admissible iff D >= D*; "
            "0 at brittle-admissible speeds, inf where undamped waves ahead exceed u0",
            dims=("v",),
        ),
    }
    brittle_limit = {"D": 0.0}

    def evaluate(self, samples, grid) -> Evaluation:
        lam, admissible, d_star = tuler_butcher_from_samples(samples, grid["D"])
        return Evaluation(ratio=lam, admissible=admissible, extras={"D_star": np.float64(d_star)})


TULER_BUTCHER = TulerButcher()

"""Tuler-Butcher criterion on the steady profile (paper eq:TBcrit0 -> eq:tbcr, eq:lambda).

A bond breaks when its cumulated overstretch damage int H(u - u_s)(u/u_s - 1)^2 dt reaches D.
In the steady state the tip bond has collected (1/v) int_0^inf (w/Lambda - 1)_+^2 d eta with
Lambda = u_s/u0, so Lambda(v, D) solves

    F(Lambda)/(v D) = Lambda^2,   F(Lambda) = int_0^inf (w - Lambda)_+^2 d eta      (eq:tbcr)

F decreases and Lambda^2 increases: at most one root. Where undamped waves run ahead of the tip
(v < 0.24441) F is infinite for Lambda below their far-field sup A (every bond ahead gathers
damage without end), and F(A+) is finite: the root exists only while F(A+)/(v D) > A^2, i.e.
for D < D**(v) = F(A+)/(v A^2) (``D_upper``; +inf without waves ahead). Beyond it there is no
root: Lambda is NaN there (``Lambda_root_exists`` = 0) and the state is not admissible.

Admissible iff the root exists and Lambda <= 1 (u0 >= u_s: otherwise the bond completed its
damage while still ahead of the tip), i.e. D*(v) <= D < D**(v) with D* = J(v)/v, J = F(1).
The admissible set in D is therefore an interval, bounded above where waves run ahead
(D** ~ 20 at v = 0.23, 23.6 at 0.158, 990 at 0.05): it does not grow without end. Units: D in
1/v_c.

Its simulator kernel (eq:TBcrit0 in time: the damage integral per bond, trapezoidal, any
exponent p, ``DamageKernel``; compiled in ``atlas.criteria._compiled.tuler_butcher``), its link
functional (x* with (1/v) int (|delta|/x - 1)_+^2 d eta = D) and its time-domain link functional
(the damage of (|x_j|/u_h - 1)_+^p) live here; the generalised criterion uses the same kernel.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

from atlas.core.validation import as_positive, squeeze_grid
from atlas.criteria.base import (
    Criterion,
    Evaluation,
    ExtraVariable,
    Parameter,
    grid_force,
    solved_max,
)
from atlas.criteria.kernels import U_S, KernelSpec, no_extra, positive
from atlas.steady.energy import as_lattice_speeds
from atlas.steady.loads import force_ratio
from atlas.steady.samples import AheadSamples, ahead_samples, as_samples

__all__ = [
    "lambda_",
    "tuler_butcher_table",
    "tuler_butcher_admissible",
    "tuler_butcher_opening",
    "tuler_butcher_force",
    "overstretch_integral",
    "D_star",
    "D_upper",
    "sorted_samples",
    "tuler_butcher_from_samples",
    "DamageKernel",
    "DamageLinks",
    "TulerButcherState",
    "damage_past",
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
def _sorted(v: float, lattice=None) -> _Sorted:
    return sorted_samples(ahead_samples(v, lattice))


def _F(t: _Sorted, lam: np.ndarray) -> np.ndarray:
    """F(Lambda) = int_0^inf (w - Lambda)_+^2 by the trapezoid rule on the fine samples, with
    the Euler-Maclaurin end correction at eta = 0 (the integrand's slope there is
    2 (1 - Lambda)_+ w'(0)); +inf below the far-field sup."""
    lam = np.asarray(lam, dtype=float)
    k = np.searchsorted(-t.w_desc, -lam, side="left")  # number of samples with w > lam
    F = t.s2[k] - 2 * lam * t.s1[k] + lam * lam * t.c[k]
    F = F + t.step**2 / 12.0 * 2.0 * np.maximum(t.w0 - lam, 0.0) * t.dw0
    return np.where(lam < t.lam_min, np.inf, np.maximum(F, 0.0))


def overstretch_integral(v, lam, *, lattice=None) -> np.ndarray:
    """F(v, Lambda) = int_0^inf (w - Lambda)_+^2 d eta (lattice spacings), shape (nv, nlam).
    ``lattice``: an atlas.lattices.chain.Lattice (None: Slepyan's chain), as in every function
    here."""
    vv = as_lattice_speeds(v, lattice)
    ll = np.atleast_1d(as_positive(lam, "lam", "u0 (Lambda = u_s/u0)"))
    return np.array([_F(_sorted(float(x), lattice), ll) for x in np.atleast_1d(vv)])


def _solve(t: _Sorted, D: np.ndarray):
    """Root Lambda of F/(vD) = Lambda^2 for every D (bisection, 60 halvings; compiled:
    ``_bisect_roots``).

    Returns (Lambda, has_root); Lambda is NaN where there is no root (D >= D**(v): the
    damage of the bonds ahead diverges for every Lambda at or below the far-field sup)."""
    D = np.ascontiguousarray(D, dtype=float)
    lam, has_root = _bisect_roots(
        t.w_desc,
        t.c,
        t.s1,
        t.s2,
        float(t.w0),
        float(t.dw0),
        float(t.lam_min),
        float(t.step),
        float(t.v) * D,
        max(float(t.w_desc[0]), 1.0) + 1e-12,
    )
    return np.where(has_root, lam, np.nan), has_root


@njit(cache=True, inline="always")
def _F_one(w_desc, c, s1, s2, w0, dw0, lam_min, step, lam):
    """``_F`` at one Lambda, the same operations: k = the number of samples with w > Lambda
    (``searchsorted(-w_desc, -Lambda, side="left")``: the first k with w_desc[k] <= Lambda)."""
    lo, hi = 0, w_desc.size
    while lo < hi:
        mid = (lo + hi) // 2
        if -w_desc[mid] < -lam:
            lo = mid + 1
        else:
            hi = mid
    F = s2[lo] - 2 * lam * s1[lo] + lam * lam * c[lo]
    F = F + step**2 / 12.0 * 2.0 * max(w0 - lam, 0.0) * dw0
    if lam < lam_min:
        return np.inf
    return max(F, 0.0)


@njit(cache=True)
def _bisect_roots(w_desc, c, s1, s2, w0, dw0, lam_min, step, vD, top):
    """Per vD: the bisection of ``_solve`` on [lam_min, top] (60 halvings of the sign of
    F(Lambda)/(vD) - Lambda^2) and whether a root exists (the sign just above lam_min);
    the operations of the former vectorised NumPy loop, so the same numbers bit for bit."""
    lam = np.empty(vD.size)
    has_root = np.empty(vD.size, np.bool_)
    for j in range(vD.size):
        lo, hi, d = lam_min, top, vD[j]
        x = lo + 1e-15
        has_root[j] = _F_one(w_desc, c, s1, s2, w0, dw0, lam_min, step, x) / d - x**2 > 0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            g = _F_one(w_desc, c, s1, s2, w0, dw0, lam_min, step, mid) / d - mid * mid
            if g > 0:
                lo = mid
            else:
                hi = mid
        lam[j] = 0.5 * (lo + hi)
    return lam, has_root


def _d_upper(t: _Sorted) -> float:
    """D**(v) = F(A+)/(v A^2), A the far-field sup of the waves ahead; +inf without waves.

    F(A+) is F just above A (the samples with w > A), the limit of finite damage."""
    if t.lam_min <= 0.0:
        return np.inf
    f_above = float(_F(t, np.array([t.lam_min]))[0])  # lam = A is not below lam_min: finite
    return f_above / (t.v * t.lam_min**2)


def tuler_butcher_from_samples(s: AheadSamples, D) -> tuple[np.ndarray, np.ndarray, float]:
    """(Lambda, admissible, D*) for one speed from its profile samples (pipeline entry point).

    Lambda is NaN where no root exists (D >= D**(v), see ``D_upper``); admissible is False
    there."""
    s, dd = as_samples(s), np.atleast_1d(as_positive(D, "D"))
    t = sorted_samples(s)
    lam, ok = _solve(t, dd)
    return lam, ok & (lam <= 1.0), float(_F(t, np.array([1.0]))[0]) / s.v


def tuler_butcher_table(v, D, *, lattice=None) -> tuple[np.ndarray, np.ndarray]:
    """(Lambda, admissible) on the grid (len(v), len(D)) in one pass over the speeds.

    Where no root exists (waves ahead and D >= D**(v): the damage ahead diverges) Lambda is
    NaN and the mask says non-admissible (the only NaN; ``D_upper`` gives the bound).
    """
    vv = as_lattice_speeds(v, lattice)
    dd = np.atleast_1d(as_positive(D, "D"))
    L, A = [], []
    for x in np.atleast_1d(vv):
        lam, ok = _solve(_sorted(float(x), lattice), dd)
        L.append(lam)
        A.append(ok & (lam <= 1.0))
    return np.array(L), np.array(A, dtype=bool)


def lambda_(v, D, *, lattice=None) -> np.ndarray:
    """Lambda(v, D) = u_s/u0 for the Tuler-Butcher criterion (eq:tbcr), dimensionless.

    Shape (len(v), len(D)). D -> 0 gives Lambda -> max(1, sup_{eta>0} w) (the brittle limit);
    D = D*(v) gives Lambda = 1; NaN for D >= D**(v) (no root: waves ahead, ``D_upper``).

    Examples
    --------
    >>> round(float(lambda_(0.5, 1e-9)), 6)  # 1 - (3 |w'(0)| v D)^(1/3): the D -> 0 law
    0.998654
    """
    vv = as_lattice_speeds(v, lattice)
    dd = as_positive(D, "D")
    return squeeze_grid(tuler_butcher_table(vv, dd, lattice=lattice)[0], vv, dd)


def tuler_butcher_admissible(v, D, *, lattice=None) -> np.ndarray:
    """TB admissibility mask: the root exists and Lambda <= 1, i.e. D*(v) <= D < D**(v)."""
    vv = as_lattice_speeds(v, lattice)
    dd = as_positive(D, "D")
    return squeeze_grid(tuler_butcher_table(vv, dd, lattice=lattice)[1], vv, dd)


def tuler_butcher_opening(v, D, *, lattice=None) -> np.ndarray:
    """u0/u_s = 1/Lambda; NaN where no root exists (D >= D**(v): no steady state)."""
    return 1.0 / lambda_(v, D, lattice=lattice)


def tuler_butcher_force(v, D, load: str = "remote_point_force", *, lattice=None) -> np.ndarray:
    """F/(k u_s) = Phi(v)/Lambda(v, D) (eq:TBforce) for the named load case; NaN where no
    root exists (D >= D**(v))."""
    vv = as_lattice_speeds(v, lattice)
    dd = as_positive(D, "D")
    lam = tuler_butcher_table(vv, dd, lattice=lattice)[0]
    with np.errstate(divide="ignore"):  # Lambda = 0: an infinite force, as before
        out = grid_force(vv, force_ratio(vv, load, lattice=lattice), lam, divide=True)
    return squeeze_grid(out, vv, dd)


def D_star(v, *, lattice=None) -> np.ndarray:
    """D*(v) = J(v)/v, J = int_0^inf (w - 1)_+^2 d eta: smallest D admitting speed v (1/v_c).

    0 where the brittle criterion already admits v; +inf if the waves ahead alone reach 1.
    """
    vv = as_lattice_speeds(v, lattice)
    out = np.array(
        [float(_F(_sorted(float(x), lattice), np.array([1.0]))[0]) / x for x in np.atleast_1d(vv)]
    )
    return out[0] if vv.ndim == 0 else out


def D_upper(v, *, lattice=None) -> np.ndarray:
    """D**(v) = F(A+)/(v A^2): the TB root exists (and v can be admitted) only for D < D**.

    A is the far-field sup of the undamped waves ahead of the tip (v < 0.24441); once Lambda
    would have to fall to A every bond ahead gathers damage without end. +inf where no waves
    run ahead. Units of 1/v_c, like D. E.g. D**(0.23) = 19.6, D**(0.158) = 23.6.
    """
    vv = as_lattice_speeds(v, lattice)
    out = np.array([_d_upper(_sorted(float(x), lattice)) for x in np.atleast_1d(vv)])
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
        "root of (1/(v D)) int_0^inf (w - Lambda)_+^2 d eta = Lambda^2, eq:tbcr; NaN where "
        "no root exists (D >= D_upper(v): undamped waves ahead make the damage diverge), "
        "with Lambda_root_exists = 0 and admissible = 0"
    )
    admissible_description = (
        "1 where the root exists and Lambda <= 1, i.e. D_star(v) <= D < D_upper(v) (u0 >= u_s)"
    )
    parameters = (
        Parameter(
            "D",
            "Tuler-Butcher damage parameter",
            "maximum overstretch work D of eq:TBcrit0, in units of spacing/v_c",
            default_grid={"start": 0.005, "stop": 1.0, "step": 0.005},
            scale="spacing / v_c",
        ),
    )
    extra_variables = {
        "D_star": ExtraVariable(
            "critical Tuler-Butcher parameter",
            "D*(v) = J(v)/v, J = int_0^inf (w - 1)_+^2 d eta; admissible iff D* <= D < D_upper; "
            "0 at brittle-admissible speeds, inf where undamped waves ahead exceed u0",
            dims=("v",),
            scale="spacing / v_c",
        ),
        "D_upper": ExtraVariable(
            "upper Tuler-Butcher parameter bound",
            "D**(v) = F(A+)/(v A^2), A the far-field sup of the undamped waves ahead, "
            "F(L) = int_0^inf (w - L)_+^2 d eta; the root Lambda exists iff D < D**, so the "
            "admissible set is D* <= D < D**; inf where no waves run ahead",
            dims=("v",),
            scale="spacing / v_c",
        ),
        "Lambda_root_exists": ExtraVariable(
            "Tuler-Butcher root exists",
            "1 where eq:tbcr has a root Lambda (D < D_upper(v)); 0 where the damage of the "
            "bonds ahead diverges for every Lambda (Lambda is NaN there, not admissible)",
            dims=("v", "D"),
            kind="mask",
        ),
    }
    brittle_limit = {"D": 0.0}
    ratio_may_be_nan = True
    force_equation = "eq:TBforce"
    numerics_method = (
        "Lambda by vectorised bisection (60 halvings) of F(Lambda)/(v D) - Lambda^2, "
        "F by the trapezoid rule on the stored samples with the far field from the waves ahead "
        "(atlas.criteria.tuler_butcher)"
    )

    def numerics(self, data, profiles) -> dict:
        return {
            "n_infinite_D_star": int(np.count_nonzero(np.isinf(data["D_star"]))),
            # bisection to 2^-60 of the bracket; the profile's own error bound carries over
            "Lambda_bisection_tolerance": 2.0**-60,
            # over the solved speeds (NaN where no steady state exists: a forbidden band)
            "w_error_estimate_max": solved_max(profiles["w_error_estimate"].values),
        }

    def link_demand(self, history, grid):
        """x* with (1/v) int (|delta|/x - 1)_+^2 d eta = D per D (the far field's sup if larger:
        for any smaller x the far field accumulates damage forever)."""
        return history.damage_root(grid["D"])

    def kernel(self, D=None, **params):
        no_extra(self.name, params, ("D",))
        return DamageKernel(self.name, D, 2.0)

    def evaluate(self, samples, grid) -> Evaluation:
        t = sorted_samples(samples)
        lam, has_root = _solve(t, np.atleast_1d(np.asarray(grid["D"], dtype=float)))
        d_star = float(_F(t, np.array([1.0]))[0]) / samples.v
        return Evaluation(
            ratio=lam,
            admissible=has_root & (lam <= 1.0),
            extras={
                "D_star": np.float64(d_star),
                "D_upper": np.float64(_d_upper(t)),
                "Lambda_root_exists": has_root,
            },
        )


TULER_BUTCHER = TulerButcher()


# ---- the simulator kernel ------------------------------------------------------------------
def damage_rate(u, p, out=None):
    """(u/u_s - 1)_+^p (p = 2: one multiplication, the classical exponent's bits)."""
    r = np.subtract(u, U_S, out=out)
    np.maximum(r, 0.0, out=r)
    if p == 2.0:
        r *= r
    else:
        np.power(r, p, out=r)
    return r


def damage_past(past, n, u_init, p):
    """Damage at t = 0, int_{-inf}^0 (u_i/u_s - 1)_+^p dt (eq:TBcrit0), from ``past.integral``."""
    integral = getattr(past, "integral", None)
    if integral is None:
        raise ValueError(
            "past for a Tuler-Butcher kernel needs integral(fn, n) (links.steady_past provides it)"
        )

    def rate(u):
        return np.maximum(np.asarray(u, dtype=float) - U_S, 0.0) ** p

    dmg = np.asarray(integral(rate, n), dtype=float).reshape(-1)
    nz = np.flatnonzero(np.asarray(u_init))
    dmg[(int(nz[-1]) + 1 if nz.size else 0) :] = 0.0
    if dmg.size != n or not np.all(np.isfinite(dmg)):
        raise ValueError("past.integral(fn, n) must return n finite values")
    return dmg


class TulerButcherState:
    """g = int_0^t H(u - u_s)(u/u_s - 1)^p dtheta - D (eq:TBcrit0: p = 2), trapezoidal, O(1)."""

    def __init__(self, n, u_init, dt, D, p=2.0, past=None):
        self.D, self.p, self.half_dt = D, float(p), 0.5 * dt
        self.g = np.full(n, -float(D))  # damage - D, committed
        if past is not None:  # the damage accumulated before t = 0
            self.g = damage_past(past, n, u_init, self.p) - float(D)
        self.g_new = self.g.copy()
        self.rate = damage_rate(np.asarray(u_init, dtype=float), self.p)
        self.rate_new = self.rate.copy()

    def trial(self, u, v, lo, hi):
        r = damage_rate(u[lo:hi], self.p, out=self.rate_new[lo:hi])
        gn = self.g_new[lo:hi]
        np.add(self.rate[lo:hi], r, out=gn)
        gn *= self.half_dt
        gn += self.g[lo:hi]
        return gn

    def start(self, idx, u0, v0, dt):
        return self.g[idx], self.rate[idx] * dt

    def end_deriv(self, idx, u, v, dt):
        return damage_rate(u[idx], self.p) * dt

    def commit(self, u, v, lo, hi):
        # swap instead of copy: outside [lo, hi) both arrays hold the same values
        self.rate, self.rate_new = self.rate_new, self.rate
        self.g, self.g_new = self.g_new, self.g

    def on_failure(self, i, t, history):
        pass


class DamageLinks:
    """The Tuler-Butcher criterion on the horizontal links in time: the damage
    int (|x_j|/u_h - 1)_+^p dt (trapezoid per step, from 0 at t = 0) against D."""

    def __init__(self, rho, x_init, dt, D, p, past_x=None):
        self.rho, self.p, self.dt = float(rho), float(p), float(dt)
        self.level = float(D)
        self.damage = np.zeros(np.size(x_init))
        self.rate_prev = self._rate(x_init)
        self.value = self.damage.copy()

    def _rate(self, x):
        return np.maximum(np.abs(x) / self.rho - 1.0, 0.0) ** self.p

    def update(self, x):
        rate = self._rate(x)
        self.damage += 0.5 * self.dt * (rate + self.rate_prev)
        self.rate_prev = rate
        return self.damage.copy()


class DamageKernel(KernelSpec):
    """The simulator kernel of the Tuler-Butcher criteria: the damage integral with exponent p
    (2: the paper's criterion) reaching D (1/v_c)."""

    def __init__(self, name, D, p):
        self.name = name
        self.params = {"D": positive("D", D), "p": float(p)}

    def build(self, n, u_init, dt, past=None):
        return TulerButcherState(n, u_init, dt, self.params["D"], self.params["p"], past=past)

    def compiled_state(self, n, u_init, dt, past=None):
        from atlas.criteria._compiled import tuler_butcher  # lazy on purpose: numba

        s = self.build(n, u_init, dt, past)
        return tuler_butcher.state(s.g, s.rate, s.p, dt)

    def link_functional(self, rho, x_init, dt, past_x=None):
        return DamageLinks(rho, x_init, dt, self.params["D"], self.params["p"], past_x)

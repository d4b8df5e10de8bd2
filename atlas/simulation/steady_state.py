"""Steady-state predictions for the simulated criteria: u_s/u0, admissibility, force, speeds.

The simulator's runs are compared with these. A criterion registered in ``atlas.criteria``
answers through its own ``evaluate(samples, grid)`` (one speed, the parameter point); the two
criteria whose steady-state side is not in this branch's registry are computed here from the
same profile samples (``atlas.steady.samples.ahead_samples``: w and W = int_0 w at step 1/256 on
[0, 60], the radiated waves beyond):

- generalised Tuler-Butcher (params D, p): Lambda solves (1/(v D)) int_0^inf (w - Lambda)_+^p
  d eta = Lambda^p (trapezoid on the samples; no root below the far-field sup of w, where the
  damage ahead diverges); admissible iff the root exists and Lambda <= 1 (u0 >= u_s), as TB.
- structural-temporal (params tau, d): Psi_ST = (1/(v tau d)) int_0^{v tau} int_0^d w(eta + s)
  ds d eta = (1/(v tau d)) int_0^d [W(s + v tau) - W(s)] ds (Gauss-Legendre in s on the Hermite
  interpolant of W); admissible iff the double mean started at every eta' > 0 (step 1/64 up to
  the samples' end) stays below Psi_ST, and so does the far field.

Units: v in v_c, tau and D in 1/v_c, d and eta in lattice spacings, forces F/(k u_s).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy.optimize import brentq

__all__ = [
    "admissible_speeds",
    "family_of",
    "force_curve",
    "steady_ratio",
    "structural_temporal_ratio",
    "tuler_butcher_power_ratio",
]


@lru_cache(maxsize=512)
def _samples(v: float, lattice=None):
    """AheadSamples at one speed of ``lattice``, a ``_lattice_key`` (None: Slepyan's chain, the
    historical path; keyed by the callers, so the cache holds one entry per chain)."""
    from atlas.steady.samples import ahead_samples

    return ahead_samples(float(v), lattice)


def _lattice_key(lattice):
    """The validated one-component lattice (None: Slepyan's chain; the strip is refused: the
    1-D simulator runs chains only)."""
    from atlas.simulation.api import simulator_lattice

    return simulator_lattice(lattice)


def family_of(criterion: str) -> str:
    """The steady-state criterion of a simulated one (the IT schemes share incubation's)."""
    if criterion in ("incubation_pseudo", "incubation_reintegrate"):
        return "incubation"
    return criterion


def tuler_butcher_power_ratio(v: float, D: float, p: float, *, lattice=None) -> tuple[float, bool]:
    """(Lambda, admissible) of the generalised TB criterion at one speed (module docstring)."""
    s = _samples(float(v), _lattice_key(lattice))
    w = s.w.copy()
    w[0] = 1.0  # the normalisation u(0) = u0
    lam_min = s.far_sup if s.wave_k.size else 0.0
    wt = np.full(w.size, s.step)
    wt[0] = wt[-1] = 0.5 * s.step

    def excess(lam):
        return float(np.sum(wt * np.maximum(w - lam, 0.0) ** p)) / (v * D) - lam**p

    lo, hi = lam_min + 1e-12, max(float(w.max()), 1.0) + 1e-9
    if excess(lo) <= 0:
        return math.nan, False
    lam = brentq(excess, lo, hi, xtol=1e-14, rtol=1e-13)
    return float(lam), bool(lam <= 1.0)


def _double_mean(s, eta0, L, d, n_gauss=8):
    """(1/(L d)) int_0^d [W(eta0 + s + L) - W(eta0 + s)] ds for an array of eta0."""
    x, wq = np.polynomial.legendre.leggauss(n_gauss)
    sq = 0.5 * d * (x + 1.0)
    eta0 = np.atleast_1d(eta0)[:, None]
    vals = s.W_at(eta0 + sq[None, :] + L) - s.W_at(eta0 + sq[None, :])
    return (vals @ (0.5 * d * wq)) / (L * d)


def structural_temporal_ratio(
    v: float, tau: float, d: float, *, lattice=None
) -> tuple[float, bool]:
    """(Psi_ST, admissible) of the structural-temporal criterion at one speed."""
    s = _samples(float(v), _lattice_key(lattice))
    L = float(v) * float(tau)
    psi = float(_double_mean(s, 0.0, L, d)[0])
    reach = s.extent - L - d
    eta = np.arange(1, int(reach * 64)) / 64.0
    ahead = _double_mean(s, eta, L, d) if eta.size else np.zeros(1)
    far = float(s.window_far_sup(L)[0]) if s.wave_k.size else 0.0
    ok = psi > 0 and float(np.max(ahead)) < psi and far < psi
    return psi, bool(ok)


def steady_ratio(criterion: str, params: dict, v, *, lattice=None) -> tuple[np.ndarray, np.ndarray]:
    """(u_s/u0, admissible) along the speeds ``v`` for a criterion at one parameter point;
    ``lattice``: an ``atlas.lattices.chain.chain(gamma, beta)`` (None: Slepyan's chain), whose
    profile samples the criteria evaluate (speeds 0.02 c <= v < c)."""
    name = family_of(criterion)
    lat = _lattice_key(lattice)
    vv = np.atleast_1d(np.asarray(v, dtype=float))
    ratio = np.empty(vv.size)
    adm = np.zeros(vv.size, dtype=bool)
    crit = None
    if name not in ("generalised_tuler_butcher", "structural_temporal"):
        from atlas.criteria.registry import get_criterion

        crit = get_criterion(name)
    else:
        try:
            from atlas.criteria.registry import get_criterion

            crit = get_criterion(name)  # the criteria engineer's version, once merged
        except ValueError:
            crit = None
    for j, x in enumerate(vv):
        if crit is not None:
            grid = {k: np.atleast_1d(float(params[k])) for k in crit.parameter_names}
            ev = crit.evaluate(_samples(float(x), lat), grid)
            ratio[j] = float(np.ravel(ev.ratio)[0])
            adm[j] = bool(np.ravel(ev.admissible)[0])
        elif name == "generalised_tuler_butcher":
            ratio[j], adm[j] = tuler_butcher_power_ratio(
                x, params["D"], params.get("p", 2.0), lattice=lat
            )
        else:
            ratio[j], adm[j] = structural_temporal_ratio(x, params["tau"], params["d"], lattice=lat)
    return ratio, adm


def force_curve(
    criterion: str, params: dict, load: str, v, *, lattice=None
) -> tuple[np.ndarray, np.ndarray]:
    """(F/(k u_s), admissible) of the steady states along ``v``: F = Phi_load(v) u_s/u0
    (eq:fove, eq:itforce, eq:TBforce); NaN where the ratio is not positive or not finite.
    ``lattice``: ``atlas.lattices.chain.chain(gamma, beta)`` (None: Slepyan's chain): Phi_load is
    the lattice's own relation (``Lattice.force_ratio``, docs/lattices.md "Force against
    speed") and u_s/u0 comes from its profile."""
    from atlas.steady.loads import force_ratio

    lat = _lattice_key(lattice)
    vv = np.atleast_1d(np.asarray(v, dtype=float))
    ratio, adm = steady_ratio(criterion, params, vv, lattice=lat)
    phi = np.asarray(force_ratio(vv, load, lattice=lat), dtype=float).reshape(vv.shape)
    ok = np.isfinite(ratio) & (ratio > 0)
    F = np.where(ok, phi / np.where(ok, ratio, 1.0), np.nan)
    return F, adm & ok


def admissible_speeds(
    force: float,
    criterion: str,
    params: dict,
    load: str,
    curve_v,
    curve_force,
    *,
    refine: bool = True,
    lattice=None,
) -> list[tuple[float, bool]]:
    """Every steady speed whose force equals ``force`` on the tabulated curve, with its
    admissibility, highest first. Roots are bracketed on (curve_v, curve_force) and refined
    with brentq on the exact curve (xtol 1e-10); a root's admissibility is evaluated at it."""
    vg = np.asarray(curve_v, dtype=float)
    fc = np.asarray(curve_force, dtype=float) - force
    ok = np.isfinite(fc)
    out = []

    def f(x):
        return float(force_curve(criterion, params, load, x, lattice=lattice)[0][0]) - force

    for j in range(vg.size - 1):
        if not (ok[j] and ok[j + 1]) or fc[j] * fc[j + 1] > 0:
            continue
        if fc[j] == 0 and j > 0 and ok[j - 1] and fc[j - 1] * fc[j] <= 0:
            continue  # a grid point root already found from the left
        if fc[j] == fc[j + 1] or not refine:
            r = float(vg[j])
        else:
            r = brentq(f, vg[j], vg[j + 1], xtol=1e-10)
        out.append((float(r), bool(force_curve(criterion, params, load, r, lattice=lattice)[1][0])))
    return sorted(out, reverse=True)

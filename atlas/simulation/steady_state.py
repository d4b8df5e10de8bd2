"""Steady-state predictions for the simulated criteria: u_s/u0, admissibility, force, speeds.

The simulator's runs are compared with these. Every criterion answers through its steady-state
functional (``Criterion.evaluate(samples, grid)``, one speed, the parameter point; a time-domain
variant of another criterion's rule through that criterion's, ``Criterion.steady_criterion``)
on the atlas profile samples (``atlas.steady.samples.ahead_samples``: w and W = int_0 w ahead of
the tip, the radiated waves beyond).

Units: v in v_c, tau and D in 1/v_c, d and eta in lattice spacings, forces F/(k u_s).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.optimize import brentq

from atlas.lattices.base import Lattice
from atlas.lattices.chain import CHAIN

__all__ = [
    "admissible_speeds",
    "force_curve",
    "steady_ratio",
]


@lru_cache(maxsize=512)
def _samples(v: float, lattice=None):
    """AheadSamples at one speed of ``lattice``, a ``_lattice_key`` (None: Slepyan's chain, the
    historical path; keyed by the callers, so the cache holds one entry per chain)."""
    from atlas.steady.samples import ahead_samples

    return ahead_samples(float(v), lattice)


def _lattice_key(lattice):
    """The validated lattice (None: Slepyan's chain): any lattice of the protocol, whose profile
    samples the criteria evaluate."""
    if lattice is None:
        return CHAIN
    if not isinstance(lattice, Lattice):
        raise ValueError(f"lattice must be an atlas.lattices.base.Lattice; got {lattice!r}")
    return lattice


def steady_ratio(criterion, params: dict, v, *, lattice=None) -> tuple[np.ndarray, np.ndarray]:
    """(u_s/u0, admissible) along the speeds ``v`` for a criterion at one parameter point;
    ``lattice``: any lattice (None: Slepyan's chain), whose profile samples the criteria
    evaluate (speeds in its supported range)."""
    from atlas.criteria.registry import get_criterion

    crit = get_criterion(criterion).steady_criterion
    lat = _lattice_key(lattice)
    vv = np.atleast_1d(np.asarray(v, dtype=float))
    ratio = np.empty(vv.size)
    adm = np.zeros(vv.size, dtype=bool)
    grid = {k: np.atleast_1d(float(params[k])) for k in crit.parameter_names}
    for j, x in enumerate(vv):
        ev = crit.evaluate(_samples(float(x), lat), grid)
        ratio[j] = float(np.ravel(ev.ratio)[0])
        adm[j] = bool(np.ravel(ev.admissible)[0])
    return ratio, adm


def force_curve(
    criterion: str, params: dict, load: str, v, *, lattice=None
) -> tuple[np.ndarray, np.ndarray]:
    """(F/(k u_s), admissible) of the steady states along ``v``: F = Phi_load(v) u_s/u0
    (eq:fove, eq:itforce, eq:TBforce); NaN where the ratio is not positive or not finite.
    ``lattice``: a lattice of one load component (None: Slepyan's chain): Phi_load is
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

"""Incubation-time criterion on the steady profile (paper eq:itor0 -> eq:itchain).

A bond breaks when its elongation averaged over the last tau reaches u_s. In the steady state
the bond now at eta' > 0 has seen u over [eta', eta' + v tau] during the last tau, so the tip
bond breaks when

    Psi(v, tau) = (1/(v tau)) int_0^{v tau} w d eta = u_s/u0          (eq:itchain, eq:uous)

and the steady state is admissible iff Psi > 0 and every bond ahead has a smaller window mean:
m(eta') = (1/(v tau)) int_{eta'}^{eta'+v tau} w < Psi for all eta' > 0 (far field included).
Units: tau in 1/v_c, v in v_c, lengths in lattice spacings.
"""

from __future__ import annotations

import numpy as np

from atlas.core.validation import as_positive, as_speeds, check_window, squeeze_grid
from atlas.criteria.base import Criterion, Evaluation, ExtraVariable, Parameter
from atlas.solver.wiener_hopf import steady_state
from atlas.steady.energy import as_lattice_speeds
from atlas.steady.loads import force_ratio
from atlas.steady.samples import AheadSamples, ahead_samples, as_samples, golden_window_means

__all__ = [
    "psi",
    "incubation_opening",
    "incubation_force",
    "incubation_admissible",
    "incubation_table",
    "tau_star",
    "window_mean_excess",
    "psi_from_samples",
    "incubation_from_samples",
]

#: coarse step (lattice spacings) of the screening of window means; maxima within
#: SCREEN_MARGIN of Psi are refined with the exact closed-form W
SCREEN_STEP = 1.0 / 64.0
SCREEN_MARGIN = 1e-3
#: the samples' last WINDOW_MARGIN spacings are where the far-field bound is measured, so
#: windows v tau must stay <= extent - WINDOW_MARGIN
WINDOW_MARGIN = 10.0


def psi_from_samples(s: AheadSamples, tau) -> np.ndarray:
    """Psi for one speed from profile samples: W(v tau)/(v tau) with W by cubic Hermite."""
    s, tau = as_samples(s), as_positive(tau, "tau")
    L = s.v * np.atleast_1d(np.asarray(tau, dtype=float))
    return s.W_at(L) / L


def psi(v, tau, *, lattice=None) -> np.ndarray:
    """Psi(v, tau) = u_s/u0 (paper eq:itchain), dimensionless; shape (len(v), len(tau)).

    Exact up to the profile's accuracy: W = int_0 w is a closed form plus a spectrally
    integrated remainder (no storage grid is involved). Psi -> 1 as tau -> 0 (brittle limit).

    Examples
    --------
    >>> round(float(psi(0.5, 1e-6)), 6)
    1.0

    ``lattice``: an atlas.lattices.chain.Lattice (None: Slepyan's chain), as in every function here.
    """
    vv = as_lattice_speeds(v, lattice)
    tt = as_positive(tau, "tau")
    check_window(vv, tt)
    tt1 = np.atleast_1d(tt)
    rows = []
    for x in np.atleast_1d(vv):
        st = steady_state(float(x)) if lattice is None else steady_state(float(x), lattice=lattice)
        L = float(x) * tt1
        row = st.integral(L) / L  # closed form, no sampling
        # for v tau < 1e-3 the quotient loses digits (|W error| ~ 1e-12): Taylor instead,
        # Psi = 1 + L w'(0)/2 + L^2 w''(0+)/6 + O(L^3), w''(0+) from eq:orig
        small = L < 1e-3
        if np.any(small):
            w_pm = st.w(np.array([1.0, -1.0]))
            d2 = (w_pm[0] + w_pm[1] - 3.0) / x**2
            Ls = L[small]
            row[small] = 1.0 + Ls * st.tip_slope / 2.0 + Ls**2 * d2 / 6.0
        rows.append(row)
    out = np.array(rows)
    return squeeze_grid(out, vv, tt)


def incubation_opening(v, tau, *, lattice=None) -> np.ndarray:
    """u0/u_s = 1/Psi (eq:uous); +inf where Psi <= 0 (the criterion is never met there)."""
    p = psi(v, tau, lattice=lattice)
    with np.errstate(divide="ignore"):
        return np.where(p > 0, 1.0 / np.where(p > 0, p, 1.0), np.inf)


def incubation_force(v, tau, load: str = "remote_point_force", *, lattice=None) -> np.ndarray:
    """F/(k u_s) = Phi(v)/Psi(v, tau) (eq:itforce) for the named load case; inf where Psi <= 0."""
    vv = as_lattice_speeds(v, lattice)
    phi = np.atleast_1d(force_ratio(vv, load, lattice=lattice))[:, None]
    out = phi * np.atleast_1d(incubation_opening(vv, tau, lattice=lattice)).reshape(
        phi.shape[0], -1
    )
    return squeeze_grid(out, vv, as_positive(tau, "tau"))


def window_mean_excess(s, tau: np.ndarray, psi_vals: np.ndarray) -> np.ndarray:
    """Admissibility margin: max over eta' > 0 of m(eta') - Psi (far field included), per tau.

    Negative means admissible (besides Psi > 0). The sign is always decided correctly; the
    value is the true maximum only where it lies within SCREEN_MARGIN of zero (elsewhere it is
    the largest screened interior maximum, which may differ, since only the sign matters).

    The window means are screened on a SCREEN_STEP grid of eta' for all tau at once, with W
    from cubic Hermite on the fine samples
    (W error below 1e-12 times the third derivative of w); every interior local maximum coming
    within SCREEN_MARGIN of Psi is refined by a vectorised golden-section search on the same
    representation. Right next to the tip m(0) = Psi and m'(0+) = (w(v tau) - 1)/(v tau):
    w(v tau) >= 1 means the window mean rises above Psi just ahead of the tip.
    """
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    psi_vals = np.atleast_1d(psi_vals)
    L = s.v * tau
    top = s.extent - WINDOW_MARGIN
    if np.any(L > top):
        raise ValueError(
            f"v*tau must stay <= {top:g} lattice spacings (samples to eta = {s.extent:g} minus "
            f"the far-field margin {WINDOW_MARGIN:g}); got tau = {L.max() / s.v:g} at "
            f"v = {s.v:g}"
        )
    stride = max(1, int(round(SCREEN_STEP / s.step)))
    # only eta' where w can still reach Psi matter: beyond the last eta with
    # sup_{eta >= eta'} w >= min Psi - margin the window means are below every Psi
    run_sup = np.maximum.accumulate(s.w[::-1])[::-1]
    reach = np.flatnonzero(run_sup >= np.min(psi_vals) - SCREEN_MARGIN)
    # screened windows stay inside the samples (eta' + v tau <= extent; W_at would clip
    # beyond); later eta' are covered by the far-field bound
    nx = int(min(top / s.step, (s.extent - L.max()) / s.step, (reach[-1] + 2) if reach.size else 3))
    nx = max(nx, 4 * stride)
    x = np.arange(1, nx, stride) * s.step
    Wx = s.W[1:nx:stride]
    m = (s.W_at(x[None, :] + L[:, None]) - Wx[None, :]) / L[:, None]
    inner = (m[:, 1:-1] >= m[:, :-2]) & (m[:, 1:-1] >= m[:, 2:])
    cand = np.where(inner, m[:, 1:-1], -np.inf)
    j = np.argmax(cand, axis=1) + 1
    best = cand[np.arange(tau.size), j - 1]
    need = best > psi_vals - SCREEN_MARGIN  # maxima that could decide admissibility
    if np.any(need):
        rows = np.flatnonzero(need)
        a, b = x[j[rows] - 1], x[j[rows] + 1]
        g = 0.5 * (np.sqrt(5.0) - 1.0)
        # 40 steps: the bracket shrinks to 2^-5 * 0.618^40 ~ 1e-10
        top = golden_window_means(s.W, s.w, float(s.step), a, b, L[rows], 40, float(g))
        best[rows] = np.maximum(best[rows], top)
    excess = np.maximum(best, s.window_far_sup(L)) - psi_vals
    w_L = s.w_at(L)
    return np.where(w_L >= 1.0, np.maximum(excess, w_L - 1.0), excess)


def incubation_from_samples(s: AheadSamples, tau) -> tuple[np.ndarray, np.ndarray]:
    """(Psi, admissible) for one speed from its profile samples (the pipeline's entry point)."""
    s, tt = as_samples(s), np.atleast_1d(as_positive(tau, "tau"))
    p = psi_from_samples(s, tt)
    ok = p > 0
    exc = np.full(tt.size, np.inf)
    if np.any(ok):
        exc[ok] = window_mean_excess(s, tt[ok], p[ok])
    return p, ok & (exc < 0.0)


def incubation_table(v, tau, *, lattice=None) -> tuple[np.ndarray, np.ndarray]:
    """(Psi, admissible) on the grid (len(v), len(tau)) in one pass over the speeds."""
    vv = as_lattice_speeds(v, lattice)
    tt = np.atleast_1d(as_positive(tau, "tau"))
    check_window(vv, tt)
    P, A = zip(
        *(incubation_from_samples(ahead_samples(float(x), lattice), tt) for x in np.atleast_1d(vv)),
        strict=True,
    )
    return np.array(P), np.array(A, dtype=bool)


def incubation_admissible(v, tau, *, lattice=None) -> np.ndarray:
    """IT admissibility mask (bool, shape (len(v), len(tau))): Psi > 0 and m(eta') < Psi."""
    vv = as_lattice_speeds(v, lattice)
    tt = as_positive(tau, "tau")
    return squeeze_grid(incubation_table(vv, tt, lattice=lattice)[1], vv, tt)


def tau_star(
    v, *, tau_max: float | None = None, tol: float | None = None, lattice=None
) -> np.ndarray:
    """Smallest tau (units of 1/v_c) that admits speed v: exact, not snapped to any grid.

    0 where tau -> 0 already admits v (brittle-admissible speeds); +inf where no
    tau <= tau_max admits it. ``tau_max`` defaults to the largest tau the samples allow,
    (60 - 10)/v (no hidden cap: e.g. tau*(0.05) = 17.44); a larger value is a ValueError.
    ``tol`` is the relative tolerance (default ``TAU_TOL`` = 1e-10). The cube's
    ``tau_star`` comes from the same code (``tau_star_from_samples``).
    """
    vv = as_lattice_speeds(v, lattice)
    out = np.array(
        [
            tau_star_from_samples(
                ahead_samples(float(x), lattice),
                tau_max,
                tol=TAU_TOL if tol is None else float(tol),
            )
            for x in np.atleast_1d(vv)
        ]
    )
    return out[0] if vv.ndim == 0 else out


class IncubationTime(Criterion):
    """The incubation-time criterion (paper eq:itor0 -> eq:itchain) as an atlas criterion."""

    name = "incubation"
    label = "IT"
    long_name = "incubation time"
    references = "Petrov & Morozov (1994); the paper's eq:itor0, eq:itchain"
    ratio_name = "Psi"
    ratio_long_name = "incubation-time strength ratio Psi = u_s/u0"
    ratio_description = "Psi(v, tau) = (1/(v tau)) int_0^{v tau} w d eta, eq:itchain"
    admissible_description = (
        "1 where Psi > 0 and every window mean of w over (eta', eta' + v tau), eta' > 0, "
        "stays below Psi"
    )
    parameters = (
        Parameter(
            "tau",
            "incubation time",
            "incubation time tau of eq:itor0, in units of spacing/v_c",
            default_grid={"start": 0.05, "stop": 10.0, "step": 0.05},
            scale="spacing / v_c",
        ),
    )
    extra_variables = {
        "tau_star": ExtraVariable(
            "critical incubation time",
            "tau*(v): the smallest tau admitting v, by scan and multisection in tau on the "
            "samples (tau_star_from_samples), not snapped to the tau grid; 0 where tau -> 0 "
            "admits v; inf where no tau up to (ahead_extent - 10)/v does; units spacing/v_c",
            dims=("v",),
            scale="spacing / v_c",
        ),
    }
    brittle_limit = {"tau": 0.0}
    ratio_may_be_nonpositive = True
    admissible_long_name = "incubation-time admissibility"
    opening_equation = "eq:uous"
    force_equation = "eq:itforce"
    numerics_method = (
        "Psi = W(v tau)/(v tau) with W by cubic Hermite on the stored samples; window "
        "means screened and refined by golden section, far field from the waves ahead "
        "(atlas.criteria.incubation)"
    )
    #: the far-field check of window_mean_excess uses the last 10 spacings of the samples
    AHEAD_MARGIN = 10.0
    ahead_extent_rule = "max(v) * max(tau) + 10"

    def evaluate(self, samples, grid) -> Evaluation:
        ratio, admissible = incubation_from_samples(samples, grid["tau"])
        return Evaluation(
            ratio=ratio,
            admissible=admissible,
            extras={"tau_star": np.float64(tau_star_from_samples(samples))},
        )

    def required_ahead_extent(self, v_max, grid) -> float:
        # the windows [eta', eta' + v tau] must fit inside the stored samples
        return float(v_max * np.max(grid["tau"])) + self.AHEAD_MARGIN

    def numerics(self, data, profiles) -> dict:
        return {
            "n_nonpositive_psi": int(np.count_nonzero(~(data["Psi"] > 0))),
            # Psi is a window mean of w, so |error in Psi| <= sup |error in w| (plus the cubic
            # Hermite error of W between samples, ~1e-11 at step 1/128: atlas/steady/samples.py)
            "Psi_error_estimate_max": float(np.max(profiles["w_error_estimate"].values)),
        }


INCUBATION = IncubationTime()


# ---- exact thresholds from the samples: tau*(v) and v_min(tau) ------------------------------
# One code path for the API (atlas.tau_star, atlas.v_min_incubation) and the cubes (the extra
# variable tau_star), so both agree to the root-finding tolerance; nothing is snapped to a grid.
# tau*(v): the admissibility indicator is scanned in the window length L = v tau on a uniform
# grid of SCAN_STEP lattice spacings (from the smallest tau up to tau_max), and the first
# admitted point is bracketed and refined by vectorised multisection in tau to TAU_TOL
# (relative); 0 where already tau -> 0 admits v (brittle-admissible speeds); +inf where no
# tau <= tau_max admits it. An admitted tau-interval narrower than SCAN_STEP/v ahead of the
# first scan hit would be missed (none seen). v_min(tau) from a tau*(v) curve on a speed grid:
# the smallest grid speed with tau* <= tau, which errs by less than the grid spacing below it
# (the true edge lies in (v_prev, v_min]); v_min_incubation(tau, exact=True) bisects that
# bracket in v on exact samples. Units: tau in 1/v_c; v in v_c; lengths in lattice spacings.

#: scan step of the window length v tau (lattice spacings) in the search for tau*
SCAN_STEP = 1.0 / 64.0
#: scan points evaluated per call (vectorised); the scan stops at the first admitted chunk
SCAN_CHUNK = 64
#: relative tolerance of tau* (multisection: 15 interior points per round)
TAU_TOL = 1e-10
#: tau -> 0 is probed at this tau (units 1/v_c): brittle-admissible speeds give tau* = 0
TAU_SMALL = 1e-4


def tau_max_from_samples(s: AheadSamples) -> float:
    """Largest tau the samples allow: v tau <= extent - WINDOW_MARGIN (units 1/v_c)."""
    return (s.extent - WINDOW_MARGIN) / s.v


def _admitted(s: AheadSamples, tau: np.ndarray) -> np.ndarray:
    return incubation_from_samples(s, tau)[1]


def tau_star_from_samples(
    s: AheadSamples, tau_max: float | None = None, *, tol: float = TAU_TOL
) -> float:
    """Smallest tau admitting the speed of ``s`` (units 1/v_c), by scan and multisection.

    ``tau_max`` (default: the largest tau the samples allow, ``tau_max_from_samples``) bounds
    the search; +inf means no tau <= tau_max admits v. 0 where tau -> 0 admits v.
    """
    top = tau_max_from_samples(s)
    if tau_max is None:
        tau_max = top
    try:
        tau_max = float(tau_max)
    except (TypeError, ValueError):
        raise ValueError(
            f"tau_max must be a number in ({TAU_SMALL:g}, {top:g}] (units 1/v_c); got {tau_max!r}"
        ) from None
    if not (isinstance(tol, int | float) and 0.0 < tol < 1.0):
        raise ValueError(f"tol must be a relative tolerance in (0, 1); got {tol!r}")
    if not (np.isfinite(tau_max) and TAU_SMALL < tau_max <= top * (1 + 1e-12)):
        raise ValueError(
            f"tau_max must lie in ({TAU_SMALL:g}, {top:g}] (units 1/v_c) at v = {s.v:g}: the "
            f"samples to eta = {s.extent:g} hold windows v tau <= {s.extent - WINDOW_MARGIN:g}; "
            f"got {tau_max!r}"
        )
    tau_max = min(tau_max, top)
    if _admitted(s, np.array([TAU_SMALL]))[0]:
        return 0.0
    dtau = SCAN_STEP / s.v
    grid = np.append(np.arange(TAU_SMALL + dtau, tau_max, dtau), tau_max)
    prev = TAU_SMALL
    for k in range(0, grid.size, SCAN_CHUNK):
        chunk = grid[k : k + SCAN_CHUNK]
        ok = _admitted(s, chunk)
        if ok.any():
            i = int(np.argmax(ok))
            lo = chunk[i - 1] if i > 0 else prev
            return _refine(s, lo, float(chunk[i]), tol)
        prev = float(chunk[-1])
    return np.inf


def _refine(s: AheadSamples, lo: float, hi: float, tol: float) -> float:
    """Multisection of [lo, hi] (lo rejected, hi admitted) to tol * hi: the first admitted."""
    while hi - lo > tol * hi:
        pts = np.linspace(lo, hi, 17)[1:-1]
        ok = _admitted(s, pts)
        if ok.any():
            i = int(np.argmax(ok))
            hi = float(pts[i])
            lo = float(pts[i - 1]) if i > 0 else lo
        else:
            lo = float(pts[-1])
    return hi


def v_min_from_tau_star(v, tau_star, tau) -> tuple[np.ndarray, np.ndarray]:
    """(v_min(tau), bracket width) from a tau*(v) curve on an increasing speed grid.

    v_min is the smallest grid speed with tau*(v) <= tau (+inf if none); the true edge of
    the admissible set lies in (v_prev, v_min], so it errs by less than the returned width
    v_min - v_prev (0 at the first grid speed, which is then only an upper bound).
    """
    vv = np.atleast_1d(np.asarray(v, dtype=float))
    ts = np.atleast_1d(np.asarray(tau_star, dtype=float))
    tt = np.atleast_1d(np.asarray(tau, dtype=float))
    if vv.shape != ts.shape or vv.ndim != 1:
        raise ValueError(f"v and tau_star must be 1-D of equal length; got {vv.shape}, {ts.shape}")
    if np.any(np.diff(vv) <= 0):
        raise ValueError("v must be strictly increasing")
    ok = ts[None, :] <= tt[:, None]
    has = ok.any(axis=1)
    i = np.argmax(ok, axis=1)
    vmin = np.where(has, vv[i], np.inf)
    width = np.where(has & (i > 0), vv[i] - vv[np.maximum(i - 1, 0)], 0.0)
    return vmin, width


#: speeds of the default tau*(v) curve of v_min_incubation (v >= 0.275 is brittle-admissible,
#: tau* = 0, so the curve stops there)
V_MIN_GRID = np.round(np.arange(0.02, 0.2801, 0.005), 6)


def v_min_incubation(tau, *, v=None, exact: bool = False, tol: float = 1e-6) -> np.ndarray:
    """Smallest IT-admissible speed at each tau (units v_c; +inf if none on the speed grid).

    From the tau*(v) curve on the speed grid ``v`` (default 0.02..0.28 step 0.005): the
    smallest grid speed with tau* <= tau, which errs by less than one grid spacing (see
    ``v_min_from_tau_star``). ``exact=True`` bisects the bracket (v_prev, v_min] in v on
    exact samples (one profile solve per step) to ``tol``, assuming one edge inside it.
    """
    if not isinstance(exact, bool | np.bool_):
        raise ValueError(f"exact must be True or False; got {exact!r}")
    tt = np.atleast_1d(as_positive(tau, "tau"))
    vv = V_MIN_GRID if v is None else np.atleast_1d(as_speeds(v))
    if np.any(np.diff(vv) <= 0):
        raise ValueError("v must be strictly increasing (a speed grid, units of v_c)")
    if not (isinstance(tol, int | float) and 0.0 < tol < 0.1):
        raise ValueError(f"tol must be a speed tolerance in (0, 0.1) (units of v_c); got {tol!r}")
    tau_max = float(np.max(tt))
    curve = np.array([_tau_star_capped(float(x), tau_max) for x in vv])
    vmin, width = v_min_from_tau_star(vv, curve, tt)
    if exact:
        for j, t in enumerate(tt):
            if np.isfinite(vmin[j]) and width[j] > 0:
                lo, hi = vmin[j] - width[j], vmin[j]
                while hi - lo > tol:
                    mid = 0.5 * (lo + hi)
                    if _tau_star_capped(mid, t) <= t:
                        hi = mid
                    else:
                        lo = mid
                vmin[j] = hi
    return vmin if np.ndim(tau) else vmin[0]


def _tau_star_capped(v: float, tau_max: float) -> float:
    s = ahead_samples(v)
    return tau_star_from_samples(s, min(tau_max, tau_max_from_samples(s)))

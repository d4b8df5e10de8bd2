"""Incubation-time criterion on the steady profile (paper eq:itor0 -> eq:itchain).

A bond breaks when its elongation averaged over the last tau reaches u_s. In the steady state
the bond now at eta' > 0 has seen u over [eta', eta' + v tau] during the last tau, so the tip
bond breaks when

    Psi(v, tau) = (1/(v tau)) int_0^{v tau} w d eta = u_s/u0          (eq:itchain, eq:uous)

and the steady state is admissible iff Psi > 0 and every bond ahead has a smaller window mean:
m(eta') = (1/(v tau)) int_{eta'}^{eta'+v tau} w < Psi for all eta' > 0 (far field included).
Its simulator kernel (eq:itor0 in time: the ring buffer of the last tau per bond,
``IncubationKernel``; compiled in ``atlas.criteria._compiled.incubation``), its link functional
(x* = sup of the window mean of delta over v tau, far field included) and its time-domain link
functional (the window mean of x_j against u_h) live here.

Units: tau in 1/v_c, v in v_c, lengths in lattice spacings.
"""

from __future__ import annotations

import numpy as np

from atlas.core.validation import as_positive, as_speeds, check_window, squeeze_grid
from atlas.criteria.base import (
    Criterion,
    Evaluation,
    ExtraVariable,
    Parameter,
    grid_force,
    solved_max,
)
from atlas.criteria.kernels import U_S, KernelSpec, no_extra, past_samples, positive, steps_per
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
    "IncubationKernel",
    "IncubationState",
    "WindowLinks",
    "incubation_past",
]

#: coarse step (lattice spacings) of the screening of window means; maxima within
#: SCREEN_MARGIN of Psi are refined with the exact closed-form W
SCREEN_STEP = 1.0 / 64.0
SCREEN_MARGIN = 1e-3
#: screening stride (grid points) of the link window means: every screened local maximum within
#: the sampling bound (stride h)^2 max|m''|/8 of the best is refined by golden section on a
#: bracket of two screening steps (``atlas.links.strength.LinkHistory.window_sup``)
LINK_STRIDE = 2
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
    opening = incubation_opening(vv, tau, lattice=lattice)
    return squeeze_grid(
        grid_force(vv, force_ratio(vv, load, lattice=lattice), opening),
        vv,
        as_positive(tau, "tau"),
    )


def _check_windows(s, L: np.ndarray) -> float:
    """The longest window v tau the samples ``s`` hold (extent - WINDOW_MARGIN, lattice
    spacings); ValueError if a window of L is longer."""
    top = s.extent - WINDOW_MARGIN
    if np.any(L > top):
        raise ValueError(
            f"v*tau must stay <= {top:g} lattice spacings (samples to eta = {s.extent:g} minus "
            f"the far-field margin {WINDOW_MARGIN:g}); got tau = {L.max() / s.v:g} at "
            f"v = {s.v:g}"
        )
    return top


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
    top = _check_windows(s, L)
    stride = max(1, int(round(SCREEN_STEP / s.step)))
    # only eta' where w can still reach Psi matter: beyond the last eta with
    # sup_{eta >= eta'} w >= min Psi - margin the window means are below every Psi; that last
    # eta' is the last sample with w >= min Psi - margin itself (the samples are finite)
    reach = np.flatnonzero(s.w >= np.min(psi_vals) - SCREEN_MARGIN)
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
        # contiguous copies of strided samples (the error estimate's coarse levels): one
        # compiled version serves every call, the one the set-up warm-up compiles
        W, w = np.ascontiguousarray(s.W), np.ascontiguousarray(s.w)
        top = golden_window_means(W, w, float(s.step), a, b, L[rows], 40, float(g))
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

    def evaluate_ratio(self, samples, grid) -> np.ndarray:
        # Psi alone: neither the window-mean screening of the admissibility nor the extra
        # tau_star (a root search over it); the windows refused as incubation_from_samples
        # refuses them (those with Psi > 0)
        s, tt = as_samples(samples), np.atleast_1d(as_positive(grid["tau"], "tau"))
        p = psi_from_samples(s, tt)
        _check_windows(s, s.v * tt[p > 0])
        return p

    def evaluate_answer(self, samples, grid) -> Evaluation:
        # Psi and admissibility without the extra tau_star
        ratio, admissible = incubation_from_samples(samples, grid["tau"])
        return Evaluation(ratio=ratio, admissible=admissible)

    def required_ahead_extent(self, v_max, grid) -> float:
        # the windows [eta', eta' + v tau] must fit inside the stored samples
        return float(v_max * np.max(grid["tau"])) + self.AHEAD_MARGIN

    def link_demand(self, history, grid):
        """x* = sup over eta of |(1/(v tau)) int_eta^{eta + v tau} delta|, far field included."""
        L = history.v * np.atleast_1d(np.asarray(grid["tau"], dtype=float))
        return history.window_sup(L, stride=LINK_STRIDE)

    def kernel(self, tau=None, **params):
        no_extra(self.name, params, ("tau",))
        return IncubationKernel(tau)

    def numerics(self, data, profiles) -> dict:
        return {
            "n_nonpositive_psi": int(np.count_nonzero(~(data["Psi"] > 0))),
            # Psi is a window mean of w, so |error in Psi| <= sup |error in w| (plus the cubic
            # Hermite error of W between samples, ~1e-11 at step 1/128: atlas/steady/samples.py)
            # over the solved speeds (NaN where no steady state exists: a forbidden band)
            "Psi_error_estimate_max": solved_max(profiles["w_error_estimate"].values),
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


# ---- the simulator kernel ------------------------------------------------------------------
def incubation_past(past, n, u_init, dt, m):
    """(buf, S, g) of the ring buffer (``IncubationState``'s layout, newest row k = 0: row
    (-q) mod (m + 1) holds t = -q dt) filled with the past over [-tau, 0], tau = m dt;
    g = S - (s(0) + s(-tau))/2 - m u_s (eq:itor0 scaled by m)."""
    rows = past_samples(past, n, u_init, dt, m)
    R = m + 1
    buf = np.empty((R, n))
    for q in range(R):
        buf[(-q) % R] = rows[q]
    S = buf.sum(axis=0)
    g = S - 0.5 * (buf[0] + buf[1 % R]) - m * U_S
    return buf, S, g


def rest_window(u_init, m):
    """(buf, S, g) of a bond at rest at u_init forever (the default past)."""
    s_init = np.array(u_init, dtype=float)
    buf = np.tile(s_init, (m + 1, 1))
    S = (m + 1) * s_init
    return buf, S, S - s_init - m * U_S


class IncubationState:
    """Window mean of eq:itor0 over u_i, ring buffer, O(1) per bond-step.

    The window [t - tau, t] holds m + 1 grid samples (tau = m dt); the trapezoidal integral is
    dt (S - (u(t) + u(t - tau))/2), S the sum of the m + 1 samples, updated by adding the newest
    sample and dropping the oldest. S is re-summed every ``resum`` steps (round-off).

    The functional is scaled by m = tau/dt (saves array passes; same root):
    g = S - (u(t) + u(t - tau))/2 - m u_s = m [(1/tau) int u dtheta - u_s].
    """

    def __init__(self, n, u_init, dt, tau, resum=4096, past=None):
        m = steps_per(tau, dt)
        self.m, self.tau, self.dt = m, tau, dt
        self.rows = m + 1
        self.k = 0  # row of the newest sample
        self.resum, self.count = resum, 0
        self.c = m * U_S
        if past is None:
            self.buf, self.S, self.g = rest_window(u_init, m)
        else:  # the window over [-tau, 0] holds the given past
            self.buf, self.S, self.g = incubation_past(past, n, u_init, dt, m)
        self.S_new = self.S.copy()
        self.g_new = self.g.copy()

    def trial(self, u, v, lo, hi):
        out_row = self.buf[(self.k + 1) % self.rows, lo:hi]  # sample t_{n-m}, leaves the window
        end_row = self.buf[(self.k + 2) % self.rows, lo:hi]  # sample t_{n+1-m}
        sn = u[lo:hi]
        Sn = self.S_new[lo:hi]
        np.copyto(Sn, self.S[lo:hi])
        Sn -= out_row
        Sn += sn
        gn = self.g_new[lo:hi]
        np.add(sn, end_row, out=gn)
        gn *= -0.5
        gn += Sn
        gn -= self.c
        return gn

    def start(self, idx, u0, v0, dt):
        # derivative of the window sum: (u(t) - u(t - tau))/dt per unit time, times dt
        s_old = self.buf[(self.k + 1) % self.rows, idx]
        return self.g[idx], u0[idx] - s_old

    def end_deriv(self, idx, u, v, dt):
        return u[idx] - self.buf[(self.k + 2) % self.rows, idx]

    def commit(self, u, v, lo, hi):
        k1 = (self.k + 1) % self.rows
        self.buf[k1, lo:hi] = u[lo:hi]
        self.S, self.S_new = self.S_new, self.S
        self.g, self.g_new = self.g_new, self.g
        self.k = k1
        self.count += 1
        if self.count % self.resum == 0:
            np.sum(self.buf[:, lo:hi], axis=0, out=self.S[lo:hi])

    def on_failure(self, i, t, history):
        pass


class WindowLinks:
    """The incubation-time criterion on the horizontal links in time: |(1/tau) int x_j| over
    the last tau (trapezoid rule on the step grid, tau = m dt) against u_h = rho u_s."""

    RESUM = 4096

    def __init__(self, rho, x_init, dt, tau, past_x=None):
        self.level = float(rho)
        m = steps_per(tau, dt)
        self.m, self.steps = m, 0
        if past_x is None:
            rows = np.tile(x_init, (m + 1, 1))
        else:  # rows[k] at t = (k - m) dt, k = 0..m (the last is t = 0)
            rows = np.array([past_x((k - m) * dt) for k in range(m + 1)])
            rows[-1] = x_init
        self.buf = rows  # ring buffer; self.k = row of the newest sample
        self.k = m
        self.S = rows.sum(axis=0)
        self.value = self._window(self.S, rows[self.k], rows[(self.k + 1) % (m + 1)])

    def _window(self, S, newest, oldest):
        return np.abs(S - 0.5 * (newest + oldest)) / self.m

    def update(self, x):
        rows = self.m + 1
        k1 = (self.k + 1) % rows  # the oldest row: replaced by the newest sample
        self.S += x - self.buf[k1]
        self.buf[k1] = x
        self.k = k1
        self.steps += 1
        if self.steps % self.RESUM == 0:  # re-sum against round-off
            self.S = self.buf.sum(axis=0)
        return self._window(self.S, x, self.buf[(k1 + 1) % rows])


class IncubationKernel(KernelSpec):
    """The simulator kernel of the incubation-time criterion: the ring buffer (module
    docstring); tau in 1/v_c, a multiple of the step (``step_multiple``)."""

    name = "incubation"
    state_class = IncubationState

    def __init__(self, tau):
        self.params = {"tau": positive("tau", tau)}

    @property
    def step_multiple(self):
        return self.params["tau"]

    @property
    def memory(self):
        return self.params["tau"]

    def build(self, n, u_init, dt, past=None):
        return self.state_class(n, u_init, dt, self.params["tau"], past=past)

    def window(self, n, u_init, dt, past=None):
        """(buf, S, g, m) of the ring buffer at t = 0 (the compiled state's arrays)."""
        m = steps_per(self.params["tau"], dt)
        if past is None:
            return (*rest_window(u_init, m), m)
        return (*incubation_past(past, n, u_init, dt, m), m)

    def compiled_state(self, n, u_init, dt, past=None):
        from atlas.criteria._compiled import incubation  # lazy on purpose: numba

        return incubation.state(*self.window(n, u_init, dt, past))

    def link_functional(self, rho, x_init, dt, past_x=None):
        return WindowLinks(rho, x_init, dt, self.params["tau"], past_x)

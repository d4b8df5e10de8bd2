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

from ..loads import force_ratio
from ..parameters import as_positive, as_samples, as_speeds, check_window, squeeze_grid
from ..samples import AheadSamples, ahead_samples
from ..wiener_hopf import steady_state
from .base import Criterion, Evaluation, Parameter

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


def psi_from_samples(s: AheadSamples, tau) -> np.ndarray:
    """Psi for one speed from profile samples: W(v tau)/(v tau) with W by cubic Hermite."""
    s, tau = as_samples(s), as_positive(tau, "tau")
    L = s.v * np.atleast_1d(np.asarray(tau, dtype=float))
    return s.W_at(L) / L


def psi(v, tau) -> np.ndarray:
    """Psi(v, tau) = u_s/u0 (paper eq:itchain), dimensionless; shape (len(v), len(tau)).

    Exact up to the profile's accuracy: W = int_0 w is a closed form plus a spectrally
    integrated remainder (no storage grid is involved). Psi -> 1 as tau -> 0 (brittle limit).

    Examples
    --------
    >>> round(float(psi(0.5, 1e-6)), 6)
    1.0
    """
    vv = as_speeds(v)
    tt = as_positive(tau, "tau")
    check_window(vv, tt)
    tt1 = np.atleast_1d(tt)
    rows = []
    for x in np.atleast_1d(vv):
        st = steady_state(float(x))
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


def incubation_opening(v, tau) -> np.ndarray:
    """u0/u_s = 1/Psi (eq:uous); +inf where Psi <= 0 (the criterion is never met there)."""
    p = psi(v, tau)
    with np.errstate(divide="ignore"):
        return np.where(p > 0, 1.0 / np.where(p > 0, p, 1.0), np.inf)


def incubation_force(v, tau, load: str = "remote_point_force") -> np.ndarray:
    """F/(k u_s) = Phi(v)/Psi(v, tau) (eq:itforce) for the named load case; inf where Psi <= 0."""
    vv = as_speeds(v)
    phi = np.atleast_1d(force_ratio(vv, load))[:, None]
    out = phi * np.atleast_1d(incubation_opening(vv, tau)).reshape(phi.shape[0], -1)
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
    top = s.extent - 10.0
    if np.any(L > top):
        raise ValueError(f"v*tau must stay below {top} lattice spacings; got {L.max()}")
    stride = max(1, int(round(SCREEN_STEP / s.step)))
    # only eta' where w can still reach Psi matter: beyond the last eta with
    # sup_{eta >= eta'} w >= min Psi - margin the window means are below every Psi
    run_sup = np.maximum.accumulate(s.w[::-1])[::-1]
    reach = np.flatnonzero(run_sup >= np.min(psi_vals) - SCREEN_MARGIN)
    nx = int(min(top / s.step, (reach[-1] + 2) if reach.size else 3))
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
        Lr = L[rows]

        def mean(e):
            return (s.W_at(e + Lr) - s.W_at(e)) / Lr

        g = 0.5 * (np.sqrt(5.0) - 1.0)
        c, d = b - g * (b - a), a + g * (b - a)
        fc, fd = mean(c), mean(d)
        for _ in range(40):  # the bracket shrinks to 2^-5 * 0.618^40 ~ 1e-10
            left = fc > fd
            b = np.where(left, d, b)
            a = np.where(left, a, c)
            c, d = b - g * (b - a), a + g * (b - a)
            fc, fd = mean(c), mean(d)
        best[rows] = np.maximum(best[rows], np.maximum(fc, fd))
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


def incubation_table(v, tau) -> tuple[np.ndarray, np.ndarray]:
    """(Psi, admissible) on the grid (len(v), len(tau)) in one pass over the speeds."""
    vv = as_speeds(v)
    tt = np.atleast_1d(as_positive(tau, "tau"))
    check_window(vv, tt)
    P, A = zip(*(incubation_from_samples(ahead_samples(float(x)), tt)
                 for x in np.atleast_1d(vv)), strict=True)
    return np.array(P), np.array(A, dtype=bool)


def incubation_admissible(v, tau) -> np.ndarray:
    """IT admissibility mask (bool, shape (len(v), len(tau))): Psi > 0 and m(eta') < Psi."""
    vv = as_speeds(v)
    tt = as_positive(tau, "tau")
    return squeeze_grid(incubation_table(vv, tt)[1], vv, tt)


def tau_star(v, *, tau_max: float = 10.0, tol: float = 1e-6) -> np.ndarray:
    """Smallest tau (units of 1/v_c) that admits speed v; +inf if none up to tau_max.

    Admissibility grows with tau (tests check monotonicity on the grid), so the boundary is
    located by bisection on the admissibility indicator after a scan of 0.05 steps.
    """
    vv = as_speeds(v)
    out = []
    grid = np.arange(0.05, tau_max + 1e-12, 0.05)
    for x in np.atleast_1d(vv):
        s = ahead_samples(float(x))

        def adm(t, s=s):
            return bool(incubation_from_samples(s, np.array([t]))[1][0])

        if adm(1e-4):
            out.append(0.0)
            continue
        hits = [t for t in grid if adm(t)]
        if not hits:
            out.append(np.inf)
            continue
        hi = hits[0]
        lo = max(hi - 0.05, 1e-4)
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if adm(mid) else (mid, hi)
        out.append(hi)
    out = np.array(out)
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
        ),
    )
    brittle_limit = {"tau": 0.0}
    ratio_may_be_nonpositive = True

    def evaluate(self, samples, grid) -> Evaluation:
        ratio, admissible = incubation_from_samples(samples, grid["tau"])
        return Evaluation(ratio=ratio, admissible=admissible)


INCUBATION = IncubationTime()

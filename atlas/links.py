"""The horizontal links: do the links between neighbouring masses survive the steady state?

Give each link (mass i to mass i + 1) a criterion of the same kind as the bonds (same tau or
D), with static strength u_h = rho u_s, failing symmetrically in +-(u_{i+1} - u_i). In the
steady state u_i(t) = u0 w(eta), eta = i - v t, so every link lives through the same elongation
history (in units of u0)

    delta(eta) = w(eta + 1) - w(eta),      eta from +inf (far ahead) to -inf (far behind),

including the far field: behind the tip the detached chain carries the tension u ~ C - B eta
(delta -> -B) plus the radiated waves, ahead only the waves (below v ~ 0.244). A wave
A cos(k eta + phi) of w gives a wave of delta of amplitude 2 A |sin(k/2)|.

Every criterion is homogeneous in its strength, so the smallest link strength at which no link
meets its criterion, x* = u_h*/u0 ("link demand"), depends only on delta and the parameters,
and the smallest admissible rho is

    rho* = x* / (u_s/u0) = x* / ratio            (ratio = 1, Psi or Lambda; +inf if ratio <= 0)

with, per criterion (``link_demand``):

- brittle: x* = sup_eta |delta|;
- incubation time (eq:itor0 on a link): x* = sup_eta |(1/(v tau)) int_eta^{eta + v tau} delta|;
- Tuler-Butcher (eq:TBcrit0 on a link): the total damage (1/v) int (|delta|/x - 1)_+^2 d eta
  equals D at x = x*; if the far field's sup of |delta| is larger, the damage diverges for every
  smaller x, so x* >= far-field sup (the far field decides).

In all three the far field behind alone needs x* >= B (the detached chain's tension): since
B/u0 = sqrt[(G/G0)/(1 - v^2)] > 1.07, links with rho = 1 always fail for brittle and TB
admissible states (ratio <= 1).

Units: eta in lattice spacings, delta and x* in units of u0, rho in units of u_s.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .criteria.base import Criterion, LinkCriterionNotImplemented

__all__ = [
    "LinkCriterionNotImplemented",
    "LinkHistory",
    "add_link_strength_needed",
    "history_from_rows",
    "link_demand",
    "link_history",
    "link_strength_needed",
    "link_strength_needed_from_rows",
    "LINK_DEMANDS",
]

#: length (lattice spacings) of the end stretches on which the far-field fit measures the
#: remainder |delta - far field| (capped at a third of each side of the grid)
TAIL = 10.0


@dataclass(frozen=True, eq=False)
class LinkHistory:
    """delta(eta) = w(eta + 1) - w(eta) on a uniform grid, and its far field on either side.

    ``delta`` is sampled at eta = eta0 + i step; beyond the grid it is the far field: behind,
    -B plus waves of amplitudes ``behind_amp`` (wavenumbers ``behind_k``), ahead waves
    ``ahead_amp``; ``remainder_behind/ahead`` bound |delta - far field| beyond the grid ends.
    All in units of u0, eta in lattice spacings.
    """

    v: float
    eta0: float
    step: float
    delta: np.ndarray
    B: float
    behind_k: np.ndarray
    behind_amp: np.ndarray
    ahead_k: np.ndarray
    ahead_amp: np.ndarray
    remainder_behind: float
    remainder_ahead: float

    @property
    def eta(self) -> np.ndarray:
        return self.eta0 + np.arange(self.delta.size) * self.step

    @property
    def end(self) -> float:
        return self.eta0 + (self.delta.size - 1) * self.step

    @cached_property
    def spline(self):
        """Cubic spline of delta, one not-a-knot piece per unit cell [n, n + 1]: w has
        derivative jumps at the integers (eq:orig propagates the tip's), so a single spline
        across them would lose two orders there; inside each cell the error is O(step^4)."""
        from scipy.interpolate import CubicSpline, PPoly

        eta, d = self.eta, self.delta
        per = 1.0 / self.step
        aligned = abs(per - round(per)) < 1e-9 and abs(self.eta0 - round(self.eta0)) < 1e-9
        if not aligned or round(per) < 4:
            return CubicSpline(eta, d)
        m = int(round(per))
        xs, cs = [], []
        for a in range(0, d.size - 1, m):
            b = min(a + m, d.size - 1)
            if b - a < 3:  # a short last cell: merge with the previous piece
                b = d.size - 1
            sp = CubicSpline(eta[a : b + 1], d[a : b + 1])
            xs.append(sp.x[:-1])
            cs.append(sp.c)
            if b == d.size - 1:
                break
        return PPoly(np.concatenate(cs, axis=1), np.concatenate([*xs, [eta[-1]]]))

    @cached_property
    def antiderivative(self):
        return self.spline.antiderivative()

    # ---- far field --------------------------------------------------------------------
    def far_sup(self, length=0.0) -> np.ndarray:
        """sup of |window mean of delta over length L| in the far field (L = 0: of |delta|).

        Behind: |-B + sum of waves| has sup B + sum of the (window-averaged) amplitudes, each
        wave averaging to at most amp |sinc(kL/2)| (quasi-periodic sum: the phases line up
        arbitrarily closely); ahead the waves alone. Remainders added.
        """
        L = np.atleast_1d(np.asarray(length, dtype=float))

        def waves(k, amp):
            if k.size == 0:
                return np.zeros(L.shape)
            return np.abs(np.sinc(0.5 * np.outer(L, k) / np.pi)) @ amp

        behind = abs(self.B) + waves(self.behind_k, self.behind_amp) + self.remainder_behind
        ahead = waves(self.ahead_k, self.ahead_amp) + self.remainder_ahead
        return np.maximum(behind, ahead)

    # ---- near field -----------------------------------------------------------------------
    def sup_abs(self) -> float:
        """sup |delta| over the grid (spline extrema; O(step^4))."""
        sp = self.spline
        roots = sp.derivative().roots(extrapolate=False)
        roots = roots[np.isfinite(roots)]
        x = np.concatenate([self.eta, roots])
        return float(np.max(np.abs(sp(x))))

    def window_sup(self, length) -> np.ndarray:
        """sup over eta of |(1/L) int_eta^{eta+L} delta| for windows inside the grid, per L.

        Screened on the grid points; every local maximum within the sampling bound of the best
        is refined by golden section on the spline (bracket of two grid steps shrunk 40 times
        by 0.618: below 1e-9 of a spacing).
        """
        L = np.atleast_1d(np.asarray(length, dtype=float))
        if np.any(L <= 0) or np.any(L > self.end - self.eta0 - 1.0):
            raise ValueError(
                f"window length v*tau must be in (0, {self.end - self.eta0 - 1.0:g}] lattice "
                f"spacings for this history; got {L.min():g}..{L.max():g}"
            )
        I = self.antiderivative
        x = self.eta
        Ix = I(x)

        def mean(e, LL):
            return (I(e + LL) - I(e)) / LL

        # every local maximum whose samples could hide a larger value between them is refined:
        # |m| exceeds its samples by at most step^2 max|m''|/8, and m'' is a window mean of
        # delta'', so |m''| <= max|delta''|
        margin = 0.125 * self.step**2 * float(np.max(np.abs(self.spline(x, 2)))) + 1e-14
        best = np.empty(L.size)
        rows, args = [], []
        for j, LL in enumerate(L):  # one row per window length: memory stays O(grid)
            n = int(np.searchsorted(x, self.end - LL, side="right"))
            m = np.abs((I(x[:n] + LL) - Ix[:n]) / LL)
            best[j] = m.max()
            peaks = np.flatnonzero((m[1:-1] >= m[:-2]) & (m[1:-1] >= m[2:])) + 1
            peaks = peaks[m[peaks] >= best[j] - margin]
            if peaks.size == 0:
                peaks = np.array([int(np.argmax(m))])
            rows.append(np.full(peaks.size, j))
            args.append(x[peaks])
        row = np.concatenate(rows)
        arg = np.concatenate(args)
        LK = L[row]
        a = np.maximum(arg - self.step, self.eta0)
        b = np.minimum(arg + self.step, self.end - LK)
        g = 0.5 * (np.sqrt(5.0) - 1.0)
        c, d = b - g * (b - a), a + g * (b - a)
        fc, fd = np.abs(mean(c, LK)), np.abs(mean(d, LK))
        for _ in range(40):
            left = fc > fd
            b = np.where(left, d, b)
            a = np.where(left, a, c)
            c, d = b - g * (b - a), a + g * (b - a)
            fc, fd = np.abs(mean(c, LK)), np.abs(mean(d, LK))
        refined = np.full(L.size, -np.inf)
        np.maximum.at(refined, row, np.maximum(fc, fd))
        fc = fd = refined
        return np.maximum(best, np.maximum(fc, fd))

    def damage_root(self, D) -> np.ndarray:
        """x* with (1/v) int (|delta|/x - 1)_+^2 d eta = D (Tuler-Butcher on a link), per D.

        The near-field integral is the trapezoid rule on the spline resampled at step/8; where
        the far field's sup exceeds the root (or the damage at the far-field sup is already
        below D) x* is that sup: for any smaller x the far field accumulates damage forever.
        """
        DD = np.atleast_1d(np.asarray(D, dtype=float))
        fine = np.linspace(self.eta0, self.end, 8 * (self.delta.size - 1) + 1)
        h = fine[1] - fine[0]
        a = np.abs(self.spline(fine))
        wt = np.full(a.size, h)
        wt[0] = wt[-1] = 0.5 * h
        order = np.argsort(-a, kind="stable")
        a, wt = a[order], wt[order]
        c = np.concatenate([[0.0], np.cumsum(wt)])
        s1 = np.concatenate([[0.0], np.cumsum(wt * a)])
        s2 = np.concatenate([[0.0], np.cumsum(wt * a * a)])

        def F(x):  # int (|delta| - x)_+^2 on the grid
            k = np.searchsorted(-a, -x, side="left")
            return np.maximum(s2[k] - 2 * x * s1[k] + x * x * c[k], 0.0)

        far = float(self.far_sup(0.0)[0])
        top = max(float(a[0]), far)
        vD = self.v * DD
        lo = np.full(DD.size, far)
        hi = np.full(DD.size, top)
        above = F(lo) / vD - lo * lo > 0  # the root lies above the far-field sup
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            g = F(mid) / vD - mid * mid
            lo = np.where(g > 0, mid, lo)
            hi = np.where(g > 0, hi, mid)
        return np.where(above, 0.5 * (lo + hi), far)


# ---- building histories ----------------------------------------------------------------
def _tail_remainder(eta, delta, const, k) -> float:
    """max |delta - (const + waves)| on a tail, the waves' phases fitted by least squares."""
    cols = [np.ones_like(eta)]
    for kk in k:
        cols += [np.cos(kk * eta), np.sin(kk * eta)]
    A = np.stack(cols, axis=1)
    rhs = delta - const
    coef, *_ = np.linalg.lstsq(A[:, 1:], rhs, rcond=None) if k.size else (np.zeros(0),)
    resid = rhs - (A[:, 1:] @ coef if k.size else 0.0)
    return float(np.max(np.abs(resid)))


def history_from_rows(v, eta, w, B, wave_k_ahead, wave_amp_ahead, wave_k_behind,
                      wave_amp_behind) -> LinkHistory:
    """LinkHistory of one speed from the profiles cube's rows (w on its uniform eta grid,
    far_field_slope B, wave numbers and amplitudes ahead and behind; zero padding dropped).

    delta = w(eta + 1) - w(eta) needs 1/step to be an integer (1/32 by default). The far-field
    remainders are measured on the end stretches (TAIL spacings) after fitting the waves'
    phases, so they bound what the grid leaves out.
    """
    eta = np.asarray(eta, dtype=float)
    w = np.asarray(w, dtype=float)
    step = float(eta[1] - eta[0])
    shift = 1.0 / step
    if abs(shift - round(shift)) > 1e-9 or not np.allclose(np.diff(eta), step, rtol=1e-9):
        raise ValueError(f"eta grid must be uniform with 1/step an integer; got step {step:g}")
    s = int(round(shift))
    if eta.size < 3 * s:
        raise ValueError(f"eta grid must span at least 3 lattice spacings; got {eta[-1] - eta[0]}")
    delta = w[s:] - w[:-s]
    e = eta[: delta.size]

    def waves(k, amp):
        k, amp = np.asarray(k, dtype=float), np.asarray(amp, dtype=float)
        real = amp > 0
        return k[real], 2.0 * amp[real] * np.abs(np.sin(0.5 * k[real]))

    kb, ab = waves(wave_k_behind, wave_amp_behind)
    ka, aa = waves(wave_k_ahead, wave_amp_ahead)
    tb = min(TAIL, max(-e[0], 1.0) / 3.0)
    ta = min(TAIL, max(e[-1], 1.0) / 3.0)
    back = e <= e[0] + tb
    front = e >= e[-1] - ta
    return LinkHistory(
        v=float(v),
        eta0=float(e[0]),
        step=step,
        delta=delta,
        B=float(B),
        behind_k=kb,
        behind_amp=ab,
        ahead_k=ka,
        ahead_amp=aa,
        remainder_behind=_tail_remainder(e[back], delta[back], -float(B), kb),
        remainder_ahead=_tail_remainder(e[front], delta[front], 0.0, ka),
    )


def link_history(v: float, *, step: float = 1.0 / 64.0, behind: float = 40.0,
                 ahead: float = 60.0) -> LinkHistory:
    """LinkHistory from the Wiener-Hopf solution at speed v (w on [-behind, ahead + 1])."""
    from .parameters import as_speeds
    from .wiener_hopf import steady_state

    vv = float(as_speeds(v))
    st = steady_state(vv)
    eta = np.arange(-behind, ahead + 1.0 + 0.5 * step, step)
    wb = [p for p in st.waves if p.side > 0]
    wa = [p for p in st.waves if p.side < 0]
    return history_from_rows(
        vv, eta, st.w(eta), st.B,
        [p.p for p in wa], [2 * abs(p.residue) for p in wa],
        [p.p for p in wb], [2 * abs(p.residue) for p in wb],
    )


# ---- the per-criterion functionals (the lead folds these into the criterion classes) ------
def _brittle(history: LinkHistory, grid) -> np.ndarray:
    return np.float64(max(history.sup_abs(), float(history.far_sup(0.0)[0])))


def _incubation(history: LinkHistory, grid) -> np.ndarray:
    L = history.v * np.atleast_1d(np.asarray(grid["tau"], dtype=float))
    return np.maximum(history.window_sup(L), history.far_sup(L))


def _tuler_butcher(history: LinkHistory, grid) -> np.ndarray:
    return history.damage_root(grid["D"])


#: criterion name -> link demand x* = u_h*/u0 (history, grid) -> array of the grid's shape
LINK_DEMANDS = {"brittle": _brittle, "incubation": _incubation, "tuler_butcher": _tuler_butcher}


def link_demand(criterion, history: LinkHistory, grid) -> np.ndarray:
    """x* = u_h*/u0: the smallest link strength (units of u0) no link reaches, on the grid.

    Uses the criterion's own ``link_demand`` if it overrides the base method, else the
    built-in table; otherwise raises ``LinkCriterionNotImplemented``.
    """
    from .criteria import get_criterion

    crit = get_criterion(criterion)
    g = crit.validate_grid(grid) if crit.parameters else {}
    if type(crit).link_demand is not Criterion.link_demand:
        return np.asarray(crit.link_demand(history, g), dtype=float)
    if crit.name in LINK_DEMANDS:
        return np.asarray(LINK_DEMANDS[crit.name](history, g), dtype=float)
    return crit.link_demand(history, g)  # raises LinkCriterionNotImplemented


def rho_from_demand(demand, ratio) -> np.ndarray:
    """rho* = x*/ratio (units of u_s); +inf where ratio <= 0 (no finite u0 breaks the tip)."""
    r = np.asarray(ratio, dtype=float)
    d = np.asarray(demand, dtype=float)
    ok = r > 0
    return np.where(ok, d / np.where(ok, r, 1.0), np.inf)


def link_strength_needed(v: float, criterion="brittle", **params) -> np.ndarray:
    """rho*(v, params): smallest u_h/u_s at which the steady state is link-admissible.

    Solves the steady state at v (``link_history``), the criterion's ratio from the samples
    ahead, and returns rho* on the parameter grid (a float for brittle).

    >>> round(float(link_strength_needed(0.5)), 4)
    1.5585
    """
    from .criteria import get_criterion
    from .parameters import as_speed
    from .samples import ahead_samples

    x = as_speed(v)  # one speed (a ValueError naming v otherwise)
    crit = get_criterion(criterion)
    grid = crit.validate_grid(params) if crit.parameters else {}
    ratio = crit.evaluate(ahead_samples(x), grid).ratio
    return rho_from_demand(link_demand(crit, link_history(x), grid), ratio)


def link_strength_needed_from_rows(criterion, grid, ratio, v, eta, w, B, wave_k_ahead,
                                   wave_amp_ahead, wave_k_behind, wave_amp_behind) -> np.ndarray:
    """rho* for one speed from the profiles cube's rows and the criterion's ratio there.

    What a criterion stage calls per speed to add ``link_strength_needed`` (v, params): shape
    of ``ratio`` (the outer parameter grid). Raises LinkCriterionNotImplemented for criteria
    without a link functional (the stage then leaves the variable out).
    """
    hist = history_from_rows(v, eta, w, B, wave_k_ahead, wave_amp_ahead, wave_k_behind,
                             wave_amp_behind)
    return rho_from_demand(link_demand(criterion, hist, grid), ratio)


LINK_VARIABLE = "link_strength_needed"
LINK_ATTRS = {
    "long_name": "horizontal link strength needed rho* = u_h/u_s",
    "units": "1",
    "description": "smallest rho = u_h/u_s at which no horizontal link (mass i to i+1, same "
    "criterion and parameters as the bonds, failing in +-(u_{i+1} - u_i)) meets its criterion "
    "anywhere in the steady state, far field behind (tension B) and radiated waves included; "
    "inf where the ratio u_s/u0 <= 0 (atlas.links)",
}


def add_link_strength_needed(cube, profiles, criterion):
    """A copy of a criterion cube with ``link_strength_needed`` (v, params) added.

    ``cube``: the criterion's dataset (ratio variable ``criterion.ratio_name`` on (v, params));
    ``profiles``: the profiles cube on the same speeds. A demonstration of what the generic
    criterion stage does per speed (``link_strength_needed_from_rows``).
    """
    from .criteria import get_criterion

    crit = get_criterion(criterion)
    names = crit.parameter_names
    v = cube["v"].values
    if not np.allclose(profiles["v"].values, v, rtol=0, atol=1e-12):
        raise ValueError("profiles cube and criterion cube have different speed grids")
    grid = {n: cube[n].values for n in names}
    ratio = cube[crit.ratio_name].transpose("v", *names).values if names else np.ones(v.size)
    eta = profiles["eta"].values
    out = np.empty(ratio.shape)
    for i in range(v.size):
        p = profiles.isel(v=i)
        out[i] = link_strength_needed_from_rows(
            crit, grid, ratio[i], v[i], eta, p["w"].values, float(p["far_field_slope"]),
            p["wave_number_ahead"].values, p["wave_amplitude_ahead"].values,
            p["wave_number_behind"].values, p["wave_amplitude_behind"].values,
        )
    ds = cube.copy()
    ds[LINK_VARIABLE] = (("v", *names), out, dict(LINK_ATTRS))
    return ds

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

Each criterion defines its x* (``Criterion.link_demand(history, grid)``) from the history's
numerics here (``LinkHistory``: ``sup_abs``, ``far_sup``, ``window_sup``, ``damage_root``,
``smoothed``), e.g.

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

from atlas.core.validation import as_speed, as_speeds
from atlas.criteria import get_criterion
from atlas.criteria.base import Criterion, LinkCriterionNotImplemented
from atlas.links.kernels import curvature_window, window_sup_rows
from atlas.solver.wiener_hopf import steady_state
from atlas.steady.samples import ahead_samples

__all__ = [
    "LinkCriterionNotImplemented",
    "LinkHistory",
    "add_link_strength_needed",
    "history_from_rows",
    "link_demand",
    "link_history",
    "link_strength_needed",
    "link_strength_needed_from_rows",
    "link_strength_rows",
]

#: length (lattice spacings) of the end stretches on which the far-field fit measures the
#: remainder |delta - far field| (capped at a third of each side of the grid)
TAIL = 10.0
#: golden-section steps of the refinement of window maxima: the bracket of two grid steps
#: shrinks to 2 step 0.618^24 = 6e-7 step, so a maximum's value errs by <= max|m''| (that)^2/8
#: ~ 1e-15 (a slow reference refining 40 times, tests/links/oracle.py, cannot show more)
GOLDEN_STEPS = 24


@dataclass(frozen=True, eq=False)
class LinkHistory:
    """delta(eta) = w(eta + 1) - w(eta) on a uniform grid, and its far field on either side.

    ``delta`` is sampled at eta = eta0 + i step; beyond the grid it is the far field: behind,
    -B plus waves of amplitudes ``behind_amp`` (wavenumbers ``behind_k``), ahead waves
    ``ahead_amp``; ``remainder_behind/ahead`` bound |delta - far field| beyond the grid ends.
    All in units of u0, eta in lattice spacings. The methods are the numerics every
    criterion's ``link_demand`` composes (vectorised over window lengths and damage levels).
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
    #: the piecewise polynomial of delta when it is not the per-cell spline of the samples
    #: (a smoothed history's exact pieces, ``smoothed``), and its curvature bound
    given_pieces: object = None
    given_curvature: float | None = None

    @property
    def eta(self) -> np.ndarray:
        return self.eta0 + np.arange(self.delta.size) * self.step

    @property
    def end(self) -> float:
        return self.eta0 + (self.delta.size - 1) * self.step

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

    @cached_property
    def pieces(self) -> _Pieces:
        """delta's per-cell not-a-knot cubic spline, one piece per grid interval: w has
        derivative jumps at the integers (eq:orig propagates the tip's), so a single spline
        across them would lose two orders there; inside each cell the error is O(step^4)."""
        return _delta_pieces(self) if self.given_pieces is None else self.given_pieces

    @cached_property
    def curvature(self) -> float:
        """A bound of |delta''| at the grid points (the window screens' sampling margin)."""
        if self.given_curvature is not None:
            return self.given_curvature
        return _second_derivative_max(self.pieces)

    # ---- near field -----------------------------------------------------------------------
    def sup_abs(self) -> float:
        """sup |delta| over the grid: samples and the extrema inside each piece."""
        return _sup_abs_fast(self.pieces)

    def window_sup(self, length, *, stride: int = 1, golden_steps: int = GOLDEN_STEPS):
        """sup over eta of |(1/L) int_eta^{eta+L} delta| over the whole line (far field
        included), per window length L: screened every ``stride`` grid points, the local
        maxima within the sampling bound of the best refined by ``golden_steps`` steps of
        golden section (``_window_sup_fast``)."""
        L = np.atleast_1d(np.asarray(length, dtype=float))
        _check_window(self, L)
        far = self.far_sup(L)
        inner = _window_sup_fast(
            self.pieces.integral(),
            L,
            self.curvature,
            far,
            stride=stride,
            golden_steps=golden_steps,
        )
        return np.maximum(inner, far)

    def damage_root(self, D, p=None) -> np.ndarray:
        """x* with (1/v) int (|delta|/x - 1)_+^p d eta = D (Tuler-Butcher on a link): per D for
        p = None (the exponent 2, by cumulative sums), per (D, p) for an array of exponents.

        The near-field integral is the trapezoid rule on the pieces resampled at step/8; where
        the far field's sup exceeds the root (or the damage at the far-field sup is already
        below D) x* is that sup: for any smaller x the far field accumulates damage forever.
        """
        if p is None:
            return _tb_fast(self, self.pieces, D)
        return _gtb_fast(self, self.pieces, D, p)

    def smoothed(self, d: float) -> LinkHistory:
        """The history of delta_d(eta) = (1/d) int_0^d delta(eta + s) ds (a structural length
        d ahead of the link) on the grid points whose window fits, its far field the waves
        averaged (amplitude |sinc(k d/2)|). d a multiple of the step: the exact shifted
        difference of delta's antiderivative pieces; otherwise its values at the grid points
        and their per-cell spline."""
        F = self.pieces.integral()
        if abs(d / self.step - round(d / self.step)) <= 1e-9:
            smooth = F.shift_difference(float(d))
            return _smoothed_far(self, float(d), smooth.value, smooth, _second_of(smooth))
        x = self.eta
        n = int(np.searchsorted(x, self.end - d, side="right"))
        values = (F.at(x[:n] + d) - F.at(x[:n])) / d
        return _smoothed_far(self, float(d), values)


def _bisect_root(excess, lo, hi, steps: int = 60):
    """The root of a damage balance by vectorised bisection: ``excess(x) > 0`` means the root
    lies above x; 60 halvings of [lo, hi] (per entry). Returns the last bracket's midpoint."""
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        g = excess(mid)
        lo = np.where(g > 0, mid, lo)
        hi = np.where(g > 0, hi, mid)
    return 0.5 * (lo + hi)


def _squared_excess(a, wt):
    """F(x) = int (|delta| - x)_+^2 on a resampling sorted descending (values a, trapezoid
    weights wt), in O(log n) per x from cumulative sums."""
    c = np.concatenate([[0.0], np.cumsum(wt)])
    s1 = np.concatenate([[0.0], np.cumsum(wt * a)])
    s2 = np.concatenate([[0.0], np.cumsum(wt * a * a)])

    def F(x):
        k = np.searchsorted(-a, -x, side="left")
        return np.maximum(s2[k] - 2 * x * s1[k] + x * x * c[k], 0.0)

    return F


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


def history_from_rows(
    v, eta, w, B, wave_k_ahead, wave_amp_ahead, wave_k_behind, wave_amp_behind
) -> LinkHistory:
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
        raise ValueError(
            f"eta grid (grid.eta) must be uniform with 1/step an integer for the "
            f"horizontal links; got step {step:g}"
        )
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


def link_history(
    v: float, *, step: float = 1.0 / 64.0, behind: float = 40.0, ahead: float = 60.0
) -> LinkHistory:
    """LinkHistory from the Wiener-Hopf solution at speed v (w on [-behind, ahead + 1])."""

    vv = float(as_speeds(v))
    st = steady_state(vv)
    eta = np.arange(-behind, ahead + 1.0 + 0.5 * step, step)
    wb = [p for p in st.waves if p.side > 0]
    wa = [p for p in st.waves if p.side < 0]
    return history_from_rows(
        vv,
        eta,
        st.w(eta),
        st.B,
        [p.p for p in wa],
        [2 * abs(p.residue) for p in wa],
        [p.p for p in wb],
        [2 * abs(p.residue) for p in wb],
    )


def link_demand(criterion, history: LinkHistory, grid) -> np.ndarray:
    """x* = u_h*/u0: the smallest link strength (units of u0) no link reaches, on the grid:
    the criterion's ``link_demand`` (``LinkCriterionNotImplemented`` if it has none)."""

    crit = get_criterion(criterion)
    g = crit.validate_grid(grid) if crit.parameters else {}
    return np.asarray(crit.link_demand(history, g), dtype=float)


def rho_from_demand(demand, ratio) -> np.ndarray:
    """rho* = x*/ratio (units of u_s); +inf where ratio <= 0 (no finite u0 breaks the tip),
    NaN where the ratio is NaN (no steady state: a TB root that does not exist)."""
    r = np.asarray(ratio, dtype=float)
    d = np.asarray(demand, dtype=float)
    ok = r > 0
    return np.where(np.isnan(r), np.nan, np.where(ok, d / np.where(ok, r, 1.0), np.inf))


def link_strength_needed(v: float, criterion="brittle", **params) -> np.ndarray:
    """rho*(v, params): smallest u_h/u_s at which the steady state is link-admissible.

    Solves the steady state at v (``link_history``), the criterion's ratio from the samples
    ahead, and returns rho* on the parameter grid (a float for brittle).

    >>> round(float(link_strength_needed(0.5)), 4)
    1.5585
    """

    x = as_speed(v)  # one speed (a ValueError naming v otherwise)
    crit = get_criterion(criterion)
    grid = crit.validate_grid(params) if crit.parameters else {}
    ratio = crit.evaluate(ahead_samples(x), grid).ratio
    return rho_from_demand(link_demand(crit, link_history(x), grid), ratio)


def link_strength_needed_from_rows(
    criterion,
    grid,
    ratio,
    v,
    eta,
    w,
    B,
    wave_k_ahead,
    wave_amp_ahead,
    wave_k_behind,
    wave_amp_behind,
) -> np.ndarray:
    """rho* for one speed from the profiles cube's rows and the criterion's ratio there.

    What a criterion stage calls per speed to add ``link_strength_needed`` (v, params): shape
    of ``ratio`` (the outer parameter grid). Raises LinkCriterionNotImplemented for criteria
    without a link functional (the stage then leaves the variable out).
    """
    hist = history_from_rows(
        v, eta, w, B, wave_k_ahead, wave_amp_ahead, wave_k_behind, wave_amp_behind
    )
    return rho_from_demand(link_demand(criterion, hist, grid), ratio)


LINK_VARIABLE = "link_strength_needed"
LINK_ATTRS = {
    "long_name": "horizontal link strength needed rho* = u_h/u_s",
    "units": "1",
    "description": "smallest rho = u_h/u_s at which no horizontal link (mass i to i+1, same "
    "criterion and parameters as the bonds, failing in +-(u_{i+1} - u_i)) meets its criterion "
    "anywhere in the steady state, far field behind (tension B) and radiated waves included; "
    "inf where the ratio u_s/u0 <= 0 (atlas.links.strength)",
}


def add_link_strength_needed(cube, profiles, criterion):
    """A copy of a criterion cube with ``link_strength_needed`` (v, params) added.

    ``cube``: the criterion's dataset (ratio variable ``criterion.ratio_name`` on (v, params));
    ``profiles``: the profiles cube on the same speeds. A demonstration of what the generic
    criterion stage does per speed (``link_strength_needed_from_rows``).
    """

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
            crit,
            grid,
            ratio[i],
            v[i],
            eta,
            p["w"].values,
            float(p["far_field_slope"]),
            p["wave_number_ahead"].values,
            p["wave_amplitude_ahead"].values,
            p["wave_number_behind"].values,
            p["wave_amplitude_behind"].values,
        )
    ds = cube.copy()
    ds[LINK_VARIABLE] = (("v", *names), out, dict(LINK_ATTRS))
    return ds


# ---- the numerics ---------------------------------------------------------------------------
# On the per-cell cubic spline of delta, with one batched spline solve per speed; every window
# length is screened at all grid points by one compiled pass (atlas.links.kernels: the
# antiderivative at x_i + L is its value at the grid point below plus a polynomial in the
# remainder r = L mod step), and only the screened maxima within the sampling bound of the best
# are refined (golden section). Agreement with a slow reference (scipy splines, every grid
# point, 40 golden steps; tests/links/oracle.py) is tested in tests/links/test_links_fast.py;
# the compiled pass against its former NumPy form in tests/links/test_link_kernels.py.


@dataclass(frozen=True, eq=False)
class _Pieces:
    """A piecewise polynomial on the uniform grid x_k = eta0 + k h (k = 0..n-1).

    ``value[k]`` is the function at x_k, ``coef[p, k]`` the coefficient of t^(p+1) on piece k
    (t = x - x_k in [0, h]); a last zero piece makes x_(n-1) + 0 evaluable.
    """

    eta0: float
    h: float
    value: np.ndarray  # (n,)
    coef: np.ndarray  # (degree, n)

    @property
    def n(self) -> int:
        return self.value.size

    @property
    def end(self) -> float:
        return self.eta0 + (self.n - 1) * self.h

    def at(self, x) -> np.ndarray:
        """The function at arbitrary points inside [eta0, end]."""
        x = np.asarray(x, dtype=float)
        k = np.minimum(np.maximum(((x - self.eta0) / self.h).astype(int), 0), self.n - 2)
        t = x - (self.eta0 + k * self.h)
        acc = self.coef[-1, k]
        for p in range(self.coef.shape[0] - 2, -1, -1):
            acc = acc * t + self.coef[p, k]
        return self.value[k] + acc * t

    def integral(self) -> _Pieces:
        """The antiderivative from x_0 (exact per piece)."""
        deg = self.coef.shape[0]
        c = np.empty((deg + 1, self.n))
        c[0] = self.value
        c[1:] = self.coef / np.arange(2, deg + 2)[:, None]
        per_piece = (self.h ** np.arange(1, deg + 2)) @ c  # (n,): the integral over each piece
        val = np.concatenate([[0.0], np.cumsum(per_piece[:-1])])
        return _Pieces(self.eta0, self.h, val, c)

    def shift_difference(self, d: float) -> _Pieces:
        """(f(x + d) - f(x))/d for d a multiple of h, on the points whose shift fits."""
        q = int(round(d / self.h))
        m = self.n - q
        return _Pieces(
            self.eta0,
            self.h,
            (self.value[q:] - self.value[:m]) / d,
            np.concatenate(
                [
                    (self.coef[:, q:-1] - self.coef[:, : m - 1]) / d,
                    np.zeros((self.coef.shape[0], 1)),
                ],
                axis=1,
            ),
        )


def _delta_pieces(history: LinkHistory) -> _Pieces:
    """delta's per-cell not-a-knot cubic spline (``LinkHistory.pieces``), all full cells in one
    batched solve; coefficients per grid interval."""
    from scipy.interpolate import CubicSpline

    d, h = history.delta, history.step
    per = 1.0 / h
    aligned = abs(per - round(per)) < 1e-9 and abs(history.eta0 - round(history.eta0)) < 1e-9
    if not aligned or round(per) < 4:
        c = CubicSpline(history.eta, d).c
    else:
        m = int(round(per))
        ncell = (d.size - 1) // m
        x = history.eta[: m + 1]
        cols = np.arange(ncell)[None, :] * m + np.arange(m + 1)[:, None]
        parts = [
            _not_a_knot(x, d[cols]).reshape(4, m * ncell, order="F") if ncell else np.zeros((4, 0))
        ]
        if ncell * m < d.size - 1:  # a short last cell
            parts.append(CubicSpline(history.eta[ncell * m :], d[ncell * m :]).c)
        c = np.concatenate(parts, axis=1)
    # PPoly order (highest first) -> coef of t^1..t^3; value at x_k is c[3]
    coef = np.concatenate([c[2::-1], np.zeros((3, 1))], axis=1)
    return _Pieces(history.eta0, h, np.asarray(d, dtype=float), coef)


def _not_a_knot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``scipy.interpolate.CubicSpline(x, y, axis=0).c`` for 4 or more finite points x and
    columns y (n, k): the not-a-knot system for the slopes and the Hermite coefficients,
    written out with SciPy's own operations in its order (the same banded solve), so the
    same numbers bit for bit (tests/links/test_links.py), without the checks, the boundary
    condition parsing and the piecewise-polynomial object, which cost three times the
    arithmetic on the links' 33 x 60 cells."""
    from scipy.linalg import solve_banded

    n = x.size
    dx = np.diff(x)
    dxr = dx.reshape(-1, 1)
    slope = np.diff(y, axis=0) / dxr
    A = np.zeros((3, n))
    b = np.empty(y.shape)
    A[1, 1:-1] = 2 * (dx[:-1] + dx[1:])
    A[0, 2:] = dx[:-1]
    A[-1, :-2] = dx[1:]
    b[1:-1] = 3 * (dxr[1:] * slope[:-1] + dxr[:-1] * slope[1:])
    d = x[2] - x[0]
    A[1, 0] = dx[1]
    A[0, 1] = d
    b[0] = ((dxr[0] + 2 * d) * dxr[1] * slope[0] + dxr[0] ** 2 * slope[1]) / d
    d = x[-1] - x[-3]
    A[1, -1] = dx[-2]
    A[-1, -2] = d
    b[-1] = (dxr[-1] ** 2 * slope[-2] + (2 * d + dxr[-1]) * dxr[-2] * slope[-1]) / d
    s = solve_banded((1, 1), A, b, overwrite_ab=True, overwrite_b=True, check_finite=False)
    t = (s[:-1] + s[1:] - 2 * slope) / dxr
    return np.stack((t / dxr, (slope - s[:-1]) / dxr - t, s[:-1], y[:-1]))


def _sup_abs_fast(pc: _Pieces) -> float:
    """sup |delta| on the grid: samples and the extrema inside each piece (roots of the
    quadratic derivative, the stable formula)."""
    c1, c2, c3 = pc.coef[:, :-1]
    A, Bq, C = 3.0 * c3, 2.0 * c2, c1
    disc = Bq * Bq - 4.0 * A * C
    ok = disc >= 0
    sq = np.sqrt(np.where(ok, disc, 0.0))
    qq = -0.5 * (Bq + np.where(Bq >= 0, sq, -sq))
    with np.errstate(divide="ignore", invalid="ignore"):
        roots = np.stack([np.where(A != 0, qq / A, -C / Bq), np.where(qq != 0, C / qq, np.nan)])
    good = ok & np.isfinite(roots) & (roots >= 0) & (roots <= pc.h)
    t = np.where(good, roots, 0.0)
    vals = pc.value[:-1] + ((c3 * t + c2) * t + c1) * t
    best = float(np.max(np.abs(pc.value)))
    return max(best, float(np.max(np.abs(vals), initial=0.0, where=good)))


def _window_sup_fast(
    F: _Pieces,
    L,
    second: float,
    floor=None,
    stride: int = 1,
    golden_steps: int = GOLDEN_STEPS,
) -> np.ndarray:
    """sup over eta of |(F(eta + L) - F(eta))/L| per L, F an antiderivative (the near field of
    ``LinkHistory.window_sup``): screened every ``stride`` grid points; the local maxima within
    (stride h)^2 max|f''|/8 of the best (the most a maximum between samples can exceed them)
    refined by golden section on a bracket of two screening steps (GOLDEN_STEPS steps).

    Rows whose screened best plus that bound stays <= ``floor`` (the far field's sup, which
    the caller takes the maximum with) are not refined: their refinement cannot matter. The
    candidates are refined in decreasing order of their value plus the bound on their own
    bracket (``_overshoot`` with ``_local_curvature``: far smaller than the row-wide one),
    while that reaches the row's best, the floor and the best refined value so far: one below
    cannot change the result. One compiled pass per row
    (``atlas.links.kernels.window_sup_rows``): screening, candidates and refinement.
    """
    L = np.atleast_1d(np.asarray(L, dtype=float))
    # F(x_i + L) is F's polynomial on the piece i + q at r (L = q h + r)
    q = np.floor(L / F.h + 1e-9).astype(np.int64)
    r = np.maximum(L - q * F.h, 0.0)
    x = F.eta0 + np.arange(F.n) * F.h
    counts = -(-np.searchsorted(x, F.end - L, side="right") // stride)
    step = stride * F.h
    # |m''| = |f'(eta + L) - f'(eta)|/L is also <= 2 max|f'|/L (f = F', max|f'| bounded by its
    # grid values plus h max|f''|): much smaller for the long windows
    slope = 2.0 * float(np.max(np.abs(F.coef[1, :-1]))) + F.h * second  # >= max|f'|
    margin = 0.125 * step**2 * np.minimum(second, 2.0 * slope / L) + 1e-14
    # a writable copy: a read-only array (a broadcast) would be another compiled signature
    floor = np.full(L.size, -np.inf) if floor is None else np.array(np.broadcast_to(floor, L.shape))
    return window_sup_rows(
        np.ascontiguousarray(F.value),
        np.ascontiguousarray(F.coef),
        float(F.eta0),
        float(F.h),
        L,
        q,
        r,
        counts.astype(np.int64),
        int(stride),
        margin,
        floor.astype(float, copy=False),
        _curvature_window(F, stride),
        int(golden_steps),
        0.5 * (np.sqrt(5.0) - 1.0),
    )


def _overshoot(val, sides, step: float, curvature) -> np.ndarray:
    """The most m can exceed its sample ``val`` on the bracket of two screening steps around
    it, given the neighbouring samples ``sides`` (2, k) (both <= val) and |m''| <= curvature:
    on each side m <= the chord + curvature t (step - t)/2, whose maximum over t exceeds val
    by max(0, s + curvature step/2)^2 / (2 curvature), s = (side - val)/step <= 0 the chord's
    slope (<= curvature step^2/8, the row-wide bound, at s = 0); plus 1e-14 for the
    rounding of the samples."""
    M = np.maximum(np.asarray(curvature, dtype=float), 1e-300)
    slope = (np.asarray(sides) - val) / step
    rise = np.maximum(slope + 0.5 * M * step, 0.0) ** 2 / (2.0 * M)
    return rise.max(axis=0) + 1e-14


def _curvature_window(F: _Pieces, stride: int) -> np.ndarray:
    """(n + 1,): at k, the largest bound of |f'| (f = F') on the pieces k .. k + 2 stride + 1,
    the pieces that meet a bracket of two screening steps starting near piece k (and one
    spare): |f'(t)| <= sum_p (p+1) p |coef_p| h^(p-1), t in [0, h]. One compiled pass
    (``atlas.links.kernels.curvature_window``; its NumPy form is in tests/links/former.py)."""
    deg = F.coef.shape[0]
    p = np.arange(1, deg)
    weight = (p + 1) * p * F.h ** (p - 1)
    return curvature_window(np.ascontiguousarray(F.coef), weight, 2 * stride + 2)


def _local_curvature(F: _Pieces, L, col, stride: int) -> np.ndarray:
    """A rigorous bound of |m''| on the bracket [x_(c-1), x_(c+1)] of each candidate (screened
    column c, grid point c stride), m(e) = (F(e + L) - F(e))/L, F' = f:
    |m''| <= (max |f'| near e + L + max |f'| near e)/L (``_curvature_window``; the compiled
    ``window_sup_rows`` computes the same per candidate)."""
    window = _curvature_window(F, stride)
    n = F.n
    start = np.clip((np.asarray(col) - 1) * stride - 1, 0, n - 1)
    shifted = np.clip(
        np.floor(((np.asarray(col) - 1) * stride * F.h + L) / F.h).astype(int) - 1, 0, n - 1
    )
    return (window[start] + window[shifted]) / L


def _second_derivative_max(pc: _Pieces) -> float:
    """max |delta''| at the grid points (the spline's second derivative there)."""
    c1, c2, c3 = pc.coef[:, :-1]
    last = 6.0 * c3[-1] * pc.h + 2.0 * c2[-1]
    return float(max(np.max(np.abs(2.0 * c2)), abs(last)))


def _damage_table(history: LinkHistory, pc: _Pieces, above: float = -np.inf):
    """|delta| on the step/8 resampling (trapezoid weights), sorted descending; only the
    values above ``above`` (the damage integrals at x >= above need no others)."""
    fine = np.linspace(history.eta0, history.end, 8 * (history.delta.size - 1) + 1)
    a = np.abs(pc.at(fine))
    h = fine[1] - fine[0]
    wt = np.full(a.size, h)
    wt[0] = wt[-1] = 0.5 * h
    keep = a > above
    a, wt = a[keep], wt[keep]
    order = np.argsort(-a, kind="stable")
    return a[order], wt[order]


def _tb_fast(history, pc, D) -> np.ndarray:
    """``damage_root`` with the step/8 resampling evaluated from the batched pieces."""
    DD = np.atleast_1d(np.asarray(D, dtype=float))
    far = float(history.far_sup(0.0)[0])
    a, wt = _damage_table(history, pc, far)  # x* >= far: smaller values add no damage
    if a.size == 0:
        return np.full(DD.size, far)
    F = _squared_excess(a, wt)
    top = max(float(a[0]), far)
    vD = history.v * DD
    lo = np.full(DD.size, far)
    hi = np.full(DD.size, top)
    above = F(lo) / vD - lo * lo > 0
    if not np.any(above):
        return lo
    return np.where(above, _bisect_root(lambda x: F(x) / vD - x * x, lo, hi), far)


def _gtb_fast(history, pc, D, P) -> np.ndarray:
    """Generalised TB on a link, (nD, np): only the points whose damage at the far-field sup
    exceeds D (few: the near-field peaks above the far field) are bisected, on the resampled
    values above the far-field sup (the others add nothing)."""
    DD = np.atleast_1d(np.asarray(D, dtype=float))
    PP = np.atleast_1d(np.asarray(P, dtype=float))
    far = float(history.far_sup(0.0)[0])
    a, wt = _damage_table(history, pc, far)
    out = np.full((DD.size, PP.size), far)
    if a.size == 0:
        return out
    top = float(a[0])
    for j, pp in enumerate(PP):
        Ffar = float(np.sum(wt * (a - far) ** pp))
        above = Ffar / (history.v * DD) - far**pp > 0
        if not np.any(above):
            continue
        vD = history.v * DD[above]

        def excess(x, pp=pp, vD=vD):  # (1/(v D)) int (|delta| - x)_+^p - x^p
            F = (wt[None, :] * np.maximum(a[None, :] - x[:, None], 0.0) ** pp).sum(axis=1)
            return F / vD - x**pp

        out[above, j] = _bisect_root(excess, np.full(vD.size, far), np.full(vD.size, top))
    return out


def _second_of(pc: _Pieces) -> float:
    """max |f''| at the grid points of a piecewise polynomial (coef of t^2 times 2)."""
    return float(np.max(np.abs(2.0 * pc.coef[1, :-1])))


def _smoothed_far(history: LinkHistory, d: float, values, pieces=None, curvature=None):
    """The d-smoothed history: ``values`` of delta_d on the grid (``pieces`` and their
    ``curvature`` if given) and the far field's waves times |sinc(k d/2)|."""

    def sinc(k):
        return np.abs(np.sinc(0.5 * k * d / np.pi))

    return LinkHistory(
        v=history.v,
        eta0=history.eta0,
        step=history.step,
        delta=np.asarray(values, dtype=float),
        B=history.B,
        behind_k=history.behind_k,
        behind_amp=history.behind_amp * sinc(history.behind_k),
        ahead_k=history.ahead_k,
        ahead_amp=history.ahead_amp * sinc(history.ahead_k),
        remainder_behind=history.remainder_behind,
        remainder_ahead=history.remainder_ahead,
        given_pieces=pieces,
        given_curvature=curvature,
    )


def _check_window(history: LinkHistory, L, span=None) -> None:
    span = history.end - history.eta0 if span is None else span
    if np.any(L <= 0) or np.any(L > span - 1.0):
        raise ValueError(
            f"window length v*tau must be in (0, {span - 1.0:g}] lattice spacings for this "
            f"history; got {L.min():g}..{L.max():g}"
        )


def link_strength_rows(
    criterion,
    grid,
    ratio,
    v,
    eta,
    w,
    B,
    wave_k_ahead,
    wave_amp_ahead,
    wave_k_behind,
    wave_amp_behind,
) -> np.ndarray:
    """rho*(v, params) for a chunk of speeds from the profiles cube's rows (first axis v) and
    the criterion's ratio there, (nv, *grid): the vectorised ``link_strength_needed_from_rows``.

    The criterion's ``link_demand`` per speed. Raises LinkCriterionNotImplemented if the
    criterion has none.
    """

    crit = get_criterion(criterion)
    g = crit.validate_grid(grid) if crit.parameters else {}
    if type(crit).link_demand is Criterion.link_demand:
        raise LinkCriterionNotImplemented(
            f"criterion {crit.name!r} defines no horizontal-link functional link_demand()"
        )
    out = []
    for i in range(np.asarray(v).size):
        hist = history_from_rows(
            v[i],
            eta,
            w[i],
            B[i],
            wave_k_ahead[i],
            wave_amp_ahead[i],
            wave_k_behind[i],
            wave_amp_behind[i],
        )
        x = np.asarray(crit.link_demand(hist, g), dtype=float)
        out.append(rho_from_demand(x, ratio[i]))
    return np.stack(out)

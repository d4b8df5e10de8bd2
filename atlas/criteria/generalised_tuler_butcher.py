"""Generalised Tuler-Butcher criterion: eq:TBcrit0 with an exponent p in place of 2.

The paper notes that Tuler and Butcher left the exponent of the overstretch work general (two
"turns out to be such in most experiments"). A bond breaks when

    int H(u - u_s) (u/u_s - 1)^p dt = D,        p >= 1, D in units of 1/v_c,

and in the steady state (eta = x - v t, the tip bond has seen the whole profile ahead) the
strength ratio Lambda = u_s/u0 solves

    F_p(Lambda)/(v D) = Lambda^p,   F_p(Lambda) = int_0^inf (w - Lambda)_+^p d eta.

F_p decreases and Lambda^p increases: at most one root. As for p = 2 (atlas.criteria.
tuler_butcher), undamped waves ahead (v < 0.24441) make F_p infinite below their far-field sup
A, so the root exists only for D < D**(v; p) = F_p(A+)/(v A^p); Lambda is NaN beyond. The
state is admissible iff the root exists and Lambda <= 1: D*(v; p) <= D < D**(v; p) with
D*(v; p) = F_p(1)/v. D -> 0 gives Lambda -> max(1, sup w): the brittle criterion.

Quadrature: at p = 2 exactly the Tuler-Butcher module's rule and solver (the trapezoid rule on
the stored samples of (w - Lambda)_+^2 with the Euler-Maclaurin tip term (h^2/12) f'(0),
evaluated by sorted cumulative sums), so the two cubes agree bit for bit. For p != 2 the same
trapezoid rule plus a crossing-cell correction: in each cell where w crosses Lambda, w is
taken linear (exact cell integral instead of the trapezoid's) and the Euler-Maclaurin end term
of the smooth stretch is added (``_crossing_terms``). This matters for p < 2: the plain
trapezoid errs by O(h^(p+1) |w'|^p) per crossing (~2e-6 at p = 1, h = 1/256), the corrected
rule by O(h^3 w'') (measured: F_p within 4.3e-8, Lambda within 1.5e-7 of scipy quad on the
exact profile; exact for a linear w). The sums run directly over the samples and cells above
min(Lambda) (sorted once), and the root is found by Newton steps (F_p' = -p F_(p-1), the
corrected rule of order p - 1) safeguarded by the bisection bracket, compiled
(``_solve_roots``; D* and D** by the same compiled rule, ``overstretch_levels``; a NumPy form
of it is the tests' oracle, tests/criteria/gtb_oracle.py). At non-integer p the
corrected F_p jumps by O(h^(p+1)) (<= ~5e-8) where Lambda passes a sample value, which bounds
how sharply Lambda(D*) = 1 holds (1e-7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from atlas.core.validation import _as_float_array, as_positive
from atlas.criteria.base import Criterion, Evaluation, ExtraVariable, Parameter
from atlas.criteria.kernels import no_extra
from atlas.criteria.tuler_butcher import (
    _F,
    DamageKernel,
    _d_upper,
    _solve,
    _Sorted,
    sorted_samples,
)
from atlas.steady.energy import as_lattice_speeds
from atlas.steady.samples import AheadSamples, ahead_samples

__all__ = [
    "GENERALISED_TULER_BUTCHER",
    "GeneralisedTulerButcher",
    "generalised_overstretch_integral",
    "generalised_tuler_butcher_from_samples",
    "lambda_generalised",
    "D_star_generalised",
    "D_upper_generalised",
]

#: Newton iterations (safeguarded by the bracket: a rejected step bisects, so 100 also bounds
#: the pure-bisection case at 2^-100); typically ~6 are needed
NEWTON_ITERATIONS = 100
#: nodes of the coarse table that brackets the roots before Newton
TABLE_NODES = 49


def _as_exponent(p) -> np.ndarray:

    try:
        arr = np.atleast_1d(_as_float_array(p, "p"))
    except ValueError:  # strings, booleans, None: refused, never coerced
        raise ValueError(
            f"p must be real numbers >= 1 (the overstretch exponent); got {p!r}"
        ) from None
    if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr < 1.0):
        raise ValueError(f"p must be finite and >= 1 (the overstretch exponent); got {arr}")
    return arr


@dataclass(frozen=True, eq=False)
class _Cells:
    """The sample cells [eta_j, eta_j+1] sorted by their upper value max(w_j, w_j+1)
    (descending), with their rise |w_j+1 - w_j|: the cells a level lam can cross."""

    top: np.ndarray
    rise: np.ndarray
    step: float
    tip_rise: float  # w(step) - w(0), signed


def cells_of(s: AheadSamples) -> _Cells:
    w = s.w.copy()
    w[0] = 1.0  # as in tuler_butcher.sorted_samples: w(0) = 1 by the normalisation
    top = np.maximum(w[:-1], w[1:])
    rise = np.abs(np.diff(w))
    order = np.argsort(-top, kind="stable")
    return _Cells(top=top[order], rise=rise[order], step=s.step, tip_rise=float(w[1] - w[0]))


# ---- the compiled root solver (p != 2) -----------------------------------------------------
# F_p one level lam at a time (``_overstretch``, the crossing cells by ``_crossing_terms``) and
# ``_solve_p``'s root finder: the coarse table that brackets each root, then Newton steps
# (F_p' = -p F_(p-1)) safeguarded by the bisection bracket. The sums run in order of the sorted
# samples. ``cache=True``: compiled once per machine (``make venv`` runs atlas.pipeline.compiled),
# then loaded.


@njit(cache=True, error_model="numpy", inline="always")
def _power(x, e):
    """x**e with NumPy's fast exponents (0, 1, 2, 1/2: exact products or the correctly
    rounded root) and pow otherwise: the exponents of the default p grid {1, 1.5, 3}."""
    if e == 0.0:
        return 1.0
    if e == 1.0:
        return x
    if e == 2.0:
        return x * x
    if e == 0.5:
        return np.sqrt(x)
    return x**e


@njit(cache=True, error_model="numpy")
def _crossing_terms(top, rise, lam, q):
    """sum over the cells crossing lam (0 < delta = top - lam <= rise) of the correction of
    order q of the trapezoid rule of (w - lam)_+^q, without the factor step.

    In a crossing cell (one node above lam by delta, rise Delta) w is taken linear: the exact
    cell integral h delta^(q+1)/((q+1) Delta) replaces the trapezoid's (h/2) delta^q, and the
    Euler-Maclaurin end term of the smooth stretch ending (or starting) at the node above,
    +(h^2/12) q delta^(q-1) |w'| with |w'| ~ Delta/h, is added. Leaves O(h^3 w'') per
    crossing instead of O(h^(q+1)); exact for linear w. The correction of order q - 1 is the
    derivative's (d/dlam of order q = -q times order q - 1); q < 1 only occurs there, and
    delta^(q-1) is kept bounded. The cells are sorted by top (descending), so the scan stops
    at the first cell whose top is not above lam."""
    total = 0.0
    for j in range(top.size):
        d = top[j] - lam
        if d <= 0.0:
            break
        R = rise[j]
        if d > R:
            continue
        if q == 0.0:
            total += d / R - 0.5
        else:
            d_low = max(d, 0.25 * R) if q < 1.0 else d
            total += d ** (q + 1) / ((q + 1) * R) - 0.5 * d**q + q * d_low ** (q - 1.0) * R / 12.0
    return total


@njit(cache=True, error_model="numpy")
def _overstretch(w_desc, weights, top, rise, step, dw0, lam_min, lam, q):
    """F_q(lam) = int (w - lam)_+^q by the corrected trapezoid rule (+inf below lam_min)."""
    if lam < lam_min:
        return np.inf
    F = 0.0
    for i in range(w_desc.size):
        excess = w_desc[i] - lam
        if excess <= 0.0:
            break
        F += _power(excess, q) * weights[i]
    tip = max(1.0 - lam, 0.0)  # w(0) = 1
    slope = q * (max(tip, 1e-300) ** (q - 1.0) if tip > 0 else 0.0) * dw0
    F = F + step**2 / 12.0 * slope
    F = F + step * _crossing_terms(top, rise, lam, q)
    return max(F, 0.0)


@njit(cache=True, error_model="numpy")
def _overstretch_pair(w_desc, weights, top, rise, step, dw0, lam, p):
    """(F_p, F_(p-1)) at lam >= lam_min in one pass (Newton's value and derivative)."""
    F = 0.0
    F1 = 0.0
    for i in range(w_desc.size):
        excess = w_desc[i] - lam
        if excess <= 0.0:
            break
        low = _power(excess, p - 1.0)
        F += low * excess * weights[i]
        F1 += low * weights[i]
    tip = max(1.0 - lam, 0.0)
    h12 = step**2 / 12.0 * dw0
    if tip > 0:
        F = F + h12 * p * tip ** (p - 1.0)
        if p != 1.0:
            F1 = F1 + h12 * (p - 1.0) * tip ** (p - 2.0)
    F = F + step * _crossing_terms(top, rise, lam, p)
    F1 = F1 + step * _crossing_terms(top, rise, lam, p - 1.0)
    return max(F, 0.0), F1


@njit(cache=True, error_model="numpy")
def _solve_roots(w_desc, weights, top, rise, step, dw0, lam_min, v, D, p, nodes, iterations):
    """Root Lambda of F_p(Lambda)/(v D) = Lambda^p per D, and whether it exists (NaN if not):
    ``_solve_p``'s coarse table on ``nodes`` (from a quarter up the range [lam_min, hi] to
    the bracket's top hi = nodes[-1]) brackets each root, then safeguarded Newton from the
    last point with g > 0."""
    n = D.size
    out = np.full(n, np.nan)
    has_root = np.ones(n, np.bool_)
    lo0 = lam_min
    m, hi0 = nodes[0], nodes[-1]
    if lam_min > 0.0:
        F_lo = _overstretch(w_desc, weights, top, rise, step, dw0, lam_min, lo0 + 1e-15, p)
        for k in range(n):
            has_root[k] = F_lo - v * D[k] * (lo0 + 1e-15) ** p > 0
    table_nodes = nodes.size
    F_nodes = np.empty(table_nodes)
    nodes_p = np.empty(table_nodes)  # nodes^p, the same for every D
    for j in range(table_nodes):
        F_nodes[j] = _overstretch(w_desc, weights, top, rise, step, dw0, lam_min, nodes[j], p)
        nodes_p[j] = nodes[j] ** p
    for k in range(n):
        if not has_root[k]:
            continue
        vD = v * D[k]
        # g decreases: nodes[last] is the last with g > 0, the next brackets the root with it
        last = -1
        for j in range(table_nodes):
            if F_nodes[j] - vD * nodes_p[j] > 0:
                last += 1
        lo, hi = lo0, hi0
        if last >= 0:
            jj = min(last, table_nodes - 2)
            g_a = F_nodes[jj] - vD * nodes_p[jj]
            g_b = F_nodes[jj + 1] - vD * nodes_p[jj + 1]
            lo, hi = nodes[jj], nodes[jj + 1]
            x = nodes[jj] + g_a / (g_a - g_b) * (nodes[jj + 1] - nodes[jj])
        else:
            hi = m
            x = 0.5 * (lo + hi)
        g_lo = np.nan
        dg_lo = np.nan
        for _ in range(iterations):
            F, F1 = _overstretch_pair(w_desc, weights, top, rise, step, dw0, x, p)
            g = F - vD * x**p
            dg = -p * (F1 + vD * x ** (p - 1.0))
            if g > 0:
                lo = x
                g_lo, dg_lo = g, dg
            else:
                hi = x
            step_x = x - g / dg
            step_lo = lo - g_lo / dg_lo
            if np.isfinite(step_x) and lo < step_x < hi:
                x_new = step_x
            elif np.isfinite(step_lo) and lo < step_lo < hi:
                x_new = step_lo
            else:
                x_new = 0.5 * (lo + hi)
            # converged: the Newton correction is below rounding (x_new may then sit on the
            # bracket's end), or the bracket itself is that small
            tiny = abs(g) <= 4e-16 * abs(dg) * x
            done = tiny or abs(x_new - x) <= 4e-16 * x_new or hi - lo <= 4e-16 * hi
            if not tiny:
                x = x_new
            if done:
                break
        out[k] = x
    return out, has_root


def _solve_p(t: _Sorted, D: np.ndarray, p: float, cells: _Cells | None):
    """Root Lambda of F_p/(v D) = Lambda^p for every D: (Lambda, has_root), NaN without root.

    p = 2 with ``cells=None`` is the Tuler-Butcher module's own solver (same rule, same
    bits); otherwise Newton steps (F_p' = -p F_(p-1)) on direct sums, safeguarded by the
    bisection bracket, compiled (``_solve_roots``)."""
    if p == 2.0 and cells is None:
        return _solve(t, D)
    D = np.asarray(D, dtype=float)
    hi0 = max(float(t.w_desc[0]), 1.0) + 1e-12
    # a coarse table of g on [m, hi] (m a quarter up from the lower end: only the largest D
    # have roots below it, and few samples lie above it) brackets most roots to 1/64 of the
    # range: Newton then needs ~3 steps instead of ~9
    m = t.lam_min + 0.25 * (hi0 - t.lam_min)
    nodes = np.linspace(m, hi0, TABLE_NODES)
    if cells is None:  # the plain trapezoid rule: no crossing cells to correct
        top, rise, dw0 = np.empty(0), np.empty(0), t.dw0
    else:
        top, rise, dw0 = cells.top, cells.rise, cells.tip_rise / t.step
    return _solve_roots(
        t.w_desc,
        np.diff(t.c),
        top,
        rise,
        float(t.step),
        float(dw0),
        float(t.lam_min),
        float(t.v),
        D,
        float(p),
        nodes,
        NEWTON_ITERATIONS,
    )


def _prepare(s: AheadSamples, p: float):
    """(sorted samples, crossing cells or None): p = 2 is TB's rule, without the crossing
    correction (whose size there, O(h^3 w'^2), is TB's documented error)."""
    return sorted_samples(s), (None if p == 2.0 else cells_of(s))


def overstretch_levels(t: _Sorted, lam, q: float, cells: _Cells) -> np.ndarray:
    """F_q(lam) = int_0^inf (w - lam)_+^q d eta at each level lam (the root solver's rule,
    ``_overstretch``: the corrected trapezoid rule on the sorted samples with the crossing
    cells' correction; +inf below the far-field sup)."""
    lam = np.atleast_1d(np.asarray(lam, dtype=float))
    args = (
        t.w_desc,
        np.diff(t.c),
        cells.top,
        cells.rise,
        float(t.step),
        float(cells.tip_rise / t.step),
        float(t.lam_min),
    )
    return np.array([_overstretch(*args, float(x), float(q)) for x in lam])


def _d_star_p(t: _Sorted, p: float, cells: _Cells | None) -> float:
    """D*(v; p) = F_p(1)/v: the D at which Lambda = 1 (0 at brittle-admissible speeds)."""
    if p == 2.0 and cells is None:
        return float(_F(t, np.array([1.0]))[0]) / t.v
    return float(overstretch_levels(t, 1.0, p, cells)[0]) / t.v


def _d_upper_p(t: _Sorted, p: float, cells: _Cells | None) -> float:
    """D**(v; p) = F_p(A+)/(v A^p), A the far-field sup of the waves ahead; +inf without."""
    if p == 2.0 and cells is None:
        return _d_upper(t)
    if t.lam_min <= 0.0:
        return np.inf
    return float(overstretch_levels(t, t.lam_min, p, cells)[0]) / (t.v * t.lam_min**p)


def generalised_tuler_butcher_from_samples(s: AheadSamples, D, p):
    """(Lambda (nD, np), admissible (nD, np), D* (np,), D** (np,)) for one speed."""
    dd = np.atleast_1d(as_positive(D, "D"))
    pp = _as_exponent(p)
    t = sorted_samples(s)
    cells = cells_of(s) if np.any(pp != 2.0) else None
    lam = np.empty((dd.size, pp.size))
    root = np.empty((dd.size, pp.size), dtype=bool)
    d_star = np.empty(pp.size)
    d_upper = np.empty(pp.size)
    for j, q in enumerate(pp):
        c = None if q == 2.0 else cells
        lam[:, j], root[:, j] = _solve_p(t, dd, float(q), c)
        d_star[j] = _d_star_p(t, float(q), c)
        d_upper[j] = _d_upper_p(t, float(q), c)
    return lam, root & (lam <= 1.0), d_star, d_upper


def generalised_overstretch_integral(v, lam, p, *, lattice=None) -> np.ndarray:
    """F_p(v, Lambda) = int_0^inf (w - Lambda)_+^p d eta (lattice spacings), (nv, nlam);
    ``lattice``: an atlas.lattices.chain.Lattice (None: Slepyan's chain), as in every function
    here."""
    vv = np.atleast_1d(as_lattice_speeds(v, lattice))
    ll = np.atleast_1d(np.asarray(lam, dtype=float))
    q = float(_as_exponent(p)[0])
    out = []
    for x in vv:
        t, cells = _prepare(ahead_samples(float(x), lattice), q)
        out.append(_F(t, ll) if cells is None else overstretch_levels(t, ll, q, cells))
    return np.array(out)


def lambda_generalised(v, D, p, *, lattice=None) -> np.ndarray:
    """Lambda(v, D; p) = u_s/u0 of the generalised TB criterion, shape (nv, nD, np).

    NaN where no root exists (D >= D**(v; p)). At p = 2 it is atlas.lambda_.

    >>> import atlas
    >>> float(lambda_generalised(0.5, 0.1, 2.0)[0, 0, 0]) == float(atlas.lambda_(0.5, 0.1))
    True
    """
    vv = np.atleast_1d(as_lattice_speeds(v, lattice))
    dd = np.atleast_1d(as_positive(D, "D"))
    pp = _as_exponent(p)
    return np.array(
        [
            generalised_tuler_butcher_from_samples(ahead_samples(float(x), lattice), dd, pp)[0]
            for x in vv
        ]
    )


def _per_speed(v, p, threshold, lattice=None) -> np.ndarray:
    """threshold(t, p, cells) for every speed and exponent, shape (nv, np)."""
    vv = np.atleast_1d(as_lattice_speeds(v, lattice))
    pp = _as_exponent(p)
    out = np.empty((vv.size, pp.size))
    for i, x in enumerate(vv):
        s = ahead_samples(float(x), lattice)
        for j, q in enumerate(pp):
            t, cells = _prepare(s, float(q))
            out[i, j] = threshold(t, float(q), cells)
    return out


def D_star_generalised(v, p, *, lattice=None) -> np.ndarray:
    """D*(v; p) = F_p(1)/v, shape (nv, np): smallest D admitting v (units of 1/v_c)."""
    return _per_speed(v, p, _d_star_p, lattice)


def D_upper_generalised(v, p, *, lattice=None) -> np.ndarray:
    """D**(v; p) = F_p(A+)/(v A^p), shape (nv, np): the root exists only for D < D**."""
    return _per_speed(v, p, _d_upper_p, lattice)


class GeneralisedTulerButcher(Criterion):
    """Tuler-Butcher with a general exponent p (eq:TBcrit0 with p in place of 2)."""

    name = "generalised_tuler_butcher"
    label = "TB(p)"
    long_name = "generalised Tuler-Butcher"
    references = (
        "Tuler & Butcher (1968), exponent left general; the paper's eq:TBcrit0, eq:tbcr "
        "with p in place of 2"
    )
    ratio_name = "Lambda"
    ratio_long_name = "generalised Tuler-Butcher strength ratio Lambda = u_s/u0"
    ratio_description = (
        "root of (1/(v D)) int_0^inf (w - Lambda)_+^p d eta = Lambda^p (eq:tbcr with p in "
        "place of 2); NaN where no root exists (D >= D_upper(v, p): undamped waves ahead "
        "make the damage diverge), with Lambda_root_exists = 0 and admissible = 0"
    )
    admissible_description = (
        "1 where the root exists and Lambda <= 1, i.e. D_star(v, p) <= D < D_upper(v, p)"
    )
    parameters = (
        Parameter(
            "D",
            "Tuler-Butcher damage parameter",
            "maximum overstretch work D of eq:TBcrit0 (exponent p), in units of spacing/v_c",
            default_grid={"start": 0.005, "stop": 1.0, "step": 0.005},
            scale="spacing / v_c",
        ),
        Parameter(
            "p",
            "Tuler-Butcher overstretch exponent",
            "exponent p of the overstretch (u/u_s - 1)^p in eq:TBcrit0 (2: the paper's)",
            default_grid={"values": [1.0, 1.5, 2.0, 3.0]},
            lower=1.0,
            lower_closed=True,
        ),
    )
    extra_variables = {
        "D_star": ExtraVariable(
            "critical generalised Tuler-Butcher parameter",
            "D*(v, p) = F_p(1)/v, F_p(L) = int_0^inf (w - L)_+^p d eta; admissible iff "
            "D* <= D < D_upper; 0 at brittle-admissible speeds",
            dims=("v", "p"),
            scale="spacing / v_c",
        ),
        "D_upper": ExtraVariable(
            "upper generalised Tuler-Butcher parameter bound",
            "D**(v, p) = F_p(A+)/(v A^p), A the far-field sup of the undamped waves ahead; "
            "the root exists iff D < D**; inf where no waves run ahead",
            dims=("v", "p"),
            scale="spacing / v_c",
        ),
        "Lambda_root_exists": ExtraVariable(
            "generalised Tuler-Butcher root exists",
            "1 where the root Lambda exists (D < D_upper(v, p)); 0 where the damage of the "
            "bonds ahead diverges for every Lambda (Lambda is NaN there, not admissible)",
            dims=("v", "D", "p"),
            kind="mask",
        ),
    }
    brittle_limit = {"D": 0.0}
    ratio_may_be_nan = True

    def link_demand(self, history, grid):
        """x* with (1/v) int (|delta|/x - 1)_+^p d eta = D per (D, p), far field included."""
        return history.damage_root(grid["D"], grid["p"])

    def kernel(self, D=None, p=None, **params):
        """The damage kernel of ``atlas.criteria.tuler_butcher`` with exponent p (default 2)."""
        no_extra(self.name, params, ("D", "p"))
        p = 2.0 if p is None else float(p)
        if not (np.isfinite(p) and 1.0 <= p <= 10.0):
            raise ValueError(f"p={p!r} out of range: valid [1, 10]")
        return DamageKernel(self.name, D, p)

    def evaluate(self, samples, grid) -> Evaluation:
        lam, admissible, d_star, d_upper = generalised_tuler_butcher_from_samples(
            samples, grid["D"], grid["p"]
        )
        return Evaluation(
            ratio=lam,
            admissible=admissible,
            extras={"D_star": d_star, "D_upper": d_upper, "Lambda_root_exists": ~np.isnan(lam)},
        )


GENERALISED_TULER_BUTCHER = GeneralisedTulerButcher()


# ---- exact thresholds from the samples: D*(v; p) and D**(v; p) (closed forms, no root-finding;
# the same code for the API, D_star_generalised / D_upper_generalised, and the cubes) ----------


def D_star_from_samples(s: AheadSamples, p: float = 2.0) -> float:
    """D*(v; p) = F_p(1)/v (units 1/v_c): the smallest D admitting v (0 if brittle-admitted,
    +inf never happens below sup w < 1 of the far field). p = 2 is the paper's TB."""
    t, cells = _prepare(s, float(p))
    return _d_star_p(t, float(p), cells)


def D_upper_from_samples(s: AheadSamples, p: float = 2.0) -> float:
    """D**(v; p) = F_p(A+)/(v A^p) (units 1/v_c): the TB root exists only for D < D**;
    +inf where no undamped waves run ahead."""
    t, cells = _prepare(s, float(p))
    return _d_upper_p(t, float(p), cells)

"""Material characterisation: the dynamic strength parameter from measured (force, speed) pairs.

Model (paper eq:itforce, eq:TBforce with the load case's force relation):

    F/k = u_s Phi_load(v) / R(v, theta),        Phi_load = F/(k u0) (atlas.force_ratio),

R = u_s/u0 the criterion's strength ratio (Psi(v, tau), Lambda(v, D), 1 for brittle, or any
registered criterion's ratio) and theta its one free parameter (the others fixed). u_s (static
strength, lattice spacings) is fixed (``us=``) or fitted jointly. F/k is in lattice spacings.
Everything is computed on one lattice (``lattice=``, default Slepyan's chain): its force
relation and its steady states; the result names it.

The model holds only where the steady state is admissible: a measured force at a speed the
criterion does not admit (a bond ahead of the tip breaks first) is not a steady crack of this
criterion. So the headline fit uses the admissible points only: fit, find the points that are
not admissible at the fitted theta, refit without them, until the set is stable (at most
MAX_ROUNDS rounds). The points left out, and the fit of all of them, are in the warnings;
``keep_non_admissible=True`` (``--keep-non-admissible``) fits every point instead.

Estimation: weighted least squares, chi^2 = sum ((F_i - m_i)/sigma_i)^2, sigma_i the given
``force_error``; without it a common relative error (sigma_i = s F_i, the forces of a data set
span a factor 2-5 and force gauges err in proportion), s estimated from the residuals. R
depends on the speed only, so it is tabulated over the distinct speeds, and chi^2 is summed
per speed in the centred form chi^2 = sum_s V_s + C_s (Fbar_s - u_s g_s)^2 (C_s, Fbar_s, V_s
the weight, weighted mean and scatter of the rows at speed s; g = Phi/R): 1e5 rows cost what
their distinct speeds cost, and noise-free data are not lost to cancellation. For each theta
the best u_s is linear (u_s = sum C Fbar g / sum C g^2), so chi^2 is profiled over u_s
exactly.

Confidence intervals (95 %): profile likelihood. theta: {chi^2_prof(theta) <= min + c}; u_s:
{min_theta chi^2(theta, u_s) <= min + c}, c = 3.841 (chi^2, 1 dof) with known errors, else
c = s^2 F_0.95(1, n - k), s^2 = chi^2_min/(n - k), k the number of fitted parameters. Why not
bootstrap: with ~10 points a bootstrap resamples too few distinct sets, and R saturates in
theta (Psi flattens at large tau, Lambda -> 1 at D*), so intervals are asymmetric or one-sided;
the profile likelihood follows that shape and is deterministic.

R is evaluated exactly (the criterion's functional on the Wiener-Hopf samples at each distinct
speed, vectorised over theta) on the atlas grid of theta refined REFINE times; where the best
theta or an interval end reaches the end of that grid the search is extended exactly
(geometric steps, within the parameter's valid range) and a warning says so. The minimum and
both ends of the interval are then refined between the table's points (17 points per round,
R interpolated on the table by local cubics, ``_R_between``): value and ends come from one
function, and the interval always contains the value. Other warnings: forces that the fitted
force-speed relation reaches at more than one speed (not one-to-one there), data that do not
bound theta, a poor chi^2, rows that repeat another row exactly.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from atlas.analysis.lattices import default_lattice, lattice_mapping
from atlas.analysis.query import as_lattice, resolve_criterion
from atlas.core.validation import as_positive_scalar, as_speeds, check_speed
from atlas.solver.wiener_hopf import steady_state
from atlas.steady.loads import LOAD_CASES, force_ratio

__all__ = ["FitModel", "FitResult", "fit", "read_force_speed_csv", "REFINE"]

#: subdivisions of each cell of the atlas grid of theta in the likelihood table
REFINE = 16
#: geometric extension beyond the atlas grid: steps and total factor per extension
EXTEND_STEPS = 48
EXTEND_FACTOR = 8.0
#: rounds of "fit, drop the non-admissible points, refit"
MAX_ROUNDS = 6
#: points per round of the exact refinement of the minimum and the interval's ends
ZOOM_POINTS = 17
#: rounds of the refinement of each end of the interval (each 16 times narrower)
ZOOM_ROUNDS = 3
#: the minimum is refined until its bracket is below this fraction of the interval's half-width
ZOOM_FRACTION = 1e-6
#: distinct speeds from which a table build shows a progress bar (on a terminal)
PROGRESS_FROM = 8


@dataclass(frozen=True)
class FitResult:
    """The fitted parameter(s), their 95 % profile-likelihood intervals, residuals, warnings."""

    criterion: str
    load: str
    parameter: str | None  # the free criterion parameter (None: brittle, u_s only)
    value: float | None
    ci_low: float | None
    ci_high: float | None
    us: float | None  # fitted u_s (None when fixed)
    us_ci_low: float | None
    us_ci_high: float | None
    us_fixed: float | None
    n_points: int  # the points of the headline fit
    residuals: list  # F_i - model_i (F/k, lattice spacings), every data point
    chi2: float
    errors_given: bool
    warnings: list = field(default_factory=list)
    admissible: list = field(default_factory=list)  # per data point at the fitted parameter
    fixed_parameters: dict = field(default_factory=dict)
    #: (theta, u_s) along the profile likelihood across the theta interval: the band's curves
    band_profile: list = field(default_factory=list)
    lattice: dict = field(default_factory=dict)  # the lattice's mapping (name, parameters)
    used: list = field(default_factory=list)  # per data point: in the headline fit
    n_data: int = 0  # every data point
    n_speeds: int = 0  # the distinct speeds of the data
    #: the load component the forces are of, on a lattice with several forces (its
    #: ``load_components``, e.g. one per chain); None on a lattice with one force
    component: str | None = None

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("band_profile")
        if self.us is None:
            for k in ("us", "us_ci_low", "us_ci_high"):
                d.pop(k)
        return d


def _validate_data(v, F, err, lattice=None, where=None):
    """The data as float arrays, checked: speeds in the lattice's range, forces and errors
    finite and > 0. ``where(i)`` names data point i in a message (default "point i+1"; the
    command line names the CSV file and line)."""

    where = where or (lambda i: f"point {i + 1}")
    check = None if lattice is None or _is_default(lattice) else lattice
    try:
        arr = np.atleast_1d(np.asarray(v, dtype=float)) if check is not None else None
    except (TypeError, ValueError):
        raise ValueError("speed must be real numbers (v/v_c)") from None
    try:
        if check is None:
            v = np.atleast_1d(as_speeds(v, "speed"))
        else:
            v = arr
            check.check_speeds(v, "speed")
    except ValueError as exc:
        bad = _first_bad_speed(v, check)
        raise ValueError(f"{exc} ({where(bad)})" if bad is not None else str(exc)) from None
    try:
        F = np.atleast_1d(np.asarray(F, dtype=float))
    except (TypeError, ValueError):
        raise ValueError("force must be real numbers (F/k in lattice spacings)") from None
    if F.shape != v.shape:
        raise ValueError(f"speed and force must have the same length; got {v.size}, {F.size}")
    if not np.all(np.isfinite(F)) or np.any(F <= 0):
        i = int(np.flatnonzero(~(np.isfinite(F) & (F > 0)))[0])
        raise ValueError(
            f"force must be finite and > 0 (F/k in lattice spacings); got {F[i]} ({where(i)})"
        )
    if err is not None:
        err = np.atleast_1d(np.asarray(err, dtype=float))
        if err.shape != v.shape:
            raise ValueError("force_error must have one value per point")
        if not np.all(np.isfinite(err)) or np.any(err <= 0):
            i = int(np.flatnonzero(~(np.isfinite(err) & (err > 0)))[0])
            raise ValueError(
                f"force_error must be finite and > 0 (lattice spacings); got {err[i]} ({where(i)})"
            )
    return v, F, err


def _first_bad_speed(v, lattice) -> int | None:
    """The index of the first speed the lattice refuses (None if it cannot be told)."""
    try:
        arr = np.atleast_1d(np.asarray(v, dtype=float))
    except (TypeError, ValueError):
        return None
    for i, x in enumerate(arr):
        try:
            if lattice is None:
                check_speed(x, "speed")
            else:
                lattice.check_speed(x, "speed")
        except (ValueError, TypeError):
            return i
    return None


def _is_default(lattice) -> bool:
    return lattice is None or lattice_mapping(lattice) == lattice_mapping(default_lattice())


def load_component(lattice, component=None) -> str | None:
    """The load component the measured forces are of: on a lattice with several forces (its
    ``load_components``, e.g. one per chain of the double chain) ``component``, by default the
    first (chain 1 of the double chain: the chain whose load sets the speed in every band);
    None on a lattice with one force, where ``component`` must not be given."""
    comps = tuple(getattr(lattice, "load_components", ()))
    if not comps:
        if component is not None:
            raise ValueError(
                f"component is for a lattice with several forces; {lattice.label} has one "
                f"(got {component!r})"
            )
        return None
    if component is None:
        return comps[0]
    if component not in comps:
        raise ValueError(
            f"component must be one of {list(comps)} for {lattice.label}; got {component!r}"
        )
    return component


def component_force(phi, lattice, component: str | None) -> np.ndarray:
    """The force relation ``phi`` (atlas.force_ratio's, a last axis over the load components
    on a lattice with several forces) of one component: the magnitude of that axis's entry.
    Measured forces are magnitudes (> 0); a component's sign is the direction the lattice
    fixes, not a datum (the double chain's chain 2 pushes back below c2, F2 < 0)."""
    if component is None:
        return np.atleast_1d(phi)
    comps = tuple(lattice.load_components)
    return np.atleast_1d(np.abs(np.asarray(phi)[..., comps.index(component)]))


def _grid_values(p) -> np.ndarray:
    g = p.default_grid
    if "values" in g:
        x = np.asarray(g["values"], dtype=float)
    else:
        x = np.arange(g["start"], g["stop"] + 0.5 * g["step"], g["step"])
    return np.unique(x)


def _refine(x: np.ndarray, k: int) -> np.ndarray:
    if x.size < 2:
        return x
    t = np.linspace(0.0, 1.0, k + 1)[:-1]
    out = (x[:-1, None] + np.diff(x)[:, None] * t[None, :]).ravel()
    return np.concatenate([out, x[-1:]])


def _samples_at(speeds, lattice, desc: str):
    """The criteria's samples at each speed (a progress bar on a terminal for many speeds)."""
    from tqdm.auto import tqdm

    # lazy: keeps dask, tqdm off this module's import
    from atlas.core.parallel import progress_enabled
    from atlas.steady.samples import ahead_samples  # lazy: keeps numba off this module's import

    physics = None if _is_default(lattice) else lattice
    bar = tqdm(
        speeds,
        desc=desc,
        unit="speed",
        disable=not progress_enabled() or len(speeds) < PROGRESS_FROM,
        leave=False,
    )
    return [ahead_samples(float(x), physics) for x in bar]


class _Sums:
    """The data of one fit reduced to its distinct speeds: per speed the weight C, the
    weighted mean force Fbar and the scatter V about it (the centred form of chi^2)."""

    def __init__(self, index, n_speeds: int, F, wts, rows):
        idx, f, w = index[rows], F[rows], wts[rows]
        self.C = np.bincount(idx, weights=w, minlength=n_speeds)
        with np.errstate(invalid="ignore", divide="ignore"):
            self.Fbar = np.bincount(idx, weights=w * f, minlength=n_speeds) / self.C
        self.Fbar = np.where(self.C > 0, self.Fbar, 0.0)
        self.V = float(np.sum(w * (f - self.Fbar[idx]) ** 2))
        self.n = int(np.count_nonzero(rows))


class FitModel:
    """R(v_s, theta) for the distinct data speeds v_s on a refined theta grid: build once, fit
    many data sets with the same speeds (``fit_data``)."""

    def __init__(
        self,
        criterion,
        speeds,
        load: str = "remote_point_force",
        fixed=None,
        grid=None,
        lattice=None,
        component=None,
    ):

        if load not in LOAD_CASES:
            raise ValueError(f"load must be one of {list(LOAD_CASES)}; got {load!r}")
        fixed = dict(fixed or {})
        self.crit = resolve_criterion(criterion, {})
        names = self.crit.parameter_names
        unknown = set(fixed) - set(names)
        if unknown:
            raise ValueError(
                f"criterion {self.crit.name!r} has no parameters {sorted(unknown)}; it takes "
                f"{list(names)}"
            )
        free = [n for n in names if n not in fixed]
        if len(free) > 1:
            raise ValueError(
                f"criterion {self.crit.name!r} has {len(free)} free parameters {free}: fix all "
                "but one with --param KEY=VALUE"
            )
        self.parameter = free[0] if free else None
        self.fixed = {k: float(self.crit.parameter(k).validate(x)) for k, x in fixed.items()}
        self.load = load
        self.lattice = default_lattice() if lattice is None else lattice
        physics = None if _is_default(self.lattice) else self.lattice
        self.speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
        self.distinct, self.index = np.unique(self.speeds, return_inverse=True)
        self.component = load_component(self.lattice, component)
        self.phi = component_force(
            force_ratio(self.distinct, load, lattice=physics), self.lattice, self.component
        )
        self.samples = _samples_at(self.distinct, self.lattice, "atlas fit: steady states")
        self.warnings: list[str] = []
        self._dense: dict = {}
        if self.parameter is None:  # brittle, or every parameter fixed: u_s only
            self.theta = np.zeros(0)
            self.R, self.A = self._evaluate(np.zeros(0))
            self.atlas_range = (math.nan, math.nan)
            return
        p = self.crit.parameter(self.parameter)
        base = _grid_values(p) if grid is None else np.unique(np.asarray(grid, dtype=float))
        p.validate(base)
        self.atlas_range = (float(base[0]), float(base[-1]))
        self.theta = _refine(base, REFINE)
        self.R, self.A = self._evaluate(self.theta)
        self.extended = {"low": False, "high": False}

    def _evaluate(self, theta: np.ndarray):
        """(R, admissible) of shape (n_distinct_speeds, n_theta); the fixed parameters held."""
        grid = {k: np.array([x]) for k, x in self.fixed.items()}
        if self.parameter is not None:
            grid[self.parameter] = np.asarray(theta, dtype=float)
        R, A = [], []
        for s in self.samples:
            ev = self.crit.evaluate(s, grid)
            R.append(np.reshape(ev.ratio, -1))
            A.append(np.reshape(ev.admissible, -1).astype(bool))
        return np.array(R, dtype=float), np.array(A)

    def extend(self, side: str) -> bool:
        """Append exactly evaluated theta beyond the current range (geometric steps); False if
        the parameter's valid range (or the criterion) allows no further step."""
        p = self.crit.parameter(self.parameter)
        if side == "high":
            top = self.theta[-1]
            new = top * np.geomspace(1.0, EXTEND_FACTOR, EXTEND_STEPS + 1)[1:]
            new = new[new < p.upper] if not p.upper_closed else new[new <= p.upper]
        else:
            bot = self.theta[0]
            new = bot * np.geomspace(1.0 / EXTEND_FACTOR, 1.0, EXTEND_STEPS + 1)[:-1]
            new = new[new > p.lower] if not p.lower_closed else new[new >= p.lower]
        ok = []
        for x in new:  # keep the values the criterion can evaluate (e.g. v tau inside samples)
            try:
                self._evaluate(np.array([x]))
            except ValueError:
                break
            ok.append(x)
        if not ok:
            return False
        new = np.array(ok)
        R, A = self._evaluate(new)
        if side == "high":
            self.theta = np.concatenate([self.theta, new])
            self.R, self.A = np.hstack([self.R, R]), np.hstack([self.A, A])
        else:
            self.theta = np.concatenate([new, self.theta])
            self.R, self.A = np.hstack([R, self.R]), np.hstack([A, self.A])
        self.extended[side] = True
        return True

    # ---- the likelihood ---------------------------------------------------------------------
    def _profile(self, sums: _Sums, us, R):
        """chi^2 profiled over u_s (or at fixed u_s) for each column of ``R``, and u_s."""
        with np.errstate(divide="ignore", invalid="ignore"):
            g = np.where(R > 0, self.phi[:, None] / R, np.inf)  # model per unit u_s
        live = sums.C > 0  # the speeds with points in this fit
        finite = np.all(np.isfinite(g[live]), axis=0)
        g = np.where(np.isfinite(g), g, 0.0)
        C, Fbar = sums.C[:, None], sums.Fbar[:, None]
        b = np.sum(C * Fbar * g, axis=0)
        c = np.sum(C * g * g, axis=0)
        if us is None:
            u = np.where(c > 0, b / np.where(c > 0, c, 1.0), 0.0)
        else:
            u = np.full(b.shape, float(us))
        chi2 = sums.V + np.sum(C * (Fbar - u[None, :] * g) ** 2, axis=0)
        return np.where(finite, chi2, np.inf), u, b, c

    def _chi2_at(self, sums, us, theta):
        """chi^2 at any theta inside the table, from R interpolated on it (``_R_between``)."""
        return self._profile(sums, us, self._R_between(np.asarray(theta, dtype=float)))[0]

    def _R_between(self, theta: np.ndarray) -> np.ndarray:
        """R(v_s, theta) between the table's points: cubic Lagrange interpolation on the 4
        nearest table points of each theta (local, so a non-finite R stays where it is). The
        table is 16 times finer than the atlas grid: the interpolation errs by ~1e-12 where R
        is smooth, far below any interval, and the minimum and both ends of an interval come
        from this one function."""
        t = self.theta
        if t.size < 4:
            return self._evaluate(theta)[0]
        j = np.clip(np.searchsorted(t, theta) - 2, 0, t.size - 4)
        nodes = j[:, None] + np.arange(4)[None, :]
        x = t[nodes]  # (m, 4)
        w = np.ones_like(x)
        for a in range(4):
            for b in range(4):
                if a != b:
                    w[:, a] *= (theta - x[:, b]) / (x[:, a] - x[:, b])
        return np.einsum("smk,mk->sm", self.R[:, nodes], w)

    def _zoom_min(self, sums, us, lo: float, hi: float, tiny: float, k: int, errors_given):
        """(theta, chi^2) of the minimum in [lo, hi] (``_chi2_at``), narrowed
        until the bracket is below ZOOM_FRACTION of the interval's half-width (estimated from
        the parabola through the best point and its neighbours) or ``tiny``."""
        best_t, best_c = lo, math.inf
        for _ in range(60):
            t = np.linspace(lo, hi, ZOOM_POINTS)
            c = self._chi2_at(sums, us, t)
            j = int(np.argmin(c))
            if c[j] <= best_c:
                best_t, best_c = float(t[j]), float(c[j])
            lo, hi = float(t[max(j - 1, 0)]), float(t[min(j + 1, t.size - 1)])
            if hi - lo <= tiny:
                break
            if 0 < j < t.size - 1 and math.isfinite(best_c):
                curv = (c[j - 1] - 2 * c[j] + c[j + 1]) / (t[1] - t[0]) ** 2  # chi^2''
                thr = self._threshold(best_c, sums.n, k, errors_given)
                if curv > 0 and hi - lo <= ZOOM_FRACTION * math.sqrt(2 * thr / curv):
                    break
        return best_t, best_c

    def _zoom_cross(self, sums, us, pairs, level) -> list[float]:
        """For each (inner, outer) with chi^2(inner) <= level < chi^2(outer): the crossing,
        by ZOOM_ROUNDS rounds of ZOOM_POINTS points (both ends at once), then
        linear interpolation of chi^2 in the last bracket (chi^2 is smooth there: its error is
        of the bracket's size squared)."""
        pairs = [list(p) for p in pairs]
        for r in range(ZOOM_ROUNDS):
            ts = [np.linspace(a, b, ZOOM_POINTS) for a, b in pairs]
            c = self._chi2_at(sums, us, np.concatenate(ts)).reshape(len(pairs), ZOOM_POINTS)
            for n, (t, cn) in enumerate(zip(ts, c, strict=True)):
                inside = np.flatnonzero(cn <= level)
                m = int(inside[-1]) if inside.size else 0
                m = min(m, ZOOM_POINTS - 2)
                pairs[n] = [float(t[m]), float(t[m + 1]), float(cn[m]), float(cn[m + 1])]
            pairs = [p[:2] for p in pairs] if r < ZOOM_ROUNDS - 1 else pairs
        out = []
        for a, b, ca, cb in pairs:
            f = 0.0 if not (math.isfinite(cb) and cb > ca) else (level - ca) / (cb - ca)
            out.append(a + min(max(f, 0.0), 1.0) * (b - a))
        return out

    def fit_data(self, F, err=None, us=None, *, keep_non_admissible: bool = False) -> FitResult:
        """Fit one data set at the model's speeds (see the module docstring)."""
        F = np.asarray(F, dtype=float)
        if F.shape != self.speeds.shape:
            raise ValueError(f"expected {self.speeds.size} forces, got {F.size}")
        k = (self.parameter is not None) + (us is None)
        if k == 0:
            raise ValueError("nothing to fit: the criterion has no free parameter and u_s is fixed")
        _check_count(F.size, k, err is not None)
        # no force_error: a common relative error (weights 1/F^2), its size from the residuals
        wts = 1.0 / (F * F if err is None else np.asarray(err, dtype=float) ** 2)
        rows = np.ones(F.size, dtype=bool)
        if self.parameter is None:
            return self._fit_us_only(F, wts, err, us, rows)
        first = fitted = self._fit_rows(F, wts, err, us, rows)
        seen = [rows]
        for _ in range(MAX_ROUNDS):  # drop the points not admissible at the fitted theta
            if keep_non_admissible:
                break
            admissible = np.asarray(fitted.admissible, dtype=bool)
            if np.array_equal(admissible, rows):
                break
            rows = admissible
            if any(np.array_equal(rows, r) for r in seen):
                break  # a cycle: stop at this set
            seen.append(rows)
            _check_count(
                int(rows.sum()),
                k,
                err is not None,
                admissible=True,
                total=F.size,
                parameter=self.parameter,
                value=fitted.value,
            )
            fitted = self._fit_rows(F, wts, err, us, rows)
        return self._with_admissibility_notes(fitted, first, keep_non_admissible)

    def _with_admissibility_notes(self, fitted: FitResult, first: FitResult, kept: bool):
        used = np.asarray(fitted.used, dtype=bool)
        adm = np.asarray(fitted.admissible, dtype=bool)
        notes = []
        name = fitted.parameter
        if not used.all():
            out = self.speeds[~used]
            notes.append(
                f"{int((~used).sum())} point(s) not admissible at the fitted {name} (the criterion"
                f" says a bond ahead of the tip breaks first) are left out of the fit: v = "
                + ", ".join(f"{x:.4g}" for x in _some(out))
                + f"; with them (--keep-non-admissible): {name} = {first.value:.6g} "
                f"[{first.ci_low:.6g}, {first.ci_high:.6g}]"
            )
        if kept and not adm.all():
            notes.append(
                f"{int((~adm).sum())} point(s) non-admissible at the fitted {name}, kept "
                "(--keep-non-admissible): v = "
                + ", ".join(f"{x:.4g}" for x in _some(self.speeds[~adm]))
            )
        if not notes:
            return fitted
        return FitResult(**{**fitted.__dict__, "warnings": notes + fitted.warnings})

    def _fit_rows(self, F, wts, err, us, rows) -> FitResult:
        """The profile-likelihood fit of the data rows ``rows`` (a mask)."""
        sums = _Sums(self.index, self.distinct.size, F, wts, rows)
        n = sums.n
        k = 1 + (us is None)
        warnings = list(self.warnings)
        for attempt in range(5):  # extend while the optimum or an interval end sits at an end
            chi2, u, b, c = self._profile(sums, us, self.R)
            i = int(np.argmin(chi2))
            thr = self._threshold(float(chi2[i]), n, k, err is not None)
            inside = chi2 <= chi2[i] + thr
            ends = [side for side, hit in (("low", inside[0]), ("high", inside[-1])) if hit]
            if attempt == 4 or not [side for side in ends if self.extend(side)]:
                break
        t = self.theta
        # the minimum on exact points between the table's neighbours of i, then the threshold
        # from that minimum, then both crossings on exact points: one function throughout
        lo_i, hi_i = max(i - 1, 0), min(i + 1, t.size - 1)
        tiny = 4.0 * np.finfo(float).eps * max(abs(float(t[i])), 1.0)
        theta_hat, cmin = self._zoom_min(
            sums, us, float(t[lo_i]), float(t[hi_i]), tiny, k, err is not None
        )
        if not math.isfinite(cmin):
            raise ValueError(
                f"the model cannot describe these data: R is not finite near {self.parameter} = "
                f"{t[i]:.4g} at some measured speed"
            )
        thr = self._threshold(cmin, n, k, err is not None)
        level = cmin + thr
        inside = chi2 <= level
        lo, hi = self._ends(sums, us, chi2, level, theta_hat)
        lo, hi = min(lo, theta_hat), max(hi, theta_hat)  # the interval holds the value
        name = self.parameter
        lo_a, hi_a = self.atlas_range
        if not (lo_a <= theta_hat <= hi_a) or lo < lo_a or hi > hi_a:
            warnings.append(
                f"{name}: the fit or its interval reaches beyond the atlas grid "
                f"[{lo_a:g}, {hi_a:g}]; solved exactly on an extended grid "
                f"[{self.theta[0]:.4g}, {self.theta[-1]:.4g}]"
            )
        if inside[0]:
            warnings.append(
                f"{name}: the data do not bound {name} from below "
                f"(ci_low is the smallest value evaluated, {self.theta[0]:.4g})"
            )
        if inside[-1]:
            warnings.append(
                f"{name}: the data do not bound {name} from above "
                f"(ci_high is the largest value evaluated, {self.theta[-1]:.4g})"
            )
        R_hat, A_hat = self._evaluate(np.array([theta_hat]))
        R_hat, A_hat = R_hat[:, 0], A_hat[:, 0]
        g = self.phi / R_hat
        if us is None:
            us_hat = float(np.sum(sums.C * sums.Fbar * g) / np.sum(sums.C * g * g))
            us_lo, us_hi = self._us_interval(sums, chi2, u, b, c, level)
            us_lo, us_hi = min(us_lo, us_hat), max(us_hi, us_hat)
        else:
            us_hat, us_lo, us_hi = float(us), None, None
        tb = np.linspace(lo, hi, 7)
        ub = np.interp(tb, self.theta, u) if us is None else np.full(tb.size, float(us))
        resid = F - us_hat * g[self.index]
        chi2_hat = float(np.sum(wts[rows] * resid[rows] ** 2))
        warnings += self._fit_warnings(chi2_hat, n, k, err is not None)
        return FitResult(
            criterion=self.crit.name,
            load=self.load,
            component=self.component,
            parameter=name,
            value=float(theta_hat),
            ci_low=float(lo),
            ci_high=float(hi),
            us=us_hat if us is None else None,
            us_ci_low=us_lo,
            us_ci_high=us_hi,
            us_fixed=None if us is None else float(us),
            n_points=n,
            residuals=[float(x) for x in resid],
            chi2=chi2_hat,
            errors_given=err is not None,
            warnings=warnings,
            admissible=[bool(x) for x in A_hat[self.index]],
            fixed_parameters=dict(self.fixed),
            band_profile=[[float(a), float(b)] for a, b in zip(tb, ub, strict=True)],
            lattice=lattice_mapping(self.lattice),
            used=[bool(x) for x in rows],
            n_data=int(F.size),
            n_speeds=int(np.unique(self.index[rows]).size),
        )

    def _ends(self, sums, us, chi2, level, theta_hat) -> tuple[float, float]:
        """Both ends of the hull of {theta: chi^2 <= level} (which holds theta_hat): from the
        table's last points inside (or theta_hat, when the interval is narrower than the
        table's spacing) out to the first table points outside, refined exactly; an end with
        no table point outside it is the end of the table (the data do not bound it)."""
        t = self.theta
        ins = np.flatnonzero(chi2 <= level)
        inner_lo = min(float(t[ins[0]]), theta_hat) if ins.size else theta_hat
        inner_hi = max(float(t[ins[-1]]), theta_hat) if ins.size else theta_hat
        below = np.flatnonzero(t < inner_lo)
        above = np.flatnonzero(t > inner_hi)
        outer_lo = float(t[below[-1]]) if below.size else None
        outer_hi = float(t[above[0]]) if above.size else None
        pairs = [
            (inner, outer)
            for inner, outer in ((inner_lo, outer_lo), (inner_hi, outer_hi))
            if outer is not None
        ]
        found = iter(self._zoom_cross(sums, us, pairs, level)) if pairs else iter(())
        lo = float(t[0]) if outer_lo is None else next(found)
        hi = float(t[-1]) if outer_hi is None else next(found)
        return lo, hi

    def _fit_us_only(self, F, wts, err, us, rows) -> FitResult:
        sums = _Sums(self.index, self.distinct.size, F, wts, rows)
        n = sums.n
        R, A = self.R[:, 0], self.A[:, 0]
        g = self.phi / R
        c = float(np.sum(sums.C * g * g))
        us_hat = float(np.sum(sums.C * sums.Fbar * g) / c)
        resid = F - us_hat * g[self.index]
        chi2 = float(np.sum(wts * resid**2))
        thr = self._threshold(chi2, n, 1, err is not None)
        half = math.sqrt(thr / c)  # chi^2 is exactly quadratic in u_s
        warnings = list(self.warnings) + self._fit_warnings(chi2, n, 1, err is not None)
        bad = ~A[self.index]
        if bad.any():
            warnings.insert(
                0,
                f"{int(bad.sum())} point(s) non-admissible for {self.crit.name} (the criterion "
                "says a bond ahead of the tip breaks first): v = "
                + ", ".join(f"{x:.4g}" for x in _some(self.speeds[bad])),
            )
        return FitResult(
            criterion=self.crit.name,
            load=self.load,
            component=self.component,
            parameter=None,
            value=None,
            ci_low=None,
            ci_high=None,
            us=us_hat,
            us_ci_low=us_hat - half,
            us_ci_high=us_hat + half,
            us_fixed=None,
            n_points=n,
            residuals=[float(x) for x in resid],
            chi2=chi2,
            errors_given=err is not None,
            warnings=warnings,
            admissible=[bool(x) for x in A[self.index]],
            fixed_parameters=dict(self.fixed),
            band_profile=[[math.nan, us_hat - half], [math.nan, us_hat + half]],
            lattice=lattice_mapping(self.lattice),
            used=[bool(x) for x in rows],
            n_data=int(F.size),
            n_speeds=int(self.distinct.size),
        )

    @staticmethod
    def _threshold(cmin, n, k, errors_given) -> float:
        from scipy import stats  # lazily: scipy.stats costs 0.3 s of start-up

        if errors_given:
            return float(stats.chi2.ppf(0.95, 1))
        s2 = cmin / (n - k)
        return float(s2 * stats.f.ppf(0.95, 1, n - k))

    @staticmethod
    def _us_interval(sums, chi2, u, b, c, level):
        """{u: min_theta chi^2(theta, u) <= level}: union of each theta's interval, with
        chi^2(theta, u) = chi^2_prof(theta) + c (u - u_hat(theta))^2 (exact: quadratic in u)."""
        slack = level - chi2
        ok = (slack >= 0) & (c > 0) & np.isfinite(chi2)
        half = np.sqrt(np.where(ok, slack, 0.0) / np.where(c > 0, c, 1.0))
        lo = np.where(ok, u - half, np.inf)
        hi = np.where(ok, u + half, -np.inf)
        return float(lo.min()), float(hi.max())

    def _fit_warnings(self, chi2, n, k, errors_given) -> list[str]:
        out = []
        if errors_given and n > k:
            from scipy import stats

            p = float(stats.chi2.sf(chi2, n - k))
            if p < 1e-3:
                out.append(
                    f"the model does not describe the data within force_error: chi^2 = "
                    f"{chi2:.3g} for {n - k} degrees of freedom (p = {p:.1e})"
                )
        return out


def _some(x, n: int = 12):
    """At most n of the values (a warning names a few speeds, not 1e5)."""
    x = np.unique(np.asarray(x, dtype=float))
    return list(x[:n]) + ([] if x.size <= n else [math.nan])


def _check_count(n, k, errors_given, *, admissible=False, total=0, parameter=None, value=None):
    need = k + (not errors_given)
    if n >= need:
        return
    if admissible:
        raise ValueError(
            f"only {n} of the {total} points are admissible at the fitted {parameter} = "
            f"{value:.4g}: too few to fit {k} parameter(s)"
            + ("" if errors_given else " and estimate the noise")
            + f" (need {need}); --keep-non-admissible fits every point"
        )
    raise ValueError(
        f"{n} points cannot fit {k} parameter(s)"
        + ("" if errors_given else " and estimate the noise (give force_error)")
        + f"; need at least {need}"
    )


def curve(result: FitResult, speeds, *, band: bool = True, lattice=None) -> dict:
    """The fitted force-speed relation F/k(v) on ``speeds`` (solved exactly at each, on the
    fit's lattice), with the band of the curves inside the 95 % interval and the admissibility
    along the curve."""
    # lazy: keeps numba off this module's import
    from atlas.steady.samples import samples_from_state

    crit = resolve_criterion(result.criterion, {})
    lat = lattice if lattice is not None else default_lattice()
    physics = None if _is_default(lat) else lat
    vs = np.asarray(speeds, dtype=float)
    phi = component_force(force_ratio(vs, result.load, lattice=physics), lat, result.component)
    us = result.us if result.us is not None else result.us_fixed
    band = band and bool(result.band_profile)
    pairs = result.band_profile if band else []
    if result.parameter is None:
        thetas = [math.nan]
    else:
        thetas = [p[0] for p in pairs] + [result.value]
    scales = np.array([p[1] for p in pairs] + [us]) / us
    grid = {k: np.array([x]) for k, x in result.fixed_parameters.items()}
    R, A = [], []
    for x in vs:
        state = steady_state(float(x)) if physics is None else steady_state(float(x), lattice=lat)
        s = samples_from_state(state)
        if result.parameter is not None:
            grid[result.parameter] = np.array(thetas, dtype=float)
        ev = crit.evaluate(s, grid)
        r = np.reshape(ev.ratio, -1)
        R.append(np.resize(r, len(scales)))
        A.append(np.resize(np.reshape(ev.admissible, -1).astype(bool), len(scales)))
    R, A = np.array(R), np.array(A)
    with np.errstate(divide="ignore"):
        Fk = np.where(R > 0, us * scales[None, :] * phi[:, None] / np.where(R > 0, R, 1.0), np.inf)
    out = {"v": vs, "force": Fk[:, -1], "admissible": A[:, -1]}
    if band:
        # the curves (theta, u_s(theta)) along the profile likelihood inside the interval
        out["band_low"] = np.min(Fk[:, :-1], axis=1)
        out["band_high"] = np.max(Fk[:, :-1], axis=1)
    return out


def one_to_one_warnings(forces, cv: dict) -> list[str]:
    """Measured forces the fitted relation reaches at more than one speed of the curve."""
    F = np.asarray(cv["force"], dtype=float)
    good = np.isfinite(F)
    curve_f = F[good]
    forces = np.unique(np.asarray(forces, dtype=float))
    # sign changes of (curve - f) along the curve, for every measured force at once
    s = np.sign(curve_f[None, :] - forces[:, None])
    changes = np.zeros(forces.size, dtype=int)
    for i in range(forces.size):
        row = s[i][s[i] != 0]
        changes[i] = np.count_nonzero(np.diff(row))
    multi = forces[changes > 1]
    if not multi.size:
        return []
    dF = np.diff(F)
    falling = cv["v"][1:][dF < 0]
    return [
        "force-speed relation not one-to-one: force(s) "
        + ", ".join(f"{f:.4g}" for f in _some(multi))
        + " are reached at several speeds of the fitted curve (it falls near v = "
        + ", ".join(f"{x:.3g}" for x in falling[:6])
        + "); each point was fitted at its measured speed"
    ]


#: at most this many distinct data speeds join the curve's own speeds
CURVE_DATA_SPEEDS = 60


def curve_speeds(speeds, n: int = 40, lattice=None) -> np.ndarray:
    top = 0.98 * (lattice.c if lattice is not None and not _is_default(lattice) else 1.0)
    lo = max(0.02 * top, float(np.min(speeds)) - 0.05)
    hi = min(top, float(np.max(speeds)) + 0.05)
    data = np.unique(np.asarray(speeds, dtype=float))
    if data.size > CURVE_DATA_SPEEDS:
        data = np.array([], dtype=float)
        n = max(n, 100)
    return np.unique(np.concatenate([np.linspace(lo, hi, n), data]))


def _warn_repeated_rows(v, F, err) -> list[str]:
    """Rows that repeat another row exactly (speed, force and error): a copied line counts a
    measurement twice."""
    cols = [v, F] + ([] if err is None else [err])
    table = np.stack(cols, axis=1)
    _, first, counts = np.unique(table, axis=0, return_index=True, return_counts=True)
    extra = int(np.sum(counts - 1))
    if not extra:
        return []
    return [
        f"{extra} point(s) repeat another point exactly (same speed, force"
        + ("" if err is None else " and force_error")
        + "): each counts as a separate measurement"
    ]


def fit(
    speed,
    force,
    force_error=None,
    *,
    criterion="incubation",
    load="remote_point_force",
    us=None,
    params=None,
    with_curve: bool = True,
    lattice=None,
    keep_non_admissible: bool = False,
    where=None,
    component=None,
):
    """Fit the criterion's free parameter (and u_s unless given) to measured (v, F/k) pairs
    on ``lattice`` (default Slepyan's chain; v is the absolute speed, in units of v_c).

    Returns ``(FitResult, curve or None)``; the curve (``curve``) on speeds spanning the data,
    used for the one-to-one check and the plot. ``keep_non_admissible``: fit every point, also
    those the criterion does not admit at the fitted parameter; ``where(i)`` names point i in
    error messages. ``component``: on a lattice with several forces (``load_components``)
    the one the forces are of (default the first, ``load_component``).
    """

    lat = as_lattice(lattice)
    lat = default_lattice() if lat is None else lat
    v, F, err = _validate_data(speed, force, force_error, lat, where)
    if us is not None:
        us = as_positive_scalar(us, "us", "lattice spacings")
    model = FitModel(criterion, v, load, fixed=params, lattice=lat, component=component)
    res = model.fit_data(F, err, us, keep_non_admissible=keep_non_admissible)
    extra = _warn_repeated_rows(v, F, err)
    cv = None
    if with_curve:
        cv = curve(res, curve_speeds(v, lattice=lat), lattice=lat)
        extra += one_to_one_warnings(F, cv)
    if extra:
        res = FitResult(**{**res.__dict__, "warnings": res.warnings + extra})
    return res, cv


def read_force_speed_csv(path, *, with_lines: bool = False):
    """(speed, force, force_error or None) from a CSV with a header naming the columns (and,
    ``with_lines``, the line number of each data row).

    UTF-8 with or without a byte-order mark (what spreadsheets write); every value must be a
    finite number, and every problem names the file and its line."""
    import csv
    from pathlib import Path

    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")  # a spreadsheet's BOM is not part of the header
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read {p}: {exc}") from None
    lines = [(n, r) for n, r in enumerate(csv.reader(text.splitlines()), start=1)]
    rows = [(n, r) for n, r in lines if any(c.strip() for c in r)]
    if not rows:
        raise ValueError(f"{p} is empty: expected a header 'speed,force[,force_error]' and rows")
    header = [c.strip().lower() for c in rows[0][1]]
    if not any(h in ("speed", "force") for h in header):
        raise ValueError(
            f"{p}: the first line must be a header naming the columns speed, force "
            f"[, force_error]; got {rows[0][1]}"
        )
    for need in ("speed", "force"):
        if need not in header:
            raise ValueError(f"{p}: missing column {need!r} (header {header})")
    idx = {h: i for i, h in enumerate(header)}
    names = [c for c in ("speed", "force", "force_error") if c in idx]
    cols: dict[str, list[float]] = {c: [] for c in names}
    numbers = []
    for lineno, r in rows[1:]:
        numbers.append(lineno)
        if len(r) != len(header):
            raise ValueError(f"{p}, line {lineno}: {len(r)} fields, the header has {len(header)}")
        for name in names:
            cell = r[idx[name]].strip()
            try:
                x = float(cell)
            except ValueError:
                raise ValueError(f"{p}, line {lineno}: {name} = {cell!r} is not a number") from None
            if not math.isfinite(x):
                raise ValueError(f"{p}, line {lineno}: {name} = {cell!r} is not a finite number")
            cols[name].append(x)
    if not cols["speed"]:
        raise ValueError(f"{p} has a header but no data rows")
    err = np.array(cols["force_error"]) if "force_error" in idx else None
    out = (np.array(cols["speed"]), np.array(cols["force"]), err)
    return (*out, numbers) if with_lines else out

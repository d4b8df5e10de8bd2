"""Real and complex roots of a lattice's dispersion factors, found without sampling f.

Each factor is f(k) = Omega^2(k) - v^2 k^2 with Omega^2 even and 2 pi-periodic (atlas.lattices.base
.Branch). Its second derivative f'' = (Omega^2)'' - 2 v^2 is periodic, so its zeros in one
period (``Branch.curvature_zeros``, closed form for the chain's branches) give them all; f' is
monotone between consecutive ones, so each such piece brackets at most one root of f' (an
extremum of f); f is monotone between consecutive extrema, so each piece brackets at most one
root of f. Every real root is found exactly once, and close pairs cannot hide.

Causality (physics.md): v k -> v k - i0, i.e. f -> f + i0 k. A positive real root r moves to
the half plane of sign s = -sign(f'(r)): s = +1 (upper) for a branch slower than v at r (group
velocity c_g < v), s = -1 (lower) for a faster one. +r and -r move to the same half plane. For a
numerator factor an upper root is a wave behind the tip; for a denominator factor a lower root
is a wave ahead.

Complex roots close to the real axis sit next to the extrema k_c where f does not cross zero
(f(k_c) f''(k_c) > 0), at k_c + i sqrt(2 f/f'') to second order, refined by Newton's method on
the branch's analytic continuation; the non-acoustic factors' extremum at k = 0 gives a pair of
imaginary roots +-iy. Units: k in 1/spacing, v in units of v_c.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

try:  # scipy's compiled Brent loop itself (brentq less its argument checks and NaN guard)
    from scipy.optimize._zeros import _brentq as _brentq_c
except ImportError:  # pragma: no cover - a scipy without it: brentq
    _brentq_c = None

__all__ = [
    "ComplexRoots",
    "LatticeRoots",
    "NO_COMPLEX_ROOTS",
    "complex_roots_near_axis",
    "critical_points",
    "imaginary_roots",
    "lattice_real_roots",
    "periodic_zeros",
]


def periodic_zeros(fn, n: int = 2048) -> np.ndarray:
    """Zeros in [0, 2 pi) of a smooth 2 pi-periodic function (sign changes on n points, refined
    by brentq). A tangential pair of zeros closer than 2 pi/n may be missed; for f'' this only
    means one bracket of f' holds two close extrema of f, which its sign test then misses only
    if f' itself has a pair of roots there (a pair of extrema closer than 2 pi/n)."""
    k = np.linspace(0.0, 2.0 * np.pi, n + 1)
    vals = fn(k)
    out = [float(k[i]) for i in np.flatnonzero(vals[:-1] == 0.0)]
    for i in np.flatnonzero(vals[:-1] * vals[1:] < 0.0):
        out.append(
            brentq(lambda x: float(fn(np.array([x]))[0]), k[i], k[i + 1], xtol=1e-15, rtol=1e-15)
        )
    return np.array(sorted(out))


def critical_points(branch, v: float, k_max: float) -> np.ndarray:
    """Positive roots of f'(k) = (Omega^2)' - 2 v^2 k below k_max (the extrema of f), sorted.

    f' is monotone between consecutive zeros of the periodic f'' (``curvature_zeros``), so each
    piece holds at most one root. Beyond k = max|(Omega^2)'|/(2 v^2) there are none.
    """
    zeros = branch.curvature_zeros(v)
    reach = min(k_max, _max_slope(branch) / (2.0 * v * v) + 1e-9)
    n_per = int(math.ceil(reach / (2.0 * np.pi))) + 1
    pts = (
        (2.0 * np.pi * np.arange(n_per)[:, None] + zeros[None, :]).ravel()
        if zeros.size
        else np.zeros(0)
    )
    pts = np.concatenate([[1e-12], pts[(pts > 1e-12) & (pts < reach)], [reach]])
    pts = np.unique(pts)
    vals = np.asarray(branch.df(pts, v), dtype=float)
    change = np.flatnonzero(vals[:-1] * vals[1:] < 0.0)
    return _refine_brackets(
        lambda k: branch.df(k, v),
        pts[change],
        pts[change + 1],
        vals[change],
        vals[change + 1],
        _scalar(branch, "df_scalar", v),
    )


def _scalar(branch, name: str, v: float):
    """k -> branch.<name>(k, v) (a scalar form of f or f', the same doubles as the vectorised
    one at one point), or None where the branch has none."""
    fn = getattr(branch, name, None)
    return None if fn is None else (lambda k: fn(k, v))


_SLOPES: dict = {}


def _max_slope(branch) -> float:
    """max |(Omega^2)'| over a period (sampled, with a margin), cached per derivative key."""
    key = branch.derivative_key
    if key not in _SLOPES:
        k = np.linspace(0.0, 2.0 * np.pi, 4097)
        _SLOPES[key] = 1.01 * float(np.max(np.abs(branch.domega2(k)))) + 1e-12
    return _SLOPES[key]


#: from this many brackets on, the vectorised _brentq_many beats one scipy brentq per bracket
#: (measured on Slepyan's chain: 10 brackets 0.6 ms scalar vs 1.3 ms vectorised, ~300
#: brackets 22 ms vs 8.7 ms); both give the same roots bit for bit
_MANY_BRACKETS = 32


def _roots_between(f, pts: np.ndarray, f_scalar=None) -> np.ndarray:
    """The zeros of the vectorised f between consecutive points pts (a zero on a point kept,
    a sign change refined by scipy's brentq, or by ``_brentq_many`` for many brackets: the same
    roots bit for bit, all brackets at once; ``f_scalar``: f at one float, for brentq)."""
    pts = np.asarray(pts, dtype=float)
    vals = np.asarray(f(pts), dtype=float)
    a, b, fa, fb = pts[:-1], pts[1:], vals[:-1], vals[1:]
    on_point = fa == 0.0
    change = ~on_point & (fa * fb < 0.0)
    out = np.empty(a.size)
    out[on_point] = a[on_point]
    out[change] = _refine_brackets(f, a[change], b[change], fa[change], fb[change], f_scalar)
    return out[on_point | change]


def _refine_brackets(f, a, b, fa, fb, f_scalar=None) -> np.ndarray:
    """The root of the vectorised f in each bracket [a_i, b_i] (fa, fb: f there, of opposite
    signs) to 1e-15: scipy's brentq per bracket (on ``f_scalar`` if given: f at one float,
    the same doubles), or ``_brentq_many`` from _MANY_BRACKETS on (the same roots bit for
    bit)."""
    if a.size >= _MANY_BRACKETS:
        return _brentq_many(f, a, b, fa, fb, 1e-15, 1e-15)
    if f_scalar is not None and _brentq_c is not None:
        return np.array(
            [_brent_scalar(f_scalar, float(lo), float(hi)) for lo, hi in zip(a, b, strict=True)]
        )
    fs = f_scalar if f_scalar is not None else (lambda k: float(f(k)))
    return np.array(
        [
            brentq(fs, float(lo), float(hi), xtol=1e-15, rtol=1e-15)
            for lo, hi in zip(a, b, strict=True)
        ],
        dtype=float,
    )


def _brent_scalar(fs, lo: float, hi: float) -> float:
    """brentq(fs, lo, hi, xtol=rtol=1e-15) by scipy's compiled loop called directly: the same
    iteration and root bit for bit, without brentq's Python wrapper, whose NaN guard costs a
    Python call per evaluation (~0.17 ms of a solve at v = 0.1). The loop itself does not see
    a NaN (it returns a point next to it): fs is a branch's scalar form, whose math functions
    raise where NumPy's would give NaN, and a root where fs is not finite, or a loop that fails,
    goes to brentq itself, which raises its own error. The loop is private to SciPy: a SciPy
    whose loop takes other arguments (TypeError) goes to brentq as well."""
    try:
        root = float(_brentq_c(fs, lo, hi, 1e-15, 1e-15, 100, (), False, True))
        ok = math.isfinite(root) and math.isfinite(fs(root))
    except (RuntimeError, ValueError, TypeError):
        ok = False
    return root if ok else brentq(fs, lo, hi, xtol=1e-15, rtol=1e-15)


def _brentq_many(
    f,
    xa: np.ndarray,
    xb: np.ndarray,
    fa: np.ndarray,
    fb: np.ndarray,
    xtol: float,
    rtol: float,
    maxiter: int = 100,
) -> np.ndarray:
    """Roots of f in the brackets [xa_i, xb_i] (f(xa) = fa, f(xb) = fb of opposite signs, none
    zero), all brackets at once: scipy.optimize.brentq's iteration (scipy/optimize/Zeros/
    brentq.c) with its floating-point operations in its order, bracket by bracket, so each root
    equals brentq's bit for bit, but one call of the vectorised f per iteration for all the
    brackets still running instead of one Python call per evaluation and bracket."""
    xpre, xcur = np.array(xa, dtype=float), np.array(xb, dtype=float)
    fpre, fcur = np.array(fa, dtype=float), np.array(fb, dtype=float)
    n = xpre.size
    xblk, fblk = np.zeros(n), np.zeros(n)
    spre, scur = np.zeros(n), np.zeros(n)
    out = np.full(n, np.nan)
    live = np.arange(n)
    for _ in range(maxiter):
        # the current point and the previous one on opposite sides: the previous is the block
        flip = (fpre != 0) & (fcur != 0) & (np.signbit(fpre) != np.signbit(fcur))
        xblk = np.where(flip, xpre, xblk)
        fblk = np.where(flip, fpre, fblk)
        spre = np.where(flip, xcur - xpre, spre)
        scur = np.where(flip, spre, scur)
        # keep the best estimate in xcur
        swap = np.abs(fblk) < np.abs(fcur)
        xpre, xcur, xblk = (
            np.where(swap, xcur, xpre),
            np.where(swap, xblk, xcur),
            np.where(swap, xcur, xblk),
        )
        fpre, fcur, fblk = (
            np.where(swap, fcur, fpre),
            np.where(swap, fblk, fcur),
            np.where(swap, fcur, fblk),
        )
        delta = (xtol + rtol * np.abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        done = (fcur == 0) | (np.abs(sbis) < delta)
        if np.any(done):
            out[live[done]] = xcur[done]
            keep = ~done
            live = live[keep]
            if not live.size:
                return out
            xpre, xcur, xblk = xpre[keep], xcur[keep], xblk[keep]
            fpre, fcur, fblk = fpre[keep], fcur[keep], fblk[keep]
            spre, scur, delta, sbis = spre[keep], scur[keep], delta[keep], sbis[keep]
        with np.errstate(divide="ignore", invalid="ignore"):
            trial = (np.abs(spre) > delta) & (np.abs(fcur) < np.abs(fpre))
            # interpolate (secant) where xpre == xblk, else inverse quadratic extrapolation
            s_int = -fcur * (xcur - xpre) / (fcur - fpre)
            dpre = (fpre - fcur) / (xpre - xcur)
            dblk = (fblk - fcur) / (xblk - xcur)
            s_ext = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
        stry = np.where(xpre == xblk, s_int, s_ext)
        accept = trial & (2 * np.abs(stry) < np.minimum(np.abs(spre), 3 * np.abs(sbis) - delta))
        spre, scur = np.where(accept, scur, sbis), np.where(accept, stry, sbis)
        xpre, fpre = xcur, fcur
        step = np.where(np.abs(scur) > delta, scur, np.where(sbis > 0, delta, -delta))
        xcur = xcur + step
        fcur = np.asarray(f(xcur), dtype=float)
    raise RuntimeError(f"brentq: {live.size} brackets not converged in {maxiter} iterations")


@dataclass(frozen=True, eq=False)
class LatticeRoots:
    """Positive real roots of every factor of a lattice's kernel at one speed.

    r : the roots (sorted per factor); e : +1 (numerator factor) or -1 (denominator); side : +1
    upper half plane (causality), -1 lower; factor : index into ``lattice.factors``.
    ext_k, ext_f, ext_f2, ext_factor : every extremum k_c >= 0 of every factor with f(k_c) and
    f''(k_c) (k = 0 for the non-acoustic factors), for the distance of complex roots.
    """

    v: float
    r: np.ndarray
    e: np.ndarray
    side: np.ndarray
    factor: np.ndarray
    ext_k: np.ndarray
    ext_f: np.ndarray
    ext_f2: np.ndarray
    ext_factor: np.ndarray
    lattice: object = None

    def _sel(self, e: int, side: int | None = None) -> np.ndarray:
        m = self.e == e
        if side is not None:
            m &= self.side == side
        return self.r[m]

    @property
    def h_roots(self) -> np.ndarray:
        """Roots of the numerator factors (the broken lattice; h for the chain)."""
        return self._sel(1)

    @property
    def g_roots(self) -> np.ndarray:
        """Roots of the denominator factors (the intact lattice; g for the chain)."""
        return self._sel(-1)

    @property
    def h_side(self) -> np.ndarray:
        return self.side[self.e == 1]

    @property
    def g_side(self) -> np.ndarray:
        return self.side[self.e == -1]

    @property
    def waves_behind(self) -> np.ndarray:
        """Wavenumbers of the non-decaying waves behind the tip (upper numerator roots)."""
        return self._sel(1, 1)

    @property
    def waves_ahead(self) -> np.ndarray:
        """Wavenumbers of the non-decaying waves ahead of the tip (lower denominator roots)."""
        return self._sel(-1, -1)

    @property
    def index(self) -> float:
        """sum_lower e - sum_upper e (zero: the factorisation L0 = L0+ L0- exists)."""
        return float(np.sum(self.e[self.side < 0]) - np.sum(self.e[self.side > 0]))

    def tangency_distance(self) -> float:
        """Smallest distance of a near-double root from the real axis or from its partner.

        At an extremum k_c > 0 of f that does not cross zero, the nearby complex pair sits at
        Im k ~ sqrt(2 |f(k_c)|/|f''(k_c)|); where it does cross zero the two real roots are
        2 sqrt(2 |f(k_c)|/|f''(k_c)|) apart. Either way this length sets how finely the
        kernel must be resolved.
        """
        sel = self.ext_k > 0
        if not np.any(sel):
            return np.inf
        f2 = np.maximum(np.abs(self.ext_f2[sel]), 1e-300)
        return float(np.min(np.sqrt(2.0 * np.abs(self.ext_f[sel]) / f2)))


def lattice_real_roots(lattice, v: float) -> LatticeRoots:
    """All positive real roots of every factor of ``lattice`` at speed v, with sides."""
    k_max = lattice.root_bound(v) + np.pi
    crit_cache: dict = {}
    rs, es, sides, idx = [], [], [], []
    ek, ef, ef2, eidx = [], [], [], []
    for j, (b, e) in enumerate(lattice.factors):
        key = b.derivative_key
        if key not in crit_cache:
            crit_cache[key] = critical_points(b, v, k_max)
        crit = crit_cache[key]
        pts = np.concatenate([[1e-8], crit, [k_max]])
        rr = _roots_between(lambda k, b=b: b.f(k, v), pts, _scalar(b, "f_scalar", v))
        rs.append(rr)
        es.append(np.full(rr.size, e))
        sides.append(-np.sign(b.df(rr, v)).astype(int))
        idx.append(np.full(rr.size, j))
        kc = crit if b.acoustic else np.concatenate([[0.0], crit])
        ek.append(kc)
        ef.append(b.f(kc, v))
        ef2.append(b.d2f(kc, v))
        eidx.append(np.full(kc.size, j))
    cat = np.concatenate
    return LatticeRoots(
        v=v,
        r=cat(rs),
        e=cat(es).astype(int),
        side=cat(sides).astype(int),
        factor=cat(idx).astype(int),
        ext_k=cat(ek),
        ext_f=cat(ef),
        ext_f2=cat(ef2),
        ext_factor=cat(eidx).astype(int),
        lattice=lattice,
    )


# ---------------------------------------------------------------------------------------------
# complex roots near the real axis
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ComplexRoots:
    """Complex roots factored out of S exactly (like the real roots).

    z : for a quadruple (+-z, +-conj z) its member in the first quadrant; for an imaginary pair
        (+-iy) the member iy (``imaginary`` True);
    e : the factor's exponent (+1 numerator, -1 denominator); factor : index into
        ``lattice.factors``.
    """

    z: np.ndarray
    e: np.ndarray
    factor: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    imaginary: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))

    @property
    def size(self) -> int:
        return int(self.z.size)

    def members(self, side: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(zeta, e, factor) of the roots in the upper (side = +1) or lower (-1) half plane:
        a quadruple has z, -conj z above and conj z, -z below; an imaginary pair iy above and
        -iy below."""
        zs, es, fs = [], [], []
        for z, e, f, im in zip(self.z, self.e, self.factor, self.imaginary, strict=True):
            if im:
                pts = [z] if side > 0 else [-z]
            else:
                pts = [z, -np.conj(z)] if side > 0 else [np.conj(z), -z]
            zs += pts
            es += [e] * len(pts)
            fs += [f] * len(pts)
        return np.array(zs, dtype=complex), np.array(es, dtype=float), np.array(fs, dtype=int)


NO_COMPLEX_ROOTS = ComplexRoots(np.zeros(0, dtype=complex), np.zeros(0))


def _newton(branch, v: float, z0: np.ndarray, scale: np.ndarray, max_iter: int = 60):
    """Newton's method on f = Omega^2 - v^2 z^2 of ``branch`` from every start z0 at once; per
    start the iterate with the smallest |f| and whether |f| < 1e-13 scale.

    Near a double root the attainable accuracy of z is limited by rounding (|f| ~ 1e-16 scale
    over |f'| ~ 2 Im z |f''|), so no step-size criterion: the best residual decides.
    """
    if np.size(z0) == 1 and hasattr(branch, "f_complex_scalar"):
        best1, ok1 = _newton_scalar(branch, v, complex(np.ravel(z0)[0]), float(np.ravel(scale)[0]))
        return np.array([best1]), np.array([ok1])
    z = np.array(z0, dtype=complex)
    best = z.copy()
    best_f = np.full(z.shape, np.inf)
    done = np.zeros(z.shape, dtype=bool)
    for _ in range(max_iter):
        fz, dz = branch.f_complex(z, v), branch.df(z, v)
        a = np.abs(fz)
        better = a < best_f
        best[better], best_f[better] = z[better], a[better]
        done |= (dz == 0) | (best_f < 1e-16 * scale)
        if np.all(done):
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(done, z, z - fz / np.where(dz == 0, 1.0, dz))
    return best, best_f < 1e-13 * scale


def _newton_scalar(branch, v: float, z: complex, scale: float, max_iter: int = 60):
    """``_newton`` from one start in scalar complex arithmetic (the imaginary pairs: one start
    per factor), by the branch's ``f_complex_scalar`` and ``df_complex_scalar``: the same
    iteration without a NumPy call per operation (~10x less overhead)."""
    best, best_f = z, math.inf
    for _ in range(max_iter):
        try:
            fz, dz = branch.f_complex_scalar(z, v), branch.df_complex_scalar(z, v)
        except OverflowError:  # an iterate far off the axis (NumPy: inf, never a better one)
            break
        a = abs(fz)
        if a < best_f:
            best, best_f = z, a
        if dz == 0 or best_f < 1e-16 * scale:
            break
        z = z - fz / dz
    return best, best_f < 1e-13 * scale


def complex_roots_near_axis(roots: LatticeRoots, max_distance: float = 1.0) -> ComplexRoots:
    """Quadruples of complex roots within ~max_distance of the real axis, by Newton's method.

    Next to an extremum k_c > 0 with f(k_c) f''(k_c) > 0, f = f(k_c) + f''(k_c) (k - k_c)^2/2
    vanishes at k_c + i sqrt(2 f/f''), the Newton start. A start that does not converge to a
    root within pi/2 of k_c (in real part) is dropped; such a root is then far from the axis.
    Only factors whose branch supplies its complex continuation take part.
    """
    lat, v = roots.lattice, roots.v
    out_z, out_e, out_f = [], [], []
    for j, (b, ej) in enumerate(lat.factors):
        if not b.complex_ok:
            continue
        k, fc, f2c = (x[roots.ext_factor == j] for x in (roots.ext_k, roots.ext_f, roots.ext_f2))
        sel = (k > 0.0) & (fc * f2c > 0.0)
        d0 = np.sqrt(np.where(sel, 2.0 * fc / np.where(f2c == 0, 1.0, f2c), 0.0))
        sel &= d0 <= max_distance
        if not np.any(sel):
            continue
        kc = k[sel]
        z, ok = _newton(b, v, kc + 1j * d0[sel], b.omega2_max + 1.0 + (v * kc) ** 2)
        keep = ok & (np.abs(z.real - kc) <= 0.5 * np.pi) & (z.imag > 0.0)
        for zz in z[keep]:
            zz = complex(zz.real, abs(zz.imag))
            if any(
                abs(zz - w) < 1e-9 * abs(zz) for w, f in zip(out_z, out_f, strict=True) if f == j
            ):
                continue
            out_z.append(zz)
            out_e.append(float(ej))
            out_f.append(j)
    if not out_z:
        return NO_COMPLEX_ROOTS
    return ComplexRoots(
        np.array(out_z, dtype=complex),
        np.array(out_e, dtype=float),
        np.array(out_f, dtype=int),
        np.zeros(len(out_z), dtype=bool),
    )


def imaginary_roots(roots: LatticeRoots, cap: float = 2.0) -> ComplexRoots:
    """The pairs +-iy of the non-acoustic factors (branches with their complex continuation
    only) whose second-order estimate y0 = sqrt(2 f(0)/f''(0)) is below ``cap``: f(iy) =
    Omega^2(iy) + v^2 y^2 is real and f' odd, so Newton's method from i y0 stays on the
    imaginary axis; where it does not converge, the root is bracketed from y0 and refined."""
    lat, v = roots.lattice, roots.v
    out_z, out_e, out_f = [], [], []
    for kc, fc, f2c, j in zip(
        roots.ext_k, roots.ext_f, roots.ext_f2, roots.ext_factor, strict=True
    ):
        b, ej = lat.factors[j]
        if kc != 0.0 or not b.complex_ok or fc * f2c <= 0.0:
            continue
        y0 = math.sqrt(2.0 * fc / f2c)
        if y0 > cap:
            continue
        z, ok = _newton(b, v, np.array([1j * y0]), np.array([b.omega2_max + 1.0]))
        if ok[0] and abs(z[0].real) <= 1e-12 and z[0].imag > 0.0:
            y = float(z[0].imag)
        else:

            def g(y, b=b):
                return float(np.real(b.f_complex(1j * y, v)))

            hi = y0
            while g(hi) * fc > 0.0 and hi < 2.0 * cap:
                hi *= 1.5
            if g(hi) * fc > 0.0:
                continue  # no root below 2 cap: far from the axis
            y = brentq(g, 0.0, hi, xtol=1e-15, rtol=1e-15)
        out_z.append(1j * y)
        out_e.append(float(ej))
        out_f.append(int(j))
    if not out_z:
        return NO_COMPLEX_ROOTS
    return ComplexRoots(
        np.array(out_z, dtype=complex),
        np.array(out_e, dtype=float),
        np.array(out_f, dtype=int),
        np.ones(len(out_z), dtype=bool),
    )


def select(c: ComplexRoots, keep: np.ndarray) -> ComplexRoots:
    if not np.any(keep):
        return NO_COMPLEX_ROOTS
    return ComplexRoots(c.z[keep], c.e[keep], c.factor[keep], c.imaginary[keep])


def merge(a: ComplexRoots, b: ComplexRoots) -> ComplexRoots:
    if not a.size:
        return b
    if not b.size:
        return a
    return ComplexRoots(
        np.concatenate([a.z, b.z]),
        np.concatenate([a.e, b.e]),
        np.concatenate([a.factor, b.factor]),
        np.concatenate([a.imaginary, b.imaginary]),
    )

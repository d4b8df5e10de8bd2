"""Wiener-Hopf solution of the steady crack in any lattice of the protocol (atlas.lattices.base).

Notation (physics.md, paper eq:orig): W(k) = int w exp(i k eta) d eta = W+ + W- for the bond
elongation w (w0 = w(0) = 1), kernel L = prod_num f / prod_den f (f = Omega_f^2 - v^2 k^2),
L = [(0-ik)/(1-ik)] [(0+ik)/(1+ik)] L0, L0 = L (1+k^2)/k^2 -> 1, L0 = L0+ L0-. Then

    W+(k) = L0+(k)/(1 - i k),     U_a(k) = M_a(k) W+(k),   M_a = P_a(k)/prod_num f(k)     (1)

for every component u_a (the lattice's ``component_numerator`` P_a; for the bond elongation w
itself M = 1 - 1/L: Slepyan's chain has P = -1, U = -W+/h). So one boundary value, L0+ on the
real axis, gives every profile.

Factorisation route (physics.md): L0 = S T with T an exact rational product over the real roots
(and the complex roots factored out, below),

    T(k) = prod_j ((k^2 - r_j^2)/(k^2 + 1))^e_j ,   e = +1 numerator factors, -1 denominator,

split as T+ = prod_{lower} ((k - zeta)/(k + i))^e and T- = prod_{upper} ((k - zeta)/(k - i))^e
over the roots zeta in each half plane (exact because sum_lower e = sum_upper e: the index of L
is zero, checked at run time). S is smooth, positive and even; ln S+ is its projection onto
eta > 0 of the inverse transform, computed by FFT after removing the analytic tail
a2/(k^2+l^2) + b4/(k^2+l^2)^2 (+ c6/(..)^3, which zeroes sigma(0)) whose projection is known in
closed form (a2, b4 from the lattice's tail coefficients and the roots' moments).

The profile is then the inverse transform of (1) with every real singularity removed
analytically: each real pole p (waves behind: upper roots of numerator factors; waves ahead:
lower roots of denominator factors) by the exactly transformable term
i R exp(-i p eta) H(-eta) (1 - e^{beta eta})^m (or its mirror ahead), the double pole at k = 0 by
the far field (C - B eta) H(-eta) (1 - e^{beta eta})^m, and the derivative jumps of orders 2 to
MAX_JUMP = 7 at the integers by one-sided bumps H(y) e^{-y} P(y), y = (eta - c)/ell. Their
sizes follow from the lattice's equations (``EquationSystem.jump_table``) and the one-sided tip
values w^(n)(0+): for a one-component lattice (the chain family) from its equation at 0+, which
reads w at the stencil's offsets; otherwise (rows, chains) read off the inverted remainder at
eta = 0, two orders per round. The remainder then decays like k^-9 asymptotically and is
inverted by FFT on a grid whose Nyquist wavenumber is at least 48/v; `error_estimate` is the
neglected spectral tail plus the aliasing at the period, or the residual |w(0) - 1| of the
normalisation where that is larger (near the sound speed); above REFUSED_ERROR = 1e-3 the
profile is refused (AccuracyError).

Complex roots. Roots off the real axis make S vary on the scale of their distance d from it
and the FFT period grows like 1/d. Where the lattice's branches supply their complex
continuation (``Branch.complex_ok``), the imaginary roots +-iy of the non-acoustic factors with
y < IMAGINARY_SPLIT (the strip's slow column modes), and at low speeds (v/c <
Resolution.low_speed: ~0.6/v real roots and ~0.3/v tangencies) the complex quadruples within
about 1 of the axis, are factored out of S exactly as well and their poles subtracted as
decaying quasi-waves; S is then smooth on the scale 1, the period stays 128 and a Nyquist
wavenumber of 32/v suffices (with sigma''(0) zeroed as well, see `Resolution`). A lattice
without them keeps LOW_SPEED_FRACTION c as its lowest speed.

All lengths in lattice spacings, speeds in units of v_c, profiles normalised by w0.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import threading
import warnings
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from math import comb, factorial

import numpy as np
import scipy.fft

from atlas.core.blas import one_blas_thread
from atlas.core.errors import AccuracyError, SolverError
from atlas.core.validation import as_derivative_order
from atlas.lattices import trig
from atlas.lattices.base import Lattice
from atlas.lattices.chain import CHAIN
from atlas.lattices.roots import (
    NO_COMPLEX_ROOTS,
    ComplexRoots,
    LatticeRoots,
    complex_roots_near_axis,
    imaginary_roots,
    merge,
    select,
)

__all__ = [
    "AccuracyWarning",
    "AnalyticParts",
    "DEFAULT_RESOLUTION",
    "Resolution",
    "SteadyState",
    "component_state",
    "steady_state",
    "strip_row",
]


class AccuracyWarning(UserWarning):
    """The requested accuracy could not be guaranteed (e.g. near a double root)."""


def _kernels():
    """The compiled loops of the solve (atlas.solver._compiled), imported on first use."""
    # lazy: numba's import (~0.3 s) is paid by the first solve, never by the command line's
    # start-up, which imports this module's package for its names only
    from atlas.solver import _compiled

    return _compiled


@dataclass(frozen=True)
class Resolution:
    """Numerical settings of the transform (all defaults give |error in w| < 1e-6).

    xi_min: smallest Nyquist wavenumber of the FFT grid.
    k_over_v: the Nyquist wavenumber is at least k_over_v / v (the profile's finest scale is
        ~ v: roots of g reach sqrt(5)/v and the tail decays like (v k)^-4).
    period_min: smallest FFT period in eta (lattice spacings).
    decay_periods: the period is at least 40 + decay_periods / d, d the distance of the
        nearest complex root from the real axis: the inverse transform of ln S decays like
        e^{-d |eta|} from eta = 0 and wraps at half the period, so its aliasing is
        < e^{-decay_periods/2} (20 gave 5e-6 errors at v = 0.1565, d = 0.095).
        chain(gamma, beta) other than Slepyan's chain uses 0.6 decay_periods where d >= 0.25,
        and xi_min/2 at v >= 0.5 (CHAIN_FAMILY_* below, measured there; Slepyan's chain and
        the strip: as here).
    max_points: cap on the FFT length; beyond it an AccuracyWarning states the estimated error.
    beta, order: rate and order of the smooth cut-off (1 - e^{-beta |eta|})^order used in the
        analytic subtraction terms.
    keep: half-width of the eta range in which the remainder is stored, at most 0.45 period
        (beyond it, it is below the estimated aliasing error and is dropped).
    low_speed, complex_split_distance, low_k_over_v: below the speed `low_speed` the complex
        roots of h and g within about `complex_split_distance` of the real axis are factored
        out of S exactly (like the real roots) and their poles subtracted (decaying
        quasi-waves), so the period no longer grows like 1/d near the many tangencies of low
        speeds (v < 0.02 has ~0.3/v of them) and S is smooth enough for a Nyquist wavenumber
        of low_k_over_v / v (measured at v = 0.01: 32/v is within 1.2e-7 of 96/v, 16/v
        within 1.9e-6). Above it the arithmetic is today's, unchanged.
    """

    xi_min: float = 256.0
    k_over_v: float = 48.0
    period_min: float = 128.0
    decay_periods: float = 40.0
    max_points: int = 2**22
    beta: float = 1.0
    order: int = 6
    keep: float = 128.0
    low_speed: float = 0.02
    complex_split_distance: float = 1.0
    low_k_over_v: float = 32.0

    def __post_init__(self) -> None:
        as_resolution(self)  # every setting finite and > 0: a bad one fails here, not in the FFT

    def scaled(self, factor: float) -> Resolution:
        """A finer (factor > 1) or coarser grid, for convergence studies."""
        return Resolution(
            xi_min=self.xi_min * factor,
            k_over_v=self.k_over_v * factor,
            period_min=self.period_min * factor,
            decay_periods=self.decay_periods * factor,
            max_points=self.max_points * max(1, int(np.ceil(factor**2))),
            beta=self.beta,
            order=self.order,
            keep=self.keep,
            low_speed=self.low_speed,
            complex_split_distance=self.complex_split_distance,
            low_k_over_v=self.low_k_over_v * factor,
        )


def as_resolution(res, name: str = "resolution"):
    """An ``atlas.Resolution`` whose settings are finite and positive (order an integer >= 1)."""
    if not isinstance(res, Resolution):
        raise ValueError(f"{name} must be an atlas.Resolution, got {type(res).__name__}")
    for key in ("xi_min", "k_over_v", "period_min", "decay_periods", "beta", "keep"):
        val = getattr(res, key)
        if (
            isinstance(val, bool)
            or not isinstance(val, int | float)
            or not val > 0
            or not np.isfinite(val)
        ):
            raise ValueError(f"{name}.{key} must be a finite number > 0, got {val!r}")
    for key in ("max_points", "order"):
        val = getattr(res, key)
        if isinstance(val, bool) or not isinstance(val, int | np.integer) or val < 1:
            raise ValueError(f"{name}.{key} must be an integer >= 1, got {val!r}")
    return res


DEFAULT_RESOLUTION = Resolution()


@dataclass(frozen=True)
class Pole:
    """A pole of U: a non-decaying wave exp(-i p eta) behind (side=+1) or ahead (-1) for real p,
    a decaying quasi-wave for complex p. ``mirrored``: its partner -conj(p) (residue -conj(R))
    is listed too, so the analytic sum takes 2 Re of the Re p >= 0 member; an imaginary pole
    (p = -conj p) is its own partner and counts once."""

    p: complex
    residue: complex  # residue of U at p (w0 = 1)
    side: int
    mirrored: bool = True


@dataclass(frozen=True, eq=False)
class AnalyticParts:
    """The analytically subtracted parts of the profile: waves, far field, derivative jumps.

    poles: the real poles (waves); B, C: far field u ~ C - B eta behind; beta, order: the
    cut-off (1 - e^{-beta |eta|})^order; bumps: (centre c, coefficients a_n of y^n, scale ell),
    y = (eta - c)/ell, each H(y) e^{-y} P(y). Used alone while the remainder is not yet known.
    """

    poles: tuple[Pole, ...]
    B: float
    C: float
    beta: float
    order: int
    bumps: tuple
    #: complex poles next to the real axis (the complex roots factored out of S): decaying
    #: quasi-waves e^{-i p eta}, Im p > 0 behind, < 0 ahead; subtracted like the waves
    quasi_poles: tuple[Pole, ...] = field(default=(), kw_only=True)

    # ---- analytic parts -------------------------------------------------------------
    @cached_property
    def _packed(self) -> _PackedParts:
        return _pack_parts(self)

    def _parts_args(self, bump_order: int) -> tuple:
        """The compiled loops' arguments after eta (and the derivative): order and beta of the
        cut-off, the packed poles, the far field's B and C, and the bumps with the coefficients
        of their ``bump_order``-th derivative (``_PackedParts``)."""
        pk = self._packed
        return (
            int(self.order),
            float(self.beta),
            pk.p,
            pk.amp,
            pk.side,
            float(self.B),
            float(self.C),
            pk.bump_c,
            pk.bump_q(bump_order),
            pk.bump_ell,
        )

    def analytic(self, eta: np.ndarray, derivative: int = 0) -> np.ndarray:
        """Sum of the analytically subtracted parts (waves, far field, tip jumps) at eta.

        Each wave is +-i R e^{-ip eta} g(eta) with the cut-off g = (1 - E)^m, E = e^{beta eta}
        behind (e^{-beta eta} ahead): the binomial sum of the k-space terms collapses to it.
        The poles come in pairs +-p with R(-p) = -conj(R(p)) (u is real), so each pair is
        2 Re of its p > 0 member (an imaginary pole alone: Re of itself). The bumps add
        H(y) e^{-y} P(y), y = (eta - c)/ell. One compiled pass over eta
        (``_compiled.analytic_parts``). ``derivative``: 0..3 (the jump iteration needs order
        3 at the stencil offsets; ValueError otherwise).
        """
        derivative = as_derivative_order(derivative, (0, 1, 2, 3))
        eta = np.asarray(eta, dtype=float)
        flat = np.ascontiguousarray(eta.ravel())
        out = _kernels().analytic_parts(flat, int(derivative), *self._parts_args(int(derivative)))
        return out.reshape(eta.shape)

    def analytic_orders(self, eta: np.ndarray, n_orders: int) -> np.ndarray:
        """``analytic`` of the derivatives 0..n_orders-1 (n_orders <= 4) at the points eta (1-D),
        rows (n_orders, len(eta)): one compiled call (``_compiled.analytic_parts_orders``), the
        same doubles as n_orders calls of ``analytic``."""
        if not 1 <= n_orders <= 4:
            raise ValueError(f"n_orders must be 1..4 (derivatives 0..3), got {n_orders!r}")
        flat = np.ascontiguousarray(np.asarray(eta, dtype=float).ravel())
        pk = self._packed
        qs = np.stack([pk.bump_q(d) for d in range(n_orders)])
        args = self._parts_args(0)
        return _kernels().analytic_parts_orders(flat, *args[:8], qs, args[9])

    def analytic_uniform(self, start: float, step: float, n: int, derivative: int = 0):
        """``analytic`` at eta = start + i step, i = 0..n-1 (step > 0). On a dyadic grid
        (``_is_dyadic``) the waves' exponentials run by recurrence (relative error of each <=
        1.8e-14) and the bumps share one exp per distinct eta - c, bit-identical
        (``_compiled.analytic_parts_uniform``); any other grid point by point (``analytic``)."""
        derivative = as_derivative_order(derivative, (0, 1, 2, 3))
        start, step, n = _uniform_grid(start, step, n)
        if not _is_dyadic(start, step, n):
            return self.analytic(start + np.arange(n) * step, derivative)
        return _kernels().analytic_parts_uniform(
            start, step, n, int(derivative), *self._parts_args(int(derivative))
        )

    def analytic_integral_uniform(self, start: float, step: float, n: int) -> np.ndarray:
        """``analytic_integral`` at eta = start + i step, i = 0..n-1 (step > 0): on a dyadic
        grid by recurrence (``_compiled.analytic_integral_uniform``), otherwise point by
        point."""
        start, step, n = _uniform_grid(start, step, n)
        if not _is_dyadic(start, step, n):
            return self.analytic_integral(start + np.arange(n) * step)
        return _kernels().analytic_integral_uniform(start, step, n, *self._parts_args(0))

    def analytic_integral(self, eta: np.ndarray) -> np.ndarray:
        """int_0^eta of the analytic parts (closed form: every term is a sum of exponentials).

        Each wave's cut-off binomial gives sum_j c_j (e^{a_j eta} - 1)/a_j, a_j = -ip +- j beta
        (complex expm1 as NumPy writes it), 2 Re of the Re p >= 0 member of each pair; the far
        field's int (C - B t) e^{j beta t} dt; the bumps' incomplete gamma sums. One compiled
        pass over eta (``_compiled.analytic_integral``; its NumPy form is the oracle in
        tests/solver/analytic_oracle.py)."""
        eta = np.asarray(eta, dtype=float)
        flat = np.ascontiguousarray(eta.ravel())
        # order 0: the bumps' own coefficients a_n (padded rows)
        out = _kernels().analytic_integral(flat, *self._parts_args(0))
        return out.reshape(eta.shape)


def _uniform_grid(start, step, n) -> tuple[float, float, int]:
    """(start, step, n) of a uniform grid start + i step, i < n, validated: finite start,
    finite step > 0, integer n >= 1."""
    start, step = float(start), float(step)
    if not np.isfinite(start):
        raise ValueError(f"start must be a finite eta (lattice spacings), got {start!r}")
    if not (np.isfinite(step) and step > 0.0):
        raise ValueError(f"step must be a finite number > 0 (lattice spacings), got {step!r}")
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"n must be an integer >= 1 (the number of points), got {n!r}")
    return start, step, int(n)


#: from this many points on ``SteadyState.w`` checks whether eta is a dyadic uniform grid (the
#: check, one pass over eta, costs less than the recurrence saves)
UNIFORM_MIN = 64


def _dyadic_grid(eta: np.ndarray) -> tuple[float, float, int] | None:
    """(start, step, n) if the 1-D eta of at least UNIFORM_MIN points is exactly start + i
    step with a dyadic grid (``_is_dyadic``), else None. On such a grid eta[1] - eta[0] is the
    step exactly, and the comparison with start + i step decides the rest."""
    if eta.ndim != 1 or eta.size < UNIFORM_MIN:
        return None
    start = float(eta[0])
    step = float(eta[1]) - start
    n = int(eta.size)
    if not (math.isfinite(start) and math.isfinite(step) and step > 0.0):
        return None
    if not _is_dyadic(start, step, n):
        return None
    if not np.array_equal(eta, start + np.arange(n) * step):
        return None
    return start, step, n


def _is_dyadic(start: float, step: float, n: int) -> bool:
    """Whether every point start + i step (i < n) is computed exactly: step a power of two,
    start a multiple of it, |start/step| + n below 2^52. Only there does a recurrence in eta
    sample the same points as the direct exponentials: elsewhere each point carries its own
    rounding of eta, which the bumps (derivatives ~ their size / ell, ell = 2v) amplify to
    ~1e-11 of max |w| at v = 0.005 (measured), above the 1e-12 the recurrence keeps."""
    k = start / step
    return math.frexp(step)[0] == 0.5 and k.is_integer() and abs(k) + n < 2.0**52


class _PackedParts:
    """The analytic parts as arrays for ``_compiled.analytic_parts``: the poles with Re p >= 0
    (p, amplitude weight side i R, side) and the bumps (centre, scale, the coefficients of
    each derivative's polynomial Q, ``_bump_derivative_coeffs``, padded with zeros)."""

    def __init__(self, parts: AnalyticParts):
        sel = [q for q in parts.poles + parts.quasi_poles if not q.p.real < 0]
        self.p = np.array([complex(q.p) for q in sel], dtype=complex)
        self.amp = np.array(
            [(1.0 if q.mirrored else 0.5) * q.side * 1j * q.residue for q in sel], dtype=complex
        )
        self.side = np.array([q.side for q in sel], dtype=np.int64)
        self._bumps = parts.bumps
        self.bump_c = np.array([float(b[0]) for b in parts.bumps])
        self.bump_ell = np.array([float(b[2]) for b in parts.bumps])
        self._q: dict[int, np.ndarray] = {}

    def bump_q(self, d: int) -> np.ndarray:
        """Rows: the coefficients of Q with (e^{-y} P)^(d) = e^{-y} Q for each bump."""
        if d not in self._q:
            size = max((len(b[1]) for b in self._bumps), default=0)
            A = np.zeros((len(self._bumps), size))
            for r, (_, coeffs, _) in enumerate(self._bumps):
                A[r, : len(coeffs)] = coeffs
            self._q[d] = np.ascontiguousarray(A @ _derivative_matrix(d, size).T)
        return self._q[d]


def _pack_parts(parts: AnalyticParts) -> _PackedParts:
    return _PackedParts(parts)


@dataclass(frozen=True, eq=False)
class SteadyState(AnalyticParts):
    """Everything needed to evaluate one steady profile at one speed: the bond elongation w
    (``component`` None) or the displacement of one of the lattice's components.

    Attributes (units: w0 = 1, spacing 1, v_c = 1): `L0p0` = L0+(0); `B` far-field slope behind
    (u ~ C - B eta); `C`; `tip_slope` = u'(0)/w0; `poles` the real poles (waves); `deta` and the
    stored remainder grid; `error_estimate` a bound on the profile's error from the neglected
    spectral tail and the aliasing, or the residual |w(0) - 1| where larger; `tip_values`
    the one-sided tip values w^(q)(0+) that set the jumps; `lattice`; `component` (0-based
    index into lattice.components, None for w).
    """

    v: float
    roots: LatticeRoots
    L0p0: float
    tip_slope: float
    deta: float
    period: float
    n_points: int
    eta0: float  # first stored grid point
    reg: np.ndarray = field(repr=False)  # (4, n): u_reg, u_reg', u_reg'', u_reg'''
    reg_int: np.ndarray = field(repr=False)  # W_reg = int_0^eta u_reg
    error_estimate: float = 0.0
    lattice: Lattice = field(default=CHAIN, kw_only=True)
    tip_values: tuple = field(default=(), kw_only=True)
    component: int | None = field(default=None, kw_only=True)

    # ---- remainder on the grid ----------------------------------------------------------
    def _reg_interp(self, eta: np.ndarray, derivative: int) -> np.ndarray:
        """Quintic Hermite interpolation of the smooth remainder (exact on grid points; cubic
        for the second derivative), one compiled pass (``_compiled.reg_interp``)."""
        flat = np.ascontiguousarray(np.ravel(eta), dtype=float)
        out = _kernels().reg_interp(flat, self.eta0, self.deta, self.reg, int(derivative))
        return out.reshape(np.shape(eta))

    def _reg_int_interp(self, eta: np.ndarray) -> np.ndarray:
        """Quintic Hermite interpolation of W_reg = int_0 u_reg on (W_reg, u_reg, u_reg'),
        constant beyond the stored range (the remainder is negligible there): one compiled
        pass (``_compiled.reg_int_interp``; its NumPy form is the oracle in
        tests/solver/analytic_oracle.py)."""
        flat = np.ascontiguousarray(np.ravel(eta), dtype=float)
        out = _kernels().reg_int_interp(flat, self.eta0, self.deta, self.reg, self.reg_int)
        return out.reshape(np.shape(eta))

    # ---- public evaluation ----------------------------------------------------------------
    @one_blas_thread  # the same small products as the solve (atlas/core/blas.py)
    def w(self, eta, derivative: int = 0) -> np.ndarray:
        """w = u/u0 (or its first/second derivative) at any eta (lattice spacings).

        ``derivative``: 0, 1 or 2 (the stored remainder's interpolation has no higher order;
        ValueError otherwise). w itself on a dyadic uniform grid of at least UNIFORM_MIN
        points (eta = start + i step exactly, step a power of two, ``_dyadic_grid``) is
        ``w_uniform`` (its waves by recurrence: within 1e-13 of max |w| of the point-by-point
        form, ``_w_pointwise``); any other eta, and the derivatives, point by point."""
        derivative = as_derivative_order(derivative)
        eta = np.asarray(eta, dtype=float)
        grid = _dyadic_grid(eta) if derivative == 0 else None
        if grid is not None:
            args = (*self._parts_args(0), self.eta0, self.deta, self.reg)
            return _kernels().profile_uniform(*grid, 0, *args)
        return self._w_pointwise(eta, derivative)

    def _w_pointwise(self, eta: np.ndarray, derivative: int = 0) -> np.ndarray:
        """``w`` point by point: the analytic parts' direct exponentials plus the remainder's
        interpolation at each eta."""
        eta = np.asarray(eta, dtype=float)
        return self.analytic(eta, derivative) + self._reg_interp(eta, derivative)

    @one_blas_thread  # the same small products as the solve (atlas/core/blas.py)
    def integral(self, eta) -> np.ndarray:
        """W(eta) = int_0^eta w d eta' (lattice spacings)."""
        eta = np.asarray(eta, dtype=float)
        return (
            self.analytic_integral(eta)
            + self._reg_int_interp(eta)
            - self._reg_int_interp(np.zeros(1))[0]
        )

    @one_blas_thread
    def w_uniform(self, start: float, step: float, n: int, derivative: int = 0) -> np.ndarray:
        """``w`` (or its first/second derivative) at eta = start + i step, i = 0..n-1 (step > 0
        lattice spacings): the entry point for many points on one grid (the samples ahead, the
        profiles). On a dyadic grid (step a power of two, start a multiple of it) the analytic
        parts' exponentials run by recurrence in eta (``AnalyticParts.analytic_uniform``),
        2-5 times faster than ``w``; measured within 1e-13 of max |w| of ``w`` on the same
        points (derivatives: 1.4e-12 at v = 0.005, the direct form's own rounding of the
        waves' phases; tests/solver/test_uniform.py). Any other grid: ``w`` itself."""
        derivative = as_derivative_order(derivative)
        start, step, n = _uniform_grid(start, step, n)
        if not _is_dyadic(start, step, n):
            return self._w_pointwise(start + np.arange(n) * step, derivative)
        d = int(derivative)
        args = (*self._parts_args(d), self.eta0, self.deta, self.reg)
        return _kernels().profile_uniform(start, step, n, d, *args)

    @one_blas_thread
    def integral_uniform(self, start: float, step: float, n: int) -> np.ndarray:
        """``integral`` (W = int_0^eta w) at eta = start + i step, i = 0..n-1 (step > 0): on a
        dyadic grid the analytic parts by recurrence (``AnalyticParts.analytic_integral_uniform``,
        within 1e-13 of max |W| of ``integral``), otherwise ``integral`` itself."""
        start, step, n = _uniform_grid(start, step, n)
        if not _is_dyadic(start, step, n):
            return self.integral(start + np.arange(n) * step)
        args = (*self._parts_args(0), self.eta0, self.deta, self.reg, self.reg_int)
        return _kernels().integral_uniform(start, step, n, *args)

    @one_blas_thread
    def samples_uniform(self, start: float, step: float, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(``w_uniform``, ``integral_uniform``) at eta = start + i step, i = 0..n-1, in one
        compiled pass on a dyadic grid (``_compiled.samples_uniform``: the bumps' exponentials
        and their y shared by w and W; the same doubles as the two calls); any other grid
        point by point (``w``, ``integral``)."""
        start, step, n = _uniform_grid(start, step, n)
        if not _is_dyadic(start, step, n):
            eta = start + np.arange(n) * step
            return self.w(eta), self.integral(eta)
        args = (*self._parts_args(0), self.eta0, self.deta, self.reg, self.reg_int)
        return _kernels().samples_uniform(start, step, n, *args)

    @property
    def waves(self) -> tuple[Pole, ...]:
        """Poles with p > 0 (each real wave is the pair +-p)."""
        return tuple(p for p in self.poles if p.p > 0)

    @property
    def energy_ratio_numeric(self) -> float:
        """G/G0 from the numerical factor at the origin: G/G0 = L0+(0)/L0-(0) = L0+(0)^2/L0(0)
        (for Slepyan's chain L0(0) = 1 - v^2: G/G0 = B^2 (1 - v^2), the far-field route)."""
        return self.L0p0**2 / self.lattice.L0_at_zero(self.v)

    def displacement(self, component) -> SteadyState:
        """The steady profile of one component (a name of lattice.components or a 1-based
        position), in units of w0."""
        return component_state(self.v, component, self.lattice)


# ---------------------------------------------------------------------------------------
MAX_JUMP = 7
#: rounds of the tip-value iteration from the equation at 0+ (one-component lattices): round
#: 1 knows w, w' at the tip; round 2 all of them
N_ROUNDS = 2
#: rounds of the tip-value iteration from the remainder (several components): round r knows
#: w^(q)(0+) for q <= 2r + 1
N_ROUNDS_REMAINDER = 4
#: imaginary roots +-iy with y below this are factored out of S exactly (the others, y >= 0.5,
#: keep the period at 128: 40 + 40/d <= 128)
IMAGINARY_SPLIT = 0.5


def _bumps_from_table(J: dict, v: float) -> list:
    """(c, coefficients, ell) per centre c with a nonzero jump, from J[c][n] = [u^(n)](c).

    Each bump is e^{-y} P(y), y = (eta - c)/ell: its n-th eta-derivative jump is that of the
    y-derivative over ell^n. ell ~ 2v keeps the bumps O(1) although the jumps grow like v^-n.
    """
    ell = min(1.0, 2.0 * v)
    out = []
    for c in J:
        if any(J[c]):
            scaled = [jn * ell**n for n, jn in enumerate(J[c])]
            out.append((float(c), _bump_from_jumps(scaled), ell))
    return out


def _bump_from_jumps(jumps) -> tuple[float, ...]:
    """Coefficients a_n of P with e^{-x} P(x) having the n-th derivative `jumps[n]` at 0+.

    e^{-x} P = T (Taylor polynomial, t_n = jumps[n]/n!) to that order, so P = e^{x} T truncated:
    a_n = sum_{k<=n} t_k/(n-k)!.
    """
    t = [j / factorial(n) for n, j in enumerate(jumps)]
    return tuple(float(sum(t[k] / factorial(n - k) for k in range(n + 1))) for n in range(len(t)))


@lru_cache(maxsize=4096)
def _bump_derivative_coeffs(coeffs: tuple, d: int) -> tuple:
    """Coefficients of Q with (e^{-x} P)^(d) = e^{-x} Q: Q = sum_k C(d,k) (-1)^(d-k) P^(k)."""
    a = list(coeffs)
    q = [0.0] * len(a)
    for k in range(d + 1):
        ck = comb(d, k) * (-1) ** (d - k)
        for n in range(k, len(a)):  # P^(k) coefficients: a_n n!/(n-k)! x^(n-k)
            q[n - k] += ck * a[n] * factorial(n) / factorial(n - k)
    return tuple(q)


def _bump(x: np.ndarray, coeffs, d: int) -> np.ndarray:
    """d-th derivative of e^{-x} sum_n a_n x^n (x >= 0), by Horner on the cached Q."""
    q = _bump_derivative_coeffs(tuple(coeffs), d)
    acc = np.zeros_like(x)
    for cq in reversed(q):
        acc = acc * x + cq
    return np.exp(-x) * acc


def _bump_transform(k: np.ndarray, c: float, coeffs, ell: float = 1.0) -> np.ndarray:
    """Fourier transform int e^{ik eta} H(y) e^{-y} sum a_n y^n d eta, y = (eta - c)/ell."""
    q = 1.0 / (1.0 - 1j * k * ell)
    out = np.zeros(k.shape, dtype=complex)
    for n, a in enumerate(coeffs):
        if a:
            out += a * factorial(n) * q ** (n + 1)
    return ell * np.exp(1j * k * c) * out


def _grid(v: float, c: float, res: Resolution, d: float, hints: dict):
    """(deta, period, n, capped): the Nyquist wavenumber max(xi_min, k_over_v/v) (times the
    lattice's measured factors), the period 40 + decay_periods/d, both powers of two."""
    low = v < res.low_speed * c
    k_over_v = (res.low_k_over_v if low else res.k_over_v) * hints.get("nyquist_factor", 1.0)
    xi_min = res.xi_min * hints.get("xi_min_factor", 1.0)
    xi_nyq = max(xi_min, k_over_v / v)
    deta = 2.0 ** np.floor(np.log2(np.pi / xi_nyq))  # power of two so eta grids nest
    decay = res.decay_periods
    if d >= hints.get("decay_min_distance", 0.0):
        decay = hints.get("decay_factor", 1.0) * decay
    period = max(res.period_min, 40.0 + decay / d)
    period = 2.0 ** np.ceil(np.log2(period))
    n = int(round(period / deta))
    capped = False
    while n > res.max_points:
        period /= 2
        n //= 2
        capped = True
    return deta, period, n, capped


def _complex_distance(roots: LatticeRoots, cplx: ComplexRoots, imag: ComplexRoots) -> float:
    """Distance from the real axis of the nearest complex root left in S (capped at 1).

    At an extremum k_c > 0 of a factor f with f(k_c) f''(k_c) > 0 there is no real root nearby
    and the complex pair sits at Im k ~ sqrt(2 f/f''); at k_c = 0 (non-acoustic factors) the
    pair +-iy, exact where the branch gives it (``imag``). Far complex roots have |Im k| >~ 1.
    Roots factored out exactly (``cplx``) do not count.
    """
    out = [1.0]
    k, f, f2, j = roots.ext_k, roots.ext_f, roots.ext_f2, roots.ext_factor
    sel = (f * f2 > 0) & (k > 0)
    if cplx.size:
        for z, fj, im in zip(cplx.z, cplx.factor, cplx.imaginary, strict=True):
            if not im:
                sel &= ~((j == fj) & (np.abs(k - z.real) <= 0.5 * np.pi))
    if np.any(sel):
        out.append(float(np.min(np.sqrt(2.0 * f[sel] / f2[sel]))))
    at0 = (f * f2 > 0) & (k == 0)
    for fj in j[at0]:
        exact = imag.z[imag.factor == fj] if imag.size else np.zeros(0)
        if exact.size:
            split = cplx.size and np.any(cplx.imaginary & (cplx.factor == fj))
            if not split:
                out.append(float(exact[0].imag))
        else:
            i0 = np.flatnonzero(at0 & (j == fj))[0]
            out.append(float(np.sqrt(2.0 * f[i0] / f2[i0])))
    return min(out)


class _DoubleRoot(SolverError):
    """The speed sits (to round-off) on a double root of a factor."""


def steady_state(
    v: float, resolution: Resolution = DEFAULT_RESOLUTION, lattice: Lattice = CHAIN
) -> SteadyState:
    """Solve the steady problem at one speed of ``lattice`` (default Slepyan's chain).

    ``v`` (units of v_c) must lie in a band of the lattice where a steady state exists and in
    its supported range (``Lattice.check_speed``: ValueError naming the band otherwise, before
    anything is allocated). Returns the bond elongation's profile w; ``SteadyState.displacement``
    gives each component's.

    Exactly at a double root of a factor (a tangency, a window of ~1e-16 in v) the causality
    side of the merging roots is undefined; the speed is then moved by 1e-12 relative, to the
    side where the pair is real (accurate there, see tests), with an AccuracyWarning saying so.
    """
    resolution = as_resolution(resolution)
    lattice = as_lattice(lattice)
    v = lattice.check_speed(v)
    try:
        return _steady_state_cached(v, resolution, lattice)
    except _DoubleRoot:
        tried = []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", AccuracyWarning)
            for dv in (1e-12, -1e-12, 1e-10, -1e-10):
                try:
                    tried.append((dv, _steady_state_cached(v * (1.0 + dv), resolution, lattice)))
                except (_DoubleRoot, AccuracyError):  # the side where the pair is complex
                    continue
        if not tried:  # a public class: callers catch atlas.SolverError, never a private one
            raise SolverError(
                f"v={v!r} is on a double root of the dispersion relation of {lattice.label} and "
                "no speed within 1e-10 relative resolves it"
            ) from None
        dv, out = min(tried, key=lambda t: t[1].error_estimate)  # the side where it is real
        warnings.warn(
            f"v={v!r} is on a double root of the dispersion relation of {lattice.label}; "
            f"returning the steady state at v*(1{dv:+.0e}), estimated error "
            f"{out.error_estimate:.1e}",
            AccuracyWarning,
            stacklevel=2,
        )
        return out


def as_lattice(lattice) -> Lattice:
    if not isinstance(lattice, Lattice):
        raise ValueError(f"lattice must be an atlas.lattices.base.Lattice; got {lattice!r}")
    return lattice


def component_state(
    v: float, component, lattice: Lattice, resolution: Resolution = DEFAULT_RESOLUTION
) -> SteadyState:
    """The steady profile of one component of ``lattice`` (a name of ``lattice.components`` or
    a 1-based position), in units of w0 = w(0): same poles as w with their own residues, the
    far field of that component, its own jumps from the lattice's equations with w's tip
    values. Nothing here is fitted to the component's equations: the equations' residuals
    (``EquationSystem.residuals``) check the whole solve."""
    lattice = as_lattice(lattice)
    a = lattice.component_index(component)
    base = steady_state(v, resolution, lattice)  # the tangency handling of w
    return _component_state(base.v, as_resolution(resolution), lattice, a)


def strip_row(
    v: float, row: int, lattice: Lattice, resolution: Resolution = DEFAULT_RESOLUTION
) -> SteadyState:
    """Row ``row`` (1..N) of a strip: ``component_state`` by position."""
    return component_state(v, row, lattice, resolution)


# ---------------------------------------------------------------------------------------
# The solve, step by step. Each step is a small pure function of the previous steps' results
# (frozen dataclasses); `_steady_state_cached` only chains them. Units as in the module.
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class KernelRoots:
    """Step "roots": the real roots (r, e, side) of the kernel's factors and the complex roots
    split off.

    r, e, side: the positive real roots, +1 numerator / -1 denominator, +1 upper half plane
    (causality) / -1 lower. cplx: the complex roots factored out of S; imag: every imaginary
    pair found (for the period); lower, upper: (zeta, e) of every root of T+ / T- (real roots
    as +-r). lower_e: sum of e over T+'s roots (= upper's: the index is zero).
    """

    v: float
    roots: LatticeRoots
    r: np.ndarray
    e: np.ndarray
    side: np.ndarray
    cplx: ComplexRoots
    imag: ComplexRoots
    low: bool  # the low-speed method (v/c < Resolution.low_speed)
    lattice: Lattice
    lower_z: np.ndarray
    lower_ez: np.ndarray
    upper_z: np.ndarray
    upper_ez: np.ndarray

    @property
    def lower_e(self) -> float:
        """sum of e over T+'s roots, each real pair +-r counted once (its pair of (k + i))."""
        return 0.5 * (2.0 * float(np.sum(self.e[self.side < 0])) + float(np.sum(self.lower_ez)))


def kernel_roots_step(v: float, res: Resolution, lattice: Lattice = CHAIN) -> KernelRoots:
    """Roots and causality sides; raises _DoubleRoot if the index is not zero (a tangency)."""
    roots = lattice.real_roots(v)
    r, e, side = roots.r, roots.e.astype(float), roots.side
    cplx, imag = NO_COMPLEX_ROOTS, NO_COMPLEX_ROOTS
    low = bool(v < res.low_speed * lattice.c and lattice.complex_ok)
    if lattice.complex_ok:
        imag = imaginary_roots(roots)
        cplx = select(imag, imag.z.imag < IMAGINARY_SPLIT) if imag.size else NO_COMPLEX_ROOTS
        if low:
            cplx = merge(cplx, complex_roots_near_axis(roots, res.complex_split_distance))
    lz, le, _ = cplx.members(-1)
    uz, ue, _ = cplx.members(+1)
    # each real root r stands for the pair +-r (both on its side)
    lower_e = 2.0 * float(np.sum(e[side < 0])) + float(np.sum(le))
    upper_e = 2.0 * float(np.sum(e[side > 0])) + float(np.sum(ue))
    if lower_e != upper_e:  # would mean a nonzero index: the factorisation below is invalid
        raise _DoubleRoot(f"kernel index is not zero at v={v}: {lower_e} != {upper_e}")
    return KernelRoots(v, roots, r, e, side, cplx, imag, low, lattice, lz, le, uz, ue)


def grid_step(kr: KernelRoots, res: Resolution) -> Grid:
    d = _complex_distance(kr.roots, kr.cplx, kr.imag)
    lat = kr.lattice
    deta, period, n, capped = _grid(kr.v, lat.c, res, d, lat.grid_hints(kr.v))
    return Grid(float(deta), float(period), int(n), float(d), bool(capped))


def _log_T_plus(k, kr: KernelRoots, skip: int | None = None) -> np.ndarray:
    """ln T+(k) = sum over T+'s roots zeta of e [ln(k - zeta) - ln(k + i)] (k real or complex);
    ``skip``: the index of a real root whose own factor is left out (its pole is the residue)."""
    k = np.asarray(k, dtype=complex)
    idx = np.flatnonzero(kr.side < 0)
    if skip is not None:
        idx = idx[idx != skip]
    return _log_T_sum(k, kr.r[idx], kr.e[idx], kr.lower_z, kr.lower_ez, -1j)


def _log_T_minus(k, kr: KernelRoots) -> np.ndarray:
    """ln T-(k) = sum over T-'s roots zeta of e [ln(k - zeta) - ln(k - i)]."""
    k = np.asarray(k, dtype=complex)
    idx = np.flatnonzero(kr.side > 0)
    return _log_T_sum(k, kr.r[idx], kr.e[idx], kr.upper_z, kr.upper_ez, 1j)


def _log_T_sum(k: np.ndarray, r, e, z, ez, pole: complex) -> np.ndarray:
    """sum_j e_j [ln(k - r_j) + ln(k + r_j) - 2 ln(k - pole)] + sum ez [ln(k - z) - ln(k - pole)]
    (the real roots +-r_j and the complex roots z of one side). A few points k (the poles):
    one array operation over the roots; many (a grid): one pass over the grid per root."""
    if k.size <= 64:
        kk = k[..., None]
        lp = np.log(kk - pole)  # each term keeps its own -ln(k - pole): they cancel term by term
        terms = np.concatenate(
            [e * (np.log(kk - r) + np.log(kk + r) - 2.0 * lp), ez * (np.log(kk - z) - lp)], axis=-1
        )
        # summed in order (cumsum, not the pairwise np.sum): the grid's loop below, bit for bit
        return np.cumsum(terms, axis=-1)[..., -1] if terms.shape[-1] else np.zeros(k.shape, complex)
    out = np.zeros(k.shape, dtype=complex)
    for rj, ej in zip(r, e, strict=True):
        out += ej * (np.log(k - rj) + np.log(k + rj) - 2.0 * np.log(k - pole))
    for zj, ej in zip(z, ez, strict=True):
        out += ej * (np.log(k - zj) - np.log(k - pole))
    return out


def _log_T_plus_table(kr: KernelRoots) -> np.ndarray:
    """ln T+ at +-r_j for every real root j (shape (n, 2)), without the factor of a lower root
    at itself (the `rest` of its residue); vectorised _log_T_plus for many roots."""
    r, e, side = kr.r, kr.e, kr.side
    low = side < 0
    rl, el = r[low], e[low]
    p = np.stack([r, -r], axis=1).astype(complex)[:, :, None]  # (n, 2, 1)
    with np.errstate(divide="ignore", invalid="ignore"):  # the self terms, dropped below
        terms = el * (np.log(p - rl) + np.log(p + rl) - 2.0 * np.log(p + 1j))  # (n, 2, nl)
    idx = np.flatnonzero(low)
    terms[idx, :, np.arange(idx.size)] = 0.0
    out = np.sum(terms, axis=2)
    if kr.lower_z.size:
        out += np.sum(kr.lower_ez * np.log(p - kr.lower_z), axis=2)
        out -= float(np.sum(kr.lower_ez)) * np.log(p[:, :, 0] + 1j)
    return out


def _complex_moment(kr: KernelRoots, m: int) -> float:
    """The complex roots' share of the k^-2m coefficient of ln S (= ln L0 - ln T):
    sum over all of them of e zeta^2m/(2m) - (sum over T+'s of e) (-1)^m/m."""
    if not kr.cplx.size:
        return 0.0
    z = np.concatenate([kr.lower_z, kr.upper_z])
    ez = np.concatenate([kr.lower_ez, kr.upper_ez])
    return (
        float(np.real(np.sum(ez * z ** (2 * m)))) / (2 * m)
        - float(np.sum(kr.lower_ez)) * (-1.0) ** m / m
    )


#: points per block of ``_complex_log_modulus``: its rows of log arguments stay in the cache
#: (measured at v = 0.005: 6.9 ms at 1024, 8.0 at 4096, 12.4 at 8192)
LOG_BLOCK = 1024

#: ln S uses the lattice's grid forms of f (``Branch.f_reduced_grid``) on grids of at most
#: these many points (v >~ 0.05 for the chain family), libm's sine on larger ones
GRID_FORMS_POINTS = 1 << 15


def _complex_log_modulus(x2: np.ndarray, cplx: ComplexRoots) -> np.ndarray:
    """sum over the complex roots of e ln|T's factor| on the real axis: a quadruple
    ln[|k^2 - z^2|^2/(k^2 + 1)^2], an imaginary pair ln[(k^2 + y^2)/(k^2 + 1)].

    By blocks of LOG_BLOCK points: the logarithms' arguments of every root (compiled), NumPy's
    log of them at once, and the sum root by root (compiled): the operations of the sum
    e (log(arg) - f ln(1 + k^2)) over the roots in their order, with NumPy's logarithm, without
    a temporary array per root and operation (4x fewer passes at v = 0.005, 39 quadruples on
    2^17 points)."""
    x2 = np.ascontiguousarray(x2, dtype=float)
    out = np.zeros(x2.shape)
    if not cplx.size:
        return out
    log1p_x2 = np.log1p(x2)  # the same for every root: once
    quad = np.ascontiguousarray(~np.asarray(cplx.imaginary, dtype=bool))
    a = np.zeros(cplx.size)
    c = np.zeros(cplx.size)
    for j, (z, im) in enumerate(zip(cplx.z, cplx.imaginary, strict=True)):
        if im:
            c[j] = z.imag**2
        else:
            z2 = z * z
            a[j], c[j] = z2.real, z2.imag**2
    e = np.ascontiguousarray(cplx.e, dtype=float)
    kern = _kernels()
    for i0 in range(0, x2.size, LOG_BLOCK):
        blk = slice(i0, i0 + LOG_BLOCK)
        logs = np.log(kern.complex_log_arguments(x2[blk], a, c, quad))
        kern.complex_log_accumulate(out[blk], logs, log1p_x2[blk], e, quad)
    return out


def log_S_step(kr: KernelRoots, grid: Grid, scratch: bool = False) -> np.ndarray:
    """Step "ln S": ln S = ln|L0| - ln|T| on the grid (even, smooth: the roots are in T).

    Computed on the positive half xi[:n/2] (increasing, ``_log_S_half``) and mirrored
    (``scratch``: into this thread's scratch array, ``_work``, for a caller that keeps nothing
    of it).
    """
    n = grid.n
    half = n // 2
    log_S = _log_S_half(kr, grid)
    out = _work("log_S", (n,)) if scratch and n >= SCRATCH_MIN_POINTS else np.empty(n)
    out[:half] = log_S
    out[half:] = log_S[::-1]
    return out


def _log_S_half(kr: KernelRoots, grid: Grid) -> np.ndarray:
    """ln S on the positive half of the grid (``log_S_step``: its other half is the mirror)."""
    v, r, e, cplx, lat = kr.v, kr.r, kr.e, kr.cplx, kr.lattice
    n, dxi = grid.n, grid.dxi
    half = n // 2
    xh = grid.xi[:half]
    # the branches' grid forms (a vectorised sine) up to GRID_FORMS_POINTS; larger grids (the
    # low speeds) keep libm's doubles: their ln S+(0) sums ~1e5 points, and 2 ulp per point
    # moved G/G0 (numeric) by 2e-14 at v = 0.005-0.02 (1e-15 at v >= 0.1)
    log_L0 = lat.log_abs_L0(xh, v, grid=n <= GRID_FORMS_POINTS)
    # ln|T| = ln|prod (xi^2 - r^2)^e| - (sum e) ln(1 + xi^2); the product is formed in real
    # arithmetic (one log instead of three per root), alternating numerator and denominator
    # roots so that it stays far from overflow
    order_r = np.argsort(-e * 0.5 + np.arange(r.size) % 2, kind="stable")
    xh2 = xh * xh
    log_prod, _ = _log_abs_root_product(xh2, r[order_r], e[order_r])
    bad = np.zeros(half, dtype=bool)
    # grid points within 1e-9 of a root: only the neighbours j0 - 1 .. j0 + 2 of each root's
    # j0 = int(r/dxi - 1/2) (truncation, as int() does), inside the half grid
    cand = (r / dxi - 0.5).astype(np.int64)[:, None] + np.arange(-1, 3)
    inside = (cand >= 0) & (cand < half)
    cand = np.where(inside, cand, 0)
    near = inside & (np.abs(xh[cand] - r[:, None]) < 1e-9 * np.maximum(1.0, r)[:, None])
    bad[cand[near]] = True
    log_T = log_prod - float(np.sum(e)) * np.log1p(xh2)
    if cplx.size:
        log_T = log_T + _complex_log_modulus(xh2, cplx)
    log_S = log_L0 - log_T
    if np.any(bad):  # within 1e-9 of a root the two logs cancel badly: S is smooth, interpolate
        idx = np.flatnonzero(~bad)
        log_S[bad] = np.interp(xh[bad], xh[idx], log_S[idx])
    return log_S


def tail_model_step(kr: KernelRoots, grid: Grid, log_S: np.ndarray, scratch: bool = False):
    """(TailModel, rho = ln S - M on the grid, sigma_rho(0) before the devices c6, c8).

    ``_tail_model_half`` on the positive half of the even ln S, rho mirrored (fresh); the low
    speeds take the full grid's route on the given ln S (``_tail_model_full``; ``scratch``: rho
    in this thread's scratch array, for a caller that keeps nothing of it)."""
    if kr.low:  # the half route would mirror ln S again into a scratch array, then rho back
        return _tail_model_full(kr, grid, log_S, scratch=scratch)
    half = grid.n // 2
    model, rho_h, sigma0_rho = _tail_model_half(kr, grid, log_S[:half])
    return model, mirror(rho_h).real, sigma0_rho


def _tail_model_half(kr: KernelRoots, grid: Grid, log_S_h: np.ndarray):
    """``tail_model_step`` on the positive half xh of the grid: (TailModel, rho there,
    sigma_rho(0)). ln S and M are even and xi[n-1-j] = -xi[j], so rho on the full grid is the
    half's mirror: above the low speeds rho = ln S - a2/den - b4/den^2 (den = k^2 + lam^2) and
    the device c6/den^3 are two compiled passes over the half, sigma_rho(0) the pairwise sum of
    the mirrored half (the full grid's doubles: G/G0 at low speed moves by 1e-14 with any
    other order of that sum). The low speeds (device pair c6, c8) take the full grid's route,
    ``_tail_model_full`` (its rho is a scratch array: the caller reads it at once)."""
    half = grid.n // 2
    if kr.low:
        n = grid.n
        log_S = _work("log_S", (n,)) if n >= SCRATCH_MIN_POINTS else np.empty(n)
        log_S[:half] = log_S_h
        log_S[half:] = log_S_h[::-1]
        model, rho, sigma0_rho = _tail_model_full(kr, grid, log_S, scratch=True)
        return model, rho[:half], sigma0_rho
    xh, dxi = grid.xh, grid.dxi
    lam, a2, b4 = _tail_coefficients(kr)
    rho = np.empty(half)
    kern = _kernels()
    kern.tail_remainder(np.ascontiguousarray(log_S_h, dtype=float), xh, lam, a2, b4, rho)
    # c6/(k^2+l^2)^3 makes sigma_rho(0) = 0 (``_tail_model_full``)
    sigma0_rho = float(np.sum(mirror(rho).real)) * dxi / (2 * np.pi)
    c6 = sigma0_rho / (3.0 / (16.0 * lam**5))
    if grid.n <= GRID_FORMS_POINTS:
        kern.tail_device(rho, xh, lam, c6)
    else:  # NumPy's power, as the full grid's route: c6/den^3 is large below v ~ 0.05, and
        # den^3 as a product of three roundings moved G/G0 (numeric) by 1.4e-14 at v = 0.02
        rho -= c6 / np.power(xh * xh + lam * lam, 3)
    return TailModel(float(lam), float(a2), float(b4), float(c6)), rho, sigma0_rho


def _tail_coefficients(kr: KernelRoots) -> tuple[float, float, float]:
    """(lam, a2, b4) of the tail model a2/(k^2 + lam^2) + b4/(k^2 + lam^2)^2 of ln S
    (``tail_model_step``): lam past the last root, a2 and a4 (b4 = a4 + a2 lam^2) from the
    lattice's large-k coefficients and the roots' moments, so that the model matches ln S to
    O(k^-6)."""
    v, r, e, lat = kr.v, kr.r, kr.e, kr.lattice
    # the model's scale: beyond sqrt(max Omega^2)/v there are no roots
    lam = lat.root_bound(v) + 1.0
    a2 = 1.0 + lat.tail_coefficient(1, v) + float(np.sum(e * (r**2 + 1.0)))
    a4 = -0.5 + lat.tail_coefficient(2, v) + float(np.sum(e * (r**4 - 1.0))) / 2.0
    a2 += _complex_moment(kr, 1)
    a4 += _complex_moment(kr, 2)
    b4 = a4 + a2 * lam**2
    return lam, a2, b4


def _tail_model_full(kr: KernelRoots, grid: Grid, log_S: np.ndarray, scratch: bool = False):
    """``tail_model_step`` on the full grid, the low speeds' route (``_tail_model_half``).

    The full-grid passes write into kept arrays (``scratch``: rho and the temporaries in this
    thread's scratch arrays, ``_work``, for a caller that keeps nothing of rho; otherwise rho
    is fresh): the operations of the NumPy expressions in their order, with out=."""
    n = grid.n
    scratch = scratch and n >= SCRATCH_MIN_POINTS
    arena = _Scratch(n) if scratch else None

    def buf(tag):
        if not scratch:
            return np.empty(n)
        return _work("tail_rho", (n,)) if tag == "rho" else arena.take((n,))

    xi, dxi = grid.xi, grid.dxi
    lam, a2, b4 = _tail_coefficients(kr)
    xi2 = np.multiply(xi, xi, out=buf("xi2"))
    den = np.add(xi2, lam * lam, out=buf("den"))  # xi * xi + lam * lam
    tmp = buf("tmp")
    rho = np.subtract(log_S, np.divide(a2, den, out=tmp), out=buf("rho"))
    np.subtract(rho, np.divide(b4, np.square(den, out=tmp), out=tmp), out=rho)  # b4 / den**2
    # A third term c6/(k^2+l^2)^3 (O(k^-6), so the tail match is kept) makes sigma_rho(0) = 0:
    # otherwise H(eta) sigma_rho jumps at eta = 0 and the discrete projection (trapezoid on
    # eta >= 0) is only first-order accurate near the Nyquist wavenumber.
    sigma0_rho = float(np.real(np.sum(rho))) * dxi / (2 * np.pi)
    c6 = sigma0_rho / (3.0 / (16.0 * lam**5))
    c8 = 0.0
    if kr.low:
        # Low speeds: also sigma_rho''(0) = 0, with c8/(k^2+l^2)^4. The trapezoid projection
        # errs at its endpoint eta = 0 by (deta^4/240) i k sigma''(0) (Euler-Maclaurin), a
        # shift of ln S+ that moved every residue by the same ~3e-8 at v = 0.0121 (sigma''(0)
        # ~ l^3 ~ (2.2/v)^3); zeroing sigma(0) and sigma''(0) of the grid sums removes it.
        wts = dxi / (2 * np.pi)
        xi2w = xi2  # xi * xi
        # den^3 and den^4 once each (NumPy's power per element, the costliest pass here)
        powers = {p_: np.power(den, p_, out=buf(f"den{p_}")) for p_ in (3, 4)}
        moments = [
            [
                float(np.sum(np.divide(1.0, powers[p_], out=tmp))) * wts,
                -float(np.sum(np.divide(xi2w, powers[p_], out=tmp))) * wts,
            ]
            for p_ in (3, 4)
        ]
        lhs = np.array([[moments[0][0], moments[1][0]], [moments[0][1], moments[1][1]]])
        rhs = np.array([sigma0_rho, -float(np.real(np.sum(np.multiply(xi2w, rho, out=tmp)))) * wts])
        c6, c8 = np.linalg.solve(lhs, rhs)
        np.subtract(rho, np.divide(c6, powers[3], out=tmp), out=rho)  # rho - c6 / den**3
        np.subtract(rho, np.divide(c8, powers[4], out=tmp), out=rho)  # ... - c8 / den**4
    else:
        np.subtract(rho, np.divide(c6, np.power(den, 3, out=tmp), out=tmp), out=rho)
    return TailModel(float(lam), float(a2), float(b4), float(c6), float(c8)), rho, sigma0_rho


def _window_indices(xi: np.ndarray, dxi: float, p: float, window: float) -> np.ndarray:
    """Sorted indices of the half-shifted FFT grid xi = (j + 1/2) dxi with |xi - p| < window.

    Same set as np.flatnonzero(np.abs(xi - p) < window), from the candidates around p only.
    """
    n = xi.size
    lo = max(int(np.floor((p - window) / dxi - 0.5)) - 1, -(n // 2))
    hi = min(int(np.ceil((p + window) / dxi - 0.5)) + 1, n // 2 - 1)
    if hi < lo:
        return np.zeros(0, dtype=np.intp)
    idx = np.sort(np.arange(lo, hi + 1) % n)
    return idx[np.abs(xi[idx] - p) < window]


def _exp_sum(values: np.ndarray, deta: float, k: np.ndarray, block: int = 512) -> np.ndarray:
    """sum_j values[j] e^{i k j deta} for complex k (the direct sum of ln S+ off the axis).

    Blocked: e^{i k (m B + i) deta} = e^{i k m B deta} (e^{i k deta})^i with the inner powers
    by cumulative products (relative error ~ B eps), so the cost is one matrix product.
    """
    nb = -(-values.size // block)
    vals = np.zeros(nb * block, dtype=complex)
    vals[: values.size] = values
    k = np.asarray(k, dtype=complex)
    inner = np.exp(1j * np.outer(np.arange(block) * deta, k))  # (block, nk)
    outer = np.exp(1j * np.outer(np.arange(nb) * block * deta, k))  # (nb, nk)
    return np.sum(outer * (vals.reshape(nb, block) @ inner), axis=0)


def _root_product(x2: np.ndarray, r, e) -> np.ndarray:
    """prod_j (x2 - r_j^2)^e_j in real arithmetic (may overflow: see _log_abs_root_product);
    one compiled pass (``_compiled.root_product``)."""
    r, e = np.ascontiguousarray(r, dtype=float), np.ascontiguousarray(e, dtype=float)
    return _kernels().root_product(np.ascontiguousarray(x2, dtype=float), r, e, 0, r.size)


def _log_abs_root_product(x2: np.ndarray, r, e) -> tuple[np.ndarray, np.ndarray]:
    """ln|prod_j (x2 - r_j^2)^e_j| and the sign of the product, for real x2 = k^2.

    One real product and one log (the arithmetic of every speed v >= 0.015, kept bit for bit).
    At low speed (~0.6/v roots, k^2 up to (48/v)^2) that product overflows; it is then formed
    in chunks that cannot: every factor is at most max(x2, r^2) in size.
    """
    big = np.log10(max(float(np.max(x2, initial=1.0)), float(np.max(r, initial=1.0)) ** 2, 100.0))
    if len(r) * big < 600.0:  # may fit (factors partly cancel); v >= 0.015 always tries
        with np.errstate(over="ignore", under="ignore", invalid="ignore", divide="ignore"):
            prod = _root_product(x2, r, e)
            if np.all(np.isfinite(prod)) and np.all(np.abs(prod) > 1e-290):
                return np.log(np.abs(prod)), np.sign(prod)
    chunk = max(1, int(280.0 / (big + 1.0)))
    x2 = np.ascontiguousarray(x2, dtype=float)
    r, e = np.ascontiguousarray(r, dtype=float), np.ascontiguousarray(e, dtype=float)
    log_prod = np.zeros(x2.shape)
    sign = np.ones(x2.shape)
    for start in range(0, len(r), chunk):
        # |prod| of the chunk, its sign multiplied into sign (compiled, exact), NumPy's log
        mag = _kernels().root_product_abs(x2, r, e, start, min(start + chunk, len(r)), sign)
        log_prod += np.log(mag)
    return log_prod, sign


def _T_plus_real(k: np.ndarray, r, e, side) -> np.ndarray:
    """T+(k) = prod_lower (k^2 - r^2)^e / (k + i)^(2 sum_lower e) for real k.

    Products, no logs, where they stay finite (v >= 0.015); otherwise the numerator by chunked
    real products (`_log_abs_root_product`) and the power of (k + i) through its logarithm.
    """
    k = np.asarray(k, dtype=float)
    sel = side < 0
    power = 2 * float(np.sum(e[sel]))
    with np.errstate(over="ignore", under="ignore", invalid="ignore", divide="ignore"):
        num = _root_product(k * k, r[sel], e[sel])
        if power == 0.0:  # as many lower numerator as denominator roots: T+ is the product
            if np.all(np.isfinite(num)) and np.all(np.abs(num) > 1e-290):
                return num.astype(complex)
        else:
            out = num / (k + 1j) ** power
            if np.all(np.isfinite(out)) and np.all(np.abs(num) > 1e-290):
                return out
    log_num, sign = _log_abs_root_product(k * k, r[sel], e[sel])
    log_den = 0.5 * np.log1p(k * k) + 1j * np.arctan2(1.0, k)  # ln(k + i)
    return sign * np.exp(log_num - power * log_den)


def _barycentric(x: np.ndarray, y: np.ndarray, x0: float) -> complex:
    """Barycentric Lagrange interpolation of (x, y) at x0 (x sorted, distinct)."""
    d = x0 - x
    hit = np.flatnonzero(d == 0.0)
    if hit.size:
        return complex(y[hit[0]])
    diff = x[:, None] - x[None, :]
    np.fill_diagonal(diff, 1.0)
    wts = 1.0 / np.prod(diff, axis=1)
    t = wts / d
    return complex(np.sum(t * y) / np.sum(t))


@dataclass(frozen=True, eq=False)
class Grid:
    """Step "grid": the FFT grid. xi = (j + 1/2) dxi (half-shifted: never k = 0, and
    xi[n-1-j] = -xi[j] exactly), eta = j deta, dxi = 2 pi/period, n = period/deta."""

    deta: float
    period: float
    n: int
    d_complex: float
    capped: bool

    @property
    def dxi(self) -> float:
        return 2.0 * np.pi / self.period

    @property
    def _arrays(self) -> _GridArrays:
        return _grid_arrays(self.n, self.deta, self.period)

    @property
    def j(self) -> np.ndarray:
        return self._arrays.j  # signed integers

    @property
    def xi(self) -> np.ndarray:
        return self._arrays.xi

    @property
    def xh(self) -> np.ndarray:
        """The positive half xi[:n/2] (increasing): F(xi[n-1-j]) = conj F(xi[j]) for the
        transform of a real function, so it is computed there and mirrored (``mirror``)."""
        return self._arrays.xh

    @property
    def eta(self) -> np.ndarray:
        return self._arrays.eta

    @property
    def shift(self) -> np.ndarray:
        return self._arrays.shift  # phase of the half shift, e^{-i dxi eta/2}

    def to_eta(self, F: np.ndarray) -> np.ndarray:
        """(1/2pi) int F e^{-i k eta} dk on the grid (real part), at the grid's eta."""
        return ((self.dxi / (2 * np.pi)) * self.shift * _fft(F)).real

    def to_eta_pair(self, F1: np.ndarray, F2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``to_eta`` of two Hermitian arrays (transforms of real functions) with one FFT: the
        transforms of F1 and i F2 are real and imaginary."""
        out = (self.dxi / (2 * np.pi)) * self.shift * _fft(F1 + 1j * F2)
        return out.real, out.imag


def _fft(a: np.ndarray) -> np.ndarray:
    """The FFT (scipy.fft: measured 3.5x faster than numpy.fft for 2^14 complex points here)."""
    return scipy.fft.fft(a, workers=1)


def _ifft(a: np.ndarray) -> np.ndarray:
    return scipy.fft.ifft(a, workers=1)


def mirror(half: np.ndarray) -> np.ndarray:
    """The full-grid array of a transform of a real function from its values on the positive
    half (F(-xi) = conj F(xi), xi[n-1-j] = -xi[j])."""
    return np.concatenate([half, np.conj(half[::-1])])


#: guards the per-grid tables of ``_GridArrays`` (filled on first use; solves may run in threads)
_GRID_TABLES_LOCK = threading.RLock()

#: per-thread scratch arrays of the solve's large temporaries (``_work``)
_WORK = threading.local()
#: bytes of scratch arrays kept per thread, least recently used dropped first: a solve at
#: v = 0.005 (n = 2^18) uses 41 MB, at 0.02 18.5 MB, at 0.1 4.6 MB, so a sweep's neighbouring
#: grid sizes keep theirs (evicting them would page-fault the next solve on that grid again)
WORK_BYTES = 64 << 20


#: grids of this many points and more (Slepyan's chain: every speed, n >= 2^14) write their
#: steps' temporaries into scratch arrays (``_Scratch``, ``_work``); smaller ones allocate them
#: fresh. Fresh arrays of 128 kB and more page-fault whenever glibc's adaptive thresholds are
#: still low (after solves at high speed: 600-1200 faults per solve at v = 0.1, 270 at
#: v >= 0.3); in scratch a profile at v = 0.1 took 6.8-7.3 ms against 9.5-9.8 fresh, at
#: v = 0.3 3.8 against 4.3-5.1 (benchmarks' order of speeds). Where malloc recycles hot blocks
#: (the same solve repeated) fresh is a little faster: the jump rounds at v = 0.1 0.81 ms
#: against 0.90, and matmul with out= takes 62 us against 32 us for 5 x 16384 (products
#: therefore fresh below 2^16 points)
SCRATCH_MIN_POINTS = 1 << 14
#: below this many grid points the bump products A @ Q are fresh arrays (see above)
SCRATCH_PRODUCT_POINTS = 1 << 16
#: the scratch arena of a grid of n points holds ARENA_POINTS n doubles (a step's temporaries:
#: the tail model 5 n, the jump rounds (centres + 1) n, the inversion 5 n)
ARENA_POINTS = 8


class _Scratch:
    """The temporaries of one step carved one after another from this thread's arena of its
    grid size (``_work``; beyond the arena fresh arrays): the steps run one after another and
    none keeps a carved array past its own end, so each starts again at the arena's start and
    the solve touches one arena's pages instead of every temporary's."""

    def __init__(self, n: int):
        self.active = n >= SCRATCH_MIN_POINTS  # else every take is a fresh array
        self.buf = _work("arena", (ARENA_POINTS * n,)) if self.active else None
        self.at = 0

    def take(self, shape: tuple, dtype=float) -> np.ndarray:
        dt = np.dtype(dtype)
        count = math.prod(shape) * (dt.itemsize // 8)
        end = self.at + count
        if not self.active or end > self.buf.size:
            return np.empty(shape, dt)
        out = self.buf[self.at : end].view(dt).reshape(shape)
        self.at = end + (-end) % 8  # the next one on 64 bytes
        return out


def _work(tag: str, shape: tuple, dtype=float) -> np.ndarray:
    """A scratch array of this thread for the temporary ``tag`` (contents undefined), the same
    array on every call with that tag, shape and dtype: a large array written for the first
    time costs a page fault per 4 kB (~7 ms per 16 MB at v = 0.005), so the solve's
    full-grid temporaries are written into kept ones. Never returned or stored by the caller;
    beyond WORK_BYTES the least recently used are dropped."""
    store = getattr(_WORK, "store", None)
    if store is None:
        store = _WORK.store = {}
    key = (tag, shape, np.dtype(dtype).char)
    out = store.pop(key, None)
    if out is None:
        out = np.empty(shape, dtype)
        total = out.nbytes + sum(a.nbytes for a in store.values())
        while store and total > WORK_BYTES:
            total -= store.pop(next(iter(store))).nbytes
    store[key] = out  # the most recently used last
    return out


@dataclass(frozen=True, eq=False)
class _GridArrays:
    j: np.ndarray
    xi: np.ndarray
    xh: np.ndarray
    eta: np.ndarray
    shift: np.ndarray
    period: float
    deta: float

    @cached_property
    def shift_scaled(self) -> np.ndarray:
        """shift dxi/(2 pi): the inverse transform's weight and half-shift phase."""
        return self.shift * ((2.0 * np.pi / self.period) / (2 * np.pi))

    @cached_property
    def one_plus_xi(self) -> np.ndarray:
        return 1.0 + self.xi

    @cached_property
    def minus_xi2(self) -> np.ndarray:
        return -(self.xi * self.xi)

    @cached_property
    def i_over_xi(self) -> np.ndarray:
        return 1j / self.xi

    @cached_property
    def inv_xh(self) -> np.ndarray:
        return 1.0 / self.xh

    @cached_property
    def xi_sorted(self) -> np.ndarray:
        """xi in increasing order (fftshift'ed: position i holds FFT index (i + n/2) mod n)."""
        out = np.fft.fftshift(self.xi)
        out.flags.writeable = False
        return out

    @cached_property
    def xi_max(self) -> float:
        return float(np.max(np.abs(self.xi)))

    @cached_property
    def top(self) -> np.ndarray:
        """The top tenth of |xi| (the error estimate's spectral tail)."""
        return np.abs(self.xi) > 0.9 * self.xi_max

    @cached_property
    def top_start(self) -> int:
        """The first index of ``top`` on the positive half xh (increasing: top is xh[i:])."""
        top_h = self.top[: self.xh.size]
        start = int(np.argmax(top_h)) if np.any(top_h) else top_h.size
        if not np.all(top_h[start:]):  # pragma: no cover - xh increases
            raise AssertionError("the top tenth of |xi| is not a final range of xh")
        return start

    @cached_property
    def edge(self) -> np.ndarray:
        """|eta| > 0.45 period (the error estimate's aliasing)."""
        return np.abs(self.eta) > 0.45 * self.period

    @cached_property
    def _e_int(self) -> dict:
        return {}

    def e_int(self, c: int) -> tuple[np.ndarray, np.ndarray]:
        """(cos, sin) of c k on the positive half (e^{ick}: the bumps' centres, the probes)."""

        def build():
            if -c in self._e_int:
                er, ei = self._e_int[-c]
                return er, -ei
            ang = c * self.xh
            return np.cos(ang), np.sin(ang)

        return self._table(self._e_int, c, build)

    @cached_property
    def _far_fields(self) -> dict:
        return {}

    def far_field_terms(self, m: int, beta: float) -> tuple[np.ndarray, np.ndarray]:
        """(1/P, P'/P^2) at z = i xi on the positive half, P the cut-off polynomial of order m
        and rate beta (``_cutoff_polynomial``): the far field's transform is m! b^m (C/P +
        B P'/P^2); in real arithmetic, P = re + i im."""
        return self._table(self._far_fields, (m, beta), lambda: self._far_field_terms(m, beta))

    def _far_field_terms(self, m: int, beta: float) -> tuple[np.ndarray, np.ndarray]:
        c, dc = _cutoff_polynomial(m, beta)
        re, im = _poly_at_imaginary(c, self.xh)
        dre, dim = _poly_at_imaginary(dc, self.xh)
        inv2 = 1.0 / (re * re + im * im) ** 2
        conj2 = (re * re - im * im) - 2j * (re * im)  # conj(P)^2: 1/P^2 = conj P^2/|P|^4
        return (re + 1j * im) * conj2 * inv2, (dre + 1j * dim) * conj2 * inv2

    @staticmethod
    def _table(store: dict, key, build):
        """store[key], built on first use under a lock (solves may run in threads)."""
        with _GRID_TABLES_LOCK:
            if key not in store:
                store[key] = build()
            return store[key]

    @cached_property
    def _e_stacks(self) -> dict:
        return {}

    def e_stack(self, centres: tuple) -> tuple[np.ndarray, np.ndarray]:
        """(cos, sin) of c k for several centres c, stacked (rows: centres)."""

        def build():
            nh = self.xh.size
            Er, Ei = np.empty((len(centres), nh)), np.empty((len(centres), nh))
            for r, c in enumerate(centres):
                Er[r], Ei[r] = self.e_int(c)
            return Er, Ei

        return self._table(self._e_stacks, centres, build)

    @cached_property
    def _probes(self) -> dict:
        return {}

    def probe_weights(self, offsets: tuple) -> np.ndarray:
        """Rows e^{-ikd} (-ik)^q, q = 0..3 (outer), d in offsets (inner), on the positive half:
        the direct sums of the remainder's derivatives at eta = d."""

        def build():
            x = self.xh
            powers = (np.ones_like(x), -1j * x, -(x * x) + 0j, 1j * x**3)  # (-ik)^q
            rows = []
            for pq in powers:
                for d in offsets:
                    er, ei = self.e_int(-d)
                    rows.append((er + 1j * ei) * pq)
            return np.stack(rows)

        return self._table(self._probes, offsets, build)

    @cached_property
    def _bases(self) -> dict:
        return {}

    def bump_basis(self, ell: float) -> _BumpBasis:
        """The bump basis of scale ell on this grid; the last two scales are kept (the
        rounds of one solve and its components share one, every v >= 0.5 shares ell = 1)."""
        with _GRID_TABLES_LOCK:
            if ell not in self._bases:
                reuse = None
                if len(self._bases) >= 2:
                    old = self._bases.pop(next(iter(self._bases)))
                    # its rows are rewritten only if nothing else holds them or it (no solve
                    # in another thread is using that basis, no view of a row is kept): with
                    # the dict's reference gone, the counts are the holder (the name old, the
                    # basis's attribute) and getrefcount's argument
                    if (
                        2 * self.xh.size >= SCRATCH_MIN_POINTS
                        and sys.getrefcount(old) == 2
                        and sys.getrefcount(old.Qr) == 2
                        and sys.getrefcount(old.Qi) == 2
                    ):
                        reuse = old
                    del old
                self._bases[ell] = _BumpBasis(self, ell, reuse)
            return self._bases[ell]

    def kept(self, limit: float) -> np.ndarray:
        """Indices of |eta| <= limit in increasing eta (two ranges: cheap, not cached)."""
        n = self.j.size
        m = int(np.floor(limit / self.deta + 1e-9))
        return np.r_[np.arange(n - m, n), np.arange(0, m + 1)]


@lru_cache(maxsize=8)
def _grid_arrays(n: int, deta: float, period: float) -> _GridArrays:
    """The arrays of a grid, shared by every solve on it (read-only)."""
    j = np.fft.fftfreq(n, d=1.0 / n)
    dxi = 2.0 * np.pi / period
    xi = (j + 0.5) * dxi
    eta = j * deta
    ang = -0.5 * dxi * eta
    shift = np.cos(ang) + 1j * np.sin(ang)
    for a in (j, xi, eta, shift):
        a.flags.writeable = False
    return _GridArrays(j, xi, xi[: n // 2], eta, shift, period, deta)


@dataclass(frozen=True)
class TailModel:
    """Step "tail model": M = a2/(k^2+l^2) + b4/(k^2+l^2)^2 + c6/(..)^3 + c8/(..)^4.

    a2, b4 match ln S to O(k^-4) at large k; c6 (and at low speed c8) are devices that zero
    sigma(0) (and sigma''(0)) of the remainder rho = ln S - M on the grid, so that its
    trapezoid projection onto eta > 0 has no endpoint error at those orders. Each term's
    projection P+ onto eta > 0 is known in closed form (`plus`).
    """

    lam: float
    a2: float
    b4: float
    c6: float
    c8: float = 0.0

    def values(self, k) -> np.ndarray:
        den = np.asarray(k, dtype=float) ** 2 + self.lam**2
        return self.a2 / den + self.b4 / den**2 + self.c6 / den**3 + self.c8 / den**4

    def plus(self, k) -> np.ndarray:
        """P+[M](k) = int_0^inf sigma_M(eta) e^{ik eta} d eta (Im k > -lam)."""
        lam, a2, b4, c6, c8 = self.lam, self.a2, self.b4, self.c6, self.c8
        if np.isrealobj(k):  # q = 1/(lam - ik) = (lam + ik)/(lam^2 + k^2): no complex division
            k = np.asarray(k, dtype=float)
            den = 1.0 / (lam * lam + k * k)
            q = (lam * den) + 1j * (k * den)
        else:
            k = np.asarray(k, dtype=complex)
            q = 1.0 / (lam - 1j * k)
        out = (
            a2 / (2 * lam) * q
            + b4 / (4 * lam**3) * (q + lam * q * q)
            + c6 / (16 * lam**5) * (3 * q + 3 * lam * q * q + 2 * lam**2 * q**3)
        )
        if c8:  # P+ of c8/(k^2+l^2)^4: sigma = c8 e^{-l eta}(15 + 15 l eta + 6 (l eta)^2
            # + (l eta)^3)/(96 l^7)
            out = out + c8 / (96 * lam**7) * (
                15 * q + 15 * lam * q**2 + 12 * lam**2 * q**3 + 6 * lam**3 * q**4
            )
        return out

    def dplus0(self) -> complex:
        """d/dk P+[a2, b4, c6 terms] at k = 0 (d q^m/dk = i m q^(m+1), q(0) = 1/l)."""
        lam, a2, b4, c6 = self.lam, self.a2, self.b4, self.c6
        return (
            1j * a2 / (2 * lam**3)
            + 3j * b4 / (4 * lam**5)
            + 1j * c6 / (16 * lam**5) * (3 + 6 + 6) / lam**2
        )

    def dplus0_c8(self) -> complex:
        """d/dk P+[c8 term] at k = 0: 105 i c8/(96 l^9)."""
        return 105j * self.c8 / (96 * self.lam**9)


@dataclass(frozen=True, eq=False)
class CauchySplit:
    """Step "Cauchy split": the factor S = S+ S- (S even, so S-(k) = S+(-k)).

    ln S+ = P+[M] + rho_+, rho_+ the FFT projection of sigma_rho onto eta > 0 (with weight 1/2
    at eta = 0). Point values: on the real axis by 20-point barycentric interpolation of the
    grid values (ln S+ is analytic within ~d of the axis and the step 2 pi/P <= 0.31 d, so
    ~0.3^20 ~ 1e-11); at k = 0 and off the axis (Im k > 0) by the direct sum over sigma_+.
    """

    grid: Grid
    model: TailModel
    sig_plus: np.ndarray  # sigma_rho on eta >= 0 (weight 1/2 at 0), zero elsewhere
    rho_plus: np.ndarray  # its projection on the grid

    @cached_property
    def log_plus_grid(self) -> np.ndarray:
        """ln S+ at the grid's xi."""
        return self.model.plus(self.grid.xi) + self.rho_plus

    @cached_property
    def log_plus_half(self) -> np.ndarray:
        """ln S+ on the grid's positive half (the other half is its conjugate mirror)."""
        half = self.grid.n // 2
        m = self.model
        return _kernels().log_plus_real(
            self.grid.xh, np.ascontiguousarray(self.rho_plus[:half]), m.lam, m.a2, m.b4, m.c6, m.c8
        )

    def log_minus_grid(self) -> np.ndarray:
        """ln S- = ln S+(-xi) at the grid's xi (xi[n-1-j] = -xi[j])."""
        return self.log_plus_grid[::-1]

    @cached_property
    def _direct(self):
        # point values of ln S+: the direct sum over sigma_+ at k = 0 (value and slope);
        # sigma_+ is zero beyond the first half (eta < 0), which alone is read
        half = self.grid.n // 2
        sp = np.ascontiguousarray(self.sig_plus[:half])
        eta = np.ascontiguousarray(self.grid.eta[:half])
        return _kernels().direct_points(sp, eta, float(self.grid.deta), 1e-17)

    def log_plus_at(self, k) -> np.ndarray:
        """ln S+ at real k (barycentric interpolation of the grid values)."""
        # xi is in FFT order (0.5, 1.5, ..., then the negatives): sorted, it is fftshift'ed,
        # sorted position i holding FFT index (i + n/2) mod n (the windows' values read there)
        xi_sorted = self.grid._arrays.xi_sorted
        n = xi_sorted.size
        k = np.atleast_1d(np.asarray(k, dtype=float))
        out = np.empty(k.shape, dtype=complex)
        c = np.searchsorted(xi_sorted, k)
        inner = (c >= 10) & (c + 10 <= n)
        if np.any(inner):  # 20-point windows, all at once
            win = c[inner][:, None] + np.arange(-10, 10)[None, :]
            vals = np.ascontiguousarray(self.rho_plus[(win + n // 2) % n])
            xs = np.ascontiguousarray(xi_sorted[win])
            res = np.empty(vals.shape[0], dtype=complex)
            out[inner] = _kernels().barycentric_rows(xs, vals, k[inner], res)
        for i in np.flatnonzero(~inner):  # windows cut by the grid's ends
            sl = np.arange(max(c[i] - 10, 0), min(c[i] + 10, n))
            out[i] = _barycentric(xi_sorted[sl], self.rho_plus[(sl + n // 2) % n], k[i])
        return self.model.plus(k) + out

    def log_plus_direct(self, k) -> np.ndarray:
        """ln S+ at k with Im k >= 0 by the direct sum over the stored sigma_+."""
        sp_eta, sp_val = self._direct
        k = np.atleast_1d(np.asarray(k, dtype=complex))
        if not np.any(k):  # k = 0 (the far field): e^{0} = 1 exactly, the same product
            return self.model.plus(k) + np.ones((k.size, sp_eta.size), dtype=complex) @ sp_val
        return self.model.plus(k) + np.exp(1j * np.outer(k, sp_eta)) @ sp_val

    def dlog_plus0(self) -> complex:
        """d/dk ln S+ at k = 0."""
        sp_eta, sp_val = self._direct
        out = self.model.dplus0() + np.sum(1j * sp_eta * sp_val)
        return out + self.model.dplus0_c8() if self.model.c8 else out

    @cached_property
    def _head(self) -> np.ndarray:
        # sigma_+ deta on eta >= 0, cut where it has decayed below 1e-15 of its largest value
        head = self.sig_plus[: self.grid.n // 2] * self.grid.deta
        big = np.flatnonzero(np.abs(head) > 1e-15 * np.max(np.abs(head)))
        return head[: int(big[-1]) + 1]

    def log_plus_upper(self, k) -> np.ndarray:
        """ln S+ at many k with Im k > 0: blocked sum over sigma_+ where it has not decayed
        (one call for all the points: the sum reads sigma_+ once)."""
        k = np.atleast_1d(np.asarray(k, dtype=complex))
        return self.model.plus(k) + _exp_sum(self._head, self.grid.deta, k)


def cauchy_split_step(grid: Grid, model: TailModel, rho: np.ndarray) -> CauchySplit:
    """sigma(eta) = (1/2pi) int rho e^{-i k eta} dk on the grid; rho_+ = F[H sigma].

    rho is real and even, and only eta = j deta >= 0 (j < n/2) is projected: on the
    half-shifted grid (k_m = (m + 1/2) dxi, dxi deta = 2 pi/n) both sums are real transforms of
    length n/2 instead of complex FFTs of length n:
    sigma_j = (dxi/2pi) 2 sum_{m<n/2} rho_m cos(pi j (2m+1)/n) (a DCT-II), and
    rho_+(k_m) = deta sum_j s_j e^{i pi j (2m+1)/n} with s = sigma (1/2 at j = 0) (a DCT-III and
    a DST-III), mirrored to k < 0 (rho_+(-k) = conj rho_+(k))."""
    n, half = grid.n, grid.n // 2
    # the temporaries in this thread's scratch arrays (``_work``; transforms in place), the
    # operations of the NumPy expressions in their order; sig_plus and rho_plus are fresh
    arena = _Scratch(n)
    sp = arena.take((half,))
    sp[:] = rho[:half]
    sp = scipy.fft.dct(sp, type=2, workers=1, overwrite_x=True)
    np.multiply(grid.dxi / (2 * np.pi), sp, out=sp)  # sigma; sp = sigma with sp[0] halved
    sp[0] *= 0.5
    x = np.multiply(0.5, sp, out=arena.take((half,)))
    x[0] = sp[0]
    re = scipy.fft.dct(x, type=3, workers=1, overwrite_x=True)
    y = arena.take((half,))
    np.multiply(0.5, sp[1:], out=y[:-1])
    y[-1] = 0.0
    im = scipy.fft.dst(y, type=3, workers=1, overwrite_x=True)
    # rho_plus = mirror(deta (re + i im)), one compiled pass
    rho_plus = _kernels().split_outputs(re, im, float(grid.deta), np.empty(n, dtype=complex))
    sig_plus = np.zeros(n)
    sig_plus[:half] = sp
    return CauchySplit(grid, model, sig_plus, rho_plus)


def t_plus_grid_step(kr: KernelRoots, grid: Grid) -> np.ndarray:
    """T+ on the grid (``_t_plus_half`` mirrored: T+(-k) = conj T+(k))."""
    return mirror(_t_plus_half(kr, grid))


def _t_plus_half(kr: KernelRoots, grid: Grid) -> np.ndarray:
    """T+ on the grid (the rational factor of L0+ over the real and the split complex roots).

    For real k, T+(-k) = conj T+(k) (T+'s roots are symmetric under zeta -> -conj zeta) and
    xi[n-1-j] = -xi[j]: the complex part is computed on xi[:n/2], in chunks of products that
    cannot overflow, and mirrored.
    """
    cplx = kr.cplx
    x = grid.xh
    if not cplx.size:
        return _T_plus_real(x, kr.r, kr.e, kr.side)
    x2 = x * x
    sel = kr.side < 0
    log_num, sign = _log_abs_root_product(x2, kr.r[sel], kr.e[sel])
    big = np.log10(float(np.max(x2)) + float(np.max(np.abs(cplx.z))) ** 2 + 10.0)
    chunk = max(1, int(280.0 / (big + 1.0)))
    # T+'s factor of a quadruple: (k - conj z)(k + z) = k^2 - |z|^2 + 2i Im(z) k; of an
    # imaginary pair: k + iy; multiplied in chunks (compiled). ln T+ in real arithmetic: per
    # chunk ln|p| = ln hypot(Re p, Im p) and arg p = atan2(Im p, Re p) (the complex log's own
    # parts, 3.5x cheaper than np.log of a complex array; ln|p| differs by round-off)
    args = (
        np.ascontiguousarray(x, dtype=float),
        np.ascontiguousarray(cplx.z, dtype=complex),
        np.ascontiguousarray(cplx.e, dtype=float),
        np.ascontiguousarray(cplx.imaginary, dtype=np.bool_),
    )
    power = 2.0 * float(np.sum(kr.e[sel])) + float(np.sum(kr.lower_ez))
    # ln(k + i) = ln(1 + k^2)/2 + i atan2(1, k)
    lt_re = log_num - (0.5 * power) * np.log1p(x2)
    lt_im = -power * np.arctan2(1.0, x)
    for start in range(0, cplx.size, chunk):
        pr, pi = _kernels().complex_factor_product(*args, start, min(start + chunk, cplx.size))
        lt_re += np.log(np.hypot(pr, pi))
        lt_im += np.arctan2(pi, pr)
    # e^{z} as e^{Re z} (cos + i sin)(Im z): vectorised real functions, not a complex exp
    mod = sign * np.exp(lt_re)
    return mod * np.cos(lt_im) + 1j * (mod * np.sin(lt_im))


def _numerator_product(lat: Lattice, k, v: float, grid: bool = False):
    """prod over the numerator factors of f(k) (real k: the factorised forms, ``grid``: their
    grid forms, ``Branch.f_grid``; complex k: the analytic continuation)."""
    k = np.asarray(k)
    cplx = np.iscomplexobj(k)
    out = None
    for b in lat.numerator:
        f = b.f_complex(k, v) if cplx else (b.f_grid(k, v) if grid else b.f(k, v))
        out = f if out is None else out * f
    return out


def _P(kr: KernelRoots, k, component: int | None):
    """The component's numerator P_a (component None: the bond elongation's P_w)."""
    lat = kr.lattice
    if component is None:
        return lat.w_numerator(k, kr.v)
    return lat.component_numerator(component, k, kr.v)


def _P_at(kr: KernelRoots, p, component: int | None) -> complex:
    """P at one point (real or complex; a constant P comes back as a 0-d array)."""
    return complex(np.ravel(_P(kr, np.array([p]), component))[0])


def u_grid_step(
    kr: KernelRoots, grid: Grid, split: CauchySplit, Tp: np.ndarray, component: int | None = None
) -> np.ndarray:
    """U on the full grid (``_u_half`` mirrored) from T+ on the full grid."""
    return mirror(_u_half(kr, grid, split, Tp[: grid.n // 2], component))


def _u_half(
    kr: KernelRoots, grid: Grid, split: CauchySplit, Tp_h: np.ndarray, component: int | None = None
) -> np.ndarray:
    """U = M W+ = P S+ T+/((1 - ik) prod_num f) on the grid (eq. (1) of the module docstring):
    on the positive half, mirrored (U(-k) = conj U(k))."""
    xh = grid.xh
    lsp = split.log_plus_half
    # S+ = e^{Re} (cos + i sin)(Im): three real (vectorised) functions, not a complex exp
    # (the grid passes' sine and cosine, atlas.lattices.trig: within 2 ulp of libm's, 10x faster;
    # taken inside the compiled pass below they are not vectorised: 4x slower)
    mod = np.exp(lsp.real)
    sn, cs = trig.sin_cos(lsp.imag)
    # fresh writable arrays: one compiled signature whatever the lattice returns
    P = np.array(np.broadcast_to(_P(kr, xh, component), xh.shape), dtype=float)
    Q = np.array(_numerator_product(kr.lattice, xh, kr.v, grid=True), dtype=float)
    # 1/(1 - ik) = (1 + ik)/(1 + k^2): no complex division
    Tp_h = np.ascontiguousarray(Tp_h, dtype=complex)
    return _kernels().u_half(mod, cs, sn, Tp_h, xh, P, Q)


def _factor_values(kr: KernelRoots, which: int, j: int, p, complex_arg: bool):
    """(f_j'(p), prod over the other factors of side ``which`` (+1 numerator, -1 denominator)
    of f(p)) for the factor j (index into lattice.factors)."""
    lat, v = kr.lattice, kr.v
    bj, _ = lat.factors[j]
    dfj = bj.df(p, v)
    rest = 1.0 + 0j if complex_arg else 1.0
    for i, (b, e) in enumerate(lat.factors):
        if e == which and i != j:
            rest = rest * (b.f_complex(p, v) if complex_arg else b.f(p, v))
    return dfj, rest


def poles_step(kr: KernelRoots, split: CauchySplit, component: int | None = None) -> list:
    """Step "poles": the real poles of U (waves) with their residues (w0 = 1).

    Behind: upper roots p of a numerator factor f_j, poles of M = P/prod_num f: residue
    W+(p) P(p)/(f_j'(p) prod_{i != j} f_i(p)), W+ = S+ T+/(1 - ik). Ahead: lower roots q of a
    denominator factor, poles of T+: residue S+(q) Res T+(q) M(q)/(1 - iq),
    Res T+(q) = (q + i)^2/(2q) x (T+ without that root's factor). All poles at once.
    """
    v, r, e, side = kr.v, kr.r, kr.e, kr.side
    lat = kr.lattice
    behind = (e > 0) & (side > 0)
    ahead = (e < 0) & (side < 0)
    idx = np.flatnonzero(behind | ahead)
    if not idx.size:
        return []
    # ln T+ at +-r_j (the lower roots without their own factor), every root at once
    ltp = _log_T_plus_table(kr)[idx]
    p = np.stack([r[idx], -r[idx]], axis=1)  # (n, 2)
    pf = p.ravel()
    Sp = np.exp(split.log_plus_at(pf)).reshape(p.shape)
    P = np.broadcast_to(_P(kr, pf, component), pf.shape).reshape(p.shape)
    W = Sp * np.exp(ltp) / (1.0 - 1j * p)
    R = np.empty(p.shape, dtype=complex)
    fac = kr.roots.factor[idx]
    isb = behind[idx]
    if np.any(isb):  # Res M(p) W+(p): the numerator's other factors and f_j'
        pb, jb = p[isb], fac[isb]
        den = np.empty(pb.shape)
        for j in np.unique(jb):
            m = jb == j
            dfj, rest = _factor_values(kr, +1, int(j), pb[m], False)
            den[m] = dfj * rest
        R[isb] = W[isb] * P[isb] / den
    if np.any(~isb):  # Res W+(q) M(q)
        q = p[~isb]
        Q = _numerator_product(lat, q, v)
        R[~isb] = (
            Sp[~isb] * (q + 1j) ** 2 * np.exp(ltp[~isb]) / (2.0 * q) / (1.0 - 1j * q) * P[~isb] / Q
        )
    poles = []
    for k in range(idx.size):
        sd = +1 if isb[k] else -1
        for col in (0, 1):
            poles.append(Pole(float(p[k, col]), complex(R[k, col]), sd))
    return poles


def quasi_poles_step(kr: KernelRoots, split: CauchySplit, component: int | None = None) -> list:
    """The complex poles of the split-off complex roots: decaying quasi-waves.

    An upper root z of a numerator factor f_j is a pole of M: residue W+(z) P(z)/(f_j'(z)
    prod_{i != j} f_i(z)), W+ = S+ T+/(1 - ik) in the upper half plane (S+ by the direct sum). A
    lower root p of a denominator factor f_j is a pole of L0+ = L0/L0-, L0-(p) = S+(-p) T-(p)
    (S even): U's residue is P(p) (1 + p^2)/(p^2 f_j'(p) prod_{den i != j} f_i(p)) /
    (L0-(p) (1 - ip)) (prod_num f cancels between M and L0). Every factor is evaluated where it
    is analytic. The mirror pole -conj(p) carries -conj(R) (u is real); an imaginary pole is
    its own mirror.
    """
    cplx = kr.cplx
    if not cplx.size:
        return []
    # the pole p of each root, and the upper-half-plane point where S+ is needed (k = p for a
    # numerator root, -p for a denominator root: S-(p) = S+(-p)); S+ at all of them in one sum
    p_all = np.where(cplx.e > 0, cplx.z, np.where(cplx.imaginary, -cplx.z, np.conj(cplx.z)))
    k_up = np.where(cplx.e > 0, p_all, -p_all)
    lsp_all = split.log_plus_upper(k_up)
    out = []
    for p, lsp, ej, j, im in zip(p_all, lsp_all, cplx.e, cplx.factor, cplx.imaginary, strict=True):
        p, lsp = complex(p), complex(lsp)
        Pp = _P_at(kr, p, component)
        dfj, rest = _factor_values(kr, +1 if ej > 0 else -1, int(j), p, True)
        if ej > 0:
            lp = lsp + complex(_log_T_plus(p, kr)[()])
            R = np.exp(lp) / (1.0 - 1j * p) * Pp / (complex(dfj) * complex(rest))
            sd = +1
        else:
            res_L0 = (1.0 + p * p) / (p * p) / (complex(dfj) * complex(rest))
            l_minus = lsp + complex(_log_T_minus(p, kr)[()])
            R = Pp * res_L0 * np.exp(-l_minus) / (1.0 - 1j * p)
            sd = -1
        if im:
            out.append(Pole(complex(p), complex(R), sd, mirrored=False))
        else:
            out.append(Pole(complex(p), complex(R), sd))
            out.append(Pole(complex(-np.conj(p)), complex(-np.conj(R)), sd))
    return out


def far_field_step(kr: KernelRoots, split: CauchySplit, component: int | None = None):
    """Step "far field": (B, C, L0+(0)) from the Laurent expansion of U at the double pole 0.

    U ~ mu2 W+(k)/k^2 (mu2 = lim k^2 M: -1/L0(0) for w, the lattice's ``component_far_field``
    for a component) with W+ ~ L0+(0) [1 + (d ln L0+(0) + i) k]: u ~ C - B eta behind, with
    B = -mu2 L0+(0) and C = i a_-1.
    """
    v, lat = kr.v, kr.lattice
    log_Sp0 = split.log_plus_direct(0.0)[0]
    dlog_Sp0 = split.dlog_plus0()
    # d/dk ln T+ at 0: 2i per lower real root pair, e (i - 1/zeta) per complex root of T+
    dlog_Tp0 = 2j * float(np.sum(kr.e[kr.side < 0]))
    if kr.lower_z.size:
        dlog_Tp0 = dlog_Tp0 + complex(np.sum(kr.lower_ez * (1j - 1.0 / kr.lower_z)))
    L0p0 = np.exp(log_Sp0 + _log_T_plus(0.0, kr))
    mu2 = -1.0 / lat.L0_at_zero(v) if component is None else lat.component_far_field(component, v)
    a_m2 = mu2 * L0p0
    a_m1 = mu2 * L0p0 * (dlog_Sp0 + dlog_Tp0 + 1j)
    B = -a_m2
    C = 1j * a_m1
    if abs(B.imag) > 1e-8 * abs(B) or abs(C.imag) > 1e-6 * max(1.0, abs(C)):
        warnings.warn(f"far field not real at v={v}: B={B}, C={C}", AccuracyWarning, stacklevel=4)
    return float(B.real), float(C.real), float(np.real(L0p0))


def tip_slope_step(kr: KernelRoots, grid: Grid, model: TailModel, sigma0_rho: float) -> float:
    """Step "tip slope": w'(0)/w0 = A - 1 with L0+ ~ 1 + iA/k at infinity.

    A = sigma(0) + A_T, sigma(0) = (1/2pi) int ln S: the model's part in closed form, the grid
    sum of rho (before the devices c6, c8, whose grid sums miss large tails) and the tail of rho
    beyond the Nyquist wavenumber, rho ~ a6r/k^6 (+ a8r/k^8 at low speed): ln S = ... + a6/k^6
    with a6 = 1/3 + tail_coefficient(3) + sum e (r^6+1)/3 (+ the complex roots' share), minus
    the model's a2 l^4 - 2 b4 l^2, so add 2 a6r/(5 Xi^5)/(2 pi). T+ ~ 1 + i A_T/k with
    A_T = sum over T+'s roots of e (i zeta - 1): -2e per real pair.
    """
    v, r, e = kr.v, kr.r, kr.e
    lam, a2, b4 = model.lam, model.a2, model.b4
    lat = kr.lattice
    a6 = 1.0 / 3.0 + lat.tail_coefficient(3, v) + float(np.sum(e * (r**6 + 1.0))) / 3.0
    a6 += _complex_moment(kr, 3)
    a6r = a6 - a2 * lam**4 + 2.0 * b4 * lam**2
    xi_edge = float(np.max(np.abs(grid.xi))) + 0.5 * grid.dxi
    sigma0 = a2 / (2 * lam) + b4 / (4 * lam**3) + sigma0_rho
    sigma0 += 2.0 * a6r / (5.0 * xi_edge**5) / (2.0 * np.pi)
    if kr.low:
        # with Nyquist 32/v the k^-8 term counts too (measured: 9e-7 in the tip slope at
        # v = 0.005 without it): a8 = -1/4 + tail_coefficient(4) + sum e (r^8 - 1)/4, the
        # model's share -a2 l^6 + 3 b4 l^4 removed
        a8 = -0.25 + lat.tail_coefficient(4, v) + float(np.sum(e * (r**8 - 1.0))) / 4.0
        a8 += _complex_moment(kr, 4)
        a8r = a8 + a2 * lam**6 - 3.0 * b4 * lam**4
        sigma0 += 2.0 * a8r / (7.0 * xi_edge**7) / (2.0 * np.pi)
    A = sigma0 - 2.0 * float(np.sum(e[kr.side < 0]))  # L0+ ~ 1 + i A/k at infinity
    if kr.lower_z.size:
        A += float(np.real(np.sum(kr.lower_ez * (1j * kr.lower_z - 1.0))))
    return float(A - 1.0)


def _poly_at_imaginary(c: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Re, Im) of sum_k c_k (i x)^k for real coefficients c (ascending) and real x, in real
    arithmetic: the even powers give the real part, the odd ones the imaginary (Horner in x^2)."""
    t = x * x
    even = c[0::2] * (-1.0) ** np.arange(len(c[0::2]))
    odd = c[1::2] * (-1.0) ** np.arange(len(c[1::2]))
    re = np.zeros_like(x) + even[-1]
    for a in even[-2::-1]:
        re = re * t + a
    im = np.zeros_like(x) + odd[-1]
    for a in odd[-2::-1]:
        im = im * t + a
    return re, im * x


@lru_cache(maxsize=16)
def _cutoff_polynomial(m: int, b: float) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients (ascending) of P(z) = prod_{j=0..m} (z + j b) and of P'(z): the cut-off's
    sum_j C(m, j) (-1)^j/(z + j b) = m! b^m/P(z) (partial fractions)."""
    c = np.poly(-b * np.arange(m + 1))[::-1].real  # ascending powers
    dc = c[1:] * np.arange(1, c.size)
    c.flags.writeable = dc.flags.writeable = False
    return c, dc


@lru_cache(maxsize=16)
def _cutoff_parity_rows(m: int, b: float) -> np.ndarray:
    """The cut-off polynomial's coefficients split for ``_poly_at_imaginary``: row 0 the even
    ones times (-1)^k (the real part of P(i x) in powers of x^2), row 1 the odd ones (the
    imaginary part over x), zero-padded to one length."""
    c, _ = _cutoff_polynomial(m, b)
    even = c[0::2] * (-1.0) ** np.arange(len(c[0::2]))
    odd = c[1::2] * (-1.0) ** np.arange(len(c[1::2]))
    out = np.zeros((2, max(even.size, odd.size)))
    out[0, : even.size], out[1, : odd.size] = even, odd
    out.flags.writeable = False
    return out


def subtraction_step(U: np.ndarray, grid: Grid, poles, B: float, C: float, res: Resolution):
    """(U_sub, near) on the full grid: ``_subtract_half`` mirrored."""
    U_sub, near = _subtract_half(U[: grid.n // 2], grid, poles, B, C, res)
    return mirror(U_sub), np.concatenate([near, near[::-1]])


def _subtract_half(U_h: np.ndarray, grid: Grid, poles, B: float, C: float, res: Resolution):
    """Step "subtraction": U minus the transforms of the waves (and quasi-waves) and of the far
    field, each with the cut-off (1 - e^{-beta |eta|})^m. Returns (U_sub, near), near marking
    grid points within 1e-7 dxi of a pole (left to interpolation).

    Computed on the positive half and mirrored (every term's pair, p and -conj p, gives a
    Hermitian transform). With z = i (xi - p), b = +-beta: sum_j C(m,j) (-1)^j/(z + j b) =
    m! b^m/P(z), P(z) = prod_j (z + j b), a polynomial with real coefficients evaluated in real
    arithmetic at z = i x; the far field sum_j C(m,j) (-1)^j [C/(z + j b) + B/(z + j b)^2] =
    m! b^m (C P + B P')/P^2 at z = i xi. A pole's term falls like |xi - p|^-(m+1), so beyond a
    window where it is below 1e-13 |R| it is dropped (the jump this leaves is far below the
    FFT's round-off)."""
    xh, dxi, n = grid.xh, grid.dxi, grid.n
    half = n // 2
    m, beta = res.order, res.beta
    sub = np.zeros(half, dtype=complex)
    near = np.zeros(half, dtype=bool)
    mfact = float(factorial(m))
    window = (mfact * 1e13) ** (1.0 / (m + 1)) * beta
    if poles:
        amp = np.array(
            [1j * q.residue * mfact * ((1.0 if q.side > 0 else -1.0) * beta) ** m for q in poles],
            dtype=complex,
        )
        _kernels().subtract_poles(
            sub,
            near,
            xh,
            float(dxi),
            float(window),
            np.array([complex(q.p) for q in poles], dtype=complex),
            amp,
            np.array([q.side for q in poles], dtype=np.int64),
            _cutoff_parity_rows(m, beta),
            _cutoff_parity_rows(m, -beta),
            int(m),
            float(beta),
        )
    # the far field (C - B eta) H(-eta) (1 - e^{beta eta})^m: m! b^m (C/P + B P'/P^2) at
    # z = i xi, its two profiles kept with the grid
    X, Y = grid._arrays.far_field_terms(m, beta)
    sub += (mfact * beta**m) * (C * X + B * Y)
    return U_h - sub, near


def _interpolate_near_poles(U_reg: np.ndarray, near: np.ndarray, xi: np.ndarray) -> np.ndarray:
    # xi must increase (np.interp): the positive half of the grid, where U_reg is stored
    """The remainder at grid points on a pole (or not finite), linearly interpolated from the
    others: the remainder is smooth there (in place; returns U_reg)."""
    near = near | ~np.isfinite(U_reg)
    if np.any(near):
        idx = np.flatnonzero(~near)
        U_reg[near] = np.interp(xi[near], xi[idx], U_reg[idx].real) + 1j * np.interp(
            xi[near], xi[idx], U_reg[idx].imag
        )
    return U_reg


def _bumps_of(J: np.ndarray, weights, v: float) -> list:
    """Bumps of the profile sum_a weights[a] u_a from the jump table J[n, a, c] (centres
    c = -C..C): ``_bumps_from_table`` for all centres at once (one matrix product)."""
    return _bump_list(*_bump_arrays(J, weights, v), v)


def _bump_arrays(J: np.ndarray, weights, v: float) -> tuple[np.ndarray, np.ndarray]:
    """``_bumps_of`` as arrays: the centres with a nonzero jump (int64) and the coefficients
    a_n of each bump (rows), scale ell = min(1, 2v)."""
    # sum_a weights[a] J[n, a, c], the Taylor coefficients t = jw ell^n/n! and
    # a_n = sum_{k<=n} t_k/(n-k)!, in one compiled pass (~30 NumPy calls on a few entries)
    n_ord = J.shape[0]
    return _kernels().bump_coefficients(
        np.ascontiguousarray(J, dtype=float),
        np.ascontiguousarray(weights, dtype=float).reshape(-1),
        _taylor_scale(min(1.0, 2.0 * v), n_ord).reshape(-1),
        _EXP_TRUNC_C[n_ord],
    )


@lru_cache(maxsize=16)
def _taylor_scale(ell: float, size: int) -> np.ndarray:
    """ell^n/n!, n = 0..size-1, as a column (read-only)."""
    order = np.arange(size)
    out = (ell**order / _FACTORIALS[:size])[:, None]
    out.flags.writeable = False
    return out


def _bump_list(centres: np.ndarray, A: np.ndarray, v: float) -> list:
    """The bumps (c, coefficients, ell) of ``_bump_arrays``' arrays."""
    ell = min(1.0, 2.0 * v)
    return [(float(c), tuple(float(x) for x in A[i]), ell) for i, c in enumerate(centres)]


def _bumps_at_arrays(centres, A, ell: float, x: np.ndarray, n_orders: int) -> np.ndarray:
    """The derivatives of orders 0..n_orders-1 of the bumps at the points x (shape (n_orders,
    len(x))): the compiled analytic parts with the bumps alone, e^{-y} Q(y) with Q = A M_q^T
    per order (``_derivative_matrix``)."""
    x = np.ascontiguousarray(x, dtype=float)
    if not len(centres):
        return np.zeros((n_orders, x.size))
    none_c, none_i = np.zeros(0, dtype=complex), np.zeros(0, dtype=np.int64)
    cs = np.asarray(centres, dtype=float)
    ells = np.full(cs.size, ell)
    Qs = np.empty((n_orders, *A.shape))
    for q in range(n_orders):
        Qs[q] = A @ _derivative_matrix(q, A.shape[1]).T
    # every order in one compiled call (the same doubles as one call per order)
    return _kernels().analytic_parts_orders(
        x, 6, 1.0, none_c, none_c, none_i, 0.0, 0.0, cs, Qs, ells
    )


_FACTORIALS = np.array([float(factorial(n)) for n in range(2 * MAX_JUMP + 2)])
#: a_n = sum_{k <= n} t_k/(n - k)! (the truncated product e^x T of _bump_from_jumps)
_EXP_TRUNC = np.array(
    [
        [1.0 / factorial(n - k) if k <= n else 0.0 for k in range(MAX_JUMP + 1)]
        for n in range(MAX_JUMP + 1)
    ]
)


#: _EXP_TRUNC's leading blocks, contiguous, per size (the compiled bump coefficients')
_EXP_TRUNC_C = {m: np.ascontiguousarray(_EXP_TRUNC[:m, :m]) for m in range(1, MAX_JUMP + 2)}


@lru_cache(maxsize=8)
def _derivative_matrix(d: int, size: int) -> np.ndarray:
    """M with (e^{-x} P)^(d) = e^{-x} Q, Q = M P on coefficient vectors (_bump_derivative_coeffs):
    M[n, m] = C(d, m - n) (-1)^(d - m + n) m!/n! for 0 <= m - n <= d."""
    M = np.zeros((size, size))
    for n in range(size):
        for k in range(d + 1):
            m = n + k
            if m < size:
                M[n, m] = comb(d, k) * (-1) ** (d - k) * factorial(m) / factorial(n)
    M.flags.writeable = False
    return M


def _w_bumps(lat: Lattice, v: float, tip_vals, component: int | None = None) -> list:
    J = lat.system.jump_table(v, tip_vals, MAX_JUMP)
    if component is None:
        return _bumps_of(J, lat.system.bond, v)
    weights = np.zeros(lat.system.n)
    weights[component] = 1.0
    return _bumps_of(J, weights, v)


def jump_iteration_step(
    kr: KernelRoots,
    U_sub: np.ndarray,
    near: np.ndarray,
    grid: Grid,
    poles,
    quasi_poles,
    B: float,
    C: float,
    tip: float,
    res: Resolution,
):
    """Step "jump iteration": (bumps, U_reg, tip values), the derivative jumps of w at the
    integers removed (``EquationSystem.jump_table``) with the one-sided tip values w^(q)(0+).

    One component (the chain family): w^(q+2)(0+) = [sum_{d != 0} S_d w^(q)(d+) + (S_0 - bond
    e^2) w^(q)(0+)]/(v^2 m) from the equation at 0+, with w^(q) at the offsets d by direct sums
    of an inversion with the lower orders removed, which is accurate; N_ROUNDS rounds make them
    consistent. Several components (rows, chains): the equation at 0+ would need the other
    components at 0; instead, after removing the jumps that the known tip values of orders
    <= 2r+1 imply, the remainder is C^(2r+3) at 0, so its derivatives of orders 2r+2, 2r+3 at 0
    converge; they are read off the remainder (N_ROUNDS_REMAINDER rounds), their error entering
    w only through the jumps they set, as (ell Xi)^-m ~ 96^-4. Removing jumps up to order
    MAX_JUMP leaves a remainder decaying like k^-(MAX_JUMP+2).
    """
    half = grid.n // 2
    bumps, U_reg, tip_vals = _jump_iteration_half(
        kr, U_sub[:half], near[:half], grid, poles, quasi_poles, B, C, tip, res
    )
    return bumps, mirror(U_reg), tip_vals


def _jump_iteration_half(kr, U_sub_h, near_h, grid, poles, quasi_poles, B, C, tip, res):
    """``jump_iteration_step`` on the positive half of the grid (U_sub, near and U_reg there)."""
    if kr.lattice.system.n == 1:
        bumps, U_reg, tip_vals = _jumps_from_equation(
            kr, U_sub_h, grid, poles, quasi_poles, B, C, tip, res
        )
    else:
        bumps, U_reg, tip_vals = _jumps_from_remainder(kr, U_sub_h, grid, tip, res)
    return bumps, _interpolate_near_poles(U_reg, near_h, grid.xh), tip_vals


class _BumpBasis:
    """The jump bumps' transforms on the positive half xh of a grid: ell n! q^(n+1), q = 1/(1 -
    i k ell), n = 0..MAX_JUMP, and e^{ick} at the integers c, so that a set of bumps is
    sum_c e^{ick} (A_c @ Q): two small matrix products and a pass per centre.

    e^{ick} and the probe weights e^{-ikd} (-ik)^q depend on the grid only and are kept with
    it (``_grid_arrays``); Q depends on ell = min(1, 2v) as well (every v >= 0.5 shares one)."""

    def __init__(self, ga: _GridArrays, ell: float, reuse: _BumpBasis | None = None):
        xh = ga.xh
        self.ga, self.ell = ga, ell
        shape = (MAX_JUMP + 1, xh.size)
        # q = 1/(1 - ik ell) = (1 + ik ell)/(1 + (k ell)^2) and its powers: one compiled pass,
        # into the rows of a dropped basis nothing else holds (``reuse``: no fresh 16 MB at
        # v = 0.005, where every speed has its own ell)
        Qr, Qi = (reuse.Qr, reuse.Qi) if reuse is not None else (np.empty(shape), np.empty(shape))
        self.Qr, self.Qi = _kernels().bump_basis_rows(xh, float(ell), Qr, Qi)
        self._probe_tables: dict = {}

    def bumps_at_table(self, at: tuple, centres: tuple, n_orders: int) -> np.ndarray:
        """D[(q, p), (c, n)]: derivative q at the point at[p] of the bump of centre c with the
        single coefficient a_n = 1 (scale ell): a set of bumps A (rows per centre) has the
        derivatives D @ A.ravel() there (``_bumps_at_arrays`` by linearity). Kept with the
        basis (built once)."""
        key = ("bumps_at", at, centres, n_orders)
        with _GRID_TABLES_LOCK:
            got = self._probe_tables.get(key)
            if got is not None:
                return got
        x = np.array(at, dtype=float)
        nq = self.Qr.shape[0]
        cols = []
        for c in centres:
            for n in range(nq):
                unit = np.zeros((1, nq))
                unit[0, n] = 1.0
                cols.append(_bumps_at_arrays([c], unit, self.ell, x, n_orders).ravel())
        table = np.ascontiguousarray(np.stack(cols, axis=1))
        table.flags.writeable = False
        with _GRID_TABLES_LOCK:
            self._probe_tables[key] = table
        return table

    def probe_table(self, offsets: tuple, centres: tuple) -> np.ndarray:
        """R[r, (c, n)] = Re sum over the half grid of W_r e^{ick} (Qr_n + i Qi_n), W the probe
        weights at ``offsets`` (``_GridArrays.probe_weights``): the probe sums of each centre's
        unit bump rows, so that a set of bumps A (rows per centre) removes R @ A.ravel() from
        the sums of U_sub without forming the remainder. Kept with the basis (built once)."""
        key = (offsets, centres)
        with _GRID_TABLES_LOCK:
            got = self._probe_tables.get(key)
            if got is not None:
                return got
        W = self.ga.probe_weights(offsets)
        blocks = []
        for c in centres:
            er, ei = self.ga.e_int(int(c))
            WE = W * (er + 1j * ei)
            blocks.append(WE.real @ self.Qr.T - WE.imag @ self.Qi.T)  # (rows, n)
        table = np.ascontiguousarray(np.concatenate(blocks, axis=1))
        table.flags.writeable = False
        with _GRID_TABLES_LOCK:
            self._probe_tables[key] = table
        return table

    def _products(self, A: np.ndarray, arena: _Scratch) -> tuple[np.ndarray, np.ndarray]:
        """A @ Qr and A @ Qi, into scratch arrays on large grids (the same doubles)."""
        shape = (A.shape[0], self.Qr.shape[1])
        if not arena.active or 2 * shape[1] < SCRATCH_PRODUCT_POINTS:
            return A @ self.Qr, A @ self.Qi
        AQr = np.matmul(A, self.Qr, out=arena.take(shape))
        AQi = np.matmul(A, self.Qi, out=arena.take(shape))
        return AQr, AQi

    def remainder_arrays(
        self,
        U_sub_h: np.ndarray,
        centres: np.ndarray,
        A: np.ndarray,
        zero_bad: bool = False,
        scratch: bool = False,
    ) -> np.ndarray:
        """``remainder`` of the bumps at the integer ``centres`` with coefficient rows A (scale
        this ell); ``scratch``: into this thread's scratch array (``_work``; the caller reads
        it before the next such call and keeps nothing of it)."""
        U = np.ascontiguousarray(U_sub_h, dtype=complex)
        Er, Ei = self.ga.e_stack(tuple(int(c) for c in centres))
        arena = _Scratch(2 * U.size)
        AQr, AQi = self._products(A, arena)
        out = arena.take(U.shape, complex) if scratch else np.empty(U.shape, complex)
        return _kernels().bump_remainder(U, AQr, AQi, Er, Ei, bool(zero_bad), out)

    def remainder(self, U_sub_h: np.ndarray, bumps, zero_bad: bool = False) -> np.ndarray:
        """U_sub - the bumps' transforms, on the positive half (``zero_bad``: its non-finite
        points, on a pole, set to 0): the regular bumps (integer centres, this ell: all of
        ``_w_bumps``) by two small products and one compiled pass, any other by its formula."""
        xh = self.ga.xh
        regular = [b for b in bumps if b[2] == self.ell and b[0] == round(b[0])]
        general = [b for b in bumps if not (b[2] == self.ell and b[0] == round(b[0]))]
        U = np.ascontiguousarray(U_sub_h, dtype=complex)
        for c, coeffs, ell in general:  # not expected; the general formula
            U = U - _bump_transform(xh, c, coeffs, ell)
        A = np.zeros((len(regular), self.Qr.shape[0]))
        for r, (_, coeffs, _) in enumerate(regular):
            A[r, : len(coeffs)] = coeffs
        Er, Ei = self.ga.e_stack(tuple(int(b[0]) for b in regular))
        AQr, AQi = self._products(A, _Scratch(2 * U.size))
        out = np.empty(U.shape, complex)
        return _kernels().bump_remainder(U, AQr, AQi, Er, Ei, bool(zero_bad), out)

    def transform(self, bumps) -> np.ndarray:
        """sum over bumps (c, coeffs, ell) of ell e^{ick} sum_n coeffs[n] n! q^(n+1)."""
        return -self.remainder(np.zeros(self.ga.xh.size, dtype=complex), bumps)


#: the bump scale whose basis carries the probe table of the jump iteration's sums
#: (``_BumpBasis.probe_table``): ell = min(1, 2v) = 1 for every v >= 0.5, so one table per grid
#: serves all those speeds (~2 ms to build, ~0.3 ms saved per solve)
PROBE_TABLE_ELL = 1.0


def _bump_basis(grid: Grid, v: float) -> _BumpBasis:
    """The basis of a grid and bump scale ell = min(1, 2v) (the last two kept per grid)."""
    return grid._arrays.bump_basis(min(1.0, 2.0 * v))


def _half_sums(W: np.ndarray, F_half: np.ndarray, dxi: float) -> np.ndarray:
    """Re sum over the full grid of W F (dxi/2pi) for Hermitian W and F: twice the real part of
    the positive half's sum (the mirrored point gives the conjugate)."""
    return (2.0 * (dxi / (2 * np.pi))) * (W @ F_half).real


def _jumps_from_equation(kr, U_sub_h, grid, poles, quasi_poles, B, C, tip, res):
    lat, v = kr.lattice, kr.v
    sysm = lat.system
    dxi = grid.dxi
    basis = _bump_basis(grid, v)
    e = sysm.bond[0]
    offsets = [d for d in sysm.stencil if d != 0]
    weights = np.array([sysm.stencil[d][0, 0] for d in offsets])
    diag = sysm.stencil.get(0, np.zeros((1, 1)))[0, 0] - sysm.bond_stiffness * e * e
    scale = v * v * sysm.masses[0]
    pm = np.array(offsets, dtype=float)
    # e^{-i k d} (-ik)^q at the offsets d, q = 0..3: the direct sums of the remainder's
    # derivatives at eta = d (a few points: cheaper than FFTs), rows (q, d)
    W = grid._arrays.probe_weights(tuple(offsets))
    # the analytic parts at the offsets without the bumps (poles, far field) do not change
    fixed = AnalyticParts(
        poles=tuple(poles),
        B=B,
        C=C,
        beta=res.beta,
        order=res.order,
        bumps=(),
        quasi_poles=tuple(quasi_poles),
    )
    at = pm + 1e-13
    fixed_at = fixed.analytic_orders(at, 4)
    tip_vals = [1.0, tip]
    nd = len(offsets)
    bond = sysm.bond
    ell = min(1.0, 2.0 * v)
    # On the basis every v >= 0.5 shares (ell = 1: PROBE_TABLE_ELL) its probe table (every
    # centre of the jump table, kept with the basis) gives the rounds' sums by linearity: W U_sub
    # once, then per round the bumps' share (U_sub finite: nothing to zero; a point on a pole
    # takes the remainder's route). Below v = 0.5 each speed has its own ell: the remainder.
    reach = 3 * sysm.reach
    sub_sums = None
    if basis.ell == PROBE_TABLE_ELL and np.all(np.isfinite(U_sub_h)):
        all_c = tuple(range(-reach, reach + 1))
        table = basis.probe_table(tuple(offsets), all_c)
        # the bumps' derivatives at the offsets by linearity as well (their own table)
        d_table = basis.bumps_at_table(tuple(float(a) for a in at), all_c, 4)
        sub_sums = (W @ U_sub_h).real
    for _ in range(N_ROUNDS):
        cen, A = _bump_arrays(sysm.jump_table(v, tip_vals, MAX_JUMP), bond, v)
        if sub_sums is not None:
            # the same terms as the remainder's sums, grouped otherwise (round-off apart)
            A_all = np.zeros((2 * reach + 1, A.shape[1]))
            A_all[cen + reach] = A
            a_all = A_all.ravel()
            sums = (2.0 * (dxi / (2 * np.pi))) * (sub_sums - table @ a_all)
            bumps_at = (d_table @ a_all).reshape(4, at.size)
        else:
            U_reg = basis.remainder_arrays(U_sub_h, cen, A, zero_bad=True, scratch=True)
            sums = _half_sums(W, U_reg, dxi)
            bumps_at = _bumps_at_arrays(cen, A, ell, at, 4)
        tip_vals = [1.0, tip]
        for q in range(4):  # w^(q+2)(0+) from the equation at 0+
            at_d = sums[q * nd : (q + 1) * nd] + (fixed_at[q] + bumps_at[q])
            tip_vals.append((float(weights @ at_d) + diag * tip_vals[q]) / scale)
    cen, A = _bump_arrays(sysm.jump_table(v, tip_vals, MAX_JUMP), bond, v)
    U_reg = basis.remainder_arrays(U_sub_h, cen, A)
    return _bump_list(cen, A, v), U_reg, tuple(float(t) for t in tip_vals)


def _jumps_from_remainder(kr, U_sub_h, grid, tip, res):
    if res.order < 6:
        raise ValueError(
            f"resolution order must be >= 6 for a lattice of several components; got {res.order}"
        )
    lat, v = kr.lattice, kr.v
    xh, dxi = grid.xh, grid.dxi
    basis = _bump_basis(grid, v)
    W = np.stack([(-1j * xh) ** q for q in range(2, MAX_JUMP - 1)])  # orders 2..MAX_JUMP-2
    tip_vals = [1.0, tip]
    for rnd in range(N_ROUNDS_REMAINDER):
        bumps = _w_bumps(lat, v, tip_vals)
        if rnd == N_ROUNDS_REMAINDER - 1:
            break
        U_reg = basis.remainder(U_sub_h, bumps, zero_bad=True)
        q_max = min(2 * rnd + 3, MAX_JUMP - 2)
        sums = _half_sums(W[: q_max - 1], U_reg, dxi)
        vals = [1.0, tip]
        for q in range(2, q_max + 1):
            # the analytic parts at 0+: the bumps centred at c <= 0 (the waves ahead carry the
            # cut-off (1 - e^{-beta eta})^6, whose derivatives of orders <= 5 vanish at 0; the
            # far field and the waves behind live on eta < 0)
            an = 0.0
            for c, coeffs, ell in bumps:
                if c <= 0.0:
                    an += float(_bump(np.array([-c / ell]), coeffs, q)[0]) / ell**q
            vals.append(float(sums[q - 2]) + an)
        tip_vals = vals
    U_reg = basis.remainder(U_sub_h, bumps, zero_bad=True)
    return bumps, U_reg, tuple(float(t) for t in tip_vals)


@dataclass(frozen=True, eq=False)
class Inversion:
    """Step "inversion": the remainder and its derivatives 0..3 and integral on eta (sorted,
    kept where |eta| <= min(keep, 0.45 P)), with the error estimate: the spectral tail beyond
    Nyquist (U_reg ~ k^-9) + the aliasing at the period edge."""

    eta0: float
    reg: np.ndarray
    reg_int: np.ndarray
    error_estimate: float


def inversion_step(U_reg: np.ndarray, grid: Grid, res: Resolution) -> Inversion:
    """The remainder's derivatives 0..3 and integral on eta from U_reg on the full grid (a
    Hermitian array: only its positive half is read, ``invert_half``)."""
    return invert_half(U_reg[: grid.n // 2], grid, res)


def invert_half(U_h: np.ndarray, grid: Grid, res: Resolution) -> Inversion:
    """The remainder's derivatives 0..3 and integral on eta, from its transform on the
    positive half of the grid, by real transforms of length n/2.

    The inverse transform of a Hermitian F on the half-shifted grid is real:
    (dxi/2pi) 2 Re sum_{m < n/2} F_m e^{-i pi (2m+1) j/n} = (dxi/2pi) (C_j +- S_j) at eta = +-j
    deta, C the DCT-II of Re F and S_j the DST-II of Im F (S_0 = 0): two real transforms of
    length n/2 per profile, against one complex FFT of length n per pair of profiles and its
    half-shift phase. With U = a + ib and F = (-ik)^q U, U/(-ik) the real and imaginary
    parts are a, b times powers of k."""
    ga = grid._arrays
    period, n = grid.period, grid.n
    half = n // 2
    # the transforms' inputs and outputs in this thread's scratch arrays (``_work``: DCT and
    # DST in place, overwrite_x; the kept profiles are copied out by inversion_outputs)
    arena = _Scratch(n)
    re, im = _kernels().inversion_inputs(
        np.ascontiguousarray(U_h, dtype=complex),
        ga.xh,
        arena.take((5, half)),
        arena.take((5, half)),
    )
    # int_0^eta: the transform of U/(-ik) less its value at eta = 0 (sum over the full grid)
    re4_sum = float(np.sum(re[4]))
    wt = grid.dxi / (2 * np.pi)
    m = int(np.floor(min(res.keep, 0.45 * period) / grid.deta + 1e-9))  # ga.kept's range
    C = scipy.fft.dct(re, type=2, axis=-1, workers=1, overwrite_x=True)
    D = scipy.fft.dst(im, type=2, axis=-1, workers=1, overwrite_x=True)
    # the aliasing: |w_reg| where |eta| > 0.45 period (ga.edge)
    j0 = int(np.floor(0.45 * period / grid.deta)) + 1
    out, alias = _kernels().inversion_outputs(C, D, wt, m, j0)
    reg_int = out[4] - wt * (2.0 * re4_sum)
    # the top tenth of |xi| on the half grid: its increasing xh from one index on
    tail = float(np.max(np.abs(U_h[ga.top_start :]))) * ga.xi_max / (4 * np.pi)
    return Inversion(
        eta0=float(-m * grid.deta),
        reg=out[:4],
        reg_int=reg_int,
        error_estimate=tail + alias,
    )


#: an estimated error above it is refused (AccuracyError) rather than returned with a warning:
#: 1000 times the 1e-6 contract, so a value off by orders of magnitude never leaves the solver
REFUSED_ERROR = 1e-3


def _with_closure_residual(state: SteadyState) -> SteadyState:
    """The state with |w(0) - 1| folded into its error estimate (max of the two).

    w(0) = w0 = 1 is imposed by the normalisation of (1) and recovered by the inversion only to
    its accuracy, so the residual is a lower bound on the error that the spectral tail and the
    aliasing (``inversion_step``) do not see: near the sound speed it is 5-10 times their sum
    (Slepyan's chain at v = 0.9999: residual 2.6e-8, tail + aliasing 5.0e-9; the contour
    quadrature's w differs by 2.6e-8, a near-constant offset)."""
    residual = abs(float(state.w(np.zeros(1))[0]) - 1.0)
    if not residual > state.error_estimate:
        return state
    out = dataclasses.replace(state, error_estimate=residual)
    # the packed analytic parts that w(0) built do not depend on the estimate: kept, so that
    # the profile's first evaluation does not pack them again
    if "_packed" in state.__dict__:
        out.__dict__["_packed"] = state.__dict__["_packed"]
    return out


def _warn_accuracy(v: float, grid: Grid, err: float, lattice: Lattice = CHAIN) -> None:
    if not err <= REFUSED_ERROR:  # NaN included
        raise AccuracyError(
            f"profile of {lattice.label} at v={v:.10g}: estimated error {err:.1e} is above "
            f"{REFUSED_ERROR:g}; refused (nearest complex root at distance "
            f"{grid.d_complex:.2e} from the real axis)"
        )
    if grid.capped or err > 1e-6:
        warnings.warn(
            f"profile at v={v:.6g}: estimated error {err:.2e} (nearest complex root at "
            f"distance {grid.d_complex:.2e} from the real axis: a near-double root)",
            AccuracyWarning,
            stacklevel=4,
        )


def _state(
    kr, grid, res, *, poles, quasi_poles, B, C, L0p0, tip, bumps, inv, tip_values, component
):
    return SteadyState(
        v=kr.v,
        roots=kr.roots,
        L0p0=L0p0,
        B=B,
        C=C,
        tip_slope=tip,
        poles=tuple(poles),
        quasi_poles=tuple(quasi_poles),
        bumps=tuple((float(c), tuple(float(a) for a in co), float(ell)) for c, co, ell in bumps),
        beta=res.beta,
        order=res.order,
        deta=grid.deta,
        period=grid.period,
        n_points=grid.n,
        eta0=inv.eta0,
        reg=inv.reg,
        reg_int=inv.reg_int,
        error_estimate=inv.error_estimate,
        lattice=kr.lattice,
        tip_values=tuple(tip_values),
        component=component,
    )


@lru_cache(maxsize=64)
@one_blas_thread  # small BLAS products: threads only wait for cores (atlas/core/blas.py)
def _steady_state_cached(v: float, res: Resolution, lattice: Lattice = CHAIN) -> SteadyState:
    kr = kernel_roots_step(v, res, lattice)
    grid = grid_step(kr, res)
    # ln S and rho on the positive half of the grid (both even; the split reads that half)
    model, rho_h, sigma0_rho = _tail_model_half(kr, grid, _log_S_half(kr, grid))
    split = cauchy_split_step(grid, model, rho_h)
    # U, U_sub and U_reg on the positive half of the grid only (the public steps mirror them)
    U_h = _u_half(kr, grid, split, _t_plus_half(kr, grid))
    poles = poles_step(kr, split)
    quasi_poles = quasi_poles_step(kr, split)
    B, C, L0p0 = far_field_step(kr, split)
    tip = tip_slope_step(kr, grid, model, sigma0_rho)
    U_sub_h, near_h = _subtract_half(U_h, grid, poles + quasi_poles, B, C, res)
    bumps, U_reg_h, tip_values = _jump_iteration_half(
        kr, U_sub_h, near_h, grid, poles, quasi_poles, B, C, tip, res
    )
    inv = invert_half(U_reg_h, grid, res)
    out = _state(
        kr,
        grid,
        res,
        poles=poles,
        quasi_poles=quasi_poles,
        B=B,
        C=C,
        L0p0=L0p0,
        tip=tip,
        bumps=bumps,
        inv=inv,
        tip_values=tip_values,
        component=None,
    )
    out = _with_closure_residual(out)
    _warn_accuracy(v, grid, out.error_estimate, lattice)
    return out


@lru_cache(maxsize=64)
def _component_state(v: float, res: Resolution, lattice: Lattice, a: int) -> SteadyState:
    """Component a of ``lattice`` (w0 = 1): its own multiplier M_a, poles, far field and jumps,
    with w's tip values."""
    base = _steady_state_cached(v, res, lattice)
    kr = kernel_roots_step(v, res, lattice)
    grid = grid_step(kr, res)
    model, rho_h, _ = _tail_model_half(kr, grid, _log_S_half(kr, grid))
    split = cauchy_split_step(grid, model, rho_h)
    U_h = _u_half(kr, grid, split, _t_plus_half(kr, grid), component=a)
    poles = poles_step(kr, split, component=a)
    quasi = quasi_poles_step(kr, split, component=a)
    B, C, _ = far_field_step(kr, split, component=a)
    U_sub_h, near_h = _subtract_half(U_h, grid, poles + quasi, B, C, res)
    bumps = _w_bumps(lattice, v, list(base.tip_values), component=a)
    U_reg_h = _bump_basis(grid, v).remainder(U_sub_h, bumps)
    inv = invert_half(_interpolate_near_poles(U_reg_h, near_h, grid.xh), grid, res)
    out = _state(
        kr,
        grid,
        res,
        poles=poles,
        quasi_poles=quasi,
        B=B,
        C=C,
        L0p0=base.L0p0,
        tip=base.tip_slope,
        bumps=bumps,
        inv=inv,
        tip_values=base.tip_values,
        component=a,
    )
    return dataclasses.replace(out, tip_slope=float(out.w(np.zeros(1), 1)[0]))

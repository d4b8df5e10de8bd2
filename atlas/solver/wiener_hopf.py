"""Wiener-Hopf solution of the steady crack in the chain: factorisation and profile transform.

Notation (physics.md, paper eq:orig): U(k) = int u exp(i k eta) d eta = U+ + U-, kernel
L = h/g, L = [(0-ik)/(1-ik)] [(0+ik)/(1+ik)] L0, L0 = L (1+k^2)/k^2 -> 1, L0(0) = 1 - v^2,
L0 = L0+ L0-. With u0 = u(0) = 1,

    U+(k) = L0+(k)/(1 - i k),     U(k) = U+ + U- = -U+(k)/h(k)              (1)

(the second form because U+ + L U- = 0 gives U = U+ (1 - 1/L) = U+ (h - g)/h and g - h = 1).
So one boundary value, L0+ on the real axis, gives the whole profile.

Factorisation route (physics.md): L0 = S T with T an exact rational product over the real roots,

    T(k) = prod_j ((k^2 - r_j^2)/(k^2 + 1))^e_j ,   e = +1 for roots of h, -1 for roots of g,

split as T+ = prod_{lower} ((k^2 - r^2)/(k + i)^2)^e and T- = prod_{upper} ((k^2-r^2)/(k-i)^2)^e
(exact because sum_lower e = sum_upper e: the index of L is zero, checked at run time). S is
smooth, positive and even; ln S+ is its projection onto eta > 0 of the inverse transform,
computed by FFT after removing the analytic tail a2/(k^2+l^2) + b4/(k^2+l^2)^2 (+ c6/(..)^3,
which zeroes sigma(0)) whose projection is known in closed form.

The profile is then the inverse transform of (1) with every real singularity removed
analytically: each real pole p (waves behind: upper roots of h; waves ahead: lower roots of g)
by the exactly transformable term  i R exp(-i p eta) H(-eta) (1 - e^{beta eta})^m  (or its
mirror ahead), the double pole at k = 0 by the far field (C - B eta) H(-eta) (1 - e^{beta eta})^m,
and the derivative jumps of orders 2 to MAX_JUMP = 7 at eta = 0, +-1, +-2 by one-sided bumps
H(y) e^{-y} P(y), y = (eta - c)/ell (their sizes follow from eq:orig: [u''](0) = -u0/v^2,
[u'''](0) = -u'(0)/v^2 and the recursion of `_jump_bumps`). The remainder then decays like
k^-9 asymptotically (measured envelope exponents -7 to -9.5 over v k in [6, 14]: the tip values
of orders >= 2 come from an iteration and are not exact) and is inverted by FFT on a grid whose
Nyquist wavenumber is at least 48/v; `error_estimate` is the neglected spectral tail plus the
aliasing at the period (it does not see the projection's endpoint error, see Resolution).

Low speeds (v < Resolution.low_speed = 0.02): there are ~0.6/v real roots and ~0.3/v
tangencies, so complex roots sit close to the real axis at most speeds. Those within about 1
of it are factored out of S exactly as well (quadruples +-z, +-conj z, two roots in each half
plane) and their poles of U subtracted as decaying quasi-waves; S is then smooth on the scale
1, the period stays 128 and a Nyquist wavenumber of 32/v suffices (with sigma''(0) zeroed as
well, see `Resolution`). Speeds below MIN_SPEED (atlas.core.validation) are refused.

All lengths in lattice spacings, speeds in units of v_c, u normalised by u0.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from math import comb, factorial

import numpy as np

from atlas.core.errors import SolverError
from atlas.core.validation import as_speed
from atlas.lattices.chain import CHAIN, Lattice
from atlas.lattices.roots import (
    NO_COMPLEX_ROOTS,
    ComplexRoots,
    RealRoots,
    complex_roots_near_axis,
    dh,
    g,
    h,
    h_over_k2,
    real_roots,
)

__all__ = [
    "AccuracyWarning",
    "AnalyticParts",
    "DEFAULT_RESOLUTION",
    "Resolution",
    "SteadyState",
    "steady_state",
    "strip_row",
]


class AccuracyWarning(UserWarning):
    """The requested accuracy could not be guaranteed (e.g. near a double root)."""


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
    """A real pole of U: a non-decaying wave exp(-i p eta) behind (side=+1) or ahead (-1)."""

    p: float
    residue: complex  # residue of U at p (u0 = 1)
    side: int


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
    #: complex poles next to the real axis (v < complex_split_speed): decaying quasi-waves
    #: e^{-i p eta}, Im p > 0 behind, < 0 ahead; subtracted like the waves, never radiated
    quasi_poles: tuple[Pole, ...] = field(default=(), kw_only=True)

    # ---- analytic parts -------------------------------------------------------------
    def _cutoff_terms(self):
        m, b = self.order, self.beta
        return [(comb(m, j) * (-1) ** j, j * b) for j in range(m + 1)]

    def analytic(self, eta: np.ndarray, derivative: int = 0) -> np.ndarray:
        """Sum of the analytically subtracted parts (waves, far field, tip jumps) at eta.

        Each wave is +-i R e^{-ip eta} g(eta) with the cut-off g = (1 - E)^m, E = e^{beta eta}
        behind (e^{-beta eta} ahead): the binomial sum of the k-space terms collapses to it.
        The poles come in pairs +-p with R(-p) = -conj(R(p)) (u is real), so each pair is
        2 Re of its p > 0 member.
        """
        eta = np.asarray(eta, dtype=float)
        out = np.zeros(eta.shape)
        d = derivative
        m, beta = self.order, self.beta
        for side in (+1, -1):
            sel = eta < 0 if side > 0 else eta >= 0
            if not np.any(sel):
                continue
            x = eta[sel]
            sb = side * beta
            E = np.exp(sb * x)
            one = 1.0 - E
            g = [one**m, -m * sb * E * one ** (m - 1)]
            g.append(-m * beta**2 * E * one ** (m - 2) * (one - (m - 1) * E))
            acc = np.zeros(x.shape, dtype=complex)
            for pole in self.poles + self.quasi_poles:
                if pole.side != side or pole.p.real < 0:
                    continue
                p = pole.p
                if d == 0:
                    shape = g[0]
                elif d == 1:
                    shape = g[1] - 1j * p * g[0]
                else:
                    shape = g[2] - 2j * p * g[1] - p * p * g[0]
                acc += (side * 1j * pole.residue) * np.exp(-1j * p * x) * shape
            part = 2.0 * acc.real
            if side > 0:  # far field (C - B eta) g(eta)
                lin, dlin = self.C - self.B * x, -self.B
                if d == 0:
                    part += lin * g[0]
                elif d == 1:
                    part += dlin * g[0] + lin * g[1]
                else:
                    part += 2 * dlin * g[1] + lin * g[2]
            out[sel] += part
        # derivative jumps: sum over bumps of H(y) e^{-y} P(y), y = (eta - c)/ell
        for c, coeffs, ell in self.bumps:
            y = (eta - c) / ell
            sel = y >= 0
            out[sel] += _bump(y[sel], coeffs, d) / ell**d
        return out

    def analytic_integral(self, eta: np.ndarray) -> np.ndarray:
        """int_0^eta of the analytic parts (closed form: every term is a sum of exponentials)."""
        eta = np.asarray(eta, dtype=float)
        out = np.zeros(eta.shape, dtype=complex)
        behind = eta < 0
        ahead = ~behind
        terms = self._cutoff_terms()
        for pole in self.poles + self.quasi_poles:
            sel = behind if pole.side > 0 else ahead
            sgn = 1.0 if pole.side > 0 else -1.0
            x = eta[sel]
            acc = np.zeros(x.shape, dtype=complex)
            for c, jb in terms:
                a = -1j * pole.p + sgn * jb
                acc += c * np.expm1(a * x) / a
            out[sel] += sgn * 1j * pole.residue * acc
        x = eta[behind]
        acc = np.zeros(x.shape, dtype=complex)
        for c, jb in terms:
            if jb == 0.0:
                acc += c * (self.C * x - 0.5 * self.B * x**2)
            else:
                # int_0^x (C - B t) e^{a t} dt
                a = jb
                ex = np.exp(a * x)
                acc += c * (((self.C - self.B * x) * ex - self.C) / a + self.B * (ex - 1.0) / a**2)
        out[behind] += acc
        for c, coeffs, ell in self.bumps:
            out += ell * (
                _bump_integral((eta - c) / ell, coeffs) - _bump_integral(np.array(-c / ell), coeffs)
            )
        return out.real


@dataclass(frozen=True, eq=False)
class SteadyState(AnalyticParts):
    """Everything needed to evaluate the steady profile w = u/u0 at one speed.

    Attributes (units: u0 = 1, spacing 1, v_c = 1): `L0p0` = L0+(0); `B` far-field slope behind
    (u ~ C - B eta); `C`; `tip_slope` = u'(0)/u0; `poles` the real poles (waves);
    `deta` and the stored remainder grid; `error_estimate` a bound on |w error| from the
    neglected spectral tail and the aliasing.
    """

    v: float
    roots: RealRoots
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
    #: the strip: row 1's one-sided tip values u^(q)(0+), q = 0..5, that set its jumps
    tip_values: tuple = field(default=(), kw_only=True)
    #: the strip: which row this profile is (1: the row with the crack; u normalised by u_1(0))
    row: int = field(default=1, kw_only=True)

    # ---- remainder on the grid ----------------------------------------------------------
    def _reg_interp(self, eta: np.ndarray, derivative: int) -> np.ndarray:
        """Quintic Hermite interpolation of the smooth remainder (exact on grid points)."""
        n = self.reg.shape[1]
        t = (eta - self.eta0) / self.deta
        inside = (t >= 0) & (t <= n - 1)
        out = np.zeros(eta.shape)
        if not np.any(inside):
            return out
        ti = t[inside]
        i0 = np.clip(np.floor(ti).astype(int), 0, n - 2)
        s = ti - i0
        hstep = self.deta
        d = derivative
        if d <= 1:
            f, f1, f2 = self.reg[d], self.reg[d + 1], self.reg[d + 2]
            y0, y1 = f[i0], f[i0 + 1]
            d0, d1 = f1[i0] * hstep, f1[i0 + 1] * hstep
            c0, c1 = f2[i0] * hstep**2, f2[i0 + 1] * hstep**2
            s2, s3 = s * s, s * s * s
            s4, s5 = s3 * s, s3 * s * s
            h0 = 1 - 10 * s3 + 15 * s4 - 6 * s5
            h1 = s - 6 * s3 + 8 * s4 - 3 * s5
            h2 = 0.5 * (s2 - 3 * s3 + 3 * s4 - s5)
            h3 = 10 * s3 - 15 * s4 + 6 * s5
            h4 = -4 * s3 + 7 * s4 - 3 * s5
            h5 = 0.5 * (s3 - 2 * s4 + s5)
            out[inside] = y0 * h0 + d0 * h1 + c0 * h2 + y1 * h3 + d1 * h4 + c1 * h5
        else:
            f, f1 = self.reg[2], self.reg[3]
            y0, y1 = f[i0], f[i0 + 1]
            d0, d1 = f1[i0] * hstep, f1[i0 + 1] * hstep
            s2, s3 = s * s, s * s * s
            out[inside] = (
                y0 * (2 * s3 - 3 * s2 + 1)
                + d0 * (s3 - 2 * s2 + s)
                + y1 * (-2 * s3 + 3 * s2)
                + d1 * (s3 - s2)
            )
        return out

    def _reg_int_interp(self, eta: np.ndarray) -> np.ndarray:
        n = self.reg.shape[1]
        t = (eta - self.eta0) / self.deta
        inside = (t >= 0) & (t <= n - 1)
        out = np.zeros(eta.shape)
        # beyond the stored range the remainder is negligible, so W_reg is constant there
        out[t > n - 1] = self.reg_int[-1]
        out[t < 0] = self.reg_int[0]
        ti = t[inside]
        i0 = np.clip(np.floor(ti).astype(int), 0, n - 2)
        s = ti - i0
        hs = self.deta
        y0, y1 = self.reg_int[i0], self.reg_int[i0 + 1]
        d0, d1 = self.reg[0][i0] * hs, self.reg[0][i0 + 1] * hs
        c0, c1 = self.reg[1][i0] * hs**2, self.reg[1][i0 + 1] * hs**2
        s2, s3 = s * s, s * s * s
        s4, s5 = s3 * s, s3 * s * s
        out[inside] = (
            y0 * (1 - 10 * s3 + 15 * s4 - 6 * s5)
            + d0 * (s - 6 * s3 + 8 * s4 - 3 * s5)
            + c0 * 0.5 * (s2 - 3 * s3 + 3 * s4 - s5)
            + y1 * (10 * s3 - 15 * s4 + 6 * s5)
            + d1 * (-4 * s3 + 7 * s4 - 3 * s5)
            + c1 * 0.5 * (s3 - 2 * s4 + s5)
        )
        return out

    # ---- public evaluation ----------------------------------------------------------------
    def w(self, eta, derivative: int = 0) -> np.ndarray:
        """w = u/u0 (or its first/second derivative) at any eta (lattice spacings)."""
        eta = np.asarray(eta, dtype=float)
        return self.analytic(eta, derivative) + self._reg_interp(eta, derivative)

    def integral(self, eta) -> np.ndarray:
        """W(eta) = int_0^eta w d eta' (lattice spacings)."""
        eta = np.asarray(eta, dtype=float)
        return (
            self.analytic_integral(eta)
            + self._reg_int_interp(eta)
            - self._reg_int_interp(np.zeros(1))[0]
        )

    @property
    def waves(self) -> tuple[Pole, ...]:
        """Poles with p > 0 (each real wave is the pair +-p)."""
        return tuple(p for p in self.poles if p.p > 0)

    @property
    def energy_ratio_numeric(self) -> float:
        """G/G0 from the factor at the origin, G/G0 = L0+(0)^2/(1 - v^2) (far-field route);
        for chain(gamma, beta): G/G0 = (c^2 - v^2) B^2/beta = beta L0+(0)^2/(c^2 - v^2)."""
        lat = self.lattice
        if lat.is_slepyan:
            return self.L0p0**2 / (1.0 - self.v**2)
        if lat.is_product:  # strip: G/G0 = N (1 - v^2) B^2/beta = kappa L0+(0)^2/(1 - v^2)
            return lat.far_weight * self.L0p0**2 / (1.0 - self.v**2)
        return lat.beta * self.L0p0**2 / (lat.c2 - self.v**2)


# ---------------------------------------------------------------------------------------
MAX_JUMP = 7
#: rounds of the tip-value iteration (round 1 knows u, u' at the tip; round 2 all of them)
N_ROUNDS = 2


def _jump_bumps_lattice(v: float, tip_vals, lattice: Lattice) -> list:
    """_jump_bumps for chain(gamma, beta): differentiating its equation n times,

      v^2 [u^(n+2)](c) = sum_{d=+-1} [u^(n)](c+d) + gamma sum_{d=+-2} [u^(n)](c+d)
                         - (2 + 2 gamma + beta H(c)) [u^(n)](c)            (c != 0)
      v^2 [u^(n+2)](0) = ... - (2 + 2 gamma) [u^(n)](0) - beta u^(n)(0+)

    The jumps spread by 2 per step with gamma != 0: centres -4..4 carry orders up to 7.
    """
    if lattice.is_slepyan:
        return _jump_bumps(v, tip_vals)
    gm, bt = lattice.gamma, lattice.beta
    reach = 4 if gm else 3
    centres = list(range(-reach, reach + 1))
    J = {c: [0.0] * (MAX_JUMP + 1) for c in centres}
    for n in range(0, MAX_JUMP - 1):
        for c in centres:
            near = sum(J[c + d][n] for d in (1, -1) if c + d in J)
            far = sum(J[c + d][n] for d in (2, -2) if c + d in J)
            if c == 0:
                if n < len(tip_vals):
                    J[c][n + 2] = (
                        near + gm * far - (2.0 + 2.0 * gm) * J[c][n] - bt * tip_vals[n]
                    ) / v**2
            else:
                J[c][n + 2] = (
                    near + gm * far - (2.0 + 2.0 * gm + (bt if c > 0 else 0.0)) * J[c][n]
                ) / v**2
    return _bumps_from_table(J, v)


def _jump_bumps(v: float, tip_vals) -> list:
    """Bumps removing the derivative jumps of orders 2..MAX_JUMP at eta = 0, +-1, +-2, +-3.

    tip_vals[n] = u^(n)(0+) for n = 0..len-1 (higher unknown orders are taken as 0 and only
    affect jumps beyond those known).
    """
    centres = list(range(-3, 4))
    J = {c: [0.0] * (MAX_JUMP + 1) for c in centres}  # J[c][n] = [u^(n)](c)
    for n in range(0, MAX_JUMP - 1):
        for c in centres:
            up = J[c + 1][n] if c + 1 in J else 0.0
            dn = J[c - 1][n] if c - 1 in J else 0.0
            if c == 0:
                if n < len(tip_vals):  # an unknown tip value: leave that jump in the remainder
                    J[c][n + 2] = (up + dn - 2.0 * J[c][n] - tip_vals[n]) / v**2
            else:
                J[c][n + 2] = (up + dn - (3.0 if c > 0 else 2.0) * J[c][n]) / v**2
    return _bumps_from_table(J, v)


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


def _bump_integral(x: np.ndarray, coeffs) -> np.ndarray:
    """int_0^x H(t) e^{-t} sum_n a_n t^n dt = sum_n a_n n! (1 - e^{-x} sum_{k<=n} x^k/k!)."""
    x = np.maximum(np.asarray(x, dtype=float), 0.0)
    out = np.zeros_like(x)
    e = np.exp(-x)
    for n, a in enumerate(coeffs):
        if a == 0.0:
            continue
        partial = np.zeros_like(x)
        term = np.ones_like(x)
        for k in range(n + 1):
            if k:
                term = term * x / k
            partial += term
        out += a * factorial(n) * (1.0 - e * partial)
    return out


def _bump_transform(k: np.ndarray, c: float, coeffs, ell: float = 1.0) -> np.ndarray:
    """Fourier transform int e^{ik eta} H(y) e^{-y} sum a_n y^n d eta, y = (eta - c)/ell."""
    q = 1.0 / (1.0 - 1j * k * ell)
    out = np.zeros(k.shape, dtype=complex)
    for n, a in enumerate(coeffs):
        if a:
            out += a * factorial(n) * q ** (n + 1)
    return ell * np.exp(1j * k * c) * out


#: chain(gamma, beta) other than Slepyan's chain (not the strip): the period rule uses
#: CHAIN_FAMILY_DECAY_FACTOR * decay_periods (docs/accuracy.md, other lattices). The rule
#: 40 + decay_periods/d bounds the aliasing of ln S by e^{-decay_periods/2}; the power-of-two
#: rounding then doubles the period for many speeds. Measured on chain(gamma, beta) (a
#: resolution study: gamma in {-0.2, -0.1, -0.05, 0.1, 0.2, 0.3, 0.5}, beta in {0.25, 1, 4},
#: and the whole 2-point sweep gamma = -0.2, 0.5, 961 speeds each): the shorter period changes w
#: on [-20, 40] by <= 2e-8 and the tip slope by <= 2e-10, far below the 1e-6 contract.
#: Slepyan's chain (the frozen reference) and the strip keep the factor 1. Only where
#: d >= CHAIN_FAMILY_DECAY_MIN_DISTANCE:
#: nearer a tangency (d ~ 0.06-0.12) the shorter period was measured to alias by up to 4e-7
#: (chain(-0.2, 1), v/c = 0.482, d = 0.114), at d >= 0.27 by <= 7e-9.
CHAIN_FAMILY_DECAY_FACTOR = 0.6
CHAIN_FAMILY_DECAY_MIN_DISTANCE = 0.25
#: chain(gamma, beta) other than Slepyan's chain, at speeds v >= CHAIN_FAMILY_XI_MIN_SPEED
#: (units sqrt(k/M)): the smallest Nyquist wavenumber is CHAIN_FAMILY_XI_MIN_FACTOR * xi_min
#: (128 instead of 256; k_over_v/v <= 96 there). Measured (docs/accuracy.md): at
#: v >= 0.5 the halved grid step changes w on [-20, 40] by <= 2e-8 (gamma in {0, 0.5}, beta in
#: {0.25, 1, 4}); applied from v ~ 0.19 (where k_over_v/v = 256) it cost up to 7e-7 at
#: chain(0.5, 4), v/c = 0.15, too close to the 1e-6 contract: hence the speed threshold.
CHAIN_FAMILY_XI_MIN_FACTOR = 0.5
CHAIN_FAMILY_XI_MIN_SPEED = 0.5
#: chain(gamma, beta) with a stiff substrate (beta > 1) below CHAIN_FAMILY_STIFF_SPEED (v/c): the
#: Nyquist rule k_over_v/v (low_k_over_v/v below low_speed) is multiplied by
#: CHAIN_FAMILY_STIFF_NYQUIST_FACTOR. Measured (resolution study against every setting x4, max |w|
#: error on [-20, 40]): the default rule gave 3.0e-6 for chain(0, 4) and 8.7e-6 for chain(-0.2, 4)
#: at v/c = 0.02, 1.5e-6 at 0.05, beyond the 1e-6 contract, while the solver's own estimate said
#: ~1e-8; the Nyquist wavenumber dominates (doubling every other setting left the error unchanged).
#: Doubled: <= 1.8e-7 at v/c = 0.02-0.1 for gamma in {-0.2, 0, 0.5}, beta in {1.5, 2, 4}
#: (tests/lattices/test_lattice.py). beta <= 1 and Slepyan's chain are unchanged.
CHAIN_FAMILY_STIFF_NYQUIST_FACTOR = 2.0
CHAIN_FAMILY_STIFF_SPEED = 0.1


def _grid(
    v: float,
    roots: RealRoots,
    res: Resolution,
    cplx: ComplexRoots = NO_COMPLEX_ROOTS,
    decay_factor: float = 1.0,
    xi_min_factor: float = 1.0,
    decay_min_d: float = 0.0,
    nyquist_factor: float = 1.0,
):
    k_over_v = res.low_k_over_v if v < res.low_speed else res.k_over_v
    if nyquist_factor != 1.0:
        k_over_v = nyquist_factor * k_over_v
    xi_min = res.xi_min if xi_min_factor == 1.0 else xi_min_factor * res.xi_min
    xi_nyq = max(xi_min, k_over_v / v)
    deta = 2.0 ** np.floor(np.log2(np.pi / xi_nyq))  # power of two so eta grids nest
    d = _complex_distance(roots, cplx)
    if decay_factor == 1.0 or d < decay_min_d:
        decay = res.decay_periods
    else:
        decay = decay_factor * res.decay_periods
    period = max(res.period_min, 40.0 + decay / d)
    period = 2.0 ** np.ceil(np.log2(period))
    n = int(round(period / deta))
    capped = False
    while n > res.max_points:
        period /= 2
        n //= 2
        capped = True
    return deta, period, n, d, capped


def _complex_distance(roots: RealRoots, cplx: ComplexRoots = NO_COMPLEX_ROOTS) -> float:
    """Distance from the real axis of the nearest complex root left in S (near a tangency).

    At an extremum k_c of f (= h or g = h + 1) with f(k_c) f''(k_c) > 0 there is no real root
    nearby and the complex pair sits at Im k ~ sqrt(2 f/f''). Far complex roots have
    |Im k| >~ 1; 1.0 caps the estimate. Pairs factored out exactly (`cplx`) do not count.
    """
    v = roots.v
    k = roots.extrema_k
    if k.size == 0:
        return 1.0
    if roots.lattice is None:
        f2 = 2.0 * np.cos(k) - 2.0 * v * v
    else:
        f2 = roots.second_derivative(k)
    out = [1.0]
    if getattr(roots.lattice, "is_product", False):  # the strip: every factor f_s = h + s
        pairs = [(1.0, roots.extrema_h + s) for s in roots.lattice.num_shifts]
        pairs += [(-1.0, roots.extrema_h + s) for s in roots.lattice.den_shifts]
        # near k = 0 each factor f_s = s + (1 - v^2) k^2 + ... (s > 0) has the imaginary roots
        # +-iy, 4 sinh^2(y/2) - v^2 y^2 = s (N = 20: s = mu_0 ~ 0.006, y ~ 0.09); those below
        # IMAGINARY_SPLIT are factored out of S (kernel_roots_step), the others count here
        ys = _product_imaginary_roots(roots.lattice, v)[0]
        out.append(float(np.min(ys[ys >= IMAGINARY_SPLIT], initial=1.0)))
    else:
        pairs = ((1.0, roots.extrema_h), (-1.0, roots.extrema_h + roots.shift))
    for ej, f in pairs:
        sel = f * f2 > 0
        if cplx.size:
            taken = cplx.z.real[cplx.e == ej]
            sel &= np.all(np.abs(k[:, None] - taken[None, :]) > 0.5 * np.pi, axis=1)
        if np.any(sel):
            out.append(float(np.min(np.sqrt(2.0 * f[sel] / f2[sel]))))
    return min(out)


#: the strip's imaginary roots +-iy with y below this are factored out of S exactly (the
#: others, y >= 0.5, keep the period at 128: 40 + 40/d <= 128; N = 1 keeps the chain's
#: arithmetic: its y = 0.96 at v = 0.1)
IMAGINARY_SPLIT = 0.5


def _product_imaginary_roots(lat, v: float):
    """(y, e): the roots +-iy of every factor f_s, s > 0 (f_s(iy) = s + v^2 y^2 - 4 sinh^2(y/2);
    y <= sqrt(s/(1 - v^2)) brackets it), e = +1/2 numerator, -1/2 denominator (a pair +-iy is a
    collapsed quadruple +-z, +-conj z, z = iy, so it enters ComplexRoots with half weight)."""
    from scipy.optimize import brentq

    ys, es = [], []
    for e, shifts in ((0.5, lat.num_shifts[1:]), (-0.5, lat.den_shifts)):
        for s in shifts:
            hi = np.sqrt(s / (1.0 - v * v))
            ys.append(
                brentq(
                    lambda y, s=s: 4.0 * np.sinh(0.5 * y) ** 2 - v * v * y * y - s,
                    0.0,
                    hi,
                    xtol=1e-15,
                    rtol=1e-15,
                )
            )
            es.append(e)
    return np.array(ys), np.array(es)


def _factor_c(lat, k, v: float, s: float):
    """f_s at complex k."""
    return 4.0 * np.sin(0.5 * k) ** 2 + s - v * v * k * k


def _quasi_poles_product(kr, split) -> list:
    """Poles of the strip's U at the imaginary roots split off S (decaying modes).

    Behind: p = iy of a numerator factor f_s: Res U = -U+(p)/L'(p), as for the waves.
    Ahead: p = -iy of a denominator factor: Res U = Res U+ = Res L0(p)/(L0-(p) (1 - ip)),
    L0-(p) = S+(-p) T-(p), Res L0(p) = (1 + p^2)/p^2 prod f_lambda(p)/(f_s'(p) prod_{mu != s}
    f_mu(p)). Each is stored as two half-residue entries at Re p = +0 and -tiny: AnalyticParts
    doubles the real part of Re p >= 0 members of +-p pairs, and here the pair collapses.
    """
    v, r, e, side, cplx, lat = kr.v, kr.r, kr.e, kr.side, kr.cplx, kr.lattice
    ys, es = _product_imaginary_roots(lat, v)
    shifts = np.concatenate([lat.num_shifts[1:], lat.den_shifts])
    out = []
    for y, ej, s in zip(ys, es, shifts, strict=True):
        if y >= IMAGINARY_SPLIT:
            continue
        df = 2.0 * np.sinh(y) * 1j - 2.0 * v * v * (1j * y)  # f'(iy) = 2 sin(iy) - 2 v^2 iy
        if ej > 0:
            p = 1j * y
            inv_dL = 1.0 / df
            for mu in lat.den_shifts:
                inv_dL *= _factor_c(lat, p, v, mu)
            for la in lat.num_shifts:
                if la != s:
                    inv_dL /= _factor_c(lat, p, v, la)
            lp = split.log_plus_direct(p)[0] + _log_T_plus(p, r, e, side, cplx)[()]
            R = -np.exp(lp) * inv_dL / (1.0 - 1j * p)
            sd = +1
        else:
            p = -1j * y
            res_L0 = (1.0 + p * p) / (p * p) / (-df)  # f'(-iy) = -f'(iy)
            for la in lat.num_shifts:
                res_L0 *= _factor_c(lat, p, v, la)
            for mu in lat.den_shifts:
                if mu != s:
                    res_L0 /= _factor_c(lat, p, v, mu)
            l_minus = split.log_plus_direct(-p)[0] + _log_T_minus(p, r, e, side, cplx)[()]
            R = res_L0 * np.exp(-l_minus) / (1.0 - 1j * p)
            sd = -1
        out.append(Pole(complex(0.0, p.imag), complex(0.5 * R), sd))
        out.append(Pole(complex(-5e-324, p.imag), complex(0.5 * R), sd))
    return out


def _root_table(roots: RealRoots):
    """(r, e, side) for every positive real root; e = +1 for h, -1 for g."""
    r = np.concatenate([roots.h_roots, roots.g_roots])
    e = np.concatenate([np.ones(roots.h_roots.size), -np.ones(roots.g_roots.size)])
    side = np.concatenate([roots.h_side, roots.g_side])
    return r, e, side


def _log_T_plus(k: np.ndarray, r, e, side, cplx: ComplexRoots = NO_COMPLEX_ROOTS) -> np.ndarray:
    """ln T+(k) = sum_lower e [ln(k^2 - r^2) - 2 ln(k + i)] (k real or complex).

    A complex quadruple +-z, +-conj(z) (z in the first quadrant) gives T+ its two lower roots:
    e [ln(k - conj z) + ln(k + z) - 2 ln(k + i)].
    """
    k = np.asarray(k, dtype=complex)
    out = np.zeros(k.shape, dtype=complex)
    for rj, ej, sj in zip(r, e, side, strict=True):
        if sj < 0:
            out += ej * (np.log(k - rj) + np.log(k + rj) - 2.0 * np.log(k + 1j))
    for z, ej in zip(cplx.z, cplx.e, strict=True):
        out += ej * (np.log(k - np.conj(z)) + np.log(k + z) - 2.0 * np.log(k + 1j))
    return out


def _log_T_plus_table(r, e, side, cplx: ComplexRoots) -> np.ndarray:
    """ln T+ at +-r_j for every root j (shape (n, 2)), without the singular factor of a lower
    root of g at itself (the `rest` of its residue); vectorised version of _log_T_plus."""
    low = side < 0
    rl, el = r[low], e[low]
    p = np.stack([r, -r], axis=1).astype(complex)[:, :, None]  # (n, 2, 1)
    with np.errstate(divide="ignore", invalid="ignore"):  # the self terms, dropped below
        terms = el * (np.log(p - rl) + np.log(p + rl) - 2.0 * np.log(p + 1j))  # (n, 2, nl)
    # drop the factor of root j itself where it is a lower root (its pole is the residue)
    idx = np.flatnonzero(low)
    terms[idx, :, np.arange(idx.size)] = 0.0
    out = np.sum(terms, axis=2)
    if cplx.size:
        z, ez = cplx.z, cplx.e
        out += np.sum(ez * (np.log(p - np.conj(z)) + np.log(p + z) - 2.0 * np.log(p + 1j)), axis=2)
    return out


def _log_T_minus(k: np.ndarray, r, e, side, cplx: ComplexRoots = NO_COMPLEX_ROOTS) -> np.ndarray:
    """ln T-(k) = ln T - ln T+: the upper roots, e [ln(k - z) + ln(k + conj z) - 2 ln(k - i)]."""
    k = np.asarray(k, dtype=complex)
    out = np.zeros(k.shape, dtype=complex)
    for rj, ej, sj in zip(r, e, side, strict=True):
        if sj > 0:
            out += ej * (np.log(k - rj) + np.log(k + rj) - 2.0 * np.log(k - 1j))
    for z, ej in zip(cplx.z, cplx.e, strict=True):
        out += ej * (np.log(k - z) + np.log(k + np.conj(z)) - 2.0 * np.log(k - 1j))
    return out


def _quasi_poles(v, r, e, side, cplx: ComplexRoots, log_Sp_upper) -> list:
    """Poles of U at the complex roots factored out of S (see Resolution.low_speed).

    An upper root z of h is a pole of U = -U+/h (eta < 0): residue -L0+(z)/((1 - iz) h'(z)),
    L0+ = S+ T+ evaluated in the upper half plane. A lower root p = conj(z) of g is a pole of
    L0+ (eta > 0); with L0+ = L0/L0- and L0-(k) = S+(-k) T-(k) (S even) its residue is
    Res L0(p) / (S+(-p) T-(p)), Res L0(p) = h(p)(1 + p^2)/(p^2 g'(p)), and U's residue is
    -Res L0+(p)/((1 - ip) h(p)); every factor is evaluated where it is analytic. The mirror
    pole -conj(p) carries -conj(R) (u is real). log_Sp_upper(k) = ln S+(k), Im k > 0.
    """
    z, ez = cplx.z, cplx.e
    # the point where S+ is needed: z itself (h) or -conj(z) (g); both in the upper half plane
    k_up = np.where(ez > 0, z, -np.conj(z))
    log_sp = log_Sp_upper(k_up)
    out = []
    for zj, ej, lsp in zip(z, ez, log_sp, strict=True):
        dfz = 2.0 * np.sin(zj) - 2.0 * v * v * zj
        if ej > 0:
            p = zj
            lp = lsp + _log_T_plus(p, r, e, side, cplx)[()]
            R = -np.exp(lp) / ((1.0 - 1j * p) * dfz)
            sd = +1
        else:
            p = np.conj(zj)
            hp = 4.0 * np.sin(0.5 * p) ** 2 - v * v * p * p
            res_L0 = hp * (1.0 + p * p) / (p * p * np.conj(dfz))
            l_minus = lsp + _log_T_minus(p, r, e, side, cplx)[()]
            R = -res_L0 * np.exp(-l_minus) / ((1.0 - 1j * p) * hp)
            sd = -1
        out.append(Pole(complex(p), complex(R), sd))
        out.append(Pole(complex(-np.conj(p)), complex(-np.conj(R)), sd))
    return out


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


def _T_plus_grid(xi: np.ndarray, r, e, side, cplx: ComplexRoots) -> np.ndarray:
    """T+ on the FFT grid with complex quadruples: real products in chunks, on half the grid.

    For real k, T+(-k) = conj T+(k), and xi[n-1-j] = -xi[j]: computed on xi[:n/2]. A
    quadruple's numerator is (k - conj z)(k + z) = k^2 - |z|^2 + 2i Im(z) k.
    """
    n = xi.size
    x = xi[: n // 2]
    x2 = x * x
    sel = side < 0
    log_num, sign = _log_abs_root_product(x2, r[sel], e[sel])
    big = np.log10(float(np.max(x2)) + float(np.max(np.abs(cplx.z))) ** 2 + 10.0)
    chunk = max(1, int(280.0 / (big + 1.0)))
    clog = np.zeros(x.shape, dtype=complex)
    for start in range(0, cplx.size, chunk):
        prod = np.ones(x.shape, dtype=complex)
        for z, ej in zip(cplx.z[start : start + chunk], cplx.e[start : start + chunk], strict=True):
            f = (x2 - abs(z) ** 2) + (2j * z.imag) * x
            prod = prod * f if ej > 0 else prod / f
        clog += np.log(prod)
    power = 2.0 * (float(np.sum(e[sel])) + float(np.sum(cplx.e)))
    log_den = 0.5 * np.log1p(x2) + 1j * np.arctan2(1.0, x)  # ln(k + i)
    tp = sign * np.exp(log_num + clog - power * log_den)
    return np.concatenate([tp, np.conj(tp[::-1])])


def _complex_log_modulus(x2: np.ndarray, cplx: ComplexRoots) -> np.ndarray:
    """sum over complex quadruples of e ln[|k^2 - z^2|^2/(k^2 + 1)^2] on the real axis."""
    out = np.zeros(x2.shape)
    for z, ej in zip(cplx.z, cplx.e, strict=True):
        z2 = z * z
        out += ej * (np.log((x2 - z2.real) ** 2 + z2.imag**2) - 2.0 * np.log1p(x2))
    return out


def _complex_moment(cplx: ComplexRoots, power: int, const: float) -> float:
    """sum e (z^power + conj(z)^power + 2 const): a quadruple's share of sum e (r^power + const)."""
    if not cplx.size:
        return 0.0
    return float(np.sum(cplx.e * (2.0 * (cplx.z**power).real + 2.0 * const)))


def _root_product(x2: np.ndarray, r, e) -> np.ndarray:
    """prod_j (x2 - r_j^2)^e_j in real arithmetic (may overflow: see _log_abs_root_product)."""
    prod = np.ones(x2.shape)
    for rj, ej in zip(r, e, strict=True):
        f = x2 - rj * rj
        prod = prod * f if ej > 0 else prod / np.where(f == 0.0, 1.0, f)
    return prod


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
    log_prod = np.zeros(x2.shape)
    sign = np.ones(x2.shape)
    for start in range(0, len(r), chunk):
        prod = _root_product(x2, r[start : start + chunk], e[start : start + chunk])
        log_prod += np.log(np.abs(prod))
        sign *= np.sign(prod)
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


class _DoubleRoot(SolverError):
    """The speed sits (to round-off) on a double root of h or g."""


def steady_state(
    v: float, resolution: Resolution = DEFAULT_RESOLUTION, lattice: Lattice = CHAIN
) -> SteadyState:
    """Solve the steady problem at one speed MIN_SPEED <= v < 1 (see module docstring).

    A speed outside that range raises ValueError before anything is allocated. `lattice`
    (atlas.lattices.chain.Lattice, default Slepyan's chain): chain(gamma, beta) solves its own
    equation at 0.02 c <= v < c (units of sqrt(k/M)).

    Exactly at a double root of the dispersion relations (a tangency, a window of ~1e-16 in v)
    the causality side of the merging roots is undefined; the speed is then moved by 1e-12
    relative, to the side where the pair is real (accurate there, see tests), with an
    AccuracyWarning saying so.
    """
    resolution = as_resolution(resolution)
    if not isinstance(lattice, Lattice):
        raise ValueError(f"lattice must be an atlas.lattices.chain.Lattice; got {lattice!r}")
    if lattice.is_slepyan:
        v = as_speed(v)
    else:
        v = lattice.check_speed(v)
        return _steady_state_lattice(v, resolution, lattice)
    try:
        return _steady_state_cached(v, resolution)
    except _DoubleRoot:
        tried = []
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", AccuracyWarning)
            for dv in (1e-12, -1e-12, 1e-10, -1e-10):
                try:
                    tried.append((dv, _steady_state_cached(v * (1.0 + dv), resolution)))
                except _DoubleRoot:
                    continue
        if not tried:  # a public class: callers catch atlas.SolverError, never a private one
            raise SolverError(
                f"v={v!r} is on a double root of the dispersion relation and no speed within "
                "1e-10 relative resolves it"
            ) from None
        dv, out = min(tried, key=lambda t: t[1].error_estimate)  # the side where it is real
        warnings.warn(
            f"v={v!r} is on a double root of the dispersion relation (tangency); returning "
            f"the steady state at v*(1{dv:+.0e}), estimated error {out.error_estimate:.1e}",
            AccuracyWarning,
            stacklevel=2,
        )
        return out


@lru_cache(maxsize=64)
def _strip_row_state(v: float, res: Resolution, lattice: Lattice, row: int) -> SteadyState:
    """Row `row` of the strip (u normalised by u_1(0)), by the transfer polynomials:
    U_n = -beta U+ P_{N-n}(h)/Q_N(h). Same poles with residues times P_{N-n}/P_{N-1} at h(p),
    the same far field (P_m(0) = 1), row n's own jumps from the multi-row recursion with row 1's
    tip values. Rows 2..N carry no crack, so nothing here is fitted to their equations: their
    residuals (Strip.row_residuals) check the whole solve."""
    base = _steady_state_cached(v, res, lattice)
    if row == 1:
        return base
    kr = kernel_roots_step(v, res, lattice)
    grid = grid_step(kr, res)
    model, rho, _ = tail_model_step(kr, grid, log_S_step(kr, grid))
    split = cauchy_split_step(grid, model, rho)
    U = u_grid_step(kr, grid, split, t_plus_grid_step(kr, grid), row=row)
    poles = [
        Pole(p.p, complex(p.residue * lattice.transfer(row, float(lattice.h(p.p, v)))), p.side)
        for p in base.poles
    ]
    # h(iy) = -s exactly at an imaginary root of f_s: the same transfer factor
    quasi = [
        Pole(
            p.p,
            complex(
                p.residue * lattice.transfer(row, float(np.real(_factor_c(lattice, p.p, v, 0.0))))
            ),
            p.side,
        )
        for p in base.quasi_poles
    ]
    U_sub, near = subtraction_step(U, grid, poles + quasi, base.B, base.C, res)
    bumps = lattice.jump_bumps(v, list(base.tip_values), MAX_JUMP, _bumps_from_table, row=row)
    U_reg = _BumpTransforms(grid, v).remainder(U_sub, bumps)
    inv = inversion_step(_interpolate_near_poles(U_reg, near, grid.xi), grid, res)
    out = dataclasses.replace(
        base,
        poles=tuple(poles),
        quasi_poles=tuple(quasi),
        bumps=tuple((float(c), tuple(float(a) for a in co), float(ell)) for c, co, ell in bumps),
        eta0=inv.eta0,
        reg=inv.reg,
        reg_int=inv.reg_int,
        error_estimate=inv.error_estimate,
        row=row,
    )
    return dataclasses.replace(out, tip_slope=float(out.w(np.zeros(1), 1)[0]))


def strip_row(
    v: float, row: int, lattice: Lattice, resolution: Resolution = DEFAULT_RESOLUTION
) -> SteadyState:
    """The steady profile of row `row` (1..N) of a strip, in units of u_1(0) (row 1's tip)."""
    if not getattr(lattice, "is_product", False):
        raise ValueError(
            f"strip_row needs a strip lattice (atlas.lattices.strip.strip); got {lattice!r}"
        )
    if (
        isinstance(row, bool)
        or not isinstance(row, (int, np.integer))
        or not (1 <= row <= lattice.rows)
    ):
        raise ValueError(
            f"row must be an integer with 1 <= row <= rows = {lattice.rows}; got {row!r}"
        )
    v = lattice.check_speed(v)
    steady_state(v, resolution, lattice)  # the tangency handling of row 1
    return _strip_row_state(v, as_resolution(resolution), lattice, int(row))


def _steady_state_lattice(v: float, resolution: Resolution, lattice: Lattice) -> SteadyState:
    """steady_state for another lattice (same tangency handling)."""
    try:
        return _steady_state_cached(v, resolution, lattice)
    except _DoubleRoot:
        for dv in (1e-12, -1e-12, 1e-10, -1e-10):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", AccuracyWarning)
                    out = _steady_state_cached(v * (1.0 + dv), resolution, lattice)
            except _DoubleRoot:
                continue
            warnings.warn(
                f"v={v!r} is on a double root of the dispersion relation of "
                f"{lattice.label}; returning the steady state at v*(1{dv:+.0e})",
                AccuracyWarning,
                stacklevel=3,
            )
            return out
        raise


# ---------------------------------------------------------------------------------------
# The solve, step by step. Each step is a small pure function of the previous steps' results
# (frozen dataclasses); `_steady_state_cached` only chains them. Units as in the module.
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class KernelRoots:
    """Step "roots": the real roots (r, e, side) of L = h/g and the complex quadruples split off.

    e = +1 for h, -1 for g; side = +1 upper half plane (causality), -1 lower. lower_e: sum of
    e over the roots that T+ carries (a complex quadruple counts once on each side).
    """

    v: float
    roots: RealRoots
    r: np.ndarray
    e: np.ndarray
    side: np.ndarray
    cplx: ComplexRoots
    lower_e: float
    low: bool  # the low-speed method (v < Resolution.low_speed)
    lattice: Lattice = CHAIN


def kernel_roots_step(v: float, res: Resolution, lattice: Lattice = CHAIN) -> KernelRoots:
    """Roots and causality sides; raises _DoubleRoot if the index is not zero (a tangency)."""
    roots = lattice.real_roots(v) if lattice.is_product else real_roots(v, lattice)
    r, e, side = _root_table(roots)
    low = v < res.low_speed and lattice.is_slepyan  # the low-speed method: the chain's only
    cplx = complex_roots_near_axis(roots, res.complex_split_distance) if low else NO_COMPLEX_ROOTS
    if lattice.is_product:  # the strip's imaginary roots near k = 0, factored out exactly
        ys, es = _product_imaginary_roots(lattice, v)
        keep = ys < IMAGINARY_SPLIT
        if np.any(keep):
            cplx = ComplexRoots(1j * ys[keep], es[keep])
    # a complex quadruple puts two roots in each half plane: it adds e to both sides
    lower_e = float(np.sum(e[side < 0])) + float(np.sum(cplx.e))
    upper_e = float(np.sum(e[side > 0])) + float(np.sum(cplx.e))
    if lower_e != upper_e:  # would mean a nonzero index: the factorisation below is invalid
        raise _DoubleRoot(f"kernel index is not zero at v={v}: {lower_e} != {upper_e}")
    return KernelRoots(v, roots, r, e, side, cplx, lower_e, low, lattice)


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

    @cached_property
    def j(self) -> np.ndarray:
        return np.fft.fftfreq(self.n, d=1.0 / self.n)  # signed integers

    @cached_property
    def xi(self) -> np.ndarray:
        return (self.j + 0.5) * self.dxi

    @cached_property
    def eta(self) -> np.ndarray:
        return self.j * self.deta

    @cached_property
    def shift(self) -> np.ndarray:
        return np.exp(-0.5j * self.dxi * self.eta)  # phase of the half shift, e^{-i dxi eta/2}

    def to_eta(self, F: np.ndarray) -> np.ndarray:
        """(1/2pi) int F e^{-i k eta} dk on the grid (real part), at the grid's eta."""
        return ((self.dxi / (2 * np.pi)) * self.shift * np.fft.fft(F)).real


def grid_step(kr: KernelRoots, res: Resolution) -> Grid:
    lat = kr.lattice
    if lat.is_slepyan or lat.is_product:
        deta, period, n, d, capped = _grid(kr.v, kr.roots, res, kr.cplx)
    else:
        xi_factor = CHAIN_FAMILY_XI_MIN_FACTOR if kr.v >= CHAIN_FAMILY_XI_MIN_SPEED else 1.0
        stiff = lat.beta > 1.0 and kr.v < CHAIN_FAMILY_STIFF_SPEED * lat.c
        deta, period, n, d, capped = _grid(
            kr.v,
            kr.roots,
            res,
            kr.cplx,
            CHAIN_FAMILY_DECAY_FACTOR,
            xi_factor,
            CHAIN_FAMILY_DECAY_MIN_DISTANCE,
            CHAIN_FAMILY_STIFF_NYQUIST_FACTOR if stiff else 1.0,
        )
    return Grid(float(deta), float(period), int(n), float(d), bool(capped))


def log_S_step(kr: KernelRoots, grid: Grid) -> np.ndarray:
    """Step "ln S": ln S = ln|L0| - ln|T| on the grid (even, smooth: the roots are in T).

    Computed on the positive half xi[:n/2] (increasing) and mirrored.
    """
    v, r, e, cplx, lat = kr.v, kr.r, kr.e, kr.cplx, kr.lattice
    n, dxi = grid.n, grid.dxi
    half = n // 2
    xh = grid.xi[:half]
    if lat.is_slepyan:
        log_L0 = np.log(np.abs(h_over_k2(xh, v))) - np.log(np.abs(g(xh, v))) + np.log1p(xh * xh)
    elif lat.is_product:  # the strip: a sum over its factors
        log_L0 = lat.log_abs_L0(xh, v)
    else:
        log_L0 = (
            np.log(np.abs(lat.h_over_k2(xh, v))) - np.log(np.abs(lat.g(xh, v))) + np.log1p(xh * xh)
        )
    # ln|T| = ln|prod (xi^2 - r^2)^e| - (sum e) ln(1 + xi^2); the product is formed in real
    # arithmetic (one log instead of three per root), alternating h and g roots so that it
    # stays far from overflow
    order_r = np.argsort(-e * 0.5 + np.arange(r.size) % 2, kind="stable")
    xh2 = xh * xh
    log_prod, _ = _log_abs_root_product(xh2, r[order_r], e[order_r])
    bad = np.zeros(half, dtype=bool)
    for rj in r:  # grid points within 1e-9 of a root: only the neighbours of rj/dxi - 1/2
        j0 = int(rj / dxi - 0.5)
        cand = np.arange(max(j0 - 1, 0), min(j0 + 3, half))
        bad[cand] |= np.abs(xh[cand] - rj) < 1e-9 * max(1.0, rj)
    log_T = log_prod - float(np.sum(e)) * np.log1p(xh2)
    if cplx.size:
        log_T = log_T + _complex_log_modulus(xh2, cplx)
    log_S = log_L0 - log_T
    if np.any(bad):  # within 1e-9 of a root the two logs cancel badly: S is smooth, interpolate
        idx = np.flatnonzero(~bad)
        log_S[bad] = np.interp(xh[bad], xh[idx], log_S[idx])
    return np.concatenate([log_S, log_S[::-1]])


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


def tail_model_step(kr: KernelRoots, grid: Grid, log_S: np.ndarray):
    """(TailModel, rho = ln S - M on the grid, sigma_rho(0) before the devices c6, c8)."""
    v, r, e, cplx, lat = kr.v, kr.r, kr.e, kr.cplx, kr.lattice
    xi, dxi = grid.xi, grid.dxi
    # the model's scale: beyond sqrt(max g)/v there are no roots (sqrt(5)/v for the chain)
    lam = np.sqrt(5.0) / v + 1.0 if lat.is_slepyan else lat.root_bound(v) + 1.0
    a2 = 1.0 + lat.tail_coefficient(1, v) + float(np.sum(e * (r**2 + 1.0)))
    a4 = -0.5 + lat.tail_coefficient(2, v) + float(np.sum(e * (r**4 - 1.0))) / 2.0
    if cplx.size:
        a2 += _complex_moment(cplx, 2, 1.0)
        a4 += _complex_moment(cplx, 4, -1.0) / 2.0
    b4 = a4 + a2 * lam**2
    den = xi * xi + lam * lam
    rho = log_S - a2 / den - b4 / den**2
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
        xi2w = xi * xi
        moments = [
            [float(np.sum(1.0 / den**p_)) * wts, -float(np.sum(xi2w / den**p_)) * wts]
            for p_ in (3, 4)
        ]
        lhs = np.array([[moments[0][0], moments[1][0]], [moments[0][1], moments[1][1]]])
        rhs = np.array([sigma0_rho, -float(np.real(np.sum(xi2w * rho))) * wts])
        c6, c8 = np.linalg.solve(lhs, rhs)
        rho = rho - c6 / den**3 - c8 / den**4
    else:
        rho = rho - c6 / den**3
    return TailModel(float(lam), float(a2), float(b4), float(c6), float(c8)), rho, sigma0_rho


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

    def log_minus_grid(self) -> np.ndarray:
        """ln S- = ln S+(-xi) at the grid's xi (xi[n-1-j] = -xi[j])."""
        return self.log_plus_grid[::-1]

    @cached_property
    def _sorted(self):
        # xi is in FFT order (0.5, 1.5, ..., then the negatives): sorted, it is fftshift'ed
        return np.fft.fftshift(self.grid.xi), np.fft.fftshift(self.rho_plus)

    @cached_property
    def _direct(self):
        # point values of ln S+: the direct sum over sigma_+ at k = 0 (value and slope)
        sp = self.sig_plus
        keep_s = np.flatnonzero(np.abs(sp) > 1e-17 * np.max(np.abs(sp)))
        return self.grid.eta[keep_s], sp[keep_s] * self.grid.deta

    def log_plus_at(self, k) -> np.ndarray:
        """ln S+ at real k (barycentric interpolation of the grid values)."""
        xi_sorted, rho_plus_sorted = self._sorted
        n = xi_sorted.size
        k = np.atleast_1d(np.asarray(k, dtype=float))
        out = np.empty(k.shape, dtype=complex)
        for i, kk in enumerate(k):
            c = int(np.searchsorted(xi_sorted, kk))
            sl = slice(max(c - 10, 0), min(c + 10, n))
            out[i] = _barycentric(xi_sorted[sl], rho_plus_sorted[sl], kk)
        return self.model.plus(k) + out

    def log_plus_direct(self, k) -> np.ndarray:
        """ln S+ at k with Im k >= 0 by the direct sum over the stored sigma_+."""
        sp_eta, sp_val = self._direct
        k = np.atleast_1d(np.asarray(k, dtype=complex))
        return self.model.plus(k) + np.exp(1j * np.outer(k, sp_eta)) @ sp_val

    def dlog_plus0(self) -> complex:
        """d/dk ln S+ at k = 0."""
        sp_eta, sp_val = self._direct
        out = self.model.dplus0() + np.sum(1j * sp_eta * sp_val)
        return out + self.model.dplus0_c8() if self.model.c8 else out

    def log_plus_upper(self, k) -> np.ndarray:
        """ln S+ at many k with Im k > 0: blocked sum over sigma_+ where it has not decayed."""
        head = self.sig_plus[: self.grid.n // 2] * self.grid.deta
        big = np.flatnonzero(np.abs(head) > 1e-15 * np.max(np.abs(head)))
        head = head[: int(big[-1]) + 1]
        k = np.atleast_1d(np.asarray(k, dtype=complex))
        return self.model.plus(k) + _exp_sum(head, self.grid.deta, k)


def cauchy_split_step(grid: Grid, model: TailModel, rho: np.ndarray) -> CauchySplit:
    """sigma(eta) = (1/2pi) int rho e^{-i k eta} dk on the grid; rho_+ = F[H sigma]."""
    sigma = (grid.dxi / (2 * np.pi)) * grid.shift * np.fft.fft(rho)
    j = grid.j
    mask = (j > 0).astype(float)
    mask[j == 0] = 0.5
    sig_plus = sigma * mask
    rho_plus = np.fft.ifft(sig_plus / grid.shift) * grid.n * grid.deta
    return CauchySplit(grid, model, sig_plus, rho_plus)


def t_plus_grid_step(kr: KernelRoots, grid: Grid) -> np.ndarray:
    """T+ on the grid (the rational factor of L0+ over the real roots and the quadruples)."""
    if not kr.cplx.size:
        return _T_plus_real(grid.xi, kr.r, kr.e, kr.side)
    if kr.lattice.is_product:  # the strip's imaginary pairs: ((k + iy)/(k + i))^(2e), e = +-1/2
        tp = _T_plus_real(grid.xi, kr.r, kr.e, kr.side)
        for z, ej in zip(kr.cplx.z, kr.cplx.e, strict=True):
            f = (grid.xi + 1j * z.imag) / (grid.xi + 1j)
            tp = tp * f if ej > 0 else tp / f
        return tp
    return _T_plus_grid(grid.xi, kr.r, kr.e, kr.side, kr.cplx)


def u_grid_step(
    kr: KernelRoots, grid: Grid, split: CauchySplit, Tp: np.ndarray, row: int = 1
) -> np.ndarray:
    """U = -U+/h = -S+ T+/((1 - ik) h) on the grid (eq. (1) of the module docstring)."""
    xi, lat = grid.xi, kr.lattice
    Sp = np.exp(split.log_plus_grid)
    if lat.is_slepyan:
        hx = h(xi, kr.v)
        with np.errstate(divide="ignore", invalid="ignore"):
            return -Sp * Tp / ((1.0 - 1j * xi) * hx)
    if lat.is_product:  # the strip: U = U+ (1 - 1/L) = -beta U+ P_{N-1}(h)/Q_N(h)
        return Sp * Tp / (1.0 - 1j * xi) * _product_u_factor(lat, xi, kr.v, row)
    hx = lat.h(xi, kr.v)  # U = -beta U+/h for g - h = beta
    with np.errstate(divide="ignore", invalid="ignore"):
        return -lat.beta * Sp * Tp / ((1.0 - 1j * xi) * hx)


def _product_u_factor(lat: Lattice, xi: np.ndarray, v: float, row: int = 1) -> np.ndarray:
    """1 - 1/L = -beta P_{N-1}(h)/Q_N(h) of the strip, Q_N = prod_j f_lambda_j (factorised);
    row n > 1: U_n/U+ = -beta P_{N-n}(h)/Q_N(h) (the transfer polynomials)."""
    from atlas.lattices.chain import strip_polynomials

    hx = lat.h(xi, v)
    Q = hx.copy()
    for s in lat.num_shifts[1:]:
        Q = Q * lat.factor(xi, v, s)
    m = lat.rows - row
    pN1 = strip_polynomials(m, hx)[0] if m > 0 else np.ones_like(hx)
    with np.errstate(divide="ignore", invalid="ignore"):
        return -lat.beta * pN1 / Q


def poles_step(kr: KernelRoots, split: CauchySplit) -> list:
    """Step "poles": the real poles of U (waves) with their residues (u0 = 1).

    Behind: upper roots p of h, poles of 1/h, residue -L0+(p)/((1 - ip) h'(p)). Ahead: lower
    roots p of g, poles of T+, residue -S+(p) Res T+(p)/((1 - ip) h(p)).
    """
    v, r, e, side, cplx = kr.v, kr.r, kr.e, kr.side, kr.cplx
    log_Sp_at = split.log_plus_at
    if kr.lattice.is_product:
        return _poles_product(kr, split)
    if not kr.lattice.is_slepyan:
        return _poles_lattice(kr, split)
    poles = []
    # low speeds: ln T+ at every pole in one vectorised sum (hundreds of poles and roots)
    log_Tp_at = _log_T_plus_table(r, e, side, cplx) if cplx.size else None
    for jr, (rj, ej, sj) in enumerate(zip(r, e, side, strict=True)):
        if log_Tp_at is not None and ((ej > 0 and sj > 0) or (ej < 0 and sj < 0)):
            for p, ltp in ((rj, log_Tp_at[jr, 0]), (-rj, log_Tp_at[jr, 1])):
                if ej > 0:
                    resQ = np.exp(ltp) / dh(p, v)
                else:
                    resQ = (p + 1j) ** 2 * np.exp(ltp) / (2.0 * p) / h(p, v)
                R = -np.exp(log_Sp_at(p)[0]) * resQ / (1.0 - 1j * p)
                poles.append(Pole(float(p), complex(R), +1 if ej > 0 else -1))
        elif ej > 0 and sj > 0:  # upper root of h: wave behind, pole of 1/h
            for p in (rj, -rj):
                resQ = np.exp(_log_T_plus(p, r, e, side, cplx)) / dh(p, v)
                R = -np.exp(log_Sp_at(p)[0]) * resQ / (1.0 - 1j * p)
                poles.append(Pole(float(p), complex(R), +1))
        elif ej < 0 and sj < 0:  # lower root of g: wave ahead, pole of T+
            mask_r = ~((r == rj) & (e == ej))
            for p in (rj, -rj):
                rest = np.exp(_log_T_plus(p, r[mask_r], e[mask_r], side[mask_r], cplx))
                resQ = (p + 1j) ** 2 * rest / (2.0 * p) / h(p, v)
                R = -np.exp(log_Sp_at(p)[0]) * resQ / (1.0 - 1j * p)
                poles.append(Pole(float(p), complex(R), -1))
    return poles


def _poles_lattice(kr: KernelRoots, split: CauchySplit) -> list:
    """poles_step for chain(gamma, beta): residues carry the factor beta of U = -beta U+/h."""
    v, r, e, side, lat = kr.v, kr.r, kr.e, kr.side, kr.lattice
    poles = []
    for rj, ej, sj in zip(r, e, side, strict=True):
        if ej > 0 and sj > 0:  # upper root of h: wave behind, pole of 1/h
            for p in (rj, -rj):
                resQ = np.exp(_log_T_plus(p, r, e, side)) / lat.dh(p, v)
                R = -lat.beta * np.exp(split.log_plus_at(p)[0]) * resQ / (1.0 - 1j * p)
                poles.append(Pole(float(p), complex(R), +1))
        elif ej < 0 and sj < 0:  # lower root of g: wave ahead, pole of T+
            mask_r = ~((r == rj) & (e == ej))
            for p in (rj, -rj):
                rest = np.exp(_log_T_plus(p, r[mask_r], e[mask_r], side[mask_r]))
                resQ = (p + 1j) ** 2 * rest / (2.0 * p) / lat.h(p, v)
                R = -lat.beta * np.exp(split.log_plus_at(p)[0]) * resQ / (1.0 - 1j * p)
                poles.append(Pole(float(p), complex(R), -1))
    return poles


def _poles_product(kr: KernelRoots, split: CauchySplit) -> list:
    """poles_step for the strip (U = U+ (1 - 1/L), L = prod f_lambda/prod f_mu).

    Behind: an upper root p of a numerator factor f_s: Res U = -U+(p)/L'(p),
    1/L'(p) = prod_mu f_mu(p)/(h'(p) prod_{lambda != s} f_lambda(p)). Ahead: a lower root p of
    a denominator factor: 1 - 1/L = 1 there, so Res U = Res U+ = S+(p) Res T+(p)/(1 - ip).
    """
    v, r, e, side, lat, roots = kr.v, kr.r, kr.e, kr.side, kr.lattice, kr.roots
    shift = np.concatenate([roots.h_shift, roots.g_shift])  # same order as _root_table
    poles = []
    for rj, ej, sj, s in zip(r, e, side, shift, strict=True):
        if ej > 0 and sj > 0:  # upper root of a numerator factor: wave behind
            for p in (rj, -rj):
                inv_dL = 1.0 / lat.dh(p, v)
                for mu in lat.den_shifts:
                    inv_dL *= lat.factor(p, v, mu)
                for la in lat.num_shifts:
                    if la != s:
                        inv_dL /= lat.factor(p, v, la)
                resQ = np.exp(_log_T_plus(p, r, e, side, kr.cplx)) * inv_dL
                R = -np.exp(split.log_plus_at(p)[0]) * resQ / (1.0 - 1j * p)
                poles.append(Pole(float(p), complex(R), +1))
        elif ej < 0 and sj < 0:  # lower root of a denominator factor: wave ahead
            mask_r = ~((r == rj) & (e == ej))
            for p in (rj, -rj):
                rest = np.exp(_log_T_plus(p, r[mask_r], e[mask_r], side[mask_r], kr.cplx))
                resQ = (p + 1j) ** 2 * rest / (2.0 * p)
                R = np.exp(split.log_plus_at(p)[0]) * resQ / (1.0 - 1j * p)
                poles.append(Pole(float(p), complex(R), -1))
    return poles


def quasi_poles_step(kr: KernelRoots, split: CauchySplit) -> list:
    """The complex poles of the split-off quadruples (low speeds only): decaying quasi-waves."""
    if not kr.cplx.size:
        return []
    if kr.lattice.is_product:
        return _quasi_poles_product(kr, split)
    return _quasi_poles(kr.v, kr.r, kr.e, kr.side, kr.cplx, split.log_plus_upper)


def far_field_step(kr: KernelRoots, split: CauchySplit):
    """Step "far field": (B, C, L0+(0)) from the Laurent expansion of U at the double pole 0.

    U ~ -L0+(0)/((1 - v^2) k^2) [1 + (d ln L0+(0) + i) k]: u ~ C - B eta behind, with
    B = L0+(0)/(1 - v^2) and C = i a_-1.
    """
    v, r, e, side, cplx = kr.v, kr.r, kr.e, kr.side, kr.cplx
    log_Sp0 = split.log_plus_direct(0.0)[0]
    dlog_Sp0 = split.dlog_plus0()
    # d/dk ln T+ at 0: 2i per lower real root; a quadruple: e (1/z - 1/conj z + 2i)
    dlog_Tp0 = 2j * kr.lower_e
    if cplx.size:
        dlog_Tp0 = dlog_Tp0 - 2j * float(np.sum(cplx.e * cplx.z.imag / np.abs(cplx.z) ** 2))
    L0p0 = np.exp(log_Sp0 + _log_T_plus(0.0, r, e, side, cplx))
    lat = kr.lattice
    # h ~ (c^2 - v^2) k^2 at 0 and U = -beta U+/h
    Phi0 = L0p0 if lat.is_slepyan else lat.beta * L0p0
    if lat.is_product:  # the strip: U ~ -kappa U+/h at 0, kappa = beta/N
        Phi0 = lat.far_weight * L0p0
    c2 = 1.0 if lat.is_slepyan else lat.c2
    a_m2 = -Phi0 / (c2 - v * v)
    a_m1 = -Phi0 * (dlog_Sp0 + dlog_Tp0 + 1j) / (c2 - v * v)
    B = -a_m2
    C = 1j * a_m1
    if abs(B.imag) > 1e-8 * abs(B) or abs(C.imag) > 1e-6 * max(1.0, abs(C)):
        warnings.warn(f"far field not real at v={v}: B={B}, C={C}", AccuracyWarning, stacklevel=4)
    return float(B.real), float(C.real), float(np.real(L0p0))


def tip_slope_step(kr: KernelRoots, grid: Grid, model: TailModel, sigma0_rho: float) -> float:
    """Step "tip slope": u'(0)/u0 = A - 1 with L0+ ~ 1 + iA/k at infinity.

    A = sigma(0) - 2 lower_e (+ 2 sum e Im z over the quadruples), sigma(0) = (1/2pi) int ln S:
    the model's part in closed form, the grid sum of rho (before the devices c6, c8, whose grid
    sums miss large tails) and the tail of rho beyond the Nyquist wavenumber, rho ~ a6r/k^6
    (+ a8r/k^8 at low speed): ln S = ... + a6/k^6 with a6 = 1/3 + 25/(3 v^6) +
    sum e (r^6+1)/3, minus the model's a2 l^4 - 2 b4 l^2, so add 2 a6r/(5 Xi^5)/(2 pi).
    """
    v, r, e, cplx = kr.v, kr.r, kr.e, kr.cplx
    lam, a2, b4 = model.lam, model.a2, model.b4
    a6 = 1.0 / 3.0 + kr.lattice.tail_coefficient(3, v) + float(np.sum(e * (r**6 + 1.0))) / 3.0
    if cplx.size:
        a6 += _complex_moment(cplx, 6, 1.0) / 3.0
    a6r = a6 - a2 * lam**4 + 2.0 * b4 * lam**2
    xi_edge = float(np.max(np.abs(grid.xi))) + 0.5 * grid.dxi
    sigma0 = a2 / (2 * lam) + b4 / (4 * lam**3) + sigma0_rho
    sigma0 += 2.0 * a6r / (5.0 * xi_edge**5) / (2.0 * np.pi)
    if kr.low:
        # with Nyquist 32/v the k^-8 term counts too (measured: 9e-7 in the tip slope at
        # v = 0.005 without it): a8 = -1/4 + 125/(4 v^8) + sum e (r^8 - 1)/4, the model's
        # share -a2 l^6 + 3 b4 l^4 removed
        a8 = -0.25 + kr.lattice.tail_coefficient(4, v) + float(np.sum(e * (r**8 - 1.0))) / 4.0
        a8 += _complex_moment(cplx, 8, -1.0) / 4.0
        a8r = a8 + a2 * lam**6 - 3.0 * b4 * lam**4
        sigma0 += 2.0 * a8r / (7.0 * xi_edge**7) / (2.0 * np.pi)
    A = sigma0 - 2.0 * kr.lower_e  # L0+ ~ 1 + i A/k at infinity
    if cplx.size:  # a quadruple's T+ factor ~ 1 + i e (2 Im z - 2)/k
        A += 2.0 * float(np.sum(cplx.e * cplx.z.imag))
    return float(A - 1.0)


def subtraction_step(U: np.ndarray, grid: Grid, poles, B: float, C: float, res: Resolution):
    """Step "subtraction": U minus the transforms of the waves (and quasi-waves) and of the far
    field, each with the cut-off (1 - e^{-beta |eta|})^m. Returns (U_sub, near), near marking
    grid points within 1e-7 dxi of a pole (left to interpolation)."""
    xi, dxi, n = grid.xi, grid.dxi, grid.n
    m, beta = res.order, res.beta
    terms = [(comb(m, jj) * (-1) ** jj, jj * beta) for jj in range(m + 1)]
    sub = np.zeros(n, dtype=complex)
    near = np.zeros(n, dtype=bool)
    # sum_j C(m,j) (-1)^j / (z + j b) = m! b^m / prod_j (z + j b)  (partial fractions), with
    # z = i (xi - p) and b = +-beta; it falls like |xi - p|^-(m+1), so beyond a window where it is
    # below 1e-13 |R| it is dropped (the jump this leaves is far below the FFT's round-off).
    mfact = float(factorial(m))
    window = (mfact * 1e13) ** (1.0 / (m + 1)) * beta
    for pole in poles:
        sgn = 1.0 if pole.side > 0 else -1.0
        sel = _window_indices(xi, dxi, pole.p.real, window)
        near[sel] |= np.abs(xi[sel] - pole.p) < 1e-7 * dxi
        z = 1j * (xi[sel] - pole.p)
        den = np.ones(sel.size, dtype=complex)
        for jj in range(m + 1):
            den *= z + sgn * jj * beta
        sub[sel] += 1j * pole.residue * mfact * (sgn * beta) ** m / den
    ik = 1j * xi
    for c, jb in terms:
        sub += c * (C / (ik + jb) + B / (ik + jb) ** 2)
    return U - sub, near


class _BumpTransforms:
    """Transforms of the jump bumps on the grid: q = 1/(1 - i k ell) and powers of e^{ik}."""

    def __init__(self, grid: Grid, v: float):
        xi, n = grid.xi, grid.n
        self.xi, self.n = xi, n
        self.ell = min(1.0, 2.0 * v)
        self.q = 1.0 / (1.0 - 1j * xi * self.ell)
        self.eik = np.exp(1j * xi)
        self.eik_pow = {0: np.ones(n, dtype=complex)}
        for c_ in range(1, 5):
            self.eik_pow[c_] = self.eik_pow[c_ - 1] * self.eik
            self.eik_pow[-c_] = np.conj(self.eik_pow[c_])

    def remainder(self, U_sub: np.ndarray, bumps) -> np.ndarray:
        out = U_sub.copy()
        for c, coeffs, ell in bumps:
            if ell != self.ell or c != round(c):  # not expected; keep the general formula
                out -= _bump_transform(self.xi, c, coeffs, ell)
                continue
            # Horner in place (the same operations as acc = (acc + a_n n!) q, without a new
            # array per step: these arrays are 2^14..2^17 long)
            acc = np.zeros(self.n, dtype=complex)
            for nn in range(len(coeffs) - 1, -1, -1):
                acc += coeffs[nn] * factorial(nn)
                acc *= self.q
            term = ell * self.eik_pow[int(c)]
            term *= acc
            out -= term
        return out


def jump_iteration_step(
    v: float,
    U_sub: np.ndarray,
    near: np.ndarray,
    grid: Grid,
    poles,
    quasi_poles,
    B: float,
    C: float,
    tip: float,
    res: Resolution,
    lattice: Lattice = CHAIN,
):
    """Step "jump iteration": (bumps, U_reg), the derivative jumps at eta = 0, +-1, +-2 removed.

    Differentiating eq:orig n times,
      v^2 [u^(n+2)](c) = [u^(n)](c+1) + [u^(n)](c-1) - (2 + H(c)) [u^(n)](c)   (c != 0)
      v^2 [u^(n+2)](0) = [u^(n)](1) + [u^(n)](-1) - 2 [u^(n)](0) - u^(n)(0+)
    with u in C^1. The one-sided tip values u^(n)(0+) follow from eq:orig at 0+ and u^(n) at
    +-1 (one-sided from the right), which an inversion with the lower orders removed gives
    accurately; N_ROUNDS rounds make them consistent. Removing jumps up to order MAX_JUMP
    leaves a remainder decaying like k^-(MAX_JUMP+2).
    """
    if lattice.is_product:
        return _jump_iteration_product(v, U_sub, near, grid, tip, res, lattice)
    xi, dxi = grid.xi, grid.dxi
    m, beta = res.order, res.beta
    bt = _BumpTransforms(grid, v)
    pm = np.array([1.0, -1.0])
    tip_vals = [1.0, tip]  # u(0), u'(0); higher ones filled in below
    gm, bt_ = lattice.gamma, lattice.beta
    if gm:  # the equation at 0+ also reaches eta = +-2
        pm = np.array([1.0, -1.0, 2.0, -2.0])
    mik_pow = [(-1j * xi) ** q for q in range(4)]  # the same arrays every round
    for _ in range(N_ROUNDS):
        bumps = _jump_bumps_lattice(v, tip_vals, lattice)
        U_reg = bt.remainder(U_sub, bumps)
        U_reg[~np.isfinite(U_reg)] = 0.0
        probe = AnalyticParts(
            poles=tuple(poles),
            B=B,
            C=C,
            beta=beta,
            order=m,
            bumps=tuple(bumps),
            quasi_poles=tuple(quasi_poles),
        )
        # u^(q)(+-1) of the remainder by direct sums (two points: cheaper than FFTs)
        rows = [np.conj(bt.eik), bt.eik]
        if gm:
            rows += [np.conj(bt.eik_pow[2]), bt.eik_pow[2]]
        ph = np.stack(rows) * (dxi / (2 * np.pi))  # e^{-i xi eta}, eta = +-1 (+-2)
        at_pm = []
        for q in range(4):
            vals = (ph @ (mik_pow[q] * U_reg)).real
            at_pm.append(vals + probe.analytic(pm + 1e-13, q))
        tip_vals = [1.0, tip]
        for q in range(4):  # u^(q+2)(0+) = [u^(q)(1+) + u^(q)(-1+) - 3 u^(q)(0+)]/v^2
            if lattice.is_slepyan:
                tip_vals.append((at_pm[q][0] + at_pm[q][1] - 3.0 * tip_vals[q]) / v**2)
                continue
            far = gm * (at_pm[q][2] + at_pm[q][3]) if gm else 0.0
            tip_vals.append(
                (at_pm[q][0] + at_pm[q][1] + far - (2.0 + 2.0 * gm + bt_) * tip_vals[q]) / v**2
            )
    bumps = _jump_bumps_lattice(v, tip_vals, lattice)
    U_reg = bt.remainder(U_sub, bumps)
    return bumps, _interpolate_near_poles(U_reg, near, xi)


def _interpolate_near_poles(U_reg: np.ndarray, near: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """The remainder at grid points on a pole (or not finite), linearly interpolated from the
    others: the remainder is smooth there (in place; returns U_reg)."""
    near = near | ~np.isfinite(U_reg)
    if np.any(near):
        idx = np.flatnonzero(~near)
        U_reg[near] = np.interp(xi[near], xi[idx], U_reg[idx].real) + 1j * np.interp(
            xi[near], xi[idx], U_reg[idx].imag
        )
    return U_reg


#: rounds of the strip's tip-value iteration: round r knows u^(q)(0+) for q <= 2r + 1
N_ROUNDS_PRODUCT = 4


class _BumpList(list):
    """The strip's bumps, carrying the tip values that set them (`tip_values`)."""

    tip_values: tuple = ()


def _jump_iteration_product(
    v: float,
    U_sub: np.ndarray,
    near: np.ndarray,
    grid: Grid,
    tip: float,
    res: Resolution,
    lattice: Lattice,
):
    """jump_iteration_step for the strip: the multi-row jump recursion (Strip.jump_bumps) with
    the one-sided tip values u^(q)(0+), q = 2..5, read off the inverted remainder at eta = 0.

    The row-1 equation at 0+ would need u_2(0); instead: after removing the jumps that the
    known tip values of orders <= 2r+1 imply, the remainder is C^(2r+3) at 0, so its
    derivatives of orders 2r+2, 2r+3 at 0 converge (spectra ~ k^-3, k^-2). Their error enters
    w only through the jumps they set, as (ell Xi)^-m ~ 96^-4 (docs/lattices.md). The
    analytic parts at 0+: only the bumps centred at c <= 0 (waves ahead carry the cut-off
    (1 - e^{-beta eta})^6, whose derivatives of orders <= 5 vanish at 0; far field and waves
    behind live on eta < 0).
    """
    if res.order < 6:
        raise ValueError(f"resolution order must be >= 6 for the strip; got {res.order}")
    xi, dxi = grid.xi, grid.dxi
    bt = _BumpTransforms(grid, v)
    wts = dxi / (2 * np.pi)
    tip_vals = [1.0, tip]
    for rnd in range(N_ROUNDS_PRODUCT):
        bumps = lattice.jump_bumps(v, tip_vals, MAX_JUMP, _bumps_from_table)
        U_reg = bt.remainder(U_sub, bumps)
        U_reg[~np.isfinite(U_reg)] = 0.0
        if rnd == N_ROUNDS_PRODUCT - 1:
            break
        q_max = min(2 * rnd + 3, MAX_JUMP - 2)
        vals = [1.0, tip]
        mik_q = (-1j * xi) ** 2
        for q in range(2, q_max + 1):
            reg_q = float(np.real(np.sum(mik_q * U_reg))) * wts
            an = 0.0
            for c, coeffs, ell in bumps:
                if c <= 0.0:
                    an += float(_bump(np.array([-c / ell]), coeffs, q)[0]) / ell**q
            vals.append(reg_q + an)
            mik_q = mik_q * (-1j * xi)
        tip_vals = vals
    bumps = _BumpList(bumps)
    bumps.tip_values = tuple(float(t) for t in tip_vals)
    return bumps, _interpolate_near_poles(U_reg, near, xi)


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
    xi, eta, dxi, period = grid.xi, grid.eta, grid.dxi, grid.period
    mik = -1j * xi
    reg = np.stack([grid.to_eta(U_reg * mik**q) for q in range(4)])
    Uint = U_reg / mik
    reg_int = grid.to_eta(Uint) - float(np.real(np.sum(Uint))) * dxi / (2 * np.pi)
    top = np.abs(xi) > 0.9 * np.max(np.abs(xi))
    tail = float(np.max(np.abs(U_reg[top]))) * np.max(np.abs(xi)) / (4 * np.pi)
    # eta = j deta in FFT order: the sorted grid is its fftshift (what argsort gave, cheaper)
    eta_s = np.fft.fftshift(eta)
    reg_s, int_s = np.fft.fftshift(reg, axes=-1), np.fft.fftshift(reg_int)
    edge = np.abs(eta_s) > 0.45 * period
    alias = float(np.max(np.abs(reg_s[0][edge])))
    keep = np.abs(eta_s) <= min(res.keep, 0.45 * period)
    return Inversion(
        eta0=float(eta_s[keep][0]),
        reg=np.ascontiguousarray(reg_s[:, keep]),
        reg_int=np.ascontiguousarray(int_s[keep]),
        error_estimate=tail + alias,
    )


@lru_cache(maxsize=64)
def _steady_state_cached(v: float, res: Resolution, lattice: Lattice = CHAIN) -> SteadyState:
    kr = kernel_roots_step(v, res, lattice)
    grid = grid_step(kr, res)
    model, rho, sigma0_rho = tail_model_step(kr, grid, log_S_step(kr, grid))
    split = cauchy_split_step(grid, model, rho)
    U = u_grid_step(kr, grid, split, t_plus_grid_step(kr, grid))
    poles = poles_step(kr, split)
    quasi_poles = quasi_poles_step(kr, split)
    B, C, L0p0 = far_field_step(kr, split)
    tip = tip_slope_step(kr, grid, model, sigma0_rho)
    U_sub, near = subtraction_step(U, grid, poles + quasi_poles, B, C, res)
    bumps, U_reg = jump_iteration_step(
        v, U_sub, near, grid, poles, quasi_poles, B, C, tip, res, lattice
    )
    inv = inversion_step(U_reg, grid, res)
    err = inv.error_estimate
    if grid.capped or err > 1e-6:
        warnings.warn(
            f"profile at v={v:.6g}: estimated error {err:.2e} (nearest complex root at "
            f"distance {grid.d_complex:.2e} from the real axis: a near-double root)",
            AccuracyWarning,
            stacklevel=3,
        )
    return SteadyState(
        v=v,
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
        error_estimate=err,
        lattice=lattice,
        tip_values=tuple(getattr(bumps, "tip_values", ())),
    )

"""The strip of N rows as a lattice (derivation in docs/lattices.md).

Antiplane displacements u_n(eta), rows n = 1..N of square cells, unit springs along and across
the rows (k = M = 1, spacing 1, speeds in units of sqrt(k/M)), the top row N free, row 1 tied to
the symmetry line by springs of stiffness beta that break at the crack (eta < 0 broken):

    v^2 u_n'' = u_n(eta+1) + u_n(eta-1) - 2 u_n + [vertical springs]_n - beta H(eta) delta_n1 u_1

The scalar Wiener-Hopf kernel of row 1 (docs/lattices.md) is

    L_N = Q_N(h)/D_N(h) = prod_{j<N} (h + lambda_j)/(h + mu_j),  h = 4 sin^2(k/2) - v^2 k^2,

Q_N = P_N - P_{N-1}, D_N = Q_N + beta P_{N-1} (P_m the transfer polynomials), lambda_j =
2 - 2 cos(j pi/N) (free column; lambda_0 = 0), mu_j the eigenvalues of the column with the spring
beta to the line. Every factor f_s = 4 sin^2(k/2) + s - v^2 k^2 is the chain's g with substrate s,
so the solver (atlas.solver.wiener_hopf, its "product kernel" branch) needs only the shifts, the
chain's root bracketing per factor, and the few facts below. c = 1 for every N; L0(0) =
N (1 - v^2)/beta; G0 = beta u0^2/2; G = N (1 - v^2) B^2/2 (the far field is carried by all rows).
N = 1 is Slepyan's chain (beta = 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.linalg import eigvalsh_tridiagonal

from atlas.lattices.chain import Lattice, strip_polynomials
from atlas.lattices.roots import RealRoots

__all__ = ["Strip", "strip", "MAX_ROWS", "StripRoots"]

#: largest supported number of rows
MAX_ROWS = 20


def _check_rows(rows):
    if isinstance(rows, bool) or not isinstance(rows, (int, np.integer)):
        if isinstance(rows, (float, np.floating)) and float(rows).is_integer():
            rows = int(rows)
        else:
            raise ValueError(
                f"strip rows must be an integer with 1 <= rows <= {MAX_ROWS}; got {rows!r}"
            )
    if not 1 <= int(rows) <= MAX_ROWS:
        raise ValueError(
            f"strip rows must be an integer with 1 <= rows <= {MAX_ROWS}; got {rows!r}"
        )
    return int(rows)


@dataclass(frozen=True)
class Strip(Lattice):
    """The strip of `rows` = N rows (1 <= N <= 20), bond stiffness `beta` to the symmetry line.

    A Lattice (frozen, hashable, part of the solver's cache key); gamma is always 0.
    """

    name: str = "strip"
    gamma: float = 0.0
    beta: float = 1.0
    rows: int = 1
    is_product = True  # class attribute: the solver's product-kernel branch

    def __post_init__(self):
        if self.name != "strip":
            raise ValueError(f"Strip name must be 'strip'; got {self.name!r}")
        object.__setattr__(self, "rows", _check_rows(self.rows))
        if self.gamma != 0.0:
            raise ValueError(f"strip gamma must be 0 (no next-nearest links); got {self.gamma!r}")
        b = self.beta
        if isinstance(b, bool) or not isinstance(b, (int, float, np.floating)):
            raise ValueError(f"strip beta must be a real number; got {b!r}")
        object.__setattr__(self, "beta", float(b))
        object.__setattr__(self, "gamma", 0.0)
        if not (math.isfinite(self.beta) and self.beta > 0.0):
            raise ValueError(
                f"strip beta must be finite and > 0 (bond to the symmetry line / k); "
                f"got {self.beta}"
            )

    # ---- identity ---------------------------------------------------------------------
    @property
    def is_slepyan(self) -> bool:
        return False  # even N = 1, beta = 1 runs the product-kernel branch (tested against it)

    @property
    def label(self) -> str:
        return f"strip(rows={self.rows}, beta={self.beta:g})"

    @property
    def c(self) -> float:
        return 1.0

    @property
    def c2(self) -> float:
        return 1.0

    # ---- the kernel's factors -----------------------------------------------------------
    @cached_property
    def num_shifts(self) -> np.ndarray:
        """lambda_j = 2 - 2 cos(j pi/N), j < N: Q_N(h) = prod (h + lambda_j) (roots of
        P_N - P_{N-1} = -2 sin(N phi) tan(phi/2), cos phi = 1 + h/2)."""
        N = self.rows
        lam = 2.0 - 2.0 * np.cos(np.arange(N) * np.pi / N)
        lam[0] = 0.0
        return lam

    @cached_property
    def den_shifts(self) -> np.ndarray:
        """mu_j: eigenvalues of the column's stiffness matrix with the spring beta on row 1
        (diagonal 1 + beta, 2, ..., 2, 1; off-diagonal -1; N = 1: [beta]): D_N = prod (h + mu_j)."""
        N = self.rows
        if N == 1:
            return np.array([self.beta])
        d = np.full(N, 2.0)
        d[0], d[-1] = 1.0 + self.beta, 1.0
        return np.sort(eigvalsh_tridiagonal(d, -np.ones(N - 1)))

    @property
    def shifts(self) -> tuple[np.ndarray, np.ndarray]:
        return self.num_shifts, self.den_shifts

    def factor(self, k, v, s: float):
        """f_s(k) = 4 sin^2(k/2) + s - v^2 k^2, factorised (relative accuracy near its roots)."""
        k = np.asarray(k, dtype=float)
        w = np.sqrt(s + 4.0 * np.sin(0.5 * k) ** 2)
        return (w - v * k) * (w + v * k)

    def omega2(self, k):
        return 4.0 * np.sin(0.5 * np.asarray(k)) ** 2

    @cached_property
    def omega2_max(self) -> float:
        return 4.0

    def h(self, k, v):
        """The row's h = 4 sin^2(k/2) - v^2 k^2 (the factor with lambda_0 = 0)."""
        return self.factor(k, v, 0.0)

    def g(self, k, v):  # pragma: no cover - guard
        raise AttributeError("the strip has no single intact function g; use kernel/factor")

    def kernel(self, k, v):
        """L_N(k) = Q_N(h)/D_N(h) on the real axis (transfer-polynomial form)."""
        from atlas.lattices.chain import strip_kernel

        hk = 4.0 * np.sin(0.5 * np.asarray(k, dtype=float)) ** 2 - v * v * np.asarray(k) ** 2
        return strip_kernel(self.rows, hk, self.beta)

    def log_abs_L0(self, xi, v):
        """ln|L0| = ln|h/k^2| + sum_{j>=1} ln|f_lambda_j| - sum_j ln|f_mu_j| + ln(1 + k^2)."""
        xi = np.asarray(xi, dtype=float)
        out = np.log(np.abs(self.h_over_k2(xi, v))) + np.log1p(xi * xi)
        for s in self.num_shifts[1:]:
            out = out + np.log(np.abs(self.factor(xi, v, s)))
        for s in self.den_shifts:
            out = out - np.log(np.abs(self.factor(xi, v, s)))
        return out

    def root_bound(self, v: float) -> float:
        """Every real root of every factor lies below sqrt(4 + max mu)/v."""
        return math.sqrt(4.0 + float(np.max(self.den_shifts))) / v

    def L0_at_zero(self, v: float) -> float:
        return self.rows * (1.0 - v * v) / self.beta

    @property
    def far_weight(self) -> float:
        """kappa = D_N(0)/Q_N'(0) = beta/N: U ~ -kappa U+/h at k -> 0."""
        return self.beta / self.rows

    def tail_coefficient(self, m: int, v: float) -> float:
        """Non-oscillating k^-2m coefficient of ln|L0| - ln(1 + k^2):
        sum_j [<(s + mu_j)^m> - <(s + lambda_j)^m>]/(m v^2m), s = 4 sin^2(k/2)."""
        return self._tail_means[m - 1] / v ** (2 * m)

    @cached_property
    def _tail_means(self) -> tuple:
        k = np.arange(64) * (2.0 * np.pi / 64)  # exact for trigonometric degree <= 8
        s = self.omega2(k)
        out = []
        for m in range(1, 5):
            acc = sum(float(np.mean((s + mu) ** m)) for mu in self.den_shifts)
            acc -= sum(float(np.mean((s + la) ** m)) for la in self.num_shifts)
            out.append(acc / m)
        return tuple(out)

    def critical_points(self, v: float, k_max: float) -> np.ndarray:
        from atlas.lattices.roots import critical_points

        return critical_points(v, k_max)

    # ---- transfer polynomials: the other rows ---------------------------------------
    def transfer(self, n: int, hval):
        """U_n/U_1 = P_{N-n}(h)/P_{N-1}(h) (rows n = 1..N; rows 2..N carry no crack)."""
        N = self.rows
        _, pN1 = strip_polynomials(N, hval) if N > 1 else (None, np.ones_like(hval))
        pm = np.ones_like(hval) if N - n == 0 else strip_polynomials(N - n, hval)[0]
        return pm / pN1

    def mode_weight(self, hval) -> np.ndarray:
        """sum_n |U_n/U_1|^2 = sum_{m<N} P_m(h)^2/P_{N-1}(h)^2 (a wave's energy over its
        row-1 share)."""
        hval = np.asarray(hval, dtype=float)
        acc = np.ones_like(hval)
        p_prev, p = np.ones_like(hval), 1.0 + hval
        for _ in range(1, self.rows):
            acc = acc + p * p
            p_prev, p = p, (2.0 + hval) * p - p_prev
        last = p_prev  # P_{N-1}
        return acc / (last * last)

    def group_velocity(self, k, intact: bool = False) -> np.ndarray:
        """c_g of the column mode through a root k of its factor f_s (omega^2 = 4 sin^2(k/2) + s
        = (v k)^2 there): c_g = sin k/(v k) needs v, so use group_velocity_at_root."""
        raise AttributeError("use Strip.group_velocity_at_root(k, v)")

    @staticmethod
    def group_velocity_at_root(k, v) -> np.ndarray:
        """c_g = (omega^2)'/(2 omega) = sin k/(v k) for a mode with omega = v k."""
        k = np.asarray(k, dtype=float)
        return np.sin(k) / (v * k)

    # ---- roots and G/G0 -------------------------------------------------------------------
    def real_roots(self, v: float) -> StripRoots:
        """Positive real roots of every factor (the chain's monotone-piece bracketing; all
        factors share f' = 2 sin k - 2 v^2 k, so the same critical points), with sides."""
        from atlas.lattices.roots import _roots_between, critical_points, dh

        k_max = self.root_bound(v) + np.pi
        crit = critical_points(v, k_max)
        pts = np.concatenate([[1e-8], crit, [k_max]])
        r, e, side, shift = [], [], [], []
        for ej, shifts in ((1.0, self.num_shifts), (-1.0, self.den_shifts)):
            for s in shifts:
                rr = _roots_between(lambda k, vv, s=s: self.factor(k, vv, s), pts, v)
                r.append(rr)
                e.append(np.full(rr.size, ej))
                side.append(-np.sign(dh(rr, v)).astype(int))
                shift.append(np.full(rr.size, s))
        r, e, side, shift = (np.concatenate(a) for a in (r, e, side, shift))
        num = e > 0
        return StripRoots(
            v=v,
            h_roots=r[num],
            h_side=side[num],
            g_roots=r[~num],
            g_side=side[~num],
            extrema_k=crit,
            extrema_h=self.h(crit, v),
            lattice=self,
            h_shift=shift[num],
            g_shift=shift[~num],
        )

    def energy_ratio_closed(self, v: float) -> float:
        """G/G0 = exp[(2/pi) int_0^inf Arg L/xi d xi], Arg L = pi (#negative numerator factors -
        #negative denominator factors): ln(G/G0) = 2 sum_roots e sign(f'(r)) ln r."""
        rr = self.real_roots(v)
        r = np.concatenate([rr.h_roots, rr.g_roots])
        e = np.concatenate([np.ones(rr.h_roots.size), -np.ones(rr.g_roots.size)])
        sg = -np.concatenate([rr.h_side, rr.g_side])  # sign f'(r)
        return float(np.exp(2.0 * np.sum(e * sg * np.log(r))))

    # ---- derivative jumps (the solver's jump model) --------------------------------------
    def jump_bumps(self, v: float, tip_vals, max_jump: int, to_bumps, row: int = 1) -> list:
        """Bumps removing the jumps of row 1's derivatives of orders 2..max_jump at eta = 0, +-1,
        +-2, +-3. Differentiating each row's equation n times:

          v^2 [u_r^(n+2)](c) = [u_r^(n)](c+1) + [u_r^(n)](c-1) - 2 [u_r^(n)](c)
                               + vert_r[u^(n)](c) - beta delta_r1 H(c) [u_1^(n)](c)   (c != 0)
          v^2 [u_1^(n+2)](0) = ... (the same) ... - beta u_1^(n)(0+)

        vert_1 = u_2 - u_1, vert_r = u_{r+1} + u_{r-1} - 2 u_r, vert_N = u_{N-1} - u_N. Row r's
        first jump is of order 2r, so rows 1..min(N, 4) decide row 1's jumps up to order 9.
        `row`: whose jumps to return (rows > 4 have none below order 10); `to_bumps` turns
        {centre: jumps} into the solver's bumps (atlas.solver.wiener_hopf._bumps_from_table).
        """
        N = self.rows
        R = min(N, 4)
        bt = self.beta
        v2 = v * v
        centres = range(-3, 4)
        # J[r][c + 4][n] = [u_r^(n)](c), padded: rows 0 and R + 1, centres -4 and 4 stay zero
        J = [[[0.0] * (max_jump + 1) for _ in range(9)] for _ in range(R + 2)]
        for n in range(0, max_jump - 1):
            for r in range(1, R + 1):
                Jr, up, dn = J[r], J[r + 1], J[r - 1]
                for c in centres:
                    i = c + 4
                    x = Jr[i + 1][n] + Jr[i - 1][n] - 2.0 * Jr[i][n]
                    if N > 1:
                        if r == 1:
                            x += up[i][n] - Jr[i][n]
                        elif r == N:
                            x += dn[i][n] - Jr[i][n]
                        else:
                            x += up[i][n] + dn[i][n] - 2.0 * Jr[i][n]
                    if r == 1 and c == 0:
                        if n >= len(tip_vals):
                            continue  # an unknown tip value: leave that jump in the remainder
                        x -= bt * tip_vals[n]
                    elif r == 1 and c > 0:
                        x -= bt * Jr[i][n]
                    Jr[i][n + 2] = x / v2
        if row > R:
            return []
        return to_bumps({c: J[row][c + 4] for c in centres}, v)

    # ---- the equations of motion (simulator) ---------------------------------------------
    @property
    def stencil(self) -> tuple[tuple[int, float], ...]:
        """Links along each row: ((offset, stiffness),); the vertical springs (1) and the bond
        beta of row 1 to the symmetry line are `vertical` and `substrate`."""
        return ((1, 1.0),)

    @property
    def vertical(self) -> float:
        return 1.0

    def time_domain_model(self):
        """The simulator's model (``atlas.lattices.time_domain``): N rows of unit masses with
        unit springs along each row (``stencil``) and between neighbouring rows (``vertical``),
        row 0 (the docs' row 1) bonded to the symmetry line by beta. The point force and the
        tension are split F/N over the rows (they drive the uniform mode only); the incident
        wave carries the strain a in every row (``force_ratio``)."""
        from atlas.lattices.time_domain import TimeDomainModel

        N = self.rows
        share = (1.0 / N,) * N
        return TimeDomainModel(
            masses=(1.0,) * N,
            springs=(self.stencil,) * N,
            bond=(0, None, self.substrate),
            couplings=tuple((n, n + 1, self.vertical) for n in range(N - 1)),
            load_rows={
                "remote_point_force": share,
                "far_field_tension": share,
                "incident_wave": (1.0,) * N,
            },
            label=self.label,
        )

    def row_residuals(self, rows_w, v: float, eta) -> np.ndarray:
        """Residuals of the N row equations for profiles rows_w[n](eta, derivative), n = 0..N-1
        (row 1 first): v^2 u_n'' - [row stencil + vertical springs - beta H delta_n1 u_1]."""
        eta = np.asarray(eta, dtype=float)
        N = self.rows
        vals = [w(eta, 0) for w in rows_w]
        out = []
        for n in range(N):
            w = rows_w[n]
            rhs = w(eta + 1.0, 0) + w(eta - 1.0, 0) - 2.0 * vals[n]
            if n + 1 < N:
                rhs = rhs + vals[n + 1] - vals[n]
            if n > 0:
                rhs = rhs + vals[n - 1] - vals[n]
            if n == 0:
                rhs = rhs - self.beta * (eta > 0) * vals[0]
            out.append(v * v * w(eta, 2) - rhs)
        return np.array(out)

    def residual(self, w, v, eta):  # the chain's single-equation residual does not apply
        raise AttributeError("the strip has N row equations: use Strip.row_residuals")

    # ---- force against speed ----------------------------------------------------------------
    def force_ratio(self, v, load: str, energy_ratio):
        """Remote load over k u0 for a steady crack at v (docs/lattices.md, "Force against speed
        for the strip"), from G/G0 = energy_ratio. B/u0 = sqrt[beta (G/G0)/(N (1 - v^2))].

        far_field_tension:  F = N B            (the detached strip, N rows at strain B)
        remote_point_force: F = N (1 + v) B    (a point load far behind, any split over the rows:
                                                only the uniform mode, speed 1, reaches the tip)
        incident_wave:      a = (1 + v) B/2    (a step wave of strain a in every row)
        paper_eq5:          sqrt(2) x the point-force relation (the paper's eq:fove0 convention,
                                                kept as a label for every lattice, as for the chain)
        """
        v = np.asarray(v, dtype=float)
        gg = np.asarray(energy_ratio, dtype=float)
        N = self.rows
        B = np.sqrt(self.beta * gg / (N * (1.0 - v * v)))
        if load == "far_field_tension":
            return N * B
        if load == "remote_point_force":
            return N * (1.0 + v) * B
        if load == "incident_wave":
            return 0.5 * (1.0 + v) * B
        if load == "paper_eq5":
            return np.sqrt(2.0) * N * (1.0 + v) * B
        raise ValueError(
            f"load must be one of ('far_field_tension', 'remote_point_force', "
            f"'incident_wave', 'paper_eq5') for {self.label}; got {load!r}"
        )


@dataclass(frozen=True)
class StripRoots(RealRoots):
    """Real roots of the strip's factors: h_* those of the numerator factors (e = +1), g_* of the
    denominator's (e = -1); h_shift, g_shift the factor's s of each root."""

    h_shift: np.ndarray = field(default_factory=lambda: np.zeros(0))
    g_shift: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def shift(self) -> float:  # pragma: no cover - guard
        raise AttributeError("the strip has one shift per factor: use all_shifts")

    def second_derivative(self, k):
        return 2.0 * np.cos(k) - 2.0 * self.v**2

    @property
    def all_shifts(self) -> np.ndarray:
        return np.concatenate([self.lattice.num_shifts, self.lattice.den_shifts])

    def tangency_distance(self) -> float:
        if self.extrema_k.size == 0:
            return np.inf
        f2 = np.maximum(np.abs(self.second_derivative(self.extrema_k)), 1e-300)
        d = [np.sqrt(2.0 * np.abs(self.extrema_h + s) / f2) for s in self.all_shifts]
        return float(np.min(np.concatenate(d)))


def strip(rows: int = 1, beta: float = 1.0) -> Strip:
    """The strip of `rows` rows (1 <= rows <= 20), bond stiffness beta to the symmetry line."""
    return Strip(rows=rows, beta=beta)


# ---------------------------------------------------------------------------------------------
# N -> infinity: the half-lattice kernel (docs/lattices.md). Observed, not solved as a crack
# problem: only its G/G0 by the same Arg integral that gives the strip's G/G0 exactly.
# ---------------------------------------------------------------------------------------------
def half_lattice_stiffness(hval):
    """H_inf(h) = e^theta - 1 = h/2 + sqrt(h (1 + h/4)) on the real axis with the causal branch
    (h -> h + i0 for xi > 0) and |e^theta| >= 1 (decay into the bulk): real > 0 for h > 0,
    h/2 + i sqrt(-h (1 + h/4)) in the band -4 <= h <= 0 (radiation into the bulk), and
    h/2 - sqrt(h (1 + h/4)) < -2 for h < -4."""
    hval = np.asarray(hval, dtype=float)
    rad = np.sqrt(np.abs(hval * (1.0 + 0.25 * hval)))
    out = np.where(hval > 0, 0.5 * hval + rad, 0.5 * hval - rad).astype(complex)
    band = (hval <= 0) & (hval >= -4.0)
    return np.where(band, 0.5 * hval + 1j * rad, out)


def half_lattice_kernel(k, v, beta: float = 1.0):
    """L_inf = H_inf/(H_inf + beta) at real k > 0 (causal boundary values)."""
    k = np.asarray(k, dtype=float)
    H = half_lattice_stiffness(4.0 * np.sin(0.5 * k) ** 2 - v * v * k * k)
    return H / (H + beta)


def half_lattice_energy_ratio(v: float, beta: float = 1.0) -> float:
    """exp[(2/pi) int_0^inf Arg L_inf(xi)/xi d xi]: the N -> infinity limit of the strip's
    closed form G/G0 (an observation, see docs/lattices.md). Arg L_inf vanishes outside the band
    -4 < h < 0 when beta < 2 (there H < -2 and H + beta < 0 or H > 0); the integral runs over
    the band's intervals, bracketed by the roots of h and h + 4 (square-root end points)."""
    from scipy.integrate import quad

    from atlas.lattices.roots import _roots_between, critical_points

    if not 0.0 < beta < 2.0:
        raise ValueError(f"half_lattice_energy_ratio needs 0 < beta < 2; got {beta}")
    lat = strip(1)
    k_max = math.sqrt(8.0) / v + np.pi
    pts = np.concatenate([[1e-8], critical_points(v, k_max), [k_max]])
    ends = np.sort(
        np.concatenate(
            [
                _roots_between(lambda k, vv: lat.factor(k, vv, 0.0), pts, v),
                _roots_between(lambda k, vv: lat.factor(k, vv, 4.0), pts, v),
            ]
        )
    )

    def arg_over_xi(x):
        return float(np.angle(half_lattice_kernel(x, v, beta))) / x

    total = 0.0
    for a, b in zip(ends[:-1], ends[1:], strict=True):
        mid = 0.5 * (a + b)
        hm = 4.0 * np.sin(0.5 * mid) ** 2 - v * v * mid * mid
        if -4.0 < hm < 0.0:
            total += quad(arg_over_xi, a, b, epsabs=1e-13, epsrel=1e-12, limit=200)[0]
    return float(np.exp(2.0 / np.pi * total))

"""The strip of N rows as a lattice (derivation in docs/lattices.md "The strip of N rows").

Antiplane displacements u_n(eta), rows n = 1..N of square cells, unit springs along and across
the rows (k = M = 1, spacing 1, speeds in units of sqrt(k/M)), the top row N free, row 1 tied to
the symmetry line by springs of stiffness beta that break at the crack (eta < 0 broken):

    v^2 u_n'' = u_n(eta+1) + u_n(eta-1) - 2 u_n + [vertical springs]_n - beta H(eta) delta_n1 u_1

The scalar Wiener-Hopf kernel of row 1 is

    L_N = Q_N(h)/D_N(h) = prod_{j<N} (h + lambda_j)/(h + mu_j),  h = 4 sin^2(k/2) - v^2 k^2,

Q_N = P_N - P_{N-1}, D_N = Q_N + beta P_{N-1} (P_m the transfer polynomials), lambda_j =
2 - 2 cos(j pi/N) (free column; lambda_0 = 0), mu_j the eigenvalues of the column with the spring
beta to the line. Every factor f_s = 4 sin^2(k/2) + s - v^2 k^2 is a ``ChainBranch`` with shift s.
Row n's transform is U_n = -beta U+ P_{N-n}(h)/Q_N(h) (``component_numerator``). c = 1 for every
N; L0(0) = N (1 - v^2)/beta; G0 = beta/2; G = N (1 - v^2) B^2/2 (all rows carry the far field).
N = 1 is Slepyan's chain (beta = 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.linalg import eigvalsh_tridiagonal

from atlas.lattices.base import (
    LOW_SPEED_FRACTION,
    TOP_SPEED_GAP,
    Branch,
    EquationSystem,
    Lattice,
    SpeedBand,
    Spring,
)
from atlas.lattices.chain import ChainBranch
from atlas.lattices.roots import lattice_real_roots

__all__ = ["MAX_ROWS", "Strip", "strip", "strip_kernel", "strip_polynomials"]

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


def strip_polynomials(N: int, h) -> tuple[np.ndarray, np.ndarray]:
    """(P_N(h), P_{N-1}(h)) of the strip: P_0 = 1, P_1 = 1 + h, P_{m+1} = (2 + h) P_m - P_{m-1}.

    P_m = U_{N-m}/U_N, the amplitude of row N - m in units of the free top row's; in closed
    form P_m = cos((m + 1/2) phi)/cos(phi/2) with cos phi = 1 + h/2 (real or complex h).
    """
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 0:
        raise ValueError(f"strip rows N must be an integer >= 0; got {N!r}")
    h = np.asarray(h)
    one = np.ones_like(h, dtype=np.result_type(h, float))
    if N == 0:
        return one, one  # P_0 (P_{-1} is not used)
    p_prev, p = one, 1.0 + h
    for _ in range(int(N) - 1):
        p_prev, p = p, (2.0 + h) * p - p_prev
    return p, p_prev


def strip_kernel(N: int, h, beta: float = 1.0):
    """L_N = H/(H + beta), H = (P_N - P_{N-1})/P_{N-1}: the strip's Wiener-Hopf kernel in terms of
    the chain's h = 4 sin^2(k/2) - v^2 k^2 (a ratio of polynomials of degree N in h; N = 1 is
    Slepyan's chain h/(h + beta)). H is the dynamic stiffness of the column of rows seen from
    row 1 with its bond to the symmetry line (stiffness beta) broken."""
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 1:
        raise ValueError(f"strip rows N must be an integer >= 1; got {N!r}")
    pN, pN1 = strip_polynomials(N, h)
    num = pN - pN1
    return num / (num + beta * pN1)


@dataclass(frozen=True)
class Strip(Lattice):
    """The strip of ``rows`` = N rows (1 <= N <= 20), bond stiffness ``beta`` to the symmetry
    line."""

    rows: int = 1
    beta: float = 1.0

    name = "strip"
    required = ("rows",)
    parameter_text = {
        "rows": f"rows must be an integer with 1 <= rows <= {MAX_ROWS}",
        "beta": "beta must be finite and > 0 (bond to the symmetry line / k)",
    }

    def __post_init__(self):
        object.__setattr__(self, "rows", _check_rows(self.rows))
        b = self.beta
        if isinstance(b, bool) or not isinstance(b, (int, float, np.integer, np.floating)):
            raise ValueError(f"strip beta must be a real number; got {b!r}")
        object.__setattr__(self, "beta", float(b))
        if not (math.isfinite(self.beta) and self.beta > 0.0):
            raise ValueError(f"strip {self.parameter_text['beta']}; got {self.beta}")

    @property
    def components(self) -> tuple[str, ...]:  # type: ignore[override]
        return tuple(f"row{n}" for n in range(1, self.rows + 1))

    # ---- the kernel's factors ---------------------------------------------------------------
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

    @cached_property
    def numerator(self) -> tuple[Branch, ...]:
        return tuple(ChainBranch(0.0, float(s)) for s in self.num_shifts)

    @cached_property
    def denominator(self) -> tuple[Branch, ...]:
        return tuple(ChainBranch(0.0, float(s)) for s in self.den_shifts)

    @property
    def characteristic_speeds(self) -> dict[str, float]:
        return {"c": 1.0}

    @cached_property
    def speed_bands(self) -> tuple[SpeedBand, ...]:
        return (
            SpeedBand(
                0.0,
                1.0,
                "subsonic",
                True,
                "0 < v < c = 1",
                supported=(LOW_SPEED_FRACTION, 1.0 - TOP_SPEED_GAP),
            ),
            SpeedBand(
                1.0,
                math.inf,
                "supersonic",
                False,
                "no steady state at or above the long-wave speed c = 1: L0(0) = N (1 - v^2)/beta "
                "<= 0, the kernel's index is -1",
            ),
        )

    @property
    def bond_stiffness(self) -> float:
        return self.beta

    @cached_property
    def system(self) -> EquationSystem:
        N = self.rows
        springs = [Spring(a, a, 1, 1.0) for a in range(N)]
        springs += [Spring(a, a + 1, 0, 1.0) for a in range(N - 1)]
        bond = (1.0,) + (0.0,) * (N - 1)
        return EquationSystem((1.0,) * N, tuple(springs), bond, self.beta)

    def component_numerator(self, a: int, k, v: float):
        """Row n = a + 1: U_n = -beta U+ P_{N-n}(h)/Q_N(h), Q_N = prod_j f_lambda_j."""
        k = np.asarray(k)
        hk = 4.0 * np.sin(0.5 * k) ** 2 - v * v * k * k
        return -self.beta * strip_polynomials(self.rows - 1 - a, hk)[0]

    def component_far_field(self, a: int, v: float) -> float:
        """Every row: U_n ~ -beta U+/(N (1 - v^2) k^2) (P_m(0) = 1, Q_N ~ N h at 0)."""
        return -self.beta / (self.rows * (1.0 - v * v))

    def tail_means(self) -> tuple[float, ...]:
        """sum_j [<(s + lambda_j)^m> - <(s + mu_j)^m>], s = 4 sin^2(k/2): 64 points, exact."""
        k = np.arange(64) * (2.0 * np.pi / 64)
        s = 4.0 * np.sin(0.5 * k) ** 2
        out = []
        for m in range(1, 5):
            acc = sum(float(np.mean((s + la) ** m)) for la in self.num_shifts)
            acc -= sum(float(np.mean((s + mu) ** m)) for mu in self.den_shifts)
            out.append(acc)
        return tuple(out)

    # ---- the other rows -----------------------------------------------------------------------
    def transfer(self, n: int, hval):
        """U_n/U_1 = P_{N-n}(h)/P_{N-1}(h) (rows n = 1..N)."""
        N = self.rows
        return strip_polynomials(N - n, hval)[0] / strip_polynomials(N - 1, hval)[0]

    def row_residuals(self, rows_w, v: float, eta) -> np.ndarray:
        """Residuals of the N row equations for profiles rows_w[n](eta, derivative), row 1 first."""
        return self.system.residuals(rows_w, v, eta)

    # ---- force against speed --------------------------------------------------------------------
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
        raise ValueError(f"load must be one of {self.load_cases} for {self.label}; got {load!r}")


def strip(rows: int = 1, beta: float = 1.0) -> Strip:
    """The strip of ``rows`` rows (1 <= rows <= 20), bond stiffness beta to the symmetry line."""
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

    if not 0.0 < beta < 2.0:
        raise ValueError(f"half_lattice_energy_ratio needs 0 < beta < 2; got {beta}")
    # the band edges h = 0 and h = -4 are the roots of the factors with shifts 0 and 4: those of
    # the one-row strip with beta = 4
    ends = np.sort(lattice_real_roots(strip(1, 4.0), v).r)

    def arg_over_xi(x):
        return float(np.angle(half_lattice_kernel(x, v, beta))) / x

    total = 0.0
    for a, b in zip(ends[:-1], ends[1:], strict=True):
        mid = 0.5 * (a + b)
        hm = 4.0 * np.sin(0.5 * mid) ** 2 - v * v * mid * mid
        if -4.0 < hm < 0.0:
            total += quad(arg_over_xi, a, b, epsabs=1e-13, epsrel=1e-12, limit=200)[0]
    return float(np.exp(2.0 / np.pi * total))

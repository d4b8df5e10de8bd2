"""The lattice as an object: the scalar Wiener-Hopf kernel L = h/g and everything derived from it.

The chain family chain(gamma, beta) (physics.md "Other lattices"), units
k = M = 1, spacing 1, speeds in units of sqrt(k/M):

    v^2 u''(eta) = u(eta+1) + u(eta-1) - 2u + gamma [u(eta+2) + u(eta-2) - 2u] - beta H(eta) u

gamma: next-nearest-neighbour springs relative to the nearest ones; beta: substrate springs
relative to k. With a wave exp(-i k eta) (lab frequency v k):

    omega^2(k) = 4 sin^2(k/2) + 4 gamma sin^2 k     (>= 0 for every k iff gamma >= -1/4)
    h(k) = omega^2 - v^2 k^2  (broken, eta < 0),    g(k) = h + beta  (intact, eta > 0)

long-wave speed c = sqrt(1 + 4 gamma) (subsonic range 0 < v < c), L0(0) = (c^2 - v^2)/beta,
G0 = beta u0^2/2. chain(0, 1) is Slepyan's chain, the paper's lattice: for it every function
here uses exactly the arithmetic of atlas.lattices.roots (the default keeps today's numbers bit for
bit). docs/lattices.md derives the general case.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.optimize import brentq

__all__ = [
    "Lattice",
    "chain",
    "CHAIN",
    "LATTICE_NAMES",
    "lattice_from_mapping",
    "strip_kernel",
    "strip_polynomials",
]

LATTICE_NAMES = ("chain", "strip")
_CHAIN_NAMES = (
    "chain",
)  # the names the Lattice class itself takes (the strip: atlas.lattices.strip)
#: lowest speed, as a fraction of c, of lattices other than Slepyan's chain (the low-speed
#: method, atlas.solver.wiener_hopf.Resolution.low_speed, is written for the chain only)
LOW_SPEED_FRACTION = 0.02


@dataclass(frozen=True)
class Lattice:
    """A validated lattice (frozen, hashable: it is part of the solver's cache key).

    name: "chain" (the only family so far); gamma > -1/4, beta > 0 (finite).
    """

    name: str = "chain"
    gamma: float = 0.0
    beta: float = 1.0
    #: class attribute (not a field): True for kernels that are products of chain factors
    #: (atlas.lattices.strip.Strip), which the solver runs through its product-kernel branch
    is_product = False

    def __post_init__(self):
        if self.name not in _CHAIN_NAMES:
            raise ValueError(
                f"lattice name must be one of {_CHAIN_NAMES}; got {self.name!r} "
                f"(the strip: atlas.lattices.strip.strip(rows))"
            )
        for key in ("gamma", "beta"):
            val = getattr(self, key)
            if isinstance(val, bool) or not isinstance(val, (int, float, np.floating)):
                raise ValueError(f"lattice {key} must be a real number; got {val!r}")
            object.__setattr__(self, key, float(val))
        if not (math.isfinite(self.gamma) and self.gamma > -0.25):
            raise ValueError(
                f"lattice gamma must be finite and > -1/4 (stability: omega^2 >= 0 for every k); "
                f"got {self.gamma}"
            )
        if not (math.isfinite(self.beta) and self.beta > 0.0):
            raise ValueError(
                f"lattice beta must be finite and > 0 (substrate stiffness / k); got {self.beta}"
            )

    # ---- identity -------------------------------------------------------------------------
    @property
    def is_slepyan(self) -> bool:
        """chain(0, 1), the paper's chain (the default)."""
        return self.gamma == 0.0 and self.beta == 1.0

    @property
    def label(self) -> str:
        return f"chain(gamma={self.gamma:g}, beta={self.beta:g})"

    @property
    def c(self) -> float:
        """Long-wave speed sqrt(1 + 4 gamma) (units of sqrt(k/M)); subsonic range 0 < v < c."""
        return math.sqrt(1.0 + 4.0 * self.gamma)

    @property
    def c2(self) -> float:
        return 1.0 + 4.0 * self.gamma

    def check_speed(self, v, name: str = "v") -> float:
        """One speed for this lattice: 0.02 c <= v < c (Slepyan's chain: MIN_SPEED <= v < 1)."""
        from atlas.core.validation import check_speed

        if self.is_slepyan:
            return check_speed(v, name)
        x = float(v)
        lo = LOW_SPEED_FRACTION * self.c
        if not (math.isfinite(x) and lo <= x < self.c):
            raise ValueError(
                f"{name} = {x} outside the supported range of {self.label}: "
                f"{lo:g} <= {name} < c = {self.c:g} (subsonic; below 0.02 c only Slepyan's "
                f"chain has the low-speed method)"
            )
        return x

    def check_speeds(self, v, name: str = "v") -> np.ndarray:
        arr = np.asarray(v, dtype=float)
        for x in np.atleast_1d(arr).ravel():
            self.check_speed(x, name)
        return arr

    # ---- the equation of motion (advance-delay stencil; the simulator's chain model) -------
    @property
    def stencil(self) -> tuple[tuple[int, float], ...]:
        """(offset, spring stiffness / k) of the links of one mass: v^2 u'' = sum over offsets
        d of kappa_d [u(eta + d) + u(eta - d) - 2 u] - beta H(eta) u; in the time domain
        M x_n'' = sum_d kappa_d (x_{n+d} + x_{n-d} - 2 x_n) - beta x_n (intact bonds)."""
        return ((1, 1.0), (2, self.gamma)) if self.gamma else ((1, 1.0),)

    @property
    def substrate(self) -> float:
        """Stiffness of a substrate bond (the bond that breaks) over k: beta."""
        return self.beta

    def time_domain_model(self):
        """The simulator's model (``atlas.lattices.time_domain``): one row of unit masses with
        the springs ``stencil`` and substrate bonds beta; every load acts on that row."""
        from atlas.lattices.time_domain import single_row

        return single_row(self.stencil, self.substrate, self.label)

    def residual(self, w, v: float, eta) -> np.ndarray:
        """v^2 w'' - [stencil - beta H w] at eta for a profile callable w(eta, derivative)."""
        eta = np.asarray(eta, dtype=float)
        w0 = w(eta, 0)
        rhs = -self.beta * (eta > 0) * w0
        for d, kap in self.stencil:
            rhs = rhs + kap * (w(eta + d, 0) + w(eta - d, 0) - 2.0 * w0)
        return v * v * w(eta, 2) - rhs

    # ---- dispersion -----------------------------------------------------------------------
    def omega2(self, k) -> np.ndarray:
        k = np.asarray(k)
        out = 4.0 * np.sin(0.5 * k) ** 2
        return out + 4.0 * self.gamma * np.sin(k) ** 2 if self.gamma else out

    @cached_property
    def omega2_max(self) -> float:
        """max over k of omega^2: 4 (gamma <= 1/4, at k = pi), else 4 + 4 gamma + 1/(4 gamma)
        (at cos k = -1/(4 gamma))."""
        g_ = self.gamma
        return 4.0 if g_ <= 0.25 else 2.0 + 4.0 * g_ + 1.0 / (4.0 * g_)

    def h(self, k, v):
        """Broken-lattice dispersion function h = omega^2 - v^2 k^2 (factorised near roots)."""
        k = np.asarray(k, dtype=float)
        if not self.gamma:
            s = 2.0 * np.sin(0.5 * k)
        else:
            s = np.sqrt(self.omega2(k))
        return (s - v * k) * (s + v * k)

    def g(self, k, v):
        """Intact-lattice dispersion function g = beta + omega^2 - v^2 k^2."""
        k = np.asarray(k, dtype=float)
        s = np.sqrt(self.beta + self.omega2(k))
        return (s - v * k) * (s + v * k)

    def h_over_k2(self, k, v):
        """h/k^2, regular at k = 0 where it is c^2 - v^2."""
        k = np.asarray(k, dtype=float)
        c = np.sinc(k / (2.0 * np.pi))  # sin(k/2)/(k/2)
        if self.gamma:
            c = np.sqrt(c * c + 4.0 * self.gamma * np.sinc(k / np.pi) ** 2)
        return (c - v) * (c + v)

    def dh(self, k, v):
        """h'(k) = g'(k) = 2 sin k + 4 gamma sin 2k - 2 v^2 k (k real or complex)."""
        k = np.asarray(k)
        out = 2.0 * np.sin(k) - 2.0 * v * v * k
        return out + 4.0 * self.gamma * np.sin(2.0 * k) if self.gamma else out

    def d2h(self, k, v):
        """h''(k) = 2 cos k + 8 gamma cos 2k - 2 v^2."""
        k = np.asarray(k)
        out = 2.0 * np.cos(k) - 2.0 * v * v
        return out + 8.0 * self.gamma * np.cos(2.0 * k) if self.gamma else out

    def h_complex(self, z, v):
        """h at complex z (Newton for the complex roots)."""
        return 4.0 * np.sin(0.5 * z) ** 2 + 4.0 * self.gamma * np.sin(z) ** 2 - v * v * z * z

    def root_bound(self, v: float) -> float:
        """Every real root of h and g lies below sqrt(omega2_max + beta)/v (v^2 k^2 <= max g)."""
        return math.sqrt(self.omega2_max + self.beta) / v

    def group_velocity(self, k, intact: bool) -> np.ndarray:
        """c_g = d omega/dk = (omega^2)'/(2 omega) of the broken (h) or intact (g) lattice."""
        k = np.asarray(k, dtype=float)
        d_om2 = 2.0 * np.sin(k) + 4.0 * self.gamma * np.sin(2.0 * k)
        om2 = self.omega2(k) + (self.beta if intact else 0.0)
        return d_om2 / (2.0 * np.sqrt(om2))

    # ---- large-k asymptotics of ln L0 (the tail model) ------------------------------------
    def tail_coefficient(self, m: int, v: float) -> float:
        """Non-oscillating part of ln|h/k^2| - ln|g| at order k^-2m: <(s + beta)^m - s^m>/(m v^2m),
        s = omega^2 (<.> the mean over a period). The ln(1 + k^2) part is added by the caller.

        For Slepyan's chain the closed forms 1/v^2, 5/(2 v^4), 25/(3 v^6), 125/(4 v^8), written
        as the solver always wrote them.
        """
        if self.is_slepyan:
            return {1: 1.0 / v**2, 2: 2.5 / v**4, 3: 25.0 / (3.0 * v**6), 4: 125.0 / (4.0 * v**8)}[
                m
            ]
        return self._tail_means[m - 1] / v ** (2 * m)

    @cached_property
    def _tail_means(self) -> tuple:
        # s^j is a trigonometric polynomial of degree 2j <= 8 in k: the mean over 64 equispaced
        # points of a period is exact to rounding
        k = np.arange(64) * (2.0 * np.pi / 64)
        s = self.omega2(k)
        return tuple(float(np.mean((s + self.beta) ** m - s**m)) / m for m in range(1, 5))

    # ---- extrema and real roots (no sampling) ---------------------------------------------
    def critical_points(self, v: float, k_max: float) -> np.ndarray:
        """Positive roots of h' below k_max (extrema of h and g, which share h'), sorted.

        h'' = 2 cos k + 8 gamma cos 2k - 2 v^2 is a quadratic in x = cos k: its zeros (at most
        four per period) split (0, k_max) into pieces on which h' is monotone, so each piece
        brackets at most one root of h'.
        """
        if not self.gamma:
            from atlas.lattices.roots import critical_points

            return critical_points(v, k_max)
        g_ = self.gamma
        # 16 g x^2 + 2 x - (8 g + 2 v^2) = 0
        disc = 4.0 + 64.0 * g_ * (8.0 * g_ + 2.0 * v * v)
        xs = []
        if disc >= 0.0:
            for sgn in (1.0, -1.0):
                x = (-2.0 + sgn * math.sqrt(disc)) / (32.0 * g_)
                if -1.0 <= x <= 1.0:
                    xs.append(x)
        base = sorted({a for x in xs for a in (math.acos(x), 2.0 * math.pi - math.acos(x))})
        pts = [0.0]
        n = 0
        while 2.0 * math.pi * n < k_max:
            pts.extend(2.0 * math.pi * n + b for b in base)
            n += 1
        pts = np.array(sorted(p for p in pts if p < k_max) + [k_max])
        pts[0] = 1e-12
        vals = self.dh(pts, v)
        out = []
        for a, b, fa, fb in zip(pts[:-1], pts[1:], vals[:-1], vals[1:], strict=True):
            if fa * fb < 0.0:
                out.append(brentq(lambda k: float(self.dh(k, v)), a, b, xtol=1e-15, rtol=1e-15))
        return np.array(out)

    # ---- force against speed (docs/lattices.md "Force against speed") ----------------------
    def force_ratio(self, v, load: str, energy_ratio) -> np.ndarray:
        """Remote load over k u0 of load case ``load`` at speeds ``v`` with G/G0 = ``energy_ratio``.

        The detached chain in a uniform strain eps carries the tension c^2 eps (one nearest and
        two next-nearest bonds cross each section); the far field behind the tip has slope
        B/u0 = sqrt[beta (G/G0)/(c^2 - v^2)] (G = (c^2 - v^2) B^2/2, G0 = beta u0^2/2):

            far_field_tension:   F/(k u0) = c^2 B/u0   = c^2 sqrt[beta (G/G0)/(c^2 - v^2)]
            remote_point_force:  F/(k u0) = c (c + v) B/u0 = c sqrt[beta (G/G0)(c + v)/(c - v)]
                                 (the left-running wave of speed c takes the strain v B/c)
            incident_wave:       a/u0 = (c + v) B/(2 c u0) = point force / (2 c^2)
                                 (a step wave of strain a acts as a point force 2 c^2 a)
            paper_eq5:           sqrt(2) x the point-force relation (the paper's eq:fove0
                                 convention, a label only)

        Slepyan's chain (c = beta = 1) uses exactly the expressions atlas.steady.loads always used
        (bit for bit). ``v`` must already be validated for this lattice (0.02 c <= v < c).
        """
        vv = np.asarray(v, dtype=float)
        gg = np.asarray(energy_ratio, dtype=float)
        if self.is_slepyan:
            point = np.sqrt(gg * (1.0 + vv) / (1.0 - vv))
            far = np.sqrt(gg / (1.0 - vv * vv)) if load == "far_field_tension" else None
        else:
            c, bg = self.c, self.beta * gg
            point = c * np.sqrt(bg * (c + vv) / (c - vv))
            far = self.c2 * np.sqrt(bg / ((c - vv) * (c + vv)))
        if load == "far_field_tension":
            return far
        if load == "remote_point_force":
            return point
        if load == "incident_wave":
            return 0.5 * point if self.is_slepyan else point / (2.0 * self.c2)
        if load == "paper_eq5":
            return np.sqrt(2.0) * point
        raise ValueError(
            f"load must be one of ('far_field_tension', 'remote_point_force', 'incident_wave', "
            f"'paper_eq5'); got {load!r}"
        )


def chain(gamma: float = 0.0, beta: float = 1.0) -> Lattice:
    """The chain with next-nearest links gamma and substrate stiffness beta (validated)."""
    return Lattice("chain", gamma, beta)


#: Slepyan's chain, the paper's lattice and the default everywhere
CHAIN = Lattice()


def lattice_from_mapping(m) -> Lattice:
    """A Lattice from a configuration table {name = "chain", gamma = ..., beta = ...} or
    {name = "strip", rows = N (1..20), beta = ... (optional, default 1)}."""
    if not isinstance(m, dict):
        raise ValueError(f"lattice must be a table with name, gamma, beta; got {m!r}")
    name = m.get("name", "chain")
    if name not in LATTICE_NAMES:
        raise ValueError(f"lattice name must be one of {LATTICE_NAMES}; got {name!r}")
    if name == "strip":
        from atlas.lattices.strip import Strip

        unknown = set(m) - {"name", "rows", "beta"}
        if unknown:
            raise ValueError(
                f"lattice: unknown keys {sorted(unknown)} for the strip (valid: name, rows, beta)"
            )
        if "rows" not in m:
            raise ValueError("lattice: the strip needs rows (an integer, 1 <= rows <= 20)")
        return Strip(rows=m["rows"], beta=m.get("beta", 1.0))
    unknown = set(m) - {"name", "gamma", "beta"}
    if unknown:
        raise ValueError(f"lattice: unknown keys {sorted(unknown)} (valid: name, gamma, beta)")
    return Lattice(m.get("name", "chain"), m.get("gamma", 0.0), m.get("beta", 1.0))


# ---------------------------------------------------------------------------------------------
# the strip of N rows: its scalar kernel only (docs/lattices.md); the solver
# does not take it yet (its g - h is not a constant)
# ---------------------------------------------------------------------------------------------
def strip_polynomials(N: int, h) -> tuple[np.ndarray, np.ndarray]:
    """(P_N(h), P_{N-1}(h)) of the strip: P_0 = 1, P_1 = 1 + h, P_{m+1} = (2 + h) P_m - P_{m-1}.

    P_m = U_{N-m}/U_N, the amplitude of row N - m in units of the free top row's; in closed
    form P_m = cos((m + 1/2) phi)/cos(phi/2) with cos phi = 1 + h/2.
    """
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 1:
        raise ValueError(f"strip rows N must be an integer >= 1; got {N!r}")
    h = np.asarray(h)
    p_prev, p = np.ones_like(h, dtype=np.result_type(h, float)), 1.0 + h
    for _ in range(int(N) - 1):
        p_prev, p = p, (2.0 + h) * p - p_prev
    return p, p_prev


def strip_kernel(N: int, h, beta: float = 1.0):
    """L_N = H/(H + beta), H = (P_N - P_{N-1})/P_{N-1}: the strip's Wiener-Hopf kernel in terms of
    the chain's h = 4 sin^2(k/2) - v^2 k^2 (a ratio of polynomials of degree N in h; N = 1 is
    Slepyan's chain h/(h + beta)). H is the dynamic stiffness of the column of rows seen from
    row 1 with its bond to the symmetry line (stiffness beta) broken."""
    pN, pN1 = strip_polynomials(N, h)
    num = pN - pN1
    return num / (num + beta * pN1)

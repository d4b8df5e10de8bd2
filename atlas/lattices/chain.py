"""Slepyan's chain and the chain family chain(gamma, beta) (docs/lattices.md "The chain family").

Units k = M = 1, spacing 1, speeds in units of sqrt(k/M) = v_c:

    v^2 u''(eta) = u(eta+1) + u(eta-1) - 2u + gamma [u(eta+2) + u(eta-2) - 2u] - beta H(eta) u

gamma: next-nearest-neighbour springs relative to the nearest ones; beta: substrate springs
relative to k. With a wave exp(-i k eta) (lab frequency v k):

    omega^2(k) = 4 sin^2(k/2) + 4 gamma sin^2 k     (>= 0 for every k iff gamma >= -1/4)
    h(k) = omega^2 - v^2 k^2  (broken, eta < 0),    g(k) = h + beta  (intact, eta > 0)

so L = h/g: one numerator and one denominator branch, both ``ChainBranch``. Long-wave speed
c = sqrt(1 + 4 gamma) (steady states for 0 < v < c), L0(0) = (c^2 - v^2)/beta, G0 = beta/2.
chain(0, 1) is Slepyan's chain, the paper's lattice.
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from atlas.lattices import trig
from atlas.lattices.base import (
    LOW_SPEED_FRACTION,
    MIN_SPEED,
    TOP_SPEED_GAP,
    Branch,
    EquationSystem,
    Lattice,
    SpeedBand,
    Spring,
)

__all__ = [
    "CHAIN",
    "Chain",
    "ChainBranch",
    "chain",
    "dh",
    "g",
    "h",
    "h_over_k2",
    "TOP_DISTANCE",
    "real_roots",
]

#: distance from the real axis of the imaginary long-wave pair (chains with gamma < -1/16) at
#: the top supported speed (Chain._top_speed)
TOP_DISTANCE = 0.4

#: the grid forms of f (``ChainBranch.f_grid``) take libm's sine where |f| is below this
#: fraction of v^2 k^2 (its two terms cancel to 1 %)
NEAR_ROOT = 0.01


class ChainBranch(Branch):
    """Omega^2(k) = scale [4 sin^2(k/2) + 4 gamma sin^2 k] + shift: the branch of a chain with
    next-nearest links gamma, stiffness/mass ratio scale, and on-site stiffness shift (the
    substrate; the strip's column eigenvalues). Acoustic iff shift = 0. Its complex
    continuation is the same formula; the zeros of f'' come from a quadratic in cos k."""

    complex_ok = True

    def __init__(self, gamma: float = 0.0, shift: float = 0.0, scale: float = 1.0):
        self.gamma, self.shift, self.scale = float(gamma), float(shift), float(scale)
        self.acoustic = self.shift == 0.0
        g_ = self.gamma
        top = 4.0 if g_ <= 0.25 else 2.0 + 4.0 * g_ + 1.0 / (4.0 * g_)
        self.omega2_max = self.scale * top + self.shift

    def __repr__(self) -> str:
        return f"ChainBranch(gamma={self.gamma:g}, shift={self.shift:g}, scale={self.scale:g})"

    @property
    def derivative_key(self):
        return ("chain", self.gamma, self.scale)

    def omega2(self, k):
        k = np.asarray(k)
        out = 4.0 * np.sin(0.5 * k) ** 2
        if self.gamma:
            out = out + 4.0 * self.gamma * np.sin(k) ** 2
        if self.scale != 1.0:
            out = self.scale * out
        return out + self.shift if self.shift else out

    def domega2(self, k):
        k = np.asarray(k)
        out = 2.0 * np.sin(k)
        if self.gamma:
            out = out + 4.0 * self.gamma * np.sin(2.0 * k)
        return self.scale * out if self.scale != 1.0 else out

    def d2omega2(self, k):
        k = np.asarray(k)
        out = 2.0 * np.cos(k)
        if self.gamma:
            out = out + 8.0 * self.gamma * np.cos(2.0 * k)
        return self.scale * out if self.scale != 1.0 else out

    def omega2_over_k2(self, k):
        k = np.asarray(k, dtype=float)
        out = np.sinc(k / (2.0 * np.pi)) ** 2
        if self.gamma:
            out = out + 4.0 * self.gamma * np.sinc(k / np.pi) ** 2
        return self.scale * out if self.scale != 1.0 else out

    def f(self, k, v):
        """(Omega - v k)(Omega + v k); with gamma = 0 and no shift Omega = 2 sin(k/2) sqrt(scale)
        (signed: the product is the same and no square root is taken)."""
        k = np.asarray(k, dtype=float)
        if self.acoustic and not self.gamma:
            s = 2.0 * np.sin(0.5 * k)
            if self.scale != 1.0:
                s = math.sqrt(self.scale) * s
        else:
            s = np.sqrt(self.omega2(k))
        return (s - v * k) * (s + v * k)

    def f_grid(self, k, v):
        """``f`` with the grid passes' sine (atlas.lattices.trig: within 2 ulp of np.sin), and
        libm's where f is within NEAR_ROOT of cancelling (|f| < NEAR_ROOT v^2 k^2, next to a
        root): there an ulp of the sine is amplified by v^2 k^2/|f|, and those few points
        carry the round-off of ln S's integrals (ln S+(0), G/G0: 1e-13 at v = 0.02 otherwise)."""
        mode = 0 if self.acoustic and not self.gamma else 1
        return self._grid_form(k, v, mode, lambda x: self.f(x, v))

    def f_scalar(self, k: float, v: float) -> float:
        """``f`` at one point, in scalar arithmetic (the root search's brentq calls: ~10x less
        overhead than a 0-d array); the operations of ``f`` in their order, with libm's sin
        (NumPy's float64 sin on x86-64 Linux: the same doubles, tests/lattices)."""
        if self.acoustic and not self.gamma:
            s = 2.0 * math.sin(0.5 * k)
            if self.scale != 1.0:
                s = math.sqrt(self.scale) * s
        else:
            h = math.sin(0.5 * k)
            om2 = 4.0 * (h * h)
            if self.gamma:
                g = math.sin(k)
                om2 = om2 + 4.0 * self.gamma * (g * g)
            if self.scale != 1.0:
                om2 = self.scale * om2
            if self.shift:
                om2 = om2 + self.shift
            s = math.sqrt(om2)
        return (s - v * k) * (s + v * k)

    def f_complex_scalar(self, z: complex, v: float) -> complex:
        """``f_complex`` at one complex point (the Newton search for the imaginary pairs),
        with cmath's sine: within an ulp or so of NumPy's complex sine."""
        h = cmath.sin(0.5 * z)
        om2 = 4.0 * (h * h)
        if self.gamma:
            g = cmath.sin(z)
            om2 = om2 + 4.0 * self.gamma * (g * g)
        if self.scale != 1.0:
            om2 = self.scale * om2
        if self.shift:
            om2 = om2 + self.shift
        return om2 - v * v * z * z

    def df_complex_scalar(self, z: complex, v: float) -> complex:
        """``df`` at one complex point (as ``f_complex_scalar``)."""
        out = 2.0 * cmath.sin(z)
        if self.gamma:
            out = out + 4.0 * self.gamma * cmath.sin(2.0 * z)
        if self.scale != 1.0:
            out = self.scale * out
        return out - 2.0 * v * v * z

    def df_scalar(self, k: float, v: float) -> float:
        """``df`` at one point in scalar arithmetic (as ``f_scalar``)."""
        out = 2.0 * math.sin(k)
        if self.gamma:
            out = out + 4.0 * self.gamma * math.sin(2.0 * k)
        if self.scale != 1.0:
            out = self.scale * out
        return out - 2.0 * v * v * k

    def f_reduced(self, k, v):
        if not self.acoustic:
            return self.f(k, v)
        k = np.asarray(k, dtype=float)
        if not self.gamma:
            a = np.sinc(k / (2.0 * np.pi))  # sin(k/2)/(k/2)
            if self.scale != 1.0:
                a = math.sqrt(self.scale) * a
        else:
            a = np.sqrt(self.omega2_over_k2(k))
        return (a - v) * (a + v)

    def f_reduced_grid(self, k, v):
        """``f_reduced`` with the grid passes' sine (atlas.lattices.trig), libm's next to a root
        (|f/k^2| < NEAR_ROOT v^2, as ``f_grid``)."""
        if not self.acoustic:
            return self.f_grid(k, v)
        mode = 2 if not self.gamma else 3
        return self._grid_form(k, v, mode, lambda x: self.f_reduced(x, v))

    def _grid_form(self, k, v, mode: int, libm):
        """The grid form ``mode`` (atlas.lattices._trig_compiled.chain_f_grid: the operations
        of f / f_reduced with the compiled sine, one pass), libm's (``libm``) at the points
        next to a root and for a grid beyond TRIG_MAX."""
        k = np.asarray(k, dtype=float)
        flat = np.ascontiguousarray(k).ravel()
        out = np.empty(flat.shape)
        kern = trig.kernels()
        count, inside = kern.chain_f_grid(
            flat, v, self.gamma, self.scale, self.shift, mode, NEAR_ROOT, out
        )
        if not inside:
            return libm(k)
        if count:
            terms = v * v if mode >= 2 else (v * flat) ** 2
            near = np.flatnonzero(np.abs(out) < NEAR_ROOT * terms)
            out[near] = libm(flat[near])
        return out.reshape(k.shape)

    def curvature_zeros(self, v: float) -> np.ndarray:
        """Zeros in [0, 2 pi) of scale (2 cos k + 8 gamma cos 2k) - 2 v^2: with x = cos k,
        16 gamma x^2 + 2 x - (8 gamma + 2 v^2/scale) = 0."""
        g_, q = self.gamma, v * v / self.scale
        if g_:
            disc = 4.0 + 64.0 * g_ * (8.0 * g_ + 2.0 * q)
            xs = (
                [(-2.0 + s * math.sqrt(disc)) / (32.0 * g_) for s in (1.0, -1.0)]
                if disc >= 0
                else []
            )
        else:
            xs = [q]
        ks = [
            a for x in xs if -1.0 <= x <= 1.0 for a in (math.acos(x), 2.0 * math.pi - math.acos(x))
        ]
        return np.array(sorted(set(ks)))


@dataclass(frozen=True)
class Chain(Lattice):
    """chain(gamma, beta): next-nearest links gamma > -1/4, substrate stiffness beta > 0."""

    gamma: float = 0.0
    beta: float = 1.0

    name = "chain"
    parameter_text = {
        "gamma": "gamma must be finite and > -1/4 (stability: omega^2 >= 0 for every k)",
        "beta": "beta must be finite and > 0 (substrate stiffness / k)",
    }

    def __post_init__(self):
        for key in ("gamma", "beta"):
            val = getattr(self, key)
            if isinstance(val, bool) or not isinstance(val, (int, float, np.integer, np.floating)):
                raise ValueError(f"lattice {key} must be a real number; got {val!r}")
            object.__setattr__(self, key, float(val))
        if not (math.isfinite(self.gamma) and self.gamma > -0.25):
            raise ValueError(f"lattice {self.parameter_text['gamma']}; got {self.gamma}")
        if not (math.isfinite(self.beta) and self.beta > 0.0):
            raise ValueError(f"lattice {self.parameter_text['beta']}; got {self.beta}")

    # ---- kernel pieces ------------------------------------------------------------------------
    @cached_property
    def numerator(self) -> tuple[Branch, ...]:
        return (ChainBranch(self.gamma, 0.0),)

    @cached_property
    def denominator(self) -> tuple[Branch, ...]:
        return (ChainBranch(self.gamma, self.beta),)

    @property
    def characteristic_speeds(self) -> dict[str, float]:
        return {"c": math.sqrt(1.0 + 4.0 * self.gamma)}

    @cached_property
    def speed_bands(self) -> tuple[SpeedBand, ...]:
        c = self.c
        # the low-speed method (complex roots near the axis) is validated on Slepyan's chain
        # (tests/solver/test_low_speed.py); the family keeps the 0.02 c floor it was measured at
        low = MIN_SPEED if self._slepyan else LOW_SPEED_FRACTION * c
        return (
            SpeedBand(0.0, c, "subsonic", True, "0 < v < c", supported=(low, self._top_speed())),
            SpeedBand(
                c,
                math.inf,
                "supersonic",
                False,
                "no steady state at or above the long-wave speed c: L0(0) = (c^2 - v^2)/beta "
                "<= 0, the kernel's index is -1",
            ),
        )

    def _top_speed(self) -> float:
        """The top of the supported range below c.

        Near k = 0, Omega^2 - v^2 k^2 = (c^2 - v^2) k^2 - a k^4 with a = 1/12 + 4 gamma/3. For
        a >= 0 (gamma >= -1/16) the long-wave root is real, as in Slepyan's chain: the top is
        c (1 - TOP_SPEED_GAP). For a < 0 it is the imaginary pair k = +-i d,
        d^2 = (c^2 - v^2)/|a|, which reaches the real axis as v -> c and the solver's
        accuracy fails at d ~ 0.3 (|w(0) - 1| = 4.5e-6, 1.1e-6, 2.7e-7 for gamma = -0.07, -0.1,
        -0.2) while d = 0.4 gives <= 7e-9: the top is where d = TOP_DISTANCE,
        v^2 = c^2 - TOP_DISTANCE^2 |a| (chain(-0.1, 2): v/c = 0.9933)."""
        c = self.c
        a = 1.0 / 12.0 + 4.0 * self.gamma / 3.0
        if a >= 0.0:
            return c * (1.0 - TOP_SPEED_GAP)
        return math.sqrt(max(c * c - TOP_DISTANCE**2 * abs(a), 0.0))

    @property
    def bond_stiffness(self) -> float:
        return self.beta

    @cached_property
    def system(self) -> EquationSystem:
        springs = [Spring(0, 0, 1, 1.0)]
        if self.gamma:
            springs.append(Spring(0, 0, 2, self.gamma))
        return EquationSystem((1.0,), tuple(springs), (1.0,), self.beta)

    @property
    def _slepyan(self) -> bool:
        return self.gamma == 0.0 and self.beta == 1.0

    def grid_hints(self, v: float) -> dict[str, float]:
        """The family's measured rules (docs/notes/sweepfast.md; Slepyan's chain: none):

        - decay_factor 0.6 where the nearest complex root is >= 0.25 from the axis: the period
          rule 40 + decay_periods/d bounds the aliasing of ln S by e^{-decay/2}; measured on
          gamma in {-0.2..0.5}, beta in {0.25, 1, 4}: w on [-20, 40] moves by <= 2e-8;
        - xi_min_factor 0.5 at v >= 0.5: the halved Nyquist floor moves w by <= 2e-8 there;
        - nyquist_factor 2 with a stiff substrate (beta > 1) below 0.1 c: the default rule gave
          3.0e-6 (chain(0, 4)) and 8.7e-6 (chain(-0.2, 4)) at v/c = 0.02; doubled <= 1.8e-7.
        """
        if self._slepyan:
            return {}
        out = {"decay_factor": 0.6, "decay_min_distance": 0.25}
        if v >= 0.5:
            out["xi_min_factor"] = 0.5
        if self.beta > 1.0 and v < 0.1 * self.c:
            out["nyquist_factor"] = 2.0
        return out

    # ---- force against speed (docs/lattices.md "Force against speed") -------------------------
    def force_ratio(self, v, load: str, energy_ratio) -> np.ndarray:
        """Remote load over k u0 of ``load`` at speeds ``v`` with G/G0 = ``energy_ratio``.

        The detached chain in a uniform strain eps carries the tension c^2 eps (one nearest and
        two next-nearest bonds cross each section); the far field behind the tip has slope
        B/u0 = sqrt[beta (G/G0)/(c^2 - v^2)] (G = (c^2 - v^2) B^2/2, G0 = beta u0^2/2):

            far_field_tension:   F/(k u0) = c^2 B/u0
            remote_point_force:  F/(k u0) = c (c + v) B/u0 (a left-running wave of speed c
                                 takes the strain v B/c)
            incident_wave:       a/u0 = (c + v) B/(2 c u0) = point force/(2 c^2)
            paper_eq5:           sqrt(2) x the point-force relation (the paper's eq:fove0
                                 convention, a label only)

        ``v`` must already be valid for this lattice.
        """
        vv = np.asarray(v, dtype=float)
        gg = np.asarray(energy_ratio, dtype=float)
        c = self.c
        c2 = 1.0 + 4.0 * self.gamma
        bg = self.beta * gg
        if load == "far_field_tension":
            return c2 * np.sqrt(bg / ((c - vv) * (c + vv)))
        point = c * np.sqrt(bg * (c + vv) / (c - vv))
        if load == "remote_point_force":
            return point
        if load == "incident_wave":
            return point / (2.0 * c2)
        if load == "paper_eq5":
            return np.sqrt(2.0) * point
        raise ValueError(f"load must be one of {self.load_cases}; got {load!r}")

    # ---- for the simulator's chain model (atlas.simulation) -----------------------------------
    @property
    def c2(self) -> float:
        return 1.0 + 4.0 * self.gamma

    @property
    def stencil(self) -> tuple[tuple[int, float], ...]:
        """(offset, spring stiffness / k) of the links of one mass."""
        return ((1, 1.0), (2, self.gamma)) if self.gamma else ((1, 1.0),)

    @property
    def substrate(self) -> float:
        """Stiffness of a substrate bond (the bond that breaks) over k: beta."""
        return self.beta

    def omega2(self, k) -> np.ndarray:
        return self.numerator[0].omega2(k)

    def h(self, k, v):
        """Broken-chain dispersion function h = omega^2 - v^2 k^2."""
        return self.numerator[0].f(k, v)

    def g(self, k, v):
        """Intact-chain dispersion function g = h + beta."""
        return self.denominator[0].f(k, v)

    def residual(self, w, v: float, eta) -> np.ndarray:
        """v^2 w'' - [stencil - beta H w] at eta for a profile callable w(eta, derivative)."""
        return self.system.residuals([w], v, eta)[0]


def chain(gamma: float = 0.0, beta: float = 1.0) -> Chain:
    """The chain with next-nearest links gamma and substrate stiffness beta (validated)."""
    return Chain(gamma, beta)


#: Slepyan's chain, the paper's lattice and the default everywhere
CHAIN = Chain()


# ---- Slepyan's chain's dispersion functions (the paper's h, g; v in units of v_c) -------------
def h(k, v):
    """Broken-chain dispersion function h = 4 sin^2(k/2) - v^2 k^2 (dimensionless)."""
    return CHAIN.numerator[0].f(k, v)


def h_over_k2(k, v):
    """h(k)/k^2 = sinc^2(k/2) - v^2, regular at k = 0 where it equals 1 - v^2."""
    return CHAIN.numerator[0].f_reduced(k, v)


def g(k, v):
    """Intact-chain dispersion function g = 1 + 4 sin^2(k/2) - v^2 k^2 (dimensionless)."""
    return CHAIN.denominator[0].f(k, v)


def dh(k, v):
    """Common derivative h'(k) = g'(k) = 2 sin k - 2 v^2 k."""
    return CHAIN.numerator[0].df(np.asarray(k, dtype=float), v)


def real_roots(v: float, lattice: Lattice | None = None):
    """All positive real roots of ``lattice``'s factors at v (default Slepyan's chain), with
    their causality sides (``atlas.lattices.roots.LatticeRoots``); v is checked against the
    lattice's supported range (units of v_c)."""
    lattice = CHAIN if lattice is None else lattice
    return lattice.real_roots(lattice.check_speed(v))

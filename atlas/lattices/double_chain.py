"""The dissimilar double chain as a lattice (derivation in docs/lattices.md "The dissimilar
double chain").

Two chains j = 1, 2 of masses m_j and springs k_j, joined mass to mass by breakable bonds of
stiffness kappa (Berinskii and Slepyan, JMPS 2017; Gorbushin and Mishuris, Phil. Trans. A
2019). Chain 1 sets the units (k1 = m1 = 1, spacing 1, v_c = c1 = 1):

    m_j v^2 u_j'' = k_j [u_j(eta+1) + u_j(eta-1) - 2 u_j] -+ kappa w H(eta),   w = u_1 - u_2

(- for chain 1). w is the bond elongation every criterion reads, w(0) = w0 = 1, G0 =
kappa w0^2/2. With s = 4 sin^2(k/2), the detached chains' factors N_j = c_j^2 s - v^2 k^2
(c_j^2 = k_j/m_j) and the intact pair's D_b = Omega_b^2(k) - v^2 k^2 (Omega_a^2 <= Omega_o^2
the acoustic and optical eigenvalues of M^-1 K, K = [[s + kappa, -kappa], [-kappa, k2 s +
kappa]]), the kernel is

    L = N_1 N_2 / (D_a D_o),    L0(0) = (c1^2 - v^2)(c2^2 - v^2) / [kappa mu (c+^2 - v^2)],

mu = 1/m1 + 1/m2, c+^2 = (1 + k2)/(1 + m2) (the intact pair's long-wave speed, a weighted mean
of c1^2 and c2^2). The index of L0 is -[v > c1] - [v > c2] + [v > c+], so steady states exist
for v < min(c1, c2) (subsonic) and c+ < v < max(c1, c2) (supersonic), and none in the
intersonic band (min(c1, c2), c+) nor above max(c1, c2) (index -1, L0(0) < 0).

Identical chains (k2 = m2 = 1): Omega_a^2 = s exactly, N_2/D_a = 1 is cancelled and the kernel
is chain(0, 2 kappa)'s, with u1 = -u2 = w/2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from atlas.lattices.base import (
    LOW_SPEED_FRACTION,
    TOP_SPEED_GAP,
    Branch,
    EquationSystem,
    Lattice,
    SpeedBand,
    Spring,
)
from atlas.lattices.chain import Chain, ChainBranch

__all__ = ["EDGE_ROOT_DISTANCE", "DoubleChain", "PairBranch", "double_chain"]

#: lowest supported distance y of the acoustic pair factor's imaginary roots +-iy from the real
#: axis just above c+ (y^2 = (v^2 - c+^2)/delta, Omega_a^2 = c+^2 k^2 - delta k^4 + ...): the
#: solver factors out only the non-acoustic factors' imaginary roots, so S varies on the scale y.
#: Measured on six parameter sets (k2 in 0.1..4, kappa in 0.2..4): at y = 0.3 the numerical G/G0
#: is within 3.5e-10 of the closed form and the profile's error estimate <= 1.2e-8; at y = 0.22,
#: 2e-7 and 2e-6 (the contract: G/G0 within 1e-9, w within 1e-6)
EDGE_ROOT_DISTANCE = 0.3


class PairBranch(Branch):
    """A branch of the intact pair: Omega^2 = F(s), s = 4 sin^2(k/2), an eigenvalue of

        A(s) = [[s + kappa, -kappa], [-kappa/m2, (k2 s + kappa)/m2]]   (k1 = m1 = 1).

    With a = A11 - A22 = alpha s + a0 and q = sqrt(a^2/4 + kappa^2/m2): Omega_o^2 = tr/2 + q,
    Omega_a^2 = det A/Omega_o^2 (no cancellation; det A = c2^2 s^2 + kappa rho s, rho =
    (1 + k2)/m2, so Omega_a^2/k^2 is regular at 0 with value c+^2). F' = tr'/2 +- a alpha/(4q),
    F'' = +- alpha^2 kappa^2/(4 m2 q^3) (+ optical, - acoustic); dOmega^2/dk = F' s',
    d^2 Omega^2/dk^2 = F'' s'^2 + F' s'' with s' = 2 sin k, s'' = 2 cos k. Both branches increase
    with s (F' >= min(1, c2^2) > 0), so their maximum is at s = 4.
    """

    def __init__(self, k2: float, m2: float, kappa: float, optical: bool):
        self.k2, self.m2, self.kappa, self.optical = k2, m2, kappa, optical
        self.acoustic = not optical
        # the continuation: q = sqrt(a^2/4 + kappa^2/m2) is analytic off its branch points
        # a = +-2i kappa/sqrt(m2), which lie away from the real axis (the principal root is
        # continuous there since a^2/4 + kappa^2/m2 stays near the positive reals)
        self.complex_ok = True
        self._alpha = 1.0 - k2 / m2  # d(A11 - A22)/ds
        self._a0 = kappa * (1.0 - 1.0 / m2)
        self._tr1 = 1.0 + k2 / m2  # d tr/ds
        self._tr0 = kappa * (1.0 + 1.0 / m2)
        self._g2 = kappa * kappa / m2  # A12 A21
        self.omega2_max = float(self._F(np.array(4.0))[0])

    def __repr__(self) -> str:
        kind = "optical" if self.optical else "acoustic"
        return f"PairBranch({kind}, k2={self.k2:g}, m2={self.m2:g}, kappa={self.kappa:g})"

    def _q(self, s):
        a = self._alpha * s + self._a0
        return a, np.sqrt(0.25 * a * a + self._g2)

    def _F(self, s):
        s = np.asarray(s)
        a, q = self._q(s)
        opt = 0.5 * (self._tr1 * s + self._tr0) + q
        if self.optical:
            return np.atleast_1d(opt)
        return np.atleast_1d(
            s * (self.k2 / self.m2 * s + self.kappa * (1.0 + self.k2) / self.m2) / opt
        )

    def _dF(self, s):
        a, q = self._q(s)
        sign = 1.0 if self.optical else -1.0
        d1 = 0.5 * self._tr1 + sign * a * self._alpha / (4.0 * q)
        d2 = sign * self._alpha**2 * self._g2 / (4.0 * q**3)
        return d1, d2

    def omega2(self, k):
        k = _as_k(k)
        return self._F(4.0 * np.sin(0.5 * k) ** 2).reshape(k.shape)

    def domega2(self, k):
        k = _as_k(k)
        d1, _ = self._dF(4.0 * np.sin(0.5 * k) ** 2)
        return d1 * 2.0 * np.sin(k)

    def d2omega2(self, k):
        k = _as_k(k)
        d1, d2 = self._dF(4.0 * np.sin(0.5 * k) ** 2)
        sp = 2.0 * np.sin(k)
        return d2 * sp * sp + d1 * 2.0 * np.cos(k)

    def omega2_over_k2(self, k):
        if self.optical:
            raise NotImplementedError("the optical branch is not acoustic")
        k = np.asarray(k, dtype=float)
        s = 4.0 * np.sin(0.5 * k) ** 2
        a, q = self._q(s)
        opt = 0.5 * (self._tr1 * s + self._tr0) + q
        s_over_k2 = np.sinc(k / (2.0 * np.pi)) ** 2
        return s_over_k2 * (self.k2 / self.m2 * s + self.kappa * (1.0 + self.k2) / self.m2) / opt


def _as_k(k):
    """k as a float array, or complex where it is complex (the analytic continuation)."""
    k = np.asarray(k)
    return k if np.iscomplexobj(k) else k.astype(float)


def _real_positive(name: str, val) -> float:
    if isinstance(val, bool) or not isinstance(val, (int, float, np.integer, np.floating)):
        raise ValueError(f"double_chain {name} must be a real number; got {val!r}")
    x = float(val)
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(f"double_chain {DoubleChain.parameter_text[name]}; got {x}")
    return x


@dataclass(frozen=True)
class DoubleChain(Lattice):
    """double_chain(k2, m2, kappa): chain 2's stiffness k2 and mass m2 over chain 1's, bond
    stiffness kappa between the chains (every one finite and > 0)."""

    k2: float = 1.0
    m2: float = 1.0
    kappa: float = 1.0

    name = "double_chain"
    components = ("u1", "u2")
    load_components = ("chain1", "chain2")
    parameter_text = {
        "k2": "k2 must be finite and > 0 (chain 2's spring stiffness / chain 1's)",
        "m2": "m2 must be finite and > 0 (chain 2's mass / chain 1's)",
        "kappa": "kappa must be finite and > 0 (stiffness of the bonds between the chains / k1)",
    }

    def __post_init__(self):
        for key in ("k2", "m2", "kappa"):
            object.__setattr__(self, key, _real_positive(key, getattr(self, key)))

    # ---- speeds ---------------------------------------------------------------------------------
    @property
    def identical(self) -> bool:
        """Identical chains: N_2 = D_a exactly, the kernel is chain(0, 2 kappa)'s."""
        return self.k2 == 1.0 and self.m2 == 1.0

    @property
    def c2(self) -> float:
        return math.sqrt(self.k2 / self.m2)

    @property
    def c_plus(self) -> float:
        """The intact pair's long-wave speed sqrt((k1 + k2)/(m1 + m2))."""
        return math.sqrt((1.0 + self.k2) / (1.0 + self.m2))

    @property
    def characteristic_speeds(self) -> dict[str, float]:
        return {"c1": 1.0, "c2": self.c2, "c_plus": self.c_plus}

    @cached_property
    def acoustic_dispersion(self) -> float:
        """delta in Omega_a^2 = c+^2 k^2 - delta k^4 + O(k^6) (evaluated at k = 1e-2: relative
        error ~1e-4, enough for the band's supported start)."""
        k = 1e-2
        return (self.c_plus**2 - float(self.denominator[0].omega2_over_k2(np.array(k)))) / k**2

    @property
    def supersonic_start(self) -> float:
        """Lowest supported supersonic speed: sqrt(c+^2 + delta y^2), y = EDGE_ROOT_DISTANCE."""
        d = max(self.acoustic_dispersion, 0.0)
        return math.sqrt(self.c_plus**2 + d * EDGE_ROOT_DISTANCE**2)

    @cached_property
    def speed_bands(self) -> tuple[SpeedBand, ...]:
        c1, c2, cp = 1.0, self.c2, self.c_plus
        lo, hi = min(c1, c2), max(c1, c2)
        slow = "c1" if c1 <= c2 else "c2"
        fast = "c2" if c1 <= c2 else "c1"
        sub = SpeedBand(
            0.0,
            lo,
            "subsonic",
            True,
            f"0 < v < min(c1, c2) = {lo:.6g}",
            # the slower chain's long-wave root k ~ sqrt(c_lo^2 - v^2) crowds k = 0 (as in the
            # chain): the protocol's gap below an acoustic edge
            supported=(LOW_SPEED_FRACTION * lo, lo * (1.0 - TOP_SPEED_GAP)),
        )
        above = SpeedBand(
            hi,
            math.inf,
            "above the chain speeds",
            False,
            f"no steady state at or above the larger chain speed {fast} = {hi:.6g}: every acoustic "
            "factor is negative at k -> 0+, L0(0) < 0, the kernel's index is -1",
        )
        if lo == hi:  # c1 = c2 = c+: no intersonic band, no supersonic range
            return (sub, above)
        return (
            sub,
            SpeedBand(
                lo,
                cp,
                "intersonic",
                False,
                f"no steady state between the slower chain speed {slow} = {lo:.6g} and the "
                f"intact pair's speed c+ = {cp:.6g}: the slower chain's factor is negative at "
                "k -> 0+, L0(0) < 0, the kernel's index is -1",
            ),
            SpeedBand(
                cp,
                hi,
                "supersonic",
                True,
                f"c+ = {cp:.6g} < v < {fast} = {hi:.6g}: supersonic for the slower chain and the "
                f"intact pair; supported from {self.supersonic_start:.10g}, where the acoustic "
                f"pair factor's imaginary roots are {EDGE_ROOT_DISTANCE} from the real axis "
                "(closer, the solver's accuracy contract fails)",
                supported=(self.supersonic_start, hi * (1.0 - TOP_SPEED_GAP)),
            ),
            above,
        )

    # ---- the kernel ---------------------------------------------------------------------------
    @cached_property
    def numerator(self) -> tuple[Branch, ...]:
        if self.identical:
            return (ChainBranch(),)
        return (ChainBranch(), ChainBranch(0.0, 0.0, self.k2 / self.m2))

    @cached_property
    def denominator(self) -> tuple[Branch, ...]:
        if self.identical:
            return (ChainBranch(0.0, 2.0 * self.kappa),)
        return (
            PairBranch(self.k2, self.m2, self.kappa, optical=False),
            PairBranch(self.k2, self.m2, self.kappa, optical=True),
        )

    @property
    def bond_stiffness(self) -> float:
        return self.kappa

    @cached_property
    def system(self) -> EquationSystem:
        springs = (Spring(0, 0, 1, 1.0), Spring(1, 1, 1, self.k2))
        return EquationSystem((1.0, self.m2), springs, (1.0, -1.0), self.kappa)

    def component_numerator(self, a: int, k, v: float):
        """U_1 = -kappa W+/h_1, U_2 = +kappa W+/h_2 (h_j = m_j N_j): over the numerator
        N_1 N_2, P_1 = -kappa N_2, P_2 = kappa N_1/m2 (identical chains: -kappa, +kappa)."""
        k = np.asarray(k)
        if self.identical:
            return np.asarray(-self.kappa if a == 0 else self.kappa)
        other = self.numerator[1 - a]
        fk = other.f_complex(k, v) if np.iscomplexobj(k) else other.f(k, v)
        return -self.kappa * fk if a == 0 else self.kappa * fk / self.m2

    def component_far_field(self, a: int, v: float) -> float:
        """lim k^2 U_a/W+ = -+kappa/(m_a (c_a^2 - v^2)): chain a behaves like a string of tension
        k_a - m_a v^2 under the bond forces (the double pole is assigned behind: no strain
        ahead)."""
        m, c = (1.0, 1.0) if a == 0 else (self.m2, self.c2)
        sign = -1.0 if a == 0 else 1.0
        return sign * self.kappa / (m * (c - v) * (c + v))

    def tail_means(self) -> tuple[float, ...]:
        """<tr A^m - (1 + c2^2 m) s^m ...>: the sum over the factors of e_f Omega_f^(2m) is
        tr(N-part) - tr A^m, a polynomial in s of degree m (the branches alone are not): the
        64-point mean is exact."""
        k = np.arange(64) * (2.0 * np.pi / 64)
        s = 4.0 * np.sin(0.5 * k) ** 2
        c22 = self.k2 / self.m2
        A11, A22 = s + self.kappa, (self.k2 * s + self.kappa) / self.m2
        tr, det = A11 + A22, A11 * A22 - self.kappa**2 / self.m2
        # power sums of the eigenvalues by Newton's identities: p_m = tr p_{m-1} - det p_{m-2}
        p = [np.full_like(s, 2.0), tr]
        for _ in range(3):
            p.append(tr * p[-1] - det * p[-2])
        return tuple(float(np.mean(s**m + (c22 * s) ** m - p[m])) for m in range(1, 5))

    def grid_hints(self, v: float) -> dict[str, float]:
        """Identical chains: chain(0, 2 kappa)'s measured rules (the same kernel, the same grid,
        so the same numbers); otherwise the solver's defaults (measured against the independent
        four-branch reference solver: w within 2e-9)."""
        if self.identical:
            return Chain(0.0, 2.0 * self.kappa).grid_hints(v)
        return {}

    # ---- far fields and loads -----------------------------------------------------------------
    def L0_plus_at_zero(self, v, energy_ratio) -> np.ndarray:
        """L0+(0) = sqrt(L0(0) G/G0), L0(0) in closed form (positive in the steady bands)."""
        v = np.asarray(v, dtype=float)
        mu = 1.0 + 1.0 / self.m2
        c2, cp = self.c2, self.c_plus
        L00 = (1.0 - v) * (1.0 + v) * (c2 - v) * (c2 + v) / (self.kappa * mu * (cp - v) * (cp + v))
        return np.sqrt(L00 * np.asarray(energy_ratio, dtype=float))

    def far_field_slopes(self, v, energy_ratio) -> np.ndarray:
        """B_j with u_j ~ C_j - B_j eta behind (units of w0): B_1 = kappa L0+(0)/(m1 (c1^2 -
        v^2)), B_2 = -kappa L0+(0)/(m2 (c2^2 - v^2)); last axis over the chains. B_2 changes sign
        at c2: in the supersonic range chain 2 is dragged along with chain 1."""
        v = np.asarray(v, dtype=float)
        lp = self.L0_plus_at_zero(v, energy_ratio)
        b1 = self.kappa * lp / ((1.0 - v) * (1.0 + v))
        b2 = -self.kappa * lp / (self.m2 * (self.c2 - v) * (self.c2 + v))
        return np.stack([b1, b2], axis=-1)

    def force_ratio(self, v, load: str, energy_ratio):
        """The two chains' remote loads over k1 w0 (last axis: chain1, chain2) for a steady crack
        at ``v`` with G/G0 = ``energy_ratio`` (docs/lattices.md "The double chain's loads"),
        from the far-field slopes B_j:

            far_field_tension:  T_j = k_j B_j
            remote_point_force: F_j = k_j B_j (c_j + v)/c_j  (a wave of speed c_j runs away
                                behind the load with strain v B_j/c_j)
            incident_wave:      a_j/w0 = (c_j + v) B_j/(2 c_j)   (a step strain wave, the end
                                force 2 k_j a_j = F_j)
            paper_eq5:          sqrt(2) x the point forces (the paper's convention, a label)

        The loads differ and depend on v: F2/F1 = -c2 (c1 - v)/(c1 (c2 - v)). They are the
        balanced loads of the state with no strain ahead. In the supersonic range chain 2's
        load never reaches the tip (its waves are slower than v): only chain 1's load sets the
        speed, chain 2's value describes the state whose far field reaches the load.
        """
        vv = np.asarray(v, dtype=float)
        B = self.far_field_slopes(vv, energy_ratio)
        k = np.array([1.0, self.k2])
        c = np.array([1.0, self.c2])
        vx = vv[..., None]
        if load == "far_field_tension":
            return k * B
        point = k * B * (c + vx) / c
        if load == "remote_point_force":
            return point
        if load == "incident_wave":
            return (c + vx) * B / (2.0 * c)
        if load == "paper_eq5":
            return np.sqrt(2.0) * point
        raise ValueError(f"load must be one of {self.load_cases} for {self.label}; got {load!r}")


def double_chain(k2: float = 1.0, m2: float = 1.0, kappa: float = 1.0) -> DoubleChain:
    """The dissimilar double chain: chain 2's stiffness k2 and mass m2 over chain 1's, bonds of
    stiffness kappa between the chains (validated)."""
    return DoubleChain(k2, m2, kappa)

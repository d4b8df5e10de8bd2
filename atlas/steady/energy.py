"""Energy release ratio G/G0 and the energy carried away by the radiated waves.

G0 = bond_stiffness w0^2/2 is the energy of the breaking bond (k u0^2/2 for Slepyan's chain); G
the energy release rate. Units: k = M = 1, spacing 1, v_c = 1; fluxes are per unit crack
advance, in units of k w0^2. Every function takes the lattice (default Slepyan's chain).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from atlas.lattices.base import Lattice
from atlas.lattices.chain import CHAIN
from atlas.solver.wiener_hopf import as_lattice, steady_state

__all__ = [
    "energy_ratio",
    "energy_ratio_numeric",
    "RadiatedWaves",
    "radiated_waves",
    "negative_kernel_intervals",
    "lattice_speeds",
]


def lattice_speeds(v, lattice: Lattice = CHAIN) -> np.ndarray:
    """Validated speeds for ``lattice``: a float array (0-d or 1-D), each in a band where a
    steady state exists and inside the lattice's supported range (units of v_c)."""
    return as_lattice(lattice).check_speeds(v)


def as_lattice_speeds(v, lattice=None) -> np.ndarray:
    """``lattice_speeds`` with None standing for Slepyan's chain."""
    return lattice_speeds(v, CHAIN if lattice is None else lattice)


def negative_kernel_intervals(v: float, lattice: Lattice = CHAIN) -> np.ndarray:
    """Intervals (a, b) of xi > 0 where Arg L = pi (an odd number of negative factors, net
    numerator), i.e. where Slepyan's chain has h < 0 < g; shape (n, 2). Their (b/a)^2 multiply
    to G/G0 when every such interval has Arg L = pi (the chain family)."""
    lattice = as_lattice(lattice)
    v = lattice.check_speed(v)
    r = lattice.real_roots(v)
    ks = np.sort(r.r)
    pts = np.concatenate([[0.0], ks, [ks[-1] + 1.0]]) if ks.size else np.array([0.0, 1.0])
    mid = 0.5 * (pts[1:] + pts[:-1])
    arg = np.zeros(mid.shape)
    for b, e in lattice.factors:
        arg += e * (b.f(mid, v) < 0.0)
    neg = arg > 0
    return np.stack([pts[:-1][neg], pts[1:][neg]], axis=1)


def energy_ratio(v, lattice: Lattice = CHAIN) -> np.ndarray:
    """Energy release ratio G/G0 (dimensionless) by the closed form over the real roots.

    Notes
    -----
    G/G0 = L0+(0)/L0-(0) = exp[(2/pi) int_0^inf Arg L(xi)/xi dxi], and with the causal rule
    Arg L = pi (#negative numerator factors - #negative denominator factors), so

        ln(G/G0) = 2 sum over the positive real roots r of e sign(f'(r)) ln r

    (physics.md; Slepyan 1984; ``Lattice.energy_ratio``). For Slepyan's chain this is the
    product over the intervals where h < 0 < g of (b/a)^2; it tends to (3 + sqrt 5)/2 as
    v -> 0 and to infinity as v -> 1.

    Examples
    --------
    >>> round(float(energy_ratio(0.3)), 6)
    1.155079
    """
    vv = lattice_speeds(v, lattice)
    out = np.array([lattice.energy_ratio(float(x)) for x in np.atleast_1d(vv)])
    return out.reshape(vv.shape)


def energy_ratio_numeric(v, lattice: Lattice = CHAIN) -> np.ndarray:
    """G/G0 by an independent route: the numerical factorisation at k = 0.

    G/G0 = L0+(0)/L0-(0) = L0+(0)^2/L0(0), L0+(0) from the FFT split of ln S (the far field's
    slope B/w0 = L0+(0)/L0(0); for Slepyan's chain G/G0 = B^2 (1 - v^2)). Agrees with
    `energy_ratio` to ~1e-10 relative (tests).
    """
    vv = lattice_speeds(v, lattice)
    out = np.array(
        [steady_state(float(x), lattice=lattice).energy_ratio_numeric for x in np.atleast_1d(vv)]
    )
    return out.reshape(vv.shape)


@dataclass(frozen=True)
class RadiatedWaves:
    """Non-decaying waves of the steady state at one speed (w0 = 1).

    Each wave is A cos(k eta + phase) on its side of the tip, in the bond elongation w.

    wavenumber : k > 0 (1/spacing); amplitude : A (units of w0); side : "behind" (eta < 0) or
    "ahead" (eta > 0); group_velocity : c_g of its branch (units of v_c); flux : energy left
    per unit crack advance, (1/2) (v k)^2 sum_a m_a A_a^2 |c_g - v|/v over the lattice's
    components a (amplitudes A_a), in units of k w0^2.
    """

    v: float
    wavenumber: np.ndarray
    amplitude: np.ndarray
    phase: np.ndarray
    side: np.ndarray
    group_velocity: np.ndarray
    flux: np.ndarray

    @property
    def total_flux(self) -> float:
        return float(np.sum(self.flux))


def _mode_weights(s, lattice: Lattice) -> np.ndarray:
    """sum_a m_a |R_a/R_w|^2 for each wave of s (same order as s.waves): a component's residue
    at a pole of w is R_w P_a(p)/P_w(p) (behind: the same W+(p) and L'(p); ahead: the same
    Res W+, M_a/M_w = P_a/P_w), so the mode's energy over its w share needs no second solve."""
    ks = np.array([float(p.p) for p in s.waves])
    if ks.size == 0:
        return np.zeros(0)
    pw = lattice.w_numerator(ks, s.v)
    out = np.zeros(ks.size)
    for a, m in enumerate(lattice.system.masses):
        out += m * np.abs(lattice.component_numerator(a, ks, s.v) / pw) ** 2
    return out


def _waves_one(v: float, lattice: Lattice = CHAIN) -> RadiatedWaves:
    s = steady_state(v, lattice=lattice)
    r = s.roots
    ks, amps, phases, sides, cgs = [], [], [], [], []
    for pole in s.waves:
        k = pole.p
        # the pair +-k gives 2 Re(+- i R e^{-ik eta}): amplitude 2|R|
        c = (1j if pole.side > 0 else -1j) * pole.residue
        ks.append(k)
        amps.append(2.0 * abs(c))
        phases.append(-np.angle(c))  # A cos(k eta - arg c) ... written as cos(k eta + phase)
        sides.append("behind" if pole.side > 0 else "ahead")
        # the branch through this root: numerator factors behind, denominator ahead
        e = 1 if pole.side > 0 else -1
        j = r.factor[np.argmin(np.abs(r.r - k) + 1e9 * (r.e != e))]
        cgs.append(float(lattice.factors[j][0].group_velocity(k)))
    ks, amps, cgs = np.array(ks), np.array(amps), np.array(cgs)
    weight = amps**2 * _mode_weights(s, lattice)  # sum_a m_a A_a^2
    flux = 0.5 * (v * ks) ** 2 * weight * np.abs(cgs - v) / v if ks.size else np.zeros(0)
    return RadiatedWaves(v, ks, amps, np.array(phases), np.array(sides, dtype=object), cgs, flux)


def radiated_waves(v, lattice: Lattice = CHAIN):
    """Radiated waves at speed v (a RadiatedWaves), or a list of them for an array of speeds.

    Energy balance (tested): G/G0 = 1 + total_flux/G0 (G0 = bond_stiffness/2; Slepyan's chain:
    G/G0 = 1 + 2 total_flux).
    """
    vv = lattice_speeds(v, lattice)
    if vv.ndim == 0:
        return _waves_one(float(vv), lattice)
    return [_waves_one(float(x), lattice) for x in vv]

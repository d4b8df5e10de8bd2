"""Force against speed: how the remote load is applied decides the relation.

G/G0 and the profile shape do not depend on the load; the force does (physics.md). With B the
far-field slope behind the tip, B/u0 = sqrt[(G/G0)/(1 - v^2)] (from G = k B^2 (1 - v^2)/2 and G0 = k
u0^2/2). Every lattice carries its own relation, ``Lattice.force_ratio`` (atlas.lattices).
Units: F/(k u0), dimensionless; for `incident_wave` the "force" is the tension k a carried by the
incident step wave of strain a, so the ratio is a/u0.
"""

from __future__ import annotations

import numpy as np

from atlas.lattices.base import LOAD_CASES
from atlas.lattices.chain import CHAIN
from atlas.solver.wiener_hopf import as_lattice
from atlas.steady.energy import energy_ratio

__all__ = ["LOAD_CASES", "DEFAULT_LOAD", "force_ratio", "LOAD_DESCRIPTIONS"]

DEFAULT_LOAD = "remote_point_force"
LOAD_DESCRIPTIONS = {
    "far_field_tension": "tension F at a free end of the detached chain, reflections settled: "
    "F/(k u0) = sqrt[(G/G0)/(1-v^2)]",
    "remote_point_force": "point force F on an infinite detached chain far behind the tip "
    "(half of the input runs away behind the load point): F/(k u0) = sqrt[(G/G0)(1+v)/(1-v)]",
    "incident_wave": "step wave of strain a arriving from far behind through a non-reflecting "
    "boundary; force k a: a/u0 = (1/2) sqrt[(G/G0)(1+v)/(1-v)]",
    "paper_eq5": "the paper's eq:fove0, Phi = sqrt[2 (G/G0)(1+v)/(1-v)]: sqrt(2) times the "
    "point-force relation; kept only as a labelled convention to reproduce the paper's figures",
}


def force_ratio(v, load: str = DEFAULT_LOAD, lattice=None) -> np.ndarray:
    """Remote load over k u0 needed for a steady crack at speed v (dimensionless).

    Parameters
    ----------
    v : speed(s) (units of v_c) in the lattice's supported range (Slepyan's chain:
        MIN_SPEED <= v < 1).
    load : one of LOAD_CASES (default "remote_point_force", the paper's setting).
    lattice : atlas.lattices.base.Lattice, optional (None: Slepyan's chain). The relation is the
        lattice's own (``Lattice.force_ratio``, docs/lattices.md "Force against speed"); a lattice
        with several load components returns a last axis over them.

    Notes
    -----
    Slepyan's chain (c = 1, G0 = k u0^2/2):

    far_field_tension:   F/(k u0) = B/u0            = sqrt[(G/G0)/(1 - v^2)]
    remote_point_force:  F/(k u0) = (1 + v) B/u0    = sqrt[(G/G0)(1 + v)/(1 - v)]
    incident_wave:       a/u0     = (1 + v) B/(2u0) = (1/2) sqrt[(G/G0)(1 + v)/(1 - v)]
    paper_eq5:           Phi      = sqrt[2 (G/G0)(1 + v)/(1 - v)]            (paper eq:fove0)

    chain(gamma, beta) (c^2 = 1 + 4 gamma, G0 = beta k u0^2/2): far field c^2 B/u0, point force
    c (c + v) B/u0, incident wave (c + v) B/(2 c u0), B/u0 = sqrt[beta (G/G0)/(c^2 - v^2)].

    Examples
    --------
    >>> round(float(force_ratio(0.3, "far_field_tension")), 6)
    1.12664
    """
    lattice = as_lattice(CHAIN if lattice is None else lattice)
    if load not in lattice.load_cases:
        raise ValueError(f"load must be one of {lattice.load_cases}; got {load!r}")
    gg = energy_ratio(v, lattice)  # validates the speeds for this lattice
    return lattice.force_ratio(np.asarray(v, dtype=float), load, gg)

"""Admissibility Atlas: steady crack propagation in Slepyan's chain.

Units throughout: lattice spacing 1, k = M = 1, v_c = sqrt(k/M) = 1; speeds are v/v_c,
lengths are in lattice spacings, times (tau, D) are in units of 1/v_c.

The flat public API (see docs/API.md):

>>> from atlas import energy_ratio, profile, force_ratio
>>> round(float(energy_ratio(0.3)), 6)
1.155079
"""

from atlas.analysis.fit import fit
from atlas.analysis.query import QueryResult, query
from atlas.core.errors import AccuracyError, SolverError
from atlas.core.validation import MIN_SPEED
from atlas.core.version import __version__
from atlas.criteria import (
    D_star,
    incubation_admissible,
    incubation_force,
    incubation_opening,
    lambda_,
    psi,
    ramp_failure_time,
    tau_star,
    tuler_butcher_admissible,
    tuler_butcher_force,
    tuler_butcher_opening,
)
from atlas.criteria.generalised_tuler_butcher import (
    D_star_generalised,
    D_upper_generalised,
    lambda_generalised,
)
from atlas.criteria.incubation import v_min_incubation
from atlas.criteria.intervals import admissible_intervals, v_min
from atlas.criteria.structural_temporal import psi_structural, structural_temporal_admissible
from atlas.criteria.tuler_butcher import D_upper
from atlas.lattices.chain import Lattice, chain
from atlas.lattices.roots import real_roots
from atlas.links.strength import link_strength_needed
from atlas.solver.wiener_hopf import AccuracyWarning, Resolution, steady_state
from atlas.steady.energy import RadiatedWaves, energy_ratio, energy_ratio_numeric, radiated_waves
from atlas.steady.loads import DEFAULT_LOAD, LOAD_CASES, LOAD_DESCRIPTIONS, force_ratio
from atlas.steady.profile import (
    brittle_admissible,
    brittle_threshold,
    far_field,
    peak_ahead,
    profile,
    profile_integral,
    profile_summary,
    tip_slope,
)

__all__ = [
    "__version__",
    "D_star",
    "D_star_generalised",
    "D_upper",
    "D_upper_generalised",
    "admissible_intervals",
    "incubation_admissible",
    "incubation_force",
    "incubation_opening",
    "lambda_",
    "lambda_generalised",
    "psi",
    "psi_structural",
    "ramp_failure_time",
    "structural_temporal_admissible",
    "tau_star",
    "tuler_butcher_admissible",
    "tuler_butcher_force",
    "tuler_butcher_opening",
    "v_min",
    "v_min_incubation",
    "AccuracyError",
    "AccuracyWarning",
    "DEFAULT_LOAD",
    "LOAD_CASES",
    "LOAD_DESCRIPTIONS",
    "Lattice",
    "chain",
    "MIN_SPEED",
    "RadiatedWaves",
    "Resolution",
    "brittle_admissible",
    "brittle_threshold",
    "energy_ratio",
    "energy_ratio_numeric",
    "far_field",
    "force_ratio",
    "peak_ahead",
    "profile",
    "profile_integral",
    "profile_summary",
    "radiated_waves",
    "real_roots",
    "SolverError",
    "steady_state",
    "tip_slope",
    "QueryResult",
    "fit",
    "link_strength_needed",
    "query",
]

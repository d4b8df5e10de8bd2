"""Admissibility Atlas: steady crack propagation in Slepyan's chain.

Units throughout: lattice spacing 1, k = M = 1, v_c = sqrt(k/M) = 1; speeds are v/v_c,
lengths are in lattice spacings, times (tau, D) are in units of 1/v_c.

The flat public API (see docs/API.md):

>>> from atlas import energy_ratio, profile, force_ratio
>>> round(float(energy_ratio(0.3)), 6)
1.155079
"""

__version__ = "0.1.0"

from .admissibility import admissible_intervals, v_min
from .criteria import (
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
from .criteria.generalised_tuler_butcher import (
    D_star_generalised,
    D_upper_generalised,
    lambda_generalised,
)
from .criteria.structural_temporal import psi_structural, structural_temporal_admissible
from .criteria.thresholds import v_min_incubation
from .criteria.tuler_butcher import D_upper
from .dispersion import real_roots
from .energy import RadiatedWaves, energy_ratio, energy_ratio_numeric, radiated_waves
from .errors import AccuracyError, SolverError
from .fit import fit
from .lattice import Lattice, chain
from .links import link_strength_needed
from .loads import DEFAULT_LOAD, LOAD_CASES, LOAD_DESCRIPTIONS, force_ratio
from .parameters import MIN_SPEED
from .profile import (
    brittle_admissible,
    brittle_threshold,
    far_field,
    peak_ahead,
    profile,
    profile_integral,
    profile_summary,
    tip_slope,
)
from .query import QueryResult, query
from .wiener_hopf import AccuracyWarning, Resolution, steady_state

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

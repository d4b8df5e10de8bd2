"""Compatibility module: the time-domain simulator now lives in ``atlas.simulation``.

Every public name of the former module is re-exported here unchanged (``simulate_chain``,
``crack_observables``, ``prescribed_tip_profile``, ``steady_initial_state``, ...). See the package
docstring of ``atlas.simulation`` for the model, the engines and the units.
"""

from __future__ import annotations

from .simulation import (
    CRITERIA,
    LOADS,
    SimulationResult,
    bench_simulation,
    classify_regime,
    crack_observables,
    kernel_for,
    prescribed_tip_profile,
    psi_table,
    simulate_chain,
    single_bond_failure_time,
    static_initial_state,
    steady_initial_state,
)

#: regimes of ``crack_observables`` (the verify stage)
REGIMES = ("steady", "clustered", "arrested", "ahead")

__all__ = [
    "CRITERIA",
    "LOADS",
    "REGIMES",
    "SimulationResult",
    "bench_simulation",
    "classify_regime",
    "crack_observables",
    "kernel_for",
    "prescribed_tip_profile",
    "psi_table",
    "simulate_chain",
    "single_bond_failure_time",
    "static_initial_state",
    "steady_initial_state",
]

"""Time-domain simulation of Slepyan's chain: the direct check of the steady-state atlas.

Modules (one idea each): ``settings`` (validated frozen run settings), ``model`` (the chain:
nearest and next-nearest springs gamma, substrate beta, loads, absorbing layers), ``events``
(failure location inside a step), ``stepper`` (the NumPy reference engine), ``numba_kernels``
(the compiled engine), ``observables`` (speed and regime from a failure history),
``steady_state`` (steady-state predictions of the simulated criteria from the atlas profile
samples), ``api`` (``simulate_chain`` and recipes). The criteria's kernels are theirs
(``Criterion.kernel``, the protocol in ``atlas.criteria.kernels``).

Units: lattice spacing 1, k = M = 1, v_c = 1; times (t, dt, tau, D) in 1/v_c; displacements in
units of the static strength u_s (forces F/(k u_s), openings u/u_s).
"""

from atlas.criteria.incubation_pseudo import psi_table
from atlas.simulation.api import (
    kernel_for,
    make_kernel,
    prescribed_tip_profile,
    run,
    simulate_chain,
    simulated_criteria,
    single_bond_failure_time,
    steady_initial_state,
)
from atlas.simulation.model import LatticeModel, static_initial_state
from atlas.simulation.observables import REGIME_CODES, classify_regime, crack_observables
from atlas.simulation.settings import LOADS, SimulationSettings
from atlas.simulation.stepper import SimulationResult

__all__ = [
    "LOADS",
    "REGIME_CODES",
    "LatticeModel",
    "SimulationResult",
    "SimulationSettings",
    "classify_regime",
    "crack_observables",
    "kernel_for",
    "make_kernel",
    "prescribed_tip_profile",
    "psi_table",
    "run",
    "simulate_chain",
    "simulated_criteria",
    "single_bond_failure_time",
    "static_initial_state",
    "steady_initial_state",
]

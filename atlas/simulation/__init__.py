"""Time-domain simulation of Slepyan's chain: the direct check of the steady-state atlas.

Modules (one idea each): ``settings`` (validated frozen run settings), ``model`` (the chain:
nearest and next-nearest springs gamma, substrate beta, loads, absorbing layers), ``events``
(failure location inside a step), ``kernels`` (the criterion-kernel protocol and the NumPy
kernels), ``stepper`` (the NumPy reference engine), ``numba_kernels`` (the compiled engine),
``observables`` (speed and regime from a failure history), ``steady_state`` (steady-state
predictions of the kernels' criteria from the atlas profile samples), ``api``
(``simulate_chain`` and recipes).

Units: lattice spacing 1, k = M = 1, v_c = 1; times (t, dt, tau, D) in 1/v_c; displacements in
units of the static strength u_s (forces F/(k u_s), openings u/u_s).
"""

from atlas.simulation.api import (
    CRITERIA,
    make_kernel,
    prescribed_tip_profile,
    run,
    simulate_chain,
    single_bond_failure_time,
    steady_initial_state,
)
from atlas.simulation.kernels import BUILTIN_KERNELS, Kernel, kernel_for, psi_table
from atlas.simulation.model import ChainModel, static_initial_state
from atlas.simulation.observables import REGIME_CODES, classify_regime, crack_observables
from atlas.simulation.settings import LOADS, SimulationSettings
from atlas.simulation.stepper import SimulationResult

__all__ = [
    "BUILTIN_KERNELS",
    "CRITERIA",
    "LOADS",
    "REGIME_CODES",
    "ChainModel",
    "Kernel",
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
    "single_bond_failure_time",
    "static_initial_state",
    "steady_initial_state",
]

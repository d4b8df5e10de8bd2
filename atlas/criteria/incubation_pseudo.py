"""The paper's pseudo-instantaneous incubation-time scheme (eq:uous) as a simulator criterion.

A bond fails when its opening reaches u_s/Psi(v~, tau), with v~ the crack speed estimated from
the failures: in a steady state at speed v this is the incubation-time criterion (the tip bond
breaks at u0 = u_s/Psi(v, tau), eq:uous), so its steady states, cube and link functional are
those of ``atlas.criteria.incubation``; what differs is the time-domain rule. v~ =
|i_last - i_first|/(t_last - t_first) over the last ``span`` failure intervals (the paper: span
1), relaxed while no bond fails (``kernels.FailureSpeedEstimate``); until two failures have
happened the threshold is u_s (the brittle limit tau -> 0 of eq:itchain). v~ is clipped to the
tabulated Psi; where Psi <= PSI_FLOOR the steady state does not exist and the threshold is
u_s/PSI_FLOOR (practically no failure). No cube of its own.

Units: tau in 1/v_c, v in v_c, u in u_s.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from atlas.criteria._compiled import incubation_pseudo  # lazy on purpose: numba
from atlas.criteria.brittle import BrittleState
from atlas.criteria.incubation import INCUBATION, IncubationTime, psi
from atlas.criteria.kernels import (
    U_S,
    FailureSpeedEstimate,
    KernelSpec,
    no_extra,
    positive,
    span_of,
)

__all__ = [
    "INCUBATION_PSEUDO",
    "IncubationPseudo",
    "PseudoKernel",
    "PseudoState",
    "as_psi_table",
    "psi_table",
]

#: where the tabulated Psi is below this the threshold is u_s/PSI_FLOOR (no steady state)
PSI_FLOOR = 1e-3
#: relaxation of the speed estimate while no bond fails (FailureSpeedEstimate.advance)
GRACE = 1.5


def psi_table(psi, tau, v_grid=None, n_fine=4000):
    """Tabulate Psi(v, tau) once for the pseudo-instantaneous scheme (v in units of v_c).

    ``psi(v, tau)`` (e.g. ``atlas.psi``) is evaluated on ``v_grid`` (default: step 0.01 on
    [0.2, 0.45], where Psi varies fastest, then 14 points up to 0.98) and a cubic spline through
    those values is sampled on ``n_fine`` points, interpolated linearly in the run. Build the
    table once per tau (~0.1 s per atlas speed) and pass it as ``psi=`` to every run.
    Returns (v_fine, psi_fine).
    """
    from scipy.interpolate import CubicSpline

    if not (np.isfinite(tau) and 0 < tau <= 1e3):
        raise ValueError(f"tau={tau!r} out of range: valid (0, 1e3]")
    if v_grid is None:
        v_grid = np.concatenate([np.arange(0.2, 0.445, 0.01), np.linspace(0.45, 0.98, 14)])
    vg = np.asarray(v_grid, dtype=float)
    v_lo, v_hi = float(vg[0]), float(vg[-1])
    try:
        p = np.asarray(psi(vg, tau), dtype=float).reshape(-1)
        if p.size != vg.size:
            raise ValueError
    except (ValueError, TypeError):
        p = np.array([float(np.squeeze(psi(float(x), tau))) for x in vg])
    if not np.all(np.isfinite(p)):
        raise ValueError(f"psi(v, tau={tau}) is not finite on [{v_lo}, {v_hi}]")
    vf = np.linspace(v_lo, v_hi, n_fine)
    return vf, CubicSpline(vg, p)(vf)


def as_psi_table(psi, tau):
    """(v_grid, psi_values) from a callable psi(v, tau) (``psi_table``) or a given table."""
    if callable(psi):
        return psi_table(psi, tau)
    vg, p = (np.asarray(x, dtype=float) for x in psi)
    if vg.ndim != 1 or vg.shape != p.shape or vg.size < 2 or np.any(np.diff(vg) <= 0):
        raise ValueError("psi table must be (v_grid increasing, psi_values) of equal 1-D shape")
    return vg, p


class PseudoState(FailureSpeedEstimate, BrittleState):
    """g = u - u_s/Psi(v~, tau) (module docstring): the brittle state with a moving threshold."""

    GRACE = GRACE

    def __init__(self, n, u_init, dt, table, psi_floor=PSI_FLOOR, span=1):
        self.span = int(span)
        self.v_grid, self.psi_grid = table
        self.psi_floor = psi_floor
        self.threshold = U_S
        self.v_last, self.t_last = None, None

    def _set_speed(self, speed):
        speed = min(max(speed, self.v_grid[0]), self.v_grid[-1])
        p = float(np.interp(speed, self.v_grid, self.psi_grid))
        self.threshold = U_S / max(p, self.psi_floor)


@lru_cache(maxsize=32)
def atlas_psi_table(tau: float):
    """``psi_table`` of the atlas's own Psi(v, tau) (Slepyan's chain), once per tau and process."""
    return psi_table(psi, tau)


class PseudoKernel(KernelSpec):
    """The simulator kernel of the pseudo-instantaneous scheme (``psi``: a callable
    psi(v, tau), a table (v_grid, psi_values) or None: the atlas's Psi of Slepyan's chain;
    ``span``: failure intervals of v~)."""

    name = "incubation_pseudo"

    def __init__(self, tau, psi_of=None, span=1):
        tau = positive("tau", tau)
        span = span_of(span, "pseudo_span")
        self.params = {"tau": tau, "span": span}
        self.table = atlas_psi_table(tau) if psi_of is None else as_psi_table(psi_of, tau)

    @property
    def memory(self):
        return self.params["tau"]

    @property
    def failure_opening_floor(self):
        """u_s/max Psi of the table (the lowest threshold the scheme can reach)."""
        return min(U_S / max(float(max(self.table[1])), PSI_FLOOR), U_S)

    def build(self, n, u_init, dt, past=None):
        return PseudoState(n, u_init, dt, self.table, span=self.params["span"])

    def compiled_state(self, n, u_init, dt, past=None):

        return incubation_pseudo.state(
            n, self.table, self.params["span"], grace=GRACE, psi_floor=PSI_FLOOR
        )


class IncubationPseudo(IncubationTime):
    """The incubation-time criterion, simulated with the pseudo-instantaneous scheme."""

    name = "incubation_pseudo"
    label = "IT (pseudo-instantaneous)"
    long_name = "incubation time, pseudo-instantaneous scheme (eq:uous)"
    has_cube = False
    kernel_options = ("psi", "pseudo_span")

    @property
    def steady_criterion(self):
        return INCUBATION

    def kernel_example(self):
        # a flat made-up table: the warm-up runs the scheme, not the atlas's Psi
        return self.kernel(tau=1.0, psi=(np.array([0.1, 0.9]), np.ones(2)))

    def kernel(self, tau=None, psi=None, pseudo_span=None, **params):
        no_extra(self.name, params, ("tau", "psi", "pseudo_span"))
        return PseudoKernel(tau, psi, 1 if pseudo_span is None else pseudo_span)


INCUBATION_PSEUDO = IncubationPseudo()

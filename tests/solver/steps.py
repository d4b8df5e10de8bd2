"""The solve's steps chained by hand up to the waves' subtraction (``atlas.solver.wiener_hopf``),
for tests that check a later step, or a step's pieces, on their own."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from atlas.solver import wiener_hopf as wh


class Subtracted(NamedTuple):
    kr: wh.KernelRoots
    grid: wh.Grid
    U: np.ndarray  # U on the grid
    U_sub: np.ndarray  # U with the waves and the far field subtracted
    near: np.ndarray  # the grid points near a pole (``subtraction_step``)
    poles: list
    quasi: list
    B: float
    C: float
    tip: float  # the tip slope


def subtracted(v: float, res: wh.Resolution) -> Subtracted:
    """Every step of the solve at speed ``v`` (Slepyan's chain) up to ``subtraction_step``."""
    kr = wh.kernel_roots_step(v, res)
    grid = wh.grid_step(kr, res)
    model, rho, sigma0 = wh.tail_model_step(kr, grid, wh.log_S_step(kr, grid))
    split = wh.cauchy_split_step(grid, model, rho)
    U = wh.u_grid_step(kr, grid, split, wh.t_plus_grid_step(kr, grid))
    poles, quasi = wh.poles_step(kr, split), wh.quasi_poles_step(kr, split)
    B, C, _ = wh.far_field_step(kr, split)
    tip = wh.tip_slope_step(kr, grid, model, sigma0)
    U_sub, near = wh.subtraction_step(U, grid, poles + quasi, B, C, res)
    return Subtracted(kr, grid, U, U_sub, near, poles, quasi, B, C, tip)

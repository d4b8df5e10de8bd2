"""The bump basis's probe table (atlas.solver.wiener_hopf._BumpBasis.probe_table): the jump
iteration's sums of the remainder at the stencil's offsets by linearity, against the sums of
the remainder itself."""

import numpy as np
import pytest

from atlas.lattices.chain import CHAIN, chain
from atlas.solver import wiener_hopf as wh

RES = wh.DEFAULT_RESOLUTION


@pytest.mark.parametrize("lattice", [CHAIN, chain(0.1, 1.0)], ids=["chain", "gamma0.1"])
def test_probe_table_gives_the_remainders_sums(lattice):
    """W U_sub - R A (R the table of every centre's unit bump rows) equals the direct sums
    W (U_sub - bumps) of the remainder to round-off of their largest terms (the weights grow
    like k^3: 1e-12 of the largest sum is ~1e4 times the doubles' spacing there); the table is
    kept with the basis (the same object on a second request)."""
    v = 0.7
    kr = wh.kernel_roots_step(v, RES, lattice)
    grid = wh.grid_step(kr, RES)
    model, rho, s0 = wh._tail_model_half(kr, grid, wh._log_S_half(kr, grid))
    split = wh.cauchy_split_step(grid, model, rho)
    U_h = wh._u_half(kr, grid, split, wh._t_plus_half(kr, grid))
    poles = wh.poles_step(kr, split)
    B, C, _ = wh.far_field_step(kr, split)
    U_sub, _ = wh._subtract_half(U_h, grid, poles, B, C, RES)
    basis = wh._GridArrays.bump_basis(grid._arrays, 0.5)  # a scale no solve here has used
    sysm = lattice.system
    offsets = tuple(d for d in sysm.stencil if d != 0)
    reach = 3 * sysm.reach
    centres = tuple(range(-reach, reach + 1))
    table = basis.probe_table(offsets, centres)
    assert table is basis.probe_table(offsets, centres)
    W = grid._arrays.probe_weights(offsets)
    tips = list(wh.steady_state(v, lattice=lattice).tip_values)
    J = sysm.jump_table(v, tips, wh.MAX_JUMP)
    cen, A = wh._bump_arrays(J, sysm.bond, 0.25)  # ell = 0.5
    A_all = np.zeros((2 * reach + 1, A.shape[1]))
    A_all[cen + reach] = A
    lin = (2.0 * grid.dxi / (2 * np.pi)) * ((W @ U_sub).real - table @ A_all.ravel())
    U_reg = basis.remainder_arrays(U_sub, cen, A, zero_bad=True)
    direct = wh._half_sums(W, U_reg, grid.dxi)
    assert np.max(np.abs(lin - direct)) <= 1e-12 * np.max(np.abs(direct))


def test_bumps_at_table_gives_the_bumps_derivatives():
    """D @ A (D: derivatives 0..3 of each centre's single-coefficient bumps at the offsets)
    equals the compiled evaluation of the bumps A there (``_bumps_at_arrays``) to 1e-13 of the
    largest value (the same terms summed in another order)."""
    v = 0.7
    kr = wh.kernel_roots_step(v, RES, CHAIN)
    grid = wh.grid_step(kr, RES)
    basis = wh._GridArrays.bump_basis(grid._arrays, 0.5)
    at = (-1.0 + 1e-13, 1.0 + 1e-13)
    centres = tuple(range(-3, 4))
    table = basis.bumps_at_table(at, centres, 4)
    assert table is basis.bumps_at_table(at, centres, 4)
    tips = list(wh.steady_state(v).tip_values)
    cen, A = wh._bump_arrays(CHAIN.system.jump_table(v, tips, wh.MAX_JUMP), CHAIN.system.bond, 0.25)
    A_all = np.zeros((7, A.shape[1]))
    A_all[cen + 3] = A
    lin = (table @ A_all.ravel()).reshape(4, 2)
    direct = wh._bumps_at_arrays(cen, A, 0.5, np.array(at), 4)
    assert np.max(np.abs(lin - direct)) <= 1e-13 * np.max(np.abs(direct))

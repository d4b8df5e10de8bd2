"""The solve's scratch arrays (``wiener_hopf._work``) and the recycled bump-basis rows: the same
doubles as the fresh-array route, nothing a caller holds rewritten.

Physics units: lattice spacing 1, k = M = 1, v_c = 1.
"""

from __future__ import annotations

import numpy as np
import pytest

from atlas.lattices.chain import CHAIN, chain
from atlas.solver import _compiled
from atlas.solver import wiener_hopf as wh

RES = wh.DEFAULT_RESOLUTION


def _fresh_solve(v, lattice=CHAIN):
    wh._steady_state_cached.cache_clear()
    return wh.steady_state(v, lattice=lattice)


@pytest.mark.parametrize("lattice", [CHAIN, chain(0.1, 1.0)], ids=["chain", "gamma0.1"])
@pytest.mark.parametrize("v", [0.005, 0.3])  # the low-speed tail model (c6, c8) and the other
def test_scratch_steps_give_the_fresh_doubles(lattice, v):
    """ln S, rho and the Cauchy split through the scratch arrays are bit-equal to the public
    steps' fresh arrays, twice in a row (the second run rewrites the same scratch arrays)."""
    kr = wh.kernel_roots_step(v, RES, lattice)
    grid = wh.grid_step(kr, RES)
    log_S = wh.log_S_step(kr, grid)
    model, rho, s0 = wh.tail_model_step(kr, grid, log_S)
    split = wh.cauchy_split_step(grid, model, rho.copy())
    for _ in range(2):
        ls = wh.log_S_step(kr, grid, scratch=True)
        assert np.array_equal(ls, log_S)
        m2, rho2, s02 = wh.tail_model_step(kr, grid, ls, scratch=True)
        assert m2 == model and s02 == s0 and np.array_equal(rho2, rho)
        sp2 = wh.cauchy_split_step(grid, m2, rho2)
        assert np.array_equal(sp2.rho_plus, split.rho_plus)
        assert np.array_equal(sp2.sig_plus, split.sig_plus)
    # the public steps' arrays are their own: a later scratch run leaves them alone
    assert not np.shares_memory(log_S, ls) and not np.shares_memory(rho, rho2)


def test_work_arrays_are_per_tag_and_shape():
    a = wh._work("test_a", (7,))
    assert wh._work("test_a", (7,)) is a
    assert wh._work("test_b", (7,)) is not a
    assert wh._work("test_a", (8,)).shape == (8,)
    assert wh._work("test_a", (7,), complex).dtype == np.complex128


def test_work_arrays_beyond_the_byte_budget_drop_the_least_recently_used(monkeypatch):
    monkeypatch.setattr(wh._WORK, "store", {}, raising=False)
    monkeypatch.setattr(wh, "WORK_BYTES", 3 * 800)
    a, b, c = (wh._work(t, (100,)) for t in ("a", "b", "c"))  # 800 bytes each
    assert wh._work("a", (100,)) is a  # a used last: b is the oldest
    wh._work("d", (100,))
    assert wh._work("a", (100,)) is a and wh._work("c", (100,)) is c
    assert wh._work("b", (100,)) is not b


def test_recycled_basis_rows_are_the_fresh_rows_and_a_held_basis_is_kept():
    """Below v = 0.5 every speed has its own bump scale ell = 2v; a dropped basis's rows are
    rewritten for the new scale (the same doubles as fresh rows) unless something holds it."""
    speeds = (0.0101, 0.0102, 0.0103, 0.0104)
    kr = wh.kernel_roots_step(speeds[0], RES)
    ga = wh.grid_step(kr, RES)._arrays
    with wh._GRID_TABLES_LOCK:
        ga._bases.clear()
    held = ga.bump_basis(2 * speeds[0])
    held_rows = held.Qr.copy(), held.Qi.copy()
    for v in speeds[1:]:
        assert wh.grid_step(wh.kernel_roots_step(v, RES), RES)._arrays is ga
        _fresh_solve(v)
    # the held basis was dropped from the grid's two but not rewritten
    assert 2 * speeds[0] not in ga._bases
    assert np.array_equal(held.Qr, held_rows[0]) and np.array_equal(held.Qi, held_rows[1])
    shape = held.Qr.shape
    for ell, basis in ga._bases.items():
        Qr, Qi = _compiled.bump_basis_rows(ga.xh, ell, np.empty(shape), np.empty(shape))
        assert np.array_equal(basis.Qr, Qr) and np.array_equal(basis.Qi, Qi)
    # with nothing holding it, a dropped basis's rows are reused
    del held, basis
    ids = {id(b.Qr) for b in ga._bases.values()}
    _fresh_solve(0.0105)
    _fresh_solve(0.0106)
    assert {id(b.Qr) for b in ga._bases.values()} <= ids


def test_solves_in_a_row_on_one_grid_are_the_doubles_of_a_first_solve():
    """A solve after others on its grid (scratch arrays and basis rows in use before) against
    the same speed solved first in a fresh cache of bases: bit-equal state."""
    v = 0.0107
    ga = wh.grid_step(wh.kernel_roots_step(v, RES), RES)._arrays
    for u in (0.0108, 0.0109, 0.011):
        _fresh_solve(u)
    a = _fresh_solve(v)
    with wh._GRID_TABLES_LOCK:
        ga._bases.clear()
    wh._WORK.store = {}
    b = _fresh_solve(v)
    assert np.array_equal(a.reg, b.reg) and np.array_equal(a.reg_int, b.reg_int)
    assert a.bumps == b.bumps and a.tip_values == b.tip_values
    assert a.error_estimate == b.error_estimate

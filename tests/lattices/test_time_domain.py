"""Time-domain models derived from the equations a lattice declares (``Lattice.system``).

``Lattice.time_domain_model()`` reads the lattice's ``EquationSystem`` (masses, springs, bond
vector, bond stiffness) through ``atlas.lattices.time_domain.from_equation_system``: a lattice
that declares its equations is simulated without writing a model of its own. These tests pin
the derivation against the models written out by hand, and its refusals.
"""

from __future__ import annotations

import pytest

from atlas.lattices.base import EquationSystem, Spring
from atlas.lattices.chain import chain
from atlas.lattices.strip import strip
from atlas.lattices.time_domain import TimeDomainModel, from_equation_system, single_row


@pytest.mark.parametrize(("gamma", "beta"), [(0.0, 1.0), (0.2, 0.7), (-0.1, 2.0)])
def test_the_chain_is_one_row_on_the_substrate(gamma, beta):
    # M x'' = (x_{n+1} + x_{n-1} - 2 x_n) + gamma (x_{n+2} + x_{n-2} - 2 x_n) - beta x_n: the
    # stencil ((1, 1), (2, gamma)) (no zero spring for gamma = 0), every load on the one row
    lat = chain(gamma, beta)
    stencil = ((1, 1.0), (2, gamma)) if gamma else ((1, 1.0),)
    assert lat.time_domain_model() == single_row(stencil, beta, lat.label)


@pytest.mark.parametrize("rows", [1, 2, 5])
def test_the_strip_is_rows_coupled_within_a_column(rows):
    # N unit rows, unit springs between neighbouring rows, row 0 bonded to the symmetry line;
    # the point force and the tension shared F/N (a uniform strain: equal rows), the incident
    # wave's strain on every row (Strip.force_ratio's load cases)
    lat = strip(rows, 0.5)
    share = (1.0 / rows,) * rows
    want = TimeDomainModel(
        masses=(1.0,) * rows,
        springs=(((1, 1.0),),) * rows,
        bond=(0, None, 0.5),
        couplings=tuple((n, n + 1, 1.0) for n in range(rows - 1)),
        load_rows={
            "remote_point_force": share,
            "far_field_tension": share,
            "incident_wave": (1.0,) * rows,
        },
        label=lat.label,
    )
    assert lat.time_domain_model() == want


def test_two_chains_joined_by_their_bonds():
    # the dissimilar double chain's equations (m_j v^2 u_j'' = k_j D^2 u_j -/+ kappa w H, w =
    # u_1 - u_2) as its lattice declares them: two rows, the bond between them, one force per
    # chain (its balanced forces depend on the speed)
    system = EquationSystem(
        masses=(1.0, 3.0),
        springs=(Spring(0, 0, 1, 1.0), Spring(1, 1, 1, 2.0)),
        bond=(1.0, -1.0),
        bond_stiffness=0.5,
    )
    model = from_equation_system(system, label="two chains", several_forces=True)
    assert model.masses == (1.0, 3.0) and model.springs == (((1, 1.0),), ((1, 2.0),))
    assert model.bond == (0, 1, 0.5) and model.couplings == ()
    assert all(w is None for w in model.load_rows.values())
    # the row long-wave speeds sqrt(k_j/m_j): c1 = 1, c2 = sqrt(2/3)
    assert model.wave_speed(1) == pytest.approx((2.0 / 3.0) ** 0.5, rel=1e-15)
    # unequal rows share a uniform strain's force by their stiffness K_r
    shared = from_equation_system(system, label="two chains")
    assert shared.load_rows["remote_point_force"] == (1.0 / 3.0, 2.0 / 3.0)


def test_equations_outside_the_model_are_refused():
    base = dict(masses=(1.0, 1.0), bond=(1.0, 0.0), bond_stiffness=1.0)
    diagonal = EquationSystem(springs=(Spring(0, 1, 1, 1.0),), **base)
    with pytest.raises(ValueError, match="rows 0 and 1 at offset 1.*override"):
        from_equation_system(diagonal, label="x")
    ground = EquationSystem(springs=(Spring(0, 0, 1, 1.0),), ground=(0.0, 1.0), **base)
    with pytest.raises(ValueError, match="ground springs.*override"):
        from_equation_system(ground, label="x")
    odd_bond = EquationSystem(masses=(1.0, 1.0), springs=(), bond=(1.0, 0.5), bond_stiffness=1.0)
    with pytest.raises(ValueError, match=r"bond vector \(1.0, 0.5\).*override"):
        from_equation_system(odd_bond, label="x")

"""The one engine runs the dissimilar double chain: its time-domain model derived here from the
equations its lattice declares (``EquationSystem``, as ``Lattice.time_domain_model()`` derives
it).

Two chains j = 1, 2 of masses m_j and springs k_j (chain 1: k1 = m1 = 1), joined mass to mass by
breakable bonds kappa: m_j x_(j,n)'' = k_j (x_(j,n+1) + x_(j,n-1) - 2 x_(j,n)) -/+ kappa w_n
while bond n is intact, w_n = x_(1,n) - x_(2,n) the elongation the criterion reads (brittle:
w = w0 = u_s = 1). Loads in units of kappa w0 (the force on chain j is kappa f_j).

Two checks: k2 = m2 = 1 is chain(0, 2 kappa) (w = x1 - x2 obeys that chain's equation with the
point force F1 - F2), and two dissimilar sets against an independent standalone simulation of
the two chains (its own Verlet loop, failure times by linear interpolation of |w| with the
bond's impulse corrected for the rest of the step, N = 3000, the same pre-crack n0 = 200 and
load site 100, speeds from the failures of its second half).

Units: k1 = m1 = 1, spacing 1, c1 = 1, w0 = 1.
"""

from __future__ import annotations

import numpy as np
import pytest

from atlas.lattices.base import EquationSystem, Spring
from atlas.lattices.chain import chain
from atlas.lattices.time_domain import TimeDomainModel, from_equation_system
from atlas.simulation import simulate_chain


def double_chain_model(k2: float, m2: float, kappa: float) -> TimeDomainModel:
    """Two rows (chain 1: unit masses and springs; chain 2: m2, k2), the bond w = u1 - u2
    between them; the balanced forces depend on the speed: a run names one force per chain."""
    system = EquationSystem(
        masses=(1.0, m2),
        springs=(Spring(0, 0, 1, 1.0), Spring(1, 1, 1, k2)),
        bond=(1.0, -1.0),
        bond_stiffness=kappa,
    )
    label = f"double_chain(k2={k2:g}, m2={m2:g}, kappa={kappa:g})"
    return from_equation_system(system, label=label, several_forces=True)


QUICK = dict(n_masses=600, n0=60, dt=0.02, left_layer=20, right_layer=40, stop_margin=40)


@pytest.mark.parametrize("kappa", [1.0, 0.5])
def test_identical_chains_are_chain_0_2kappa(kappa):
    # k2 = m2 = 1 and F2 = -F1: by symmetry x2 = -x1 exactly (the engine's operations are
    # sign-symmetric), w = 2 x1 obeys w'' = D^2 w - 2 kappa w + (F1 - F2) delta: the chain(0,
    # 2 kappa) with the point force F1 - F2. The same bonds fail; the times agree to rounding
    # (the two models sum the bond force in a different order: measured <= 9.7e-13 over 200
    # failures at kappa = 1, 3.4e-13 over 273 at kappa = 0.5); tolerance 1e-10. The NumPy and
    # the compiled engine agree bit for bit on the two-row model.
    kw = dict(QUICK, t_end=400.0)
    ref = simulate_chain(3.0, lattice=chain(0.0, 2.0 * kappa), engine="numba", **kw)
    two = double_chain_model(1.0, 1.0, kappa)
    run = simulate_chain((1.5, -1.5), lattice=two, engine="numba", **kw)
    assert ref.fail_index.size > 150
    np.testing.assert_array_equal(run.fail_index, ref.fail_index)
    np.testing.assert_allclose(run.fail_time, ref.fail_time, rtol=0, atol=1e-10)
    np.testing.assert_allclose(run.opening, ref.opening, rtol=0, atol=1e-10)
    assert run.u.shape == (2, kw["n_masses"])
    np.testing.assert_array_equal(run.u[1], -run.u[0])  # x2 = -x1 bit for bit
    slow = simulate_chain((1.5, -1.5), lattice=two, engine="numpy", **kw)
    np.testing.assert_array_equal(slow.fail_index, run.fail_index)
    np.testing.assert_array_equal(slow.fail_time, run.fail_time)


# (set, (k2, m2, kappa), target speed, balanced forces f1, f2 of that speed, the standalone
# simulation's measured speed): subsonic v = 0.6 (F2/F1 = -c2 (c1 - v)/(c1 (c2 - v))) and
# supersonic v = 0.93 (chain 2's load does not reach the tip)
STANDALONE = [
    ("A", (0.5, 1.0, 1.0), 0.6, 1.2711891053120492, -3.3568983273656845, 0.6000242783108138),
    ("A", (0.5, 1.0, 1.0), 0.93, 12.031644668978558, 2.671844529719611, 0.9300029084130256),
    ("B", (2.0, 3.0, 0.5), 0.93, 12.635400394301666, 6.3625685582401825, 0.9300011633099785),
]


@pytest.mark.parametrize("name, params, v, f1, f2, v_standalone", STANDALONE)
def test_dissimilar_chains_against_the_standalone_simulation(name, params, v, f1, f2, v_standalone):
    # Chains of N = 1200 (the standalone: 3000), dt = 0.01, the loads at site 100, pre-crack
    # n0 = 200, the speed by crack_observables (the last half of the failures). Measured
    # against the standalone's speed: -3.3e-5 (A, 0.6), -7.6e-5 (A, 0.93), -3.1e-5 (B, 0.93);
    # with N = 3000 the two agree to <= 7e-6 (the shorter chain's residual transient);
    # tolerance 5e-4, and the target speed within the same bound.
    k2, m2, kappa = params
    N, n0 = 1200, 200
    stop = N - 500
    r = simulate_chain(
        (f1 * kappa, f2 * kappa),
        lattice=double_chain_model(k2, m2, kappa),
        engine="numba",
        n_masses=N,
        n0=n0,
        load_site=100,
        dt=0.01,
        left_layer=0,
        right_layer=60,
        stop_margin=N - stop - 60,
        t_end=(stop - n0) / v * 1.3 + 300,
    )
    o = r.observables()
    assert r.settings["stop_reason"] == "right_end" and o["regime"] == "steady"
    assert o["speed"] == pytest.approx(v_standalone, rel=5e-4)
    assert o["speed"] == pytest.approx(v, rel=5e-4)


def test_one_force_per_chain_is_required():
    # the double chain's loads depend on the speed (no row weights): a single force is refused
    with pytest.raises(ValueError, match="force.*one force per row"):
        simulate_chain(3.0, lattice=double_chain_model(0.5, 1.0, 1.0), **QUICK, t_end=10.0)
    with pytest.raises(ValueError, match="force must give 2 values"):
        simulate_chain((1.0, 2.0, 3.0), lattice=double_chain_model(0.5, 1.0, 1.0), **QUICK)

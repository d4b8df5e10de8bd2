"""The strip of N rows in the simulator's one engine: its force-speed relation by simulation.

The strip's time-domain model (``Strip.time_domain_model``: N unit rows, unit springs between
rows, row 0 bonded to the symmetry line) runs on the same engine as the chains. The full check
(N = 2 and 5, three speeds each, longer runs) is pipelines/verify_lattice.py
(``strip_force_speed_check``, make verify). Units: F in k u_c, v in sqrt(k/M).
"""

import numpy as np
import pytest

from atlas.lattices.strip import strip
from atlas.steady.energy import energy_ratio
from pipelines.verify_lattice import strip_run


@pytest.mark.parametrize("N,v", [(1, 0.6), (2, 0.7), (5, 0.5)])
def test_force_speed_relation_by_simulation(N, v):
    # Run at the atlas force F(v) = N (1 + v) B/u0 (split F/N over the rows) and measure the
    # steady speed over the last half of the failures: the atlas force at the measured speed
    # must be within the acceptance 0.5 % of F. Measured at t_end = 700: -1.7e-5 (N = 1),
    # 2.5e-3 (N = 2: the transient from rest has not quite ended; 0.70007 at t_end = 1400),
    # -6.8e-4 (N = 5). N = 1 is the chain's relation (1 + v) sqrt[(G/G0)/(1 - v^2)].
    lat = strip(N)
    F = float(lat.force_ratio(v, "remote_point_force", energy_ratio(v, lat)))
    r = strip_run(lat, F, 700.0)
    o = r.observables()
    assert o["regime"] == "steady"
    Fa = float(lat.force_ratio(o["speed"], "remote_point_force", energy_ratio(o["speed"], lat)))
    assert abs(F / Fa - 1.0) < 5e-3
    # the crack runs along row 1 bond after bond: no bond breaks ahead of the tip
    assert np.array_equal(r.fail_index, r.fail_index[0] + np.arange(r.fail_index.size))
    assert np.all(np.diff(r.fail_time) > 0)
    assert r.u.shape == (N, r.intact.size) if N > 1 else r.u.shape == (r.intact.size,)


def test_the_strip_of_one_row_is_slepyans_chain():
    # strip(1): one unit row bonded by beta = 1, the same model as the chain: the same run bit
    # for bit (every operation of the one-row engine is the chain's)
    from atlas.simulation import simulate_chain

    kw = dict(n_masses=400, n0=40, dt=0.02, left_layer=15, right_layer=30, stop_margin=40)
    a = simulate_chain(3.0, t_end=200.0, engine="numba", **kw)
    b = simulate_chain(3.0, t_end=200.0, engine="numba", lattice=strip(1), **kw)
    np.testing.assert_array_equal(a.fail_index, b.fail_index)
    np.testing.assert_array_equal(a.fail_time, b.fail_time)

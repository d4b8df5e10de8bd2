"""The compiled engine (atlas.simulation.numba_kernels) against the NumPy reference engine.

Same run, same failures: the compiled engine is the reference algorithm operation for operation,
so the failure indices are identical and the failure times agree to round-off. Measured while
writing these tests (N = 400, dt = 0.02, t = 300): identical bits for brittle, incubation (ring
buffer and re-integration), incubation_pseudo, tuler_butcher (p = 2), structural_temporal, the
three loads and gamma/beta chains; 1.1e-12 for the generalised TB at p = 3 (pow of the C library
against NumPy's). The stated tolerance is 1e-10 for every criterion.

The compiled engine steps only the masses not exactly at rest (the active extent) and sets
values below 1e-200 to zero at the precursor front (no subnormal arithmetic): neither changes
a failure time (re-measured with both: the same bits as before for every case here), and the
final states agree to 1e-9 (asserted; measured to ~1e-200).
"""

from __future__ import annotations

import numpy as np
import pytest

from atlas.lattices.chain import chain
from atlas.simulation import simulate_chain

QUICK = dict(
    n_masses=400, n0=40, dt=0.02, left_layer=15, right_layer=30, stop_margin=40, t_end=300.0
)
# a smooth made-up Psi table for the pseudo scheme (the engines must agree on any table)
TABLE = (np.linspace(0.2, 0.98, 50), np.linspace(1.3, 0.6, 50))

CASES = {
    "brittle": (3.0, {}),
    "incubation": (3.0, dict(criterion="incubation", tau=2.0)),
    "incubation_reintegrate": (3.0, dict(criterion="incubation_reintegrate", tau=2.0)),
    "incubation_pseudo": (
        3.0,
        dict(criterion="incubation_pseudo", tau=5.0, psi=TABLE, pseudo_span=2),
    ),
    "tuler_butcher": (3.0, dict(criterion="tuler_butcher", D=0.1)),
    "generalised_tuler_butcher": (3.0, dict(criterion="generalised_tuler_butcher", D=0.1, p=3.0)),
    "structural_temporal": (3.0, dict(criterion="structural_temporal", tau=2.0, d=1.0)),
    "incident_wave": (1.2, dict(load="incident_wave")),
    "far_field_tension_matched": (1.3, dict(load="far_field_tension")),
    "gamma_beta": (3.0, dict(lattice=chain(0.2, 0.7))),
}


@pytest.mark.parametrize("name", list(CASES))
def test_same_failures_both_engines(name):
    F, kw = CASES[name]
    a = simulate_chain(F, **QUICK, **kw)
    b = simulate_chain(F, **QUICK, **kw, engine="numba")
    assert a.settings["engine"] == "numpy" and b.settings["engine"] == "numba"
    np.testing.assert_array_equal(a.fail_index, b.fail_index)
    np.testing.assert_allclose(b.fail_time, a.fail_time, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.u, a.u, rtol=0, atol=1e-9)
    assert a.t_end == b.t_end and a.mass_steps == b.mass_steps
    if name != "far_field_tension_matched":  # from rest the tension end cannot break in 300
        assert a.fail_index.size > 50


def test_auto_engine_falls_back_for_numpy_only_features():
    # prescribed tip and snapshots exist only in the NumPy engine: auto picks it, numba refuses
    r = simulate_chain(
        1.0, load="incident_wave", engine="auto", prescribed_speed=0.5, **dict(QUICK, t_end=60.0)
    )
    assert r.settings["engine"] == "numpy"
    with pytest.raises(ValueError, match="engine='numba'"):
        simulate_chain(1.0, engine="numba", snapshot_times=(10.0,), **QUICK)
    r = simulate_chain(2.0, engine="auto", **QUICK)
    assert r.settings["engine"] == "numba"


def test_brittle_bits_with_the_extent_saturated():
    """Brittle at QUICK: the active extent reaches the chain's end for most of the run (the
    band flush below it then stops: nothing left to grow into), and the failure times are the
    NumPy reference's bit for bit, as measured when the flush was written."""
    a = simulate_chain(3.0, **QUICK)
    b = simulate_chain(3.0, **QUICK, engine="numba")
    # measured 0.82: the extent grows about one mass a step from the load and reaches N early
    assert b.settings["active_mass_steps"] > 0.75 * b.mass_steps
    np.testing.assert_array_equal(a.fail_index, b.fail_index)
    np.testing.assert_array_equal(b.fail_time, a.fail_time)

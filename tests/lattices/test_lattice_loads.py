"""Force relations of chain(gamma, beta) (docs/lattices.md "Force against speed").

Checked: Slepyan's chain keeps today's numbers bit for bit; the far-field tension against the
numerically computed far-field slope B of the Wiener-Hopf solution (an independent route: the
relation uses the closed-form G/G0); the limits gamma -> 0, beta -> 1; the simulator (quick:
two runs, chains of 400 masses; ``make verify`` runs the 12-run check of pipelines.verify_lattice).
"""

from __future__ import annotations

import numpy as np
import pytest

import atlas
from atlas.lattices.chain import CHAIN, chain
from atlas.steady.loads import LOAD_CASES

V = np.array([0.05, 0.2, 0.3, 0.5, 0.7, 0.9, 0.97])


def test_slepyan_closed_forms():
    # the expressions atlas.steady.loads always used for Slepyan's chain, written out: equal to
    # rounding (the family's (c - v)(c + v) against 1 - v^2 differ by an ulp; 4e-16 allows two)
    gg = atlas.energy_ratio(V)
    point = np.sqrt(gg * (1.0 + V) / (1.0 - V))
    want = {
        "far_field_tension": np.sqrt(gg / (1.0 - V * V)),
        "remote_point_force": point,
        "incident_wave": 0.5 * point,
        "paper_eq5": np.sqrt(2.0) * point,
    }
    for load in LOAD_CASES:
        for lat in (None, CHAIN, chain(0.0, 1.0)):
            got = atlas.force_ratio(V, load, lattice=lat)
            np.testing.assert_allclose(got, want[load], rtol=4e-16, atol=0, err_msg=load)
        np.testing.assert_allclose(CHAIN.force_ratio(V, load, gg), want[load], rtol=4e-16, atol=0)


@pytest.mark.parametrize("gamma,beta", [(0.25, 1.0), (0.0, 2.0), (-0.1, 0.5), (0.2, 0.7)])
def test_far_field_tension_is_c2_B(gamma, beta):
    # F = c^2 B with B the far-field slope of the computed profile (steady_state(...).B),
    # independent of the closed-form G/G0 the relation uses; G/G0 closed form vs far field
    # agree to ~1e-14 (tests/lattices/test_lattice.py), so 1e-9 leaves room for the solver's error.
    lat = chain(gamma, beta)
    for x in (0.3, 0.6, 0.9):
        v = x * lat.c
        B = atlas.steady_state(v, lattice=lat).B
        F = float(atlas.force_ratio(v, "far_field_tension", lattice=lat))
        assert F == pytest.approx(lat.c2 * B, rel=1e-9)
        # the point force adds the strain v B/c of the wave running away behind the load:
        # F = c (c + v) B; the incident step wave is the point force 2 c^2 a
        P = float(atlas.force_ratio(v, "remote_point_force", lattice=lat))
        assert P == pytest.approx(lat.c * (lat.c + v) * B, rel=1e-9)
        a = float(atlas.force_ratio(v, "incident_wave", lattice=lat))
        assert 2.0 * lat.c2 * a == pytest.approx(P, rel=1e-14)


def test_limits_gamma_to_0_beta_to_1():
    # gamma = 1e-9, beta = 1 + 1e-9: the profile reproduces the chain within 1.4e-8
    # (tests/lattices/test_lattice.py), the force moves by O(1e-9) through c and beta
    near = chain(1e-9, 1.0 + 1e-9)
    for load in LOAD_CASES:
        got = atlas.force_ratio(V[1:], load, lattice=near)
        np.testing.assert_allclose(got, atlas.force_ratio(V[1:], load), rtol=1e-7)


def test_scaling_with_beta_at_gamma_0():
    # gamma = 0: h does not depend on beta, g = h + beta; no exact scaling, but at fixed v the
    # ratio F(beta)/sqrt(beta G/G0(beta)) is the chain's kinematic factor (1 + v)/sqrt(1 - v^2)
    lat = chain(0.0, 2.0)
    gg = atlas.energy_ratio(V, lat)
    F = atlas.force_ratio(V, "remote_point_force", lattice=lat)
    np.testing.assert_allclose(F / np.sqrt(2.0 * gg), np.sqrt((1 + V) / (1 - V)), rtol=1e-14)


def test_bad_speed_and_load():
    lat = chain(-0.1, 2.0)  # c = 0.7746
    with pytest.raises(ValueError, match=r"v = 0\.8 is at or above the top speed 0\.7694153625"):
        atlas.force_ratio(0.8, lattice=lat)
    with pytest.raises(ValueError, match="load must be one of"):
        atlas.force_ratio(0.5, "push", lattice=lat)
    with pytest.raises(ValueError, match="lattice must be an atlas.lattices.base.Lattice"):
        atlas.force_ratio(0.5, lattice={"gamma": 0.1})


def test_simulation_confirms_force_speed_quick():
    # The time-domain chain with the same gamma and beta, loaded by the atlas force at a target
    # speed, runs at that speed: 0.5 % is the acceptance bound (measured at N = 400:
    # 1.1e-4 and 3.6e-4 on these two runs, <= 9.2e-4 on all 12 at N = 400; N = 2000 in make
    # verify: <= 4.7e-6, so the short chain, not the relation, sets the error here).
    from atlas.simulation.campaign import run_task
    from pipelines.verify_lattice import QUICK_SIM, TOLERANCE, build_tasks, rows_of

    cases = [
        {"lattice": chain(0.2, 0.7).to_mapping(), "load": "remote_point_force"},
        {"lattice": chain(-0.1, 2.0).to_mapping(), "load": "incident_wave"},
    ]
    cases = [{**c, "speeds_over_c": [0.7]} for c in cases]
    tasks = build_tasks(cases, QUICK_SIM)
    rows = rows_of(tasks, [run_task(t) for t in tasks])
    for r in rows:
        assert r["regime"] == "steady", r
        assert abs(r["relative_error"]) <= TOLERANCE, r

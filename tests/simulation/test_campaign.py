"""The campaigns' task building and scheduling (``atlas.simulation.campaign``): a steady start's
sized chain resolved where the task runs, runs in batches and in any submission order, the
atlas curves as jobs of a few speeds. Each is a rearrangement of the same pure computations,
so the checks are bit for bit against the direct route. Units: v in v_c, forces F/(k u_s),
lattice spacings.
"""

from __future__ import annotations

import numpy as np
import pytest

from atlas.core.parallel import executor
from atlas.simulation import campaign
from atlas.simulation.stability import SIZED_MIN_SPEED, sized_start, waves_return
from atlas.simulation.steady_state import steady_ratio

SIM = {
    "n_masses": 300,
    "n0": 40,
    "dt": 0.02,
    "left_layer": 15,
    "right_layer": 30,
    "stop_margin": 30,
    "t_end": 60.0,
    "pseudo_span": 2,
    "engine": "auto",
    "early_stop": True,
}


def _steady(v, **extra):
    return {
        "criterion": "brittle",
        "params": {},
        "load": "remote_point_force",
        "force": 3.0,
        "start": "steady",
        "v_start": v,
        "sim": dict(SIM),
        "psi_table": None,
        "start_state": "faded",
        **extra,
    }


def test_a_sized_chain_is_the_one_built_beside_the_task():
    # v = 0.3: the chain's ends send the radiated waves back (c_g < -v behind or c_g > v
    # ahead), so the start gets stability.sized_start's chain with the campaign's engine
    # settings; v = 0.6: they do not, the task keeps the campaign's chain. Either way the
    # request is dropped, and resolving twice changes nothing.
    assert waves_return(0.3) and not waves_return(0.6) and SIZED_MIN_SPEED < 0.3
    got = campaign.resolve_task(_steady(0.3, steady_chain_failures=50))
    want = _steady(0.3)
    want.update(sized_start(0.3, n_failures=50, memory=0.0, dt=SIM["dt"]))
    want["sim"].update({k: SIM[k] for k in campaign.SIZED_KEEPS})
    assert got == want
    assert got["sim"]["n_masses"] > SIM["n_masses"]
    assert campaign.task_key(got) == campaign.task_key(want)
    assert campaign.resolve_task(got) is got
    fast = campaign.resolve_task(_steady(0.6, steady_chain_failures=50))
    assert fast == _steady(0.6)
    rest = {**_steady(0.3, steady_chain_failures=50), "start": "rest", "v_start": float("nan")}
    assert campaign.resolve_task(rest)["sim"] == SIM


def test_batches_and_order_return_the_same_runs_in_task_order():
    # brittle runs from rest at three forces: results in task order and bit for bit those of
    # run_task, whatever the submission order and the batch size
    tasks = [
        {**_steady(float("nan")), "start": "rest", "force": f, "sim": dict(SIM)}
        for f in (2.6, 3.0, 3.4)
    ]
    want = [campaign.run_task(t) for t in tasks]
    with executor(serial=True) as ex:
        got = campaign.run_all_stored(tasks, None, desc="t", ex=ex, order=[2, 0, 1], batch=2)
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g["fail_index"], w["fail_index"])
        np.testing.assert_array_equal(g["fail_time"], w["fail_time"])
    assert want[0]["fail_time"].size != want[2]["fail_time"].size  # the forces differ
    with pytest.raises(ValueError, match="permutation"):
        campaign.run_all_stored(tasks, None, desc="t", ex=ex, order=[0, 0, 1])
    with pytest.raises(ValueError, match="batch"):
        campaign.run_all_stored(tasks, None, desc="t", ex=ex, batch=0)


def test_curves_as_jobs_equal_the_whole_curve():
    # each speed is its own solve and evaluation: chunks of 3 speeds on an executor give the
    # floats of one steady_ratio call on every speed
    v = np.round(np.arange(0.2, 0.9001, 0.05), 4)
    pars = [("incubation", {"tau": 1.0}), ("tuler_butcher", {"D": 0.1})]
    with executor(serial=True) as ex:
        got = campaign.campaign_ratios(pars, v, ex, chunk=3)
    for (c, p), (ratio, adm) in zip(pars, got, strict=True):
        r0, a0 = steady_ratio(c, p, v)
        np.testing.assert_array_equal(ratio, r0)
        np.testing.assert_array_equal(adm, a0)
    assert np.any(got[0][1]) and not np.all(got[0][1])  # both admissible and inadmissible

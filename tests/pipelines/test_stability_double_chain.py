"""The double chain's steady states from rest, kicked (pipelines.stability_double_chain) on
parameter set A, double_chain(k2=0.5, m2=1, kappa=1), brittle: a subsonic and a supersonic
state are reached and stable, a state of the falling supersonic branch just above c+ is left
(unstable), and the cube carries the labels as CF flags. Units: speeds c1, forces k1 w0.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

from atlas.lattices.registry import lattice_from_mapping
from atlas.simulation.stability import LABELS
from pipelines import stability_double_chain as sdc


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("stability_double_chain") / "stability_double_chain.nc"
    assert sdc.main(["--quick", "--out", str(out)]) == 0
    with xr.open_dataset(out) as ds:
        return ds.load()


def _row(ds, v):
    return ds.isel(state=int(np.argmin(np.abs(ds.speed.values - v))))


@pytest.mark.slow
@pytest.mark.parametrize("v, band", [(0.6, "subsonic"), (0.93, "supersonic")])
def test_reached_states_are_stable(quick, v, band):
    r = _row(quick, v)
    # the run from rest settles on its load's state: the mean speed of 250 failures after the
    # restart within 1e-4 (measured 9e-5 at 0.6, 1e-6 at 0.93; verify_lattice: <= 4.3e-4)
    assert abs(float(r.speed_reached) / v - 1.0) < 1e-4
    assert str(r.band_reached.values) == band
    assert bool(r.holds)
    assert LABELS[int(r.stability)] == "stable"
    # the kick's response decays algebraically (the chains radiate): alpha 1.62 +- 0.11 at
    # 0.6, 1.52 +- 0.25 at 0.93; no geometric growth (mu < 1 by more than 3 SE)
    assert float(r.exponent) - 3 * float(r.exponent_error) > 0.5
    assert float(r.multiplier) + 3 * float(r.multiplier_error) < 1.0


@pytest.mark.slow
def test_falling_branch_state_is_left(quick):
    # v* = 0.875: F1 falls with v from 21.6 at 0.8709 to 11.0 at 0.91; from rest at its
    # forces the crack runs away to 0.9557, not an attractor: unstable
    r = _row(quick, 0.875)
    assert str(r.band_of_load.values) == "supersonic"
    assert float(r.speed_reached) > 0.875 * (1 + 10 * sdc.REACHED_TOL)
    assert not bool(r.holds)
    assert LABELS[int(r.stability)] == "unstable"
    # it lands on the rising branch's state of the same chain-1 force: F1 at the speed reached
    # within 1 % of the applied F1 (measured 0.5 %; 0.0015 %, 0.1 %, 0.26 % at 0.88, 0.89, 0.9)
    lat = lattice_from_mapping(sdc.LATTICE)
    vr = float(r.speed_reached)
    f1 = float(lat.force_ratio(vr, "remote_point_force", lat.energy_ratio(vr))[0])
    assert abs(f1 / float(r.force_chain1) - 1.0) < 1e-2


def test_cube_flags(quick):
    assert quick.sizes["state"] == len(sdc.QUICK_SPEEDS)
    assert quick.stability.attrs["flag_meanings"].split() == list(LABELS)
    assert quick.law.attrs["flag_meanings"].split() == ["undecided", "geometric", "algebraic"]
    assert '"name": "double_chain"' in quick.attrs["atlas_lattice"]
    f1 = quick.force_chain1.values
    assert all(math.isfinite(x) and x > 0 for x in f1)


def test_same_numbers_twice(quick):
    # the state's numbers are a pure function of its settings: a second measurement of 0.93
    # gives the cube's numbers to the last bit
    r = sdc.measure_state(0.93)
    row = _row(quick, 0.93)
    assert r["speed_reached"] == float(row.speed_reached)
    assert r["tail"]["mu"] == float(row.multiplier)
    assert r["tail"]["alpha"] == float(row.exponent)

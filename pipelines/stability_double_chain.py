"""Stability of the dissimilar double chain's steady states (``make stability-double-chain``).

The double chain (``atlas.lattices.double_chain``) has no steady start with its past (the
start-state recipes of ``atlas.simulation.steady_state`` take the chain family only), so its
states are reached from rest and perturbed there, brittle criterion, remote point forces:

1. **From rest**: both chains loaded with the balanced point forces (F1, F2) of the target speed
   v* (``Lattice.force_ratio``, units of k1 w0) break ``N_SETTLE`` bonds (the transient of
   ``pipelines.verify_lattice.transient_end`` is over after 230-350 supersonic bonds at 1e-3,
   a few tens at 1e-2).
2. **Restart**: from that run's final displacements and velocities (both rows) with the tip at
   its first intact bond, twice: as it is (the *reference*) and with chain 1's mass at the tip
   displaced by ``KICK`` w0 (the stability map's kick, ``atlas.simulation.stability.KICK``;
   delta = KICK/v). Each breaks ``N_FAILURES`` more bonds.
3. **Response** r_n (the change of the n-th failure interval over delta, reference subtracted)
   fitted as in the stability map (``atlas.simulation.stability.decay_fit`` on the tail
   [50, K), blocks of 10): multiplier, exponent, law, period; ``classify`` gives the label.

A state that holds but is not stable at dt = 0.01 is measured again at dt/2 (as the stability
map; ``coarse_stability`` keeps the first label). A state is ``unstable`` also where the run
from rest does not stay on it: the reference's mean speed ``speed_reached`` is off v* by more
than ``REACHED_TOL`` (the state is not an attractor of the run from rest at its own forces), its
intervals leave 1/v by more than ``HOLD_TOL``, or it arrests (speed 0).

Measured (parameter set A, double_chain(k2=0.5, m2=1, kappa=1); c2 = 0.7071, c+ = 0.8660,
supersonic states from 0.87088; docs/science.md note 19): subsonic 0.4-0.65 and supersonic
0.93, 0.95 are reached within 1.1e-3 and stable (kick response decaying algebraically, alpha
0.67-2.6); at the forces of the falling supersonic branch just above c+ (dF1/dv < 0 up to
v = 0.907: 0.875-0.9) the run from rest runs away to the rising branch's state of the same F1
(0.914-0.956): those states are unstable.

Writes a NetCDF cube (dimension ``state``, the stability map's variable names: ``speed``,
``stability`` with its flag meanings, ``law``, ``multiplier``, ``exponent``, ``period``, ...)
through a temporary file and a rename. Units: k1 = m1 = 1, spacing 1, c1 = 1; forces over
k1 w0; times in 1/c1.

Usage: ``python -m pipelines.stability_double_chain [--quick] [--out PATH]``.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

import numpy as np

from atlas.core.files import atomic_write
from atlas.cubes.io import netcdf_bytes
from atlas.lattices.registry import lattice_from_mapping
from atlas.simulation import stability as st

#: parameter set A (atlas/configs/double_chain.toml)
LATTICE = {"name": "double_chain", "k2": 0.5, "m2": 1.0, "kappa": 1.0}
#: target speeds: subsonic (v < c2 = 0.7071) and supersonic (0.87088 < v < 1); 0.875-0.9 lie on
#: the falling branch of F1(v) just above c+
SPEEDS = (0.3, 0.4, 0.5, 0.6, 0.65, 0.875, 0.88, 0.89, 0.9, 0.91, 0.93, 0.95, 0.97)
QUICK_SPEEDS = (0.6, 0.875, 0.93)
#: bonds broken from rest before the restart, and after it
N_SETTLE = 250
N_FAILURES = 250
#: the restart's kick (units of w0) and the tolerances of "reached" (relative speed) and "holds"
KICK = st.KICK
REACHED_TOL = 2e-3
HOLD_TOL = 2e-2
#: two rows of 2400 masses, pre-crack 200, point loads at site 100, dt = 0.01, absorbing ends
#: (pipelines.verify_lattice.DOUBLE_CHAIN_SIM with room for 500 failures and a left layer of 20:
#: without it the long waves reflected at the left end swing the subsonic intervals, 3.6 % at
#: v = 0.4 against 1.4 % with it, and the kick at 0.4 and 0.5 did not decay: alpha 0.16 +- 0.17,
#: 0.56 +- 0.12 against 0.67 +- 0.08, 1.01 +- 0.12; supersonic states unchanged)
SIM = dict(n_masses=2400, n0=200, load_site=100, dt=0.01, left_layer=20, right_layer=60,
           stop_margin=60)  # fmt: skip
_LAW_CODES = {"undecided": 0, "geometric": 1, "algebraic": 2}


def _run(lat, forces, sim, n_failures, v, **extra):
    """A run of ``n_failures`` failures, given twice the time they take at v plus the load's
    rise (a run that arrests stops there: the state is not reached)."""
    from atlas.simulation import simulate_chain  # lazy: the compiled engine loads numba

    t_end = 2.0 * int(n_failures) / float(v) + 500.0
    return simulate_chain(
        forces, lattice=lat, engine="numba", max_failures=int(n_failures), t_end=t_end, **sim,
        **extra,
    )  # fmt: skip


def measure_state(
    v: float, *, lattice=None, n_settle=N_SETTLE, n_failures=N_FAILURES, dt=None
) -> dict:
    """Every number of the state at target speed v (module docstring): the forces, the band of
    the load and of the speed reached, the reference's mean speed and largest interval
    deviation, the kick response's tail fit and the label."""
    lat = lattice_from_mapping(LATTICE) if lattice is None else lattice
    v = float(v)
    forces = tuple(float(x) for x in lat.force_ratio(v, "remote_point_force", lat.energy_ratio(v)))
    base = dict(SIM) if dt is None else dict(SIM, dt=float(dt))
    rest = _run(lat, forces, base, n_settle, v)
    if np.size(rest.fail_index) < n_settle:  # arrested from rest: the state is not reached
        return _arrested(lat, v, forces, int(np.size(rest.fail_index)))
    tip = int(np.max(rest.fail_index)) + 1
    u, vel = np.array(rest.u, dtype=float), np.array(rest.v, dtype=float)
    kicked = u.copy()
    kicked[0, tip] += KICK
    sim = dict(base, n0=tip)
    ref = _run(lat, forces, sim, n_failures, v, initial_displacement=u, initial_velocity=vel)
    pert = _run(lat, forces, sim, n_failures, v, initial_displacement=kicked, initial_velocity=vel)
    t_ref = np.sort(np.asarray(ref.fail_time, dtype=float))
    reached = (t_ref.size - 1) / (t_ref[-1] - t_ref[0]) if t_ref.size > 1 else math.nan
    dev = float(np.max(np.abs(np.diff(t_ref) * reached - 1.0))) if t_ref.size > 1 else math.inf
    on_state = bool(abs(reached / v - 1.0) < REACHED_TOL)
    holds = bool(on_state and t_ref.size >= n_failures and dev < HOLD_TOL)
    r = st.response(
        {"fail_index": ref.fail_index, "fail_time": ref.fail_time},
        {"fail_index": pert.fail_index, "fail_time": pert.fail_time},
        KICK / v,
    )
    tail = st.decay_fit(r, *st.TAIL_WINDOW)
    band = lat.band(reached) if math.isfinite(reached) else None
    return dict(
        v=v,
        forces=forces,
        band_of_load=lat.band(v).name,
        band_reached=band.name if band is not None else "none",
        speed_reached=float(reached),
        on_state=on_state,
        holds=holds,
        reference_failures=int(t_ref.size),
        reference_deviation=dev,
        compared=int(r.size),
        tail=tail,
        label=st.classify(holds, tail),
        dt=base["dt"],
    )


def _arrested(lat, v, forces, n_broken) -> dict:
    """The row of a state whose run from rest broke fewer than N_SETTLE bonds: speed 0,
    unstable (not an attractor of the run from rest), no response."""
    return dict(
        v=v,
        forces=forces,
        band_of_load=lat.band(v).name,
        band_reached="none",
        speed_reached=0.0,
        on_state=False,
        holds=False,
        reference_failures=n_broken,
        reference_deviation=math.inf,
        compared=0,
        tail=st.decay_fit(np.zeros(0), *st.TAIL_WINDOW),
        label="unstable",
        dt=SIM["dt"],
    )


def run_states(speeds, *, lattice=None) -> list[dict]:
    rows = []
    for v in speeds:
        t0 = time.perf_counter()
        r = measure_state(v, lattice=lattice)
        if r["holds"] and r["label"] != "stable":  # as the stability map: again at dt/2
            r = dict(measure_state(v, lattice=lattice, dt=0.5 * r["dt"]), coarse_label=r["label"])
        rows.append(r)
        print(
            f"double chain v* = {v:.3f}: reached {r['speed_reached']:.5f} ({r['band_reached']}), "
            f"{r['label']} (law {r['tail']['law']}, mu {r['tail']['mu']:.4f}, "
            f"alpha {r['tail']['alpha']:.2f}, dt {r['dt']:g}) {time.perf_counter() - t0:.1f} s",
            flush=True,
        )
    return rows


def dataset(rows, *, lattice_mapping=None):
    """The states as a cube: dimension ``state``, the stability map's variable names."""
    import json

    import xarray as xr

    def col(f, dtype=float):
        return ("state", np.array([f(r) for r in rows], dtype=dtype))

    flags = {
        "flag_values": np.arange(len(st.LABELS), dtype=np.int64),
        "flag_meanings": " ".join(st.LABELS),
    }
    law_flags = {"flag_values": np.arange(3, dtype=np.int64), "flag_meanings": " ".join(_LAW_CODES)}
    ds = xr.Dataset(
        {
            "speed": col(lambda r: r["v"]),
            "force_chain1": col(lambda r: r["forces"][0]),
            "force_chain2": col(lambda r: r["forces"][1]),
            "speed_reached": col(lambda r: r["speed_reached"]),
            "band_of_load": col(lambda r: r["band_of_load"], object),
            "band_reached": col(lambda r: r["band_reached"], object),
            "holds": col(lambda r: r["holds"], bool),
            "reference_failures": col(lambda r: r["reference_failures"], np.int64),
            "reference_deviation": col(lambda r: r["reference_deviation"]),
            "stability": col(lambda r: st.LABELS.index(r["label"]), np.int64),
            "law": col(lambda r: _LAW_CODES[r["tail"]["law"]], np.int64),
            "multiplier": col(lambda r: r["tail"]["mu"]),
            "multiplier_error": col(lambda r: r["tail"]["mu_se"]),
            "exponent": col(lambda r: r["tail"]["alpha"]),
            "exponent_error": col(lambda r: r["tail"]["alpha_se"]),
            "period": col(lambda r: r["tail"]["period"]),
            "compared_failures": col(lambda r: r["compared"], np.int64),
            "dt": col(lambda r: r["dt"]),
            "coarse_stability": col(
                lambda r: st.LABELS.index(r.get("coarse_label", r["label"])), np.int64
            ),
        },
        coords={"state": np.arange(len(rows))},
    )
    ds["stability"].attrs.update(long_name="stability of the steady state", **flags)
    ds["coarse_stability"].attrs.update(long_name="stability at the base time step", **flags)
    ds["law"].attrs.update(long_name="law of the kick response's tail", **law_flags)
    ds["speed"].attrs.update(long_name="target steady speed v*", units="c1")
    ds["speed_reached"].attrs.update(long_name="mean speed of the restarted reference", units="c1")
    for name, text in (
        ("force_chain1", "point force on chain 1 (units of k1 w0)"),
        ("force_chain2", "point force on chain 2 (units of k1 w0)"),
        ("multiplier", "fitted multiplier per failure of the kick response's tail envelope"),
        ("exponent", "fitted exponent alpha of the tail envelope ~ n^-alpha"),
        ("period", "period in failures of the response's strongest component"),
        ("reference_deviation", "max |interval v_reached - 1| of the restarted reference"),
    ):
        ds[name].attrs["long_name"] = text
    ds.attrs.update(
        title="Stability of the double chain's steady states (brittle, remote point forces)",
        atlas_lattice=json.dumps(lattice_mapping or LATTICE, sort_keys=True),
        criterion="brittle",
        numerics_kick=KICK,
        numerics_n_settle=N_SETTLE,
        numerics_n_failures=N_FAILURES,
        numerics_reached_tolerance=REACHED_TOL,
        numerics_hold_tolerance=HOLD_TOL,
        numerics_dt=SIM["dt"],
    )
    return ds


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    ap.add_argument("--quick", action="store_true", help=f"the speeds {QUICK_SPEEDS} only")
    ap.add_argument("--out", default="outputs/stability_double_chain.nc")
    args = ap.parse_args(argv)
    out = Path(args.out)
    t0 = time.perf_counter()
    ds = dataset(run_states(QUICK_SPEEDS if args.quick else SPEEDS))
    os.makedirs(out.parent, exist_ok=True)
    # the one HDF5 path (under its lock), published by an atomic rename of a unique temporary
    atomic_write(out, netcdf_bytes(ds))
    print(f"wrote {out}: {ds.sizes['state']} states in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

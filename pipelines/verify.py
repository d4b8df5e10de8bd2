"""Verify stage: time-domain chain simulations against the steady-state atlas.

For every case of the configuration (criterion with a simulator kernel, its parameters, load,
forces or target speeds, start from rest or from the Wiener-Hopf steady state) run the chain
(``atlas.simulation``, compiled engine), measure the steady speed and regime, and compare with
every steady speed of the atlas force relation of the same load case at that force
(``steady_speed``/``steady_admissible``; ``predicted_speed`` = the admissible one nearest to the
measured speed), and with the paper's eq:fove0 convention (``force_paper_eq5``). Runs execute in
parallel on the atlas executors; the dataset (stage "simulation" of ``atlas.cubes.schema``) is
written
atomically by ``atlas.cubes.io.write_cube``. Serial and parallel runs give identical data (the wall
time and throughput aside).

Units: k = M = 1, spacing 1, v_c = 1; forces F/(k u_s) (incident_wave: the strain amplitude
a/u_s, reported as force = k a); tau, D in 1/v_c; d in lattice spacings.

The lattice is the runs' own: ``config["lattice"]`` may give a lattice mapping
(``Lattice.to_mapping()``, e.g. ``chain(gamma, beta)``; default Slepyan's chain), which the
simulator runs through its time-domain model. The force curves, the atlas forces at
target speeds, the steady speeds at a force, the steady starts (``campaign.run_task``) and the
rows' atlas forces then use that lattice's profile and force relation (``Lattice.force_ratio``)
and its speed range 0 < v < c (``curve_v`` and target speeds are absolute speeds, below c).
Slepyan's chain takes exactly the historical calls (the default datasets are unchanged).

Usage: ``python -m pipelines.verify [--quick] [--out PATH] [--processes N | --workers N |
--scheduler ADDRESS | --serial]``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import xarray as xr

import atlas
from atlas.criteria.registry import get_criterion
from atlas.simulation.campaign import (
    CampaignConfig,
    build_verify_tasks,
    pad,
    param_text,
    run_all,
)
from atlas.simulation.observables import crack_observables
from atlas.simulation.steady_state import force_curve

# Quick configuration: part of the test suite. Chains of 400 masses, dt = 0.02; measured speed
# errors against the atlas < 5e-4 for v <= 0.76 (tests/simulation/test_simulate.py).
QUICK_CONFIG = {
    "cases": [
        {
            "criterion": "brittle",
            "params": {},
            "load": "remote_point_force",
            "forces": [1.5, 2.0, 3.0],
        },
        {
            "criterion": "incubation",
            "params": {"tau": 1.0},
            "load": "remote_point_force",
            "forces": [2.0, 3.0],
        },
        {
            "criterion": "incubation_pseudo",
            "params": {"tau": 1.0},
            "load": "remote_point_force",
            "forces": [2.0],
        },
        {
            "criterion": "tuler_butcher",
            "params": {"D": 0.1},
            "load": "incident_wave",
            "forces": [1.25],
        },
        {
            "criterion": "generalised_tuler_butcher",
            "params": {"D": 0.1, "p": 3.0},
            "load": "remote_point_force",
            "forces": [3.0],
        },
        {
            "criterion": "structural_temporal",
            "params": {"tau": 1.0, "d": 0.5},
            "load": "remote_point_force",
            "forces": [3.0],
        },
    ],
    "sim": {
        "n_masses": 400,
        "n0": 40,
        "dt": 0.02,
        "left_layer": 15,
        "right_layer": 30,
        "stop_margin": 40,
        "t_end": 1500.0,
        "pseudo_span": 2,
        "early_stop": True,
    },
    "curve_v": [round(x, 4) for x in np.arange(0.2, 0.951, 0.025)],
}

_IT_FORCES = {1.0: [1.8, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0], 5.0: [2.5, 3.0, 4.0, 5.0, 6.0, 8.0]}
_TB_FORCES = [1.9, 2.2, 2.5, 3.0, 3.5, 4.0]
# Low subsonic range: target speeds in [0.08, 0.27] on admissible stretches of the
# point-force curve (the forces are the atlas forces there); each run from rest and from the
# steady state at that speed.
_LOW_SPEED = {
    ("incubation", 3.0): [0.18, 0.2, 0.24],
    ("incubation", 5.0): [0.15, 0.18, 0.21],
    ("incubation", 10.0): [0.09, 0.12, 0.16],
    ("tuler_butcher", 0.03): [0.18, 0.2, 0.26],
    ("tuler_butcher", 0.1): [0.15, 0.19, 0.26],
}
_NEW_CRITERIA = [
    ("generalised_tuler_butcher", {"D": 0.1, "p": 3.0}, [2.5, 3.0, 4.0]),
    ("generalised_tuler_butcher", {"D": 0.05, "p": 1.5}, [2.5, 3.0, 4.0]),
    ("structural_temporal", {"tau": 1.0, "d": 0.5}, [2.5, 3.0, 4.0]),
    ("structural_temporal", {"tau": 3.0, "d": 1.0}, [3.0, 4.0, 5.0]),
]


def _pname(criterion):
    return get_criterion(criterion).parameter_names[0]


# Full configuration (``make verify``): every criterion with a kernel and every load case,
# 2000-mass chains as in the paper, dt = 0.01. incident_wave forces are strain amplitudes a = F/2
# of the point-force set (same crack). far_field_tension runs start from the steady state at the
# predicted speed: from rest the reverberations between the tip and the free end die out too
# slowly. pseudo_span 2: the paper's two-failure estimate (span 1) is period-2 unstable at
# tau = 5.
FULL_CONFIG = {
    "cases": (
        [
            {
                "criterion": "brittle",
                "params": {},
                "load": "remote_point_force",
                "forces": [1.3, 1.5, 1.7, 2.0, 2.5, 3.0, 3.5, 4.0],
            },
            {
                "criterion": "brittle",
                "params": {},
                "load": "incident_wave",
                "forces": [0.65, 0.75, 0.85, 1.0, 1.25, 1.5, 1.75, 2.0],
            },
            {
                "criterion": "brittle",
                "params": {},
                "load": "incident_wave",
                "forces": [0.75],
                "start": "steady",
            },
            {
                "criterion": "brittle",
                "params": {},
                "load": "far_field_tension",
                "forces": [1.15, 1.25, 1.4, 1.6],
                "start": "steady",
            },
        ]
        + [
            {
                "criterion": c,
                "params": {"tau": tau},
                "load": load,
                "forces": [f * (0.5 if load == "incident_wave" else 1.0) for f in _IT_FORCES[tau]],
            }
            for c in ("incubation", "incubation_pseudo")
            for tau in (1.0, 5.0)
            for load in ("remote_point_force", "incident_wave")
        ]
        + [
            {
                "criterion": "tuler_butcher",
                "params": {"D": 0.1},
                "load": load,
                "forces": [f * (0.5 if load == "incident_wave" else 1.0) for f in _TB_FORCES],
            }
            for load in ("remote_point_force", "incident_wave")
        ]
        + [
            {
                "criterion": c,
                "params": {_pname(c): p},
                "load": "remote_point_force",
                "speeds": speeds,
                "start": start,
            }
            for (c, p), speeds in _LOW_SPEED.items()
            for start in ("rest", "steady")
        ]
        + [
            {"criterion": c, "params": params, "load": "remote_point_force", "forces": forces}
            for c, params, forces in _NEW_CRITERIA
        ]
    ),
    "sim": {
        "n_masses": 2000,
        "n0": 100,
        "dt": 0.01,
        "left_layer": 40,
        "right_layer": 40,
        "stop_margin": 80,
        "t_end": 8000.0,
        "pseudo_span": 2,
        "early_stop": True,
    },
    "curve_v": [round(x, 4) for x in np.arange(0.06, 0.9701, 0.01)],
}

MAX_ROOTS = 8


def _row(task, result):
    from atlas.simulation.campaign import task_lattice

    c, params, load = task["criterion"], task["params"], task["load"]
    lat = task_lattice(task)  # None: Slepyan's chain (the historical calls)
    c_wave = 1.0 if lat is None else lat.c
    o = crack_observables(
        result["fail_index"],
        result["fail_time"],
        result["t_end"],
        ahead=result["ahead"],
        opening=result["opening"],
    )
    v = o["speed"]
    roots = task["roots"]
    adm = [r for r, ok in roots if ok]
    if task["start"] == "steady":
        vp = task["v_start"]
    elif adm and np.isfinite(v) and v > 0 and o["regime"] != "arrested":
        vp = min(adm, key=lambda r: abs(r - v))
    else:
        vp = adm[0] if adm else float("nan")
    fa = fp = float("nan")
    if np.isfinite(v) and 0 < v < c_wave and (lat is None or lat.c * 0.02 <= v):
        fa = float(force_curve(c, params, load, v, lattice=lat)[0][0])
        ratio = float(np.asarray(atlas.force_ratio(v, load=load, lattice=lat)).ravel()[0]) / fa
        fp = (
            float(np.asarray(atlas.force_ratio(v, load="paper_eq5", lattice=lat)).ravel()[0])
            / ratio
        )
        if load == "incident_wave":
            # eq:fove0 read as a point force; the wave carries F/2 (chain(gamma, beta): a step
            # wave of strain a acts as a point force 2 c^2 a, Lattice.force_ratio)
            fp = fp / 2.0 if lat is None else fp / (2.0 * lat.c2)
        elif load == "far_field_tension":
            fp = float("nan")  # eq:fove0 is a remote-force relation
    wall = result["wall_time"]
    return {
        "criterion": c,
        "load": load,
        "start": task["start"],
        "parameters": param_text(params),
        **{k: float(params.get(k, np.nan)) for k in ("tau", "D", "p", "d")},
        "parameter": float(next(iter(params.values()))) if params else float("nan"),
        "force": task["force"],
        "speed": v,
        "speed_spread": o["speed_spread"],
        "regime": o["regime"],
        "predicted_speed": vp,
        "steady_speed": [r for r, _ in roots][:MAX_ROOTS],
        "steady_admissible": [ok for _, ok in roots][:MAX_ROOTS],
        "force_atlas_at_speed": fa,
        "force_paper_eq5": fp,
        "opening": o["opening"],
        "n_failures": o["n_failures"],
        "wall_time": wall,
        "mass_steps_per_s": result["mass_steps"] / wall if wall > 0 else float("nan"),
        "max_u_beyond_window": result["max_u_beyond_window"],
        "simulated_time": float(result["t_end"]),
        "stop_reason": str(result.get("stop_reason", "t_end")),
    }


def run_verify(config=None, *, executor=None) -> xr.Dataset:
    """Run every configured simulation and return the stage "simulation" Dataset.

    ``executor``: keyword arguments of ``atlas.core.parallel.executor`` (default 2 processes;
    ``{"serial": True}``, ``{"workers": 2}``, ``{"scheduler": ADDRESS}``).
    """
    from atlas.core.parallel import executor as make_executor

    config = QUICK_CONFIG if config is None else config
    t0 = time.perf_counter()
    opts = {"processes": 2} if executor is None else dict(executor)
    with make_executor(**opts) as ex:
        tasks, curves = build_verify_tasks(config, ex)
        t1 = time.perf_counter()
        results = run_all(tasks, desc="verify runs", ex=ex, order=_cost_order(tasks))
    t2 = time.perf_counter()
    rows = [_row(t, r) for t, r in zip(tasks, results, strict=True)]
    stages = {
        "atlas_wall_time_s": round(t1 - t0, 1),
        "runs_wall_time_s": round(t2 - t1, 1),
        "runs_cpu_time_s": round(float(sum(r.get("cpu_s", 0.0) for r in results)), 1),
    }
    return _to_dataset(rows, config, tasks, curves, wall=time.perf_counter() - t0, stages=stages)


def _cost_order(tasks) -> list[int]:
    """Submission order, most expensive first (a fixed estimate, never a timing, so the tasks
    and their results do not depend on it): slow cracks run longest, the structural-temporal
    kernel costs ~4x per step."""

    def cost(t):
        v = t["v_start"] if np.isfinite(t["v_start"]) and t["v_start"] > 0 else 0.05
        w = get_criterion(t["criterion"]).kernel_cost
        return -w / max(v, 0.05)

    return sorted(range(len(tasks)), key=lambda j: (cost(tasks[j]), j))


def _to_dataset(rows, config, tasks, curves, *, wall, stages=None) -> xr.Dataset:
    from atlas.cubes.io import make_cube

    cv = np.asarray(config["curve_v"], dtype=float)
    keys = list(curves)
    width = max([len(r["steady_speed"]) for r in rows] + [1])
    scalar = [k for k in rows[0] if k not in ("steady_speed", "steady_admissible")]
    variables = {k: np.array([r[k] for r in rows]) for k in scalar}
    variables["n_failures"] = variables["n_failures"].astype(np.int64)
    variables["steady_speed"] = pad([r["steady_speed"] for r in rows], width)
    variables["steady_admissible"] = pad(
        [r["steady_admissible"] for r in rows], width, fill=False, dtype=bool
    )
    variables.update(
        curve_criterion=np.array([k[0] for k in keys], dtype=object),
        curve_load=np.array([k[2] for k in keys], dtype=object),
        curve_parameters=np.array([k[1] for k in keys], dtype=object),
        curve_parameter=np.array(
            [float(next(iter(curves[k][2].values()))) if curves[k][2] else np.nan for k in keys]
        ),
        curve_force=np.array([curves[k][0] for k in keys]).reshape(len(keys), cv.size),
        curve_admissible=np.array([curves[k][1] for k in keys]).reshape(len(keys), cv.size),
    )
    coords = {
        "run": np.arange(len(rows)),
        "curve": np.arange(len(keys)),
        "curve_v": cv,
        "root": np.arange(width),
    }
    cases = [{k: v for k, v in c.items()} for c in config["cases"]]
    cfg = CampaignConfig(
        "Admissibility Atlas: time-domain verification of the steady-state atlas",
        {
            "cases": cases,
            "sim": config["sim"],
            "curve_v": list(cv),
            **({"lattice": config["lattice"]} if config.get("lattice") else {}),
        },
    )
    numerics = {f"sim_{k}": (v if v is not None else "None") for k, v in config["sim"].items()}
    numerics["engine"] = "numba (atlas.simulation.numba_kernels)"
    numerics["wall_time_s"] = round(float(wall), 1)
    # machine dependent (the serial-parallel identity compares the data variables)
    numerics.update(stages or {})
    ds = make_cube(
        "simulation", coords, variables, config=cfg, numerics=numerics, detail=f"{len(rows)} runs"
    )
    return ds


def write_dataset(ds: xr.Dataset, path):
    """Publish atomically through atlas.cubes.io (temporary file, then rename)."""
    from atlas.cubes.io import write_cube

    return write_cube(ds, path)


def executor_options(args) -> dict:
    if args.serial:
        return {"serial": True}
    if args.workers:
        return {"workers": args.workers}
    if args.scheduler:
        return {"scheduler": args.scheduler}
    return {"processes": args.processes}


def add_executor_arguments(ap):
    ap.add_argument("--processes", type=int, default=2, help="local processes (default 2)")
    ap.add_argument("--workers", type=int, default=None, help="dask LocalCluster workers")
    ap.add_argument("--scheduler", default=None, help="address of a dask scheduler")
    ap.add_argument("--serial", action="store_true", help="run in this process")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    ap.add_argument("--quick", action="store_true", help="the quick configuration")
    ap.add_argument("--out", default="outputs/simulation.nc")
    ap.add_argument(
        "--figure",
        default=None,
        help="also draw the simulated points on the atlas curves to FIGURE.png/.pdf "
        "(default: figures/verification next to --out)",
    )
    add_executor_arguments(ap)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    ds = run_verify(QUICK_CONFIG if args.quick else FULL_CONFIG, executor=executor_options(args))
    write_dataset(ds, args.out)
    print(f"wrote {args.out}: {ds.sizes['run']} runs in {time.perf_counter() - t0:.1f} s")
    # the figure reads the dataset just written (plotting computes no physics)
    from atlas.plotting.style import save_figure
    from atlas.plotting.verification import plot_verification

    stem = args.figure or os.path.join(os.path.dirname(args.out) or ".", "figures", "verification")
    os.makedirs(os.path.dirname(stem) or ".", exist_ok=True)
    from atlas.cubes.io import open_netcdf

    for path in save_figure(plot_verification(open_netcdf(args.out)), stem):
        print(f"wrote {path}")
    # ---- chain(gamma, beta): force-speed relations by simulation (pipelines/verify_lattice.py,
    # 12 runs, a separate JSON next to --out) ----
    from pipelines.verify_lattice import main as verify_lattice_main

    lattice_out = os.path.join(os.path.dirname(args.out) or ".", "simulation_lattice.json")
    return verify_lattice_main(
        [*(["--quick"] if args.quick else []), "--out", lattice_out],
        executor=executor_options(args),
    )


if __name__ == "__main__":
    raise SystemExit(main())

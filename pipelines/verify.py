"""Verify stage: time-domain chain simulations against the steady-state atlas.

For every (criterion, parameter, load, force) in the configuration, run ``atlas.simulate_chain``,
measure the steady speed and regime, and compare with the atlas force relation of the same load
case (``predicted_speed``), and with the paper's eq:fove0 convention (``force_paper_eq5``: the
force eq:fove0 would need for the measured speed). Writes ``outputs/simulation.nc`` (dimension
``run``) atomically.

Units: k = M = 1, spacing 1, v_c = 1; forces F/(k u_s) (incident_wave: the strain amplitude a/u_s,
reported as force = k a); tau, D in 1/v_c.

Usage: ``python -m pipelines.verify [--quick] [--out PATH]``.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr
from scipy.optimize import brentq

import atlas
from atlas.simulate import psi_table, simulate_chain, steady_initial_state

# Quick configuration: part of the test suite. Chains of 400 masses, dt = 0.02; measured speed
# errors against the atlas < 5e-4 for v <= 0.76 (tests/test_simulate.py). The atlas curves are
# tabulated coarsely (step 0.025) to keep the stage fast; predicted speeds are refined on the
# exact atlas functions.
QUICK_CONFIG = {
    "cases": [
        {
            "criterion": "brittle",
            "parameter": None,
            "load": "remote_point_force",
            "forces": [1.5, 2.0, 3.0],
        },
        {
            "criterion": "incubation",
            "parameter": 1.0,
            "load": "remote_point_force",
            "forces": [2.0, 3.0],
        },
        {
            "criterion": "incubation_pseudo",
            "parameter": 1.0,
            "load": "remote_point_force",
            "forces": [2.0],
        },
        {"criterion": "tuler_butcher", "parameter": 0.1, "load": "incident_wave", "forces": [1.25]},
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
    },
    "curve_v": [round(x, 4) for x in np.arange(0.2, 0.951, 0.025)],
}

_IT_FORCES = {1.0: [1.8, 2.0, 2.5, 3.0, 3.5, 4.0, 5.0], 5.0: [2.5, 3.0, 4.0, 5.0, 6.0, 8.0]}
_TB_FORCES = [1.9, 2.2, 2.5, 3.0, 3.5, 4.0]

# Full configuration (``make verify``): every criterion and load case, 2000-mass chains as in the
# paper, dt = 0.01. incident_wave forces are strain amplitudes a = F/2 of the point-force set
# (same crack). far_field_tension runs start from the Wiener-Hopf steady state at the predicted
# speed ("start": "steady"): from rest the reverberations between the tip and the free end die
# out too slowly. The brittle incident_wave a = 0.75 (point force 1.5) is run from rest and from
# the steady state: the regime finding (lattice trapping). pseudo_span 2: the paper's
# two-failure estimate (span 1) is period-2 unstable at tau = 5. Roughly an hour on one core.
FULL_CONFIG = {
    "cases": (
        [
            {
                "criterion": "brittle",
                "parameter": None,
                "load": "remote_point_force",
                "forces": [1.3, 1.5, 1.7, 2.0, 2.5, 3.0, 3.5, 4.0],
            },
            {
                "criterion": "brittle",
                "parameter": None,
                "load": "incident_wave",
                "forces": [0.65, 0.75, 0.85, 1.0, 1.25, 1.5, 1.75, 2.0],
            },
            {
                "criterion": "brittle",
                "parameter": None,
                "load": "incident_wave",
                "forces": [0.75],
                "start": "steady",
            },
            {
                "criterion": "brittle",
                "parameter": None,
                "load": "far_field_tension",
                "forces": [1.15, 1.25, 1.4, 1.6],
                "start": "steady",
            },
        ]
        + [
            {
                "criterion": c,
                "parameter": tau,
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
                "parameter": 0.1,
                "load": load,
                "forces": [f * (0.5 if load == "incident_wave" else 1.0) for f in _TB_FORCES],
            }
            for load in ("remote_point_force", "incident_wave")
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
    },
    "curve_v": [round(x, 4) for x in np.arange(0.1, 0.9701, 0.01)],
}


def _criterion_ratio(criterion, parameter, v):
    """u_s/u0 along v: 1 (brittle), Psi (eq:itchain) or Lambda (eq:tbcr)."""
    v = np.atleast_1d(v)
    if criterion == "brittle":
        return np.ones_like(v)
    if criterion in ("incubation", "incubation_pseudo"):
        return np.asarray(atlas.psi(v, parameter)).reshape(v.shape)
    if criterion == "tuler_butcher":
        return np.asarray(atlas.lambda_(v, parameter)).reshape(v.shape)
    raise ValueError(f"criterion={criterion!r}")


def _admissible(criterion, parameter, v):
    v = np.atleast_1d(v)
    if criterion == "brittle":
        return np.asarray(atlas.brittle_admissible(v)).reshape(v.shape)
    if criterion in ("incubation", "incubation_pseudo"):
        return np.asarray(atlas.incubation_admissible(v, parameter)).reshape(v.shape)
    return np.asarray(atlas.tuler_butcher_admissible(v, parameter)).reshape(v.shape)


def force_curve(criterion, parameter, load, v):
    """F/(k u_s) = Phi_load(v) u_s/u0(v) (eq:fove, eq:itforce, eq:TBforce)."""
    v = np.atleast_1d(np.asarray(v, dtype=float))
    phi = np.asarray(atlas.force_ratio(v, load=load)).reshape(v.shape)
    return phi / _criterion_ratio(criterion, parameter, v)


def _curve_kind(criterion):
    return "incubation" if criterion == "incubation_pseudo" else criterion


def atlas_curve(criterion, parameter, load, v) -> tuple[np.ndarray, np.ndarray]:
    """(force F/(k u_s), admissible) of the atlas on the speeds ``v`` (one criterion, load)."""
    v = np.atleast_1d(np.asarray(v, dtype=float))
    with np.errstate(divide="ignore", invalid="ignore"):
        f = force_curve(criterion, parameter, load, v)
    adm = _admissible(criterion, parameter, v)
    f = np.where(np.isfinite(f) & (f > 0), f, np.nan)
    return f, adm & np.isfinite(f)


def predict_speed(force, criterion, parameter, load, *, v_grid=None, curve=None):
    """Highest admissible speed whose atlas force equals ``force`` (NaN if there is none).

    Roots of force_curve(v) - F are bracketed on the tabulated curve (``curve`` = (v, force)
    from ``atlas_curve``, or computed on ``v_grid``, default step 0.01 on [0.1, 0.97]) and
    refined with brentq on the exact atlas functions (xtol 1e-10). The highest root is the
    branch on which F increases with v (the stable one); admissibility is evaluated at the
    root itself.
    """
    if curve is None:
        vg = np.arange(0.1, 0.9701, 0.01) if v_grid is None else np.asarray(v_grid, float)
        with np.errstate(divide="ignore", invalid="ignore"):
            fg = force_curve(criterion, parameter, load, vg)
    else:
        vg, fg = (np.asarray(x, dtype=float) for x in curve)
    fc = fg - force
    ok = np.isfinite(fc)
    f = lambda x: float(force_curve(criterion, parameter, load, x)[0] - force)  # noqa: E731
    roots = []
    for jj in range(vg.size - 1):
        if ok[jj] and ok[jj + 1] and fc[jj] * fc[jj + 1] <= 0:
            if fc[jj] == fc[jj + 1]:
                roots.append(float(vg[jj]))
            else:
                roots.append(brentq(f, vg[jj], vg[jj + 1], xtol=1e-10))
    for r in sorted(roots, reverse=True):
        if bool(_admissible(criterion, parameter, r)[0]):
            return float(r)
    return float("nan")


def _one_run(criterion, parameter, load, force, sim, *, psi_tables, start="rest", v_start=None):
    kw = dict(sim)
    if criterion != "incubation_pseudo":
        kw.pop("pseudo_span", None)
    if criterion in ("incubation", "incubation_pseudo"):
        kw["tau"] = parameter
    if criterion == "incubation_pseudo":
        if parameter not in psi_tables:
            psi_tables[parameter] = psi_table(atlas.psi, parameter)
        kw["psi"] = psi_tables[parameter]
    if criterion == "tuler_butcher":
        kw["D"] = parameter
    if load == "far_field_tension":
        kw["tension_end"] = "free" if start == "steady" else "matched"
    if start == "steady" and np.isfinite(v_start):
        # u0 from F = Phi_load(v) u0 (u_s = 1), whatever the criterion
        u0 = force / float(np.asarray(atlas.force_ratio(v_start, load=load)).ravel()[0])
        u, vel = steady_initial_state(v_start, kw["n_masses"], kw["n0"], u0)
        kw.update(initial_displacement=u, initial_velocity=vel)
    r = simulate_chain(force, criterion=criterion, load=load, **kw)
    return r.observables(), r


def run_verify(config=None) -> xr.Dataset:
    """Run every configured simulation and return the ``run`` Dataset (see module doc).

    Also tabulates, once per (criterion family, parameter, load), the atlas force-speed curve
    on ``config["curve_v"]`` (variables ``curve_*``) that the figure overlays the runs on.
    """
    config = QUICK_CONFIG if config is None else config
    sim = config["sim"]
    cv = np.asarray(config.get("curve_v", np.arange(0.1, 0.9701, 0.01)), dtype=float)
    curves = {}  # (criterion family, parameter, load) -> (force, admissible)
    for case in config["cases"]:
        key = (_curve_kind(case["criterion"]), case["parameter"], case["load"])
        if key not in curves:
            curves[key] = atlas_curve(key[0], key[1], key[2], cv)
    psi_tables = {}
    rows = []
    for case in config["cases"]:
        c, p, load = case["criterion"], case["parameter"], case["load"]
        start = case.get("start", "rest")
        fcur = curves[(_curve_kind(c), p, load)][0]
        for F in case["forces"]:
            vp = predict_speed(float(F), _curve_kind(c), p, load, curve=(cv, fcur))
            o, r = _one_run(
                c, p, load, float(F), sim, psi_tables=psi_tables, start=start, v_start=vp
            )
            v = o["speed"]
            fa = fp = np.nan
            if np.isfinite(v) and 0 < v < 1:
                fa = float(force_curve(c, p, load, v)[0])
                ratio = float(_criterion_ratio(c, p, v)[0])
                fp = float(np.asarray(atlas.force_ratio(v, load="paper_eq5")).ravel()[0]) / ratio
                if load == "incident_wave":
                    fp = fp / 2.0  # eq:fove0 read as a point force; the wave carries F/2
                elif load == "far_field_tension":
                    fp = np.nan  # eq:fove0 is a remote-force relation; no tension reading
            rows.append(
                dict(
                    criterion=c,
                    load=load,
                    parameter=np.nan if p is None else float(p),
                    force=float(F),
                    start=start,
                    speed=v,
                    speed_spread=o["speed_spread"],
                    regime=o["regime"],
                    predicted_speed=vp,
                    force_atlas_at_speed=fa,
                    force_paper_eq5=fp,
                    opening=o["opening"],
                    n_failures=o["n_failures"],
                    wall_time=r.wall_time,
                    mass_steps_per_s=r.mass_steps / r.wall_time if r.wall_time > 0 else np.nan,
                    max_u_beyond_window=r.settings["max_u_beyond_window"],
                )
            )
    return _to_dataset(rows, config, cv, curves)


_META = {
    "criterion": (
        "fracture criterion",
        None,
        "brittle (eq:idbrit0), incubation (eq:itor0, ring-buffer window sum), "
        "incubation_pseudo (threshold u_s/Psi(v~, tau), eq:uous, v~ from the last two "
        "failures), tuler_butcher (eq:TBcrit0)",
    ),
    "load": (
        "load case",
        None,
        "remote_point_force, far_field_tension (matched end), incident_wave",
    ),
    "parameter": (
        "criterion parameter",
        "1",
        "tau (incubation) or D (tuler_butcher) in units of spacing/v_c; NaN for brittle",
    ),
    "force": (
        "applied force",
        "1",
        "F/(k u_s); incident_wave: the strain amplitude a/u_s of the step wave (force k a)",
    ),
    "speed": (
        "measured crack speed",
        "1",
        "slope of failure index against failure time over the last half of the failures, "
        "in units of v_c",
    ),
    "speed_spread": (
        "spread of the crack speed",
        "1",
        "speed times the relative standard deviation of the failure intervals in "
        "the fitted window, in units of v_c",
    ),
    "start": (
        "initial state",
        None,
        "rest (chain at rest, undeformed) or steady (Wiener-Hopf steady state at the "
        "predicted speed, scaled so that F = Phi_load(v) u0)",
    ),
    "regime": ("propagation regime", None, "steady, clustered, arrested or ahead"),
    "predicted_speed": (
        "atlas steady speed",
        "1",
        "highest admissible speed where the atlas force relation of the same load "
        "case and criterion equals the applied force; NaN if none; units of v_c",
    ),
    "force_atlas_at_speed": (
        "atlas force at the measured speed",
        "1",
        "Phi_load(v) u_s/u0(v) at the measured v, F/(k u_s)",
    ),
    "force_paper_eq5": (
        "paper eq:fove0 force at the measured speed",
        "1",
        "sqrt(2 (G/G0)(1+v)/(1-v)) u_s/u0 at the measured v, read as a point "
        "force (halved for incident_wave), F/(k u_s)",
    ),
    "opening": ("mean opening at failure", "1", "u at failure over the fitted window, u/u_s"),
    "n_failures": ("number of failures", "1", "bond failures during the run"),
    "wall_time": ("simulation wall time", "s", "wall-clock time of the run"),
    "mass_steps_per_s": (
        "simulation throughput",
        "s-1",
        "masses times Verlet steps per second of wall time (machine dependent)",
    ),
    "max_u_beyond_window": (
        "max |u| beyond the criterion window",
        "1",
        "largest |u|/u_s ahead of the criterion window during the run",
    ),
}


def _to_dataset(rows, config, curve_v, curves) -> xr.Dataset:
    n = len(rows)
    data = {}
    for name, (long_name, units, desc) in _META.items():
        vals = [row[name] for row in rows]
        if units is None:
            arr = np.array(vals, dtype=object).astype(str)
        elif name == "n_failures":
            arr = np.array(vals, dtype=np.int64)
        else:
            arr = np.array(vals, dtype=float)
        attrs = {"long_name": long_name, "description": desc}
        if units is not None:
            attrs["units"] = units
        data[name] = xr.Variable(("run",), arr, attrs)
    keys = list(curves)
    nc = len(keys)
    data["curve_criterion"] = xr.Variable(
        ("curve",),
        np.array([k[0] for k in keys], dtype=str),
        {
            "long_name": "criterion of the atlas curve",
            "description": "brittle, incubation (also the curve of incubation_pseudo runs), "
            "tuler_butcher",
        },
    )
    data["curve_load"] = xr.Variable(
        ("curve",),
        np.array([k[2] for k in keys], dtype=str),
        {"long_name": "load case of the atlas curve"},
    )
    data["curve_parameter"] = xr.Variable(
        ("curve",),
        np.array([np.nan if k[1] is None else float(k[1]) for k in keys]),
        {
            "long_name": "criterion parameter of the atlas curve",
            "units": "1",
            "description": "tau or D in units of spacing/v_c; NaN for brittle",
        },
    )
    cf = np.array([curves[k][0] for k in keys]).reshape(nc, curve_v.size)
    ca = np.array([curves[k][1] for k in keys]).reshape(nc, curve_v.size).astype(np.int8)
    data["curve_force"] = xr.Variable(
        ("curve", "curve_v"),
        cf,
        {
            "long_name": "atlas force at steady speed",
            "units": "1",
            "description": "Phi_load(v) u_s/u0(v) (eq:fove, eq:itforce, eq:TBforce), F/(k u_s); "
            "incident_wave: strain amplitude a/u_s; NaN where the steady state has no finite "
            "force",
        },
    )
    data["curve_admissible"] = xr.Variable(
        ("curve", "curve_v"),
        ca,
        {
            "long_name": "atlas admissibility of the steady state",
            "flag_values": np.array([0, 1], dtype=np.int8),
            "flag_meanings": "not_admissible admissible",
        },
    )
    ds = xr.Dataset(
        data,
        coords={
            "run": (
                "run",
                np.arange(n, dtype=np.int32),
                {"long_name": "simulation run index", "units": "1"},
            ),
            "curve": (
                "curve",
                np.arange(nc, dtype=np.int32),
                {"long_name": "atlas curve index", "units": "1"},
            ),
            "curve_v": (
                "curve_v",
                curve_v,
                {
                    "long_name": "crack speed of the atlas curve",
                    "units": "1",
                    "description": "v/v_c",
                },
            ),
        },
    )
    sim = config["sim"]
    ds.attrs.update(
        {
            "Conventions": "CF-1.11",
            "title": "Admissibility Atlas: time-domain verification of the steady-state atlas",
            "institution": "Admissibility Atlas project",
            "source": f"atlas {atlas.__version__} simulate_chain (velocity Verlet chain, eq:dorig)",
            "history": f"{_dt.datetime.now(_dt.UTC):%Y-%m-%dT%H:%M:%SZ} atlas {atlas.__version__} "
            f"stage verify: {n} runs",
            "references": "Gorbushin, Vitucci, Volkov, Mishuris (2017), arXiv:1701.02725",
            "comment": "units: spacing = k = M = v_c = 1, u_s = 1",
            "atlas_stage": "verify",
        }
    )
    for k, v in sim.items():
        ds.attrs[f"sim_{k}"] = v if v is not None else "None"
    ds.attrs["verify_cases"] = json.dumps(config["cases"])
    return ds


def write_dataset(ds: xr.Dataset, path) -> Path:
    """Write atomically: a temporary file in the same directory, then rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        enc = {c: {"_FillValue": None} for c in ("run", "curve", "curve_v") if c in ds.coords}
        ds.to_netcdf(tmp, engine="netcdf4", format="NETCDF4", encoding=enc)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the quick configuration")
    ap.add_argument("--out", default="outputs/simulation.nc")
    ap.add_argument(
        "--figure",
        default=None,
        help="also draw the simulated points on the atlas curves to FIGURE.png/.pdf "
        "(default: figures/verification next to --out)",
    )
    args = ap.parse_args(argv)
    ds = run_verify(QUICK_CONFIG if args.quick else FULL_CONFIG)
    write_dataset(ds, args.out)
    print(f"wrote {args.out}: {ds.sizes['run']} runs")
    # the figure reads the dataset just written (plotting computes no physics)
    import xarray as xr

    from atlas.plotting.style import save_figure
    from atlas.plotting.verification import plot_verification

    stem = args.figure or os.path.join(os.path.dirname(args.out) or ".", "figures", "verification")
    os.makedirs(os.path.dirname(stem) or ".", exist_ok=True)
    with xr.open_dataset(args.out) as written:
        for path in save_figure(plot_verification(written.load()), stem):
            print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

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
import os
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr
from scipy.optimize import brentq

import atlas
from atlas.simulate import simulate_chain

# Quick configuration: part of the test suite (a few seconds). Chains of 400 masses, dt = 0.02:
# measured speed errors against longer runs < 2e-4 (see tests/test_simulate.py).
QUICK_CONFIG = {
    "cases": [
        {
            "criterion": "brittle",
            "parameter": None,
            "load": "remote_point_force",
            "forces": [1.5, 2.0, 3.0],
        },
        {"criterion": "brittle", "parameter": None, "load": "incident_wave", "forces": [1.0, 1.5]},
    ],
    "sim": {
        "n_masses": 400,
        "n0": 40,
        "dt": 0.02,
        "left_layer": 15,
        "right_layer": 30,
        "stop_margin": 40,
        "t_end": 1500.0,
    },
}

# Full configuration (``make verify``): the issue-6 acceptance set, 2000-mass chains as in the
# paper; about 10-20 minutes on one core.
FULL_CONFIG = {
    "cases": [
        {
            "criterion": "brittle",
            "parameter": None,
            "load": load,
            "forces": list(
                np.round(np.linspace(1.3, 3.5, 12), 3) * (0.5 if load == "incident_wave" else 1.0)
            ),
        }
        for load in ("remote_point_force", "incident_wave", "far_field_tension")
    ]
    + [
        {"criterion": c, "parameter": p, "load": load, "forces": [2.0, 2.5, 3.0, 3.5, 4.0, 5.0]}
        for c, p in (
            ("incubation", 1.0),
            ("incubation", 5.0),
            ("incubation_pseudo", 1.0),
            ("incubation_pseudo", 5.0),
            ("tuler_butcher", 0.1),
        )
        for load in ("remote_point_force", "incident_wave")
    ],
    "sim": {
        "n_masses": 2000,
        "n0": 100,
        "dt": 0.01,
        "left_layer": 40,
        "right_layer": 40,
        "stop_margin": 80,
        "t_end": 8000.0,
    },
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


def predict_speed(force, criterion, parameter, load, *, v_grid=None):
    """Highest admissible speed whose atlas force equals ``force`` (NaN if there is none).

    The highest root is the branch on which F increases with v (the stable one). Roots are
    bracketed on a grid of 0.002 and refined with brentq on the atlas functions; admissibility
    (expensive: it needs the profile ahead) is evaluated at the roots only.
    """
    vg = np.linspace(0.05, 0.99, 471) if v_grid is None else np.asarray(v_grid)
    fc = force_curve(criterion, parameter, load, vg) - force
    ok = np.isfinite(fc)
    f = lambda x: float(force_curve(criterion, parameter, load, x)[0] - force)  # noqa: E731
    roots = []
    for j in range(vg.size - 1):
        if ok[j] and ok[j + 1] and fc[j] * fc[j + 1] <= 0:
            roots.append(brentq(f, vg[j], vg[j + 1], xtol=1e-10) if fc[j] != fc[j + 1] else vg[j])
    for r in sorted(roots, reverse=True):
        if bool(_admissible(criterion, parameter, r)[0]):
            return float(r)
    return float("nan")


def _one_run(criterion, parameter, load, force, sim):
    kw = dict(sim)
    if criterion in ("incubation", "incubation_pseudo"):
        kw["tau"] = parameter
    if criterion == "incubation_pseudo":
        kw["psi"] = atlas.psi
    if criterion == "tuler_butcher":
        kw["D"] = parameter
    r = simulate_chain(force, criterion=criterion, load=load, **kw)
    o = r.observables()
    return o, r


def run_verify(config=None) -> xr.Dataset:
    """Run every configured simulation and return the ``run`` Dataset (see module doc)."""
    config = QUICK_CONFIG if config is None else config
    sim = config["sim"]
    rows = []
    for case in config["cases"]:
        c, p, load = case["criterion"], case["parameter"], case["load"]
        for F in case["forces"]:
            o, r = _one_run(c, p, load, float(F), sim)
            v = o["speed"]
            vp = predict_speed(float(F), c, p, load)
            fa = fp = np.nan
            if np.isfinite(v) and 0 < v < 1:
                fa = float(force_curve(c, p, load, v)[0])
                ratio = float(_criterion_ratio(c, p, v)[0])
                fp = float(np.asarray(atlas.force_ratio(v, load="paper_eq5")).ravel()[0]) / ratio
                if load == "incident_wave":
                    fp = fp / 2.0  # eq:fove0 read as a point force; the wave carries F/2
            rows.append(
                dict(
                    criterion=c,
                    load=load,
                    parameter=np.nan if p is None else float(p),
                    force=float(F),
                    speed=v,
                    speed_spread=o["speed_spread"],
                    regime=o["regime"],
                    predicted_speed=vp,
                    force_atlas_at_speed=fa,
                    force_paper_eq5=fp,
                    opening=o["opening"],
                    n_failures=o["n_failures"],
                    wall_time=r.wall_time,
                    max_u_beyond_window=r.settings["max_u_beyond_window"],
                )
            )
    return _to_dataset(rows, config)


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
    "max_u_beyond_window": (
        "max |u| beyond the criterion window",
        "1",
        "largest |u|/u_s ahead of the criterion window during the run",
    ),
}


def _to_dataset(rows, config) -> xr.Dataset:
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
    ds = xr.Dataset(
        data,
        coords={
            "run": (
                "run",
                np.arange(n, dtype=np.int32),
                {"long_name": "simulation run index", "units": "1"},
            )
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
    return ds


def write_dataset(ds: xr.Dataset, path) -> Path:
    """Write atomically: a temporary file in the same directory, then rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        enc = {"run": {"_FillValue": None}}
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
    args = ap.parse_args(argv)
    ds = run_verify(QUICK_CONFIG if args.quick else FULL_CONFIG)
    write_dataset(ds, args.out)
    print(f"wrote {args.out}: {ds.sizes['run']} runs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

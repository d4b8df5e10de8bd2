"""Regime atlas: which of the admissible steady states does the chain actually reach?

For each criterion with a simulator kernel and each of its parameter values, for each load
(remote_point_force, incident_wave) and ~30 forces from below the smallest force that admits a
steady state up to the force of v ~ 0.9, run the chain from rest; where the atlas admits a
steady state at that force, run it a second time from the Wiener-Hopf solution at the target
speed (tells "not reached from rest" from "does not hold"). The steady start is the state of a
crack that has run for a finite time: its radiated wave trains faded out towards the chain's
ends (``campaign.START_STATES``), and below v = 0.44, where the ends would send those waves back
to the tip, on a chain sized to keep them away for 200 failures (``campaign.resolve_task``).
Each run is classified (``atlas.simulation.observables.classify_regime``: arrest, steady,
periodic with its period in failures, irregular) and compared with every steady speed of the
atlas at its force: a run is labelled steady only if its own speed error estimate
(``observables.speed_accuracy``) and its distance from the nearest atlas speed at its force are
both within 2e-3, otherwise unsettled.

Writes ``outputs/regimes.nc`` (stage "regimes" of ``atlas.cubes.schema``, through
``atlas.cubes.io``: temporary file, then rename, so an interrupted campaign leaves the previous
file intact), one figure per criterion, ``outputs/figures/regimes_<criterion>.png/.pdf``, and the
runs' speed error against v, ``regimes_speed_error.png/.pdf``. Every run's result is kept in
``outputs/regimes_runs/`` as it finishes; ``--resume`` reuses them.

Units: k = M = 1, spacing 1, v_c = 1; forces F/(k u_s) (incident_wave: strain amplitude a/u_s);
tau, D in 1/v_c; d in lattice spacings.

Usage: ``python -m pipelines.regimes [--quick] [--resume] [--out PATH] [--processes N |
--workers N | --scheduler ADDRESS | --serial]``.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import time
from pathlib import Path

import numpy as np
import xarray as xr

from atlas.simulation.campaign import (
    CampaignConfig,
    campaign_ratios,
    pad,
    param_text,
    resolve_task,
    roots_near,
    run_all_stored,
    run_jobs,
)
from atlas.simulation.observables import REGIME_CODES, classify_regime, speed_accuracy
from atlas.simulation.settings import check_range
from pipelines.verify import add_executor_arguments, executor_options

FULL_CONFIG = {
    "parameters": [
        ("brittle", {}),
        *[("incubation", {"tau": t}) for t in (0.5, 1.0, 2.0, 3.0, 5.0, 10.0)],
        *[("tuler_butcher", {"D": D}) for D in (0.01, 0.03, 0.05, 0.1, 0.2)],
        ("generalised_tuler_butcher", {"D": 0.1, "p": 3.0}),
        ("structural_temporal", {"tau": 1.0, "d": 0.5}),
    ],
    "loads": ["remote_point_force", "incident_wave"],
    # steady starts: the Wiener-Hopf state with its waves through the load, faded to zero
    # towards the left end (campaign.START_STATES; the historical state cut the waves at the
    # load site and made the point-force starts at v >= 0.85 settle 0.4-3 % fast)
    "start_state": "faded",
    # steady starts below the speed where the chain's ends send the radiated waves back to
    # the tip (trailing waves with c_g < -v, waves ahead with c_g > v: v < 0.44) run on a
    # chain sized to keep them away for this many failures (atlas.simulation.stability
    # .sized_start): on the atlas chain the left end's reflections disturbed them by 1e-3 to
    # 4e-3 within 10-40 failures (IT tau = 5 at 0.1375 arrested after 15 failures there and
    # holds 200 on the sized chain) and, below 0.244, the right end's reflections of the
    # waves ahead after ~160 failures (IT tau = 10 at 0.08); not below v = 0.05
    # (stability.SIZED_MIN_SPEED: the sized chain would have ~13,500 masses at v = 0.02)
    "steady_chain_failures": 200,
    "n_forces": 30,
    "n_below": 3,
    "v_top": 0.9,
    # from 0.02, the lowest speed of the atlas grids: TB and generalised TB admit steady
    # states down there, and their smallest admissible force lies below v = 0.05
    "curve_v": [round(x, 4) for x in np.arange(0.02, 0.9501, 0.0025)],
    # Sizes (docs/simulation.md, "make regimes"): 800 masses, dt = 0.02, t_end = 12000, early
    # stop (atlas.simulation.stopping: settled to 1e-4 between failure quarters, or arrested).
    # A crack at the lowest target speeds (0.02-0.05) breaks 240-600 bonds by t_end, one at
    # v >= 0.056 reaches the end of the chain (670 bonds) first: the classifier's last half
    # holds >= 120 intervals, enough for periods up to 12 (36 needed). Doubling the chain
    # (1600 masses, right layer 60) and halving dt changed no regime and no steady speed by
    # more than 1e-4 on ten low-speed test cases, except at marginal TB states (notes).
    "sim": {
        "n_masses": 800,
        "n0": 60,
        "dt": 0.02,
        "left_layer": 20,
        "right_layer": 30,
        "stop_margin": 40,
        "t_end": 12000.0,
        "pseudo_span": 2,
        "engine": "auto",
        "early_stop": True,
    },
}
QUICK_CONFIG = {
    "parameters": [("brittle", {}), ("incubation", {"tau": 1.0}), ("tuler_butcher", {"D": 0.1})],
    "loads": ["remote_point_force"],
    "start_state": "faded",
    "steady_chain_failures": 100,
    "n_forces": 6,
    "n_below": 2,
    "v_top": 0.7,
    "curve_v": [round(x, 4) for x in np.arange(0.2, 0.9001, 0.02)],
    "sim": {
        "n_masses": 300,
        "n0": 40,
        "dt": 0.02,
        "left_layer": 15,
        "right_layer": 30,
        "stop_margin": 30,
        "t_end": 500.0,
        "pseudo_span": 2,
        "engine": "auto",
        "early_stop": True,
    },
}
MIN_FAILURES = 12  # the classifier's minimum (observables.classify_regime)
REACHED_TOL = 5e-3  # a steady run "reaches" an admissible steady state within 0.5 %
#: a run is "steady" only if its speed is within STEADY_ATLAS_TOL (in v) of an atlas steady
#: speed at its force and settled to STEADY_EST_TOL (observables.speed_accuracy); uniform
#: intervals otherwise give "unsettled" (measured: every run with an estimate <= 2e-3 was
#: within 8.7e-4 of the atlas, but a window lying on one slow transient can fool the estimate)
STEADY_ATLAS_TOL = 2e-3
STEADY_EST_TOL = 2e-3
#: lowest speed of the atlas grids (and of curve_v): slower steady runs are not refined
REFINE_MIN_SPEED = 0.02
#: the engines' stop reasons (atlas.simulation.stopping) -> stop_reason flag values
STOP_CODES = {"t_end": 0, "right_end": 1, "max_failures": 1, "arrested": 2, "settled": 3}


def check_config(config) -> None:
    """ValueError naming the setting when the campaign cannot work as configured."""
    sim = config["sim"]
    check_range("n_forces", config["n_forces"], 2, 1000, integer=True)
    check_range("n_below", config.get("n_below", 3), 0, 5, integer=True)
    check_range("v_top", config["v_top"], 0.0, 1.0, lo_open=True)
    room = sim["n_masses"] - sim["n0"] - sim["right_layer"] - sim["stop_margin"]
    if room < 2 * MIN_FAILURES:
        raise ValueError(
            f"n_masses={sim['n_masses']} is too short: the crack needs room for "
            f">= {2 * MIN_FAILURES} failures beyond n0 + right_layer + stop_margin"
        )
    arrival = sim["n0"] - sim["n0"] // 2  # point force at n0 // 2: wave arrival at the tip
    if sim["t_end"] <= arrival + 2 * MIN_FAILURES:
        raise ValueError(
            f"t_end={sim['t_end']} is too short for the requested chain: the load reaches the "
            f"tip at t = {arrival} and the run needs >= {2 * MIN_FAILURES} failures after it"
        )
    for load in config["loads"]:
        if load not in ("remote_point_force", "incident_wave", "far_field_tension"):
            raise ValueError(
                f"load={load!r}: valid remote_point_force, incident_wave, far_field_tension"
            )


def curves(config, ex=None) -> dict:
    """(criterion, params text) -> ((ratio, admissible) on curve_v, params); forces per load
    follow (``load_ratios``). Jobs of a few speeds each on the executor ``ex`` (None: here;
    ``campaign.campaign_ratios``): every speed is solved on its own, and every process that
    computes them has its BLAS pools pinned to one thread (a worker by ``atlas.core.parallel``,
    this process by ``OMP_NUM_THREADS=1``, which ``make`` exports), so the ratios, hence the
    forces the stored runs are keyed by (``--resume``), do not depend on where they ran (with
    another BLAS thread count they differ by ~3e-13)."""
    v = np.asarray(config["curve_v"], dtype=float)
    pars = [(c, dict(p)) for c, p in config["parameters"]]
    done = campaign_ratios(pars, v, ex)
    return {(c, param_text(p)): (r, p) for (c, p), r in zip(pars, done, strict=True)}


def load_ratios(config) -> dict:
    """load -> Phi_load(v) = F/(k u0) on curve_v (``atlas.steady.loads.force_ratio``): one
    array per load, shared by every criterion's curve."""
    from atlas.steady.loads import force_ratio

    v = np.asarray(config["curve_v"], dtype=float)
    return {
        load: np.asarray(force_ratio(v, load), dtype=float).reshape(v.shape)
        for load in config["loads"]
    }


def _force(ratio, v, load, phi=None):
    """F/(k u_s) = Phi_load(v) u_s/u0 along v; NaN where the ratio is not positive or not
    finite. ``phi``: Phi_load on v already computed (``load_ratios``)."""
    if phi is None:
        from atlas.steady.loads import force_ratio

        phi = np.asarray(force_ratio(v, load), dtype=float).reshape(v.shape)
    ok = np.isfinite(ratio) & (ratio > 0)
    return np.where(ok, phi / np.where(ok, ratio, 1.0), np.nan)


def steady_speeds(force, v, F, adm) -> list[tuple[float, bool]]:
    """Every speed where the tabulated curve F(v) crosses ``force`` (linear interpolation;
    curve step 0.0025 gives the root to ~1e-5), with the admissibility of its grid cell (both
    ends admissible; a root on a grid point: that point's), highest first."""
    fc = np.asarray(F, dtype=float) - force
    a, b = fc[:-1], fc[1:]
    with np.errstate(invalid="ignore"):
        cross = np.isfinite(a) & np.isfinite(b) & ~(a * b > 0)
    cross &= ~((a == 0) & (np.arange(a.size) > 0))
    j = np.flatnonzero(cross)
    a, b = a[j], b[j]
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(a == b, 0.0, a / np.where(a == b, 1.0, a - b))
    r = v[j] + (v[j + 1] - v[j]) * frac
    adm = np.asarray(adm, dtype=bool)
    on_point = (frac < 1e-9) | (frac > 1 - 1e-9)  # on a grid point: that point's admissibility
    ok = np.where(on_point, np.where(frac < 0.5, adm[j], adm[j + 1]), adm[j] & adm[j + 1])
    return sorted(zip(r.tolist(), ok.tolist(), strict=True), reverse=True)


def admissible_stretches(adm) -> list[tuple[int, int]]:
    """(first, last) grid indices of each run of admissible curve points."""
    out, j, n = [], 0, len(adm)
    while j < n:
        if adm[j]:
            k = j
            while k + 1 < n and adm[k + 1]:
                k += 1
            out.append((j, k))
            j = k + 1
        else:
            j += 1
    return out


def speed_targets(F, adm, v, v_top, n_speeds) -> np.ndarray:
    """About ``n_speeds`` atlas speeds on the admissible stretches of F(v) up to ``v_top``.

    Spaced evenly along the admissible part of the speed axis (not in force: F(v) is steep
    towards v = 1 and oscillates at low speeds, so forces spaced evenly would put nearly all
    runs above v ~ 0.3), plus the midpoint of every admissible stretch (short low-speed
    stretches of TB would otherwise be missed) and the speed of the smallest admissible force.
    Grid points only, so each target's force is a tabulated value.
    """
    ok = adm & np.isfinite(F) & (v <= v_top + 1e-12)
    stretches = admissible_stretches(ok)
    if not stretches:
        return np.zeros(0)
    idx = np.flatnonzero(ok)
    picks = set()
    for a, b in stretches:
        picks.add((a + b) // 2)
    picks.add(int(idx[np.argmin(F[idx])]))
    n_even = max(n_speeds - len(picks), 2)
    # evenly in admissible arc length: positions on the concatenated admissible grid points
    for q in np.linspace(0, idx.size - 1, n_even):
        picks.add(int(idx[int(round(q))]))
    return np.array(sorted(picks))


def force_grid(F, adm, v, v_top, n, *, n_below=3):
    """Forces and their target speeds: ``n - n_below`` forces F(v_j) at the atlas speeds of
    ``speed_targets`` and ``n_below`` forces below the smallest admissible force
    (0.90, 0.95, 0.98 of it: no steady state, the runs must arrest). Returns (forces,
    target speeds; NaN below the minimum), ordered by force; forces within 1e-4 relative of
    another one are dropped (two targets on a flat stretch)."""
    j = speed_targets(F, adm, v, v_top, n - n_below)
    if j.size == 0:
        return np.zeros(0), np.zeros(0)
    Fmin = float(np.min(F[adm & np.isfinite(F)]))
    below = [0.90, 0.95, 0.98, 0.85, 0.80][:n_below]
    # not rounded: a target's force is then exactly a tabulated value, so its own speed is a
    # root of the tabulated curve even at a force minimum (a rounded force could miss it)
    forces = [f * Fmin for f in below] + [float(F[k]) for k in j]
    targets = [np.nan] * len(below) + [float(v[k]) for k in j]
    order = np.argsort(forces, kind="stable")
    fs, ts = [], []
    for i in order:
        if fs and abs(forces[i] / fs[-1] - 1) < 1e-4:
            continue
        fs.append(forces[i])
        ts.append(targets[i])
    return np.array(fs), np.array(ts)


def build_tasks(config, tabulated, phi=None):
    """One task per (criterion parameter, load, force, start). From rest always; from the
    Wiener-Hopf state at the target speed where the force was chosen for one (an admissible
    speed by construction), else at the highest admissible steady speed at that force.
    ``phi``: ``load_ratios(config)`` if already computed. A steady start asks for its own
    chain (``steady_chain_failures``), sized where it runs (``campaign.resolve_task``)."""
    v = np.asarray(config["curve_v"], dtype=float)
    phi = load_ratios(config) if phi is None else phi
    tasks, meta = [], []
    for (c, _), ((ratio, adm), params) in tabulated.items():
        for load in config["loads"]:
            F = _force(ratio, v, load, phi[load])
            ok = adm & np.isfinite(F)
            forces, targets = force_grid(
                F, ok, v, config["v_top"], config["n_forces"], n_below=config.get("n_below", 3)
            )
            for force, target in zip(forces, targets, strict=True):
                roots = steady_speeds(float(force), v, F, ok)
                starts = [("rest", float("nan"))]
                adm_roots = [r for r, a in roots if a]
                if adm_roots and config.get("steady_starts", True):
                    vs = float(target) if np.isfinite(target) else adm_roots[0]
                    if np.isfinite(target):
                        # the tabulated grid speed is a root of the tabulated curve up to
                        # rounding; take the nearest root (~1e-6 away)
                        vs = min(adm_roots, key=lambda r: abs(r - target))
                    starts.append(("steady", vs))
                for start, vs in starts:
                    task = {
                        "criterion": c,
                        "params": dict(params),
                        "load": load,
                        "force": float(force),
                        "start": start,
                        "v_start": vs,
                        "sim": dict(config["sim"]),
                        # the pseudo-instantaneous scheme tabulates the atlas's Psi itself
                        "psi_table": None,
                    }
                    if start == "steady" and config.get("start_state"):
                        task["start_state"] = config["start_state"]
                    if start == "steady" and config.get("steady_chain_failures"):
                        # the chain sized to keep the returning waves away (FULL_CONFIG's
                        # comment), where the task runs
                        task["steady_chain_failures"] = int(config["steady_chain_failures"])
                    tasks.append(task)
                    meta.append((roots, float(target)))
    return tasks, meta


#: runs per dispatch to a worker: a batch amortises the pool's per-task overhead (pickling,
#: scheduling), small enough that the last batches still share out between the workers
RUN_BATCH = 4


def run_cost(task) -> float:
    """A rough cost of a run, for the submission order only (``run_order``): mass-steps of its
    chain up to t_end; a steady start that may get a sized chain (``campaign.resolve_task``)
    at its ``steady_chain_failures`` failures from the start speed, on ~K/v masses."""
    sim = task["sim"]
    if task.get("steady_chain_failures") and task["start"] == "steady":
        v = max(float(task["v_start"]), 1e-3)
        K = float(task["steady_chain_failures"])
        return (K / v) ** 2 / sim["dt"]
    return sim["n_masses"] * sim["t_end"] / sim["dt"]


def run_order(tasks) -> list[int]:
    """Submission order: the costliest runs first (``run_cost``), so that the last ones to
    finish are short and neither worker idles long at the end; ties in task order."""
    cost = [run_cost(t) for t in tasks]
    return sorted(range(len(tasks)), key=lambda j: (-cost[j], j))


def refined_roots(task, speed, tol=REACHED_TOL, n=21) -> list[tuple[float, bool]]:
    """Steady speeds within ``tol`` (relative) of ``speed`` on the exact atlas curve.

    The tabulated curve (step 0.0025) misses roots where F(v) turns within a grid cell (the
    cusps at wave tangencies, e.g. IT tau = 10 near v = 0.2175, where F dips by 0.1 % over
    0.001); a steady run may sit on such a root. n exact points on [speed (1 - tol),
    speed (1 + tol)] bracket the roots, brentq refines them, each with its own admissibility
    (``steady_state.admissible_speeds``)."""
    return roots_near(task["criterion"], task["params"], task["load"], task["force"], speed, tol, n)


def _atlas_offset(speed, roots) -> float:
    """speed minus the nearest of the steady speeds ``roots`` ((speed, admissible) pairs);
    NaN without roots or for an arrested run (speed 0)."""
    every = [r for r, _ in roots]
    if not every or not speed > 0:
        return math.nan
    return float(speed - min(every, key=lambda r: abs(r - speed)))


def _refinable(speed) -> bool:
    """Whether the exact atlas curve can be searched around ``speed`` (``refined_roots``)."""
    return REFINE_MIN_SPEED <= speed * (1 - REACHED_TOL) and speed < 1


def _row(task, meta, result, refine=refined_roots):
    """The dataset row of one run; ``refine(task, speed)``: the exact atlas roots near the
    run's speed where the tabulated ones do not decide its label (``refined_roots``)."""
    roots, target = meta
    o = classify_regime(result["fail_index"], result["fail_time"], result["t_end"])

    def nearest_of(rs):
        adm = [r for r, a in rs if a]
        return (min(adm, key=lambda r: abs(r - o["speed"])) if adm else float("nan")), adm

    nearest, adm = nearest_of(roots)
    steady = o["regime"] == "steady"
    reached = steady and np.isfinite(nearest) and abs(o["speed"] / nearest - 1) < REACHED_TOL
    if steady and not reached and _refinable(o["speed"]):
        # an exact root near the measured speed that the tabulated curve missed
        extra = [
            (r, a) for r, a in refine(task, o["speed"]) if all(abs(r - q) > 1e-6 for q, _ in roots)
        ]
        if extra:
            roots = sorted(roots + extra, reverse=True)
            nearest, adm = nearest_of(roots)
            reached = np.isfinite(nearest) and abs(o["speed"] / nearest - 1) < REACHED_TOL
    # the run's own accuracy and its distance from the atlas: "steady" only when settled to
    # STEADY_EST_TOL and within STEADY_ATLAS_TOL of an atlas speed at the force (any root)
    acc = speed_accuracy(result["fail_index"], result["fail_time"])
    offset = _atlas_offset(o["speed"], roots)
    if steady and abs(offset) > 0.1 * STEADY_ATLAS_TOL and _refinable(o["speed"]):
        # the tabulated roots are linear interpolations (~1e-5 on the step 0.0025, ~6e-4 on
        # the quick grid's 0.02): the exact curve's roots decide a label they could flip
        exact = refine(task, o["speed"])
        if exact:
            offset = _atlas_offset(o["speed"], exact)
    regime = REGIME_CODES[o["regime"]]
    if steady and not (
        abs(offset) <= STEADY_ATLAS_TOL and acc["estimate"] <= STEADY_EST_TOL
    ):  # NaN (no atlas speed, too few failures) fails both tests
        regime, reached = REGIME_CODES["unsettled"], False
    wall = float(result["wall_time"])
    reason = str(result.get("stop_reason", ""))
    if reason in STOP_CODES:  # the engine's record (early-stop rule)
        stop = STOP_CODES[reason]
    else:
        t_end = resolve_task(task)["sim"]["t_end"]  # the run's own chain's
        stop = 0 if result["t_end"] >= t_end - 1.5 * result["dt"] else 1
    return {
        "criterion": task["criterion"],
        "load": task["load"],
        "start": task["start"],
        "parameters": param_text(task["params"]),
        **{k: float(task["params"].get(k, np.nan)) for k in ("tau", "D", "p", "d")},
        "force": task["force"],
        "target_speed": target,
        "start_speed": task["v_start"],
        "speed": o["speed"],
        "speed_spread": o["speed_spread"],
        "n_failures": o["n_failures"],
        "wall_time": wall,
        "mass_steps_per_s": float(result["mass_steps"]) / wall if wall > 0 else float("nan"),
        "regime": regime,
        "period": o["period"],
        "speed_error_estimate": float(acc["estimate"]),
        "atlas_speed_offset": float(offset),
        "speed_min": o["speed_min"],
        "speed_max": o["speed_max"],
        "n_admissible": len(adm),
        "reached_admissible": bool(reached),
        "nearest_steady_speed": nearest,
        "stop_reason": stop,
        "simulated_time": float(result["t_end"]),
        "mass_steps": int(result["mass_steps"]),
        "steady_speed": [r for r, _ in roots],
        "steady_admissible": [a for _, a in roots],
    }


class _Refine(Exception):
    """A row needs the exact atlas roots near its run's speed (``run_rows``)."""


def _asks(task, speed):
    raise _Refine(speed)


def run_rows(tasks, meta, results, ex=None) -> list[dict]:
    """``[_row(t, m, r) ...]``, the rows' exact-curve searches (``refined_roots``, ~0.3 s
    of solves each) as jobs on the executor ``ex``: a first pass finds the rows that ask for
    one (a row asks at most for its run's own speed, ``_row``), the jobs run, a second pass
    builds those rows with the answers."""
    rows, asked = [None] * len(tasks), {}
    for j, (t, m, r) in enumerate(zip(tasks, meta, results, strict=True)):
        try:
            rows[j] = _row(t, m, r, refine=_asks)
        except _Refine as q:
            asked[j] = float(q.args[0])
    jobs = [
        (roots_near, (t["criterion"], t["params"], t["load"], t["force"], s, REACHED_TOL, 21))
        for t, s in ((tasks[j], s) for j, s in asked.items())
    ]
    found = dict(zip(asked, run_jobs(jobs, ex, desc="exact roots"), strict=True))
    for j, speed in asked.items():

        def answer(task, s, j=j, speed=speed):
            if s != speed:  # pragma: no cover - _row asks only at its run's speed
                raise RuntimeError(f"row {j}: exact roots asked at {s}, found at {speed}")
            return found[j]

        rows[j] = _row(tasks[j], meta[j], results[j], refine=answer)
    return rows


def run_regimes(
    config=None, *, executor=None, store=None, partial=False, ex=None, timings=None
) -> xr.Dataset:
    """The regime dataset (stage "regimes"); ``store``: directory of per-run results.
    ``partial``: only the runs already in ``store`` (a running campaign's progress).
    ``executor``: the keyword arguments of ``atlas.core.parallel.executor`` (default 2
    processes), or ``ex`` an open executor: the curves and the runs go to its workers.
    ``timings``: a dict that receives the wall seconds of each phase."""
    import contextlib

    from atlas.core.parallel import executor as make_executor  # lazy: keeps dask off import

    config = QUICK_CONFIG if config is None else config
    check_config(config)
    if ex is None:
        ctx = make_executor(**({"processes": 2} if executor is None else dict(executor)))
    else:
        ctx = contextlib.nullcontext(ex)
    with ctx as e:
        return _run_regimes(config, e, store, partial, {} if timings is None else timings)


def _run_regimes(config, ex, store, partial, timings) -> xr.Dataset:
    from atlas.cubes.io import make_cube
    from atlas.simulation.campaign import task_key

    t0 = time.perf_counter()
    tab = curves(config, ex)
    timings["curves_s"] = time.perf_counter() - t0
    phi = load_ratios(config)
    tasks, meta = build_tasks(config, tab, phi)
    timings["tasks_s"] = time.perf_counter() - t0 - timings["curves_s"]
    if partial:
        have = [(Path(store) / f"{task_key(resolve_task(t))}.npz").is_file() for t in tasks]
        tasks = [t for t, h in zip(tasks, have, strict=True) if h]
        meta = [m for m, h in zip(meta, have, strict=True) if h]
        if not tasks:
            raise ValueError(f"--partial: no stored runs in {store}")
    t1 = time.perf_counter()
    results = run_all_stored(
        tasks, store, desc="regime runs", ex=ex, order=run_order(tasks), batch=RUN_BATCH
    )
    timings["runs_s"] = time.perf_counter() - t1
    t1 = time.perf_counter()
    rows = run_rows(tasks, meta, results, ex)
    timings["rows_s"] = time.perf_counter() - t1
    v = np.asarray(config["curve_v"], dtype=float)
    width = max([len(r["steady_speed"]) for r in rows] + [1])
    scalar = [k for k in rows[0] if k not in ("steady_speed", "steady_admissible")]
    variables = {k: np.array([r[k] for r in rows]) for k in scalar}
    for k in ("n_failures", "regime", "period", "n_admissible", "stop_reason", "mass_steps"):
        variables[k] = variables[k].astype(np.int64)
    variables["steady_speed"] = pad([r["steady_speed"] for r in rows], width)
    variables["steady_admissible"] = pad(
        [r["steady_admissible"] for r in rows], width, fill=False, dtype=bool
    )
    ckeys = [(c, pt, load) for (c, pt) in tab for load in config["loads"]]
    variables.update(
        curve_criterion=np.array([k[0] for k in ckeys], dtype=object),
        curve_parameters=np.array([k[1] for k in ckeys], dtype=object),
        curve_load=np.array([k[2] for k in ckeys], dtype=object),
        curve_force=np.array([_force(tab[k[:2]][0][0], v, k[2], phi[k[2]]) for k in ckeys]),
        curve_admissible=np.array(
            [
                tab[k[:2]][0][1] & np.isfinite(_force(tab[k[:2]][0][0], v, k[2], phi[k[2]]))
                for k in ckeys
            ]
        ),
    )
    coords = {
        "run": np.arange(len(rows)),
        "root": np.arange(width),
        "curve": np.arange(len(ckeys)),
        "curve_v": v,
    }
    data = {k: val for k, val in config.items()}
    data["parameters"] = [[c, p] for c, p in config["parameters"]]
    cfg = CampaignConfig("Admissibility Atlas: regime atlas of the time-domain chain", data)
    numerics = {f"sim_{k}": val for k, val in config["sim"].items()}
    numerics["wall_time_s"] = round(time.perf_counter() - t0, 1)
    numerics["reached_tolerance"] = REACHED_TOL
    numerics["steady_atlas_tolerance"] = STEADY_ATLAS_TOL
    numerics["steady_estimate_tolerance"] = STEADY_EST_TOL
    ds = make_cube(
        "regimes", coords, variables, config=cfg, numerics=numerics, detail=f"{len(rows)} runs"
    )
    return ds


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    ap.add_argument("--quick", action="store_true", help="the quick configuration")
    ap.add_argument(
        "--resume",
        action="store_true",
        help="reuse the runs already stored in the scratch directory",
    )
    ap.add_argument(
        "--partial",
        action="store_true",
        help="write the dataset of the runs already stored (to --out) and stop",
    )
    ap.add_argument(
        "--store",
        default=None,
        help="scratch directory of the per-run results (default: <out stem>_runs next to --out)",
    )
    ap.add_argument("--out", default="outputs/regimes.nc")
    ap.add_argument(
        "--figures", default=None, help="figure directory (default: figures/ next to --out)"
    )
    add_executor_arguments(ap)
    args = ap.parse_args(argv)
    out = Path(args.out)
    store = Path(args.store) if args.store else out.parent / f"{out.stem}_runs"
    store = store.absolute()  # the workers write the runs there, maybe from another host
    if not (args.resume or args.partial) and store.exists():
        shutil.rmtree(store)
    t0 = time.perf_counter()
    from atlas.core.parallel import executor as make_executor  # lazy: keeps dask off import
    from atlas.cubes.io import write_cube

    fig_dir = Path(args.figures) if args.figures else out.parent / "figures"
    phases = {}
    with make_executor(**executor_options(args)) as ex:
        ds = run_regimes(
            QUICK_CONFIG if args.quick else FULL_CONFIG,
            ex=ex,
            store=str(store),
            partial=args.partial,
            timings=phases,
        )
        write_cube(ds, out)
        print(f"wrote {out}: {ds.sizes['run']} runs in {time.perf_counter() - t0:.1f} s")
        t1 = time.perf_counter()
        for path in draw_figures(out, fig_dir, ex):
            print(f"wrote {path}")
        phases["figures_s"] = time.perf_counter() - t1
    print("regimes: wall " + ", ".join(f"{k[:-2]} {v:.1f} s" for k, v in phases.items()))
    return 0


def figure_jobs(path) -> list[tuple[str, str | None]]:
    """(file stem, criterion) of the campaign's figures: one per criterion of the dataset at
    ``path`` (those with the most runs first), then the runs' speed error (criterion None)."""
    from atlas.cubes.io import open_netcdf

    written = open_netcdf(path)
    crits = list(dict.fromkeys(str(c) for c in written.curve_criterion.values))
    runs = [str(c) for c in written.criterion.values]
    crits.sort(key=lambda c: -runs.count(c))  # the most runs first: the slowest to draw
    return [(f"regimes_{c}", c) for c in crits] + [("regimes_speed_error", None)]


def draw_figure(path, stem, criterion) -> list[str]:
    """One figure of the dataset at ``path`` (``figure_jobs``) to ``stem``.png/.pdf; the paths."""
    from atlas.cubes.io import open_netcdf
    from atlas.plotting.regimes import plot_regimes, plot_speed_error
    from atlas.plotting.style import save_figure

    written = open_netcdf(path)
    fig = plot_speed_error(written) if criterion is None else plot_regimes(written, criterion)
    return [str(p) for p in save_figure(fig, stem)]


def draw_figures(path, fig_dir, ex=None) -> list[str]:
    """Every figure of the dataset at ``path`` into ``fig_dir`` (``figure_jobs``). On the
    local process pool of ``ex`` (its workers share this machine's disk) they are drawn side
    by side, the slowest first; elsewhere here, one after the other. The figures
    read only the written dataset, so where they are drawn does not change a byte."""
    os.makedirs(fig_dir, exist_ok=True)
    jobs = [(str(path), str(Path(fig_dir) / stem), crit) for stem, crit in figure_jobs(path)]
    pool = getattr(ex, "pool", None) if getattr(ex, "mode", None) == "processes" else None
    if pool is None:
        return [p for job in jobs for p in draw_figure(*job)]
    futures = [pool.submit(draw_figure, *job) for job in jobs]
    return [p for f in futures for p in f.result()]


if __name__ == "__main__":
    raise SystemExit(main())

"""Verify the force-speed relations of other lattices by time-domain simulation.

For each case (a lattice's mapping, a load, target speeds in units of the lattice's c) the
atlas force at the target speed, F/(k u_s) = ``atlas.force_ratio(v, load, lattice=lattice)``
(brittle criterion: u0 = u_s; docs/lattices.md "Force against speed"), is applied to the
lattice's time-domain model (``lattice.time_domain_model()``, the simulator's one engine), from
rest; the measured steady crack speed must equal the target within 0.5 %. A case is data: a
lattice of the registry runs here by its mapping. The tasks are built by the main
campaign's ``atlas.simulation.campaign.build_verify_tasks`` on each lattice's configuration
(``verify_config``: the lattice's mapping as the configuration's "lattice"), so the force
curve, the target force and the steady speeds at that force are the main campaign's.

``make verify`` runs ``FULL_CASES`` (2 lattices x 2 loads x 3 speeds = 12 runs, N = 2000 masses,
dt = 0.01) after the main campaign (``pipelines.verify.main`` calls ``main`` below) and writes
``outputs/simulation_lattice.json`` atomically; ``--quick`` (and the test suite) uses N = 400,
dt = 0.02. Units: k = M = 1, spacing 1, speeds in sqrt(k/M); forces F/(k u_s) (incident_wave:
the strain amplitude a/u_s).

The strip of N rows is checked here too, on the same engine (``run_strip_verify``: N = 2, 5
at v = 0.5, 0.7, 0.85; quick: N = 2 at 0.7), stored as ``strip_runs`` in the same JSON, and
the dissimilar double chain (``run_double_chain_verify``: two parameter sets, three subsonic and
two supersonic speeds, both chains loaded by their balanced point forces; quick: one set at
0.6 and 0.93), stored as ``double_chain_runs``. Each of those runs from rest also says which
band of the lattice its speed reaches against the band of its load, and how long its transient
lasts (``transient_end``: the time after which the 50-interval running mean of the failure
intervals stays within 1e-2 of its final value, and at 1e-3).

Usage: ``python -m pipelines.verify_lattice [--quick] [--out PATH] [--serial | --processes N]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from atlas.lattices.chain import chain
from atlas.lattices.registry import lattice_from_mapping
from atlas.lattices.strip import strip

# ---- the cases: chain(gamma, beta) for two pairs with gamma != 0 and beta != 1, two loads, three
# speeds each ----
# Target speeds v/c on the rising, brittle-admissible branch of the force curve of both lattices
# (chain(-0.1, 2) has a non-monotone force below v ~ 0.35 c: from rest it arrests there).
LATTICES = (chain(0.2, 0.7), chain(-0.1, 2.0))
LOADS = ("remote_point_force", "incident_wave")
SPEEDS_OVER_C = (0.6, 0.7, 0.8)
FULL_CASES = [
    {"lattice": lat.to_mapping(), "load": load, "speeds_over_c": list(SPEEDS_OVER_C)}
    for lat in LATTICES
    for load in LOADS
]
FULL_SIM = {
    "n_masses": 2000,
    "n0": 100,
    "dt": 0.01,
    "left_layer": 40,
    "right_layer": 40,
    "stop_margin": 80,
}
QUICK_SIM = {
    "n_masses": 400,
    "n0": 40,
    "dt": 0.02,
    "left_layer": 15,
    "right_layer": 30,
    "stop_margin": 40,
}
#: measured speed against the target speed (relative): the issue's acceptance bound
TOLERANCE = 5e-3


def _key(mapping) -> str:
    """A lattice's identity (its mapping as JSON) for grouping the cases by lattice."""
    return lattice_from_mapping(mapping).to_json()


#: the force curve each lattice's roots are bracketed on (units of c; pipelines.verify)
CURVE_OVER_C = tuple(round(0.3 + 0.05 * j, 2) for j in range(14))  # 0.30 .. 0.95


def verify_config(cases, sim) -> dict:
    """The ``pipelines.verify`` configuration of cases on ONE lattice: brittle, from rest, the
    target speeds v = (v/c) c as "speeds" cases, the lattice's mapping as "lattice" (where
    ``pipelines.verify`` and ``campaign.run_task`` take it from), the curve on
    ``CURVE_OVER_C`` times c."""
    lats = {_key(c["lattice"]) for c in cases}
    if len(lats) != 1:
        raise ValueError(f"verify_config: cases of one lattice only; got {sorted(lats)}")
    lat = lattice_from_mapping(cases[0]["lattice"])
    return {
        "cases": [
            {
                "criterion": "brittle",
                "params": {},
                "load": c["load"],
                "speeds": [float(x) * lat.c for x in c["speeds_over_c"]],
            }
            for c in cases
        ],
        "sim": {**sim, "engine": "numba"},
        "lattice": lat.to_mapping(),
        "curve_v": [x * lat.c for x in CURVE_OVER_C],
    }


def build_tasks(cases, sim) -> list[dict]:
    """One ``atlas.simulation.campaign.run_task`` task per (case, speed): brittle, from rest,
    built by ``atlas.simulation.campaign.build_verify_tasks`` on the lattice's own configuration
    (``verify_config``): the atlas force at the target speed from ``force_curve`` with the
    lattice (``Lattice.force_ratio``, brittle u0 = u_s), and every steady speed at that force
    (task["roots"]), exactly as the main campaign does for Slepyan's chain."""
    from atlas.simulation.campaign import build_verify_tasks

    groups: dict = {}
    for case in cases:
        groups.setdefault(_key(case["lattice"]), []).append(case)
    by_case = {}
    for group in groups.values():
        vtasks, _ = build_verify_tasks(verify_config(group, sim))
        it = iter(vtasks)
        for case in group:
            by_case[id(case)] = [next(it) for _ in case["speeds_over_c"]]
    tasks = []
    for case in cases:
        lat = lattice_from_mapping(case["lattice"])
        for x, task in zip(case["speeds_over_c"], by_case[id(case)], strict=True):
            v = task["v_start"]
            # the crack must run over the free chain: t_end covers the load's arrival at c and
            # the run at the target speed, with a margin of 50 %
            n_run = sim["n_masses"] - sim["n0"]
            task["sim"]["t_end"] = 1.5 * n_run / v + 2.0 * sim["n0"] / lat.c
            tasks.append({**task, "target_speed": v, "speed_over_c": float(x)})
    return tasks


def rows_of(tasks, results) -> list[dict]:
    """Measured steady speed of each run against its target."""
    from atlas.simulation.observables import crack_observables

    rows = []
    for t, r in zip(tasks, results, strict=True):
        o = crack_observables(
            r["fail_index"], r["fail_time"], r["t_end"], ahead=r["ahead"], opening=r["opening"]
        )
        v = float(o["speed"])
        rows.append(
            {
                "lattice": lattice_from_mapping(t["lattice"]).label,
                "load": t["load"],
                "speed_over_c": t["speed_over_c"],
                "target_speed": t["target_speed"],
                "force": t["force"],
                "speed": v,
                "regime": o["regime"],
                "relative_error": v / t["target_speed"] - 1.0 if np.isfinite(v) else float("nan"),
                "wall_time": float(r["wall_time"]),
            }
        )
    return rows


def run_lattice_verify(*, quick: bool = False, executor: dict | None = None) -> list[dict]:
    """Run the 12 cases (quick: chains of 400 masses) and return one row per run."""
    from atlas.simulation.campaign import run_all

    tasks = build_tasks(FULL_CASES, QUICK_SIM if quick else FULL_SIM)
    # run_task takes the chain settings from task["sim"]; the extra keys stay in the task
    results = run_all(tasks, desc="lattice verify runs", executor=executor)
    return rows_of(tasks, results)


def report(rows) -> str:
    lines = [
        "lattice                      load                v/c   target v   measured v  "
        "rel. error  regime"
    ]
    for r in rows:
        lines.append(
            f"{r['lattice']:<28s} {r['load']:<18s} {r['speed_over_c']:4.2f} "
            f"{r['target_speed']:10.6f} {r['speed']:11.6f} {r['relative_error']:+10.2e}"
            f"  {r['regime']}"
        )
    worst = max(
        abs(r["relative_error"]) if np.isfinite(r["relative_error"]) else np.inf for r in rows
    )
    lines.append(f"worst |relative error| {worst:.2e} (tolerance {TOLERANCE:g})")
    return "\n".join(lines)


def main(argv=None, *, executor: dict | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    ap.add_argument("--quick", action="store_true", help="chains of 400 masses, dt = 0.02")
    ap.add_argument("--out", default="outputs/simulation_lattice.json")
    ap.add_argument("--serial", action="store_true")
    ap.add_argument("--processes", type=int, default=2)
    args = ap.parse_args(argv)
    if executor is None:
        executor = {"serial": True} if args.serial else {"processes": args.processes}
    t0 = time.perf_counter()
    rows = run_lattice_verify(quick=args.quick, executor=executor)
    strip_rows = run_strip_verify(quick=args.quick)
    dc_rows = run_double_chain_verify(quick=args.quick)
    from atlas.core.files import atomic_write

    payload = {
        "tolerance": TOLERANCE,
        "sim": QUICK_SIM if args.quick else FULL_SIM,
        "runs": rows,
        "strip_runs": strip_rows,
        "double_chain_runs": dc_rows,
    }
    atomic_write(args.out, json.dumps(payload, indent=1, default=float))
    print(report(rows))
    print(strip_report(strip_rows))
    print(double_chain_report(dc_rows))
    n_runs = len(rows) + len(strip_rows) + len(dc_rows)
    print(f"wrote {args.out}: {n_runs} runs in {time.perf_counter() - t0:.1f} s")
    bad = [r for r in rows if not abs(r["relative_error"]) <= TOLERANCE]
    bad += [r for r in strip_rows if not abs(r["rel_error"]) <= TOLERANCE]
    bad += [r for r in dc_rows if not abs(r["relative_error"]) <= TOLERANCE]
    # from rest, the run must reach the band of its load and settle (a finite transient)
    bad += [r for r in dc_rows if r["regime_reached"] != r["regime_of_load"]]
    bad += [r for r in dc_rows if not np.isfinite(r["transient_time"])]
    return 1 if bad else 0


#: the strip runs: sites, pre-crack, load site, layers, step (the lattice's one engine)
STRIP_SIM = dict(n0=120, load_site=70, dt=0.02, left_layer=60, right_layer=125, stop_margin=20)


def strip_run(lattice, force: float, t_end: float):
    """A brittle crack in the strip under the remote point force ``force`` (F/(k u_c), split
    F/N over the rows at the load site), on the compiled engine; the sites cover the run (the
    tip cannot outrun c = 1)."""
    from atlas.simulation import simulate_chain

    n = int(STRIP_SIM["n0"] + t_end + 250)
    return simulate_chain(
        force, lattice=lattice, n_masses=n, t_end=t_end, engine="numba", **STRIP_SIM
    )


#: the strip cases: the lattice's mapping and the target speeds (the remote point force)
STRIP_CASES = [{"lattice": strip(N).to_mapping(), "speeds": [0.5, 0.7, 0.85]} for N in (2, 5)]
STRIP_QUICK = [{"lattice": strip(2).to_mapping(), "speeds": [0.7]}]


def strip_force_speed_check(cases=None, *, t_end: float = 900.0):
    """For each case and target speed v*, run at the atlas force F = force_ratio(v*,
    "remote_point_force") and compare the force with the atlas force at the measured speed (the
    fit over the last half of the failures): rel_error = F/F_atlas(v_sim) - 1."""
    from atlas.steady.energy import energy_ratio

    out = []
    for case in STRIP_CASES if cases is None else cases:
        lat = lattice_from_mapping(case["lattice"])
        for vt in case["speeds"]:
            F = float(lat.force_ratio(vt, "remote_point_force", energy_ratio(vt, lat)))
            v_sim = float(strip_run(lat, F, t_end).observables()["speed"])
            Fa = float(lat.force_ratio(v_sim, "remote_point_force", energy_ratio(v_sim, lat)))
            out.append(
                {
                    "lattice": lat.label,
                    "rows": lat.time_domain_model().rows,
                    "v_target": vt,
                    "force": F,
                    "v_sim": v_sim,
                    "rel_error": F / Fa - 1.0,
                }
            )
    return out


def run_strip_verify(*, quick: bool = False) -> list[dict]:
    """The strip of N rows by the simulator (its time-domain model, the one engine): the
    force-speed relation of the remote point force at v = 0.5, 0.7, 0.85 for N = 2 and 5
    (quick: N = 2 at v = 0.7), F/F_atlas(v_sim) - 1 within TOLERANCE. Serial: six runs of
    ~0.5 s CPU each."""
    return strip_force_speed_check(STRIP_QUICK if quick else STRIP_CASES)


def strip_report(rows) -> str:
    lines = ["strip N  target v   measured v  F/F_atlas(v_sim) - 1"]
    for r in rows:
        lines.append(
            f"{r['rows']:7d} {r['v_target']:9.4f} {r['v_sim']:11.6f} {r['rel_error']:+12.2e}"
        )
    return "\n".join(lines)


# ---- the dissimilar double chain: both chains' balanced point forces of the target speed ----
#: (k2, m2, kappa) and target speeds: three subsonic (below c2) and two supersonic (above c+)
DOUBLE_CHAIN_CASES = [
    {"lattice": {"name": "double_chain", "k2": 0.5, "m2": 1.0, "kappa": 1.0},
     "speeds": [0.4, 0.5, 0.6, 0.93, 0.96]},
    {"lattice": {"name": "double_chain", "k2": 2.0, "m2": 3.0, "kappa": 0.5},
     "speeds": [0.4, 0.5, 0.6, 0.93, 0.96]},
]  # fmt: skip
DOUBLE_CHAIN_QUICK = [{"lattice": DOUBLE_CHAIN_CASES[0]["lattice"], "speeds": [0.6, 0.93]}]
#: two chains of 1200 masses, pre-crack 200, loads at site 100, dt = 0.01, an absorbing right
#: end; the run stops 500 masses before the right end (measured: 10 runs within 4.3e-4)
DOUBLE_CHAIN_SIM = dict(n_masses=1200, n0=200, load_site=100, dt=0.01, left_layer=0,
                        right_layer=60, stop_margin=440)  # fmt: skip


#: the transient's tolerances: a window of TRANSIENT_WINDOW failure intervals whose mean is within
#: TRANSIENT_TOL (relative) of the final mean counts as settled; TRANSIENT_TOL_FINE is the finer
#: level, reported (supersonic runs reach it after 230-350 bonds; subsonic runs of 500 bonds keep
#: 1e-3-level dips from long waves reflected at the left end, so it may stay unreached: nan)
TRANSIENT_TOL = 1e-2
TRANSIENT_TOL_FINE = 1e-3
TRANSIENT_WINDOW = 50


def transient_end(fail_time, *, tol: float = TRANSIENT_TOL, window: int = TRANSIENT_WINDOW):
    """The transient of a run from rest, from its failure times (units 1/v_c).

    The final mean interval is the mean over the last half of the failures (the window the
    steady speed is fitted on). The transient ends at the failure after which every running mean
    of ``window`` consecutive intervals stays within ``tol`` of the final mean: single intervals
    of a subsonic run jitter by 0.6-0.8 % for ever (the tip's discrete steps against the long
    waves of both chains), so a single-interval test would never settle; the 50-interval mean
    does. Returns (t_first, t_settled, failures to settle), t_first the first failure;
    t_settled = nan (and failures -1) when the running mean never settles.
    """
    t = np.sort(np.asarray(fail_time, dtype=float))
    if t.size < 2 * window + 2:
        return float(t[0]) if t.size else float("nan"), float("nan"), -1
    dt = np.diff(t)
    final = float(np.mean(dt[dt.size // 2 :]))
    run = np.convolve(dt, np.ones(window) / window, mode="valid")  # run[i] = mean dt[i:i+window]
    bad = np.flatnonzero(np.abs(run / final - 1.0) > tol)
    if bad.size and bad[-1] >= run.size - 1:
        return float(t[0]), float("nan"), -1
    i = 0 if not bad.size else int(bad[-1]) + 1  # first window start that stays settled
    return float(t[0]), float(t[i]), i


def _band_name(lat, v: float) -> str:
    band = lat.band(v) if np.isfinite(v) else None
    return band.name if band is not None else "none"


def double_chain_force_speed_check(cases=None):
    """For each case and target speed v*, load both chains with their balanced point forces of
    v* (``Lattice.force_ratio``: (F1, F2), units of k1 w0) from rest and compare the measured
    steady speed (the last half of the failures) with v*: relative_error = v_sim/v* - 1.

    Each row also says which regime the run from rest reaches: ``regime_of_load`` and
    ``regime_reached`` are the names of the lattice's speed bands (``lattice.band``) holding v*
    and v_sim, and the transient (``transient_end``): the first failure ``t_first``, the time
    ``t_settled`` after which the 50-interval running mean stays within 1e-2 of its final value,
    ``transient_time`` = t_settled - t_first, ``transient_failures`` (bonds broken meanwhile),
    and the same at 1e-3 (``transient_time_fine``, ``transient_failures_fine``; nan / -1 when
    the run ends first).
    """
    from atlas.simulation import simulate_chain

    out = []
    for case in DOUBLE_CHAIN_CASES if cases is None else cases:
        lat = lattice_from_mapping(case["lattice"])
        sim = DOUBLE_CHAIN_SIM
        stop = sim["n_masses"] - sim["stop_margin"] - sim["right_layer"]
        for vt in case["speeds"]:
            F = tuple(float(x) for x in lat.force_ratio(vt, "remote_point_force",
                                                        lat.energy_ratio(vt)))  # fmt: skip
            t_end = (stop - sim["n0"]) / vt * 1.3 + 300.0
            res = simulate_chain(F, lattice=lat, engine="numba", t_end=t_end, **sim)
            o = res.observables()
            v = float(o["speed"])
            t_first, t_settled, n_settle = transient_end(res.fail_time)
            _, t_fine, n_fine = transient_end(res.fail_time, tol=TRANSIENT_TOL_FINE)
            out.append(
                {
                    "lattice": lat.label,
                    "v_target": vt,
                    "forces": list(F),
                    "v_sim": v,
                    "regime": o["regime"],
                    "relative_error": v / vt - 1.0 if np.isfinite(v) else float("nan"),
                    "regime_of_load": _band_name(lat, vt),
                    "regime_reached": _band_name(lat, v),
                    "n_failures": int(o["n_failures"]),
                    "t_first": t_first,
                    "t_settled": t_settled,
                    "transient_time": t_settled - t_first,
                    "transient_failures": n_settle,
                    "transient_time_fine": t_fine - t_first,
                    "transient_failures_fine": n_fine,
                }
            )
    return out


def run_double_chain_verify(*, quick: bool = False) -> list[dict]:
    """The double chain by the simulator (its time-domain model from its equations, the one
    engine): 10 runs (quick: 2), serial, ~1-3 s CPU each after the engine's compilation."""
    return double_chain_force_speed_check(DOUBLE_CHAIN_QUICK if quick else DOUBLE_CHAIN_CASES)


def double_chain_report(rows) -> str:
    lines = [
        "double chain                          target v  F1, F2          measured v  rel."
        "       band of load -> reached   t_first  transient 1e-2 (bonds), 1e-3 (bonds)"
    ]
    for r in rows:
        f1, f2 = r["forces"]
        lines.append(
            f"{r['lattice']:<37s} {r['v_target']:6.3f}  {f1:7.4f} {f2:8.4f} {r['v_sim']:11.6f}"
            f" {r['relative_error']:+9.2e}  {r['regime']:<7s} {r['regime_of_load']} ->"
            f" {r['regime_reached']:<10s} {r['t_first']:7.1f}  {r['transient_time']:7.1f}"
            f" ({r['transient_failures']}), {r['transient_time_fine']:7.1f}"
            f" ({r['transient_failures_fine']})"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())

"""Verify the force-speed relations of chain(gamma, beta) by time-domain simulation.

For each case (lattice, load, target speeds in units of the lattice's c) the atlas force at the
target speed, F/(k u_s) = ``atlas.force_ratio(v, load, lattice=chain(gamma, beta))`` (brittle
criterion: u0 = u_s; docs/lattices.md "Force against speed"), is applied to the simulated chain
with the same next-nearest springs gamma and substrate stiffness beta, from rest; the measured
steady crack speed must equal the target within 0.5 %. The tasks are built by the main
campaign's ``atlas.simulation.campaign.build_verify_tasks`` on each lattice's configuration
(``verify_config``: gamma, beta in "sim", where verify takes the lattice from), so the force
curve, the target force and the steady speeds at that force are the main campaign's.

``make verify`` runs ``FULL_CASES`` (2 lattices x 2 loads x 3 speeds = 12 runs, N = 2000 masses,
dt = 0.01) after the main campaign (``pipelines.verify.main`` calls ``main`` below) and writes
``outputs/simulation_lattice.json`` atomically; ``--quick`` (and the test suite) uses N = 400,
dt = 0.02. Units: k = M = 1, spacing 1, speeds in sqrt(k/M); forces F/(k u_s) (incident_wave:
the strain amplitude a/u_s).

The strip of N rows is checked here too, by its 2-D simulation (``run_strip_verify``: N = 2, 5
at v = 0.5, 0.7, 0.85; quick: N = 2 at 0.7), stored as ``strip_runs`` in the same JSON.

Usage: ``python -m pipelines.verify_lattice [--quick] [--out PATH] [--serial | --processes N]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from atlas.lattices.chain import chain

# ---- the cases: two (gamma, beta) pairs with gamma != 0 and beta != 1, two loads, 3 speeds ----
# Target speeds v/c on the rising, brittle-admissible branch of the force curve of both lattices
# (chain(-0.1, 2) has a non-monotone force below v ~ 0.35 c: from rest it arrests there).
LATTICES = ((0.2, 0.7), (-0.1, 2.0))
LOADS = ("remote_point_force", "incident_wave")
SPEEDS_OVER_C = (0.6, 0.7, 0.8)
FULL_CASES = [
    {"gamma": g, "beta": b, "load": load, "speeds_over_c": list(SPEEDS_OVER_C)}
    for g, b in LATTICES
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


#: the force curve each lattice's roots are bracketed on (units of c; pipelines.verify)
CURVE_OVER_C = tuple(round(0.3 + 0.05 * j, 2) for j in range(14))  # 0.30 .. 0.95


def verify_config(cases, sim) -> dict:
    """The ``pipelines.verify`` configuration of cases on ONE lattice: brittle, from rest, the
    target speeds v = (v/c) c as "speeds" cases, the chain's gamma and beta in "sim" (where
    ``pipelines.verify`` and ``campaign.run_task`` take the lattice from), the curve on
    ``CURVE_OVER_C`` times c."""
    lats = {(float(c["gamma"]), float(c["beta"])) for c in cases}
    if len(lats) != 1:
        raise ValueError(f"verify_config: cases of one lattice only; got {sorted(lats)}")
    lat = chain(*lats.pop())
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
        "sim": {**sim, "gamma": lat.gamma, "beta": lat.beta, "engine": "numba"},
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
        groups.setdefault((float(case["gamma"]), float(case["beta"])), []).append(case)
    by_case = {}
    for group in groups.values():
        vtasks, _ = build_verify_tasks(verify_config(group, sim))
        it = iter(vtasks)
        for case in group:
            by_case[id(case)] = [next(it) for _ in case["speeds_over_c"]]
    tasks = []
    for case in cases:
        lat = chain(case["gamma"], case["beta"])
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
                "gamma": t["sim"]["gamma"],
                "beta": t["sim"]["beta"],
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
    lines = ["gamma  beta  load                v/c   target v   measured v  rel. error  regime"]
    for r in rows:
        lines.append(
            f"{r['gamma']:5g} {r['beta']:5g}  {r['load']:<18s} {r['speed_over_c']:4.2f} "
            f"{r['target_speed']:10.6f} {r['speed']:11.6f} {r['relative_error']:+10.2e}"
            f"  {r['regime']}"
        )
    worst = max(
        abs(r["relative_error"]) if np.isfinite(r["relative_error"]) else np.inf for r in rows
    )
    lines.append(f"worst |relative error| {worst:.2e} (tolerance {TOLERANCE:g})")
    return "\n".join(lines)


def main(argv=None, *, executor: dict | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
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
    from atlas.core.files import atomic_write

    payload = {
        "tolerance": TOLERANCE,
        "sim": QUICK_SIM if args.quick else FULL_SIM,
        "runs": rows,
        "strip_runs": strip_rows,
    }
    atomic_write(args.out, json.dumps(payload, indent=1, default=float))
    print(report(rows))
    print(strip_report(strip_rows))
    print(
        f"wrote {args.out}: {len(rows) + len(strip_rows)} runs in {time.perf_counter() - t0:.1f} s"
    )
    bad = [r for r in rows if not abs(r["relative_error"]) <= TOLERANCE]
    bad += [r for r in strip_rows if not abs(r["rel_error"]) <= TOLERANCE]
    return 1 if bad else 0


def run_strip_verify(*, quick: bool = False) -> list[dict]:
    """The strip of N rows by its 2-D simulation (atlas.simulation.strip): the force-speed
    relation of the remote point force at v = 0.5, 0.7, 0.85 for N = 2 and 5 (quick: N = 2 at
    v = 0.7), F/F_atlas(v_sim) - 1 within TOLERANCE. Serial: six runs of ~0.5 s CPU each."""
    from atlas.simulation.strip import strip_force_speed_check

    if quick:
        return strip_force_speed_check(rows=(2,), speeds=(0.7,))
    return strip_force_speed_check()


def strip_report(rows) -> str:
    lines = ["strip N  target v   measured v  F/F_atlas(v_sim) - 1"]
    for r in rows:
        lines.append(
            f"{r['rows']:7d} {r['v_target']:9.4f} {r['v_sim']:11.6f} {r['rel_error']:+12.2e}"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())

"""Stability map: which admissible steady states are stable (``make stability``).

For each criterion family and parameter point, admissible steady states along the speed axis
are perturbed in the simulator (``atlas.simulation.stability``: a bond's failure advanced by
delta and by delta/2, a displacement kick near the tip; K = 200 failures) and labelled stable,
marginal or unstable by the growth or decay of the failure intervals' deviation from 1/v. The
states are the regime atlas's point-force steady starts (``pipelines.regimes``: its force grid
spaced in speed, the same start speeds to the last bit) at reduced resolution: the lowest
``keep_lowest`` speeds of every curve (the bottom of the admissible range, where the
instabilities are) and every ``thin``-th of the others. Families: brittle over v; IT over
(v, tau) and TB over (v, D) at the regime atlas's parameters; generalised TB over (D, p) and
structural-temporal over (tau, d) on reduced parameter grids; speeds from
``stability.SIZED_MIN_SPEED`` = 0.05 up (below, the chain that keeps the reflections away for
200 failures grows to ~13,500 masses). A few states are also run for
K = 600 failures (role "law"), long enough to tell an algebraic decay from a geometric one.

Cross-check: where ``--regimes`` names a regime atlas (default outputs/regimes.nc, if it
exists), each of its steady starts at a mapped state (either load) is compared: one that holds
(steady within 0.5 % of its start speed) should be stable or marginal here, one that leaves
unstable; the agreement is a global attribute (``numerics_regime_agreement``).

Writes ``outputs/stability.nc`` (stage "stability" of ``atlas.cubes.schema``, through
``atlas.cubes.io.write_cube``: a temporary file, then a rename) and the figure
``figures/stability_map.png/.pdf`` over the admissibility maps of ``--admissibility``
(default outputs/admissibility.nc). Runs are kept in ``outputs/stability_runs/`` as they finish;
``--resume`` reuses them. Progress: a bar on a terminal, a line per batch otherwise.

Units: k = M = 1, spacing 1, v_c = 1; forces F/(k u_s); tau, D in 1/v_c; d in spacings.

Usage: ``python -m pipelines.stability [--quick] [--resume] [--out PATH] [--regimes PATH]
[--admissibility PATH] [--processes N | --workers N | --scheduler ADDRESS | --serial]``.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from atlas.lattices.chain import CHAIN
from atlas.simulation import stability as st
from atlas.simulation.campaign import CampaignConfig, param_text, run_all_stored, task_key
from pipelines import regimes
from pipelines.verify import add_executor_arguments, executor_options

#: the regime atlas's curves, force grid and start speeds (the same functions and settings)
_REGIME_GRID = {k: regimes.FULL_CONFIG[k] for k in ("n_forces", "n_below", "v_top", "curve_v")}
_IT_TAUS = (0.5, 1.0, 2.0, 3.0, 5.0, 10.0)
_TB_DS = (0.01, 0.03, 0.05, 0.1, 0.2)
FULL_CONFIG = {
    **_REGIME_GRID,
    "load": "remote_point_force",
    "n_failures": st.N_FAILURES,
    "families": [
        {"criterion": "brittle", "params": [{}], "keep_lowest": 30, "thin": 1},
        {
            "criterion": "incubation",
            "params": [{"tau": t} for t in _IT_TAUS],
            "keep_lowest": 3,
            "thin": 2,
        },
        {
            "criterion": "tuler_butcher",
            "params": [{"D": D} for D in _TB_DS],
            "keep_lowest": 3,
            "thin": 2,
        },
        {
            "criterion": "generalised_tuler_butcher",
            "params": [{"D": D, "p": p} for D in (0.05, 0.1, 0.2) for p in (1.0, 2.0, 3.0)],
            "keep_lowest": 2,
            "thin": 5,
        },
        {
            "criterion": "structural_temporal",
            "params": [{"tau": t, "d": d} for t in (1.0, 5.0) for d in (0.25, 0.5, 1.0, 2.0)],
            "keep_lowest": 2,
            "thin": 5,
        },
    ],
    # K = 600: over [50, 600) the geometric and algebraic terms of the envelope separate
    "law_failures": 600,
    "law_states": [
        (c, p, v)
        for c, p in (
            ("brittle", {}),
            ("incubation", {"tau": 1.0}),
            ("tuler_butcher", {"D": 0.1}),
            ("generalised_tuler_butcher", {"D": 0.1, "p": 3.0}),
            ("structural_temporal", {"tau": 1.0, "d": 0.5}),
        )
        for v in (0.35, 0.5, 0.7)
    ],
}
QUICK_CONFIG = {
    "load": "remote_point_force",
    "n_failures": 200,
    "families": [],
    # explicit states: an unstable one just above the brittle minimum 0.2741, stable ones,
    # and one marginal at dt = 0.01 and stable at dt/2 (the refinement: tail exponent 0.49 +-
    # 0.08 at dt = 0.01, 1.11 +- 0.15 at 0.005)
    "states": [
        ("brittle", {}, 0.28),
        ("brittle", {}, 0.5),
        ("incubation", {"tau": 1.0}, 0.5),
        ("tuler_butcher", {"D": 0.1}, 0.3),
        ("generalised_tuler_butcher", {"D": 0.05, "p": 1.0}, 0.49),
    ],
    "law_failures": 300,
    "law_states": [("brittle", {}, 0.7)],
}
#: batches of the campaign (a progress line after each when stderr is not a terminal)
BATCHES = 10


def thinned(speeds, keep_lowest: int, thin: int) -> list[float]:
    """The lowest ``keep_lowest`` speeds and every ``thin``-th of the others (ascending)."""
    s = sorted(float(x) for x in speeds)
    return s[:keep_lowest] + s[keep_lowest:][thin - 1 :: thin]


def family_speeds(config) -> list[tuple[str, dict, float]]:
    """(criterion, params, v) of the families: the regime atlas's point-force steady start
    speeds of each curve (``regimes.build_tasks``), thinned."""
    if not config.get("families"):
        return []
    grid = {
        "parameters": [(f["criterion"], p) for f in config["families"] for p in f["params"]],
        "loads": [config["load"]],
        "sim": regimes.FULL_CONFIG["sim"],
        **{k: config[k] for k in _REGIME_GRID},
    }
    tasks, _ = regimes.build_tasks(grid, regimes.curves(grid))
    out = []
    for fam in config["families"]:
        for params in fam["params"]:
            speeds = [
                t["v_start"]
                for t in tasks
                if t["start"] == "steady"
                and t["criterion"] == fam["criterion"]
                and t["params"] == params
                and t["v_start"] >= st.SIZED_MIN_SPEED
            ]
            for v in thinned(speeds, fam["keep_lowest"], fam["thin"]):
                out.append((fam["criterion"], dict(params), v))
    return out


def lattice_of(config):
    """The configuration's lattice: ``config["lattice"]`` None (Slepyan's chain) or a lattice
    mapping (``Lattice.to_mapping``, e.g. {"name": "chain", "gamma": 0.2, "beta": 0.7}; the
    name defaults to "chain"), validated by the registry (``lattice_from_mapping``); the
    families need Slepyan's chain (their speeds are the regime atlas's)."""
    from atlas.lattices.registry import lattice_from_mapping

    spec = config.get("lattice")
    if spec is None:
        return None
    if config.get("families"):
        raise ValueError("lattice: the families are the regime atlas's states (Slepyan's chain)")
    return lattice_from_mapping(dict(spec))


def states(config) -> list[dict]:
    """Every state of the map: criterion, params, v, K, role, lattice and its campaign
    tasks."""
    lattice = lattice_of(config)
    rows = []
    listed = [(c, p, v, "map") for c, p, v in family_speeds(config)]
    listed += [(c, dict(p), float(v), "map") for c, p, v in config.get("states", [])]
    listed += [(c, dict(p), float(v), "law") for c, p, v in config.get("law_states", [])]
    for c, p, v, role in listed:
        K = int(config["law_failures"] if role == "law" else config["n_failures"])
        row = dict(criterion=c, params=p, v=float(v), role=role, n_failures=K, dt=st.DT)
        row.update(lattice=(lattice or CHAIN).label, tasks=_tasks(row, config, lattice))
        rows.append(row)
    return rows


def _tasks(row, config, lattice) -> dict:
    """The campaign tasks of a row at its time step ``row["dt"]``; the long runs of role "law"
    only tell the law: reference and advance."""
    tasks = st.state_tasks(
        row["criterion"],
        row["params"],
        row["v"],
        load=config["load"],
        n_failures=row["n_failures"],
        lattice=lattice,
        dt=row["dt"],
    )
    if row["role"] == "law":
        tasks = {k: tasks[k] for k in ("reference", "advance")}
    return tasks


def measure_refined(rows, config, store, *, executor=None) -> None:
    """Measure every row; the states that hold but are not labelled stable at the base time
    step are run again at half of it (``stability.DT``: the tail is where the time
    discretisation shows), and those numbers are reported, the first label kept as
    ``row["coarse_label"]``."""
    lattice = lattice_of(config)
    run_states(rows, store, executor=executor)
    for r in rows:
        r["measured"] = st.measure_state(r["runs"], r["v"], n_failures=r["n_failures"])
        r["coarse_label"] = r["measured"]["label"]
    again = [r for r in rows if r["measured"]["holds"] and r["measured"]["label"] != "stable"]
    for r in again:
        r["dt"] = 0.5 * r["dt"]
        r["tasks"] = _tasks(r, config, lattice)
    if again:
        n_runs = sum(len(r["tasks"]) for r in again)
        print(f"stability: {len(again)} states not stable at dt, again at dt/2 ({n_runs} runs)")
        run_states(again, store, executor=executor)
    for r in again:
        r["measured"] = st.measure_state(r["runs"], r["v"], n_failures=r["n_failures"])


def _cost(task) -> float:
    sim = task["sim"]
    return float(sim["n_masses"]) * float(sim["t_end"]) / float(sim["dt"])


def run_states(rows, store, *, executor=None) -> None:
    """Run every task of ``rows`` (costliest first, in BATCHES batches, stored in ``store``)
    and attach the results as ``row["runs"]``."""
    from atlas.core.parallel import executor as make_executor

    flat = [(i, k, t) for i, r in enumerate(rows) for k, t in r["tasks"].items()]
    order = sorted(range(len(flat)), key=lambda j: (-_cost(flat[j][2]), j))
    results = [None] * len(flat)
    size = max(1, math.ceil(len(order) / BATCHES))
    t0 = time.perf_counter()
    opts = {"processes": 2} if executor is None else dict(executor)
    with make_executor(**opts) as ex:  # one pool of workers for every batch
        for b in range(0, len(order), size):
            part = order[b : b + size]
            out = run_all_stored([flat[j][2] for j in part], store, desc="stability runs", ex=ex)
            for j, res in zip(part, out, strict=True):
                results[j] = res
            if not sys.stderr.isatty():
                done = min(b + size, len(order))
                elapsed = time.perf_counter() - t0
                print(f"stability: {done}/{len(order)} runs done ({elapsed:.0f} s)", flush=True)
    for r in rows:
        r["runs"] = {}
    for (i, k, _), res in zip(flat, results, strict=True):
        rows[i]["runs"][k] = res


def regime_outcomes(rows, regimes_ds) -> dict:
    """Compare the regime atlas's steady starts with the map (module docstring): per row the
    point-force outcome (0 none, 1 holds, 2 leaves) and the agreement over every matched run
    of either load."""
    outcome = [0] * len(rows)
    agree = compared = 0
    if regimes_ds is None:
        return dict(outcome=outcome, agree=0, compared=0)
    start = np.array([str(x) for x in regimes_ds.start.values])
    crit = np.array([str(x) for x in regimes_ds.criterion.values])
    par = np.array([str(x) for x in regimes_ds.parameters.values])
    load = np.array([str(x) for x in regimes_ds["load"].values])
    vs = regimes_ds.start_speed.values
    speed, regime = regimes_ds.speed.values, regimes_ds.regime.values
    for i, r in enumerate(rows):
        if r["role"] != "map":
            continue
        hit = np.flatnonzero(
            (start == "steady")
            & (crit == r["criterion"])
            & (par == param_text(r["params"]))
            & (np.abs(vs - r["v"]) < 1e-9)
        )
        for j in hit:
            holds = int(regime[j]) == 1 and abs(speed[j] / vs[j] - 1.0) < regimes.REACHED_TOL
            if load[j] == "remote_point_force":
                outcome[i] = 1 if holds else 2
            compared += 1
            agree += int(holds == (r["measured"]["label"] != "unstable"))
    return dict(outcome=outcome, agree=agree, compared=compared)


_LAW_CODES = {"undecided": 0, "geometric": 1, "algebraic": 2}


def _linear_code(row) -> int:
    """0 not checked, 1 nonlinear, 2 linear (the ``linear`` flags)."""
    m = row["measured"]
    if not m["holds"] or "advance_half" not in row["runs"]:
        return 0
    return 2 if m["linearity"]["linear"] else 1


def _variables(rows, outcomes) -> dict:
    def col(f, dtype=float):
        return np.array([f(r) for r in rows], dtype=dtype)

    def m(r):
        return r["measured"]

    return {
        "criterion": np.array([r["criterion"] for r in rows], dtype=object),
        "parameters": np.array([param_text(r["params"]) for r in rows], dtype=object),
        **{k: col(lambda r, k=k: r["params"].get(k, math.nan)) for k in ("tau", "D", "p", "d")},
        "load": np.array([r["tasks"]["reference"]["load"] for r in rows], dtype=object),
        "lattice": np.array([r["lattice"] for r in rows], dtype=object),
        "role": np.array([r["role"] for r in rows], dtype=object),
        "speed": col(lambda r: r["v"]),
        "force": col(lambda r: r["tasks"]["reference"]["force"]),
        "n_failures": col(lambda r: r["n_failures"], np.int64),
        "n0": col(lambda r: r["tasks"]["reference"]["sim"]["n0"], np.int64),
        "n_masses": col(lambda r: r["tasks"]["reference"]["sim"]["n_masses"], np.int64),
        "holds": col(lambda r: m(r)["holds"], bool),
        "reference_failures": col(lambda r: m(r)["reference_failures"], np.int64),
        "reference_deviation": col(lambda r: m(r)["reference_deviation"]),
        "stability": col(lambda r: st.LABELS.index(m(r)["label"]), np.int64),
        "coarse_stability": col(lambda r: st.LABELS.index(r["coarse_label"]), np.int64),
        "dt": col(lambda r: r["dt"]),
        "law": col(lambda r: _LAW_CODES[m(r)["law_fit"]["law"]], np.int64),
        "multiplier": col(lambda r: m(r)["law_fit"]["mu"]),
        "multiplier_error": col(lambda r: m(r)["law_fit"]["mu_se"]),
        "exponent": col(lambda r: m(r)["tail"]["alpha"] if m(r)["holds"] else math.nan),
        "exponent_error": col(lambda r: m(r)["tail"]["alpha_se"] if m(r)["holds"] else math.nan),
        "period": col(lambda r: m(r)["law_fit"]["period"]),
        "early_multiplier": col(lambda r: m(r)["early"]["mu"]),
        "early_multiplier_error": col(lambda r: m(r)["early"]["mu_se"]),
        "response_first": col(lambda r: m(r)["advance_first"]),
        "multiplier_half": col(lambda r: m(r)["tail_half"]["mu"]),
        "exponent_half": col(lambda r: m(r)["tail_half"]["alpha"]),
        "linearity_deviation": col(lambda r: m(r)["linearity"]["deviation"]),
        "linear": col(_linear_code, np.int64),
        "kick_multiplier": col(lambda r: m(r)["tail_kick"]["mu"]),
        "kick_exponent": col(lambda r: m(r)["tail_kick"]["alpha"]),
        "compared_failures": col(lambda r: m(r)["advance_compared"], np.int64),
        "regime_outcome": np.array(outcomes["outcome"], dtype=np.int64),
    }


def run_stability(config=None, *, executor=None, store=None, regimes_ds=None):
    """The stability dataset (stage "stability"); ``store``: directory of per-run results;
    ``regimes_ds``: a regime atlas to cross-check against (or None)."""
    from atlas.cubes.io import make_cube

    config = QUICK_CONFIG if config is None else config
    t0 = time.perf_counter()
    rows = states(config)
    n_runs = sum(len(r["tasks"]) for r in rows)
    print(f"stability: {len(rows)} states, {n_runs} runs ({time.perf_counter() - t0:.0f} s)")
    measure_refined(rows, config, store, executor=executor)
    # the regime atlas runs Slepyan's chain only
    outcomes = regime_outcomes(rows, regimes_ds if config.get("lattice") is None else None)
    data = {k: v for k, v in config.items() if k != "families"}
    data["families"] = [dict(f) for f in config.get("families", [])]
    data["tasks"] = [task_key(t) for r in rows for t in r["tasks"].values()]
    cfg = CampaignConfig(
        "Admissibility Atlas: stability of the admissible steady states",
        data,
        lattice=lattice_of(config) or CHAIN,
    )
    numerics = {
        "advance": st.ADVANCE,
        "kick": st.KICK,
        "hold_tolerance": st.HOLD_TOL,
        "sigmas": st.SIGMAS,
        "growth_min": st.GROWTH_MIN,
        "stable_exponent": st.STABLE_EXPONENT,
        "stable_multiplier": st.STABLE_MULTIPLIER,
        "linear_tolerance": st.LINEAR_TOL,
        "tail_window_start": st.TAIL_WINDOW[0],
        "early_window": f"{st.EARLY_WINDOW[0]}-{st.EARLY_WINDOW[1]}",
        "regime_compared": outcomes["compared"],
        "regime_agree": outcomes["agree"],
        "regime_agreement": (
            outcomes["agree"] / outcomes["compared"] if outcomes["compared"] else math.nan
        ),
    }
    return make_cube(
        "stability",
        {"state": np.arange(len(rows))},
        _variables(rows, outcomes),
        config=cfg,
        numerics=numerics,
        detail=f"{len(rows)} states",
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    ap.add_argument("--quick", action="store_true", help="the quick configuration")
    ap.add_argument("--resume", action="store_true", help="reuse the stored runs")
    ap.add_argument("--out", default="outputs/stability.nc")
    ap.add_argument("--store", default=None, help="per-run results (default <out stem>_runs)")
    ap.add_argument("--regimes", default="outputs/regimes.nc", help="regime atlas to compare")
    ap.add_argument(
        "--admissibility", default="outputs/admissibility.nc", help="maps of the figure"
    )
    ap.add_argument("--figures", default=None, help="figure directory (default figures/ by --out)")
    add_executor_arguments(ap)
    args = ap.parse_args(argv)
    out = Path(args.out)
    store = Path(args.store) if args.store else out.parent / f"{out.stem}_runs"
    if not args.resume and store.exists():
        shutil.rmtree(store)
    from atlas.cubes.io import open_netcdf, write_cube

    reg = open_netcdf(args.regimes) if args.regimes and os.path.isfile(args.regimes) else None
    t0 = time.perf_counter()
    ds = run_stability(
        QUICK_CONFIG if args.quick else FULL_CONFIG,
        executor=executor_options(args),
        store=str(store),
        regimes_ds=reg,
    )
    write_cube(ds, out)
    n = ds.sizes["state"]
    print(f"wrote {out}: {n} states in {time.perf_counter() - t0:.1f} s")
    if reg is not None:
        print(
            f"regime atlas cross-check: {ds.attrs['numerics_regime_agree']} of "
            f"{ds.attrs['numerics_regime_compared']} steady starts agree"
        )
    from atlas.plotting.stability import plot_stability_map
    from atlas.plotting.style import save_figure

    fig_dir = Path(args.figures) if args.figures else out.parent / "figures"
    os.makedirs(fig_dir, exist_ok=True)
    adm = open_netcdf(args.admissibility) if os.path.isfile(args.admissibility) else None
    for path in save_figure(plot_stability_map(open_netcdf(out), adm), fig_dir / "stability_map"):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

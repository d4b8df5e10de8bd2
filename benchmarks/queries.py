"""Benchmarks of the questions to the atlas: ``atlas query`` (from the cubes and exact),
``atlas fit``, and the start-up of the command line.

Physics units: v in v_c, tau in 1/v_c; forces F/(k u_s).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.harness import Bench, benchmark, timing

#: targets (seconds): start-up of the command (``atlas --version``), an exact query in a
#: process that has imported atlas, a query from the cubes, a fit to 10 points
STARTUP_S = 0.3
QUERY_EXACT_S = 0.010
QUERY_CUBE_S = 0.050
FIT_10_S = 10.0


def clear_caches() -> None:
    """Empty the solver's and the samples' caches: the next question solves anew."""
    from atlas.solver import wiener_hopf
    from atlas.steady import samples

    wiener_hopf._steady_state_cached.cache_clear()
    samples.ahead_samples.cache_clear()


# ---- probes (run in a child process against either tree) -----------------------------------------
def query_exact_seconds(speeds: list[float], tau: float) -> dict:
    """Wall and CPU seconds of ``atlas.query(v, exact=True, tau=tau)`` at each speed with cold
    caches, in a process that has imported atlas and asked once (kernels loaded)."""
    import atlas

    atlas.query(0.5, exact=True, tau=tau)
    wall, cpu = [], []
    for v in speeds:
        clear_caches()
        c0, t0 = time.process_time(), time.perf_counter()
        atlas.query(v, exact=True, tau=tau)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - t0)
    return {"wall_s": float(np.median(wall)), "cpu_s": float(np.median(cpu))}


def _atlas_exe() -> str:
    return str(Path(sys.executable).parent / "atlas")


@benchmark("cli_startup", quick=True)
def cli_startup(b: Bench) -> None:
    """The command line's start-up (``atlas --version``) and a whole exact ``atlas query``
    process, before and after: one process per side and round, interleaved."""
    rounds = b.pick(10, 2)
    exe = _atlas_exe()
    res = b.pair.command(lambda tree: [exe, "--version"], rounds)
    query = ["query", "--v", "0.33", "--tau", "1.3", "--exact", "--json"]
    res_q = b.pair.command(lambda tree: [exe, *query], b.pick(5, 1))

    def sample(r, side, clock="wall_s"):
        return None if r[side] is None else [x[clock] for x in r[side]]

    b.compare(
        "CLI start-up, atlas --version", sample(res, "before"), sample(res, "after"), STARTUP_S
    )
    b.compare(
        "atlas query --exact from the shell (start-up + question)",
        sample(res_q, "before"),
        sample(res_q, "after"),
    )
    b.figure(
        description="`atlas --version` and `atlas query --v 0.33 --tau 1.3 --exact --json`, "
        "each a fresh process per side and round (wall; CPU of the process)",
        version={k: None if v is None else [x["wall_s"] for x in v] for k, v in res.items()},
        version_cpu={k: None if v is None else [x["cpu_s"] for x in v] for k, v in res.items()},
        query_exact={k: None if v is None else [x["wall_s"] for x in v] for k, v in res_q.items()},
    )


@benchmark("query_exact", quick=True)
def query_exact(b: Bench) -> None:
    """An exact query after import, before and after: cold caches, several speeds per child."""
    speeds = b.pick([0.33, 0.41, 0.52, 0.67, 0.78], [0.33])
    res = b.pair.probe(query_exact_seconds, b.pick(3, 1), speeds=speeds, tau=1.3)

    def sample(side, clock):
        return None if res[side] is None else [r[clock] for r in res[side]]

    b.compare(
        "atlas.query --exact after import",
        sample("before", "wall_s"),
        sample("after", "wall_s"),
        QUERY_EXACT_S,
    )
    b.compare(
        "atlas.query --exact after import",
        sample("before", "cpu_s"),
        sample("after", "cpu_s"),
        QUERY_EXACT_S,
        basis="CPU",
    )
    b.figure(
        description="atlas.query(v, exact=True, tau=1.3), IT, cold solver caches, median over "
        f"speeds {speeds} in each child",
        before=res["before"],
        after=res["after"],
    )


@benchmark("ask")
def ask(b: Bench) -> None:
    """Questions on the current code: a query from the cubes (file reopened each run), an
    exact query (caches cleared), a fit to 10 points with its curve."""
    import importlib

    import atlas
    from atlas.analysis.fit import fit
    from atlas.cli import commands as cli

    q = importlib.import_module("atlas.analysis.query")
    with tempfile.TemporaryDirectory(prefix="bench-ask-") as tmp:
        quick = Path(__file__).resolve().parents[1] / "atlas" / "configs" / "quick.toml"
        cli.main(["run", "--config", str(quick), "--output-dir", tmp, "--serial"])
        v = np.linspace(0.3, 0.8, 10)
        F = 0.7 * np.asarray(atlas.force_ratio(v)) / np.asarray(atlas.psi(v, 2.0))

        def cube():
            q._CACHE.clear()
            return q.query(0.33, cube_dir=tmp, tau=1.3)

        def exact():
            clear_caches()
            return q.query(0.33, exact=True, tau=1.3)

        def fit10():
            clear_caches()
            return fit(v, F, 0.01 * F, criterion="incubation")

        r = b.interleave({"query_cube": cube, "query_exact": exact, "fit_10": fit10})
    b.figure(
        description="atlas.query from the quick cubes (file reopened per run), atlas.query "
        "--exact (solver caches cleared), atlas.fit to 10 IT points with the plot curve",
        **{k: timing(x) for k, x in r.items()},
    )
    for key, name, limit in (
        ("query_cube", "query from the cubes", QUERY_CUBE_S),
        ("query_exact", "query --exact", QUERY_EXACT_S),
        ("fit_10", "fit to 10 points", FIT_10_S),
    ):
        b.target(
            name,
            float(np.median(r[key]["wall"])),
            limit,
            measured_cpu=float(np.median(r[key]["cpu"])),
        )


# ---- what a fit promises: coverage and scale ----------------------------------------------
#: the coverage study: IT tau = 3, u_s = 0.7 at 8 speeds 0.15..0.6 (v = 0.15 is below
#: v_min(3): not admissible at the truth), 1 % Gaussian noise with its errors given
COVERAGE_SPEEDS = (0.15, 0.6, 8)
COVERAGE_TAU, COVERAGE_US = 3.0, 0.7
#: targets: the 95 % interval holds the truth in >= 93 % of the trials; 1e5 rows in <= 10 s
#: and <= 1 GB (peak resident memory of the process)
COVERAGE_MIN = 0.93
FIT_ROWS_S = 10.0
FIT_ROWS_MB = 1024.0


def fit_coverage(trials: int) -> dict:
    """Seeds 0..trials-1 of the coverage study: the fraction of 95 % intervals of tau (and
    u_s) that hold the truth, how many fits left points out, and whether every interval held
    its value."""
    from atlas.analysis.fit import FitModel

    v = np.linspace(*COVERAGE_SPEEDS)
    model = FitModel("incubation", v)
    F0 = COVERAGE_US * model.phi / model._evaluate(np.array([COVERAGE_TAU]))[0][:, 0]
    hit = hit_us = left = held = 0
    for seed in range(trials):
        F = F0 * (1.0 + 0.01 * np.random.default_rng(seed).normal(size=v.size))
        r = model.fit_data(F, 0.01 * F0)
        hit += r.ci_low <= COVERAGE_TAU <= r.ci_high
        hit_us += r.us_ci_low <= COVERAGE_US <= r.us_ci_high
        left += r.n_points < r.n_data
        held += r.ci_low <= r.value <= r.ci_high
    return {
        "tau": hit / trials,
        "us": hit_us / trials,
        "left_out": left,
        "held": held,
        "trials": trials,
    }


@benchmark("fit_coverage")
def fit_coverage_bench(b: Bench) -> None:
    """Coverage of ``atlas fit``'s 95 % intervals over 200 seeded trials of data that reach
    into the non-admissible range (IT tau = 3, 8 speeds 0.15..0.6, 1 % noise)."""
    trials = b.pick(200, 20)
    t0 = time.perf_counter()
    res = fit_coverage(trials)
    b.figure(
        description=fit_coverage_bench.__doc__.split("\n\n")[0],
        seconds=time.perf_counter() - t0,
        **res,
    )
    b.target(
        "fit interval coverage of tau",
        res["tau"],
        COVERAGE_MIN,
        sense=">=",
        unit="",
        basis="fraction",
    )
    b.target(
        "fit interval coverage of u_s",
        res["us"],
        COVERAGE_MIN,
        sense=">=",
        unit="",
        basis="fraction",
    )


def fit_rows_cost(rows: int, speeds: int) -> dict:
    """Wall seconds of ``atlas.fit`` (IT, errors given, cold solver caches) to ``rows`` rows
    at ``speeds`` distinct speeds 0.3..0.8, and the process's peak resident memory (MB)."""
    import resource

    import atlas
    from atlas.analysis.fit import fit

    distinct = np.linspace(0.3, 0.8, speeds)
    F0 = (
        0.7 * np.asarray(atlas.force_ratio(distinct)) / np.asarray(atlas.psi(distinct, 2.0)).ravel()
    )
    rng = np.random.default_rng(0)
    idx = rng.integers(0, speeds, rows)
    F = F0[idx] * (1.0 + 0.01 * rng.normal(size=rows))
    clear_caches()
    t0 = time.perf_counter()
    r, _ = fit(distinct[idx], F, 0.01 * F, criterion="incubation", with_curve=False)
    wall = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {"wall_s": wall, "peak_mb": peak, "value": r.value, "rows": rows, "speeds": speeds}


@benchmark("fit_rows", quick=True)
def fit_rows(b: Bench) -> None:
    """``atlas fit`` to 1e5 rows at 20 distinct speeds, in a child process (its peak memory is
    the fit's): R is tabulated once per distinct speed."""
    import json
    import subprocess

    rows = b.pick(100_000, 1_000)
    code = (
        "import json; from benchmarks.queries import fit_rows_cost; "
        f"print(json.dumps(fit_rows_cost({rows}, 20)))"
    )
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root
    )
    res = json.loads(out.stdout.strip().splitlines()[-1])
    b.figure(description=fit_rows.__doc__.split("\n\n")[0], **res)
    b.target("fit to 1e5 rows, wall", res["wall_s"], FIT_ROWS_S)
    b.target(
        "fit to 1e5 rows, peak memory", res["peak_mb"], FIT_ROWS_MB, unit="MB", basis="peak RSS"
    )

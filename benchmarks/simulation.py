"""Benchmarks of the time-domain simulator: mass-steps per second of each criterion's kernel
on the NumPy and the compiled engine, against a bare compiled Verlet loop measured in the same
run (the machine's load moves both), before and after for the kernels with targets.

Units: lattice spacing 1, k = M = 1, v_c = 1; times in 1/v_c; forces F/(k u_s). A mass-step is
one mass advanced by one time step (the whole chain counts at every step, as the NumPy engine
steps it; the compiled engine skips masses exactly at rest: ``active_fraction``).
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from benchmarks.harness import Bench, benchmark, stats


def bench_simulation(
    n_masses: int = 2000,
    t_end: float = 150.0,
    force: float = 3.0,
    tau: float = 5.0,
    D: float = 0.1,
    dt: float = 0.01,
    repeat: int = 2,
    psi: Callable | None = None,
    window: int | None = 256,
    engines=("numpy",),
    extra_cases: bool = False,
) -> dict:
    """Mass-steps per second per criterion and engine, and the incubation-time overheads.

    Same chain, load (remote point force), step and duration for every criterion; best of
    ``repeat`` runs. Returns mass_steps_per_s[criterion] (NumPy engine), it_over_brittle (wall
    ratio of the ring-buffer IT to brittle; target <= 1.5), reintegrate_over_ring (window
    re-integration against the ring buffer, whole run), reintegrate_over_ring_kernel (criterion
    kernels only), tb_over_brittle and, if ``psi`` is given, pseudo_over_ring. With "numba" in
    ``engines``: ``numba`` = {mass_steps_per_s, compile_s (first call, excluded), speedup over
    NumPy, max_fail_time_diff against the NumPy run} per criterion. ``extra_cases`` adds the
    generalised TB (p = 3) and the structural-temporal criterion (d = 1).
    """
    from atlas.simulation import simulate_chain

    cases = {
        "brittle": {},
        "incubation": {"tau": tau},
        "incubation_reintegrate": {"tau": tau},
        "tuler_butcher": {"D": D},
    }
    if psi is not None:
        cases["incubation_pseudo"] = {"tau": tau, "psi": psi}
    if extra_cases:
        cases["generalised_tuler_butcher"] = {"D": D, "p": 3.0}
        cases["structural_temporal"] = {"tau": tau, "d": 1.0}
    out = {
        "mass_steps_per_s": {},
        "wall_s": {},
        "cpu_s": {},
        "criterion_wall_s": {},
        "settings": dict(
            n_masses=n_masses, t_end=t_end, force=force, tau=tau, D=D, dt=dt, repeat=repeat
        ),
    }
    common = dict(n_masses=n_masses, n0=60, dt=dt, t_end=t_end, left_layer=20, window=window)
    reference = {}
    if "numpy" in engines:
        for name, kw in cases.items():
            best = math.inf
            for _ in range(repeat):
                r = simulate_chain(force, criterion=name, **common, **kw)
                if r.wall_time < best:
                    best, ms = r.wall_time, r.mass_steps
                    kern = r.settings["criterion_wall_s"]
                    reference[name] = r
            out["wall_s"][name] = best
            out["cpu_s"][name] = reference[name].settings["cpu_s"]
            out["criterion_wall_s"][name] = kern
            out["mass_steps_per_s"][name] = ms / best
        w = out["wall_s"]
        out["it_over_brittle"] = w["incubation"] / w["brittle"]
        out["reintegrate_over_ring"] = w["incubation_reintegrate"] / w["incubation"]
        k = out["criterion_wall_s"]
        out["reintegrate_over_ring_kernel"] = k["incubation_reintegrate"] / k["incubation"]
        out["tb_over_brittle"] = w["tuler_butcher"] / w["brittle"]
        if psi is not None:
            out["pseudo_over_ring"] = w["incubation_pseudo"] / w["incubation"]
    if "numba" in engines:
        from atlas.simulation.numba_kernels import compile_all

        c0 = time.perf_counter()
        compile_all()
        out["numba_compile_s"] = time.perf_counter() - c0
        nb = {}
        for name, kw in cases.items():
            best = math.inf
            for _ in range(repeat):
                r = simulate_chain(force, criterion=name, engine="numba", **common, **kw)
                if r.wall_time < best:
                    best, ms, rb = r.wall_time, r.mass_steps, r
            cpu = rb.settings["cpu_s"]
            entry = {
                "mass_steps_per_s": ms / best,
                "wall_s": best,
                "n_failures": rb.fail_time.size,
                # CPU time: on a loaded machine the wall time counts other processes too
                "mass_steps_per_cpu_s": ms / cpu if cpu > 0 else math.nan,
                "cpu_s": cpu,
                # the masses actually stepped (the rest ahead of the precursor is skipped)
                "active_fraction": rb.settings["active_mass_steps"] / ms,
            }
            ref = reference.get(name)
            if ref is not None:
                entry["speedup_over_numpy"] = out["wall_s"][name] / best
                c_ref = out["cpu_s"][name]
                entry["speedup_over_numpy_cpu"] = c_ref / cpu if cpu > 0 else math.nan
                same = ref.fail_index.size == rb.fail_index.size and np.array_equal(
                    ref.fail_index, rb.fail_index
                )
                entry["same_failures"] = bool(same)
                entry["max_fail_time_diff"] = (
                    float(np.max(np.abs(ref.fail_time - rb.fail_time)))
                    if same and rb.fail_time.size
                    else math.nan
                )
            nb[name] = entry
        out["numba"] = nb
    return out


# ---- targets of the compiled kernels, before and after ------------------------------------------
#: mass-steps per second (wall) of the compiled kernels, and per CPU second for brittle with every
#: mass moving
KERNEL_TARGETS = {
    "incubation_reintegrate": 1.5e9,
    "structural_temporal": 1.5e9,
    "brittle_all_moving": 2e9,
}
#: the bench run (point force F = 3, dt = 0.01): 2000 masses to t = 150 (the precursor reaches a
#: seventh of the chain), and 400 masses to t = 600 for "every mass moving" (active >= 85 %)
KERNEL_CASES = {
    "incubation_reintegrate": ({"tau": 5.0}, 2000, 150.0),
    "structural_temporal": ({"tau": 5.0, "d": 1.0}, 2000, 150.0),
    "brittle_all_moving": ({}, 400, 600.0),
}


def kernel_rates(cases: list[str], repeat: int, scale: float = 1.0) -> dict:
    """Per case: mass-steps per wall and per CPU second of the compiled engine (best of
    ``repeat`` runs after one untimed run: compilation or cache load excluded), the active
    fraction; and the bare Verlet loop's rate on 2000 masses measured between them."""
    from atlas.simulation import simulate_chain
    from atlas.simulation.numba_kernels import bare_verlet_rate

    out = {}
    for name in cases:
        kw, n_masses, t_end = KERNEL_CASES[name]
        criterion = "brittle" if name == "brittle_all_moving" else name
        common = dict(n_masses=n_masses, n0=60, dt=0.01, t_end=t_end * scale, left_layer=20)
        simulate_chain(3.0, criterion=criterion, engine="numba", **{**common, "t_end": 5.0}, **kw)
        best = None
        for _ in range(repeat):
            r = simulate_chain(3.0, criterion=criterion, engine="numba", **common, **kw)
            if best is None or r.settings["cpu_s"] < best.settings["cpu_s"]:
                best = r
        out[name] = {
            "mass_steps_per_s": best.mass_steps / best.wall_time,
            "mass_steps_per_cpu_s": best.mass_steps / best.settings["cpu_s"],
            "active_fraction": best.settings["active_mass_steps"] / best.mass_steps,
        }
    out["bare_loop"] = {
        "mass_steps_per_s": bare_verlet_rate(2000),
        "mass_steps_per_cpu_s": _bare_cpu_rate(2000),
    }
    return out


def _bare_cpu_rate(n_masses: int, n_steps: int = 20000) -> float:
    """The bare Verlet loop's mass-steps per CPU second (the kernels' clock), on the same
    state as ``bare_verlet_rate``."""
    from atlas.simulation.numba_kernels import _bare_loop

    rng = np.random.default_rng(0)
    u = 1e-3 * rng.standard_normal(n_masses)
    v, a = np.zeros(n_masses), np.zeros(n_masses)
    _bare_loop(1, u, v, a, 0.01)
    c0 = time.process_time()
    _bare_loop(n_steps, u, v, a, 0.01)
    return n_masses * n_steps / (time.process_time() - c0)


@benchmark("kernel_targets", quick=True)
def kernel_targets(b: Bench) -> None:
    """The compiled kernels with targets (window re-integration IT, structural-temporal,
    brittle with every mass moving), before and after, and the bare Verlet loop's rate
    measured in the same child processes; per CPU second (the wall counts the load)."""
    cases = list(KERNEL_CASES)
    res = b.pair.probe(
        kernel_rates, b.pick(3, 1), cases=cases, repeat=b.pick(3, 1), scale=b.pick(1.0, 0.05)
    )

    def sample(side, name, key="mass_steps_per_cpu_s"):
        return None if res[side] is None else [r[name][key] for r in res[side]]

    for name in cases:
        b.compare(
            f"compiled kernel {name}, mass-steps/s",
            sample("before", name),
            sample("after", name),
            KERNEL_TARGETS[name],
            sense=">=",
            unit="mass-steps/s",
            basis="per CPU second",
        )
    bare = sample("after", "bare_loop", "mass_steps_per_s")
    bare_cpu = sample("after", "bare_loop")

    def against_bare(side, name):  # the kernel over the bare loop of the same child
        if res[side] is None:
            return None
        return [
            r[name]["mass_steps_per_cpu_s"] / r["bare_loop"]["mass_steps_per_cpu_s"]
            for r in res[side]
        ]

    for name in cases:
        b.compare(
            f"compiled kernel {name} over the bare Verlet loop",
            against_bare("before", name),
            against_bare("after", name),
            unit="1",
            sense=">=",
            basis="per CPU second, both in the same child process",
        )

    def over_bare(side):  # each kernel over the bare loop of the same child, both per CPU s
        if res[side] is None:
            return None
        return {
            n: stats(
                [
                    r[n]["mass_steps_per_cpu_s"] / r["bare_loop"]["mass_steps_per_cpu_s"]
                    for r in res[side]
                ]
            )
            for n in cases
        }

    b.figure(
        description="compiled engine, point force F = 3, dt = 0.01 (see KERNEL_CASES); the "
        "bare loop is atlas.simulation.numba_kernels.bare_verlet_rate(2000) in the same child",
        bare_loop_mass_steps_per_s=stats(bare),
        bare_loop_mass_steps_per_cpu_s=stats(bare_cpu),
        over_bare_loop={"before": over_bare("before"), "after": over_bare("after")},
        before=res["before"],
        after=res["after"],
    )


@benchmark("simulation")
def simulation(b: Bench) -> None:
    """Every criterion on the NumPy and the compiled engine (``bench_simulation``; remote
    point force F = 3, tau = 5, D = 0.1, dt = 0.01, 2000 masses to t = 150), called ``runs``
    times so that the criteria interleave; the bare loop's rate between the calls."""
    import atlas
    from atlas.simulation import psi_table
    from atlas.simulation.numba_kernels import bare_verlet_rate

    sb = b.pick(dict(n_masses=2000, t_end=150.0), dict(n_masses=300, t_end=15.0))
    # a coarse Psi table for the pseudo-instantaneous scheme: its accuracy does not matter for
    # the speed figure, and the default table costs ~40 atlas solves
    table = psi_table(atlas.psi, 5.0, v_grid=np.linspace(0.3, 0.98, 6))
    calls, bare = [], []
    for _ in range(b.runs):
        calls.append(
            bench_simulation(
                repeat=1, psi=table, tau=5.0, engines=("numpy", "numba"), extra_cases=True, **sb
            )
        )
        bare.append(bare_verlet_rate(sb["n_masses"]))
    crit = list(calls[0]["numba"])
    keys = ("it_over_brittle", "reintegrate_over_ring", "tb_over_brittle", "pseudo_over_ring")
    b.figure(
        description="atlas.simulation on both engines; compile/cache-load time excluded",
        settings=calls[0]["settings"],
        numpy_mass_steps_per_s={
            c: stats([x["mass_steps_per_s"][c] for x in calls])
            for c in calls[0]["mass_steps_per_s"]
        },
        numba={
            key: {c: stats([x["numba"][c][key] for x in calls]) for c in crit}
            for key in ("mass_steps_per_s", "mass_steps_per_cpu_s", "speedup_over_numpy")
        },
        active_fraction={c: float(calls[0]["numba"][c]["active_fraction"]) for c in crit},
        max_fail_time_diff={
            c: max(x["numba"][c]["max_fail_time_diff"] for x in calls) for c in crit
        },
        numpy_ratios={k: stats([x[k] for x in calls]) for k in keys if k in calls[0]},
        bare_loop_mass_steps_per_s=stats(bare),
    )


# ---- the compiled engine's first compile, before and after --------------------------------------
#: a tiny run of one criterion's compiled engine (the engine's ``compile_all`` case), printing
#: the CPU seconds it took: run in a child with an empty cache, that is the first compile
_COLD_RUN = """
import sys, time
from atlas.criteria.registry import get_criterion
from atlas.simulation.numba_kernels import run_numba
from atlas.simulation.settings import SimulationSettings
from atlas.simulation.stepper import step_for_kernel
kernel = get_criterion(sys.argv[1]).kernel_example()
s = SimulationSettings(force=3.0, n_masses=60, n0=10, dt=0.02, t_end=1.0, right_layer=5,
                       stop_margin=5, left_layer=2, engine="numba")
c0 = time.process_time()
run_numba(s.with_dt(step_for_kernel(s.dt, kernel)), kernel)
print(time.process_time() - c0)
"""


def engine_compile_cpu(criteria: list[str]) -> dict:
    """Per criterion: CPU seconds of the compiled engine's first compile (the first tiny run),
    in a fresh copy of this tree's package with an empty numba cache. A copy, because the
    engine caches next to its own source (``EngineCacheLocator``): an empty NUMBA_CACHE_DIR
    alone would still load it."""
    import atlas

    src = Path(atlas.__file__).resolve().parent
    out = {}
    for name in criteria:
        with tempfile.TemporaryDirectory(prefix="atlas-cold-") as d:
            shutil.copytree(src, Path(d) / "atlas", ignore=shutil.ignore_patterns("__pycache__"))
            env = {**os.environ, "PYTHONPATH": d, "NUMBA_CACHE_DIR": str(Path(d) / "cache")}
            p = subprocess.run(
                [sys.executable, "-c", _COLD_RUN, name],
                env=env,
                capture_output=True,
                text=True,
                check=True,
            )
            out[name] = float(p.stdout.split()[-1])
    return out


#: the criteria whose engine compiles longest (structural-temporal) and the plainest (brittle)
COMPILE_CASES = ["structural_temporal", "brittle"]


@benchmark("engine_compile", long=True)
def engine_compile(b: Bench) -> None:
    """The compiled engine's first compile per criterion (CPU s of the first tiny run in a
    fresh copy of the package, empty numba cache), before and after: what a fresh clone's
    first simulation, and the suite's first engine test, pay."""
    res = b.pair.probe(engine_compile_cpu, b.pick(2, 1), criteria=COMPILE_CASES)
    for name in COMPILE_CASES:
        b.compare(
            f"compiled engine's first compile, {name}",
            None if res["before"] is None else [r[name] for r in res["before"]],
            [r[name] for r in res["after"]],
            unit="s",
            basis="CPU",
        )
    b.figure(description="CPU s of the first tiny run, fresh package copy, empty cache", **res)

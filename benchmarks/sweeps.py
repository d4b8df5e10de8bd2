"""Benchmarks of sweeps and scaling: the cost against the number of speeds and eta points, one
dask worker against two, the swept lattice (8 values of gamma) and the regime atlas (before
and after), and both on a dask ``LocalCluster`` of 2 workers against the process pool (the
same bytes).

Physics units: v in v_c.
"""

from __future__ import annotations

import json
import re
import shutil
import sys
from pathlib import Path

import numpy as np

from benchmarks.harness import Bench, benchmark, fit_exponent, stats, timing
from benchmarks.profiles import ETA_DEFAULT, profile

GAMMA_SWEEP_S = 90.0
REGIMES_S = 120.0
#: attributes that record when, where and how long a cube was made (not what it holds)
PROVENANCE = ("history", "date_created", "numerics_wall_time_s", "atlas_executor")
#: variables that measure the machine, not the physics (the schema excludes them from the
#: serial-parallel identity): a run's wall time and its throughput
MACHINE_VARIABLES = ("wall_time", "mass_steps_per_s")


@benchmark("scaling", quick=True)
def scaling(b: Bench) -> None:
    """Cost against the number of speeds (uncached solve + w on the default eta grid, speeds
    equally spaced on [0.25, 0.95], where the per-speed cost is nearly uniform) and against the
    number of eta points at v = 0.5 (solve + evaluation, and evaluation alone)."""
    sizes = b.pick((4, 8, 16, 32), (1, 2, 4))

    def solves(n):
        speeds = np.linspace(0.25, 0.95, n)
        return lambda: [profile(v) for v in speeds]

    cases = {f"speeds_{n}": solves(n) for n in sizes}
    r = b.interleave(cases)
    neta = b.pick((500, 1000, 2000, 4000, 8000), (500, 2000, 8000))
    grids = {n: np.linspace(-20.0, 40.0, n) for n in neta}
    st = profile(0.5)[0]
    cases = {}
    for n in neta:
        cases[f"solve_eta_{n}"] = lambda g=grids[n]: profile(0.5, g)
        cases[f"eval_eta_{n}"] = lambda g=grids[n]: st.w(g)
    re_ = b.interleave(cases)

    def med(res, key, clock="cpu"):
        return float(np.median(res[key][clock]))

    b.figure(
        description="cost against speeds and eta points; exponents from log-log least squares "
        "on the CPU medians",
        speeds={
            "n": list(sizes),
            **{f"n={n}": timing(r[f"speeds_{n}"]) for n in sizes},
            "exponent_cpu": fit_exponent(sizes, [med(r, f"speeds_{n}") for n in sizes]),
        },
        eta_points={
            "n": list(neta),
            **{f"solve n={n}": timing(re_[f"solve_eta_{n}"]) for n in neta},
            **{f"eval n={n}": timing(re_[f"eval_eta_{n}"]) for n in neta},
            "exponent_solve_and_eval_cpu": fit_exponent(
                neta, [med(re_, f"solve_eta_{n}") for n in neta]
            ),
            "exponent_eval_cpu": fit_exponent(neta, [med(re_, f"eval_eta_{n}") for n in neta]),
        },
    )


def profile_chunk(v: np.ndarray, eta: np.ndarray) -> dict:
    """Chunk job of the worker comparison: uncached state + w(eta) per speed."""
    return {"w": np.stack([profile(float(x), eta)[1] for x in np.atleast_1d(v)])}


@benchmark("dask_workers")
def dask_workers(b: Bench) -> None:
    """The same chunked profile job (every 16th default speed, chunks of 8) on a dask
    LocalCluster of one and of two single-threaded workers; results identical."""
    from atlas.core.parallel import executor, map_speeds
    from benchmarks.stages import V_DEFAULT

    speeds = V_DEFAULT[::16]
    with executor(workers=1) as one, executor(workers=2) as two:
        for ex in (one, two):  # imports on the workers, excluded
            map_speeds(ex, profile_chunk, 1, (speeds[-1:],), (ETA_DEFAULT,), desc="warm-up")

        def job(ex):
            return lambda: map_speeds(ex, profile_chunk, 8, (speeds,), (ETA_DEFAULT,), desc="b")

        r = b.interleave({"one_worker": job(one), "two_workers": job(two)})
    np.testing.assert_array_equal(r["one_worker"]["result"]["w"], r["two_workers"]["result"]["w"])
    t1, t2 = timing(r["one_worker"]), timing(r["two_workers"])
    b.figure(
        description="chunked profile job on 1 and 2 dask workers (uncached solves)",
        speeds=int(speeds.size),
        one_worker=t1,
        two_workers=t2,
    )
    b.ratio(
        "dask_one_over_two_workers",
        t1["wall_s"]["median"],
        t2["wall_s"]["median"],
        "wall time, 1 worker / 2 workers (ideal 2)",
    )


# ---- the long jobs, before and after -------------------------------------------------------------
def gamma_sweep_argv(tree, out: Path, *executor: str, config: Path | None = None) -> list[str]:
    """The swept atlas over 8 values of gamma of ``tree`` into ``out`` (every point computed);
    ``config``: another sweep file (default the tree's atlas/configs/gamma_sweep.toml)."""
    config = config or tree.root / "atlas" / "configs" / "gamma_sweep.toml"
    return [
        sys.executable,
        "-m",
        "pipelines.lattice_sweep",
        "--config",
        str(config),
        "--output-dir",
        str(out),
        "--force",
        *(executor or ("--processes", "2")),
    ]


#: the quick sweep's speeds (units of v_c): inside every point's supported range
QUICK_SWEEP_SPEEDS = {"start": 0.05, "stop": 0.4, "step": 0.025}


def _toml_tables(tables: dict, prefix: str = "") -> str:
    """TOML text of nested tables of numbers and strings (the configurations' grid tables)."""
    lines = []
    for key, table in tables.items():
        name = f"{prefix}{key}"
        plain = {k: v for k, v in table.items() if not isinstance(v, dict)}
        if plain:
            lines += [f"[{name}]", *(f"{k} = {json.dumps(v)}" for k, v in plain.items()), ""]
        subs = {k: v for k, v in table.items() if isinstance(v, dict)}
        if subs:
            lines.append(_toml_tables(subs, f"{name}."))
    return "\n".join(lines)


def quick_sweep_config(tree, dest: Path) -> Path:
    """The gamma sweep's 8 lattice points on the quick configuration's grids, written to
    ``dest`` as TOML: the sweep's file followed by the tables of atlas/configs/quick.toml (eta,
    tau, D, the chunking). The speeds are one grid for every point, so they stop below the
    slowest lattice's top speed (0.413 at gamma = -0.2, below its c = sqrt(1 + 4 gamma) = 0.447,
    where the solver stops meeting its accuracy) and start above the highest low-speed limit
    (0.02 c = 0.035 at gamma = 0.5): 15 speeds 0.05, 0.075, ..., 0.4 (the quick file's 19 span
    0.05..0.95). Checked: the result parses
    to that merge."""
    import tomllib

    configs = tree.root / "atlas" / "configs"
    sweep = (configs / "gamma_sweep.toml").read_text()
    quick = tomllib.loads((configs / "quick.toml").read_text())
    tables = {k: v for k, v in quick.items() if isinstance(v, dict)}
    tables["grid"]["v"] = QUICK_SWEEP_SPEEDS
    note = "# the quick configuration's grids (atlas/configs/quick.toml), speeds below 0.447"
    text = f"{sweep.rstrip()}\n\n{note}\n{_toml_tables(tables)}"
    merged, want = tomllib.loads(text), tomllib.loads(sweep)
    want.update(tables)
    if merged != want:  # pragma: no cover - a layout of the TOML files this cannot splice
        raise RuntimeError("the quick gamma sweep's configuration does not splice")
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_text(text)
    return dest


def regimes_argv(tree, out: Path, *executor: str, quick: bool = False) -> list[str]:
    """The regime atlas of ``tree`` (1504 runs; ``quick``: its quick campaign) into ``out``."""
    return [
        sys.executable,
        "-m",
        "pipelines.regimes",
        *(("--quick",) if quick else ()),
        "--out",
        str(out / "regimes.nc"),
        *(executor or ("--processes", "2")),
    ]


def _long_pair(b: Bench, argv, name: str, target: float | None, rounds: int = 1) -> None:
    """``argv(tree, out)`` before and after (``rounds`` each, interleaved ABBA), each into a
    fresh output directory: wall (against ``target``) and CPU of the process tree."""
    from benchmarks.stages import _Scratch

    scratch = _Scratch()
    try:
        res = b.pair.command(
            lambda tree: argv(tree, scratch.fresh(tree.label)), rounds, timeout=7200
        )
    finally:
        scratch.close()
    for clock, tgt, basis in (("wall_s", target, "wall"), ("cpu_s", None, "CPU, user + system")):
        b.compare(
            name,
            None if res["before"] is None else [r[clock] for r in res["before"]],
            [r[clock] for r in res["after"]],
            tgt,
            basis=basis,
        )


@benchmark("gamma_sweep", long=True)
def gamma_sweep(b: Bench) -> None:
    """The swept atlas over 8 values of gamma (atlas/configs/gamma_sweep.toml) on 2 processes,
    before and after, one run each (minutes)."""
    _long_pair(b, gamma_sweep_argv, "gamma sweep, 8 values, 2 processes", GAMMA_SWEEP_S)


@benchmark("regimes", long=True)
def regimes(b: Bench) -> None:
    """``make regimes`` (1504 runs) on 2 processes, before and after, one run each (minutes)."""
    _long_pair(b, regimes_argv, "make regimes, 2 processes", REGIMES_S)


@benchmark("sweeps_quick_pair")
def sweeps_quick_pair(b: Bench) -> None:
    """The two long jobs at their quick sizes, before and after, 2 rounds each interleaved
    (minutes, so every ``make bench`` has a before/after row for both): the gamma sweep's 8
    lattice points on the quick grids (``quick_sweep_config``, written from each tree's own
    configuration files) and the quick regime campaign (``pipelines.regimes --quick``), on 2
    processes. The targets (90 s, 2 min) are the full jobs' (``--long``: ``gamma_sweep``,
    ``regimes``); these rows weigh the fixed costs (start-up, set-up, the serial parts in
    the parent) more than the full jobs do."""
    from benchmarks.stages import _Scratch

    scratch = _Scratch()
    try:
        configs = {}

        def sweep(tree, out):
            if tree.label not in configs:
                dest = scratch.root / f"gamma_sweep_quick_{tree.label}.toml"
                configs[tree.label] = quick_sweep_config(tree, dest)
            return gamma_sweep_argv(tree, out, config=configs[tree.label])

        rounds = b.pick(2, 1)
        _long_pair(b, sweep, "gamma sweep, 8 values, quick grids, 2 processes", None, rounds)
        _long_pair(
            b,
            lambda tree, out: regimes_argv(tree, out, quick=True),
            "make regimes-quick (quick campaign), 2 processes",
            None,
            rounds,
        )
    finally:
        scratch.close()


# ---- the same job on a cluster and on the process pool ------------------------------------------
def same_data(a: Path, b: Path) -> list[str]:
    """The differences between two NetCDF files but for their provenance attributes and the
    variables that time the machine (``MACHINE_VARIABLES``): every other variable's bytes and
    dimensions, the global attributes. Empty: identical."""
    import netCDF4

    diffs = []
    with netCDF4.Dataset(a) as x, netCDF4.Dataset(b) as y:
        x.set_auto_mask(False), y.set_auto_mask(False)
        ga = {k: x.getncattr(k) for k in x.ncattrs() if k not in PROVENANCE}
        gb = {k: y.getncattr(k) for k in y.ncattrs() if k not in PROVENANCE}
        if set(ga) != set(gb) or any(str(ga[k]) != str(gb[k]) for k in ga):
            diffs.append("global attributes")
        if set(x.variables) != set(y.variables):
            diffs.append("variable names")
        for name in (set(x.variables) & set(y.variables)) - set(MACHINE_VARIABLES):
            va, vb = x.variables[name], y.variables[name]
            if va.dimensions != vb.dimensions or va[...].tobytes() != vb[...].tobytes():
                diffs.append(name)
    return diffs


def _netcdf_files(root: Path) -> dict[str, Path]:
    return {str(p.relative_to(root)): p for p in sorted(root.rglob("*.nc"))}


def executors_compared(b: Bench, argv, name: str) -> None:
    from benchmarks.stages import _Scratch

    tree = b.pair.after
    scratch = _Scratch()
    try:
        outs, runs = {}, {"processes": [], "cluster": []}
        for r in range(b.pick(1, 1)):
            for label, flags in (
                (("processes", ("--processes", "2")), ("cluster", ("--workers", "2")))
                if r % 2 == 0
                else (("cluster", ("--workers", "2")), ("processes", ("--processes", "2")))
            ):
                out = scratch.root / f"{label}-{r}"
                runs[label].append(tree.command(argv(tree, out, *flags), timeout=7200))
                outs[label] = out
        files = {k: _netcdf_files(v) for k, v in outs.items()}
        diffs = {
            f: same_data(files["processes"][f], files["cluster"][f])
            for f in files["processes"]
            if f in files["cluster"]
        }
        missing = sorted(set(files["processes"]) ^ set(files["cluster"]))
    finally:
        scratch.close()
    walls = {k: [x["wall_s"] for x in v] for k, v in runs.items()}
    cpus = {k: [x["cpu_s"] for x in v] for k, v in runs.items()}
    b.figure(
        **{
            name: dict(
                wall_s=walls,
                cpu_s=cpus,
                files=len(diffs),
                files_in_one_only=missing,
                differences={f: d for f, d in diffs.items() if d},
                identical=not missing and not any(diffs.values()),
            )
        }
    )
    b.ratio(
        f"{name}_cluster_over_processes",
        float(np.median(walls["cluster"])),
        float(np.median(walls["processes"])),
        f"{name}: dask LocalCluster of 2 workers / process pool of 2, wall",
    )


@benchmark("cluster_vs_processes", long=True)
def cluster_vs_processes(b: Bench) -> None:
    """The gamma sweep and the regime atlas on a dask LocalCluster of 2 workers
    (``--workers 2``; ``--scheduler ADDRESS`` on a real cluster) against the process pool of 2
    (``--processes 2``), current code, interleaved; every NetCDF file compared variable by
    variable (bytes) and attribute by attribute, provenance and the runs' timings aside."""
    executors_compared(b, gamma_sweep_argv, "gamma_sweep")
    executors_compared(b, regimes_argv, "regimes")
    b.figure(
        description="the same job on a LocalCluster and on the process pool: wall, CPU of the "
        "process tree, and whether every cube holds the same bytes (provenance attributes "
        f"{list(PROVENANCE)} and the machine's timings {list(MACHINE_VARIABLES)} aside)"
    )


@benchmark("cluster_vs_processes_quick")
def cluster_vs_processes_quick(b: Bench) -> None:
    """``cluster_vs_processes`` on the quick gamma sweep (its 8 lattice points on the quick
    grids, ``quick_sweep_config``) and the quick regime campaign (``--quick``): the same
    comparison of bytes and wall in minutes."""
    from benchmarks.stages import _Scratch

    scratch = _Scratch()
    try:
        config = quick_sweep_config(b.pair.after, scratch.root / "gamma_sweep_quick.toml")

        def sweep(tree, out, *flags):
            return gamma_sweep_argv(tree, out, *flags, config=config)

        def regimes(tree, out, *flags):
            return regimes_argv(tree, out, *flags, quick=True)

        executors_compared(b, sweep, "gamma_sweep_quick")
        executors_compared(b, regimes, "regimes_quick")
    finally:
        scratch.close()
    b.figure(
        description="the quick jobs on a LocalCluster of 2 workers and on the process pool of "
        f"2: wall, CPU, identical cubes (provenance attributes {list(PROVENANCE)} and the "
        f"machine's timings {list(MACHINE_VARIABLES)} aside)"
    )


# ---- NetCDF files against Zarr stores ------------------------------------------------------------
#: the stores x executors of ``store_sweep``, in the interleaved order of each round
STORE_SWEEP_CASES = {
    "netcdf_processes": ("netcdf", ("--processes", "2")),
    "zarr_processes": ("zarr", ("--processes", "2")),
    "netcdf_cluster": ("netcdf", ("--workers", "2")),
    "zarr_cluster": ("zarr", ("--workers", "2")),
}


def _sweep_wall(stdout: str) -> float | None:
    """The sweep's own wall time, from its last line (interpreter start-up excluded)."""
    m = re.search(r"lattice points in ([\d.]+) s wall", stdout)
    return float(m.group(1)) if m else None


def compare_stores(b: Bench, rounds: int, quick_grids: bool) -> None:
    """The gamma sweep as NetCDF files and as Zarr stores on both executors (see
    ``store_sweep``); ``quick_grids``: on the quick configuration's grids."""
    from benchmarks.stages import _Scratch

    tree = b.pair.after
    scratch = _Scratch()
    config = (
        quick_sweep_config(tree, scratch.root / "gamma_sweep_quick.toml") if quick_grids else None
    )
    runs: dict[str, list[dict]] = {k: [] for k in STORE_SWEEP_CASES}
    sizes: dict[str, int] = {}
    try:
        for r in range(rounds):
            order = list(STORE_SWEEP_CASES.items())
            for name, (store, flags) in order if r % 2 == 0 else order[::-1]:
                out = scratch.root / f"{name}-{r}"
                argv = [*gamma_sweep_argv(tree, out, *flags, config=config), "--store", store]
                res = tree.command(argv, timeout=7200)
                runs[name].append(
                    {
                        "wall_s": res["wall_s"],
                        "cpu_s": res["cpu_s"],
                        "sweep_wall_s": _sweep_wall(res["stdout"]),
                    }
                )
                sizes[name] = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
                shutil.rmtree(out, ignore_errors=True)
    finally:
        scratch.close()
    grids = "the quick configuration's grids" if quick_grids else "the default grids"
    b.figure(
        description=f"gamma sweep (8 lattice points, {grids}), NetCDF files against Zarr stores, "
        "2 processes and a LocalCluster of 2 workers, cases interleaved (reversed every other "
        "round); wall and CPU of the command (its process tree), the sweep's own wall",
        **{
            k: {
                c: stats([x[c] for x in v])
                for c in ("wall_s", "cpu_s", "sweep_wall_s")
                if v[0][c] is not None
            }
            for k, v in runs.items()
        },
        bytes=sizes,
    )
    tag = "_quick" if quick_grids else ""
    for executor in ("processes", "cluster"):
        z, n = runs[f"zarr_{executor}"], runs[f"netcdf_{executor}"]
        b.ratio(
            f"store_sweep{tag}_zarr_over_netcdf_{executor}",
            float(np.median([x["wall_s"] for x in z])),
            float(np.median([x["wall_s"] for x in n])),
            f"gamma sweep ({grids}) wall, Zarr stores over NetCDF files ({executor}; medians)",
        )


@benchmark("store_sweep", long=True)
def store_sweep(b: Bench) -> None:
    """The gamma sweep (8 lattice points) written as NetCDF files and as Zarr stores
    (``--store zarr``), on 2 processes and on a dask LocalCluster of 2 workers, current code:
    a fresh process and output directory per run, the four cases interleaved per round. Ratios
    Zarr over NetCDF per executor (medians), and the bytes on disk."""
    compare_stores(b, b.pick(2, 1), quick_grids=False)


@benchmark("store_sweep_quick")
def store_sweep_quick(b: Bench) -> None:
    """``store_sweep`` on the quick configuration's grids (19 speeds, tau and D grids of 10 and
    20 values) over the same 8 lattice points: minutes, 3 interleaved rounds. Where the sweep
    is small, the ratio weighs the stores' fixed costs (opening, metadata, the cluster's start)
    more than the full sweep does."""
    compare_stores(b, b.pick(3, 1), quick_grids=True)

"""Benchmarks of the stages of ``make atlas``: the whole of it (before and after), each stage on
its own in one process (before and after), and, on the current code, the criteria functionals
against the profiles, the generic criterion stage, and the link variable.

Physics units: v in v_c, tau and D in 1/v_c.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np

from benchmarks.harness import Bench, benchmark, stats, timing

ROOT = Path(__file__).resolve().parents[1]
#: the default velocity grid (961 speeds) and parameter grids (200 values each)
V_DEFAULT = np.round(np.arange(0.020, 0.980 + 1e-9, 0.001), 3)
TAU_DEFAULT = np.round(np.arange(1, 201) * 0.05, 4)
D_DEFAULT = np.round(np.arange(1, 201) * 0.005, 4)

MAKE_ATLAS_S = 12.0
#: the machine the wall target is set for: 2 cores. The wall target holds only if the CPU of
#: the whole run fits in the cores' time at the share of it the run keeps busy (measured:
#: 0.9-0.95 on a quiet machine; the rest is the serial start-up, each stage's last chunk and
#: the figures that wait for their cubes)
MAKE_ATLAS_CORES = 2
MAKE_ATLAS_BUSY = 0.92
MAKE_ATLAS_CPU_S = MAKE_ATLAS_S * MAKE_ATLAS_CORES * MAKE_ATLAS_BUSY
MAKE_ATLAS_RSS = 2 * 1024**3
GTIME = "/usr/bin/time" if os.access("/usr/bin/time", os.X_OK) else None


def _venv() -> Path:
    """This checkout's virtual environment (the interpreter's, not resolved: a venv's python is
    a link to the system's)."""
    import sys

    return Path(sys.executable).parent.parent


def make_atlas_argv(tree, out: Path, config: str | None = None) -> list[str]:
    """``make atlas`` of ``tree`` into ``out`` on this checkout's virtual environment, set-up
    excluded (``VENV_DEP=``: the stamp of the installed venv is not a prerequisite)."""
    make = shutil.which("make") or "make"
    venv = _venv()
    argv = [make, "-C", str(tree.root), "-o", f"{venv}/.installed", "atlas", f"OUT={out}"]
    argv += [f"VENV={venv}", "VENV_DEP="]
    if config:
        argv.append(f"CONFIG={config}")
    return [GTIME, "-v", *argv] if GTIME else argv


def _stage_walls(stderr: str) -> dict:
    walls = {}
    for m in re.finditer(r"atlas: stage (\S+) wrote \S+ in ([\d.]+) s", stderr):
        walls[m.group(1)] = float(m.group(2))
    for m in re.finditer(r"atlas: stages and figures done in ([\d.]+) s", stderr):
        walls["stages_and_figures"] = float(m.group(1))
    return walls


def _max_rss(stderr: str) -> int | None:
    m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", stderr)
    return int(m.group(1)) * 1024 if m else None


class _Scratch:
    """A fresh output directory per call under one temporary folder (removed at the end)."""

    def __init__(self):
        self.root = Path(tempfile.mkdtemp(prefix="atlas-bench-"))
        self.n = 0

    def fresh(self, label: str) -> Path:
        self.n += 1
        out = self.root / f"{label}-{self.n}"
        for old in self.root.glob(f"{label}-*"):
            shutil.rmtree(old, ignore_errors=True)
        return out

    def close(self):
        shutil.rmtree(self.root, ignore_errors=True)


@benchmark("make_atlas", quick=True)
def make_atlas(b: Bench) -> None:
    """``make atlas`` end to end (default configuration; quick one in the smoke run) into a
    fresh output directory, before and after, interleaved: wall, CPU of the process tree,
    peak RSS of its largest process, and the stages' own log lines."""
    config = b.pick(None, "atlas/configs/quick.toml")
    scratch = _Scratch()
    try:
        res = b.pair.command(
            lambda tree: make_atlas_argv(tree, scratch.fresh(tree.label), config),
            b.pick(3, 1),
            timeout=1800,
        )
    finally:
        scratch.close()

    def sample(side, key):
        return None if res[side] is None else [r[key] for r in res[side]]

    what = "default" if config is None else "quick"
    b.compare(
        f"make atlas ({what} configuration, after set-up)",
        sample("before", "wall_s"),
        sample("after", "wall_s"),
        MAKE_ATLAS_S if config is None else None,
    )
    b.compare(
        f"make atlas ({what}), CPU of all its processes",
        sample("before", "cpu_s"),
        sample("after", "cpu_s"),
        MAKE_ATLAS_CPU_S if config is None else None,
        basis="CPU, user + system"
        + (
            f" (target: the wall target on {MAKE_ATLAS_CORES} cores {MAKE_ATLAS_BUSY:.0%} busy)"
            if config is None
            else ""
        ),
    )
    b.compare(
        f"make atlas ({what}), cores kept busy",
        _busy(res["before"]),
        _busy(res["after"]),
        sense=">=",
        unit="1",
        basis=f"CPU / ({MAKE_ATLAS_CORES} cores x wall), per run; on a loaded machine the "
        "other jobs' share lowers it",
    )
    rss = {s: None if res[s] is None else [_max_rss(r["stderr"]) for r in res[s]] for s in res}
    if rss["after"] and None not in rss["after"]:
        b.compare(
            f"make atlas ({what}), peak memory of one process",
            rss["before"] if rss["before"] and None not in rss["before"] else None,
            rss["after"],
            MAKE_ATLAS_RSS if config is None else None,
            unit="bytes",
            basis="max RSS, GNU time",
        )
    b.figure(
        description=f"`make atlas` ({what} configuration: every cube and figure) into a fresh "
        "OUT directory on this checkout's venv (VENV_DEP= skips the set-up); CPU = user + "
        "system of make and every descendant; stage walls from the run's log lines",
        stage_wall_s={
            s: None if res[s] is None else [_stage_walls(r["stderr"]) for r in res[s]] for s in res
        },
    )


def _busy(runs) -> list[float] | None:
    """Per run, the share of the cores' time its processes used: CPU / (cores x wall)."""
    if runs is None:
        return None
    return [r["cpu_s"] / (MAKE_ATLAS_CORES * r["wall_s"]) for r in runs]


def stage_cpu_seconds(out: str, figures_processes: int = 1) -> dict:
    """CPU and wall seconds of each stage of the default atlas built serially in this process
    (``atlas run --stages NAME --serial``), then of the figures drawn in this process
    (``ATLAS_FIGURE_PROCESSES=1``); ``out``: a fresh output directory."""
    import contextlib
    import io
    import time

    os.environ["ATLAS_FIGURE_PROCESSES"] = str(figures_processes)
    from atlas.cli import commands as cli
    from atlas.pipeline import runner

    config = runner.load(None)
    times = {}
    for name in (*runner.stage_names(config), "figures"):
        argv = (
            ["figures", "--output-dir", out]
            if name == "figures"
            else ["run", "--stages", name, "--serial", "--output-dir", out]
        )
        c0, t0 = time.process_time(), time.perf_counter()
        with contextlib.redirect_stderr(io.StringIO()):
            status = cli.main(argv)
        if status:
            raise RuntimeError(f"atlas {' '.join(argv)} exited {status}")
        times[name] = {"cpu_s": time.process_time() - c0, "wall_s": time.perf_counter() - t0}
    return times


@benchmark("atlas_stages")
def atlas_stages(b: Bench) -> None:
    """Each stage of the default atlas on its own, serially in one process, before and after:
    where the CPU time of ``make atlas`` goes (the figures drawn in one process too)."""
    scratch = _Scratch()
    try:
        res = {"before": [] if b.pair.before else None, "after": []}
        for _, tree in b.pair.sides(b.pick(1, 1)):
            out = str(scratch.fresh(tree.label))
            res[tree.label].append(tree.probe(stage_cpu_seconds, timeout=1800, out=out))
    finally:
        scratch.close()
    stages = list(res["after"][0])
    for name in stages:
        b.compare(
            f"stage {name}, serial",
            None
            if res["before"] is None
            else [r[name]["cpu_s"] for r in res["before"] if name in r],
            [r[name]["cpu_s"] for r in res["after"]],
            basis="CPU, one process",
        )
    b.figure(
        description="CPU and wall of each stage built alone and serially (atlas run --stages "
        "NAME --serial, then atlas figures in one process), default configuration",
        before=res["before"],
        after=res["after"],
    )


# ---- the current code only -----------------------------------------------------------------------
def _subsample(b: Bench) -> np.ndarray:
    """Every 16th speed of the default grid (61 speeds; 4 in the smoke run)."""
    return V_DEFAULT[0::16] if not b.quick else V_DEFAULT[100::240]


def _config(speeds, **extra):
    from atlas.pipeline.config import config_from_mapping, load_config, merge_config
    from atlas.pipeline.runner import default_config_path

    base = load_config(None, default=default_config_path()).to_mapping()
    over = {"grid": {"v": {"values": [float(x) for x in speeds]}}, **extra}
    return config_from_mapping(merge_config(base, over))


def _samples(speeds):
    from atlas.steady.samples import samples_from_state
    from benchmarks.profiles import solve_uncached

    return [samples_from_state(solve_uncached(float(v)), 1 / 256, 40) for v in speeds]


@benchmark("criteria_functionals", quick=True)
def criteria_functionals(b: Bench) -> None:
    """The per-speed criteria functionals on samples of the steady state (default parameter
    grids: IT and TB 200 values, generalised TB 200 D x 4 p, structural-temporal 200 tau x
    4 d, the exact tau*) against building the state and samples, serial, summed over a
    subsample of the default speeds."""
    from atlas.criteria.generalised_tuler_butcher import generalised_tuler_butcher_from_samples
    from atlas.criteria.incubation import incubation_from_samples, tau_star_from_samples
    from atlas.criteria.structural_temporal import structural_temporal_from_samples
    from atlas.criteria.tuler_butcher import tuler_butcher_from_samples

    p_grid, d_grid = np.array([1.0, 1.5, 2.0, 3.0]), np.array([0.25, 0.5, 1.0, 2.0])
    speeds = _subsample(b)
    samples = _samples(speeds)

    def over(func):
        return lambda: [func(s) for s in samples]

    r = b.interleave(
        {
            "state_and_samples": lambda: _samples(speeds),
            "incubation": over(lambda s: incubation_from_samples(s, TAU_DEFAULT)),
            "tuler_butcher": over(lambda s: tuler_butcher_from_samples(s, D_DEFAULT)),
            "generalised_tuler_butcher": over(
                lambda s: generalised_tuler_butcher_from_samples(s, D_DEFAULT, p_grid)
            ),
            "structural_temporal": over(
                lambda s: structural_temporal_from_samples(s, TAU_DEFAULT, d_grid)
            ),
            "tau_star": over(tau_star_from_samples),
        }
    )
    b.figure(
        speeds=int(speeds.size),
        description="per-speed functionals on samples (1/256 to 40), serial, summed over the "
        "subsample; the fractions are of building the state and samples",
        **{k: timing(v) for k, v in r.items()},
    )
    base = np.asarray(r["state_and_samples"]["cpu"])
    for k in r:
        if k != "state_and_samples":
            b.ratio(
                f"{k}_over_profiles",
                float(np.median(np.asarray(r[k]["cpu"]) / base)),
                1.0,
                f"{k} functional / state + samples, per-run CPU ratio, median",
            )


def _former_chunk(v, w, W, tip, wave_number, wave_amplitude, remainder, step, crit, grid):
    """The plain stage loop: one criterion evaluation per speed, stacked, no checks."""
    from atlas.cubes.io import samples_from_rows

    rows = [
        crit.evaluate(
            samples_from_rows(
                v[i], w[i], W[i], tip[i], wave_number[i], wave_amplitude[i], remainder[i], step
            ),
            grid,
        )
        for i in range(v.size)
    ]
    out = {
        crit.ratio_name: np.array([r.ratio for r in rows]),
        "admissible": np.array([r.admissible for r in rows], dtype=bool),
    }
    for name in crit.extra_variables:
        out[name] = np.array([r.extras[name] for r in rows])
    return out


@benchmark("criterion_stage", quick=True)
def criterion_stage(b: Bench) -> None:
    """The generic criterion stage (validation of every evaluation, opening and force through
    the criterion base) against a plain chunk loop over the same evaluations, IT and TB on the
    same stored samples, serial, interleaved: the cost of the generic machinery itself."""
    from atlas.core.parallel import executor, map_speeds
    from atlas.cubes.io import ahead_step, sample_arrays
    from atlas.pipeline.stages import criterion, profiles

    speeds = _subsample(b)
    config = _config(
        speeds, criteria=["incubation", "tuler_butcher"], numerics={"chunk_v": b.pick(8, 2)}
    )
    with executor(serial=True) as ex:
        prof = profiles.build(config, {}, ex)

    def generic():
        with executor(serial=True) as ex:
            return [
                criterion.build(config, {"profiles": prof}, ex, c, links=False)
                for c in config.cube_criteria
            ]

    def direct():
        step = ahead_step(prof)
        with executor(serial=True) as ex:
            return [
                map_speeds(
                    ex,
                    _former_chunk,
                    config.chunk_v,
                    sample_arrays(prof),
                    (step, crit, config.parameter_grid(crit)),
                    desc=crit.name,
                )
                for crit in config.cube_criteria
            ]

    generic(), direct()  # first calls load the compiled kernels (once per process)
    r = b.interleave({"generic": generic, "direct": direct})
    same = all(
        np.array_equal(cube[k].values, data[k], equal_nan=True)
        for cube, data in zip(r["generic"]["result"], r["direct"]["result"], strict=True)
        for k in data
    )
    ratio = [g / d for g, d in zip(r["generic"]["cpu"], r["direct"]["cpu"], strict=True)]
    b.figure(
        speeds=int(speeds.size),
        generic=timing(r["generic"]),
        direct=timing(r["direct"]),
        ratio_cpu=stats(ratio),
        identical_data=same,
        description="generic criterion stage (cube assembled) vs the plain chunk loop, IT + TB",
    )
    b.ratio(
        "criterion_stage_over_loop",
        float(np.median(ratio)),
        1.0,
        "generic criterion stage / plain evaluation loop, per-run CPU, median",
    )


@benchmark("links", quick=True)
def links(b: Bench) -> None:
    """What the link variable ``link_strength_needed`` adds to each criterion stage: the
    generic stage with and without it, interleaved, serial, default parameter grids."""
    from atlas.core.parallel import executor
    from atlas.pipeline.stages import criterion, profiles

    speeds = _subsample(b)
    config = _config(speeds, numerics={"chunk_v": b.pick(8, 2)})
    with executor(serial=True) as ex:
        prof = profiles.build(config, {}, ex)
    out = {}
    for crit in config.cube_criteria:

        def stage(with_links, crit=crit):
            with executor(serial=True) as ex:
                return criterion.build(config, {"profiles": prof}, ex, crit, links=with_links)

        stage(True)  # compiled kernels loaded
        r = b.interleave({"with": lambda: stage(True), "without": lambda: stage(False)})
        extra = [
            (a - c) / speeds.size
            for a, c in zip(r["with"]["cpu"], r["without"]["cpu"], strict=True)
        ]
        ratio = [a / c for a, c in zip(r["with"]["cpu"], r["without"]["cpu"], strict=True)]
        out[crit.name] = dict(
            with_links=timing(r["with"]),
            without_links=timing(r["without"]),
            ratio_cpu=stats(ratio),
            link_cpu_per_speed_s=stats(extra),
            estimate_default_grid_cpu_s=float(np.median(extra)) * V_DEFAULT.size,
        )
        b.ratio(
            f"links_{crit.name}_with_over_without",
            float(np.median(ratio)),
            1.0,
            f"{crit.name} stage with link_strength_needed / without, per-run CPU, median",
        )
    b.figure(
        speeds=int(speeds.size),
        criteria=out,
        description="criterion stages with / without the link variable (serial)",
    )


def criterion_stage_seconds(every: int = 3) -> dict:
    """CPU seconds of each criterion stage of the default configuration on every ``every``-th
    default speed, built serially in this process from one profiles build, without and with
    the link variable (a probe: runs on either tree); the kernels are loaded first."""
    import time

    from atlas.core.parallel import executor
    from atlas.pipeline import compiled
    from atlas.pipeline.stages import criterion, profiles

    compiled.warm_up()  # every stage kernel loaded (both trees have it)
    config = _config(V_DEFAULT[::every])
    with executor(serial=True) as ex:
        prof = profiles.build(config, {}, ex)
        out = {}
        for crit in config.cube_criteria:
            row = {}
            for links in (False, True):
                c0 = time.process_time()
                criterion.build(config, {"profiles": prof}, ex, crit, links=links)
                row["with_links" if links else "without_links"] = time.process_time() - c0
            out[crit.name] = row
    return out


@benchmark("criterion_stages", quick=True)
def criterion_stages(b: Bench) -> None:
    """Each criterion stage (the functional, then with the link variable) on a third of the
    default speeds from the same profiles, serial, before and after: where the criteria's
    share of ``make atlas`` went (the link windows, the TB root)."""
    every = b.pick(3, 240)
    res = b.pair.probe(criterion_stage_seconds, b.pick(2, 1), timeout=1800, every=every)
    names = list(res["after"][0])
    for name in names:
        for key, what in (("without_links", "functional"), ("with_links", "with links")):
            b.compare(
                f"stage {name}, {what} ({V_DEFAULT[::every].size} speeds)",
                None if res["before"] is None else [r[name][key] for r in res["before"]],
                [r[name][key] for r in res["after"]],
                basis="CPU, one process",
            )
    b.figure(
        speeds=int(V_DEFAULT[::every].size),
        description=f"criterion stages on every {every}th default speed, serial, without and "
        "with link_strength_needed (the difference is the link variable)",
        before=res["before"],
        after=res["after"],
    )


@benchmark("write_cubes")
def write_cubes(b: Bench) -> None:
    """Writing the profiles cube and a criterion cube of a subsample (``write_cube``: the
    compression choice, the HDF5 calls behind the lock), interleaved."""
    from atlas.core.parallel import executor
    from atlas.cubes.io import write_cube
    from atlas.pipeline.stages import criterion, profiles

    speeds = _subsample(b)
    config = _config(speeds, criteria=["incubation"])
    with executor(serial=True) as ex:
        prof = profiles.build(config, {}, ex)
        it = criterion.build(config, {"profiles": prof}, ex, config.cube_criteria[0])
    with tempfile.TemporaryDirectory(prefix="bench-write-") as tmp:
        r = b.interleave(
            {
                "profiles": lambda: write_cube(prof, Path(tmp) / "profiles.nc", chunk_v=8),
                "incubation": lambda: write_cube(it, Path(tmp) / "incubation.nc", chunk_v=8),
            }
        )
        sizes = {k: (Path(tmp) / f"{k}.nc").stat().st_size for k in r}
    b.figure(
        speeds=int(speeds.size),
        sizes_bytes=sizes,
        description="write_cube of the profiles and IT cubes of the subsample",
        **{k: timing(v) for k, v in r.items()},
    )

"""``make bench``: the benchmark report -> ``outputs/bench/report.{json,md}``.

Speed targets live here, never in timed tests: a missed target is *reported*, the run never
fails because a machine is slow. Every figure is the median and spread (quartiles, min/max) of
at least ``--runs`` (default 5) runs; every comparison is measured side by side in the same
process with the runs interleaved (A, B, A, B, ...) so that a change of load on this shared
machine hits both sides alike. Wall time (``time.perf_counter``) and the process's CPU time
(``time.process_time``) are both recorded: on a loaded machine the CPU time is the better
measure of "one core", the wall time is what a user waits. The load average is recorded at
the start and the end of the run.

Figures (units: seconds unless stated; physics units k = M = spacing = v_c = 1):

1. ``profile_one``: one Wiener-Hopf profile at 1e-6 on the default eta grid (-20..40 step 1/32),
   uncached (``_steady_state_cached.__wrapped__``) + ``w(eta)``, at several speeds (target
   <= 30 ms on one core); against (a) the prescribed-tip time-domain simulation (at the
   accuracy it reaches, measured against the atlas) and (b) the direct contour quadrature
   ``atlas.steady.quadrature.profile_quad`` (timed on a few eta points and scaled per point).
2. ``velocity_grid``: the default 961-speed grid through the profile stage's chunk function on
   a 2-worker dask LocalCluster (target <= 40 s); and the Psi (200 tau) and Lambda (200 D)
   evaluation as a fraction of building state + samples for the same speeds (target <= 20%).
3. ``make_atlas``: ``make atlas`` end to end into a temporary output directory (venv set-up
   excluded with ``make -o``), wall time and peak RSS (target <= 60 s, <= 2 GB).
4. ``scaling``: cost against the number of speeds and of eta points, log-log fitted exponents.
5. ``simulation``: ``atlas.simulation.bench_simulation`` (mass-steps per second per criterion,
   IT ring buffer / brittle <= 1.5x, window re-integration / ring buffer >= 10x at tau = 5).
6. ``dask``: one worker against two for the same chunked profile job.
7. ``ask`` (full mode only): ``atlas.analysis.query`` from the cubes (<= 50 ms), ``--exact``
   (<= 0.5 s), ``atlas.analysis.fit`` to 10 points (<= 10 s), and the start-up of a process.
8. ``lattice_sweep`` (only with ``--lattice-sweep``: minutes): the swept atlas over 8 values of
   gamma (atlas/configs/gamma_sweep.toml) on 2 processes, wall and CPU (target <= 6 min).

Run: ``python -m pipelines.bench [--quick] [--out outputs/bench] [--runs N] [--skip FIG,...]``.
"""

from __future__ import annotations

import os

# One BLAS/OpenMP thread per process: the "one core" figures must not borrow the second core.
# (Set before NumPy is imported; the Makefile exports the same.)
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse  # noqa: E402
import datetime as _dt  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import re  # noqa: E402
import resource  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

SCHEMA = "atlas-bench/1"
ROOT = Path(__file__).resolve().parents[1]
FIGURES = (
    "profile_one",
    "velocity_grid",
    "make_atlas",
    "scaling",
    "simulation",
    "dask",
    "criterion_stage",
    "new_criteria",
    "ask",
    "links",
)

# Default eta grid of the atlas (pipelines/config/default.toml): -20..40, step 1/32.
ETA_DEFAULT = np.arange(-20.0, 40.0 + 1e-9, 1.0 / 32.0)
V_DEFAULT = np.round(np.arange(0.020, 0.980 + 1e-9, 0.001), 3)
N_TAU = N_D = 200
TAU_DEFAULT = np.round(np.arange(1, N_TAU + 1) * 0.05, 4)
D_DEFAULT = np.round(np.arange(1, N_D + 1) * 0.005, 4)

TARGETS = {
    "profile_one_s": 0.030,
    "velocity_grid_s": 40.0,
    "criteria_fraction": 0.20,
    "make_atlas_s": 60.0,
    "make_atlas_rss_bytes": 2 * 1024**3,
    "it_over_brittle": 1.5,
    "reintegrate_over_ring": 10.0,
    "criterion_stage_over_direct": 1.05,
    "query_cube_s": 0.050,
    "query_exact_s": 0.5,
    "fit_10_s": 10.0,
    "low_speed_profile_s": 1.0,
    "low_speed_peak_bytes": 1024**3,
    "numba_brittle_mass_steps_per_s": 1e9,
    "numba_it_tb_mass_steps_per_s": 5e8,
    "numba_over_numpy": 10.0,
    "verify_wall_s": 180.0,
}

#: settings of the two modes; --quick is a smoke run (< 60 s), not a measurement
SETTINGS = {
    "full": dict(
        speeds_one=(0.1, 0.3, 0.6, 0.9),
        sim=dict(v=0.3, n_masses=800, n0=50),
        quad_eta=(-5.0, 2.0, 7.0),
        grid_stride=16,  # Psi/Lambda fraction and 1-vs-2 worker job: every 16th grid speed
        grid_offset=0,
        grid_full_runs=1,
        chunk_v=8,
        n_speeds=(4, 8, 16, 32),
        n_eta=(500, 1000, 2000, 4000, 8000),
        sim_bench=dict(n_masses=2000, t_end=150.0),
        make_target="full",
        low_speeds=(0.005, 0.0072, 0.01, 0.0145),
        lattices=((0.25, 1.0), (0.0, 2.0)),
        strip_rows=5,
    ),
    "quick": dict(
        speeds_one=(0.3, 0.6),
        sim=dict(v=0.6, n_masses=250, n0=40),
        quad_eta=(2.0,),
        grid_stride=240,  # 0.12, 0.36, 0.60, 0.84 (skips the dear v = 0.02)
        grid_offset=100,
        grid_full_runs=0,
        chunk_v=2,
        n_speeds=(1, 2, 4),
        n_eta=(500, 2000, 8000),
        sim_bench=dict(n_masses=300, t_end=15.0),
        make_target="quick",
        low_speeds=(),
        lattices=(),
        strip_rows=None,  # the quick smoke run skips the strip
    ),
}


# ------------------------------------------------------------------------------------------
# measurement helpers
# ------------------------------------------------------------------------------------------
def stats(values) -> dict:
    """Median and spread of a sample (quartiles by linear interpolation, min, max, n)."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        raise ValueError("stats of an empty sample")
    q1, med, q3 = np.percentile(x, [25, 50, 75])
    return {
        "median": float(med),
        "q1": float(q1),
        "q3": float(q3),
        "iqr": float(q3 - q1),
        "min": float(x.min()),
        "max": float(x.max()),
        "n": int(x.size),
        "values": [float(v) for v in x],
    }


def timed(func: Callable[[], object]) -> tuple[float, float, object]:
    """(wall s, CPU s of this process, result) of one call."""
    c0, t0 = time.process_time(), time.perf_counter()
    out = func()
    return time.perf_counter() - t0, time.process_time() - c0, out


def interleave(cases: dict[str, Callable[[], object]], runs: int) -> dict[str, dict]:
    """Run the cases A, B, C, A, B, C, ... ``runs`` times; wall/CPU samples and last results."""
    res = {k: {"wall": [], "cpu": [], "result": None} for k in cases}
    for _ in range(runs):
        for name, f in cases.items():
            w, c, out = timed(f)
            res[name]["wall"].append(w)
            res[name]["cpu"].append(c)
            res[name]["result"] = out
    return res


def timing(r: dict) -> dict:
    return {"wall_s": stats(r["wall"]), "cpu_s": stats(r["cpu"])}


def fit_exponent(n, t) -> float:
    """Slope of log t against log n (least squares): cost ~ n^slope."""
    n, t = np.log(np.asarray(n, float)), np.log(np.asarray(t, float))
    return float(np.polyfit(n, t, 1)[0])


def loadavg() -> list[float]:
    try:
        return [float(x) for x in os.getloadavg()]
    except OSError:
        return []


def machine_info() -> dict:
    import scipy

    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = None
    try:
        m = re.search(r"MemTotal:\s+(\d+) kB", Path("/proc/meminfo").read_text())
        mem = int(m.group(1)) * 1024 if m else None
    except OSError:
        pass
    try:
        import dask

        dask_version = dask.__version__
    except ImportError:  # pragma: no cover
        dask_version = None
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        affinity = None
    return {
        "cpu_model": cpu,
        "logical_cpus": os.cpu_count(),
        "cpus_usable": affinity,
        "memory_bytes": mem,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "dask": dask_version,
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
    }


class Report:
    """Collects figures, ratios, targets and notes; writes JSON + Markdown atomically."""

    def __init__(self, mode: str, runs: int):
        self.data = {
            "schema": SCHEMA,
            "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "mode": mode,
            "runs": runs,
            "units": "seconds (wall: perf_counter; cpu: process_time of the measuring process), "
            "bytes; physics in lattice spacing 1, k = M = 1, v_c = 1",
            "machine": machine_info(),
            "loadavg_start": loadavg(),
            "loadavg_end": None,
            "duration_s": None,
            "figures": {},
            "ratios": {},
            "targets": [],
            "notes": [],
            "errors": {},
        }
        self._t0 = time.perf_counter()

    def figure(self, name: str, **content) -> None:
        self.data["figures"].setdefault(name, {}).update(content)

    def ratio(self, name: str, numerator: float, denominator: float, description: str) -> float:
        value = float(numerator) / float(denominator)
        self.data["ratios"][name] = {
            "value": value,
            "numerator": float(numerator),
            "denominator": float(denominator),
            "description": description,
        }
        return value

    def target(
        self,
        name: str,
        figure: str,
        measured: float,
        target: float,
        *,
        sense: str = "<=",
        unit: str = "s",
        basis: str = "wall median",
        measured_cpu: float | None = None,
    ) -> None:
        def ok(x):
            return bool(x <= target) if sense == "<=" else bool(x >= target)

        entry = {
            "name": name,
            "figure": figure,
            "target": float(target),
            "sense": sense,
            "unit": unit,
            "measured": float(measured),
            "basis": basis,
            "met": ok(measured),
        }
        if measured_cpu is not None:
            entry["measured_cpu"] = float(measured_cpu)
            entry["met_cpu"] = ok(measured_cpu)
        self.data["targets"].append(entry)

    def note(self, text: str) -> None:
        self.data["notes"].append(text)

    def finish(self) -> dict:
        self.data["loadavg_end"] = loadavg()
        self.data["duration_s"] = time.perf_counter() - self._t0
        return self.data


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically: the package's one writer
    (atlas.core.files.atomic_write, a complete temporary file renamed over the target)."""
    from atlas.core.files import atomic_write

    atomic_write(path, text)


# ------------------------------------------------------------------------------------------
# figure 1: one profile
# ------------------------------------------------------------------------------------------
def _atlas_profile(v: float, eta: np.ndarray):
    """Uncached steady state at the default resolution + w on eta: what one profile costs."""
    from atlas.solver import wiener_hopf as wh

    st = wh._steady_state_cached.__wrapped__(float(v), wh.DEFAULT_RESOLUTION)
    return st, st.w(eta)


def _prescribed_tip(v: float, n_masses: int, n0: int):
    """The time-domain steady profile (atlas.simulation.prescribed_tip_profile)."""
    from atlas.simulation import prescribed_tip_profile

    return prescribed_tip_profile(v, n_masses, n0)


def bench_low_speed(rep: Report, cfg: dict, runs: int) -> None:
    """one uncached profile at low speed (target <= 1 s and <= 1 GB each).

    Time from interleaved runs; the peak of traced allocations (tracemalloc, which slows the
    run, so a separate call) covers the NumPy arrays of the solve.
    """
    import tracemalloc

    speeds = tuple(cfg.get("low_speeds", ()))
    if not speeds:
        return
    eta = ETA_DEFAULT
    r = interleave({f"v{v:g}": (lambda v=v: _atlas_profile(v, eta)) for v in speeds}, runs)
    out = {}
    for v in speeds:
        tracemalloc.start()
        _atlas_profile(v, eta)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        rr = r[f"v{v:g}"]
        out[f"{v:g}"] = {
            **timing(rr),
            "peak_traced_bytes": int(peak),
            "n_points": int(rr["result"][0].n_points),
        }
        rep.target(
            f"one profile at low speed v={v:g} (1e-6)",
            "profile_one_low_speed",
            out[f"{v:g}"]["wall_s"]["median"],
            TARGETS["low_speed_profile_s"],
            measured_cpu=out[f"{v:g}"]["cpu_s"]["median"],
        )
        rep.target(
            f"peak memory of one profile at v={v:g}",
            "profile_one_low_speed",
            peak,
            TARGETS["low_speed_peak_bytes"],
            unit="bytes",
            basis="tracemalloc peak",
        )
    rep.figure("profile_one_low_speed", speeds=out)


def bench_lattice_profiles(rep: Report, cfg: dict, runs: int) -> None:
    """one uncached profile at v = 0.5 c for chain(gamma, beta) (<= 30 ms)."""
    from atlas.lattices.chain import chain
    from atlas.solver import wiener_hopf as wh

    pairs = tuple(cfg.get("lattices", ()))
    if not pairs:
        return
    eta = ETA_DEFAULT

    def one(lat):
        st = wh._steady_state_cached.__wrapped__(0.5 * lat.c, wh.DEFAULT_RESOLUTION, lat)
        return st, st.w(eta)

    lats = {f"gamma={gm:g},beta={bt:g}": chain(gm, bt) for gm, bt in pairs}
    r = interleave({k: (lambda lat=lat: one(lat)) for k, lat in lats.items()}, runs)
    out = {}
    for key in lats:
        out[key] = timing(r[key])
        rep.target(
            f"one profile at v = 0.5 c, chain({key}) (1e-6, one core)",
            "profile_one_lattice",
            out[key]["wall_s"]["median"],
            TARGETS["profile_one_s"],
            measured_cpu=out[key]["cpu_s"]["median"],
        )
    rep.figure("profile_one_lattice", lattices=out)


def bench_strip_profile(rep: Report, cfg: dict, runs: int) -> None:
    """one uncached profile at v = 0.5 c of the strip of 5 rows (<= 30 ms CPU),
    with Slepyan's chain at the same speed as the same-process baseline."""
    from atlas.lattices.strip import strip
    from atlas.solver import wiener_hopf as wh

    rows = cfg.get("strip_rows")
    if not rows:
        return
    eta = ETA_DEFAULT
    key = f"strip(rows={rows})"
    lats = {key: strip(rows), "chain": wh.CHAIN}

    def one(lat):
        st = wh._steady_state_cached.__wrapped__(0.5 * lat.c, wh.DEFAULT_RESOLUTION, lat)
        return st, st.w(eta)

    r = interleave({k: (lambda lat=lat: one(lat)) for k, lat in lats.items()}, runs)
    out = {k: timing(r[k]) for k in lats}
    cpu = out[key]["cpu_s"]["median"]
    rep.target(
        f"one profile at v = 0.5 c, {key} (1e-6, one core)",
        "profile_one_strip",
        cpu,
        TARGETS["profile_one_s"],
        basis="cpu median",
        measured_cpu=cpu,
    )
    rep.figure(
        "profile_one_strip", lattices=out, ratio_to_chain=cpu / out["chain"]["cpu_s"]["median"]
    )


def bench_profile_one(rep: Report, cfg: dict, runs: int) -> None:
    import atlas
    from atlas.steady.quadrature import profile_quad

    eta = ETA_DEFAULT
    sim = cfg["sim"]
    vs = float(sim["v"])
    qeta = np.asarray(cfg["quad_eta"], dtype=float)
    _atlas_profile(0.5, eta)  # warm-up: imports and first-call costs, not measured
    cases = {f"atlas_v{v:g}": (lambda v=v: _atlas_profile(v, eta)) for v in cfg["speeds_one"]}
    if f"atlas_v{vs:g}" not in cases:
        cases[f"atlas_v{vs:g}"] = lambda: _atlas_profile(vs, eta)
    cases["simulation"] = lambda: _prescribed_tip(vs, sim["n_masses"], sim["n0"])
    cases["quadrature"] = lambda: profile_quad(vs, qeta)
    r = interleave(cases, runs)

    per_speed = {}
    for v in sorted({*cfg["speeds_one"], vs}):
        rr = r[f"atlas_v{v:g}"]
        st = rr["result"][0]
        per_speed[f"{v:g}"] = {**timing(rr), "error_estimate": float(st.error_estimate)}
        rep.target(
            f"one profile at v={v:g} (1e-6, {eta.size} eta points, one core)",
            "profile_one",
            per_speed[f"{v:g}"]["wall_s"]["median"],
            TARGETS["profile_one_s"],
            measured_cpu=per_speed[f"{v:g}"]["cpu_s"]["median"],
        )

    # accuracy of the simulated profile, measured against the atlas at the same points
    e_sim, w_sim, mass_steps = r["simulation"]["result"]
    sim_err = float(np.max(np.abs(w_sim - atlas.profile(vs, e_sim))))
    q = r["quadrature"]["result"]
    quad_err = float(np.max(np.abs(q.w - atlas.profile(vs, qeta))))
    t_atlas = per_speed[f"{vs:g}"]["wall_s"]["median"]
    t_sim = timing(r["simulation"])
    t_quad = timing(r["quadrature"])
    scale = eta.size / qeta.size
    quad_full = t_quad["wall_s"]["median"] * scale
    rep.figure(
        "profile_one",
        description="one steady profile w(eta) = u/u0 at accuracy 1e-6 on eta = -20..40 step "
        "1/32 (uncached Wiener-Hopf solve + evaluation), against the time-domain and the "
        f"direct-quadrature routes at v = {vs:g}",
        eta_points=int(eta.size),
        atlas=per_speed,
        simulation={
            **t_sim,
            "v": vs,
            **sim,
            "dt": 0.01,
            "mass_steps": int(mass_steps),
            "points_compared": int(e_sim.size),
            "max_abs_error_vs_atlas": sim_err,
            "what": "prescribed-tip run (atlas.simulation.simulate_chain, prescribed_speed) "
            "normalised by the last opening; its accuracy is its max |w - atlas| on the lattice "
            "points with |eta| <= 30 (it gives the profile only at lattice points)",
        },
        quadrature={
            **t_quad,
            "v": vs,
            "eta": [float(x) for x in qeta],
            "error_estimate": float(q.error_estimate),
            "max_abs_error_vs_atlas": quad_err,
            "scaled_to_grid_s": quad_full,
            "what": f"atlas.steady.quadrature.profile_quad timed on {qeta.size} eta point(s), "
            "scaled "
            f"per point to the {eta.size}-point grid; a lower bound, since the full grid's "
            "|eta| <= 40 forces a contour nearer the real axis (delta = 4/max|eta|) and more "
            "panels",
        },
    )
    rep.ratio(
        "simulation_over_atlas",
        t_sim["wall_s"]["median"],
        t_atlas,
        f"prescribed-tip simulation (accuracy {sim_err:.1e}) / atlas profile at v={vs:g}",
    )
    rep.ratio(
        "quadrature_over_atlas",
        quad_full,
        t_atlas,
        f"direct contour quadrature scaled to {eta.size} points (accuracy "
        f"{max(quad_err, 1e-16):.1e} vs atlas) / atlas profile at v={vs:g}",
    )


# ------------------------------------------------------------------------------------------
# figures 2 and 6: the velocity grid, criteria fraction, dask 1 vs 2 workers
# ------------------------------------------------------------------------------------------
def profile_chunk(v: np.ndarray, eta: np.ndarray) -> dict:
    """Chunk job of the dask comparison: uncached state + w(eta) per speed (so repeated runs on
    the same worker never hit the steady-state cache)."""
    return {"w": np.stack([_atlas_profile(float(x), eta)[1] for x in np.atleast_1d(v)])}


def _criteria_split(speeds: np.ndarray):
    """Per run: (state + samples time, Psi+admissibility time, Lambda time), summed over speeds.
    Each speed's three parts run back to back, so load changes hit them alike."""
    from atlas.criteria.incubation import incubation_from_samples
    from atlas.criteria.tuler_butcher import tuler_butcher_from_samples
    from atlas.solver import wiener_hopf as wh
    from atlas.steady.samples import samples_from_state

    tot = np.zeros((3, 2))
    for v in speeds:
        w0, c0, s = timed(
            lambda v=v: samples_from_state(
                wh._steady_state_cached.__wrapped__(float(v), wh.DEFAULT_RESOLUTION), 1 / 256, 40
            )
        )
        w1, c1, _ = timed(lambda s=s: incubation_from_samples(s, TAU_DEFAULT))
        w2, c2, _ = timed(lambda s=s: tuler_butcher_from_samples(s, D_DEFAULT))
        tot += [[w0, c0], [w1, c1], [w2, c2]]
    return tot


def bench_criteria_fraction(rep: Report, cfg: dict, runs: int) -> None:
    speeds = V_DEFAULT[cfg["grid_offset"] :: cfg["grid_stride"]]
    parts = np.array([_criteria_split(speeds) for _ in range(runs)])  # (runs, 3, 2)
    names = ("state_and_samples", "psi_incubation", "lambda_tuler_butcher")
    out = {
        n: {"wall_s": stats(parts[:, i, 0]), "cpu_s": stats(parts[:, i, 1])}
        for i, n in enumerate(names)
    }
    frac_w = (parts[:, 1, 0] + parts[:, 2, 0]) / parts[:, 0, 0]
    frac_c = (parts[:, 1, 1] + parts[:, 2, 1]) / parts[:, 0, 1]
    rep.figure(
        "velocity_grid",
        description="the default velocity grid (961 speeds) through the profile computation, "
        "and the criteria cubes as a fraction of it",
        criteria={
            **out,
            "speeds": int(speeds.size),
            "speed_stride": cfg["grid_stride"],
            "n_tau": N_TAU,
            "n_D": N_D,
            "fraction_wall": stats(frac_w),
            "fraction_cpu": stats(frac_c),
            "what": "Psi (atlas.criteria.incubation_from_samples, 200 tau, with admissibility) "
            "and Lambda (tuler_butcher_from_samples, 200 D) on samples_from_state(state, 1/256, "
            f"40) against building the state + samples, serial, summed over every "
            f"{cfg['grid_stride']}-th speed of the default grid ({speeds.size} speeds; the "
            "fraction is per speed, so the subsample stands for the grid)",
        },
    )
    rep.ratio(
        "criteria_over_profiles",
        float(np.median(frac_w)),
        1.0,
        "(Psi + Lambda) time / (state + samples) time, per-run ratio, median",
    )
    rep.target(
        "Psi and Lambda cubes as a fraction of the profile stage",
        "velocity_grid",
        float(np.median(frac_w)),
        TARGETS["criteria_fraction"],
        unit="1",
        basis="median of per-run wall ratios",
        measured_cpu=float(np.median(frac_c)),
    )


def _former_chunk(v, w, W, tip, wave_number, wave_amplitude, remainder, step, crit, grid):
    """The former stages' chunk loop: one criterion evaluation per speed, stacked, no checks."""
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


def bench_criterion_stage(rep: Report, cfg: dict, runs: int) -> None:
    """The generic criterion stage (atlas.pipeline.stages.criterion: validation of every evaluation,
    opening/force through atlas.criteria.base) against the former per-criterion stage code (a
    plain chunk loop over the same evaluations, the two divisions written out, make_cube), for
    IT and TB on the same stored samples (serial, interleaved, default tau and D grids, every
    grid_stride-th default speed). Both compute the same extras (tau*, D*, D**), so the ratio
    is the cost of the generic machinery itself."""
    from atlas.core.parallel import executor, map_speeds
    from atlas.cubes.io import ahead_step, make_cube, sample_arrays
    from atlas.cubes.schema import LINK_VARIABLE, has_link_functional
    from atlas.pipeline.config import config_from_mapping, load_config, merge_config
    from atlas.pipeline.runner import default_config_path
    from atlas.pipeline.stages import criterion, profiles

    speeds = V_DEFAULT[cfg["grid_offset"] :: cfg["grid_stride"]]
    base = load_config(None, default=default_config_path()).to_mapping()
    config = config_from_mapping(
        merge_config(
            base,
            {
                "criteria": ["incubation", "tuler_butcher"],
                "grid": {"v": {"values": [float(x) for x in speeds]}},
                "numerics": {"chunk_v": cfg["chunk_v"]},
            },
        )
    )
    with executor(serial=True) as ex:
        prof = profiles.build(config, {}, ex)

    def generic():  # the link variable is measured on its own (figure "links")
        with executor(serial=True) as ex:
            return [
                criterion.build(config, {"profiles": prof}, ex, c, links=False)
                for c in config.cube_criteria
            ]

    def direct():
        step, loads = ahead_step(prof), list(config.loads)
        force_ratio = prof["force_ratio"].values
        cubes = []
        with executor(serial=True) as ex:
            for crit in config.cube_criteria:
                grid = config.parameter_grid(crit)
                data = map_speeds(
                    ex,
                    _former_chunk,
                    config.chunk_v,
                    sample_arrays(prof),
                    (step, crit, grid),
                    desc=crit.name,
                )
                ratio = data[crit.ratio_name]
                positive = ratio > 0
                with np.errstate(divide="ignore", invalid="ignore"):
                    opening = np.where(positive, 1.0 / np.where(positive, ratio, 1.0), np.inf)
                    force = np.where(
                        positive[..., None],
                        force_ratio[:, None, :] / np.where(positive, ratio, 1.0)[..., None],
                        np.inf,
                    )
                link = (
                    {LINK_VARIABLE: np.full(ratio.shape, np.nan)}
                    if (has_link_functional(crit))
                    else {}
                )
                cubes.append(
                    make_cube(
                        crit.name,
                        {"v": config.v, **grid, "load": loads},
                        {**data, "opening": opening, "force": force, **link},
                        config=config,
                        inputs=[prof],
                    )
                )
        return cubes

    # one untimed call of each first: the process's first call of a compiled kernel loads it
    # from the numba cache (~0.2 s, once per process), which is neither path's own cost
    generic(), direct()
    r = interleave({"generic": generic, "direct": direct}, runs)
    same = all(
        np.array_equal(a[k].values, b[k].values, equal_nan=True)
        for a, b in zip(r["generic"]["result"], r["direct"]["result"], strict=True)
        for k in b.data_vars
    )
    ratio = [g / d for g, d in zip(r["generic"]["wall"], r["direct"]["wall"], strict=True)]
    rep.figure(
        "criterion_stage",
        speeds=int(speeds.size),
        n_tau=int(config.tau.size),
        n_D=int(config.D.size),
        generic=timing(r["generic"]),
        direct=timing(r["direct"]),
        ratio_wall=stats(ratio),
        identical_data=same,
        description="generic criterion stage vs the former stage loop, IT + TB cubes",
    )
    rep.ratio(
        "criterion_stage_over_direct",
        float(np.median(ratio)),
        1.0,
        "generic criterion stage / former per-criterion stage code, per-run wall, median",
    )
    rep.target(
        "generic criterion stage over the former stage code",
        "criterion_stage",
        float(np.median(ratio)),
        TARGETS["criterion_stage_over_direct"],
        unit="1",
        basis="median of per-run wall ratios",
    )


def bench_links(rep: Report, cfg: dict, runs: int) -> None:
    """What ``link_strength_needed`` adds to each criterion stage: the generic stage with and
    without it (``build(links=False)``), interleaved, serial, on every grid_stride-th default
    speed and the default parameter grids, for the five criteria; the ratio with/without is
    the stage's slowdown, the difference per speed the link variable's own cost. Also the
    reference per-speed route (``link_strength_needed_from_rows``, what the first version of
    the stages would have called) on the IT grid, as a ratio against the vectorised route."""
    from atlas.core.parallel import executor
    from atlas.links.strength import link_strength_needed_from_rows, link_strength_rows
    from atlas.pipeline.config import config_from_mapping, load_config, merge_config
    from atlas.pipeline.runner import default_config_path
    from atlas.pipeline.stages import criterion, profiles

    speeds = V_DEFAULT[cfg["grid_offset"] :: cfg["grid_stride"]]
    base = load_config(None, default=default_config_path()).to_mapping()
    config = config_from_mapping(
        merge_config(
            base,
            {
                "grid": {"v": {"values": [float(x) for x in speeds]}},
                "numerics": {"chunk_v": cfg["chunk_v"]},
            },
        )
    )
    with executor(serial=True) as ex:
        prof = profiles.build(config, {}, ex)
    out = {}
    for crit in config.cube_criteria:

        def stage(links, crit=crit):
            with executor(serial=True) as ex:
                return criterion.build(config, {"profiles": prof}, ex, crit, links=links)

        r = interleave({"with": lambda: stage(True), "without": lambda: stage(False)}, runs)
        ratio = [a / b for a, b in zip(r["with"]["cpu"], r["without"]["cpu"], strict=True)]
        extra = [
            (a - b) / speeds.size
            for a, b in zip(r["with"]["cpu"], r["without"]["cpu"], strict=True)
        ]
        out[crit.name] = dict(
            with_links=timing(r["with"]),
            without_links=timing(r["without"]),
            ratio_cpu=stats(ratio),
            link_cpu_per_speed_s=stats(extra),
            estimate_default_grid_cpu_s=float(np.median(extra)) * 961,
        )
        rep.ratio(
            f"links_{crit.name}_stage_with_over_without",
            float(np.median(ratio)),
            1.0,
            f"{crit.name} stage with link_strength_needed / without, per-run CPU, median",
        )
    # the per-speed reference route against the vectorised one, IT, a few speeds
    tau = config.tau
    rows = [prof[k].values for k in criterion.LINK_ROWS]
    eta, v = prof["eta"].values, prof["v"].values
    ratio_it = np.ones((v.size, tau.size))
    n = min(8, v.size)

    def vectorised():
        return link_strength_rows(
            "incubation", {"tau": tau}, ratio_it[:n], v[:n], eta, *(a[:n] for a in rows)
        )

    def reference():
        return np.stack(
            [
                link_strength_needed_from_rows(
                    "incubation", {"tau": tau}, ratio_it[i], v[i], eta, *(a[i] for a in rows)
                )
                for i in range(n)
            ]
        )

    r = interleave({"vectorised": vectorised, "reference": reference}, runs)
    diff = float(np.max(np.abs(r["vectorised"]["result"] / r["reference"]["result"] - 1)))
    sp = [b / a for a, b in zip(r["vectorised"]["cpu"], r["reference"]["cpu"], strict=True)]
    rep.figure(
        "links",
        speeds=int(speeds.size),
        criteria=out,
        reference_route=dict(
            speeds=n,
            vectorised=timing(r["vectorised"]),
            reference=timing(r["reference"]),
            speedup_cpu=stats(sp),
            max_rel_difference=diff,
        ),
        description="link_strength_needed: criterion stages with / without it (serial), and "
        "the vectorised route against the per-speed reference (IT, 200 tau)",
    )
    rep.ratio(
        "links_reference_over_vectorised_it",
        float(np.median(sp)),
        1.0,
        "per-speed reference link route / vectorised route, IT 200 tau, CPU, median",
    )


def bench_new_criteria(rep: Report, cfg: dict, runs: int) -> None:
    """Generalised TB (200 D x 4 p), structural-temporal (200 tau x 4 d) and the exact tau*
    extra per speed, against the IT and TB functionals, on the criteria-fraction subsample."""
    from atlas.criteria.generalised_tuler_butcher import generalised_tuler_butcher_from_samples
    from atlas.criteria.incubation import incubation_from_samples, tau_star_from_samples
    from atlas.criteria.structural_temporal import structural_temporal_from_samples
    from atlas.criteria.tuler_butcher import tuler_butcher_from_samples
    from atlas.solver import wiener_hopf as wh
    from atlas.steady.samples import samples_from_state

    p_grid, d_grid = np.array([1.0, 1.5, 2.0, 3.0]), np.array([0.25, 0.5, 1.0, 2.0])
    speeds = V_DEFAULT[cfg["grid_offset"] :: cfg["grid_stride"]]
    samples = [
        samples_from_state(
            wh._steady_state_cached.__wrapped__(float(v), wh.DEFAULT_RESOLUTION), 1 / 256, 40
        )
        for v in speeds
    ]

    def over(func):
        return lambda: [func(s) for s in samples]

    r = interleave(
        {
            "incubation": over(lambda s: incubation_from_samples(s, TAU_DEFAULT)),
            "tuler_butcher": over(lambda s: tuler_butcher_from_samples(s, D_DEFAULT)),
            "generalised_tuler_butcher": over(
                lambda s: generalised_tuler_butcher_from_samples(s, D_DEFAULT, p_grid)
            ),
            "structural_temporal": over(
                lambda s: structural_temporal_from_samples(s, TAU_DEFAULT, d_grid)
            ),
            "tau_star": over(tau_star_from_samples),
        },
        runs,
    )
    rep.figure(
        "new_criteria",
        speeds=int(speeds.size),
        description="per-speed functionals on stored-style samples (1/256 to 40), "
        "serial, summed over the subsample",
        **{k: timing(v) for k, v in r.items()},
    )
    med = {k: float(np.median(v["wall"])) for k, v in r.items()}
    rep.ratio(
        "generalised_tb_over_tb",
        med["generalised_tuler_butcher"],
        med["tuler_butcher"],
        "generalised TB (4 p) / TB time, same D grid",
    )
    rep.ratio(
        "structural_temporal_over_it",
        med["structural_temporal"],
        med["incubation"],
        "structural-temporal (4 d) / IT time, same tau grid",
    )
    rep.ratio(
        "tau_star_over_it",
        med["tau_star"],
        med["incubation"],
        "exact tau* extra / IT functional time",
    )


def _cluster(n: int):
    from atlas.core.parallel import executor

    cm = executor(workers=n)
    return cm, cm.__enter__()


def bench_dask_and_grid(rep: Report, cfg: dict, runs: int, do_dask: bool, do_grid: bool) -> None:
    from atlas.core.parallel import map_speeds

    speeds = V_DEFAULT[cfg["grid_offset"] :: cfg["grid_stride"]]
    full = do_grid and cfg["grid_full_runs"] > 0
    if do_grid and not full:
        rep.note(
            "velocity_grid: full 961-speed run skipped in this mode"
            + ("; see the estimate from the subsample" if do_dask else "")
        )
    if not (do_dask or full):
        return
    clusters = {}
    try:
        t0 = time.perf_counter()
        clusters[2] = _cluster(2)
        start2 = time.perf_counter() - t0
        if do_dask:
            t0 = time.perf_counter()
            clusters[1] = _cluster(1)
            start1 = time.perf_counter() - t0

            def job(n):
                return lambda: map_speeds(
                    clusters[n][1],
                    profile_chunk,
                    cfg["chunk_v"],
                    (speeds,),
                    (ETA_DEFAULT,),
                    desc="bench",
                )

            # warm-up (imports on the workers), excluded from the figures
            for n in (1, 2):
                map_speeds(
                    clusters[n][1], profile_chunk, 1, (speeds[-1:],), (ETA_DEFAULT,), desc="warm-up"
                )
            r = interleave({"one_worker": job(1), "two_workers": job(2)}, runs)
            t1, t2 = timing(r["one_worker"]), timing(r["two_workers"])
            np.testing.assert_array_equal(
                r["one_worker"]["result"]["w"], r["two_workers"]["result"]["w"]
            )
            rep.figure(
                "dask",
                description=f"the same chunked profile job (every {cfg['grid_stride']}-th "
                f"speed of the default grid, {speeds.size} speeds, chunks of {cfg['chunk_v']}, "
                "uncached solves, default eta grid) on a dask LocalCluster of one and of two "
                "single-threaded worker processes; results identical",
                one_worker=t1,
                two_workers=t2,
                cluster_start_s={"one_worker": start1, "two_workers": start2},
                speeds=int(speeds.size),
            )
            rep.ratio(
                "dask_one_over_two_workers",
                t1["wall_s"]["median"],
                t2["wall_s"]["median"],
                "wall time, 1 worker / 2 workers (ideal 2)",
            )
            est = t2["wall_s"]["median"] * V_DEFAULT.size / speeds.size
            rep.figure(
                "velocity_grid",
                estimate_from_subsample_s={
                    "value": est,
                    "what": f"two-worker time of the {speeds.size}-speed subsample x "
                    f"961/{speeds.size} (stratified subsample; the per-speed cost varies ~10x "
                    "over the grid)",
                },
            )
        if full:
            _full_grid(rep, clusters[2][1], cfg)
    finally:
        for cm, _ in clusters.values():
            cm.__exit__(None, None, None)


def _full_grid(rep: Report, ex, cfg: dict) -> None:
    """The whole default grid through the profiles stage's own ``build`` (everything the stage
    computes, no file written), on fresh worker caches: each speed solved once, as in the stage."""
    from atlas.pipeline.config import load_config
    from atlas.pipeline.stages import profiles

    config = load_config(default=ROOT / "atlas" / "configs" / "default.toml")
    walls = []
    for _ in range(cfg["grid_full_runs"]):
        # the workers' steady-state caches (64 entries) hold speeds of the previous run: clear
        ex.client.run(_clear_caches)
        t0 = time.perf_counter()
        profiles.build(config, {}, ex)
        walls.append(time.perf_counter() - t0)
    rep.figure(
        "velocity_grid",
        description="the default velocity grid 0.020..0.980 step 0.001 (961 speeds) through "
        "the profiles stage (atlas.pipeline.stages.profiles.build on the default configuration: "
        "w on the "
        "default eta grid, G/G0, force ratios, tip slope, peak ahead, samples ahead, brittle "
        "mask; cube assembled in memory, not written) on a dask LocalCluster of 2 worker "
        "processes",
        full_grid={
            "wall_s": stats(walls),
            "speeds": int(config.v.size),
            "chunk_v": int(config.chunk_v),
        },
    )
    if len(walls) < 5:
        rep.note(
            f"velocity_grid: the full 961-speed grid was run {len(walls)} time(s) only "
            "(each run takes minutes on this shared machine); the 5-run subsample "
            "estimate gives the spread"
        )
    rep.target(
        "default velocity grid (961 speeds) on 2 workers",
        "velocity_grid",
        float(np.median(walls)),
        TARGETS["velocity_grid_s"],
        basis=f"wall median of {len(walls)} run(s)",
    )


def _clear_caches() -> None:
    from atlas.solver import wiener_hopf
    from atlas.steady import samples

    wiener_hopf._steady_state_cached.cache_clear()
    samples.ahead_samples.cache_clear()


# ------------------------------------------------------------------------------------------
# figure 3: make atlas
# ------------------------------------------------------------------------------------------
def _parse_time_v(text: str) -> dict:
    out = {}
    m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", text)
    if m:
        out["max_rss_bytes"] = int(m.group(1)) * 1024
    m = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", text)
    if m:
        parts = [float(p) for p in m.group(1).split(":")]
        sec = 0.0
        for p in parts:
            sec = sec * 60 + p
        out["elapsed_s"] = sec
    return out


# ---- optional long bench: --lattice-sweep -----------------------------------------------
LATTICE_SWEEP_TARGET_S = 360.0  # the issue: 8 values of gamma, default grids, <= 6 min on 2 cores


def bench_lattice_sweep(rep: Report, cfg: dict, runs: int) -> None:
    """The swept atlas over 8 values of gamma (atlas/configs/gamma_sweep.toml: default v, tau
    and D grids; incubation and Tuler-Butcher cubes) on 2 processes, into a fresh directory:
    wall, CPU of the whole process tree (GNU time -v user + sys) and the load average."""
    gtime = "/usr/bin/time" if os.access("/usr/bin/time", os.X_OK) else None
    tmp = Path(tempfile.mkdtemp(prefix="atlas-bench-sweep-"))
    try:
        cmd = [
            sys.executable,
            "-m",
            "pipelines.lattice_sweep",
            "--config",
            str(ROOT / "atlas" / "configs" / "gamma_sweep.toml"),
            "--output-dir",
            str(tmp),
            "--processes",
            "2",
            "--force",
        ]
        if gtime:
            cmd = [gtime, "-v", *cmd]
        load0 = os.getloadavg()
        t0 = time.perf_counter()
        p = subprocess.run(
            cmd, cwd=ROOT, capture_output=True, text=True, env=dict(os.environ, CI="1")
        )
        wall = time.perf_counter() - t0
        load1 = os.getloadavg()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if p.returncode != 0:
        rep.data["errors"]["lattice_sweep"] = f"exit {p.returncode}: " + p.stderr[-2000:]
        return
    cpu = None
    if gtime:
        user = re.search(r"User time \(seconds\): ([\d.]+)", p.stderr)
        system = re.search(r"System time \(seconds\): ([\d.]+)", p.stderr)
        if user and system:
            cpu = float(user.group(1)) + float(system.group(1))
    rep.figure(
        "lattice_sweep",
        description="swept atlas, 8 values of gamma (gamma_sweep.toml), "
        "2 processes, fresh output directory",
        wall_s=wall,
        cpu_s=cpu,
        load_average_start=list(load0),
        load_average_end=list(load1),
    )
    rep.target(
        "swept atlas over 8 values of gamma, 2 cores, wall",
        "lattice_sweep",
        wall,
        LATTICE_SWEEP_TARGET_S,
        basis="wall, one run",
        measured_cpu=cpu,
    )


def bench_make_atlas(rep: Report, cfg: dict, runs: int) -> None:
    make = shutil.which("make")
    if make is None:
        rep.note("make_atlas: no make on PATH, skipped")
        return
    quick = cfg["make_target"] == "quick"
    gtime = "/usr/bin/time" if os.access("/usr/bin/time", os.X_OK) else None
    walls, rss, cpus, stage_walls = [], [], [], {}
    load = loadavg()
    for _ in range(runs):
        tmp = Path(tempfile.mkdtemp(prefix="atlas-bench-"))
        try:
            cmd = [make, "-C", str(ROOT), "-o", ".venv/.installed", "atlas", f"OUT={tmp}"]
            if quick:
                cmd.append("CONFIG=atlas/configs/quick.toml")
            if gtime:
                cmd = [gtime, "-v", *cmd]
            env = dict(os.environ, CI="1")  # no progress bars
            before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
            t0 = time.perf_counter()
            p = subprocess.run(cmd, env=env, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            if p.returncode != 0:
                rep.data["errors"]["make_atlas"] = (
                    f"exit {p.returncode}: " + (p.stderr or p.stdout)[-2000:]
                )
                return
            info = _parse_time_v(p.stderr) if gtime else {}
            peak = info.get("max_rss_bytes")
            if peak is None:
                after = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
                peak = max(after, before) * 1024
            walls.append(wall)
            rss.append(peak)
            for m in re.finditer(r"atlas: stage (\S+) wrote \S+ in ([\d.]+) s", p.stderr):
                stage_walls.setdefault(m.group(1), []).append(float(m.group(2)))
            for m in re.finditer(r"atlas: figures drawn in ([\d.]+) s", p.stderr):
                stage_walls.setdefault("figures", []).append(float(m.group(1)))
            # the overlapped run (figures drawn by the worker pool during the stages)
            for m in re.finditer(r"atlas: stages and figures done in ([\d.]+) s", p.stderr):
                stage_walls.setdefault("stages_and_figures", []).append(float(m.group(1)))
            m = re.search(r"User time \(seconds\): ([\d.]+)", p.stderr)
            n = re.search(r"System time \(seconds\): ([\d.]+)", p.stderr)
            if m and n:
                cpus.append(float(m.group(1)) + float(n.group(1)))
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    rep.figure(
        "make_atlas",
        description="`make atlas` end to end (%s configuration: every cube and figure) into a "
        "fresh temporary OUT directory; venv set-up excluded (make -o .venv/.installed); peak "
        "memory = max RSS of the largest single process (GNU time -v; every out-of-date stage "
        "and the figures run in one `atlas run` process with 2 forked workers); per-stage "
        "wall times from the run's own log lines; CPU = user + system of make and its children"
        % ("quick" if quick else "default"),
        wall_s=stats(walls),
        cpu_s=stats(cpus) if cpus else None,
        stage_wall_s={k: stats(v) for k, v in stage_walls.items()},
        loadavg_before=load,
        peak_rss_bytes=stats(rss),
        measured_with="/usr/bin/time -v" if gtime else "resource.getrusage(RUSAGE_CHILDREN)",
        configuration="quick" if quick else "default",
    )
    if len(walls) < 5:
        rep.note(
            f"make_atlas: {len(walls)} run(s) (a full atlas takes minutes on this shared "
            "machine; use --atlas-runs 5 for a spread)"
        )
    if not quick:
        rep.target(
            "make atlas, default configuration, wall",
            "make_atlas",
            float(np.median(walls)),
            TARGETS["make_atlas_s"],
            basis=f"wall median of {len(walls)} run(s)",
        )
        rep.target(
            "make atlas, default configuration, peak memory",
            "make_atlas",
            float(np.max(rss)),
            TARGETS["make_atlas_rss_bytes"],
            unit="bytes",
            basis="max over runs of peak RSS",
        )


# ------------------------------------------------------------------------------------------
# figure 4: scaling
# ------------------------------------------------------------------------------------------
def bench_scaling(rep: Report, cfg: dict, runs: int) -> None:
    from atlas.solver import wiener_hopf as wh

    # speeds: equally spaced on [0.25, 0.95], where the per-speed cost is nearly uniform, so
    # the exponent measures the scaling, not the mix of cheap and dear speeds
    sizes = cfg["n_speeds"]
    cases = {}
    for n in sizes:
        vv = np.linspace(0.25, 0.95, n)
        cases[f"speeds_{n}"] = lambda vv=vv: [_atlas_profile(v, ETA_DEFAULT) for v in vv]
    r = interleave(cases, runs)
    t_v = [float(np.median(r[f"speeds_{n}"]["wall"])) for n in sizes]
    c_v = [float(np.median(r[f"speeds_{n}"]["cpu"])) for n in sizes]

    neta = cfg["n_eta"]
    grids = {n: np.linspace(-20.0, 40.0, n) for n in neta}
    st = wh._steady_state_cached.__wrapped__(0.5, wh.DEFAULT_RESOLUTION)
    cases = {}
    for n in neta:
        cases[f"solve_eta_{n}"] = lambda g=grids[n]: _atlas_profile(0.5, g)
        cases[f"eval_eta_{n}"] = lambda g=grids[n]: st.w(g)
    re_ = interleave(cases, runs)
    t_full = [float(np.median(re_[f"solve_eta_{n}"]["wall"])) for n in neta]
    t_eval = [float(np.median(re_[f"eval_eta_{n}"]["wall"])) for n in neta]
    rep.figure(
        "scaling",
        description="cost against the number of speeds (uncached solve + w on the default eta "
        "grid, serial, speeds equally spaced on [0.25, 0.95]) and against the number of eta "
        "points on [-20, 40] at v = 0.5 (solve + evaluation, and evaluation of a solved state "
        "alone); exponents from log-log least squares on the medians",
        speeds={
            "n": list(sizes),
            **{f"n={n}": timing(r[f"speeds_{n}"]) for n in sizes},
            "exponent_wall": fit_exponent(sizes, t_v),
            "exponent_cpu": fit_exponent(sizes, c_v),
        },
        eta_points={
            "n": list(neta),
            **{f"solve n={n}": timing(re_[f"solve_eta_{n}"]) for n in neta},
            **{f"eval n={n}": timing(re_[f"eval_eta_{n}"]) for n in neta},
            "exponent_solve_and_eval_wall": fit_exponent(neta, t_full),
            "exponent_eval_wall": fit_exponent(neta, t_eval),
        },
    )


# ------------------------------------------------------------------------------------------
# figure 5: simulation
# ------------------------------------------------------------------------------------------
def bench_sim(rep: Report, cfg: dict, runs: int) -> None:
    import atlas
    from atlas.simulation import bench_simulation, psi_table

    sb = cfg["sim_bench"]
    # a coarse Psi table for the pseudo-instantaneous scheme: its accuracy does not matter
    # for the speed figure, and the default table costs ~40 atlas solves
    table = psi_table(atlas.psi, 5.0, v_grid=np.linspace(0.3, 0.98, 6))
    calls = [bench_simulation(repeat=1, psi=table, tau=5.0, **sb) for _ in range(runs)]
    crit = list(calls[0]["mass_steps_per_s"])
    keys = (
        "it_over_brittle",
        "reintegrate_over_ring",
        "reintegrate_over_ring_kernel",
        "tb_over_brittle",
        "pseudo_over_ring",
    )
    rep.figure(
        "simulation",
        description="atlas.simulation.bench_simulation (remote point force F = 3, tau = 5, "
        "D = 0.1, dt = 0.01; every criterion in turn within one call, so the runs are "
        f"interleaved), called {runs} times with repeat=1",
        settings=calls[0]["settings"],
        mass_steps_per_s={c: stats([x["mass_steps_per_s"][c] for x in calls]) for c in crit},
        wall_s={c: stats([x["wall_s"][c] for x in calls]) for c in crit},
        ratios={k: stats([x[k] for x in calls]) for k in keys if k in calls[0]},
    )
    it = float(np.median([x["it_over_brittle"] for x in calls]))
    ri = float(np.median([x["reintegrate_over_ring"] for x in calls]))
    rk = float(np.median([x["reintegrate_over_ring_kernel"] for x in calls]))
    rep.ratio("sim_it_over_brittle", it, 1.0, "IT ring buffer / brittle, whole-run wall, median")
    rep.ratio(
        "sim_reintegrate_over_ring",
        ri,
        1.0,
        "window re-integration / ring buffer at tau = 5, whole-run wall, median",
    )
    rep.ratio(
        "sim_reintegrate_over_ring_kernel",
        rk,
        1.0,
        "the same, time in the criterion kernels only, median",
    )
    if "pseudo_over_ring" in calls[0]:
        rep.ratio(
            "sim_pseudo_over_ring",
            float(np.median([x["pseudo_over_ring"] for x in calls])),
            1.0,
            "IT pseudo-instantaneous / IT ring buffer, whole-run wall, median",
        )
    rep.target(
        "IT integral overhead over brittle",
        "simulation",
        it,
        TARGETS["it_over_brittle"],
        unit="1",
        basis="median of per-call wall ratios",
    )
    rep.target(
        "ring buffer vs window re-integration at tau = 5 (whole run)",
        "simulation",
        ri,
        TARGETS["reintegrate_over_ring"],
        sense=">=",
        unit="1",
        basis="median of per-call wall ratios",
    )
    rep.target(
        "ring buffer vs window re-integration at tau = 5 (criterion kernels)",
        "simulation",
        rk,
        TARGETS["reintegrate_over_ring"],
        sense=">=",
        unit="1",
        basis="median of per-call kernel-time ratios",
    )
    _bench_sim_numba(rep, sb, table, runs)


def _bench_sim_numba(rep: Report, sb: dict, table, runs: int) -> None:
    """The compiled engine on the same runs: mass-steps/s, compile time (excluded), speed-up
    over NumPy, agreement of the failure times, the bare-loop ceiling, make verify's time."""
    from atlas.simulation import bench_simulation
    from atlas.simulation.numba_kernels import bare_verlet_rate

    calls = [
        bench_simulation(
            repeat=1, psi=table, tau=5.0, engines=("numpy", "numba"), extra_cases=True, **sb
        )
        for _ in range(runs)
    ]
    crit = list(calls[0]["numba"])
    nb = {c: stats([x["numba"][c]["mass_steps_per_s"] for x in calls]) for c in crit}
    speedup = {c: stats([x["numba"][c]["speedup_over_numpy"] for x in calls]) for c in crit}
    nb_cpu = {c: stats([x["numba"][c]["mass_steps_per_cpu_s"] for x in calls]) for c in crit}
    speedup_cpu = {c: stats([x["numba"][c]["speedup_over_numpy_cpu"] for x in calls]) for c in crit}
    active = {c: float(calls[0]["numba"][c]["active_fraction"]) for c in crit}
    diff = {c: max(x["numba"][c]["max_fail_time_diff"] for x in calls) for c in crit}
    bare = stats([bare_verlet_rate(sb["n_masses"]) for _ in range(max(runs, 1))])
    verify_s = None
    path = ROOT / "outputs" / "simulation.nc"
    if path.is_file():
        from atlas.cubes.io import read_global_attrs

        verify_s = read_global_attrs(path).get("numerics_wall_time_s")
    rep.figure(
        "simulation",
        numba=dict(
            description="the same bench runs on the compiled engine (atlas.simulation."
            "numba_kernels); compile/cache-load time of the first call excluded",
            compile_s=float(calls[0]["numba_compile_s"]),
            mass_steps_per_s=nb,
            speedup_over_numpy=speedup,
            max_fail_time_diff=diff,
            # the same per CPU second of this process (the wall time counts the machine's load)
            mass_steps_per_cpu_s=nb_cpu,
            speedup_over_numpy_cpu=speedup_cpu,
            # mass-steps count the whole chain at every step (as the NumPy engine steps it); the
            # compiled engine steps only the masses not exactly at rest (this fraction of them)
            active_fraction=active,
            load_average=list(os.getloadavg()),
            bare_loop_mass_steps_per_s=bare,
            make_verify_wall_s=verify_s,
        ),
    )
    med = {c: nb[c]["median"] for c in crit}
    rep.target(
        "compiled engine, brittle",
        "simulation",
        med["brittle"],
        TARGETS["numba_brittle_mass_steps_per_s"],
        sense=">=",
        unit="mass-steps/s",
    )
    for c in ("incubation", "tuler_butcher"):
        rep.target(
            f"compiled engine, {c}",
            "simulation",
            med[c],
            TARGETS["numba_it_tb_mass_steps_per_s"],
            sense=">=",
            unit="mass-steps/s",
        )
    for c in ("brittle", "incubation", "tuler_butcher"):
        rep.target(
            f"compiled over NumPy engine, {c}",
            "simulation",
            speedup[c]["median"],
            TARGETS["numba_over_numpy"],
            sense=">=",
            unit="1",
            basis="median of per-call wall ratios",
        )
    if verify_s is not None:
        rep.target(
            "make verify (full configuration), wall",
            "simulation",
            float(verify_s),
            TARGETS["verify_wall_s"],
            unit="s",
            basis="numerics_wall_time_s of outputs/simulation.nc (its own run)",
        )


def bench_ask(rep: Report, cfg: dict, runs: int) -> None:
    """Questions to the atlas: a query from the cubes (cube file opened anew each
    run), an exact query (caches cleared), a fit to 10 points (R table + curve for the plot),
    and the start-up of ``python -c 'import atlas'`` / a whole ``atlas query`` process."""
    import importlib
    import tempfile

    import atlas
    from atlas.analysis.fit import fit
    from atlas.cli import commands as cli

    q = importlib.import_module("atlas.query")  # the module (atlas.query is the function)

    with tempfile.TemporaryDirectory(prefix="bench-ask-") as tmp:
        quick = Path(__file__).resolve().parents[1] / "atlas" / "configs" / "quick.toml"
        cli.main(["run", "--config", str(quick), "--output-dir", tmp, "--serial"])
        v = np.linspace(0.3, 0.8, 10)
        F = 0.7 * np.asarray(atlas.force_ratio(v)) / np.asarray(atlas.psi(v, 2.0))

        def cube():
            q._CACHE.clear()
            return q.query(0.33, cube_dir=tmp, tau=1.3)

        def exact():
            _clear_caches()
            return q.query(0.33, exact=True, tau=1.3)

        def fit10():
            _clear_caches()
            return fit(v, F, 0.01 * F, criterion="incubation")

        r = interleave({"query_cube": cube, "query_exact": exact, "fit_10": fit10}, runs)
        exe = str(Path(sys.executable).parent / "atlas")
        start = interleave(
            {
                "import_atlas": lambda: subprocess.run(
                    [sys.executable, "-c", "import atlas"], check=True
                ),
                "atlas_query_process": lambda: subprocess.run(
                    [exe, "query", "--v", "0.33", "--tau", "1.3", "--cube-dir", tmp, "--json"],
                    check=True,
                    capture_output=True,
                ),
            },
            runs,
        )
    rep.figure(
        "ask",
        description="atlas.query from the quick cubes (netCDF file reopened per "
        "run), atlas.query --exact (solver caches cleared), atlas.fit to 10 IT points "
        "with the plot curve (caches cleared); start-up as separate processes",
        **{k: timing(x) for k, x in {**r, **start}.items()},
    )
    for key, name in (
        ("query_cube", "query from the cubes"),
        ("query_exact", "query --exact"),
        ("fit_10", "fit to 10 points"),
    ):
        rep.target(
            name,
            "ask",
            float(np.median(r[key]["wall"])),
            TARGETS[f"{key}_s"],
            measured_cpu=float(np.median(r[key]["cpu"])),
        )


# ------------------------------------------------------------------------------------------
# report writing
# ------------------------------------------------------------------------------------------
def _fmt(x: float, unit: str = "s") -> str:
    if unit == "bytes":
        return f"{x / 1024**2:.0f} MiB"
    if unit == "s":
        return f"{x * 1e3:.1f} ms" if x < 1 else f"{x:.2f} s"
    return f"{x:.3g}"


def _med(st: dict, unit: str = "s") -> str:
    return f"{_fmt(st['median'], unit)} [{_fmt(st['q1'], unit)}, {_fmt(st['q3'], unit)}]"


def summary_rows(data: dict) -> list[tuple[str, str, str]]:
    """(quantity, measured, target) rows of the headline table."""
    rows = []
    f = data["figures"]
    if "profile_one" in f:
        for v, d in f["profile_one"]["atlas"].items():
            rows.append(
                (
                    f"one profile, v = {v} (wall / CPU)",
                    f"{_fmt(d['wall_s']['median'])} / {_fmt(d['cpu_s']['median'])}",
                    "<= 30 ms",
                )
            )
        s, q = f["profile_one"]["simulation"], f["profile_one"]["quadrature"]
        rows.append(
            (
                f"prescribed-tip simulation, v = {s['v']:g} (accuracy "
                f"{s['max_abs_error_vs_atlas']:.1e})",
                _fmt(s["wall_s"]["median"]),
                "",
            )
        )
        rows.append(
            (
                f"contour quadrature, {len(q['eta'])} pt(s) / scaled to grid",
                f"{_fmt(q['wall_s']['median'])} / {_fmt(q['scaled_to_grid_s'])}",
                "",
            )
        )
    for k, r in data["ratios"].items():
        rows.append((f"ratio {k}", f"{r['value']:.3g}", ""))
    if "velocity_grid" in f:
        g = f["velocity_grid"]
        if "full_grid" in g:
            rows.append(
                ("961-speed grid, 2 workers", _fmt(g["full_grid"]["wall_s"]["median"]), "<= 40 s")
            )
        if "estimate_from_subsample_s" in g:
            rows.append(
                (
                    "961-speed grid, 2 workers (from subsample)",
                    _fmt(g["estimate_from_subsample_s"]["value"]),
                    "<= 40 s",
                )
            )
        if "criteria" in g:
            rows.append(
                (
                    "Psi + Lambda / profile stage (wall / CPU)",
                    f"{g['criteria']['fraction_wall']['median']:.1%} / "
                    f"{g['criteria']['fraction_cpu']['median']:.1%}",
                    "<= 20%",
                )
            )
    if "make_atlas" in f:
        m = f["make_atlas"]
        rows.append(
            (
                f"make atlas ({m['configuration']}) wall",
                _fmt(m["wall_s"]["median"]),
                "<= 60 s" if m["configuration"] == "default" else "",
            )
        )
        for st, t in m.get("stage_wall_s", {}).items():
            rows.append((f"make atlas ({m['configuration']}): {st}", _fmt(t["median"]), ""))
        rows.append(
            (
                f"make atlas ({m['configuration']}) peak RSS",
                _fmt(m["peak_rss_bytes"]["max"], "bytes"),
                "<= 2 GB" if m["configuration"] == "default" else "",
            )
        )
    if "scaling" in f:
        s = f["scaling"]
        rows.append(
            ("exponent: cost vs number of speeds", f"{s['speeds']['exponent_wall']:.2f}", "")
        )
        rows.append(
            (
                "exponent: cost vs eta points (solve+eval / eval)",
                f"{s['eta_points']['exponent_solve_and_eval_wall']:.2f} / "
                f"{s['eta_points']['exponent_eval_wall']:.2f}",
                "",
            )
        )
    if "simulation" in f:
        for c, st in f["simulation"]["mass_steps_per_s"].items():
            rows.append((f"simulation {c}, mass-steps/s", f"{st['median']:.3g}", ""))
        for c, st in f["simulation"].get("numba", {}).get("mass_steps_per_s", {}).items():
            rows.append((f"simulation {c}, compiled, mass-steps/s", f"{st['median']:.3g}", ""))
    if "links" in f:
        for name, c in f["links"]["criteria"].items():
            rows.append(
                (
                    f"link_strength_needed: {name} stage with / without (CPU); per speed",
                    f"{c['ratio_cpu']['median']:.3g}; {_fmt(c['link_cpu_per_speed_s']['median'])}",
                    "",
                )
            )
    if "dask" in f:
        d = f["dask"]
        rows.append(
            (
                "dask job, 1 worker / 2 workers",
                f"{_fmt(d['one_worker']['wall_s']['median'])} / "
                f"{_fmt(d['two_workers']['wall_s']['median'])}",
                "",
            )
        )
    return rows


def to_markdown(data: dict) -> str:
    m = data["machine"]
    lines = [
        "# Benchmark report (`make bench`)",
        "",
        f"Created {data['created']}, mode `{data['mode']}`, {data['runs']} runs per figure "
        f"(median [quartiles]); took {data['duration_s']:.0f} s.",
        "",
        f"Machine: {m['cpu_model']}, {m['logical_cpus']} logical CPUs, Python {m['python']}, "
        f"NumPy {m['numpy']}, SciPy {m['scipy']}, dask {m['dask']}, "
        f"OMP_NUM_THREADS={m['omp_num_threads']}.",
        f"Load average (1, 5, 15 min) at start {data['loadavg_start']}, at end "
        f"{data['loadavg_end']}: the machine is shared, so wall times include other users' "
        "load; CPU times (process_time) are given where they are the fairer measure.",
        "",
        f"Units: {data['units']}.",
        "",
        "## Headline figures",
        "",
        "| quantity | measured | target |",
        "|---|---|---|",
        *[f"| {a} | {b} | {c} |" for a, b, c in summary_rows(data)],
        "",
        "## Targets",
        "",
        "| target | measured | limit | met (wall) | met (CPU) |",
        "|---|---|---|---|---|",
    ]
    for t in data["targets"]:
        cpu = (
            ""
            if "met_cpu" not in t
            else (
                f"{'yes' if t['met_cpu'] else '**MISSED**'} ({_fmt(t['measured_cpu'], t['unit'])})"
            )
        )
        lines.append(
            f"| {t['name']} | {_fmt(t['measured'], t['unit'])} ({t['basis']}) | "
            f"{t['sense']} {_fmt(t['target'], t['unit'])} | "
            f"{'yes' if t['met'] else '**MISSED**'} | {cpu} |"
        )
    missed = [t["name"] for t in data["targets"] if not t["met"]]
    lines += ["", "Missed: " + ("; ".join(missed) if missed else "none") + ".", ""]
    lines += [
        "## Ratios (side by side, same process)",
        "",
        "| ratio | value | what |",
        "|---|---|---|",
    ]
    lines += [f"| {k} | {r['value']:.3g} | {r['description']} |" for k, r in data["ratios"].items()]
    lines += ["", "## Figures", ""]
    for name, fig in data["figures"].items():
        lines += [f"### {name}", "", fig.get("description", ""), ""]
        lines += ["```json", json.dumps(_strip_values(fig), indent=1), "```", ""]
    if data["notes"]:
        lines += ["## Notes", "", *[f"- {n}" for n in data["notes"]], ""]
    if data["errors"]:
        lines += [
            "## Errors (figure not measured)",
            "",
            *[f"- {k}: {v}" for k, v in data["errors"].items()],
            "",
        ]
    return "\n".join(lines)


def _strip_values(obj):
    """Figure dicts without the raw per-run samples and long strings (kept in the JSON)."""
    if isinstance(obj, dict):
        return {
            k: _strip_values(v)
            for k, v in obj.items()
            if k not in ("values", "description", "what")
        }
    return obj


def run(
    mode: str = "full",
    out: Path | str = "outputs/bench",
    runs: int = 5,
    skip: tuple[str, ...] = (),
    atlas_runs: int | None = None,
    lattice_sweep: bool = False,
) -> dict:
    """Measure every figure not in ``skip``; write report.json and report.md; return the data."""
    if mode not in SETTINGS:
        raise ValueError(f"mode must be one of {list(SETTINGS)}, got {mode!r}")
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    bad = set(skip) - set(FIGURES)
    if bad:
        raise ValueError(f"skip must name figures in {list(FIGURES)}, got {sorted(bad)}")
    cfg = SETTINGS[mode]
    rep = Report(mode, runs)
    if runs < 5:
        rep.note(f"only {runs} runs per figure (the report asks for >= 5)")

    def wanted(*names):
        return any(n not in skip for n in names)

    steps = [
        ("profile_one", wanted("profile_one"), lambda: bench_profile_one(rep, cfg, runs)),
        ("profile_one_low_speed", wanted("profile_one"), lambda: bench_low_speed(rep, cfg, runs)),
        (
            "profile_one_lattice",
            wanted("profile_one"),
            lambda: bench_lattice_profiles(rep, cfg, runs),
        ),
        ("profile_one_strip", wanted("profile_one"), lambda: bench_strip_profile(rep, cfg, runs)),
        ("velocity_grid", wanted("velocity_grid"), lambda: bench_criteria_fraction(rep, cfg, runs)),
        (
            "dask",
            wanted("dask", "velocity_grid"),
            lambda: bench_dask_and_grid(
                rep, cfg, runs, "dask" not in skip, "velocity_grid" not in skip
            ),
        ),
        ("scaling", wanted("scaling"), lambda: bench_scaling(rep, cfg, runs)),
        ("new_criteria", wanted("new_criteria"), lambda: bench_new_criteria(rep, cfg, runs)),
        ("simulation", wanted("simulation"), lambda: bench_sim(rep, cfg, runs)),
        (
            "criterion_stage",
            wanted("criterion_stage"),
            lambda: bench_criterion_stage(rep, cfg, runs),
        ),
        ("links", wanted("links"), lambda: bench_links(rep, cfg, runs)),
        # full mode only: it builds its own quick cubes (~10 s), too dear for the smoke run
        ("ask", wanted("ask") and mode == "full", lambda: bench_ask(rep, cfg, runs)),
        (
            "make_atlas",
            wanted("make_atlas"),
            lambda: bench_make_atlas(rep, cfg, 1 if atlas_runs is None else atlas_runs),
        ),
        # optional long bench (minutes), only with --lattice-sweep
        ("lattice_sweep", lattice_sweep, lambda: bench_lattice_sweep(rep, cfg, runs)),
    ]
    for name in skip:
        rep.note(f"{name}: skipped (--skip)")
    for name, todo, step in steps:
        if not todo:
            continue
        t0 = time.perf_counter()
        try:
            step()
        except Exception as exc:  # a broken figure is reported, the others still run
            rep.data["errors"][name] = f"{type(exc).__name__}: {exc}"
        print(f"bench: {name} done in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    data = rep.finish()
    out = Path(out)
    write_atomic(out / "report.json", json.dumps(data, indent=1) + "\n")
    write_atomic(out / "report.md", to_markdown(data) + "\n")
    return data


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m pipelines.bench", description=__doc__.split("\n")[0]
    )
    p.add_argument("--quick", action="store_true", help="small smoke run (< 60 s)")
    p.add_argument("--out", default="outputs/bench", help="output directory (default %(default)s)")
    p.add_argument("--runs", type=int, default=5, help="runs per figure (default 5)")
    p.add_argument("--atlas-runs", type=int, default=None, help="runs of make atlas (default 1)")
    p.add_argument("--skip", default="", help=f"comma-separated figures to skip, of {FIGURES}")
    p.add_argument(
        "--lattice-sweep",
        action="store_true",
        help="also time the swept atlas over 8 values of gamma (minutes)",
    )
    a = p.parse_args(argv)
    skip = tuple(s for s in a.skip.split(",") if s)
    try:
        data = run(
            "quick" if a.quick else "full",
            a.out,
            a.runs,
            skip,
            a.atlas_runs,
            lattice_sweep=a.lattice_sweep,
        )
    except ValueError as exc:
        p.error(str(exc))
    print(
        f"bench: wrote {Path(a.out) / 'report.json'} and report.md ({data['duration_s']:.0f} s)",
        file=sys.stderr,
    )
    for t in data["targets"]:
        if not t["met"]:
            print(
                f"bench: target missed: {t['name']}: {t['measured']:.4g} {t['unit']} "
                f"(target {t['sense']} {t['target']:.4g})",
                file=sys.stderr,
            )
    for k, v in data["errors"].items():
        print(f"bench: {k} not measured: {v}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmarks of the steady-state solver: one Wiener-Hopf profile at accuracy 1e-6 on the
default eta grid (uncached solve + w(eta)), at several speeds, for other lattices and the
strip, and against its two rivals (the prescribed-tip simulation and the contour quadrature).

Physics units: lattice spacing 1, k = M = 1, v_c = 1.
"""

from __future__ import annotations

import time

import numpy as np

from benchmarks.harness import Bench, benchmark, timing

#: the default eta grid of the atlas (atlas/configs/default.toml): -20..40, step 1/32
ETA_DEFAULT = np.arange(-20.0, 40.0 + 1e-9, 1.0 / 32.0)

#: the speed-to-target table of one profile (CPU s on one core)
PROFILE_TARGETS = {0.3: 2.5e-3, 0.6: 2.5e-3, 0.9: 2.5e-3, 0.1: 6e-3, 0.005: 0.1}


def solve_uncached(v: float, lattice=None):
    """The steady state at v solved anew (the solver's cache cleared first: what one profile
    costs), by the public ``atlas.solver.wiener_hopf.steady_state``."""
    from atlas.solver import wiener_hopf as wh

    cached = getattr(wh, "_steady_state_cached", None)
    if cached is not None:
        cached.cache_clear()
    return wh.steady_state(v) if lattice is None else wh.steady_state(v, lattice=lattice)


def profile(v: float, eta=ETA_DEFAULT, lattice=None):
    """(state, w on eta) of one uncached solve."""
    st = solve_uncached(float(v), lattice)
    return st, st.w(eta)


# ---- probes (run in a child process against either tree) -----------------------------------------
def profile_seconds(speeds: list[float], repeats: int) -> dict:
    """CPU and wall seconds of one profile at each speed: the median of ``repeats`` solves
    after one untimed solve at v = 0.5 (imports, compiled kernels and first calls excluded).

    Each repeat solves a fresh speed v (1 + 1e-9 i), as a sweep does: nothing that depends on
    the speed is reused between repeats (the solver's cache is cleared, and per-speed tables
    such as the bump basis of scale 2v differ), while the FFT grid, which neighbouring speeds
    share, is (as in the atlas's speed sweeps)."""
    profile(0.5)
    out = {}
    for v in speeds:
        cpu, wall = [], []
        for i in range(repeats):
            vi = v * (1.0 + 1e-9 * (i + 1))
            c0, t0 = time.process_time(), time.perf_counter()
            profile(vi)
            cpu.append(time.process_time() - c0)
            wall.append(time.perf_counter() - t0)
        out[f"{v:g}"] = {"cpu_s": float(np.median(cpu)), "wall_s": float(np.median(wall))}
    return out


@benchmark("profile_targets", quick=True)
def profile_targets(b: Bench) -> None:
    """One uncached profile at each target speed, before and after, CPU of one core.

    Each side runs in its own child process per round (the median of a few solves of fresh
    speeds next to each target, ``profile_seconds``); the rounds are interleaved with the base
    tree's (ABBA). The targets are absolute CPU times on one core (PROFILE_TARGETS)."""
    speeds = b.pick(list(PROFILE_TARGETS), [0.3])
    rounds = b.pick(3, 1)
    res = b.pair.probe(profile_seconds, rounds, speeds=speeds, repeats=b.pick(7, 2))

    def sample(side, v, clock="cpu_s"):
        return None if res[side] is None else [r[f"{v:g}"][clock] for r in res[side]]

    for v in speeds:
        b.compare(
            f"one profile at v = {v:g} (1e-6, {ETA_DEFAULT.size} eta points)",
            sample("before", v),
            sample("after", v),
            PROFILE_TARGETS[v],
            basis="CPU, one core",
        )
    b.figure(
        description="one uncached Wiener-Hopf solve + w on the default eta grid, per speed; "
        "median of the solves in each child process, one child per side and round",
        rounds=rounds,
        before=res["before"],
        after=res["after"],
    )


# ---- the current code only -----------------------------------------------------------------------
def _prescribed_tip(v: float, n_masses: int, n0: int):
    """The time-domain steady profile (atlas.simulation.prescribed_tip_profile)."""
    from atlas.simulation import prescribed_tip_profile

    return prescribed_tip_profile(v, n_masses, n0)


@benchmark("profile_one", quick=True)
def profile_one(b: Bench) -> None:
    """One profile at several speeds, against the prescribed-tip time-domain simulation and the
    direct contour quadrature (each at the accuracy it reaches, measured against the atlas)."""
    import atlas
    from atlas.steady.quadrature import profile_quad

    eta = ETA_DEFAULT
    speeds = b.pick((0.1, 0.3, 0.6, 0.9), (0.3, 0.6))
    sim = b.pick(dict(v=0.3, n_masses=800, n0=50), dict(v=0.6, n_masses=250, n0=40))
    vs = float(sim["v"])
    qeta = np.asarray(b.pick((-5.0, 2.0, 7.0), (2.0,)), dtype=float)
    profile(0.5, eta)  # warm-up: imports and first-call costs, not measured
    cases = {f"atlas_v{v:g}": (lambda v=v: profile(v, eta)) for v in sorted({*speeds, vs})}
    cases["simulation"] = lambda: _prescribed_tip(vs, sim["n_masses"], sim["n0"])
    cases["quadrature"] = lambda: profile_quad(vs, qeta)
    r = b.interleave(cases)

    per_speed = {}
    for v in sorted({*speeds, vs}):
        rr = r[f"atlas_v{v:g}"]
        per_speed[f"{v:g}"] = {
            **timing(rr),
            "error_estimate": float(rr["result"][0].error_estimate),
        }
    e_sim, w_sim, mass_steps = r["simulation"]["result"]
    sim_err = float(np.max(np.abs(w_sim - atlas.profile(vs, e_sim))))
    q = r["quadrature"]["result"]
    quad_err = float(np.max(np.abs(q.w - atlas.profile(vs, qeta))))
    t_atlas = per_speed[f"{vs:g}"]["wall_s"]["median"]
    t_sim, t_quad = timing(r["simulation"]), timing(r["quadrature"])
    quad_full = t_quad["wall_s"]["median"] * eta.size / qeta.size
    b.figure(
        description="one steady profile w(eta) = u/u0 at accuracy 1e-6 on eta = -20..40 step "
        "1/32 (uncached Wiener-Hopf solve + evaluation), against the time-domain and the "
        f"direct-quadrature routes at v = {vs:g}",
        eta_points=int(eta.size),
        atlas=per_speed,
        simulation={
            **t_sim,
            **sim,
            "dt": 0.01,
            "mass_steps": int(mass_steps),
            "points_compared": int(e_sim.size),
            "max_abs_error_vs_atlas": sim_err,
            "what": "prescribed-tip run (atlas.simulation.prescribed_tip_profile) normalised by "
            "the last opening; its accuracy is its max |w - atlas| on the lattice points",
        },
        quadrature={
            **t_quad,
            "v": vs,
            "eta": [float(x) for x in qeta],
            "error_estimate": float(q.error_estimate),
            "max_abs_error_vs_atlas": quad_err,
            "scaled_to_grid_s": quad_full,
            "what": f"atlas.steady.quadrature.profile_quad on {qeta.size} eta point(s), scaled "
            f"per point to the {eta.size}-point grid (a lower bound: the full grid forces a "
            "contour nearer the real axis)",
        },
    )
    b.ratio(
        "simulation_over_atlas",
        t_sim["wall_s"]["median"],
        t_atlas,
        f"prescribed-tip simulation (accuracy {sim_err:.1e}) / atlas profile at v={vs:g}",
    )
    b.ratio(
        "quadrature_over_atlas",
        quad_full,
        t_atlas,
        f"contour quadrature scaled to {eta.size} points (accuracy {max(quad_err, 1e-16):.1e} "
        f"vs atlas) / atlas profile at v={vs:g}",
    )


@benchmark("profile_low_speed")
def profile_low_speed(b: Bench) -> None:
    """One uncached profile at low speeds: time (interleaved) and the peak of traced
    allocations (tracemalloc slows the run, so a separate call)."""
    import tracemalloc

    speeds = (0.005, 0.0072, 0.01, 0.0145)
    r = b.interleave({f"{v:g}": (lambda v=v: profile(v)) for v in speeds}, runs=b.pick(3, 1))
    out = {}
    for v in speeds:
        tracemalloc.start()
        profile(v)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        rr = r[f"{v:g}"]
        out[f"{v:g}"] = {
            **timing(rr),
            "peak_traced_bytes": int(peak),
            "n_points": int(rr["result"][0].n_points),
        }
        b.target(
            f"peak memory of one profile at v={v:g}",
            peak,
            1024**3,
            unit="bytes",
            basis="tracemalloc peak",
        )
    b.figure(speeds=out)


@benchmark("profile_lattices")
def profile_lattices(b: Bench) -> None:
    """One uncached profile at v = 0.5 c for chain(gamma, beta) and the strip of 5 rows, with
    Slepyan's chain at the same speed as the same-process baseline."""
    from atlas.lattices.chain import chain
    from atlas.lattices.strip import strip

    lats = {
        "chain": chain(0.0, 1.0),
        "chain(gamma=0.25, beta=1)": chain(0.25, 1.0),
        "chain(gamma=0, beta=2)": chain(0.0, 2.0),
        "strip(rows=5)": strip(5),
    }
    r = b.interleave(
        {k: (lambda lat=lat: profile(0.5 * lat.c, lattice=lat)) for k, lat in lats.items()}
    )
    out = {k: timing(r[k]) for k in lats}
    base = out["chain"]["cpu_s"]["median"]
    b.figure(
        description="one uncached profile at v = 0.5 c per lattice (1e-6, default eta grid)",
        lattices=out,
        cpu_ratio_to_chain={k: out[k]["cpu_s"]["median"] / base for k in lats},
    )


#: one double-chain profile (CPU s on one core): the dissimilar double chain's acceptance bound
DOUBLE_CHAIN_TARGET = 0.030


@benchmark("profile_double_chain", quick=True)
def profile_double_chain(b: Bench) -> None:
    """One uncached profile of w on the default eta grid for the double chain (k2, m2, kappa)
    = (0.5, 1, 1) and (2, 3, 0.5) at a subsonic (0.5) and a supersonic (0.93) speed, interleaved,
    with Slepyan's chain at 0.5 as the same-process baseline; target <= 30 ms CPU each."""
    from atlas.lattices.chain import chain
    from atlas.lattices.double_chain import double_chain

    cases = {"chain 0.5": (chain(0.0, 1.0), 0.5)}
    for k2, m2, kappa in ((0.5, 1.0, 1.0), (2.0, 3.0, 0.5)):
        lat = double_chain(k2, m2, kappa)
        for v in (0.5, 0.93):
            cases[f"{lat.label} {v}"] = (lat, v)
    for lat, v in cases.values():  # first calls (imports, caches of the lattice) untimed
        profile(v, lattice=lat)
    r = b.interleave(
        {k: (lambda lat=lat, v=v: profile(v, lattice=lat)) for k, (lat, v) in cases.items()},
        runs=b.pick(b.runs, 2),
    )
    out = {k: timing(r[k]) for k in cases}
    base = out["chain 0.5"]["cpu_s"]["median"]
    b.figure(
        description="one uncached double-chain profile (1e-6, default eta grid), CPU s",
        profiles=out,
        cpu_ratio_to_chain={k: out[k]["cpu_s"]["median"] / base for k in cases},
    )
    for k in cases:
        if k != "chain 0.5":
            b.target(f"double-chain profile {k}", out[k]["cpu_s"]["median"], DOUBLE_CHAIN_TARGET)

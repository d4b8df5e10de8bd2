"""Campaigns of simulations (``make verify``, ``make regimes``): one task per run, run on the
atlas executors (``atlas.core.parallel``: processes by default, a LocalCluster or a scheduler on
request), results assembled into a CF dataset through ``atlas.cubes.schema`` and ``atlas.cubes.io``.

A task is a plain dict (criterion, params, load, force, start, start speed, chain settings) and
``run_task`` is a pure function of it, so the dataset does not depend on the executor or on the
order in which runs finish (the machine-dependent wall time and throughput aside).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field

import numpy as np

from atlas.core.files import atomic_write
from atlas.criteria.registry import get_criterion
from atlas.lattices.registry import lattice_from_mapping
from atlas.simulation.api import kernel_for, simulate_chain
from atlas.simulation.links import steady_past
from atlas.simulation.numba_kernels import compile_all
from atlas.simulation.stability import SIZED_MIN_SPEED, sized_start, waves_return
from atlas.simulation.steady_state import (
    admissible_speeds,
    force_curve,
    steady_initial_state,
    steady_ratio,
)
from atlas.steady.loads import force_ratio

__all__ = [
    "CampaignConfig",
    "campaign_ratios",
    "param_text",
    "resolve_task",
    "roots_near",
    "run_all",
    "run_all_stored",
    "run_jobs",
    "run_task",
]

PARAM_NAMES = ("tau", "D", "p", "d")


def param_text(params: dict) -> str:
    """Parameters as name=value text ("" for brittle), e.g. "tau=5" or "D=0.1,p=3"."""
    return ",".join(f"{k}={params[k]:g}" for k in sorted(params) if k != "span")


@dataclass(frozen=True)
class CampaignConfig:
    """What ``atlas.cubes.io.make_cube`` records of a campaign: its title and its JSON text."""

    title: str
    data: dict = field(default_factory=dict)
    #: the runs' lattice (``atlas.lattices.base.Lattice``): make_cube stores its identity
    #: (``atlas_lattice``) when given
    lattice: object = None

    def to_json(self) -> str:
        return json.dumps(self.data, sort_keys=True, default=float)

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.to_json().encode()).hexdigest()

    def describe(self) -> str:
        return f"{len(self.data.get('tasks', []))} runs"


#: steady start states (``task["start_state"]``; ``steady_state.steady_initial_state``):
#: "historical" (the waves radiated behind the tip stop at the point force's site),
#: "waves" (``left_waves``: they continue through the load to the left end), "faded" (through
#: the load, faded to zero towards the left end as wave packets: the state of a crack that has
#: run for a finite time; the campaigns' choice). Regime atlas chain (N = 800, n0 = 60),
#: brittle point force at v = 0.8475 / 0.875 / 0.9: settled speed +4.3e-3 / +2.0e-2 / +3.2e-2
#: off the atlas (historical), +7.6e-4 / +6.1e-4 / -9.7e-4 (waves: the left end's signal),
#: -3.5e-6 / -3.3e-6 / -1.9e-6 (faded).
START_STATES = ("historical", "waves", "faded")


def start_state(task: dict) -> str:
    """The task's steady start state (``START_STATES``); a task without the key keeps its
    former meaning: "waves" if it sets ``left_waves``, else "historical"."""
    state = task.get("start_state", "waves" if task.get("left_waves", False) else "historical")
    if state not in START_STATES:
        raise ValueError(f"start_state={state!r}: valid {START_STATES}")
    return state


def start_fade(task: dict):
    """The ``fade`` of a "faded" steady start: the point force's site (the wave train behind
    the tip fades out on the masses left of the load: between the load and the tip the chain
    is exactly in its steady state), or n0 // 2 for the other loads; None for the other start
    states. ``task["fade_start"]`` (default 0) keeps the masses below it free of waves (a left
    absorbing layer reflects what reaches it)."""
    if start_state(task) != "faded":
        return None
    sim = task["sim"]
    hi = sim.get("load_site", sim["n0"] // 2) if task["load"] == "remote_point_force" else None
    hi = int(sim["n0"] // 2 if hi is None else hi)
    lo = int(task.get("fade_start", 0))
    if hi < 1:
        return None
    return (min(lo, hi - 1), hi)


def _start_state(task: dict):
    """Wiener-Hopf steady state at the start speed: u0 from F = Phi_load(v) u0 (u_s = 1).
    Returns (u, du/dt, past): the past (``links.steady_past``) gives the criterion states
    (IT window, TB damage, structural-temporal integrals) the steady state's history.
    ``task["start_state"]`` chooses the state left of the load (``START_STATES``),
    ``task["phase"]`` (default 1/2) the phase of the state (``steady_initial_state``),
    ``task["fade_ahead"]`` its ``fade_ahead`` and ``task["kick"]`` a displacement of the first
    intact mass by kick u0 at t = 0 (the stability map's perturbations)."""

    v = float(task["v_start"])
    sim = task["sim"]
    phase = float(task.get("phase", 0.5))
    # the run's own chain(gamma, beta): its force relation, profile and past (None, Slepyan's
    # chain, is every function's default: the historical calls)
    lat = task_lattice(task)
    u0 = task["force"] / float(np.asarray(force_ratio(v, task["load"], lattice=lat)).ravel()[0])
    past = steady_past(v, u0, sim["n0"], lattice=lat, phase=phase)
    state = start_state(task)
    kw = {"lattice": lat, "fade": start_fade(task), "phase": phase}
    if task.get("fade_ahead") is not None:
        kw["fade_ahead"] = tuple(task["fade_ahead"])
    if task["load"] == "remote_point_force":
        site = sim.get("load_site", sim["n0"] // 2)
        kw["left_waves"] = state in ("waves", "faded")  # the exact state around the load
        kw.update(load_site=site, force=task["force"])
    u, vel = steady_initial_state(v, sim["n_masses"], sim["n0"], u0, **kw)
    if task.get("kick"):  # the first intact mass displaced by kick u0 (its past unchanged)
        u[int(sim["n0"])] += float(task["kick"]) * u0
    return u, vel, past


def task_lattice(task: dict):
    """The lattice of a task's run: ``task["lattice"]``, the lattice's mapping
    (``Lattice.to_mapping()``, read by ``atlas.lattices.registry.lattice_from_mapping``), or
    None when the task gives none (Slepyan's chain, every function's default). The lattice's
    parameters are not run settings: gamma or beta in ``task["sim"]`` is refused."""

    stale = sorted({"gamma", "beta"} & set(task.get("sim", {})))
    if stale:
        raise ValueError(
            f"sim: {stale} are the lattice's parameters, not run settings; give the lattice "
            'as task["lattice"] = lattice.to_mapping() (e.g. chain(gamma, beta))'
        )
    mapping = task.get("lattice")
    return None if mapping is None else lattice_from_mapping(mapping)


#: the run settings a sized steady chain keeps from the campaign's own (``resolve_task``)
SIZED_KEEPS = ("pseudo_span", "engine", "early_stop")


def resolve_task(task: dict) -> dict:
    """The task as it runs. A steady start may ask for a chain of its own
    (``task["steady_chain_failures"]`` = K): where the chain's ends would send the radiated
    waves back to the tip (``stability.waves_return``) and not below
    ``stability.SIZED_MIN_SPEED``, its ``sim`` becomes the sized chain that keeps them away
    for K failures (``stability.sized_start``, memory the criterion's tau), with the
    campaign's ``SIZED_KEEPS`` settings; elsewhere it keeps the campaign's chain. The request
    itself is dropped, so the resolved task (and its stored key, ``task_key``) is the one the
    parent process used to build. Resolved here, in the worker that runs the task: the sizing
    needs the steady state's radiated waves at the start speed, which the start state
    (``_start_state``) solves again in the same process (cached)."""
    if "steady_chain_failures" not in task:
        return task
    out = {k: val for k, val in task.items() if k != "steady_chain_failures"}
    v = float(out["v_start"])
    if out["start"] != "steady" or v < SIZED_MIN_SPEED or not waves_return(v):
        return out
    sim = out["sim"]
    sized = sized_start(
        v,
        n_failures=int(task["steady_chain_failures"]),
        memory=out["params"].get("tau", 0.0),
        dt=sim["dt"],
    )
    sized["sim"] = {**sized["sim"], **{k: sim[k] for k in SIZED_KEEPS if k in sim}}
    out.update(sized)
    return out


def run_task(task: dict) -> dict:
    """Run one simulation task; returns the failure history and the run's bookkeeping (and,
    when ``task["keep_final_state"]``, the displacements, velocities and bond states at the
    end: ``u``, ``v``, ``intact``)."""

    task = resolve_task(task)
    params = dict(task["params"])
    crit = get_criterion(task["criterion"])
    sim = dict(task["sim"])
    # the kernel options the campaign sets (the pseudo-instantaneous scheme's Psi table and
    # span), passed to the criteria that take them
    options = {"psi": task.get("psi_table"), "pseudo_span": sim.pop("pseudo_span", 1)}
    options = {k: v for k, v in options.items() if k in crit.kernel_options}
    kernel = kernel_for(crit, **{k: params.get(k) for k in PARAM_NAMES}, **options)
    # the run's lattice (None: Slepyan's chain); the simulator reads its time-domain model
    sim["lattice"] = task_lattice(task)
    # the compiled engine wherever the kernel has one (bit-identical failures to the NumPy
    # reference, tests/simulation/test_simulation_engines.py); before this the campaigns ran on
    # NumPy
    sim.setdefault("engine", "auto")
    if task["load"] == "far_field_tension":
        sim["tension_end"] = "free" if task["start"] == "steady" else "matched"
    past = None
    if task["start"] == "steady":
        lat = task_lattice(task)
        c = 1.0 if lat is None else lat.c
        if not (np.isfinite(task["v_start"]) and 0 < task["v_start"] < c):
            raise ValueError(f"start='steady' needs a start speed in (0, c = {c:g}): {task}")
        u, vel, past = _start_state(task)
        sim.update(initial_displacement=u, initial_velocity=vel)
        if not task.get("steady_past", True):
            past = None  # the former steady start: the kernels' constant past
    r = simulate_chain(task["force"], load=task["load"], kernel=kernel, past=past, **sim)
    # the chain at t_end, for a task that asks (atlas simulate --output; the campaigns keep
    # only the failure histories)
    final = {"u": r.u, "v": r.v, "intact": r.intact} if task.get("keep_final_state") else {}
    return {
        **final,
        "fail_index": r.fail_index,
        "fail_time": r.fail_time,
        "opening": r.opening,
        "ahead": r.ahead,
        "t_end": r.t_end,
        "wall_time": r.wall_time,
        "mass_steps": r.mass_steps,
        "max_u_beyond_window": r.settings["max_u_beyond_window"],
        "dt": r.settings["dt"],
        "stop_reason": r.settings["stop_reason"],
        "active_mass_steps": r.settings["active_mass_steps"],
        "cpu_s": r.settings["cpu_s"],
    }


def _run_chunk(tasks: list) -> list:
    return [run_task(t) for t in tasks]


def run_all(
    tasks: list, *, desc: str, executor: dict | None = None, chunk: int = 1, ex=None, order=None
) -> list:
    """``[run_task(t) for t in tasks]`` on the atlas executor (``executor`` = the keyword
    arguments of ``atlas.core.parallel.executor``; default 2 processes; or an open executor
    ``ex``), in task order. ``order``: the submission order (a permutation of the task
    indices, e.g. longest first; it must not depend on timing); the results come back in task
    order whatever it is. The compiled engine is loaded (or compiled) once here first so the
    workers find it cached."""
    import contextlib

    # lazy: keeps dask, tqdm off this module's import
    from atlas.core.parallel import executor as make_executor

    compile_all()
    order = list(range(len(tasks))) if order is None else [int(j) for j in order]
    if sorted(order) != list(range(len(tasks))):
        raise ValueError("order must be a permutation of the task indices")
    queued = [tasks[j] for j in order]
    groups = [queued[i : i + chunk] for i in range(0, len(queued), chunk)]
    if ex is None:
        opts = {"processes": 2} if executor is None else dict(executor)
        ctx = make_executor(**opts)
    else:
        ctx = contextlib.nullcontext(ex)
    with ctx as e:
        parts = e.map(_run_chunk, [(g,) for g in groups], sizes=[len(g) for g in groups], desc=desc)
    flat = []
    for p in parts:
        flat.extend(p)
    out = [None] * len(tasks)
    for j, r in zip(order, flat, strict=True):
        out[j] = r
    return out


def pad(rows, width: int, fill=math.nan, dtype=float) -> np.ndarray:
    """Ragged rows as a (n, width) array padded with ``fill``."""
    arr = np.full((len(rows), max(width, 1)), fill, dtype=dtype)
    for i, r in enumerate(rows):
        arr[i, : len(r)] = r
    return arr


def task_key(task: dict) -> str:
    """A stable name for a task's stored result (hash of everything that defines the run)."""
    keep = {k: task[k] for k in ("criterion", "params", "load", "force", "start", "v_start", "sim")}
    if task.get("lattice") is not None:  # only when set: the stored keys of before stay
        keep["lattice"] = task["lattice"]
    if task["start"] == "steady":
        # steady starts carry their past since the kernel protocol has one: a stored run of
        # the former constant-past start must not be resumed as one of them
        keep["steady_past"] = bool(task.get("steady_past", True))
        state = start_state(task)  # only when set: the stored keys of before stay
        if state == "waves":
            keep["left_waves"] = True
        elif state == "faded":
            keep["start_state"] = "faded"
        for extra in ("phase", "fade_start", "fade_ahead", "kick"):  # the stability map's
            if task.get(extra) is not None:
                keep[extra] = task[extra]
    text = json.dumps(keep, sort_keys=True, default=float)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def run_task_stored(task: dict, store: str | None) -> dict:
    """``run_task``, its result kept in ``store`` (one .npz per run, written to a temporary
    file and renamed) and read back from there when it is already present (``--resume``)."""
    from pathlib import Path

    task = resolve_task(task)
    if store is None:
        return run_task(task)
    path = Path(store) / f"{task_key(task)}.npz"
    if path.is_file():
        with np.load(path) as z:
            return {k: (z[k] if z[k].ndim else z[k].item()) for k in z.files}
    result = run_task(task)
    import io as _io

    buffer = _io.BytesIO()
    np.savez(buffer, **{k: np.asarray(v) for k, v in result.items()})
    atomic_write(path, buffer.getvalue())  # the one atomic writer: no partial run file
    return result


def _run_stored_chunk(tasks: list, store) -> list:
    return [run_task_stored(t, store) for t in tasks]


def run_all_stored(
    tasks: list,
    store,
    *,
    desc: str,
    executor: dict | None = None,
    ex=None,
    order=None,
    batch: int = 1,
) -> list:
    """``run_all`` with per-run storage in ``store`` (see ``run_task_stored``); ``ex``: an
    open executor to run on (several calls then share one pool of workers). ``order``: the
    submission order (a permutation of the task indices, e.g. longest first; it must not
    depend on timing), ``batch``: runs per dispatch (consecutive in that order); the results
    come back in task order whatever they are, and each run is a pure function of its task,
    so neither changes a result."""
    import contextlib

    # lazy: keeps dask, tqdm off this module's import
    from atlas.core.parallel import executor as make_executor

    if batch < 1:
        raise ValueError(f"batch must be >= 1, got {batch}")
    order = list(range(len(tasks))) if order is None else [int(j) for j in order]
    if sorted(order) != list(range(len(tasks))):
        raise ValueError("order must be a permutation of the task indices")
    compile_all()
    groups = [order[i : i + batch] for i in range(0, len(order), batch)]
    if ex is None:
        opts = {"processes": 2} if executor is None else dict(executor)
        ctx = make_executor(**opts)
    else:
        ctx = contextlib.nullcontext(ex)
    with ctx as e:
        parts = e.map(
            _run_stored_chunk,
            [([tasks[j] for j in g], store) for g in groups],
            sizes=[len(g) for g in groups],
            desc=desc,
        )
    out = [None] * len(tasks)
    for g, part in zip(groups, parts, strict=True):
        for j, r in zip(g, part, strict=True):
            out[j] = r
    return out


def ratio_chunk(parameters, speeds, lattice=None) -> list:
    """(u_s/u0, admissible) of each (criterion, params) of ``parameters`` on a chunk of speeds
    (``steady_state.steady_ratio``; a worker job of ``campaign_ratios``)."""
    v = np.asarray(speeds, dtype=float)
    return [steady_ratio(c, dict(p), v, lattice=lattice) for c, p in parameters]


def campaign_ratios(parameters, speeds, ex=None, *, lattice=None, chunk=None) -> list:
    """[(u_s/u0, admissible) on ``speeds``] per (criterion, params) of ``parameters``: the
    atlas curves of a campaign, as jobs of ``chunk`` speeds (default ``CURVE_CHUNK``) on the
    executor ``ex`` (None: here). Every speed is its own solve and evaluation
    (``steady_ratio``), so the chunking and the executor change no float (the workers' BLAS
    pools are pinned to one thread, as ``make`` pins this process's)."""
    v = np.asarray(speeds, dtype=float)
    size = CURVE_CHUNK if chunk is None else int(chunk)
    chunks = [v[i : i + size] for i in range(0, v.size, size)]
    pars = [(c, dict(p)) for c, p in parameters]
    parts = _jobs([(ratio_chunk, (pars, list(c), lattice)) for c in chunks], ex, "atlas curves")
    out = []
    for k in range(len(pars)):
        ratio = np.concatenate([np.asarray(p[k][0], dtype=float) for p in parts])
        adm = np.concatenate([np.asarray(p[k][1], dtype=bool) for p in parts])
        out.append((ratio, adm))
    return out


# ---- the verify campaign's tasks: the runs of a configuration and the atlas curves they need --
def steady_name(criterion) -> str:
    """The criterion whose atlas curve a run is compared with (a time-domain variant of a
    rule, e.g. the pseudo-instantaneous IT scheme, shares its criterion's curve)."""
    return get_criterion(criterion).steady_criterion.name


def _curve_key(case):
    return (steady_name(case["criterion"]), param_text(case["params"]), case["load"])


def config_lattice(config):
    """The lattice of a configuration's runs (``config["lattice"]``, a lattice mapping, as in a
    task), or None for Slepyan's chain."""
    return task_lattice({"sim": config.get("sim", {}), "lattice": config.get("lattice")})


def _curve_chunk(keys, params, speeds, lattice=None):
    """Force curves of every key on a chunk of speeds (a worker job of ``build_tasks``)."""
    out = []
    for key, par in zip(keys, params, strict=True):
        F, adm = force_curve(key[0], par, key[2], np.asarray(speeds, dtype=float), lattice=lattice)
        out.append((F, adm))
    return out


def _force_at(key, params, v, lattice=None):
    """The atlas force at one target speed (a worker job of ``build_tasks``)."""
    return float(force_curve(key[0], params, key[2], float(v), lattice=lattice)[0][0])


def _roots_job(key, params, F, cv, curve_force, lattice=None):
    """Every steady speed of the atlas at force F with its admissibility (a worker job)."""
    return admissible_speeds(F, key[0], params, key[2], cv, curve_force, lattice=lattice)


def run_jobs(jobs, ex=None, *, desc: str) -> list:
    """[func(*args) for func, args in jobs] on the executor ``ex`` (in order), or here; each
    func a module-level function of the package (a worker imports it)."""
    if ex is None or not jobs:
        return [func(*args) for func, args in jobs]
    return ex.map(_dispatch, list(jobs), sizes=[1] * len(jobs), desc=desc)


def _jobs(jobs, ex, desc):
    return run_jobs(jobs, ex, desc=desc)


def roots_near(
    criterion, params, load, force, speed, tol, n=21, lattice=None
) -> list[tuple[float, bool]]:
    """Steady speeds at ``force`` within ``tol`` (relative) of ``speed`` on the exact atlas
    curve, with their admissibility, highest first: n exact points on [speed (1 - tol),
    min(speed (1 + tol), 0.999)] bracket them, brentq refines them
    (``steady_state.admissible_speeds``). A worker job of the regime campaign's rows."""
    grid = np.linspace(speed * (1 - tol), min(speed * (1 + tol), 0.999), n)
    F = force_curve(criterion, params, load, grid, lattice=lattice)[0]
    return admissible_speeds(force, criterion, params, load, grid, F, lattice=lattice)


CURVE_CHUNK = 8  # speeds per curve job: the chunking is fixed, so is every float of the curves


def build_verify_tasks(config, ex=None) -> tuple[list, dict]:
    """Runs of the configuration (in order) and the atlas curves they need.

    The atlas side (force curves, the atlas forces at target speeds, every steady speed at each
    run's force, refined by brentq on the exact curve) runs as jobs on the executor ``ex``
    (None: here); each job is a pure function of its arguments, so the tasks are the same on
    any executor. Runs at the same force of the same curve (rest and steady starts, the two IT
    schemes) share one root job. The lattice is the runs' own (``config_lattice``).
    """
    lat = config_lattice(config)
    cv = np.asarray(config["curve_v"], dtype=float)
    if lat is not None:
        lat.check_speeds(cv, "curve_v")  # 0.02 c <= v < c, a clear error naming curve_v
    keys, kparams = [], []
    for case in config["cases"]:
        key = _curve_key(case)
        if key not in keys:
            keys.append(key)
            kparams.append(dict(case["params"]))
    chunks = [cv[i : i + CURVE_CHUNK] for i in range(0, cv.size, CURVE_CHUNK)]
    targets = []  # (key, params, v) of the cases given by speed
    for case in config["cases"]:
        for v in case.get("speeds", []):
            targets.append((_curve_key(case), dict(case["params"]), float(v)))
    jobs = [(_curve_chunk, (keys, kparams, list(c), lat)) for c in chunks]
    jobs += [(_force_at, (*t, lat)) for t in targets]
    done = _jobs(jobs, ex, "atlas curves")
    parts, tforces = done[: len(chunks)], done[len(chunks) :]
    curves = {}
    for k, key in enumerate(keys):
        F = np.concatenate([np.asarray(p[k][0], dtype=float) for p in parts])
        adm = np.concatenate([np.asarray(p[k][1], dtype=bool) for p in parts])
        curves[key] = (F, adm, kparams[k])
    force_of = {(t[0], t[2]): f for t, f in zip(targets, tforces, strict=True)}
    runs = []  # (case, force, target)
    for case in config["cases"]:
        key = _curve_key(case)
        if "speeds" in case:
            for v in case["speeds"]:
                runs.append((case, force_of[(key, float(v))], float(v)))
        else:
            for F in case["forces"]:
                runs.append((case, float(F), None))
    root_keys = []
    for case, F, _ in runs:
        rk = (_curve_key(case), F)
        if rk not in root_keys:
            root_keys.append(rk)
    root_list = _jobs(
        [
            (_roots_job, (rk[0], curves[rk[0]][2], rk[1], cv, curves[rk[0]][0], lat))
            for rk in root_keys
        ],
        ex,
        "atlas roots",
    )
    roots_of = dict(zip(root_keys, root_list, strict=True))
    tasks = []
    for case, F, vt in runs:
        c, params, load = case["criterion"], dict(case["params"]), case["load"]
        start = case.get("start", "rest")
        roots = roots_of[(_curve_key(case), F)]
        if vt is None:
            adm_roots = [r for r, ok in roots if ok]
            vt = adm_roots[0] if adm_roots else float("nan")
        task = {
            "criterion": c,
            "params": params,
            "load": load,
            "force": F,
            "start": start,
            "v_start": float(vt),
            "roots": roots,
            "sim": dict(config["sim"]),
            **({"lattice": dict(config["lattice"])} if config.get("lattice") else {}),
            # the pseudo-instantaneous scheme tabulates the atlas's Psi itself
            "psi_table": None,
        }
        if case.get("left_waves"):  # steady point-force starts with the exact left state
            task["left_waves"] = True
        tasks.append(task)
    return tasks, curves


def _dispatch(func, args):
    return func(*args)

"""``atlas simulate``: one time-domain run of a lattice from the command line.

    atlas simulate --criterion incubation --tau 1 --force 3 [--load remote_point_force]
    atlas simulate --criterion tuler_butcher --D 0.1 --speed 0.5 --start steady
    atlas simulate ... [--lattice "chain(gamma=0.1, beta=2)" | --lattice "strip(rows=3)" |
                   --config FILE|NAME] [--n-masses N --t-end T --dt DT ...]
                   [--json] [--output run.nc]

The lattice is any lattice of the registry, written as its label (``name(parameter=value,
...)``, a bare name for its defaults) or taken from the ``[lattice]`` table of a configuration
(``--config``); the simulator runs its time-domain model (default: Slepyan's chain).

A thin command over the simulator's public entry points: the run is
``atlas.simulation.campaign.run_task`` (the task the verify and regime campaigns run: the
criterion's kernel, a start from rest or from the Wiener-Hopf steady state with its past), its
observables ``atlas.simulation.observables.crack_observables``; ``--speed`` asks for the atlas
force of the steady state at that speed (``atlas.simulation.steady_state.force_curve``) and, with
``--start steady``, starts there. It prints the observables (``--json``: one JSON object) and
with ``--output`` writes the run (stage "run" of ``atlas.cubes.schema``: failure history, final
state, observables) through ``atlas.cubes.io.write_cube``, atomically (``.zarr``: a Zarr store).

Bad input (an unknown criterion or parameter, a value out of range, a speed at or above the
lattice's supported speeds, ``--start steady`` without ``--speed``, an unknown lattice or
parameter) is one line ``atlas: error: ...``, exit 2,
and nothing is written. Units: k = M = spacing = v_c = 1; forces F/(k u_s) (incident_wave: the
strain amplitude a/u_s); tau, D and times in spacing/v_c; d in lattice spacings.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from atlas.pipeline import runner

__all__ = ["add_simulate_parser", "run_simulate"]

#: the simulator's chain, integrator and stopping options the command exposes (the fields of
#: ``atlas.simulation.settings.SimulationSettings``), with their defaults here: a chain of
#: 2000 masses, long enough to measure a steady speed
CHAIN_OPTIONS = {
    "n_masses": (int, 2000, "masses in the chain"),
    "n0": (int, 200, "first intact bond at t = 0 (the initial crack length)"),
    "dt": (float, 0.01, "time step (spacing/v_c), in (0, 0.1]"),
    "t_end": (float, None, "end of the run (spacing/v_c); none: 4 n_masses"),
    "max_failures": (int, None, "stop after this many failures; none: no limit"),
}
CRITERION_PARAMETERS = ("tau", "D", "p", "d")


def add_simulate_parser(sub, formatter_class=argparse.HelpFormatter) -> argparse.ArgumentParser:
    """The ``atlas simulate`` subcommand."""
    s = sub.add_parser(
        "simulate",
        formatter_class=formatter_class,
        help="run one time-domain simulation of the chain and print its observables",
        description="One run of the chain (atlas.simulation): a crack driven by a load at a "
        "force (or at the atlas force of a target speed), from rest or from the steady state; "
        "prints the measured speed, regime and failure count, --json for one JSON object, "
        "--output to write the run (NetCDF, or a Zarr store for a .zarr path).",
    )
    s.add_argument(
        "--criterion",
        default="brittle",
        help="a criterion with a simulator kernel: brittle, incubation, incubation_reintegrate, "
        "incubation_pseudo, tuler_butcher, generalised_tuler_butcher, structural_temporal, or a "
        "registered plug-in whose kernel() returns one",
    )
    s.add_argument("--tau", type=float, default=None, help="incubation time tau (spacing/v_c)")
    s.add_argument("--D", type=float, default=None, help="Tuler-Butcher damage D (spacing/v_c)")
    s.add_argument("--p", type=float, default=None, help="generalised Tuler-Butcher exponent p")
    s.add_argument("--d", type=float, default=None, help="structural length d (lattice spacings)")
    s.add_argument(
        "--load",
        default="remote_point_force",
        help="remote_point_force, far_field_tension or incident_wave",
    )
    drive = s.add_mutually_exclusive_group(required=True)
    drive.add_argument(
        "--force",
        type=float,
        default=None,
        help="F/(k u_s) (incident_wave: the strain amplitude a/u_s)",
    )
    drive.add_argument(
        "--speed",
        type=float,
        default=None,
        help="target speed v (units of v_c, below the lattice's c): the force is the atlas "
        "force of the steady state there",
    )
    s.add_argument(
        "--start",
        choices=("rest", "steady"),
        default="rest",
        help="start from rest, or from the Wiener-Hopf steady state at --speed (with its past)",
    )
    where = s.add_mutually_exclusive_group()
    where.add_argument(
        "--lattice",
        default=None,
        metavar="SPEC",
        help='the lattice, as its label: "chain(gamma=0.1, beta=2)", "strip(rows=3)", a bare '
        "name for its defaults, or a plug-in 'file.py:Class(...)' (default: Slepyan's chain)",
    )
    where.add_argument(
        "--config",
        default=None,
        metavar="FILE|NAME",
        help="take the lattice from this configuration's [lattice] table (a TOML file or an "
        "embedded configuration)",
    )
    for name, (kind, default, text) in CHAIN_OPTIONS.items():
        s.add_argument(f"--{name.replace('_', '-')}", type=kind, default=default, help=text)
    s.add_argument(
        "--engine",
        choices=("auto", "numpy", "numba"),
        default="auto",
        help="the compiled engine where the kernel has one (auto), or the NumPy reference",
    )
    s.add_argument("--json", action="store_true", help="print the observables as one JSON object")
    s.add_argument(
        "--output",
        type=Path,
        default=None,
        metavar="FILE",
        help="write the run: failure history, final state, observables (FILE.nc, or FILE.zarr)",
    )
    return s


def parse_lattice_spec(spec: str) -> dict:
    """The lattice mapping of ``name`` or ``name(parameter=value, ...)`` (a lattice's label):
    ValueError naming --lattice for anything else."""
    import ast

    text = spec.strip()
    name, _, rest = text.partition("(")
    name = name.strip()
    mapping: dict = {"name": name}
    if rest:
        if not rest.endswith(")"):
            raise ValueError(f"--lattice {spec!r}: expected name(parameter=value, ...)")
        for item in filter(None, (x.strip() for x in rest[:-1].split(","))):
            key, eq, val = item.partition("=")
            try:
                value = ast.literal_eval(val.strip()) if eq else None
            except (ValueError, SyntaxError):
                value = None
            if (
                not key.strip().isidentifier()
                or isinstance(value, bool)
                or not isinstance(value, (int, float))
            ):
                raise ValueError(
                    f"--lattice {spec!r}: {item!r} is not parameter=number "
                    "(e.g. chain(gamma=0.1, beta=2))"
                )
            mapping[key.strip()] = value
    return mapping


def _lattice(args):
    """The run's lattice: --lattice, the [lattice] table of --config, or Slepyan's chain."""
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.lattices.chain import CHAIN

    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.lattices.registry import lattice_from_mapping

    if getattr(args, "config", None) is not None:
        return runner.load(args.config).lattice
    if getattr(args, "lattice", None) is None:
        return CHAIN
    try:
        return lattice_from_mapping(parse_lattice_spec(args.lattice))
    except ValueError as exc:
        text = f"--lattice: {exc}".replace("--lattice: --lattice", "--lattice")
        raise ValueError(text.replace("--lattice: lattice: ", "--lattice: ")) from None


def _params(args, crit_name: str) -> dict[str, float]:
    """The criterion parameters given on the command line, checked against the criterion's
    own declaration (the simulated IT schemes take incubation's)."""
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.criteria.registry import get_criterion

    given = {k: getattr(args, k) for k in CRITERION_PARAMETERS if getattr(args, k) is not None}
    try:
        crit = get_criterion(crit_name).steady_criterion
    except ValueError:
        return given  # not a registered criterion: kernel_for says what is valid
    grid = crit.validate_grid({k: [x] for k, x in given.items()}) if crit.parameters else {}
    if not crit.parameters and given:
        raise ValueError(
            f"criterion {crit_name!r} takes no parameters; got {sorted('--' + k for k in given)}"
        )
    return {k: float(x[0]) for k, x in grid.items()}


def _checked_speed(v, lattice) -> float:
    """The target speed: one the lattice has a steady state at (``Lattice.check_speed``: its
    supported range, its bands)."""
    return lattice.check_speed(v, "--speed")


def _check_steady_start(lattice) -> None:
    """The steady starts' recipes are the chain family's (``simulator_lattice``)."""
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.simulation.api import simulator_lattice

    try:
        simulator_lattice(lattice)
    except ValueError:
        raise ValueError(
            f"--start steady: the steady starts are the chain family's (one row on a "
            f"substrate); {lattice.label} runs from rest (--start rest)"
        ) from None


def _atlas_force(criterion: str, params: dict, load: str, v: float, lattice) -> float:
    """The atlas force F/(k u_s) of the steady state at v (NaN where there is none)."""
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.simulation.steady_state import force_curve

    F, _ = force_curve(criterion, params, load, float(v), lattice=lattice)
    return float(F[0])


def build_task(args) -> dict:
    """The campaign task of the command line (validated: ValueError naming what is wrong)."""
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.simulation.settings import LOADS, SimulationSettings

    if args.load not in LOADS:
        raise ValueError(f"--load must be one of {list(LOADS)}; got {args.load!r}")
    lattice = _lattice(args)
    params = _params(args, args.criterion)
    v_start = math.nan
    if args.speed is not None:
        v = _checked_speed(args.speed, lattice)
        force = _atlas_force(args.criterion, params, args.load, v, lattice)
        if not math.isfinite(force):
            raise ValueError(
                f"--speed {v:g}: the {args.criterion} steady state has no finite force there "
                "(its strength ratio is not positive); give --force instead"
            )
        if args.start == "steady":
            _check_steady_start(lattice)
            v_start = v
    else:
        force = args.force
        if args.start == "steady":
            raise ValueError("--start steady needs --speed (the speed of the initial steady state)")
    sim = {k: getattr(args, k) for k in CHAIN_OPTIONS if getattr(args, k) is not None}
    sim.update(engine=args.engine)
    # the settings' own validation (force, lattice, step, stopping) before anything runs
    SimulationSettings(force=force, load=args.load, lattice=lattice, **sim)
    task = {
        "lattice": lattice.to_mapping(),
        "criterion": args.criterion,
        "params": params,
        "load": args.load,
        "force": float(force),
        "start": args.start,
        "v_start": v_start,
        "sim": sim,
    }
    if "psi" in _kernel_options(args.criterion):
        # the pseudo-instantaneous scheme's table of the atlas's Psi(v, tau) on the run's lattice
        from functools import partial

        # lazy: the command line's start-up imports this module; deferred to keep it light
        from atlas.criteria.incubation import psi

        # lazy: the command line's start-up imports this module; deferred to keep it light
        from atlas.criteria.incubation_pseudo import psi_table

        if "tau" not in params:
            raise ValueError(f"criterion {args.criterion!r}: missing parameter 'tau'")
        task["psi_table"] = psi_table(partial(psi, lattice=lattice), params["tau"])
    return task


def _kernel_options(criterion: str) -> tuple[str, ...]:
    """The simulator options the criterion's kernel takes (none for an unknown criterion:
    ``kernel_for`` names what is valid)."""
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.criteria.registry import get_criterion

    try:
        return tuple(get_criterion(criterion).kernel_options)
    except ValueError:
        return ()


def observe(task: dict, result: dict) -> dict:
    """The run's observables (units as the module docstring says)."""
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.simulation.campaign import task_lattice

    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.simulation.observables import crack_observables

    obs = crack_observables(
        result["fail_index"],
        result["fail_time"],
        result["t_end"],
        ahead=result["ahead"],
        opening=result["opening"],
    )
    lattice = task_lattice(task)
    speed = float(obs["speed"])
    at_speed = math.nan
    if math.isfinite(speed) and lattice.speed_problem(speed) is None:
        try:
            at_speed = _atlas_force(task["criterion"], task["params"], task["load"], speed, lattice)
        except ValueError:  # below the solver's lowest speed, say: no atlas state to compare
            at_speed = math.nan
    wall = float(result["wall_time"])
    return {
        "criterion": task["criterion"],
        "parameters": dict(task["params"]),
        "lattice": lattice.label,
        "load": task["load"],
        "force": task["force"],
        "start": task["start"],
        "start_speed": task["v_start"],
        "n_failures": int(obs["n_failures"]),
        "speed": speed,
        "speed_spread": float(obs["speed_spread"]),
        "regime": obs["regime"],
        "opening": float(obs["opening"]),
        "force_atlas_at_speed": at_speed,
        "simulated_time": float(result["t_end"]),
        "stop_reason": str(result["stop_reason"]),
        "wall_time": wall,
        "mass_steps_per_s": float(result["mass_steps"]) / wall if wall > 0 else math.nan,
    }


def _json_value(x):
    if isinstance(x, dict):
        return {k: _json_value(y) for k, y in x.items()}
    if isinstance(x, float) and not math.isfinite(x):
        return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
    return x


def _text(obs: dict) -> str:
    pars = ", ".join(f"{k} = {x:g}" for k, x in obs["parameters"].items())
    head = f"{obs['criterion']}{f' ({pars})' if pars else ''} on {obs['lattice']}"
    start = "rest" if obs["start"] == "rest" else f"steady state at v = {obs['start_speed']:g}"
    lines = [
        head,
        f"  load {obs['load']}, F/(k u_s) = {obs['force']:.6g}, from {start}",
        f"  failures: {obs['n_failures']}; regime: {obs['regime']}",
        f"  speed v/v_c = {obs['speed']:.6g} +- {obs['speed_spread']:.2g} (last half of the "
        "failures)",
        f"  opening at failure u/u_s = {obs['opening']:.6g}",
        f"  atlas force at that speed F/(k u_s) = {obs['force_atlas_at_speed']:.6g}",
        f"  ran to t = {obs['simulated_time']:.6g} ({obs['stop_reason']}) in "
        f"{obs['wall_time']:.2f} s ({obs['mass_steps_per_s']:.3g} mass-steps/s)",
    ]
    return "\n".join(lines)


def run_dataset(task: dict, result: dict, obs: dict):
    """The run as the cube of stage "run" (``atlas.cubes.schema``)."""
    import numpy as np

    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.cubes.io import make_cube

    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.simulation.campaign import CampaignConfig, param_text

    n = np.asarray(result["fail_index"]).size
    scalars = {k: obs[k] for k in ("criterion", "lattice", "load", "start", "force", "speed")}
    scalars |= {k: obs[k] for k in ("speed_spread", "n_failures", "wall_time", "start_speed")}
    scalars |= {k: obs[k] for k in ("mass_steps_per_s", "regime", "opening", "simulated_time")}
    scalars |= {k: obs[k] for k in ("stop_reason", "force_atlas_at_speed")}
    scalars["parameters"] = param_text(task["params"])
    for k in CRITERION_PARAMETERS:  # d is stored as structural_temporal_d (CF 2.3)
        scalars["structural_temporal_d" if k == "d" else k] = task["params"].get(k, math.nan)
    variables = {
        **scalars,
        "fail_site": np.asarray(result["fail_index"], dtype=np.int64),
        "fail_time": result["fail_time"],
        "fail_opening": result["opening"],
        "fail_ahead": np.asarray(result["ahead"], dtype=bool),
        # one row of masses per row of the lattice's time-domain model (a chain: one)
        "displacement": np.atleast_2d(result["u"]),
        "velocity": np.atleast_2d(result["v"]),
        "intact": np.asarray(result["intact"], dtype=bool),
    }
    record = {k: task[k] for k in ("criterion", "params", "load", "force", "start", "sim")}
    record["v_start"] = task["v_start"]
    record["lattice"] = dict(task["lattice"])
    config = CampaignConfig(f"simulation: {_text(obs).splitlines()[0]}", record)
    rows, sites = np.atleast_2d(result["u"]).shape
    coords = {"failure": np.arange(n), "row": np.arange(rows), "site": np.arange(sites)}
    return make_cube("run", coords, variables, config=config, detail="atlas simulate")


def run_simulate(args) -> int:
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.cubes.io import write_cube

    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.simulation.campaign import run_task

    task = build_task(args)
    if args.output is not None:
        _check_output(args.output)
    result = run_task({**task, "keep_final_state": args.output is not None})
    obs = observe(task, result)
    if args.output is not None:
        write_cube(run_dataset(task, result, obs), args.output)
    if args.json:
        print(json.dumps(_json_value(obs), sort_keys=True))
    else:
        print(_text(obs))
        if args.output is not None:
            print(f"  wrote {args.output}")
    return 0


def _check_output(path: Path) -> None:
    if path.suffix not in (".nc", ".zarr"):
        raise ValueError(f"--output {path}: the name must end in .nc (NetCDF) or .zarr (Zarr)")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise ValueError(f"--output {path}: the directory {parent} does not exist")
    if path.is_dir() and path.suffix == ".nc":
        raise ValueError(f"--output {path} is a directory")

"""Command line of the questions to the atlas: ``atlas query`` and ``atlas fit``.

    atlas query --v 0.3 --tau 1 [--load CASE] [--exact] [--json] [--cube-dir DIR]
    atlas query --v 0.3 --D 0.1                       (Tuler-Butcher)
    atlas query --v 0.3 --criterion NAME --param KEY=VALUE ...
    atlas query --v 0.5 --tau 1 --exact --lattice "chain(gamma=-0.1, beta=2)"  (or --config FILE)
    atlas fit --criterion incubation --load remote_point_force data.csv [--us U] [--json]
              [--plot out.png] [--param KEY=VALUE ...]

Registered in ``atlas.cli.commands`` by ``add_query_parser``/``add_fit_parser``;
``run_query``/``run_fit`` return the exit status. Bad input raises ValueError (the CLI prints one
line, exit status 2, and nothing is written).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from atlas.pipeline.runner import load

__all__ = ["add_fit_parser", "add_query_parser", "run_fit", "run_query"]


def _param(text: str) -> tuple[str, float]:
    key, sep, val = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"--param expects KEY=VALUE, got {text!r}")
    try:
        return key.strip(), float(val)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--param {key}: {val!r} is not a number") from None


def _params(args) -> dict[str, float]:
    out: dict[str, float] = {}
    for key, val in args.param or ():
        if key in out:
            raise ValueError(f"parameter {key!r} given twice")
        out[key] = val
    for key in ("tau", "D"):
        val = getattr(args, key, None)
        if val is not None:
            if key in out:
                raise ValueError(f"parameter {key!r} given twice (--{key} and --param)")
            out[key] = val
    return out


def add_query_parser(sub, formatter_class=argparse.HelpFormatter) -> argparse.ArgumentParser:
    """The `atlas query` subcommand (``formatter_class``: the atlas CLI's, which appends every
    option's default to its help)."""
    q = sub.add_parser(
        "query",
        formatter_class=formatter_class,
        help="the atlas' answer at one speed and parameter point (opening, force, admissible)",
        description="u0/u_s, u_s/u0, F/(k u_s) per load case, admissibility and the error of the "
        "answer at one speed v (units of v_c) and criterion parameter point; from the cubes "
        "(interpolated, with an error estimate) or solved exactly (--exact).",
    )
    q.add_argument(
        "--v", type=float, required=True, help="crack speed v/v_c, MIN_SPEED = 0.005 <= v < 1"
    )
    q.add_argument(
        "--tau",
        type=float,
        default=None,
        help="incubation time tau (1/v_c): asks the incubation-time criterion",
    )
    q.add_argument(
        "--D",
        type=float,
        default=None,
        help="Tuler-Butcher D (1/v_c): asks the Tuler-Butcher criterion",
    )
    q.add_argument(
        "--criterion",
        default=None,
        help="any registered criterion name; none: brittle, or the criterion of --tau/--D",
    )
    q.add_argument(
        "--param",
        type=_param,
        action="append",
        metavar="KEY=VALUE",
        help="a criterion parameter KEY=VALUE (repeatable)",
    )
    q.add_argument(
        "--load", default=None, help="one load case of atlas.LOAD_CASES; none: every load case"
    )
    q.add_argument(
        "--exact",
        action="store_true",
        help="solve the steady state instead of interpolating the cube",
    )
    q.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    q.add_argument(
        "--cube-dir",
        type=Path,
        default=Path("outputs"),
        help="directory of the cubes <criterion>.nc (brittle: profiles.nc); the answer is on "
        "the lattice of its cube",
    )
    lattice_options(
        q, "of an exact answer (from the cube: the cube's, which a lattice given here must equal)"
    )
    return q


def lattice_options(parser, what: str) -> None:
    """``--lattice SPEC`` and ``--config FILE|NAME`` (the configuration's [lattice])."""
    g = parser.add_mutually_exclusive_group()
    g.add_argument(
        "--lattice",
        default=None,
        metavar="SPEC",
        help=f"the lattice {what}: e.g. 'chain(gamma=-0.1, beta=2)', 'strip(rows=3)' or "
        "'chain:gamma=0.1'; none: Slepyan's chain",
    )
    g.add_argument(
        "--config",
        default=None,
        metavar="FILE|NAME",
        help="take the lattice from this configuration's [lattice] table",
    )


def chosen_lattice(args):
    """The lattice of ``--lattice`` or ``--config`` (None: neither given)."""
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.analysis.lattices import parse_lattice

    if getattr(args, "lattice", None) is not None:
        return parse_lattice(args.lattice)
    if getattr(args, "config", None) is not None:
        return load(args.config).require_single_lattice()
    return None


def run_query(args) -> int:
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.analysis.query import MissingCube, format_result, query, resolve_criterion

    params = _params(args)
    crit = resolve_criterion(args.criterion, params)
    lattice = chosen_lattice(args)
    try:
        r = query(
            args.v,
            crit,
            load=args.load,
            exact=args.exact,
            cube_dir=args.cube_dir,
            lattice=lattice,
            **params,
        )
    except MissingCube as exc:  # the command line's wording of what to do
        raise ValueError(
            f"no cube {exc.path}: build it with 'atlas run --output-dir {exc.path.parent}' or "
            "ask with --exact"
        ) from None
    if args.json:
        print(json.dumps(r.to_dict()))
    else:
        print(format_result(r, crit))
    return 0


def add_fit_parser(sub, formatter_class=argparse.HelpFormatter) -> argparse.ArgumentParser:
    """The `atlas fit` subcommand (``formatter_class`` as for ``add_query_parser``)."""
    f = sub.add_parser(
        "fit",
        formatter_class=formatter_class,
        help="fit the criterion parameter (and u_s) to measured force-speed pairs",
        description="Fit F/k = u_s Phi_load(v)/R(v, theta) to a CSV with columns speed (v/v_c), "
        "force (F/k, lattice spacings) and optionally force_error; 95 % profile-likelihood "
        "intervals, residuals and warnings. Points the criterion does not admit at the fitted "
        "parameter are left out of the headline fit (and named) unless --keep-non-admissible.",
    )
    f.add_argument("data", type=Path, help="CSV file: speed,force[,force_error]")
    f.add_argument(
        "--criterion",
        default="incubation",
        help="registered criterion name whose free parameter is fitted",
    )
    f.add_argument(
        "--load",
        default="remote_point_force",
        help="load case of the experiment (atlas.LOAD_CASES)",
    )
    f.add_argument(
        "--component",
        default=None,
        help="on a lattice with several forces (e.g. the double chain's chain1, chain2): the "
        "load component the forces are of; none: the lattice's first",
    )
    f.add_argument(
        "--us", type=float, default=None, help="fix u_s (lattice spacings); none: fitted jointly"
    )
    f.add_argument(
        "--param",
        type=_param,
        action="append",
        metavar="KEY=VALUE",
        help="fix another criterion parameter KEY=VALUE (repeatable)",
    )
    f.add_argument(
        "--keep-non-admissible",
        action="store_true",
        help="fit every point, also those the criterion does not admit at the fitted parameter",
    )
    f.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    f.add_argument(
        "--plot",
        type=Path,
        default=None,
        help="write a figure of the fit (.png, .pdf or .svg); none: no figure",
    )
    lattice_options(f, "of the experiment (the speeds are absolute, in units of v_c)")
    return f


def _fmt(x) -> str:
    return "-" if x is None else (f"{x:.6g}" if math.isfinite(x) else str(x))


def _check_plot_path(path: Path) -> None:
    """Refuse, before any fitting, a figure that cannot be written."""
    import os

    if path.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise ValueError(f"--plot must end in .png, .pdf or .svg; got {path}")
    folder = path.parent
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"--plot {path}: {folder} is a file, not a directory")
    if not folder.is_dir():
        raise ValueError(f"--plot: directory {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(f"--plot: directory {folder} is not writable")
    if path.is_dir():
        raise ValueError(f"--plot {path} is a directory")


#: beyond this many points the text output summarises the residuals
RESIDUALS_LISTED = 20


def _residual_text(res, v) -> str:
    r = np.asarray(res.residuals, dtype=float)
    if r.size <= RESIDUALS_LISTED:
        return "  residuals F/k - model (lattice spacings): " + ", ".join(f"{x:+.3g}" for x in r)
    i = int(np.argmax(np.abs(r)))
    return (
        f"  residuals F/k - model (lattice spacings): rms {np.sqrt(np.mean(r * r)):.3g}, "
        f"largest {r[i]:+.3g} at v = {v[i]:.4g} ({r.size} points; --json lists them)"
    )


def _fit_text(res, crit, data: Path, v) -> list[str]:
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.core.formatting import format_interval

    used = (
        f"{res.n_points} of the {res.n_data} points"
        if res.n_points < res.n_data
        else (f"{res.n_points} points")
    )
    lines = [
        f"{crit.long_name} ({crit.label}) fit to {used} of {data} ({res.n_speeds} distinct "
        f"speeds), load case {res.load}{_component_text(res)}, on {_lattice_label(res)}; 95% "
        "profile-likelihood intervals"
    ]
    if res.parameter is not None:
        val, lo, hi = format_interval(res.value, res.ci_low, res.ci_high, min_digits=6)
        lines.append(f"  {res.parameter} = {val}  [{lo}, {hi}]  (units of spacing/v_c)")
    if res.us is not None:
        val, lo, hi = format_interval(res.us, res.us_ci_low, res.us_ci_high, min_digits=6)
        lines.append(f"  u_s = {val}  [{lo}, {hi}]  (lattice spacings)")
    else:
        lines.append(f"  u_s = {_fmt(res.us_fixed)} (fixed, lattice spacings)")
    noise = "force_error as given" if res.errors_given else "common relative error from residuals"
    lines.append(f"  chi^2 = {res.chi2:.4g} ({noise})")
    lines.append(_residual_text(res, v))
    lines += [f"  warning: {w}" for w in res.warnings]
    return lines


def _component_text(res) -> str:
    return "" if res.component is None else f" (forces of {res.component})"


def _lattice_label(res) -> str:
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.analysis.lattices import from_mapping

    return str(from_mapping(res.lattice).label)


def run_fit(args) -> int:
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.analysis.fit import fit, read_force_speed_csv

    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.analysis.query import resolve_criterion

    if args.plot is not None:
        _check_plot_path(args.plot)
    crit = resolve_criterion(args.criterion, {})
    lattice = chosen_lattice(args)
    v, F, err, lines = read_force_speed_csv(args.data, with_lines=True)
    params = _params(args)
    res, cv = fit(
        v,
        F,
        err,
        criterion=crit,
        load=args.load,
        us=args.us,
        params=params,
        with_curve=True,
        lattice=lattice,
        keep_non_admissible=args.keep_non_admissible,
        where=lambda i: f"{args.data}, line {lines[i]}",
        component=args.component,
    )
    # the result first: a figure that cannot be written must not lose it
    if args.json:
        print(json.dumps(res.to_dict()), flush=True)
    else:
        text = _fit_text(res, crit, args.data, v)
        if args.plot is not None:
            text.append(f"  figure: {args.plot}")
        print("\n".join(text), flush=True)
    if args.plot is not None:
        _draw(res, cv, (v, F, err), args.plot)
    return 0


def _draw(res, cv, data, path: Path) -> None:
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.plotting.fit import plot_fit

    try:
        plot_fit(res, cv, data, path)
    except OSError as exc:
        raise OSError(
            exc.errno,
            f"cannot write the figure {path} ({exc.strerror or exc}); the fit above is complete",
        ) from None

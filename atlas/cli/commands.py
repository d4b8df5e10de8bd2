"""Command line: ``atlas run``, ``atlas stage NAME``, ``atlas figures``, ``atlas info FILE...``,
``atlas config``, ``atlas list-criteria``, ``atlas query``, ``atlas fit``, ``atlas simulate``.

``atlas`` is the application shell over two layers: the library (``atlas.*``: physics,
configuration, cube I/O) and the stage sequence in ``atlas.pipeline.stages`` (imported by stage name
at run time). The repository's ``pipelines/`` folder only holds entry points to those stages and the
checkout-only jobs (verify, bench); nothing in ``atlas`` imports it.

    atlas run   [--config FILE|NAME] [--output-dir DIR] [--figures] [--stages NAME ...]
                [--workers N | --scheduler ADDR | --serial | --processes N]
                [--threads N]
    atlas stage NAME [same options]      NAME: profiles, admissibility or a configured criterion
                                         (incubation, tuler_butcher, ...: the generic stage)
    atlas figures [--output-dir DIR] [--only NAME ...]   figures from the cubes
    atlas info FILE [FILE ...]           grids, variables (units, scale), provenance, intervals
    atlas config [--config FILE|NAME]    the resolved configuration (JSON) and its hash
    atlas list-criteria [--config FILE] [--cubes]   the configured criteria (or their cube
                                         names, for the Makefile)
    atlas query ... / atlas fit ...      questions to the atlas (atlas/cli/ask.py)
    atlas simulate ...                   one time-domain run (atlas/cli/simulate.py)

``atlas run`` runs profiles, the stage of every criterion in the configuration, admissibility.

``--config`` takes a TOML file or the name of an embedded configuration (``default``,
``quick``). Each stage reads the cubes of its inputs from the output directory, checks their
stage, schema and grids against the configuration, computes, and writes its own cube
atomically. Any error (bad configuration, an output directory that is a file, a missing,
mismatched, unreadable or truncated input cube) is one line on stderr, exit status 2, and
nothing is written. Ctrl-C (SIGINT) prints "atlas: interrupted; previous outputs intact", shuts
down the workers and clusters started here and exits with status 130.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
from collections.abc import Sequence
from pathlib import Path

from atlas.core.errors import CriterionFailure, SolverError
from atlas.core.version import __version__
from atlas.pipeline import runner
from atlas.pipeline.runner import INTERRUPTED, embedded_configs  # noqa: F401 - public

__all__ = ["main"]


def _load(args) -> object:
    return runner.load(args.config)


def _cmd_run(args, stages: Sequence[str] | None) -> int:
    return runner.run(
        _load(args),
        args.output_dir,
        stages=stages,
        only=getattr(args, "stages", None),
        figures=getattr(args, "figures", False),
        workers=args.workers,
        scheduler=args.scheduler,
        threads=args.threads,
        serial=args.serial,
        processes=args.processes,
        store=args.store,
    )


def _cmd_figures(args) -> int:
    argv = ["--output-dir", str(args.output_dir)]
    if args.only:
        argv += ["--only", *args.only]
    if args.index:
        argv.append("--index")
    if args.list:
        argv.append("--list")
    if not args.list and not Path(args.output_dir).is_dir():
        raise ValueError(f"--output-dir {args.output_dir} is not a directory of cubes")
    if args.list:
        return runner.figures_module().main(argv)
    with runner.output_lock(args.output_dir):  # not while a run rewrites the cubes
        return runner.figures_module().main(argv)


def _cmd_config(args) -> int:
    config = _load(args)
    print(json.dumps(config.to_mapping(), indent=2, sort_keys=True))
    print(f"sha256 {config.sha256}")
    print(config.describe())
    return 0


def _source_files(crit) -> list[str]:
    """The source of a criterion's module and of the atlas.criteria modules it uses (the
    files its cube depends on), relative to the working directory when inside it."""
    import inspect
    import os
    import types

    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.criteria.registry import plugin_file

    # the namespace of the module defining evaluate (also for plug-in files, which are not in
    # sys.modules)
    namespace = getattr(type(crit).evaluate, "__globals__", {})
    paths = [plugin_file(crit.name) or namespace.get("__file__")]
    for obj in namespace.values():
        mod = (
            obj
            if isinstance(obj, types.ModuleType)
            else sys.modules.get(getattr(obj, "__module__", None) or "")
        )
        if mod is not None and mod.__name__.startswith("atlas.criteria."):
            with contextlib.suppress(TypeError):
                paths.append(inspect.getsourcefile(mod))
    files = []
    for path in paths:
        if path:
            rel = os.path.relpath(path)
            files.append(str(path) if rel.startswith("..") else rel)
    return sorted(set(files))


def _cmd_list_criteria(args) -> int:
    config = _load(args)
    if args.make:
        cubes = " ".join(f"$(OUT)/{c.name}.nc" for c in config.cube_criteria)
        print("# generated by `atlas list-criteria --make` from the configured criteria")
        print(f"CRITERIA_CUBES := {cubes}")
        for crit in config.cube_criteria:
            print(f"$(OUT)/{crit.name}.nc: {' '.join(_source_files(crit))}")
        return 0
    for crit in config.cube_criteria:
        if args.cubes:
            print(crit.name)
        else:
            params = ", ".join(crit.parameter_names) or "-"
            print(f"{crit.name}\t{crit.label}\t{crit.ratio_name}({params})\t{crit.long_name}")
    return 0


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Every option's help ends with its default: a value, "none" (not set) or "off" (flag);
    a required option (``atlas query --v``) says "(required)" instead."""

    def _get_help_string(self, action):
        text = action.help or ""
        if "%(default)" in text or action.default is argparse.SUPPRESS:
            return text
        if not action.option_strings:  # positionals are required
            return text
        if action.required:
            return f"{text} (required)"
        if action.nargs == 0:
            return f"{text} (default: off)"
        return f"{text} (default: {'none' if action.default is None else '%(default)s'})"


class _Parser(argparse.ArgumentParser):
    """argparse's parser with its usage errors as one line, as every other error of the
    command line: ``atlas: error: atlas query: argument --v: expected one argument (atlas
    query --help lists the options)``, exit 2 (argparse prints the usage block first, then
    ``atlas query: error: ...``). The subcommands' parsers are of this class too.

    Prefixes of long options are not accepted (argparse's ``allow_abbrev`` is off): ``--p 3``
    would otherwise be taken as ``--param 3`` and ``--t`` as ``--tau``, an answer to a question
    the user did not ask."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        text = " ".join(str(message).split())
        where = "" if self.prog == "atlas" else f"{self.prog}: "
        print(
            f"atlas: error: {where}{text} ({self.prog} --help lists the options)",
            file=sys.stderr,
            flush=True,
        )
        sys.exit(2)


def _parse(argv: Sequence[str] | None):
    """The parsed arguments; arguments no option takes are reported by the subcommand's parser
    (argparse reports them as the top-level parser's, without saying which command), with the
    criterion parameters' syntax where the command takes ``--param``."""
    p = _parser()
    args, extra = p.parse_known_args(argv)
    if extra:
        command = _subcommands(p)[args.command]
        hint = ""
        if any(a.startswith("--") for a in extra) and any(
            "--param" in a.option_strings for a in command._actions
        ):
            hint = "; other criterion parameters go as --param KEY=VALUE"
        command.error(f"unrecognized arguments: {' '.join(extra)}{hint}")
    return args


def _subcommands(p: argparse.ArgumentParser) -> dict:
    """The subcommands' parsers of ``p``, by name."""
    for action in p._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="atlas",
        description="Admissibility atlas of Slepyan's chain: staged CF NetCDF cubes "
        "(units: lattice spacing = k = M = v_c = 1; tau, D in 1/v_c).",
        formatter_class=_Formatter,
    )
    p.add_argument("--version", action="version", version=f"atlas {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def config_option(sp: argparse.ArgumentParser) -> None:
        names = ", ".join(embedded_configs())
        sp.add_argument(
            "--config",
            default=None,
            metavar="FILE|NAME",
            help="TOML file overriding keys of the embedded default configuration, or the name "
            f"of an embedded configuration ({names}); none: the embedded default alone",
        )

    def output_dir(sp: argparse.ArgumentParser, what: str) -> None:
        sp.add_argument("--output-dir", type=Path, default=Path("outputs"), help=what)

    def common(sp: argparse.ArgumentParser) -> None:
        config_option(sp)
        output_dir(sp, "directory where the cubes are read and written")
        g = sp.add_mutually_exclusive_group()
        g.add_argument(
            "--workers",
            type=int,
            default=None,
            metavar="N",
            help="start a dask LocalCluster of N single-threaded worker processes",
        )
        g.add_argument(
            "--scheduler",
            default=None,
            metavar="ADDRESS",
            help="address of an existing dask.distributed scheduler; none: "
            "$DASK_SCHEDULER_ADDRESS if set, else a local scheduler",
        )
        g.add_argument(
            "--serial", action="store_true", help="run the chunks one after another in this process"
        )
        g.add_argument(
            "--processes",
            type=int,
            default=None,
            metavar="N",
            help="dask's local multiprocessing scheduler with N processes (no cluster; the "
            "fastest on one machine: the stages' Python loops do not share the GIL)",
        )
        sp.add_argument(
            "--store",
            choices=("netcdf", "zarr"),
            default=None,
            help="how the cubes are stored: NetCDF files <stage>.nc or Zarr stores "
            "<stage>.zarr (chunked along v, blocks written by the workers); none: the "
            "configuration's [output] store (default netcdf)",
        )
        sp.add_argument(
            "--threads",
            type=int,
            default=None,
            metavar="N",
            help="size of the threaded scheduler's pool, only with the default threaded "
            "scheduler; none: one thread per core",
        )

    run = sub.add_parser(
        "run",
        help="run every stage in order",
        formatter_class=_Formatter,
        description="Run every stage in order (profiles, every configured "
        "criterion, admissibility); --figures draws the figures too.",
    )
    common(run)
    run.add_argument(
        "--figures",
        action="store_true",
        help="also draw the figures into OUTPUT_DIR/figures after the cubes",
    )
    run.add_argument(
        "--stages",
        nargs="*",
        default=None,
        metavar="NAME",
        help="run only these stages, in the stage graph's order (what `make` "
        "found out of date; none given: only --figures); none: every stage",
    )
    st = sub.add_parser(
        "stage",
        help="run one stage",
        formatter_class=_Formatter,
        description="Run one stage from the cubes of its inputs.",
    )
    st.add_argument(
        "name", help="the stage to run: profiles, admissibility or a configured criterion's name"
    )
    common(st)
    fig = sub.add_parser(
        "figures",
        help="draw the figures from the cubes",
        formatter_class=_Formatter,
        description="Draw the atlas figures (PNG + PDF and index.md) from the "
        "cubes in OUTPUT_DIR into OUTPUT_DIR/figures.",
    )
    output_dir(fig, "directory holding the cubes; figures go to its figures/ subfolder")
    fig.add_argument(
        "--only",
        nargs="+",
        metavar="NAME",
        default=None,
        help="draw only these figures (names from --list); none = all",
    )
    fig.add_argument("--index", action="store_true", help="write figures/index.md only")
    fig.add_argument("--list", action="store_true", help="list the figures and exit")
    info = sub.add_parser(
        "info",
        help="summarise one or more cubes",
        formatter_class=_Formatter,
        description="Grids, variables with their units and scale, "
        "provenance and admissible intervals of atlas cubes.",
    )
    info.add_argument("file", type=Path, nargs="+", help="cube file(s) (*.nc)")
    cfg = sub.add_parser(
        "config",
        help="print the resolved configuration",
        formatter_class=_Formatter,
        description="The configuration after merging --config into the "
        "embedded default (JSON), its sha256 and a one-line summary.",
    )
    config_option(cfg)
    lc = sub.add_parser(
        "list-criteria",
        help="the configured criteria",
        formatter_class=_Formatter,
        description="The configured criteria (names, parameters), their cube "
        "names, or the Makefile rules of their cubes.",
    )
    config_option(lc)
    lc.add_argument("--cubes", action="store_true", help="print only the cube (stage) names")
    lc.add_argument("--make", action="store_true", help="print the Makefile rules of the cubes")
    from atlas.cli.ask import (  # questions to the atlas (atlas/cli/ask.py)
        add_fit_parser,
        add_query_parser,
    )

    add_query_parser(sub, _Formatter), add_fit_parser(sub, _Formatter)
    from atlas.cli.simulate import add_simulate_parser  # one run of the simulator

    add_simulate_parser(sub, _Formatter)
    for command in sub.choices.values():
        command.add_argument(
            "--traceback",
            action="store_true",
            help="on an unexpected failure (a plug-in that raises), print the full trace "
            "before the one-line error",
        )
    return p


def main(argv: Sequence[str] | None = None, *, own_process: bool | None = None) -> int:
    """Run one command; return its exit status (0 done, 2 bad input, 1 a failure of the
    machine, the numerics or a plug-in, 128 + N after signal N: 130 for Ctrl-C).

    ``own_process`` (default: ``argv is None``, i.e. ``atlas`` is this process's program):
    the process also gets the interrupt watchdog (``atlas.cli.interrupt``) and ends itself
    after an interrupt even if a plug-in's thread would not stop. Called with an argument list
    (tests, scripts), it only returns."""
    from atlas.cli import interrupt  # lazy: cycle: atlas.cli imports atlas.cli.commands

    own = argv is None if own_process is None else own_process
    args = _parse(argv)
    watchdog = interrupt.Watchdog() if own else contextlib.nullcontext()
    with watchdog, interrupt.interrupt_handlers(), _warnings_as_lines(), _pipe_safe_output():
        status = _main(args)
    if own:
        status = _flush_stdout(status)
        if status != 0:  # a plug-in still running in a thread must not hold the exit
            interrupt.exit_deadline(status)
    return status


@contextlib.contextmanager
def _warnings_as_lines():
    """Warnings as one line each, ``atlas: warning: ...``, each text once (Python's format adds
    the file and source line of the call, and several layers check the same speed)."""
    import warnings

    seen: set[str] = set()

    def show(message, category, filename, lineno, file=None, line=None):
        text = " ".join(str(message).split())
        if text not in seen:
            seen.add(text)
            print(f"atlas: warning: {text}", file=sys.stderr, flush=True)

    with warnings.catch_warnings():  # the filters stay the caller's; only the format changes
        warnings.showwarning = show
        yield


def _main(args) -> int:
    from atlas.cli import interrupt  # lazy: cycle: atlas.cli imports atlas.cli.commands

    try:
        return _dispatch(args)
    except KeyboardInterrupt as exc:  # the executor's context managers have closed everything
        signum = getattr(exc, "signum", signal.SIGINT)
        print(interrupt.message(signum), file=sys.stderr, flush=True)
        return interrupt.exit_status(signum)
    except BrokenPipeError:  # the reader of stdout left (`atlas config | head`): not an error
        _silence_stdout()
        return 0
    except ValueError as exc:  # bad input: one clear line, nothing written
        _error_line(args, exc, _one_line(exc))
        return 2
    except (OSError, SolverError) as exc:  # the machine or the numerics, not the input
        _error_line(args, exc, f"{type(exc).__name__}: {_os_error_text(exc)}")
        return 1
    except Exception as exc:  # noqa: BLE001 - a plug-in's (or our) failure: one line, status 1
        _error_line(args, exc, failure_text(exc))
        return 1


def _error_line(args, exc: BaseException, text: str) -> None:
    if getattr(args, "traceback", False):
        import traceback

        traceback.print_exception(exc, file=sys.stderr)
        remote = getattr(exc, "trace", None)  # the trace in the worker process that raised
        if remote:
            print(f"in the process that ran it:\n{remote}", file=sys.stderr, end="")
    hint = "" if getattr(args, "traceback", False) else _traceback_hint(exc)
    print(f"atlas: error: {text}{hint}", file=sys.stderr, flush=True)


def _traceback_hint(exc: BaseException) -> str:
    """Unexpected failures (a plug-in's, a bug) point at ``--traceback``; bad input, the
    machine's and the numerics' errors say what they are in their line."""
    return (
        ""
        if isinstance(exc, (ValueError, OSError, SolverError))
        else " (--traceback for the full trace)"
    )


def _os_error_text(exc: BaseException) -> str:
    """An OSError's text naming its file(s) (``OSError(28, ...)`` from a plain write names
    none: the writers of the package add it; this covers the rest)."""
    text = _one_line(exc)
    for name in (getattr(exc, "filename", None), getattr(exc, "filename2", None)):
        if name is not None and str(name) not in text:
            text += f": {name}"
    return text


def failure_text(exc: BaseException) -> str:
    """One line for an unexpected exception: its type and message and the innermost frame
    that raised it (``file:line in function``); a criterion's failure
    (``atlas.core.errors.CriterionFailure``) already names the criterion, the speed and where
    its code raised, in the worker that ran it."""

    if isinstance(exc, CriterionFailure):
        return _one_line(exc)
    text = f"{type(exc).__name__}: {_one_line(exc)}" if str(exc) else type(exc).__name__
    notes = [" ".join(str(n).split()) for n in getattr(exc, "__notes__", ())]
    if notes:  # what it concerned (e.g. "figure map_incubation"), first
        text = f"{'; '.join(notes)}: {text}"
    where = raised_at(exc)
    return f"{text} (raised at {where})" if where else text


def raised_at(exc: BaseException) -> str | None:
    """``file:line in function`` of the innermost frame that raised ``exc`` (paths relative to
    the working directory when inside it); for an exception a worker process sent back
    (``concurrent.futures``' ``_RemoteTraceback``, the cause it carries), the worker's frame."""
    import re
    import traceback

    cause = exc.__cause__
    if cause is not None and type(cause).__name__ == "_RemoteTraceback":
        found = re.findall(r'File "([^"]+)", line (\d+), in (\S+)', str(cause))
        if found:
            path, line, func = found[-1]
            return f"{_short_path(path)}:{line} in {func}"
    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return None
    return f"{_short_path(frames[-1].filename)}:{frames[-1].lineno} in {frames[-1].name}"


def _short_path(path: str) -> str:
    import os

    rel = os.path.relpath(path)
    return path if rel.startswith("..") else rel


def _flush_stdout(status: int) -> int:
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        _silence_stdout()
    return status


def _silence_stdout(stream=None) -> None:
    """Point ``stream`` (default stdout) at /dev/null so that no later write, nor the
    interpreter's own flush at exit, raises BrokenPipeError again (the reader of the pipe has
    gone)."""
    import os

    stream = sys.stdout if stream is None else stream
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, stream.fileno())
        os.close(devnull)


class _PipeSafe:
    """A text stream that, once the reader of its pipe has gone (``atlas config | head``,
    ``atlas run 2>&1 | head -1``), discards what is written to it instead of raising: the
    command goes on to its end, writes every file it writes (a cube, ``fit --plot``'s figure)
    and exits with its own status; only text that nobody reads is lost. A BrokenPipeError
    raised out of ``print`` used to end the command there, with status 0: a run whose first
    progress line met a closed pipe stopped before its first cube and said nothing."""

    def __init__(self, stream) -> None:
        self._stream = stream
        self.broken = False

    def write(self, text: str) -> int:
        if not self.broken:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._discard()
        return len(text)

    def writelines(self, lines) -> None:
        for line in lines:
            self.write(line)

    def flush(self) -> None:
        if not self.broken:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._discard()

    def _discard(self) -> None:
        self.broken = True
        _silence_stdout(self._stream)
        with contextlib.suppress(OSError, ValueError):
            self._stream.flush()  # the text still buffered goes to /dev/null

    def __getattr__(self, name):  # fileno, isatty, encoding, ...: the stream's own
        return getattr(self._stream, name)


@contextlib.contextmanager
def _pipe_safe_output():
    """stdout and stderr as ``_PipeSafe`` streams inside this."""
    saved = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _PipeSafe(saved[0]), _PipeSafe(saved[1])
    try:
        yield
    finally:
        sys.stdout, sys.stderr = saved


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def _dispatch(args) -> int:
    if args.command == "run":
        return _cmd_run(args, None)
    if args.command == "stage":
        return _cmd_run(args, (args.name,))
    if args.command == "figures":
        return _cmd_figures(args)
    if args.command == "info":
        # lazy: the command line's start-up imports this module; deferred to keep it light
        from atlas.cli.info import cmd_info

        return cmd_info(args)
    if args.command == "config":
        return _cmd_config(args)
    if args.command == "list-criteria":
        return _cmd_list_criteria(args)
    if args.command == "simulate":
        # lazy: cycle: atlas.cli.simulate imports atlas.cli.commands
        from atlas.cli.simulate import run_simulate

        return run_simulate(args)
    if args.command in ("query", "fit"):
        from atlas.cli import ask  # lazy: cycle: atlas.cli imports atlas.cli.commands

        return getattr(ask, f"run_{args.command}")(args)
    return 1  # pragma: no cover - argparse enforces a command


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""Every kind of bad input and what the user sees.

``CASES`` is the table: each row makes the mistake (a configuration file, a command line, an
API call), runs it, and the test checks the message and the exit status. The same rows, with
the messages actually printed, generate ``docs/bad_input.md``; the test fails when the file is
stale. Regenerate it with

    .venv/bin/python tests/test_bad_input.py

Paths under the test's temporary folder print as ``DIR``.
"""

from __future__ import annotations

import math
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "bad_input.md"
sys.path.insert(0, str(ROOT))

import atlas  # noqa: E402
from atlas.cli import commands as cli  # noqa: E402
from atlas.criteria import incubation_from_samples, tuler_butcher_from_samples  # noqa: E402
from atlas.steady.samples import ahead_samples, samples_from_state  # noqa: E402


@dataclass(frozen=True)
class Case:
    group: str  # configuration | command line | cubes | Python API
    what: str  # the kind of bad input
    how: str  # how it was given (shown in the table)
    run: Callable[[Path], tuple[int | None, str]]  # -> (exit status or None, message)
    expect: str  # regex the message must match
    #: the exit status (default: 2 for bad input, 130 after Ctrl-C); 1 for a failure of the
    #: machine, the numerics or a plug-in; 0 where the input is accepted and reported
    exit: int | None = None


def _cli(argv: list[str], tmp: Path) -> tuple[int, str]:
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        status = cli.main(argv)
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 1, lines  # one line, never a traceback
    return status, lines[0]


def _cli_error(argv: list[str], tmp: Path) -> tuple[int, str]:
    """A command whose stderr may carry one-line progress or warnings before its error: the
    error line."""
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        status = cli.main(argv)
    lines = err.getvalue().strip().splitlines()
    assert all(x.startswith("atlas: ") for x in lines), lines  # one line each, no traceback
    errors = [x for x in lines if x.startswith("atlas: error:")]
    assert len(errors) == 1, lines
    return status, errors[0]


def _usage(argv: list[str], tmp: Path) -> tuple[int, str]:
    """A usage error of the command line's parser (it exits from the parsing): its status and
    its one line."""
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            cli.main(argv)
        except SystemExit as exc:
            status = exc.code
        else:
            raise AssertionError(f"{argv}: parsed")
    lines = err.getvalue().strip().splitlines()
    assert len(lines) == 1, lines  # one line, not argparse's usage block before it
    return status, lines[0]


def _ctrl_c_during_a_run(tmp: Path) -> tuple[int, str]:
    """SIGINT to a real ``atlas stage profiles`` once it has started computing: its status and
    its last line."""
    import os
    import signal
    import subprocess

    atlas_bin = Path(sys.executable).with_name("atlas")
    argv = [str(atlas_bin), "stage", "profiles", "--config", "quick", "--serial"]
    proc = subprocess.Popen(
        [*argv, "--output-dir", str(tmp / "out")],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # the signal reaches the run only
    )
    first = proc.stderr.readline()  # "atlas: stage profiles: 19 speeds (...)": computing now
    assert first.startswith("atlas: stage profiles:"), first
    os.killpg(proc.pid, signal.SIGINT)
    rest = proc.stderr.read()
    status = proc.wait(timeout=60)
    return status, rest.strip().splitlines()[-1]


def _quiet_cli(argv: list[str], tmp: Path) -> tuple[int, str]:
    """_cli with RuntimeWarnings off: above FAST_SPEED = 0.995 the speed checks warn that the
    transform is expensive before the lattice refuses the speed (the refusal is the one line)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return _cli(argv, tmp)


def _config(toml: str) -> Callable[[Path], tuple[int, str]]:
    def run(tmp: Path):
        f = tmp / "bad.toml"
        f.write_text(toml)
        return _cli(["config", "--config", str(f)], tmp)

    return run


def _api(call: Callable[[], object]) -> Callable[[Path], tuple[None, str]]:
    def run(tmp: Path):
        try:
            call()
        except (ValueError, atlas.SolverError) as exc:
            return None, f"{type(exc).__name__}: {exc}"
        raise AssertionError("accepted")

    return run


def _banded():
    """The test-only lattice with a forbidden band (tests/lattices/banded_lattice.py)."""
    from atlas.lattices.registry import get_lattice_class

    return get_lattice_class(f"{ROOT / 'tests' / 'lattices' / 'banded_lattice.py'}:BandedChain")()


def _tiny(tmp: Path) -> tuple[Path, Path]:
    from tests.pipeline.test_pipeline import tiny_atlas

    return tiny_atlas(tmp.parent / "tiny")


def _stage_with_cube(damage: str) -> Callable[[Path], tuple[int, str]]:
    def run(tmp: Path):
        import shutil

        src, cfg = _tiny(tmp)
        out = tmp / "cubes"
        shutil.copytree(src, out)
        cube = out / "profiles.nc"
        if damage == "missing":
            cube.unlink()
        elif damage == "truncated":
            cube.write_bytes(cube.read_bytes()[:4000])
        elif damage == "other_config":
            cfg = None  # the default configuration's grids differ from the tiny cubes'
        argv = ["stage", "incubation", "--output-dir", str(out), "--serial"]
        return _cli(argv + (["--config", str(cfg)] if cfg else []), tmp)

    return run


def _file_as_output_dir(tmp: Path):
    (tmp / "afile").write_text("x")
    return _cli(["run", "--config", "quick", "--output-dir", str(tmp / "afile")], tmp)


def _info_on(kind: str):
    def run(tmp: Path):
        if kind == "dir":
            (tmp / "d").mkdir()
            (tmp / "d" / "profiles.nc").write_bytes(b"")
            return _cli(["info", str(tmp / "d")], tmp)
        (tmp / "notes.nc").write_text("hello")
        return _cli(["info", str(tmp / "notes.nc")], tmp)

    return run


def _csv(text: str, *flags: str) -> Callable[[Path], tuple[int, str]]:
    """`atlas fit` on a CSV file of this text (DIR/data.csv)."""

    def run(tmp: Path):
        f = tmp / "data.csv"
        f.write_text(text)
        return _cli(["fit", *flags, str(f)], tmp)

    return run


def _fit_report(text: str, *flags: str, line: str = "warning:"):
    """`atlas fit` that succeeds on this CSV: (status, the first report line containing
    ``line``)."""

    def run(tmp: Path):
        import contextlib
        import io

        f = tmp / "data.csv"
        f.write_bytes(text.encode("utf-8"))
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = cli.main(["fit", *flags, str(f)])
        assert not err.getvalue().strip(), err.getvalue()
        hits = [x.strip() for x in out.getvalue().splitlines() if line in x]
        return status, hits[0] if hits else out.getvalue().splitlines()[0]

    return run


BOOM = """
from atlas.criteria import Criterion, Parameter


class Boom(Criterion):
    name, label, long_name = "boom", "B", "a criterion whose code has a bug"
    ratio_name, ratio_long_name = "R_boom", "never computed"
    ratio_description = "none"
    admissible_description = "never"
    parameters = (Parameter("q", "q", "a number", default_grid={"values": [1.0]}),)

    def evaluate(self, samples, grid):
        return 1 / 0


BOOM = Boom()
"""

BOOM_TOML = """
criteria = ["boom.py:BOOM"]
loads = ["remote_point_force"]
[grid.v]
values = [0.3, 0.5]
[grid.eta]
start = -4.0
stop = 8.0
step = 0.25
"""


def _plugin_that_raises(tmp: Path):
    (tmp / "boom.py").write_text(BOOM)
    (tmp / "boom.toml").write_text(BOOM_TOML)
    argv = ["run", "--config", str(tmp / "boom.toml"), "--output-dir", str(tmp / "o"), "--serial"]
    return _cli_error(argv, tmp)  # after the stages' progress lines


def _disk_full(tmp: Path):
    """`atlas stage admissibility` on a copy of the tiny atlas while every write fails with
    ENOSPC (the disk is full): the line names the file."""
    import errno
    import shutil
    from unittest import mock

    src, cfg = _tiny(tmp)
    out = tmp / "cubes"
    shutil.copytree(src, out)

    def full(fd, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    with mock.patch("atlas.core.files._write_all", full):
        argv = ["stage", "admissibility", "--output-dir", str(out), "--config", str(cfg)]
        return _cli_error([*argv, "--serial"], tmp)


def _plot_into_a_file(tmp: Path):
    """--plot under a path that is a file (a folder that cannot be written: a root user writes
    into read-only folders, so the test uses a path no one can create)."""
    (tmp / "afile").write_text("x")
    f = tmp / "data.csv"
    f.write_text("speed,force\n0.3,1.9\n0.4,2.0\n0.5,2.2\n0.6,2.5\n")
    return _cli(["fit", str(f), "--plot", str(tmp / "afile" / "fit.png")], tmp)


def _pipe_closed_early(tmp: Path):
    """`atlas config | head -c 10`: the reader leaves; atlas ends quietly with status 0. The
    reader is closed before atlas starts, so every write meets the closed pipe (a real `head`
    races with the writer: the output may fit in the pipe before it closes)."""
    import os
    import subprocess

    atlas_bin = Path(sys.executable).with_name("atlas")
    r, w = os.pipe()
    os.close(r)
    try:
        done = subprocess.run(
            [str(atlas_bin), "config"],
            stdout=w,
            stderr=subprocess.PIPE,
            text=True,
            timeout=120,
        )
    finally:
        os.close(w)
    err = done.stderr.strip()
    return done.returncode, err or "(nothing on stderr)"


def _query_without_cubes(tmp: Path):
    """``atlas.query`` with no cube directory: $ATLAS_CUBE_DIR (here an empty folder), else the
    checkout's outputs/, never the current directory; the hint is Python's (exact=True)."""
    import os
    from unittest import mock

    with mock.patch.dict(os.environ, {"ATLAS_CUBE_DIR": str(tmp)}):
        return _api(lambda: atlas.query(0.3, tau=1.0))(tmp)


def _query_off_the_grid(tmp: Path):
    import shutil

    src, _ = _tiny(tmp)
    shutil.copytree(src, tmp / "cubes")  # under DIR: the message names the cube
    return _cli(["query", "--v", "0.5", "--tau", "30", "--cube-dir", str(tmp / "cubes")], tmp)


def _samples():
    return ahead_samples(0.3)


CASES = [
    Case(
        "configuration",
        "a number given as a string",
        '`[grid.v] step = "0.1"`',
        _config('[grid.v]\nstep = "0.1"\n'),
        r"^atlas: error: grid\.v\.step: expected a number",
    ),
    Case(
        "configuration",
        "a boolean for a number",
        "`[grid.v] start = true`",
        _config("[grid.v]\nstart = true\n"),
        r"grid\.v\.start: expected a number, got boolean",
    ),
    Case(
        "configuration",
        "a string inside a list of values",
        '`values = [0.1, "0.2"]`',
        _config('[grid.v]\nvalues = [0.1, "0.2"]\n'),
        r"grid\.v\.values\[1\]: expected a number",
    ),
    Case(
        "configuration",
        "a number where a table belongs",
        "`numerics = 5`",
        _config("numerics = 5\n"),
        r"numerics: expected a table",
    ),
    Case(
        "configuration",
        "a title of the wrong type",
        "`title = 3`",
        _config("title = 3\n"),
        r"title: expected a non-empty string",
    ),
    Case(
        "configuration",
        "load cases that are not names",
        "`loads = [1, 2]`",
        _config("loads = [1, 2]\n"),
        r"loads\[0\]: expected a load case name",
    ),
    Case(
        "configuration",
        "an unsorted grid",
        "`[grid.v] values = [0.5, 0.3]`",
        _config("[grid.v]\nvalues = [0.5, 0.3]\n"),
        r"grid\.v: values must be sorted",
    ),
    Case(
        "configuration",
        "a speed grid reaching the lattice's top speed",
        "`[grid.v] stop = 1.0`",
        _config("[grid.v]\nstart = 0.5\nstop = 1.0\nstep = 0.1\n"),
        r"grid\.v = 1\.0 is at or above the top speed 0\.9999 of chain\(gamma=0, beta=1\).*"
        r"supported: 0\.005 <= grid\.v < 0\.9999",
    ),
    Case(
        "configuration",
        "tau <= 0",
        "`[grid.tau] values = [0.0, 1.0]`",
        _config("[grid.tau]\nvalues = [0.0, 1.0]\n"),
        r"grid\.tau: .*tau > 0",
    ),
    Case(
        "configuration",
        "a step that does not divide the range",
        "`[grid.D] stop = 0.996`",
        _config("[grid.D]\nstop = 0.996\n"),
        r"grid\.D: step 0\.005 does not divide",
    ),
    Case(
        "configuration",
        "an absurd grid size",
        "`[grid.v] step = 1e-9`",
        _config("[grid.v]\nstep = 1e-9\n"),
        r"grid\.v: .*exceeds the limit",
    ),
    Case(
        "configuration",
        "an unknown key",
        '`colour = "red"`',
        _config('colour = "red"\n'),
        r"config: unknown keys \['colour'\]",
    ),
    Case(
        "configuration",
        "an unknown criterion",
        '`criteria = ["nosuch"]`',
        _config('criteria = ["nosuch"]\n'),
        r"unknown criterion 'nosuch'; built-in: ",
    ),
    Case(
        "configuration",
        "a criterion parameter outside its range",
        "`[grid.p] values = [0.5, 2.0]`",
        _config("[grid.p]\nvalues = [0.5, 2.0]\n"),
        r"grid\.p = 0\.5 is outside the valid range p in \[1, inf\)",
    ),
    Case(
        "configuration",
        "a file that is not TOML",
        "`[grid.v`",
        _config("[grid.v\n"),
        r"is not valid TOML",
    ),
    Case(
        "configuration",
        "a configuration that does not exist",
        "`--config nosuch`",
        lambda tmp: _cli(["config", "--config", "nosuch"], tmp),
        r"not an embedded configuration \(beta_sweep, default, double_chain, gamma_sweep, quick\)",
    ),
    # the lattice: [lattice] name = "chain", gamma > -1/4, beta > 0, one swept
    Case(
        "configuration",
        "an unstable lattice in [lattice]",
        "`[lattice] gamma = -0.25`",
        _config("[lattice]\ngamma = -0.25\n"),
        r"lattice gamma must be finite and > -1/4",
    ),
    Case(
        "configuration",
        "a substrate stiffness <= 0",
        "`[lattice] beta = 0`",
        _config("[lattice]\nbeta = 0.0\n"),
        r"lattice beta must be finite and > 0",
    ),
    Case(
        "configuration",
        "an unknown lattice",
        '`[lattice] name = "honeycomb"`',
        _config('[lattice]\nname = "honeycomb"\n'),
        r"lattice name must be one of",
    ),
    Case(
        "configuration",
        "an unknown lattice key",
        "`[lattice] gama = 0.1`",
        _config("[lattice]\ngama = 0.1\n"),
        r"lattice: unknown keys \['gama'\] for chain \(valid: name, gamma, beta; other lattices: "
        r"double_chain\(k2, m2, kappa\), strip\(rows, beta\)\)",
    ),
    Case(
        "configuration",
        "a swept lattice point out of range",
        "`[lattice] gamma = {values = [-0.3, 0.1]}`",
        _config("[lattice]\ngamma = {values = [-0.3, 0.1]}\n"),
        r"lattice gamma must be finite and > -1/4.*got -0\.3",
    ),
    Case(
        "configuration",
        "two swept lattice parameters",
        "`[lattice] gamma = {values = [0.1]}`, `beta = {values = [2.0]}`",
        _config("[lattice]\ngamma = {values = [0.1]}\nbeta = {values = [2.0]}\n"),
        r"at most one of gamma, beta may be a grid",
    ),
    Case(
        "configuration",
        "a speed below the lattice's low-speed limit",
        "`[lattice] gamma = 0.1`, `[grid.v] start = 0.01`",
        _config("[lattice]\ngamma = 0.1\n[grid.v]\nstart = 0.01\nstop = 0.5\nstep = 0.01\n"),
        r"grid\.v = 0\.01 is below the low-speed limit 0\.0236643 of chain\(gamma=0\.1, beta=1\)",
    ),
    Case(
        "configuration",
        "a strip without its rows",
        '`[lattice] name = "strip"`',
        _config('[lattice]\nname = "strip"\n'),
        r"lattice: strip needs rows \(rows must be an integer with 1 <= rows <= 20\)",
    ),
    Case(
        "configuration",
        "a strip's rows out of range",
        '`[lattice] name = "strip"`, `rows = 0`',
        _config('[lattice]\nname = "strip"\nrows = 0\n'),
        r"strip rows must be an integer with 1 <= rows <= 20; got 0",
    ),
    Case(
        "configuration",
        "a key of another lattice",
        '`[lattice] name = "strip"`, `rows = 3`, `gamma = 0.1`',
        _config('[lattice]\nname = "strip"\nrows = 3\ngamma = 0.1\n'),
        r"lattice: unknown keys \['gamma'\] for strip \(valid: name, rows, beta; other lattices: "
        r"chain\(gamma, beta\), double_chain\(k2, m2, kappa\)\)",
    ),
    Case(
        "configuration",
        "an unknown store for the cubes",
        '`[output] store = "hdf4"`',
        _config('[output]\nstore = "hdf4"\n'),
        r"output.store must be one of \['netcdf', 'zarr'\]; got 'hdf4'",
    ),
    Case(
        "configuration",
        "an empty list of criteria",
        "`criteria = []`",
        _config("criteria = []\n"),
        r"criteria = \[\] names no criterion",
    ),
    Case(
        "command line",
        "an output directory that is a file",
        "`--output-dir afile`",
        _file_as_output_dir,
        r"--output-dir DIR/afile is a file, not a directory",
    ),
    Case(
        "command line",
        "--threads with another scheduler",
        "`--threads 2 --processes 2`",
        lambda tmp: _cli(
            [
                "run",
                "--config",
                "quick",
                "--output-dir",
                str(tmp / "o"),
                "--threads",
                "2",
                "--processes",
                "2",
            ],
            tmp,
        ),
        r"threads cannot be combined with processes",
    ),
    Case(
        "command line",
        "`atlas query` at a speed outside (0, 1)",
        "`atlas query --v 1.5`",
        lambda tmp: _cli(["query", "--v", "1.5", "--exact"], tmp),
        r"v = 1.5 is at or above the top speed 0\.9999 of chain\(gamma=0, beta=1\) .*supported: "
        r"0.005 <= v < 0\.9999",
    ),
    Case(
        "command line",
        "`atlas query` closer to the sound speed than the lattice's top speed",
        "`atlas query --v 0.99999999999 --exact`",
        lambda tmp: _quiet_cli(["query", "--v", "0.99999999999", "--tau", "1", "--exact"], tmp),
        r"v = 0\.99999999999 is at or above the top speed 0\.9999 of chain\(gamma=0, beta=1\) "
        r"\(between it and the band's edge 1 the solver cannot meet its 1e-6 accuracy\)",
    ),
    Case(
        "command line",
        "`atlas query` with an unknown load case",
        "`--load nosuch`",
        lambda tmp: _cli(["query", "--v", "0.3", "--tau", "1", "--load", "nosuch", "--exact"], tmp),
        r"load must be one of \[",
    ),
    Case(
        "command line",
        "`atlas query` off the cube's parameter grid",
        "`--tau 30` (no --exact)",
        _query_off_the_grid,
        r"tau = 30 is outside the cube's grid .*DIR/cubes/incubation\.nc.*--exact",
    ),
    Case(
        "command line",
        "`atlas query` without the cube",
        "`--cube-dir` without incubation.nc",
        lambda tmp: _cli(["query", "--v", "0.3", "--tau", "1", "--cube-dir", str(tmp)], tmp),
        r"no cube DIR/incubation\.nc: build it with 'atlas run --output-dir DIR' or ask with "
        r"--exact",
    ),
    Case(
        "command line",
        "`atlas fit` on a CSV without data rows",
        "a header only",
        _csv("speed,force\n"),
        r"data\.csv has a header but no data rows",
    ),
    Case(
        "command line",
        "`atlas fit` on a CSV without the force column",
        "`speed,frc`",
        _csv("speed,frc\n0.3,1\n"),
        r"missing column 'force'",
    ),
    Case(
        "command line",
        "`atlas fit` to a negative force",
        "`0.3,-1`",
        _csv("speed,force\n0.3,-1\n0.5,2\n0.7,3\n"),
        r"force must be finite and > 0",
    ),
    Case(
        "command line",
        "`atlas fit` of an unknown criterion",
        "`--criterion nosuch`",
        _csv("speed,force\n0.3,1\n0.5,2\n0.7,3\n", "--criterion", "nosuch"),
        r"unknown criterion 'nosuch'",
    ),
    Case(
        "command line",
        "`atlas fit` of a load component the lattice does not have",
        "`--lattice 'double_chain(k2=4)' --component chain3`",
        _csv(
            "speed,force\n0.3,1\n0.5,2\n0.7,3\n",
            "--lattice",
            "double_chain(k2=4)",
            "--component",
            "chain3",
        ),
        r"component must be one of \['chain1', 'chain2'\] for double_chain\(k2=4, m2=1, "
        r"kappa=1\); got 'chain3'",
    ),
    Case(
        "command line",
        "`atlas fit --component` on a lattice with one force",
        "`--component chain1` on Slepyan's chain",
        _csv("speed,force\n0.3,1\n0.5,2\n0.7,3\n", "--component", "chain1"),
        r"component is for a lattice with several forces; chain\(gamma=0, beta=1\) has one",
    ),
    Case(
        "command line",
        "a plug-in criterion that raises",
        "`evaluate` divides by zero",
        _plugin_that_raises,
        r"criterion 'boom' \(DIR/boom\.py\).*ZeroDivisionError.*boom\.py:13.*--traceback",
        exit=1,
    ),
    Case(
        "command line",
        "a full disk",
        "ENOSPC on every write",
        _disk_full,
        r"No space left on device.*DIR/cubes/admissibility\.nc",
        exit=1,
    ),
    Case(
        "command line",
        "`atlas fit --plot` into a folder that cannot be written",
        "`--plot afile/fit.png`",
        _plot_into_a_file,
        r"--plot DIR/afile/fit\.png: DIR/afile is a file, not a directory",
    ),
    Case(
        "command line",
        "the reader of stdout leaves early",
        "`atlas config | head -c 10`",
        _pipe_closed_early,
        r"^\(nothing on stderr\)$",
        exit=0,
    ),
    Case(
        "command line",
        "`atlas fit` on a CSV with a NaN",
        "`0.4,nan` on line 3",
        _csv("speed,force\n0.3,1.0\n0.4,nan\n0.5,2\n"),
        r"data\.csv, line 3: force = 'nan' is not a finite number",
    ),
    Case(
        "command line",
        "`atlas fit` on a CSV saved with a UTF-8 byte-order mark",
        "BOM + `speed,frc`",
        lambda tmp: _csv("\ufeffspeed,frc\n0.3,1\n")(tmp),
        r"missing column 'force' \(header \['speed', 'frc'\]\)",
    ),
    Case(
        "command line",
        "`atlas fit` on repeated rows",
        "`0.3,1.0` twice",
        _fit_report("speed,force\n0.3,1.0\n0.3,1.0\n0.5,1.2\n0.6,1.3\n", line="repeat"),
        r"1 point\(s\) repeat another point exactly \(same speed, force\): each counts as a "
        r"separate measurement",
        exit=0,
    ),
    Case(
        "command line",
        "Ctrl-C (SIGINT) during a run",
        "Ctrl-C",
        _ctrl_c_during_a_run,
        r"^atlas: interrupted; previous outputs intact$",
    ),
    Case(
        "command line",
        "an option the command does not take",
        "`atlas query --v 0.3 --d 2`",
        lambda tmp: _usage(["query", "--v", "0.3", "--d", "2"], tmp),
        r"^atlas: error: atlas query: unrecognized arguments: --d 2; other criterion "
        r"parameters go as --param KEY=VALUE \(atlas query --help lists the options\)$",
    ),
    Case(
        "command line",
        "a prefix of an option (`--p` for `--param`)",
        "`atlas query --v 0.3 --p 3`",
        lambda tmp: _usage(["query", "--v", "0.3", "--p", "3"], tmp),
        r"^atlas: error: atlas query: unrecognized arguments: --p 3; other criterion "
        r"parameters go as --param KEY=VALUE \(atlas query --help lists the options\)$",
    ),
    Case(
        "command line",
        "an option without its value",
        "`atlas query --v`",
        lambda tmp: _usage(["query", "--v"], tmp),
        r"^atlas: error: atlas query: argument --v: expected one argument",
    ),
    Case(
        "command line",
        "an option's value that is not a number",
        "`atlas query --v 0.3 --tau x`",
        lambda tmp: _usage(["query", "--v", "0.3", "--tau", "x"], tmp),
        r"^atlas: error: atlas query: argument --tau: invalid float value: 'x'",
    ),
    Case(
        "command line",
        "an unknown command",
        "`atlas frob`",
        lambda tmp: _usage(["frob"], tmp),
        r"^atlas: error: argument COMMAND: invalid choice: 'frob' \(choose from 'run',",
    ),
    Case(
        "command line",
        "`atlas simulate` of an unknown criterion",
        "`--criterion nosuch`",
        lambda tmp: _cli(["simulate", "--criterion", "nosuch", "--force", "2"], tmp),
        r"unknown criterion 'nosuch'; built-in: \[",
    ),
    Case(
        "command line",
        "`atlas simulate` with a parameter the criterion does not take",
        "`--tau 1` for brittle",
        lambda tmp: _cli(["simulate", "--tau", "1", "--force", "2"], tmp),
        r"criterion 'brittle' takes no parameters; got \['--tau'\]",
    ),
    Case(
        "command line",
        "`atlas simulate` with a parameter out of range",
        "`--criterion incubation --tau 0`",
        lambda tmp: _cli(
            ["simulate", "--criterion", "incubation", "--tau", "0", "--force", "2"], tmp
        ),
        r"tau = 0.0 is outside the valid range tau in \(0, inf\)",
    ),
    Case(
        "command line",
        "`atlas simulate` at a target speed at or above c",
        "`--speed 1.2`",
        lambda tmp: _cli(["simulate", "--speed", "1.2"], tmp),
        r"--speed = 1.2 is at or above the top speed 0.9999 of chain\(gamma=0, beta=1\)",
    ),
    Case(
        "command line",
        "`atlas simulate` of an unknown lattice",
        "`--lattice nosuch`",
        lambda tmp: _cli(["simulate", "--lattice", "nosuch", "--force", "2"], tmp),
        r"--lattice: lattice name must be one of \['chain', 'double_chain', 'strip'",
    ),
    Case(
        "command line",
        "`atlas simulate` with a lattice that is not name(parameter=number, ...)",
        "`--lattice 'chain(gamma=x)'`",
        lambda tmp: _cli(["simulate", "--lattice", "chain(gamma=x)", "--force", "2"], tmp),
        r"--lattice 'chain\(gamma=x\)': 'gamma=x' is not parameter=number",
    ),
    Case(
        "command line",
        "`atlas simulate` with a parameter the lattice does not have",
        "`--lattice 'chain(delta=1)'`",
        lambda tmp: _cli(["simulate", "--lattice", "chain(delta=1)", "--force", "2"], tmp),
        r"--lattice: unknown keys \['delta'\] for chain \(valid: name, gamma, beta",
    ),
    Case(
        "command line",
        "`atlas simulate` from the steady state of a lattice without steady starts",
        "`--lattice 'strip(rows=3)' --speed 0.5 --start steady`",
        lambda tmp: _cli(
            ["simulate", "--lattice", "strip(rows=3)", "--speed", "0.5", "--start", "steady"], tmp
        ),
        r"--start steady: the steady starts are the chain family's .*strip\(rows=3, beta=1\) "
        r"runs from rest",
    ),
    Case(
        "command line",
        "`atlas simulate` from the steady state without its speed",
        "`--start steady --force 2`",
        lambda tmp: _cli(["simulate", "--start", "steady", "--force", "2"], tmp),
        r"--start steady needs --speed",
    ),
    Case(
        "command line",
        "`atlas simulate` with a force out of range",
        "`--force -1`",
        lambda tmp: _cli(["simulate", "--force", "-1"], tmp),
        r"force=-1.0 out of range: valid \[0.0, 1000000.0\]",
    ),
    Case(
        "command line",
        "`atlas simulate` writing to a file that is not a cube",
        "`--output run.txt`",
        lambda tmp: _cli(["simulate", "--force", "2", "--output", str(tmp / "run.txt")], tmp),
        r"--output DIR/run.txt: the name must end in .nc \(NetCDF\) or .zarr \(Zarr\)",
    ),
    Case(
        "cubes",
        "a missing input cube",
        "`atlas stage incubation` before `profiles`",
        _stage_with_cube("missing"),
        r"does not exist: run stage 'profiles' first",
    ),
    Case(
        "cubes",
        "a truncated input cube",
        "profiles.nc cut short",
        _stage_with_cube("truncated"),
        r"cannot read DIR/cubes/profiles\.nc .*rebuild it with `atlas stage profiles",
    ),
    Case(
        "cubes",
        "a cube from another configuration",
        "tiny cubes, default --config",
        _stage_with_cube("other_config"),
        r"grid 'v' .* differs from the configuration",
    ),
    Case(
        "cubes",
        "`atlas info` on a directory",
        "`atlas info outputs/`",
        _info_on("dir"),
        r"is a directory; give one or more cube files",
    ),
    Case(
        "cubes",
        "`atlas info` on a file that is not NetCDF",
        "`atlas info notes.nc`",
        _info_on("text"),
        r"cannot read DIR/notes\.nc as NetCDF",
    ),
    Case(
        "Python API",
        "a speed given as a string",
        '`atlas.psi("0.3", 1.0)`',
        _api(lambda: atlas.psi("0.3", 1.0)),
        r"^ValueError: v must be a real number",
    ),
    Case(
        "Python API",
        "NaN",
        "`atlas.energy_ratio(float('nan'))`",
        _api(lambda: atlas.energy_ratio(math.nan)),
        r"v = nan is not a positive finite speed \(units of v_c\) of chain\(gamma=0, beta=1\)",
    ),
    Case(
        "Python API",
        "an unsorted speed grid",
        "`atlas.admissible_intervals([1, 0], [0.2, 0.1])`",
        _api(lambda: atlas.admissible_intervals([1, 0], [0.2, 0.1])),
        r"v must be strictly increasing",
    ),
    Case(
        "Python API",
        "mismatched arrays",
        "`atlas.admissible_intervals([1, 0, 1], [0.1, 0.2])`",
        _api(lambda: atlas.admissible_intervals([1, 0, 1], [0.1, 0.2])),
        r"mask and v must have the same shape",
    ),
    Case(
        "Python API",
        "a 1-D mask where 2-D is needed",
        "`atlas.v_min([1, 0, 1], v)`",
        _api(lambda: atlas.v_min([1, 0, 1], [0.1, 0.2, 0.3])),
        r"mask2d must be a 2-D",
    ),
    Case(
        "Python API",
        "a window longer than the samples",
        "`atlas.psi(0.7, 100.0)`",
        _api(lambda: atlas.psi(0.7, 100.0)),
        r"v\*tau must be <= 50",
    ),
    Case(
        "Python API",
        "a negative tau in *_from_samples",
        "`incubation_from_samples(s, -1.0)`",
        _api(lambda: incubation_from_samples(_samples(), -1.0)),
        r"tau must be finite and > 0",
    ),
    Case(
        "Python API",
        "a NaN D in *_from_samples",
        "`tuler_butcher_from_samples(s, nan)`",
        _api(lambda: tuler_butcher_from_samples(_samples(), math.nan)),
        r"D must be finite",
    ),
    Case(
        "Python API",
        "a step <= 0",
        "`samples_from_state(state, step=0.0)`",
        _api(lambda: samples_from_state(atlas.steady_state(0.3), 0.0)),
        r"^ValueError: step must be finite and > 0",
    ),
    Case(
        "Python API",
        "several speeds where one is solved",
        "`atlas.steady_state([0.3, 0.5])`",
        _api(lambda: atlas.steady_state([0.3, 0.5])),
        r"v must be a single speed",
    ),
    Case(
        "Python API",
        "a bad numerical setting",
        "`atlas.Resolution(order=0)`",
        _api(lambda: atlas.Resolution(order=0)),
        r"resolution\.order must be an integer >= 1",
    ),
    Case(
        "Python API",
        "a speed below the low-speed limit MIN_SPEED",
        "`atlas.energy_ratio(0.001)`",
        _api(lambda: atlas.energy_ratio(0.001)),
        r"v = 0\.001 is below the low-speed limit 0\.005 of chain\(gamma=0, beta=1\).*supported: "
        r"0\.005 <= v < 0\.9999",
    ),
    Case(
        "Python API",
        "an unstable lattice",
        "`atlas.chain(gamma=-0.3)`",
        _api(lambda: atlas.chain(gamma=-0.3)),
        r"lattice gamma must be finite and > -1/4",
    ),
    Case(
        "Python API",
        "a speed at or above the lattice's top speed",
        "`atlas.force_ratio(0.8, lattice=atlas.chain(-0.1, 2))`",
        _api(lambda: atlas.force_ratio(0.8, lattice=atlas.chain(-0.1, 2.0))),
        r"v = 0\.8 is at or above the top speed 0\.7694153625 of chain\(gamma=-0\.1, beta=2\) "
        r"\(no steady state at or above the long-wave speed c",
    ),
    Case(
        "Python API",
        "a speed in a band without a steady state",
        "`atlas.steady_state(0.42, lattice=BandedChain())` (tests/lattices/banded_lattice.py: "
        "a plug-in with the band (0.4, 0.45))",
        _api(lambda: atlas.steady_state(0.42, lattice=_banded())),
        r"v = 0\.42 lies in the band test band \(0\.4, 0\.45\) of banded_chain\(gamma=0, "
        r"beta=1\) where no steady state exists \(declared for the test: no steady state\)",
    ),
    Case(
        "Python API",
        "a strip's bond stiffness <= 0",
        "`atlas.strip(3, 0.0)`",
        _api(lambda: atlas.strip(3, 0.0)),
        r"strip beta must be finite and > 0",
    ),
    Case(
        "Python API",
        "a double chain's parameter <= 0 or not finite",
        "`atlas.double_chain(k2=0.0)`, `m2=-1`, `kappa=nan`",
        _api(lambda: atlas.double_chain(k2=0.0)),
        r"double_chain k2 must be finite and > 0 \(chain 2's spring stiffness / chain 1's\); "
        r"got 0\.0",
    ),
    Case(
        "Python API",
        "a double chain's speed in its forbidden band",
        "`atlas.profile(0.8, [0.0], lattice=atlas.double_chain(0.5, 1, 1))`",
        _api(lambda: atlas.profile(0.8, [0.0], lattice=atlas.double_chain(0.5, 1, 1))),
        r"v = 0\.8 lies in the band intersonic \(0\.707107, 0\.866025\) of double_chain\(k2=0\.5, "
        r"m2=1, kappa=1\) where no steady state exists",
    ),
    Case(
        "Python API",
        "a double chain's speed at or above its top speed",
        "`atlas.energy_ratio(1.0, atlas.double_chain(0.5, 1, 1))`",
        _api(lambda: atlas.energy_ratio(1.0, atlas.double_chain(0.5, 1, 1))),
        r"v = 1\.0 is at or above the top speed 0\.9999 of double_chain\(k2=0\.5, m2=1, "
        r"kappa=1\)",
    ),
    Case(
        "Python API",
        "a double chain's speed below its low-speed limit",
        "`atlas.profile(0.01, [0.0], lattice=atlas.double_chain(0.5, 1, 1))`",
        _api(lambda: atlas.profile(0.01, [0.0], lattice=atlas.double_chain(0.5, 1, 1))),
        r"v = 0\.01 is below the low-speed limit 0\.0141421 of double_chain",
    ),
    Case(
        "Python API",
        "a component the lattice does not have",
        '`atlas.displacement(0.5, [0.0], "row3", lattice=atlas.strip(2))`',
        _api(lambda: atlas.displacement(0.5, [0.0], "row3", lattice=atlas.strip(2))),
        r"component must be one of \['row1', 'row2'\] or a position 1\.\.\.2 of strip",
    ),
    Case(
        "Python API",
        "a lattice that is not a Lattice",
        '`atlas.tip_slope(0.3, lattice="chain")`',
        _api(lambda: atlas.tip_slope(0.3, lattice="chain")),
        r"lattice must be an atlas\.lattices\.base\.Lattice",
    ),
    Case(
        "Python API",
        "an overstretch exponent below 1",
        "`atlas.lambda_generalised(0.3, 0.1, 0.5)`",
        _api(lambda: atlas.lambda_generalised(0.3, 0.1, 0.5)),
        r"p must be finite and >= 1",
    ),
    Case(
        "Python API",
        "a structural window beyond the samples",
        "`atlas.psi_structural(0.7, 40.0, 30.0)`",
        _api(lambda: atlas.psi_structural(0.7, 40.0, 30.0)),
        r"v\*tau \+ d must stay <= 50",
    ),
    Case(
        "Python API",
        "a query of an unknown criterion",
        '`atlas.query(0.3, "nosuch")`',
        _api(lambda: atlas.query(0.3, "nosuch")),
        r"unknown criterion 'nosuch'",
    ),
    Case(
        "Python API",
        "a derivative order out of range",
        "`atlas.profile(0.3, 0.0, derivative=3)`",
        _api(lambda: atlas.profile(0.3, 0.0, derivative=3)),
        r"derivative must be one of",
    ),
    Case(
        "Python API",
        "a steady state's derivative order out of range",
        "`atlas.steady_state(0.3).w(0.0, 3)`",
        _api(lambda: atlas.steady_state(0.3).w(0.0, 3)),
        r"derivative must be one of \(0, 1, 2\); got 3",
    ),
    Case(
        "Python API",
        "a uniform grid with a step <= 0",
        "`atlas.steady_state(0.3).w_uniform(0.0, 0.0, 10)`",
        _api(lambda: atlas.steady_state(0.3).w_uniform(0.0, 0.0, 10)),
        r"step must be a finite number > 0 \(lattice spacings\), got 0\.0",
    ),
    Case(
        "Python API",
        "a uniform grid of no points",
        "`atlas.steady_state(0.3).integral_uniform(0.0, 0.5, 0)`",
        _api(lambda: atlas.steady_state(0.3).integral_uniform(0.0, 0.5, 0)),
        r"n must be an integer >= 1 \(the number of points\), got 0",
    ),
    Case(
        "Python API",
        "a speed between the lattice's top speed and c",
        "`atlas.psi(0.99999999999, 1.0)`",
        _api(lambda: atlas.psi(0.99999999999, 1.0)),
        r"v = 0\.99999999999 is at or above the top speed 0\.9999 of chain\(gamma=0, beta=1\)",
    ),
    Case(
        "Python API",
        "`atlas.query` with no cube directory",
        "`atlas.query(0.3, tau=1.0)`, no cubes",
        _query_without_cubes,
        r"no cube DIR/incubation\.nc: build it with `atlas run --output-dir DIR`, or solve "
        r"exactly \(exact=True\)",
    ),
]


def _run(case: Case, tmp: Path) -> tuple[int | None, str]:
    status, msg = case.run(tmp)
    msg = msg.replace(str(tmp), "DIR")
    msg = re.sub(r"\S*/\.venv/\S*", "...", msg)
    return status, msg


def render(rows: list[tuple[Case, int | None, str]]) -> str:
    out = [
        "# Bad input and what the user sees",
        "",
        "Generated by `tests/test_bad_input.py` from the cases it runs (regenerate with",
        "`.venv/bin/python tests/test_bad_input.py`). Every message is one line; the command",
        "line exits with status 2 for bad input (1 for a failure of the machine or the",
        "numerics, 130 after Ctrl-C) and writes nothing; the Python API raises `ValueError`",
        "naming the argument (or `atlas.SolverError` / `atlas.AccuracyError`). Paths print as",
        "`DIR/...`.",
        "",
    ]
    group = None
    for case, status, msg in rows:
        if case.group != group:
            group = case.group
            out += [
                f"## {group}",
                "",
                "| bad input | given as | exit | what the user sees |",
                "| --- | --- | --- | --- |",
            ]
        code = "" if status is None else str(status)
        text = msg.replace("|", "\\|")
        # double backticks: the messages themselves quote commands in backticks
        out.append(
            f"| {case.what} | {case.how.replace('|', chr(92) + '|')} | {code} | `` {text} `` |"
        )
        nxt = rows.index((case, status, msg)) + 1
        if nxt == len(rows) or rows[nxt][0].group != group:
            out.append("")
    return "\n".join(out)


def all_rows(tmp: Path) -> list[tuple[Case, int | None, str]]:
    rows = []
    for i, case in enumerate(CASES):
        d = tmp / f"case{i:02d}"
        d.mkdir(parents=True, exist_ok=True)
        rows.append((case, *_run(case, d)))
    return rows


@pytest.fixture(scope="module")
def rows(tmp_path_factory):
    return all_rows(tmp_path_factory.getbasetemp() / "bad_input")


@pytest.mark.parametrize("i", range(len(CASES)), ids=[c.what for c in CASES])
def test_each_bad_input_gives_its_message(rows, i):
    case, status, msg = rows[i]
    assert re.search(case.expect, msg), msg
    assert "\n" not in msg and "Traceback" not in msg
    if case.group != "Python API":
        want = case.exit if case.exit is not None else (130 if "Ctrl-C" in case.how else 2)
        assert status == want


def test_docs_bad_input_md_is_generated_from_these_cases(rows):
    text = render(rows)
    assert DOC.is_file() and DOC.read_text() == text, (
        "docs/bad_input.md is stale: run .venv/bin/python tests/test_bad_input.py"
    )


def test_every_row_is_a_distinct_kind_of_input():
    kinds = [c.what for c in CASES]
    assert len(kinds) == len(set(kinds)) >= 30
    assert np.all([c.expect for c in CASES])


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        text = render(all_rows(Path(d) / "bad_input"))
    DOC.write_text(text)
    print(f"wrote {DOC}")

"""Output into a pipe whose reader has gone (``atlas config | head``) ends nothing early.

Each command runs as its own process with stdout (and, for the commands that report on stderr,
stderr too) the write end of a pipe whose read end is closed before the command starts: every
write meets EPIPE, deterministically (``| head`` closes at a moment that races with the
writer). The command must exit 0 with nothing on stderr (no BrokenPipeError traceback, no
"Exception ignored"), and do everything else it does: a run writes its cubes, ``fit --plot``
its figure, ``simulate --output`` its file, ``figures`` its images. Every subcommand that
prints more than a few lines is here, and the help of every subcommand.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from atlas.cli.commands import _parser

ATLAS = str(Path(sys.executable).with_name("atlas"))

TINY = """
criteria = ["incubation"]
loads = ["remote_point_force"]
[grid.v]
values = [0.3, 0.5]
[grid.eta]
start = -4.0
stop = 8.0
step = 0.25
[grid.tau]
values = [1.0, 2.0]
[numerics]
ahead_extent = 20.0
"""

DATA = "speed,force\n0.3,1.9\n0.4,2.0\n0.5,2.2\n0.6,2.5\n"


def _closed(args, cwd: Path, *, stderr_too: bool = False) -> subprocess.CompletedProcess:
    """``atlas *args`` with stdout (and stderr if ``stderr_too``) into a pipe nobody reads."""
    r, w = os.pipe()
    os.close(r)
    try:
        return subprocess.run(
            [ATLAS, *map(str, args)],
            stdout=w,
            stderr=w if stderr_too else subprocess.PIPE,
            text=True,
            cwd=cwd,
            timeout=300,
            env=dict(os.environ, MPLBACKEND="Agg", MPLCONFIGDIR=str(cwd / "mpl")),
        )
    finally:
        os.close(w)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A tiny atlas built by ``atlas run`` whose stdout and stderr both go into a closed pipe
    (``atlas run 2>&1 | head -1``): it must still build every cube."""
    root = tmp_path_factory.mktemp("closed_pipe")
    cfg = root / "tiny.toml"
    cfg.write_text(TINY)
    out = root / "out"
    done = _closed(["run", "--config", cfg, "--output-dir", out, "--serial"], root, stderr_too=True)
    return root, out, done


def test_a_run_whose_output_nobody_reads_builds_every_cube(built):
    _, out, done = built
    assert done.returncode == 0
    for stage in ("profiles", "incubation", "admissibility"):
        assert (out / f"{stage}.nc").is_file(), stage


def _commands(root: Path, out: Path) -> dict[str, list]:
    (root / "data.csv").write_text(DATA)
    return {
        "config": ["config"],
        "config-quick": ["config", "--config", "quick"],
        "list-criteria": ["list-criteria"],
        "list-criteria-make": ["list-criteria", "--make"],
        "info": ["info", out / "profiles.nc", out / "incubation.nc"],
        "query": ["query", "--v", 0.3, "--tau", 1.5, "--cube-dir", out],
        "query-exact": ["query", "--v", 0.4, "--tau", 1.0, "--exact"],
        "fit": ["fit", root / "data.csv"],
    }


@pytest.mark.parametrize(
    "name",
    [
        "config",
        "config-quick",
        "list-criteria",
        "list-criteria-make",
        "info",
        "query",
        "query-exact",
        "fit",
    ],
)
def test_printing_into_a_closed_pipe_exits_0_quietly(built, name):
    root, out, _ = built
    done = _closed(_commands(root, out)[name], root)
    assert (done.returncode, done.stderr) == (0, "")


def test_fit_into_a_closed_pipe_still_draws_its_figure(built):
    root, out, _ = built
    (root / "data.csv").write_text(DATA)
    fig = root / "fit.png"
    done = _closed(["fit", root / "data.csv", "--plot", fig], root)
    assert (done.returncode, done.stderr) == (0, "")
    assert fig.is_file() and fig.stat().st_size > 1000


def test_simulate_into_a_closed_pipe_still_writes_its_run(built):
    root, _, _ = built
    path = root / "run.nc"
    args = ["simulate", "--speed", 0.5, "--n-masses", 400, "--t-end", 50, "--output", path]
    done = _closed(args, root)
    assert (done.returncode, done.stderr) == (0, "")
    assert path.is_file()


def test_figures_into_a_closed_pipe_still_draws_them(built):
    root, out, _ = built
    done = _closed(["figures", "--output-dir", out, "--only", "admiss"], root, stderr_too=True)
    assert done.returncode == 0
    assert (out / "figures" / "admiss.png").is_file()


@pytest.mark.parametrize("command", [None, *_parser()._subparsers._group_actions[0].choices])
def test_help_into_a_closed_pipe_exits_0_quietly(tmp_path, command):
    done = _closed([*([command] if command else []), "--help"], tmp_path)
    assert (done.returncode, done.stderr) == (0, "")

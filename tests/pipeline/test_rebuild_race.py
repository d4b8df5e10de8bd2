"""Rebuilding stages from cubes on disk, as ``make atlas`` does after a module is edited.

``atlas run --stages ...`` writes each cube in a writer thread while the next stage reads its
inputs from disk, and its figure workers read cubes lazily while cubes are written. HDF5 (as
the netCDF4 wheels build it) is not thread-safe, so every NetCDF call of the package goes
through ``atlas.cubes.io`` under one lock. These tests run that path for real: every subset of
criterion stages that make can plan, under the process pool, the threaded scheduler and
``--serial``, repeated; and with the figures, every plan under one scheduler and the full plan
under all three. Each runs in a subprocess, so a crash
inside HDF5 (SIGSEGV, SIGBUS) is a failed test, not a dead test session.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).parents[1]
SCRIPTS = HERE / "scripts"

#: four speeds, two values per parameter: each rebuild takes a fraction of a second, so the
#: matrix exercises the overlap of writes and reads many times
TINY = """
[grid.v]
values = [0.1, 0.3, 0.5, 0.7]
[grid.eta]
start = -10.0
stop = 20.0
step = 0.0625
[grid.tau]
values = [0.5, 1.0]
[grid.D]
values = [0.05, 0.1]
[grid.p]
values = [1.5, 2.0]
[grid.d]
values = [0.25, 0.5]
[numerics]
chunk_v = 2
"""


def _python(*args, timeout=600):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run(
        [sys.executable, *map(str, args)], capture_output=True, text=True, timeout=timeout, env=env
    )


def _built(tmp_path_factory, criteria: list[str] | None) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("rebuild")
    config = root / "tiny.toml"
    extra = "" if criteria is None else f"criteria = {criteria!r}\n".replace("'", '"')
    config.write_text(extra + TINY)
    out = root / "out"
    done = _python("-m", "atlas.cli", "run", "--config", config, "--output-dir", out, "--serial")
    assert done.returncode == 0, done.stderr[-2000:]
    return config, out


@pytest.fixture(scope="module")
def tiny_atlas(tmp_path_factory):
    """The tiny atlas with every built-in criterion cube, built once."""
    return _built(tmp_path_factory, None)


@pytest.fixture(scope="module")
def tiny_atlas_two(tmp_path_factory):
    """The tiny atlas with the IT and TB cubes only (fewer figures per rebuild)."""
    return _built(tmp_path_factory, ["incubation", "tuler_butcher"])


def test_hdf5_calls_from_three_threads_do_not_crash(tmp_path):
    """One writer and two reader threads through atlas.cubes.io's path (the same script without the
    lock crashed with SIGSEGV or SIGBUS in each of the runs tried while writing this test)."""
    done = _python(SCRIPTS / "hdf5_hammer.py", tmp_path, timeout=120)
    assert done.returncode == 0, (done.returncode, done.stderr[-2000:])


def _assert_runs(done, expected_runs: int) -> None:
    assert done.returncode == 0, (done.returncode, done.stderr[-3000:])
    assert done.stdout.strip().splitlines()[-1] == f"{expected_runs} runs"


@pytest.mark.slow
@pytest.mark.parametrize("scheduler", ["processes", "threads", "serial"])
def test_every_plannable_rebuild_from_disk(tiny_atlas, scheduler):
    """Every subset of the four criterion cubes plus admissibility (16 plans), twice each."""
    config, out = tiny_atlas
    done = _python(SCRIPTS / "rebuild_driver.py", config, out, scheduler, 2, 0)
    _assert_runs(done, 32)


#: the plans of the two-criterion atlas rebuilt with ``--figures``, per scheduler: the full plan
#: (both criterion cubes and the summary rewritten while the figure workers read: the most
#: overlap) under every scheduler, and each smaller plan under one scheduler, so that every plan
#: and every scheduler runs. Each run draws all the figures (~8 CPU s), so the full product
#: (4 plans x 3 schedulers) would cost twice as much and add no other overlap.
TWO = ["incubation", "tuler_butcher"]
FIGURE_PLANS = {
    "processes": [[], TWO],
    "threads": [["incubation"], TWO],
    "serial": [["tuler_butcher"], TWO],
}


def test_the_figure_plans_cover_every_plan_and_scheduler():
    every = [[], ["incubation"], ["tuler_butcher"], TWO]
    covered = [plan for plans in FIGURE_PLANS.values() for plan in plans]
    assert all(plan in covered for plan in every) and all(p in every for p in covered)
    assert set(FIGURE_PLANS) == {"processes", "threads", "serial"}
    assert all(TWO in plans for plans in FIGURE_PLANS.values())


@pytest.mark.slow
@pytest.mark.parametrize("scheduler", ["processes", "threads", "serial"])
def test_every_plannable_rebuild_with_figures(tiny_atlas_two, scheduler):
    """The same with ``--figures`` (cubes read lazily by the figure workers while the writer
    thread writes), on the two-criterion atlas: the plans of ``FIGURE_PLANS``."""
    config, out = tiny_atlas_two
    plans = FIGURE_PLANS[scheduler]
    done = _python(SCRIPTS / "rebuild_driver.py", config, out, scheduler, 1, 1, json.dumps(plans))
    _assert_runs(done, len(plans))

"""Benchmark of the test suite: ``make test`` (2 pytest workers), before and after, one run each
(many minutes: only with ``--long``)."""

from __future__ import annotations

import shutil

from benchmarks.harness import Bench, benchmark
from benchmarks.stages import _venv


def make_test_argv(tree) -> list[str]:
    """``make test`` of ``tree`` on this checkout's virtual environment, set-up excluded."""
    venv = _venv()
    make = shutil.which("make") or "make"
    return [make, "-C", str(tree.root), "-o", f"{venv}/.installed", "test", f"VENV={venv}"]


@benchmark("make_test", long=True)
def make_test(b: Bench) -> None:
    """``make test`` (pytest with 2 xdist workers, --mpl), before and after, one run each."""
    res = b.pair.command(make_test_argv, 1, timeout=3 * 3600)
    for clock, basis in (("wall_s", "wall"), ("cpu_s", "CPU, user + system")):
        before = None if res["before"] is None else [r[clock] for r in res["before"]]
        after = [r[clock] for r in res["after"]]
        # the target: no slower than before
        b.compare("make test, 2 workers", before, after, before[0] if before else None, basis=basis)

"""``make bench`` (``python -m benchmarks``): run the registered benchmarks, write
``outputs/bench/report.{json,md}``.

    python -m benchmarks [--quick] [--long] [--only NAME,...] [--skip NAME,...] [--runs N]
                         [--base REF | --no-base] [--out DIR] [--list]

Speed targets live here, never in timed tests: a missed target is reported, the run never fails
because the machine is slow. ``--quick`` is a smoke run of the benchmarks marked quick (tiny
settings, no before/after), not a measurement.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import time
from pathlib import Path

# One BLAS/OpenMP thread per process: the "one core" figures must not borrow the second core.
# (Set before NumPy is imported; the Makefile exports the same.)
for _k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_k, "1")

from benchmarks import DEFAULT_BASE, TOPICS  # noqa: E402
from benchmarks.harness import REGISTRY, Bench  # noqa: E402
from benchmarks.report import Report, to_markdown  # noqa: E402

__all__ = ["load_topics", "main", "run", "select"]


def load_topics() -> dict:
    """Import every topic module (registering its benchmarks); the registry."""
    for topic in TOPICS:
        importlib.import_module(f"benchmarks.{topic}")
    return REGISTRY


def select(mode: str, only=(), skip=(), long: bool = False) -> list:
    """The benchmarks to run, in registry order: ``only`` (any, long ones included) or every
    one of the mode (``--quick``: those marked quick; long ones only with ``long``), less
    ``skip``. Unknown names are a ValueError naming the valid ones."""
    reg = load_topics()
    bad = sorted((set(only) | set(skip)) - set(reg))
    if bad:
        raise ValueError(f"unknown benchmark(s) {bad}; the benchmarks are {list(reg)}")
    if only:
        chosen = [b for b in reg.values() if b.name in only]
    else:
        chosen = [
            b
            for b in reg.values()
            if (b.quick or mode == "full")
            and (long or not b.long)
            and not (mode == "quick" and b.long)
        ]
    return [b for b in chosen if b.name not in skip]


def _pair(base: str | None, warm: bool):
    """The trees compared: the base commit's export (None: no comparison) and this checkout;
    with ``warm``, each tree's compiled kernels loaded once first (not measured)."""
    from benchmarks.before_after import Pair, base_tree, current_tree, warm_up

    after = current_tree()
    before = base_tree(base) if base else None
    for tree in (before, after):
        if tree is not None and warm:
            warm_up(tree)
    pair = Pair(before, after)
    pair.check()
    return pair


def run(
    mode: str = "full",
    out: Path | str = "outputs/bench",
    runs: int = 5,
    only=(),
    skip=(),
    long: bool = False,
    base: str | None = DEFAULT_BASE,
) -> dict:
    """Run the selected benchmarks; write report.json and report.md to ``out``; the data."""
    if mode not in ("full", "quick"):
        raise ValueError(f"mode must be 'full' or 'quick', got {mode!r}")
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    chosen = select(mode, only, skip, long)
    full = mode == "full"
    pair = _pair(base if full else None, warm=full) if chosen else None
    rep = Report(mode, runs, None if pair is None else pair.describe())
    for name in skip:
        rep.note(f"{name}: skipped (--skip)")
    for bm in chosen:
        t0 = time.perf_counter()
        try:
            bm.func(Bench(bm.name, rep, mode=mode, runs=runs, pair=pair))
        except Exception as exc:  # a broken benchmark is reported, the others still run
            rep.data["errors"][bm.name] = f"{type(exc).__name__}: {exc}"
        print(f"bench: {bm.name} done in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    data = rep.finish()
    from atlas.core.files import atomic_write

    out = Path(out)
    atomic_write(out / "report.json", json.dumps(data, indent=1) + "\n")
    atomic_write(out / "report.md", to_markdown(data) + "\n")
    return data


def _names(text: str) -> tuple[str, ...]:
    return tuple(s for s in text.split(",") if s)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m benchmarks", description=__doc__.split("\n")[0], allow_abbrev=False
    )
    p.add_argument("--quick", action="store_true", help="smoke run of the quick benchmarks")
    p.add_argument("--long", action="store_true", help="also the long ones (sweeps, the suite)")
    p.add_argument("--only", default="", help="comma-separated benchmarks to run")
    p.add_argument("--skip", default="", help="comma-separated benchmarks to skip")
    p.add_argument("--runs", type=int, default=5, help="runs per figure (default 5)")
    p.add_argument("--out", default="outputs/bench", help="output directory (default %(default)s)")
    p.add_argument(
        "--base",
        default=DEFAULT_BASE,
        help="commit measured as 'before' (default: %(default)s, the code before the speed work)",
    )
    p.add_argument("--no-base", action="store_true", help="measure the current code only")
    p.add_argument("--list", action="store_true", help="list the benchmarks and exit")
    a = p.parse_args(argv)
    if a.list:
        for b in load_topics().values():
            flags = ",".join(f for f, on in (("quick", b.quick), ("long", b.long)) if on)
            print(f"{b.name}\t{b.topic}\t{flags or '-'}\t{b.doc}")
        return 0
    try:
        data = run(
            "quick" if a.quick else "full",
            a.out,
            a.runs,
            _names(a.only),
            _names(a.skip),
            a.long,
            None if a.no_base else a.base,
        )
    except ValueError as exc:
        p.error(str(exc))
    print(f"bench: wrote {Path(a.out) / 'report.json'} and report.md", file=sys.stderr)
    for t in (*data["comparisons"], *data["targets"]):
        if t["met"] is False:
            print(f"bench: target missed: {t['name']}", file=sys.stderr)
    for k, v in data["errors"].items():
        print(f"bench: {k} not measured: {v}", file=sys.stderr)
    return 0

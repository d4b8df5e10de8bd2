"""The measuring tools every benchmark uses: statistics, interleaved timing, the registry of
benchmark functions, and the ``Bench`` handle a benchmark writes its figures, ratios and
targets through.

A benchmark is one function of a topic module, registered with ``@benchmark``::

    @benchmark("profile_one", quick=True)
    def profile_one(b: Bench) -> None:
        r = b.interleave({"a": f, "b": g})
        b.figure(a=timing(r["a"]), b=timing(r["b"]))

Nothing here imports the package: a topic module imports ``atlas`` inside its functions, so the
same module runs against the current checkout and against the base checkout of the
before/after comparison (``benchmarks.before_after``).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "Bench",
    "REGISTRY",
    "Benchmark",
    "benchmark",
    "fit_exponent",
    "interleave",
    "loadavg",
    "stats",
    "timed",
    "timing",
]


# ---- statistics --------------------------------------------------------------------------------
def stats(values) -> dict:
    """Median and spread of a sample (quartiles by linear interpolation, min, max, n)."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        raise ValueError("stats of an empty sample")
    q1, med, q3 = np.percentile(x, [25, 50, 75])
    return {
        "median": float(med),
        "q1": float(q1),
        "q3": float(q3),
        "iqr": float(q3 - q1),
        "min": float(x.min()),
        "max": float(x.max()),
        "n": int(x.size),
        "values": [float(v) for v in x],
    }


def timed(func: Callable[[], object]) -> tuple[float, float, object]:
    """(wall s, CPU s of this process, result) of one call."""
    c0, t0 = time.process_time(), time.perf_counter()
    out = func()
    return time.perf_counter() - t0, time.process_time() - c0, out


def interleave(cases: dict[str, Callable[[], object]], runs: int) -> dict[str, dict]:
    """Run the cases A, B, C, A, B, C, ... ``runs`` times: a change of the machine's load hits
    every case alike. Per case: wall and CPU samples, and the last result."""
    res = {k: {"wall": [], "cpu": [], "result": None} for k in cases}
    for _ in range(runs):
        for name, f in cases.items():
            w, c, out = timed(f)
            res[name]["wall"].append(w)
            res[name]["cpu"].append(c)
            res[name]["result"] = out
    return res


def timing(r: dict) -> dict:
    """The statistics of an ``interleave`` entry's wall and CPU samples."""
    return {"wall_s": stats(r["wall"]), "cpu_s": stats(r["cpu"])}


def fit_exponent(n, t) -> float:
    """Slope of log t against log n (least squares): cost ~ n^slope."""
    n, t = np.log(np.asarray(n, float)), np.log(np.asarray(t, float))
    return float(np.polyfit(n, t, 1)[0])


def loadavg() -> list[float]:
    try:
        return [float(x) for x in os.getloadavg()]
    except OSError:  # pragma: no cover - no load average on this platform
        return []


# ---- the registry ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Benchmark:
    """A registered benchmark: its name (the report's figure), its function, the topic module
    it lives in, and when it runs (``quick``: also in the smoke run; ``long``: only with
    ``--long``, it takes many minutes)."""

    name: str
    func: Callable
    topic: str
    quick: bool
    long: bool
    doc: str


#: every registered benchmark by name, in the order the topic modules define them
REGISTRY: dict[str, Benchmark] = {}


def benchmark(name: str, *, quick: bool = False, long: bool = False):
    """Register ``func(b: Bench)`` as the benchmark ``name`` (unique across the topics)."""

    def register(func):
        if name in REGISTRY and REGISTRY[name].func.__qualname__ != func.__qualname__:
            raise ValueError(f"benchmark {name!r} is registered twice")
        topic = func.__module__.rsplit(".", 1)[-1]
        doc = (func.__doc__ or "").strip().split("\n\n")[0]
        REGISTRY[name] = Benchmark(name, func, topic, quick, long, " ".join(doc.split()))
        return func

    return register


# ---- what a benchmark writes through -----------------------------------------------------------
@dataclass
class Bench:
    """The handle a benchmark function gets: its mode and run count, the report it writes to,
    and the before/after comparison (``pair``; None with ``--no-base``)."""

    name: str
    report: object  # benchmarks.report.Report
    mode: str = "full"
    runs: int = 5
    pair: object | None = None  # benchmarks.before_after.Pair
    notes: list = field(default_factory=list)

    @property
    def quick(self) -> bool:
        return self.mode == "quick"

    def pick(self, full, quick):
        """The full or the quick setting of a parameter."""
        return quick if self.quick else full

    def interleave(self, cases: dict[str, Callable[[], object]], runs: int | None = None):
        return interleave(cases, self.runs if runs is None else runs)

    def figure(self, **content) -> None:
        """Add ``content`` to this benchmark's figure (a JSON object of the report)."""
        self.report.figure(self.name, **content)

    def ratio(self, name: str, numerator: float, denominator: float, description: str) -> float:
        return self.report.ratio(name, numerator, denominator, description)

    def target(self, name: str, measured: float, target: float, **kw) -> None:
        """A target of this benchmark measured on the current code only."""
        self.report.target(name, self.name, measured, target, **kw)

    def compare(self, name: str, before, after, target: float | None = None, **kw) -> None:
        """A target (or a plain figure, ``target=None``) measured on the base checkout
        (``before``) and the current code (``after``) in this run; each a sample of values
        from interleaved runs (its median is reported), ``before`` None if not measured."""
        self.report.compare(name, self.name, before, after, target, **kw)

    def note(self, text: str) -> None:
        self.report.note(f"{self.name}: {text}")

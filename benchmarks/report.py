"""The benchmark report: figures, ratios, targets and the before/after comparisons, written as
``report.json`` (everything, with the raw samples) and ``report.md`` (the tables)."""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import re
import time
from pathlib import Path

import numpy as np

from benchmarks.harness import loadavg, stats

__all__ = ["SCHEMA", "Report", "machine_info", "to_markdown"]

SCHEMA = "atlas-bench/2"


def machine_info() -> dict:
    """CPU model, logical and usable CPUs, memory, platform and library versions."""
    import scipy

    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:  # pragma: no cover - not Linux
        pass
    mem = None
    try:
        m = re.search(r"MemTotal:\s+(\d+) kB", Path("/proc/meminfo").read_text())
        mem = int(m.group(1)) * 1024 if m else None
    except OSError:  # pragma: no cover - not Linux
        pass
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        affinity = None
    return {
        "cpu_model": cpu,
        "logical_cpus": os.cpu_count(),
        "cpus_usable": affinity,
        "memory_bytes": mem,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
    }


def _median(sample) -> float | None:
    if sample is None or len(sample) == 0:
        return None
    return float(np.median(np.asarray(sample, dtype=float)))


class Report:
    """Collects figures, ratios, targets, comparisons and notes; ``finish`` returns the data."""

    def __init__(self, mode: str, runs: int, pair: dict | None = None):
        self.data = {
            "schema": SCHEMA,
            "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            "mode": mode,
            "runs": runs,
            "units": "seconds (wall: perf_counter; cpu: process_time of the measuring process, "
            "or user + system of a command and its children), bytes; physics in lattice "
            "spacing 1, k = M = 1, v_c = 1",
            "machine": machine_info(),
            "trees": pair,
            "loadavg_start": loadavg(),
            "loadavg_end": None,
            "duration_s": None,
            "comparisons": [],
            "figures": {},
            "ratios": {},
            "targets": [],
            "notes": [],
            "errors": {},
        }
        self._t0 = time.perf_counter()

    def figure(self, name: str, **content) -> None:
        self.data["figures"].setdefault(name, {}).update(content)

    def ratio(self, name: str, numerator: float, denominator: float, description: str) -> float:
        value = float(numerator) / float(denominator)
        self.data["ratios"][name] = {
            "value": value,
            "numerator": float(numerator),
            "denominator": float(denominator),
            "description": description,
        }
        return value

    @staticmethod
    def _met(x, target, sense) -> bool | None:
        if x is None or target is None:
            return None
        return bool(x <= target) if sense == "<=" else bool(x >= target)

    def target(
        self,
        name: str,
        figure: str,
        measured: float,
        target: float,
        *,
        sense: str = "<=",
        unit: str = "s",
        basis: str = "wall median",
        measured_cpu: float | None = None,
    ) -> None:
        """A target measured on the current code only."""
        entry = {
            "name": name,
            "figure": figure,
            "target": float(target),
            "sense": sense,
            "unit": unit,
            "measured": float(measured),
            "basis": basis,
            "met": self._met(float(measured), target, sense),
        }
        if measured_cpu is not None:
            entry["measured_cpu"] = float(measured_cpu)
            entry["met_cpu"] = self._met(float(measured_cpu), target, sense)
        self.data["targets"].append(entry)

    def compare(
        self,
        name: str,
        figure: str,
        before,
        after,
        target: float | None = None,
        *,
        sense: str = "<=",
        unit: str = "s",
        basis: str = "wall median",
    ) -> None:
        """A quantity measured on the base tree and on the current one in this run (samples of
        interleaved runs; the medians are compared): before, after, after/before, target."""
        b, a = _median(before), _median(after)
        self.data["comparisons"].append(
            {
                "name": name,
                "figure": figure,
                "unit": unit,
                "basis": basis,
                "before": None if before is None else stats(before),
                "after": stats(after),
                "after_over_before": None if b in (None, 0.0) else a / b,
                "target": None if target is None else float(target),
                "sense": sense,
                "met": self._met(a, target, sense),
            }
        )

    def note(self, text: str) -> None:
        self.data["notes"].append(text)

    def finish(self) -> dict:
        self.data["loadavg_end"] = loadavg()
        self.data["duration_s"] = time.perf_counter() - self._t0
        return self.data


# ---- Markdown ------------------------------------------------------------------------------------
def _fmt(x: float | None, unit: str = "s") -> str:
    if x is None:
        return "not measured"
    if unit == "bytes":
        return f"{x / 1024**2:.0f} MiB"
    if unit == "s":
        return f"{x * 1e3:.2f} ms" if x < 0.1 else f"{x:.2f} s"
    return f"{x:.3g} {unit}" if unit != "1" else f"{x:.3g}"


def _yes(met: bool | None) -> str:
    return "" if met is None else ("yes" if met else "**no**")


def _strip(obj):
    """Figure content without the raw samples and long strings (those stay in the JSON)."""
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if k not in ("values", "description", "what")}
    return obj


def to_markdown(data: dict) -> str:
    m = data["machine"]
    trees = data.get("trees") or {}
    before, after = trees.get("before"), trees.get("after") or {}
    lines = [
        "# Benchmark report (`make bench`)",
        "",
        f"Created {data['created']}, mode `{data['mode']}`, {data['runs']} runs per figure "
        f"(median [quartiles] in the JSON); took {data['duration_s']:.0f} s.",
        "",
        f"Machine: {m['cpu_model']}, {m['logical_cpus']} logical CPUs ({m['cpus_usable']} "
        f"usable), Python {m['python']}, NumPy {m['numpy']}, SciPy {m['scipy']}, "
        f"OMP_NUM_THREADS={m['omp_num_threads']}. Load average (1, 5, 15 min) at start "
        f"{data['loadavg_start']}, at end {data['loadavg_end']}.",
        "",
        "Method: every comparison runs the same measurement on the base commit's code "
        "(before) and on this checkout (after) in fresh processes, interleaved "
        "before, after, after, before, ... in this one run (benchmarks/README.md). On a shared "
        "machine the absolute times carry the other users' load; the ratio after/before is the "
        "figure to trust.",
        "",
        f"Before: {before['commit'] if before else 'not measured (--no-base)'}; after: "
        f"{after.get('commit', '?')}.",
        "",
        f"Units: {data['units']}.",
        "",
        "## Before and after",
        "",
        "| quantity | before | after | after / before | target | met |",
        "|---|---|---|---|---|---|",
    ]
    for c in data["comparisons"]:
        u = c["unit"]
        b = None if c["before"] is None else c["before"]["median"]
        ratio = "" if c["after_over_before"] is None else f"{c['after_over_before']:.3f}"
        tgt = "" if c["target"] is None else f"{c['sense']} {_fmt(c['target'], u)}"
        lines.append(
            f"| {c['name']} ({c['basis']}) | {_fmt(b, u)} | {_fmt(c['after']['median'], u)} | "
            f"{ratio} | {tgt} | {_yes(c['met'])} |"
        )
    lines += [
        "",
        "## Targets on the current code",
        "",
        "| target | measured | limit | met (wall) | met (CPU) |",
        "|---|---|---|---|---|",
    ]
    for t in data["targets"]:
        cpu = "" if "met_cpu" not in t else f"{_yes(t['met_cpu'])} ({_fmt(t['measured_cpu'])})"
        lines.append(
            f"| {t['name']} | {_fmt(t['measured'], t['unit'])} ({t['basis']}) | "
            f"{t['sense']} {_fmt(t['target'], t['unit'])} | {_yes(t['met'])} | {cpu} |"
        )
    missed = [t["name"] for t in (*data["comparisons"], *data["targets"]) if t["met"] is False]
    lines += ["", "Missed: " + ("; ".join(missed) if missed else "none") + ".", ""]
    lines += ["## Ratios (side by side, same process)", "", "| ratio | value | what |"]
    lines += ["|---|---|---|"]
    lines += [f"| {k} | {r['value']:.3g} | {r['description']} |" for k, r in data["ratios"].items()]
    lines += ["", "## Figures", ""]
    for name, fig in data["figures"].items():
        lines += [f"### {name}", "", fig.get("description", ""), ""]
        lines += ["```json", json.dumps(_strip(fig), indent=1), "```", ""]
    if data["notes"]:
        lines += ["## Notes", "", *[f"- {n}" for n in data["notes"]], ""]
    if data["errors"]:
        lines += [
            "## Errors (not measured)",
            "",
            *[f"- {k}: {v}" for k, v in data["errors"].items()],
        ]
        lines.append("")
    return "\n".join(lines)

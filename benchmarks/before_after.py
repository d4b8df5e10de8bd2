"""Before and after in the same run: the base commit's code against the current code.

The base ("before") is an export of a commit (``git archive``, no worktree registered) under
``outputs/bench/base/<sha>/``, made once and reused. Both trees run on this checkout's virtual
environment: a child process gets ``PYTHONPATH=<tree>`` and starts outside any checkout, so
``import atlas`` finds that tree's package before the editable install's finder (which comes
last on ``sys.meta_path``). The benchmark's own code comes from this checkout in both, through a
directory holding only a link to ``benchmarks/``.

A comparison runs the same measurement in a fresh child process per side and round, ordered
before, after, after, before, before, after, ... (ABBA): a drift of the shared machine's load
during the run hits both sides alike, to first order. Two kinds:

- ``Pair.probe(func, rounds, **kwargs)``: ``func(**kwargs)`` (a module-level function of a topic
  module, importing ``atlas`` inside) runs in the child against each tree and returns a
  JSON-able result; the in-process timing (warm-up excluded) is the function's own.
- ``Pair.command(argv, rounds)``: a command (``make atlas``, ``atlas --version``) run in each
  tree; its wall time and the CPU time of it and all its descendants (``RUSAGE_CHILDREN``).
"""

from __future__ import annotations

import contextlib
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Pair", "Tree", "base_tree", "current_tree", "imported_package", "run_child"]

ROOT = Path(__file__).resolve().parents[1]
BENCH_DIR = Path(__file__).resolve().parent
#: one BLAS/OpenMP thread per process, no progress bars, no display: the same for both sides
CHILD_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "MPLBACKEND": "Agg",
    "CI": "1",
}


@dataclass(frozen=True)
class Tree:
    """A source tree the measurements run against: ``label`` ("before", "after"), its root,
    the commit it was exported from (None: this checkout, with its uncommitted changes), and
    the interpreter (this checkout's virtual environment)."""

    label: str
    root: Path
    commit: str | None
    python: Path

    def env(self, *extra_path: Path) -> dict:
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONSTARTUP")}
        env.update(CHILD_ENV)
        env["PYTHONPATH"] = os.pathsep.join(str(p) for p in (*extra_path, self.root))
        env["MPLCONFIGDIR"] = str(_shim() / f"mpl-{self.label}")
        return env

    def probe(self, func: Callable, timeout: float | None = None, **kwargs):
        """``func(**kwargs)`` in a fresh child process importing this tree's ``atlas``."""
        return run_child(self, func, kwargs, timeout=timeout)

    def command(self, argv: Sequence[str], timeout: float | None = None, cwd=None) -> dict:
        """Run ``argv`` in this tree (cwd: its root): wall s, CPU s of the process tree."""
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        p = subprocess.run(
            list(argv),
            cwd=cwd or self.root,
            env=self.env(),
            capture_output=True,
            text=True,
            timeout=timeout,
        )
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        if p.returncode != 0:
            raise RuntimeError(
                f"{self.label}: {' '.join(argv)} exited {p.returncode}: "
                + (p.stderr or p.stdout)[-1500:]
            )
        return {"wall_s": wall, "cpu_s": cpu, "stderr": p.stderr, "stdout": p.stdout}

    def describe(self) -> dict:
        return {"label": self.label, "root": str(self.root), "commit": self.commit}


def current_tree() -> Tree:
    """This checkout, as it is on disk."""
    return Tree("after", ROOT, _git("rev-parse", "HEAD") + _dirty(), Path(sys.executable))


def base_tree(ref: str, cache: Path | None = None) -> Tree:
    """The code of commit ``ref``, exported once under ``outputs/bench/base/<sha>``."""
    sha = _git("rev-parse", "--verify", f"{ref}^{{commit}}")
    cache = cache or ROOT / "outputs" / "bench" / "base"
    dest = cache / sha
    if not (dest / ".exported").is_file():
        tmp = Path(tempfile.mkdtemp(prefix=f".{sha[:12]}-", dir=_mkdir(cache)))
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", "--format=tar", sha],
            capture_output=True,
            check=True,
        ).stdout
        subprocess.run(["tar", "-x", "-C", str(tmp)], input=archive, check=True)
        (tmp / ".exported").write_text(sha + "\n")
        shutil.rmtree(dest, ignore_errors=True)
        tmp.rename(dest)
    return Tree("before", dest, sha, Path(sys.executable))


def warm_up(tree: Tree) -> float:
    """Compile (or load) the tree's cached numba kernels once, so that no measurement pays it:
    ``python -m atlas.pipeline.compiled`` where the tree has it. Returns the seconds it took."""
    if not (tree.root / "atlas" / "pipeline" / "compiled.py").is_file():
        return 0.0
    t0 = time.perf_counter()
    subprocess.run(
        [str(tree.python), "-m", "atlas.pipeline.compiled"],
        cwd=_shim(),
        env=tree.env(),
        capture_output=True,
        check=True,
    )
    return time.perf_counter() - t0


@dataclass
class Pair:
    """The base tree (``before``; None: not compared) and the current one (``after``)."""

    before: Tree | None
    after: Tree

    def sides(self, rounds: int):
        """(round, tree) in ABBA order; the after side alone without a base."""
        for r in range(rounds):
            trees = [t for t in (self.before, self.after) if t is not None]
            yield from ((r, t) for t in (trees if r % 2 == 0 else trees[::-1]))

    def probe(self, func: Callable, rounds: int, timeout: float | None = None, **kwargs) -> dict:
        """{"before": [result per round] or None, "after": [...]}: ``func(**kwargs)`` in fresh
        child processes, interleaved."""
        out = {"before": [] if self.before else None, "after": []}
        for _, tree in self.sides(rounds):
            out[tree.label].append(tree.probe(func, timeout=timeout, **kwargs))
        return out

    def command(
        self, argv: Callable[[Tree], Sequence[str]], rounds: int, timeout: float | None = None
    ) -> dict:
        """{"before": [command result per round] or None, "after": [...]}: ``argv(tree)`` run
        in each tree, interleaved (see ``Tree.command``)."""
        out = {"before": [] if self.before else None, "after": []}
        for _, tree in self.sides(rounds):
            out[tree.label].append(tree.command(argv(tree), timeout=timeout))
        return out

    def check(self) -> dict:
        """Each side's child imports its own tree's package (else a RuntimeError): the
        package directory per side."""
        out = {}
        for tree in (self.before, self.after):
            if tree is None:
                continue
            where = Path(tree.probe(imported_package))
            if where != tree.root / "atlas":
                raise RuntimeError(f"{tree.label}: the child imported {where}, not {tree.root}")
            out[tree.label] = str(where)
        return out

    def describe(self) -> dict:
        return {
            "before": None if self.before is None else self.before.describe(),
            "after": self.after.describe(),
        }


def imported_package() -> str:
    """The directory of the ``atlas`` package a child process imports (a probe)."""
    import atlas

    return str(Path(atlas.__file__).resolve().parent)


# ---- the child process -------------------------------------------------------------------------
def run_child(tree: Tree, func: Callable, kwargs: dict, timeout: float | None = None):
    """Run ``func(**kwargs)`` in a child process against ``tree``; its JSON result."""
    module, name = func.__module__, func.__qualname__
    if "." in name or not module.startswith("benchmarks."):
        raise ValueError(f"a probe must be a module-level function of benchmarks.*, got {name}")
    with tempfile.TemporaryDirectory(prefix="atlas-bench-") as tmp:
        result = Path(tmp) / "result.json"
        argv = [
            str(tree.python),
            "-m",
            "benchmarks.child",
            module,
            name,
            json.dumps(kwargs),
            str(result),
        ]
        p = subprocess.run(
            argv,
            cwd=_shim(),
            env=tree.env(_shim()),
            capture_output=True,
            text=True,
            timeout=timeout,
        )
        if p.returncode != 0:
            raise RuntimeError(f"{tree.label}: {module}.{name} failed: {p.stderr[-1500:]}")
        return json.loads(result.read_text())


_SHIM: list[Path] = []


def _shim() -> Path:
    """A directory holding only a link to this checkout's ``benchmarks/`` (removed at exit):
    the children's working directory and first path entry, so that they import the benchmark
    code from here and ``atlas`` from their tree."""
    if not _SHIM:
        import atexit

        d = Path(tempfile.mkdtemp(prefix="atlas-bench-shim-"))
        (d / "benchmarks").symlink_to(BENCH_DIR, target_is_directory=True)
        atexit.register(shutil.rmtree, d, True)
        _SHIM.append(d)
    return _SHIM[0]


def _git(*args: str) -> str:
    return subprocess.run(
        ["git", "-C", str(ROOT), *args], capture_output=True, text=True, check=True
    ).stdout.strip()


def _dirty() -> str:
    with contextlib.suppress(subprocess.CalledProcessError):
        if _git("status", "--porcelain", "--untracked-files=no"):
            return "+uncommitted"
    return ""


def _mkdir(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    return path

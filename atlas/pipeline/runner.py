"""The stage graph and its runner: which stages a configuration has, in which order they run,
and one run of them on an executor (each cube written by a writer thread while the next stage
computes; inputs built in the same run taken from memory, others read from disk and checked).

``run`` is what ``atlas run`` and ``atlas stage`` do; the command line only parses arguments.
Stage modules are imported by name at run time (``atlas.pipeline.stages.<name>``).
"""

from __future__ import annotations

import contextlib
import importlib
import os
import sys
import time
from collections.abc import Iterator, Sequence
from importlib import resources
from pathlib import Path

import numpy as np

from atlas.cubes import schema as md

__all__ = [
    "INTERRUPTED",
    "STAGES",
    "check_output_dir",
    "cube_path",
    "default_config_path",
    "embedded_configs",
    "load",
    "output_lock",
    "resolve_config",
    "run",
    "run_order",
    "run_stage",
    "run_stages",
    "stage_module",
    "stage_names",
]

STAGES = md.STAGES
INTERRUPTED = "atlas: interrupted; previous outputs intact"


def default_config_path() -> Path:
    """The configuration embedded in the package (``atlas/configs/default.toml``)."""
    return Path(str(resources.files("atlas") / "configs" / "default.toml"))


def stage_names(config) -> tuple[str, ...]:
    """The stages of ``atlas run`` for ``config``: profiles, each criterion, admissibility."""
    return md.stage_names(config.cube_criteria)


def stage_module(name: str, config=None):
    """The module of a fixed stage, or the generic criterion stage bound to a criterion."""
    if name in STAGES:
        return importlib.import_module(f"atlas.pipeline.stages.{name}")
    valid = list(stage_names(config)) if config is not None else list(STAGES)
    if config is None or name not in [c.name for c in config.cube_criteria]:
        raise ValueError(
            f"stage must be one of {valid} (a criterion stage must be in the configuration's "
            f"criteria), got {name!r}"
        )
    return _CriterionStage(config.criterion(name))


class _CriterionStage:
    """``atlas.pipeline.stages.criterion`` bound to one criterion: the interface of a stage
    module."""

    def __init__(self, criterion) -> None:
        # lazy: the command line's start-up imports this module; deferred to keep it light
        from atlas.pipeline.stages import criterion as module

        self.NAME = criterion.name
        self.INPUTS = module.INPUTS
        self._module, self._criterion = module, criterion

    def build(self, config, inputs, ex):
        return self._module.build(config, inputs, ex, self._criterion)


def embedded_configs() -> dict[str, Path]:
    """Embedded configurations by name (``default``, ``quick``, ...)."""
    folder = default_config_path().parent
    return {p.stem: p for p in sorted(folder.glob("*.toml"))}


def resolve_config(spec: str | Path | None) -> Path | None:
    """A ``--config`` value: a TOML file, or the name of an embedded configuration."""
    if spec is None:
        return None
    path = Path(spec)
    if path.is_file():
        return path
    named = embedded_configs()
    if str(spec) in named:
        return named[str(spec)]
    if path.is_dir():
        raise ValueError(f"--config {spec} is a directory; give a TOML file")
    raise ValueError(
        f"--config {spec}: no such file, and not an embedded configuration ({', '.join(named)})"
    )


def check_output_dir(path: str | Path) -> Path:
    """Refuse, before any computing, an output directory that cannot hold the cubes."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"--output-dir {path} is a file, not a directory")
    probe = path.absolute()
    while not probe.exists():  # the nearest existing ancestor is where it would be created
        probe = probe.parent
    if not probe.is_dir():
        raise ValueError(f"--output-dir {path}: {probe} is a file, not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ValueError(f"--output-dir {path}: {probe} is not writable")
    return path


#: the lock file of an output directory (``output_lock``)
LOCK_NAME = ".atlas.lock"
_HELD: dict[str, int] = {}  # output directories this process holds the lock of -> depth


@contextlib.contextmanager
def output_lock(output_dir: str | Path, *, say=None) -> Iterator[Path]:
    """One writer at a time per output directory: an exclusive ``flock`` on
    ``<output_dir>/.atlas.lock`` (created with the directory) for as long as the context runs.
    A second ``atlas run``, ``atlas stage`` or ``atlas figures`` on the same directory prints
    one line saying what it waits for (the holder's pid and command, which the holder writes
    into the file) and waits; Ctrl-C ends the wait. The kernel drops the lock when its holder
    ends, however it ends: no stale lock survives a crash. Re-entrant within a process.
    Returns the directory."""
    import fcntl

    path = Path(output_dir)
    key = str(path.resolve())
    if key in _HELD:
        _HELD[key] += 1
        try:
            yield path
        finally:
            _HELD[key] -= 1
        return
    path.mkdir(parents=True, exist_ok=True)
    fd = os.open(path / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 4096, 0).decode(errors="replace").strip() or "another process"
            (say or _say)(f"atlas: waiting for {holder} to finish writing {path}")
            fcntl.flock(fd, fcntl.LOCK_EX)
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} ({' '.join(_command())})\n".encode(), 0)
        _HELD[key] = 1
        try:
            yield path
        finally:
            del _HELD[key]
            with contextlib.suppress(OSError):
                os.ftruncate(fd, 0)
    finally:
        os.close(fd)  # releases the lock


def _command() -> list[str]:
    """This process's command line, with the program's name as the user typed it."""
    argv = list(sys.argv) or ["python"]
    argv[0] = Path(argv[0]).name
    return argv


def cube_path(output_dir: str | Path, stage: str, store: str = "netcdf") -> Path:
    """Where the cube of ``stage`` is written: ``<stage>.nc``, or ``<stage>.zarr`` for the
    Zarr store (``[output] store``, ``--store``)."""
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.cubes.io import store_path

    return store_path(Path(output_dir) / f"{stage}.nc", store)


def run_stage(name: str, config, output_dir: str | Path, ex, *, verbose: bool = True) -> Path:
    """Read the inputs of stage ``name``, build its cube, write it; return the path."""
    return run_stages((name,), config, output_dir, ex, verbose=verbose)[name]


def run_stages(
    names: Sequence[str],
    config,
    output_dir: str | Path,
    ex,
    *,
    verbose: bool = True,
    on_written=None,
) -> dict[str, Path]:
    """Build the cubes of the stages ``names`` (in the stage graph's order) and write them;
    return {stage: path}.

    The stages run one after another on ``ex``; each cube is written by one writer thread
    while the next stage computes, and a stage whose input was built in this run takes that
    input from memory (the dataset that is being written: the same values the file holds) instead of
    waiting for the file. Inputs from earlier runs are read from ``output_dir`` and checked
    (``_read_input``). A failed write stops the run before the next stage starts; every
    write has finished (or failed) when this returns. ``on_written(name)`` is called (in the
    writer thread) after each cube is written. Units and contents as each stage says.
    """
    from concurrent.futures import ThreadPoolExecutor

    built: dict = {}
    writes: dict = {}
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="atlas-writer") as writer:
        try:
            for name in _largest_criteria_first(names, config):
                _raise_failed_write(writes)
                mod = stage_module(name, config)
                t0 = time.perf_counter()
                wanted = mod.inputs(config) if hasattr(mod, "inputs") else mod.INPUTS
                inputs = {
                    s: built[s] if s in built else _read_input(output_dir, s, config)
                    for s in wanted
                }
                if verbose:
                    _say(f"atlas: stage {name}: {config.v.size} speeds ({ex.description})")
                built[name] = ds = mod.build(config, inputs, ex)
                writes[name] = writer.submit(
                    _write_stage_cube,
                    name,
                    ds,
                    config,
                    output_dir,
                    t0,
                    ex.description if verbose else None,
                    on_written,
                    ex,
                )
        except BaseException:
            # Ctrl-C or a failing stage: the write under way finishes (atomic), the queued
            # ones are dropped
            writer.shutdown(wait=True, cancel_futures=True)
            raise
    _raise_failed_write(writes)
    return {name: f.result() for name, f in writes.items()}


def _largest_criteria_first(names: Sequence[str], config) -> list[str]:
    """``names`` with the criterion stages (independent of each other: each reads profiles
    only) in decreasing order of their parameter grid's size, a proxy of their cost; profiles
    first and admissibility last as before. The cheapest criterion then comes last, so that
    what follows the last stage (its cube's figures, drawn while nothing else is left) is
    short. No cube depends on the order."""
    crits = {c.name: c for c in config.cube_criteria}
    middle = [n for n in names if n in crits]
    size = {
        n: int(np.prod([len(g) for g in config.parameter_grid(crits[n]).values()])) for n in middle
    }
    ordered = iter(sorted(middle, key=lambda n: -size[n]))  # stable among equal sizes
    return [next(ordered) if n in crits else n for n in names]


def _write_stage_cube(
    name, ds, config, output_dir, t0: float, description: str | None, on_written=None, ex=None
) -> Path:
    import shutil

    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.cubes.io import write_cube

    store = getattr(config, "store", "netcdf")
    # a Zarr store's blocks are written by the run's workers (atlas.cubes.io.write_zarr)
    out = write_cube(
        ds,
        cube_path(output_dir, name, store),
        chunk_v=config.chunk_v,
        store=store,
        ex=ex if store == "zarr" else None,
    )
    # one cube per stage in a directory: the other store's copy, now stale, goes
    other = cube_path(output_dir, name, "netcdf" if store == "zarr" else "zarr")
    if other.is_dir():
        shutil.rmtree(other)
    elif other.exists():
        other.unlink()
    if description is not None:
        _say(f"atlas: stage {name} wrote {out} in {time.perf_counter() - t0:.1f} s ({description})")
    if on_written is not None:
        on_written(name)
    return out


def _say(line: str) -> None:
    """One line on stderr in one write (the writer thread and the stages both report)."""
    sys.stderr.write(line + "\n")
    sys.stderr.flush()


def _raise_failed_write(writes: dict) -> None:
    """Raise the error of the first finished write that failed (in stage order)."""
    for future in writes.values():
        if future.done() and not future.cancelled() and future.exception() is not None:
            raise future.exception()


def _read_input(output_dir, stage: str, config):
    """An input cube, or one line naming it and how to rebuild it."""
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.cubes.io import CubeError, find_cube, probe_netcdf, read_cube

    path = cube_path(output_dir, stage, getattr(config, "store", "netcdf"))
    if not path.exists():  # the cube in the other store (a run with the other --store)
        path = find_cube(output_dir, stage)
    if path.is_file():
        try:  # unreadable (truncated, overwritten): say which file and how to rebuild it
            probe_netcdf(path)
        except OSError as exc:
            raise CubeError(
                f"cannot read {path} as a NetCDF cube ({exc}); rebuild it with `atlas stage "
                f"{stage} --output-dir {output_dir}` (same --config), or delete it and rerun "
                "make"
            ) from None
    return read_cube(path, stage, config=config)


def load(spec) -> object:
    """The configuration of ``--config spec`` (a TOML file or an embedded name; None: the
    embedded default) merged into the embedded default."""
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.pipeline.config import load_config

    return load_config(resolve_config(spec), default=default_config_path())


def run(
    config,
    output_dir,
    *,
    stages: Sequence[str] | None = None,
    only: Sequence[str] | None = None,
    figures: bool = False,
    workers=None,
    scheduler=None,
    threads=None,
    serial: bool = False,
    processes=None,
    store: str | None = None,
) -> int:
    """Build the cubes of ``stages`` (default: every stage of ``config``, or ``only`` in the
    stage graph's order) into ``output_dir`` on one executor, and the figures with
    ``figures``; return the exit status. Bad input raises ``ValueError`` before anything runs.
    ``store`` ("netcdf", "zarr") overrides the configuration's ``[output] store``.
    """
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.core.parallel import check_executor_options, executor

    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.cubes.io import cube_cache

    if store is not None:
        import dataclasses

        # lazy: the command line's start-up imports this module; deferred to keep it light
        from atlas.cubes.io import STORES

        if store not in STORES:
            raise ValueError(f"--store must be one of {list(STORES)}; got {store!r}")
        config = dataclasses.replace(config, store=store)
    if stages is None and only is not None:
        stages = run_order(config, only)
    stages = stage_names(config) if stages is None else stages
    for name in stages:
        stage_module(name, config)  # an unknown stage fails before anything runs
    check_output_dir(output_dir)
    check_executor_options(  # refused before the lock creates the output directory
        workers=workers, scheduler=scheduler, threads=threads, serial=serial, processes=processes
    )
    if figures:
        figures_module()  # matplotlib importable: refuse now, not after the cubes
    # one process for the whole run: one pool of workers, each input cube read once; one run
    # at a time in an output directory
    with output_lock(output_dir), cube_cache():
        if stages:
            with executor(
                workers=workers,
                scheduler=scheduler,
                threads=threads,
                serial=serial,
                processes=processes,
            ) as ex:
                if figures and ex.mode == "processes" and ex.pool is not None:
                    return _run_with_figures(stages, config, output_dir, ex)
                run_stages(stages, config, output_dir, ex)
        if figures:
            t0 = time.perf_counter()
            status = figures_module().main(["--output-dir", str(output_dir)])
            print(f"atlas: figures drawn in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
            return status
    return 0


def _run_with_figures(stages, config, output_dir, ex) -> int:
    """The stages, with each figure drawn by the worker pool as soon as its cubes are written
    (``atlas.pipeline.stages.figures.OverlappedFigures``): on 2 cores the figures fill the gaps of
    the stages instead of following them."""
    t0 = time.perf_counter()
    figures = figures_module().OverlappedFigures(output_dir, config, ex.pool.submit, stages)
    try:
        run_stages(stages, config, output_dir, ex, on_written=figures.cube_written)
    except BaseException:
        figures.cancel()
        raise
    status = figures.finish()
    print(f"atlas: stages and figures done in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return status


def run_order(config, names: Sequence[str]) -> tuple[str, ...]:
    """``names`` (a subset of the stages, any order, no repeats) in the order of the stage
    graph (profiles, the criteria, admissibility); an unknown name is a ValueError."""
    order = stage_names(config)
    unknown = [n for n in names if n not in order]
    if unknown:
        raise ValueError(f"--stages: unknown stage(s) {unknown}; the stages are {list(order)}")
    return tuple(n for n in order if n in set(names))


def figures_module():
    return importlib.import_module("atlas.pipeline.stages.figures")

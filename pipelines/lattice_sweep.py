"""Swept lattice atlas: one cube set per lattice point and ``lattice_sweep.nc``.

Usage::

    python -m pipelines.lattice_sweep --config atlas/configs/gamma_sweep.toml
        [--output-dir DIR] [--processes N | --workers N | --scheduler ADDRESS | --serial]
        [--store netcdf|zarr]
        [--force] [--figure STEM]

The configuration overrides the embedded default key by key (as ``atlas run --config``) and must
give one numeric parameter of ``[lattice]`` (e.g. ``gamma`` or ``beta``; a strip's ``rows``) as a
grid table. Output directory: ``outputs/<config stem>/``
unless ``--output-dir``; per point ``lattice-<param>=<value>/`` with the ordinary cubes, then
``lattice_sweep.nc`` (``atlas.pipeline.stages.lattice_sweep``). Cubes already written with the same
configuration are reused (``--force`` recomputes them). ``--figure STEM`` also draws the sweep
figure from every ``lattice_sweep.nc`` given by ``--with`` plus this one. Bad input (unknown key,
gamma <= -1/4, beta <= 0, a speed outside the lattice's supported ranges, no swept parameter):
one line on stderr, exit status 2, nothing written.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from pipelines.verify import add_executor_arguments, executor_options


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0], allow_abbrev=False)
    ap.add_argument("--config", required=True, help="TOML file with a swept [lattice] table")
    ap.add_argument("--output-dir", type=Path, default=None)
    add_executor_arguments(ap)  # the same executors as make verify and make regimes
    ap.add_argument(
        "--store",
        choices=("netcdf", "zarr"),
        default=None,
        help="the points' cubes as NetCDF files or Zarr stores (default: [output] store)",
    )
    ap.add_argument("--force", action="store_true", help="recompute every point's cubes")
    ap.add_argument("--figure", default=None, help="draw the sweep figure to STEM.png/.pdf")
    ap.add_argument(
        "--with",
        dest="others",
        action="append",
        default=[],
        help="another lattice_sweep.nc to draw in the figure (repeatable)",
    )
    return ap


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    from atlas.pipeline.config import load_config
    from atlas.pipeline.runner import default_config_path, resolve_config

    try:
        path = resolve_config(args.config)
        config = load_config(path, default=default_config_path())
        if config.swept_parameter is None:
            raise ValueError(
                f"--config {args.config}: [lattice] sweeps no parameter; give one numeric "
                "parameter (e.g. gamma or beta) as a grid table {start, stop, step} or "
                "{values = [...]}"
            )
        if args.store is not None:
            import dataclasses

            config = dataclasses.replace(config, store=args.store)
        for other in args.others:
            if not Path(other).is_file():
                raise ValueError(f"--with {other}: no such file")
    except ValueError as exc:
        print(f"lattice_sweep: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    out = args.output_dir or Path("outputs") / Path(path).stem
    from atlas.core.parallel import executor
    from atlas.pipeline.stages.lattice_sweep import run_sweep

    t0, c0 = time.perf_counter(), time.process_time()
    with executor(**executor_options(args)) as ex:
        written = run_sweep(config, out, ex)
    print(
        f"wrote {written}: {len(config.lattice_points())} lattice points in "
        f"{time.perf_counter() - t0:.1f} s wall ({time.process_time() - c0:.1f} s CPU in this "
        "process)"
    )
    if args.figure:
        from atlas.cubes.io import open_netcdf
        from atlas.plotting.lattice_sweep import fig_lattice_sweep
        from atlas.plotting.style import save_figure

        sweeps = [open_netcdf(p) for p in [*args.others, written]]
        Path(args.figure).parent.mkdir(parents=True, exist_ok=True)
        for p in save_figure(fig_lattice_sweep(sweeps), args.figure):
            print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

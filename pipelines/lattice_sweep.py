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


#: the variables of a point's cubes that its summary reads (``point_scalars``)
SUMMARY_INPUTS = {
    "profiles": ("brittle_admissible", "tip_slope", "peak_ahead", "energy_ratio"),
    "admissibility": ("v_min_incubation",),
}


def run_points(config, output_dir, ex, *, force: bool = False) -> list:
    """Every lattice point's stages; [(value, configuration, directory)] in grid order.

    A point's stages run in one ``atlas.pipeline.runner.run_stages`` call: a criterion stage
    takes the profiles from memory instead of reading profiles.nc back, and each cube is
    written while the next stage computes (the values are the same either way). Cubes
    already written with the same configuration are kept unless ``force``."""
    from atlas.pipeline.runner import check_output_dir, cube_path, run_stages, stage_names
    from atlas.pipeline.stages.lattice_sweep import cube_is_current, point_dir

    key = config.swept_parameter
    out = []
    for value, cfg in config.lattice_points():
        where = point_dir(output_dir, key, value)
        where.mkdir(parents=True, exist_ok=True)
        check_output_dir(where)
        stale = [
            s
            for s in stage_names(cfg)
            if force or not cube_is_current(cube_path(where, s, cfg.store), cfg)
        ]
        if stale:
            run_stages(stale, cfg, where, ex)
        out.append((value, cfg, where))
    return out


def _summary_inputs(cfg, where, stage):
    """The variables of a point's cube that its summary reads (``SUMMARY_INPUTS``), loaded;
    None where the cube does not exist (no admissibility stage)."""
    from atlas.cubes.io import read_cube
    from atlas.pipeline.runner import cube_path

    path = cube_path(where, stage, cfg.store)
    if stage != "profiles" and not path.exists():
        return None
    ds = read_cube(path, stage, config=cfg, lazy=True)
    try:
        return ds[[n for n in SUMMARY_INPUTS[stage] if n in ds]].load()
    finally:
        ds.close()


def run_sweep(config, output_dir, ex, *, force: bool = False) -> Path:
    """All lattice points (``run_points``), then ``<output_dir>/lattice_sweep.nc``; its path.

    The points' summaries (``atlas.pipeline.stages.lattice_sweep.point_scalars``: brentq
    refinements, a few solves each) run side by side as jobs on ``ex``, each on the few
    variables it reads; each is a pure function of them, so the summary holds the same
    bytes as one computed here."""
    from atlas.pipeline.stages import lattice_sweep as stage

    t0 = time.perf_counter()
    points = run_points(config, output_dir, ex, force=force)
    args = [
        (cfg, _summary_inputs(cfg, where, "profiles"), _summary_inputs(cfg, where, "admissibility"))
        for _, cfg, where in points
    ]
    rows = ex.map(stage.point_scalars, args, sizes=[1] * len(args), desc="lattice summaries")
    ds = stage.build(config, points, rows)
    ds.attrs["numerics_wall_time_s"] = round(time.perf_counter() - t0, 1)
    return stage.write_sweep(ds, Path(output_dir) / f"{stage.NAME}.nc")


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

    t0, c0 = time.perf_counter(), time.process_time()
    with executor(**executor_options(args)) as ex:
        written = run_sweep(config, out, ex, force=args.force)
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

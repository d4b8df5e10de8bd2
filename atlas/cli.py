"""Command line: ``atlas run``, ``atlas stage NAME``, ``atlas info FILE``, ``atlas config``,
``atlas list-criteria``.

``atlas`` is the application shell over two layers: the library (``atlas.*``: physics,
configuration, cube I/O) and the stage sequence in ``atlas.stages`` (imported by stage name at
run time). The repository's ``pipelines/`` folder only holds entry points to those stages and
the checkout-only jobs (verify, bench); nothing in ``atlas`` imports it.

    atlas run   [--config FILE] [--output-dir DIR]
                [--workers N | --scheduler ADDR | --serial | --processes N]
                [--threads N]
    atlas stage NAME [same options]      NAME: profiles, admissibility or a configured criterion
                                         (incubation, tuler_butcher, ...: the generic stage)
    atlas info FILE                      grids, variables, provenance, admissible intervals
    atlas config [--config FILE]         the resolved configuration (JSON) and its hash
    atlas list-criteria [--config FILE] [--cubes]   the configured criteria (or their cube
                                         names, for the Makefile)

``atlas run`` runs profiles, the stage of every criterion in the configuration, admissibility.

Each stage reads the cubes of its inputs from the output directory, checks their stage, schema
and grids against the configuration, computes, and writes its own cube atomically. Any error
(bad configuration, missing or mismatched input cube) is reported on stderr with exit status 2
and nothing is written.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import sys
import time
from collections.abc import Sequence
from importlib import resources
from pathlib import Path

import numpy as np

from atlas import __version__
from atlas import metadata as md
from atlas.admissibility import admissible_intervals

__all__ = ["STAGES", "default_config_path", "main", "run_stage", "stage_names"]

#: the fixed stages; every configured criterion is a stage too (``stage_names``)
STAGES = md.STAGES


def default_config_path() -> Path:
    """The configuration embedded in the package (``atlas/configs/default.toml``)."""
    return Path(str(resources.files("atlas") / "configs" / "default.toml"))


def stage_names(config) -> tuple[str, ...]:
    """The stages of ``atlas run`` for ``config``: profiles, each criterion, admissibility."""
    return md.stage_names(config.cube_criteria)


def stage_module(name: str, config=None):
    """The module of a fixed stage, or the generic criterion stage bound to a criterion."""
    if name in STAGES:
        return importlib.import_module(f"atlas.stages.{name}")
    valid = list(stage_names(config)) if config is not None else list(STAGES)
    if config is None or name not in [c.name for c in config.cube_criteria]:
        raise ValueError(
            f"stage must be one of {valid} (a criterion stage must be in the configuration's "
            f"criteria), got {name!r}"
        )
    return _CriterionStage(config.criterion(name))


class _CriterionStage:
    """``atlas.stages.criterion`` bound to one criterion: the interface of a stage module."""

    def __init__(self, criterion) -> None:
        from atlas.stages import criterion as module

        self.NAME = criterion.name
        self.INPUTS = module.INPUTS
        self._module, self._criterion = module, criterion

    def build(self, config, inputs, ex):
        return self._module.build(config, inputs, ex, self._criterion)


def cube_path(output_dir: str | Path, stage: str) -> Path:
    return Path(output_dir) / f"{stage}.nc"


def run_stage(name: str, config, output_dir: str | Path, ex, *, verbose: bool = True) -> Path:
    """Read the inputs of stage ``name``, build its cube, write it; return the path."""
    from atlas.io import read_cube, write_cube

    mod = stage_module(name, config)
    t0 = time.perf_counter()
    names = mod.inputs(config) if hasattr(mod, "inputs") else mod.INPUTS
    inputs = {s: read_cube(cube_path(output_dir, s), s, config=config) for s in names}
    ds = mod.build(config, inputs, ex)
    out = write_cube(ds, cube_path(output_dir, name), chunk_v=config.chunk_v)
    if verbose:
        print(
            f"atlas: stage {name} wrote {out} in {time.perf_counter() - t0:.1f} s "
            f"({ex.description})",
            file=sys.stderr,
        )
    return out


def _load(args) -> object:
    from atlas.config import load_config

    return load_config(args.config, default=default_config_path())


def _cmd_run(args, stages: Sequence[str] | None) -> int:
    from atlas.parallel import executor

    config = _load(args)
    stages = stage_names(config) if stages is None else stages
    for name in stages:
        stage_module(name, config)  # an unknown stage fails before anything runs
    with executor(
        workers=args.workers,
        scheduler=args.scheduler,
        threads=args.threads,
        serial=args.serial,
        processes=args.processes,
    ) as ex:
        for name in stages:
            run_stage(name, config, args.output_dir, ex)
    return 0


def _cmd_config(args) -> int:
    config = _load(args)
    print(json.dumps(config.to_mapping(), indent=2, sort_keys=True))
    print(f"sha256 {config.sha256}")
    print(config.describe())
    return 0


def _grid_line(name: str, x: np.ndarray) -> str:
    if x.dtype.kind in "OSU":
        return f"  {name:<24} {x.size:>6}  {', '.join(str(s) for s in x)}"
    if x.size == 0:
        return f"  {name:<24}      0"
    step = np.diff(x)
    uniform = x.size > 1 and np.allclose(step, step[0], rtol=1e-9, atol=0)
    text = f"  {name:<24} {x.size:>6}  {x[0]:.6g} .. {x[-1]:.6g}"
    if uniform:
        text += f"  step {step[0]:.6g}"
    return text


def _source_files(crit) -> list[str]:
    """The source of a criterion's module and of the atlas.criteria modules it uses (the
    files its cube depends on), relative to the working directory when inside it."""
    import inspect
    import os
    import types

    from atlas.criteria.registry import plugin_file

    # the namespace of the module defining evaluate (also for plug-in files, which are not in
    # sys.modules)
    namespace = getattr(type(crit).evaluate, "__globals__", {})
    paths = [plugin_file(crit.name) or namespace.get("__file__")]
    for obj in namespace.values():
        mod = obj if isinstance(obj, types.ModuleType) else sys.modules.get(
            getattr(obj, "__module__", None) or "")
        if mod is not None and mod.__name__.startswith("atlas.criteria."):
            with contextlib.suppress(TypeError):
                paths.append(inspect.getsourcefile(mod))
    files = []
    for path in paths:
        if path:
            rel = os.path.relpath(path)
            files.append(str(path) if rel.startswith("..") else rel)
    return sorted(set(files))


def _cmd_list_criteria(args) -> int:
    config = _load(args)
    if args.make:
        cubes = " ".join(f"$(OUT)/{c.name}.nc" for c in config.cube_criteria)
        print("# generated by `atlas list-criteria --make` from the configured criteria")
        print(f"CRITERIA_CUBES := {cubes}")
        for crit in config.cube_criteria:
            print(f"$(OUT)/{crit.name}.nc: {' '.join(_source_files(crit))}")
        return 0
    for crit in config.cube_criteria:
        if args.cubes:
            print(crit.name)
        else:
            params = ", ".join(crit.parameter_names) or "-"
            print(f"{crit.name}\t{crit.label}\t{crit.ratio_name}({params})\t{crit.long_name}")
    return 0


def _fmt_intervals(iv: list[tuple[float, float]]) -> str:
    if not iv:
        return "none"
    return " U ".join(f"[{a:.4g}, {b:.4g}]" for a, b in iv)


def _sampled(values: np.ndarray, n: int = 8) -> np.ndarray:
    if values.size <= n:
        return np.arange(values.size)
    return np.unique(np.linspace(0, values.size - 1, n).round().astype(int))


def _cmd_info(args) -> int:
    import xarray as xr

    path = Path(args.file)
    if not path.is_file():
        raise ValueError(f"{path} does not exist")
    try:
        ds = xr.open_dataset(path, engine="netcdf4").load()
    except (OSError, ValueError) as exc:
        raise ValueError(f"cannot read {path} as NetCDF: {exc}") from None
    out = [f"{path}"]
    for key in ("title", "atlas_stage", "source", "Conventions", "atlas_config_sha256"):
        if key in ds.attrs:
            out.append(f"  {key}: {ds.attrs[key]}")
    out.append("grids:")
    for name in ds.dims:
        if name in ds.coords:
            out.append(_grid_line(name, ds[name].values))
        else:
            out.append(f"  {name:<24} {ds.sizes[name]:>6}  (index)")
    out.append("variables:")
    for name, var in ds.data_vars.items():
        dims = ", ".join(var.dims)
        units = var.attrs.get("units", "")
        out.append(f"  {name}({dims}) {var.dtype}  {var.attrs.get('long_name', '?')} [{units}]")
    numerics = {k: v for k, v in ds.attrs.items() if k.startswith("numerics_")}
    if numerics:
        out.append("numerical settings and error estimates:")
        out.extend(f"  {k[len('numerics_') :]}: {v}" for k, v in numerics.items())
    out.append("history:")
    out.extend(f"  {line}" for line in str(ds.attrs.get("history", "")).splitlines())
    out.append(f"references: {ds.attrs.get('references', '')}")
    out.extend(_info_intervals(ds))
    print("\n".join(out))
    return 0


def _sampled_points(shape: tuple[int, ...], n: int = 8) -> list[tuple[int, ...]]:
    """About ``n`` sampled index tuples of a parameter grid (each axis sampled evenly)."""
    if not shape:
        return [()]
    per_axis = max(2, round(n ** (1.0 / len(shape))))
    axes = [_sampled(np.arange(size), per_axis) for size in shape]
    return [tuple(int(a[i]) for a, i in zip(axes, idx, strict=True))
            for idx in np.ndindex(*(len(a) for a in axes))]


def _point_text(ds, dims, index) -> str:
    return " ".join(f"{d}={ds[d].values[i]:.4g}" for d, i in zip(dims, index, strict=True))


def _info_intervals(ds) -> list[str]:
    """Admissible speed intervals, from whatever masks the cube holds: the brittle mask of a
    profiles cube, the ``admissible`` mask of any criterion cube (at sampled parameter points),
    and the stored interval lists of an admissibility cube."""
    lines: list[str] = []
    stage = ds.attrs.get("atlas_stage")
    v = ds["v"].values if "v" in ds.coords else None
    if v is None:
        return lines
    lines.append("admissible intervals of v/v_c:")
    if stage == "profiles" and "brittle_admissible" in ds:
        iv = admissible_intervals(ds["brittle_admissible"].values, v)
        lines.append(f"  brittle: {_fmt_intervals(iv)}")
    elif stage != md.ADMISSIBILITY and "admissible" in ds and ds["admissible"].dims[:1] == ("v",):
        mask = ds["admissible"]
        dims = mask.dims[1:]
        for index in _sampled_points(mask.shape[1:]):
            iv = admissible_intervals(mask.values[(slice(None), *index)], v)
            lines.append(f"  {stage} {_point_text(ds, dims, index)}: {_fmt_intervals(iv)}")
    if stage == md.ADMISSIBILITY:
        for count in [n for n in ds.data_vars if n.endswith("_interval_count")]:
            crit = count.removesuffix("_interval_count")
            lo, hi = ds[f"{crit}_interval_lo"].values, ds[f"{crit}_interval_hi"].values
            dims = ds[count].dims
            for index in _sampled_points(ds[count].shape):
                n = int(ds[count].values[index])
                iv = list(zip(lo[index][:n], hi[index][:n], strict=True))
                point = _point_text(ds, dims, index)
                lines.append(f"  {crit}{' ' + point if point else ''}: {_fmt_intervals(iv)}")
    return lines


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="atlas",
        description="Admissibility atlas of Slepyan's chain: staged CF NetCDF cubes.",
    )
    p.add_argument("--version", action="version", version=f"atlas {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    def common(sp: argparse.ArgumentParser) -> None:
        sp.add_argument(
            "--config",
            type=Path,
            default=None,
            help="TOML file overriding the embedded default configuration",
        )
        sp.add_argument(
            "--output-dir", type=Path, default=Path("outputs"), help="where cubes are read/written"
        )
        g = sp.add_mutually_exclusive_group()
        g.add_argument(
            "--workers", type=int, default=None, help="start a LocalCluster of N processes"
        )
        g.add_argument(
            "--scheduler",
            default=None,
            help="address of an existing dask.distributed scheduler (else $DASK_SCHEDULER_ADDRESS)",
        )
        g.add_argument("--serial", action="store_true", help="run chunks one after another")
        g.add_argument(
            "--processes",
            type=int,
            default=None,
            help="dask's local multiprocessing scheduler with N processes (no cluster; the "
            "fastest on one machine: the stages' Python loops do not share the GIL)",
        )
        sp.add_argument("--threads", type=int, default=None, help="threads for the local scheduler")

    run = sub.add_parser("run", help="run every stage in order")
    common(run)
    st = sub.add_parser("stage", help="run one stage")
    st.add_argument("name", help="profiles, admissibility or a configured criterion's name")
    common(st)
    lc = sub.add_parser("list-criteria", help="the configured criteria")
    lc.add_argument("--config", type=Path, default=None)
    lc.add_argument("--cubes", action="store_true", help="print only the cube (stage) names")
    lc.add_argument("--make", action="store_true", help="print the Makefile rules of the cubes")
    info = sub.add_parser("info", help="summarise a cube")
    info.add_argument("file", type=Path)
    cfg = sub.add_parser("config", help="print the resolved configuration")
    cfg.add_argument("--config", type=Path, default=None)
    from atlas.ask import add_fit_parser, add_query_parser  # questions to the atlas (atlas/ask.py)

    add_query_parser(sub), add_fit_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "run":
            return _cmd_run(args, None)
        if args.command == "stage":
            return _cmd_run(args, (args.name,))
        if args.command == "info":
            return _cmd_info(args)
        if args.command == "config":
            return _cmd_config(args)
        if args.command == "list-criteria":
            return _cmd_list_criteria(args)
        if args.command in ("query", "fit"):
            from atlas import ask

            return getattr(ask, f"run_{args.command}")(args)
    except ValueError as exc:  # bad input: one clear line, nothing written
        print(f"atlas: error: {exc}", file=sys.stderr)
        return 2
    return 1  # pragma: no cover - argparse enforces a command


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

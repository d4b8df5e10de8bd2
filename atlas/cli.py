"""Command line: ``atlas run``, ``atlas stage NAME``, ``atlas info FILE``, ``atlas config``.

``atlas`` is the application shell over two layers: the library (``atlas.*``: physics,
configuration, cube I/O) and the stage sequence in ``atlas.stages`` (imported by stage name at
run time). The repository's ``pipelines/`` folder only holds entry points to those stages and
the checkout-only jobs (verify, bench); nothing in ``atlas`` imports it.

    atlas run   [--config FILE] [--output-dir DIR]
                [--workers N | --scheduler ADDR | --serial | --processes N]
                [--threads N]
    atlas stage NAME [same options]      NAME in profiles, incubation, tuler_butcher, admissibility
    atlas info FILE                      grids, variables, provenance, admissible intervals
    atlas config [--config FILE]         the resolved configuration (JSON) and its hash

Each stage reads the cubes of its inputs from the output directory, checks their stage, schema
and grids against the configuration, computes, and writes its own cube atomically. Any error
(bad configuration, missing or mismatched input cube) is reported on stderr with exit status 2
and nothing is written.
"""

from __future__ import annotations

import argparse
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

__all__ = ["STAGES", "default_config_path", "main", "run_stage"]

STAGES = md.STAGES


def default_config_path() -> Path:
    """The configuration embedded in the package (``atlas/configs/default.toml``)."""
    return Path(str(resources.files("atlas") / "configs" / "default.toml"))


def stage_module(name: str):
    if name not in STAGES:
        raise ValueError(f"stage must be one of {list(STAGES)}, got {name!r}")
    return importlib.import_module(f"atlas.stages.{name}")


def cube_path(output_dir: str | Path, stage: str) -> Path:
    return Path(output_dir) / f"{stage}.nc"


def run_stage(name: str, config, output_dir: str | Path, ex, *, verbose: bool = True) -> Path:
    """Read the inputs of stage ``name``, build its cube, write it; return the path."""
    from atlas.io import read_cube, write_cube

    mod = stage_module(name)
    t0 = time.perf_counter()
    inputs = {s: read_cube(cube_path(output_dir, s), s, config=config) for s in mod.INPUTS}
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


def _cmd_run(args, stages: Sequence[str]) -> int:
    from atlas.parallel import executor

    config = _load(args)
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


def _runs(mask: np.ndarray, v: np.ndarray) -> list[tuple[float, float]]:
    """Maximal runs of True in ``mask`` as (first, last) grid speeds."""
    m = np.asarray(mask).astype(bool)
    edges = np.diff(np.concatenate([[0], m.view(np.int8), [0]]))
    lo, hi = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(v[a]), float(v[b])) for a, b in zip(lo, hi, strict=True)]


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


def _info_intervals(ds) -> list[str]:
    """Admissible speed intervals, from whatever masks the cube holds."""
    lines: list[str] = []
    stage = ds.attrs.get("atlas_stage")
    v = ds["v"].values if "v" in ds.coords else None
    if v is None:
        return lines
    lines.append("admissible intervals of v/v_c:")
    if stage == "profiles" and "brittle_admissible" in ds:
        lines.append(f"  brittle: {_fmt_intervals(_runs(ds['brittle_admissible'].values, v))}")
    masks = {
        "incubation": ("admissible", "tau"),
        "tuler_butcher": ("admissible", "D"),
    }
    if stage in masks and masks[stage][0] in ds:
        var, par = masks[stage]
        p = ds[par].values
        for i in _sampled(p):
            iv = _runs(ds[var].values[:, i], v)
            lines.append(f"  {stage} {par}={p[i]:.4g}: {_fmt_intervals(iv)}")
    if stage == "admissibility":
        for crit, par in (("brittle", None), ("incubation", "tau"), ("tuler_butcher", "D")):
            lo, hi = f"{crit}_interval_lo", f"{crit}_interval_hi"
            cnt = f"{crit}_interval_count"
            if lo not in ds:
                continue
            if par is None:
                n = int(ds[cnt].values)
                iv = list(zip(ds[lo].values[:n], ds[hi].values[:n], strict=True))
                lines.append(f"  {crit}: {_fmt_intervals(iv)}")
                continue
            p = ds[par].values
            for i in _sampled(p):
                n = int(ds[cnt].values[i])
                iv = list(zip(ds[lo].values[i, :n], ds[hi].values[i, :n], strict=True))
                lines.append(f"  {crit} {par}={p[i]:.4g}: {_fmt_intervals(iv)}")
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
    st.add_argument("name", choices=list(STAGES))
    common(st)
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
            return _cmd_run(args, STAGES)
        if args.command == "stage":
            return _cmd_run(args, (args.name,))
        if args.command == "info":
            return _cmd_info(args)
        if args.command == "config":
            return _cmd_config(args)
        if args.command in ("query", "fit"):
            from atlas import ask

            return getattr(ask, f"run_{args.command}")(args)
    except ValueError as exc:  # bad input: one clear line, nothing written
        print(f"atlas: error: {exc}", file=sys.stderr)
        return 2
    return 1  # pragma: no cover - argparse enforces a command


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

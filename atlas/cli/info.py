"""``atlas info``: grids, variables with their units and scale, provenance, numerical settings
and admissible intervals of one or more cubes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from atlas.criteria.intervals import admissible_intervals
from atlas.cubes import schema as md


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


def _fmt_intervals(iv: list[tuple[float, float]]) -> str:
    if not iv:
        return "none"
    return " U ".join(f"[{a:.4g}, {b:.4g}]" for a, b in iv)


def _sampled(values: np.ndarray, n: int = 8) -> np.ndarray:
    if values.size <= n:
        return np.arange(values.size)
    return np.unique(np.linspace(0, values.size - 1, n).round().astype(int))


def _scale(attrs) -> str:
    """What a number is measured in: the cube's ``units_scale`` attribute (written from
    ``atlas.cubes.schema``, the one source); a variable without one (a NetCDF file the atlas did
    not write, a cube from before the attribute) shows its ``units``."""
    if "flag_meanings" in attrs:
        return "flag " + ", ".join(
            f"{int(v)} {m}"
            for v, m in zip(attrs["flag_values"], str(attrs["flag_meanings"]).split(), strict=True)
        )
    if "units_scale" in attrs:
        scale = str(attrs["units_scale"])
        return "1 (a pure number)" if scale == md.PURE else scale
    units = attrs.get("units")
    return "not stated" if units in ("1", "", None) else f"{units} (units)"


def cmd_info(args) -> int:
    files = list(args.file)
    for path in files:
        _check_info_path(Path(path))
    texts = [_info_text(Path(p)) for p in files]
    print("\n\n".join(texts))
    return 0


def _check_info_path(path: Path) -> None:
    if path.is_dir() and not (path / "zarr.json").is_file():  # a Zarr store is a directory
        found = sorted(p.name for p in [*path.glob("*.nc"), *path.glob("*.zarr")])
        hint = f" (it holds {', '.join(found)})" if found else " (it holds no .nc or .zarr cube)"
        raise ValueError(
            f"{path} is a directory; give one or more cube files (or Zarr stores){hint}"
        )
    if path.is_dir():
        return
    if not path.is_file():
        raise ValueError(f"{path} does not exist")


def _info_text(path: Path) -> str:
    from atlas.cubes.io import open_cube, store_of  # lazy: keeps xarray off this module's import

    try:
        ds = open_cube(path)
    except (OSError, ValueError, KeyError) as exc:
        if store_of(path) == "zarr":
            raise ValueError(f"cannot read {path} as a Zarr store: {exc}") from None
        raise ValueError(
            f"cannot read {path} as NetCDF (not a NetCDF-4 file, or truncated): {exc}"
        ) from None
    stage = ds.attrs.get("atlas_stage")
    out = [f"{path}"]
    if stage is None:
        out.append(
            "  not an atlas cube (no atlas_stage attribute): a NetCDF file the atlas did not "
            "write; its grids and variables follow"
        )
    for key in ("title", "atlas_stage", "source", "Conventions", "atlas_config_sha256"):
        if key in ds.attrs:
            out.append(f"  {key}: {ds.attrs[key]}")
    if "unit_system" in ds.attrs:
        out.append(f"  units: {ds.attrs['unit_system']}")
    out.append("grids:")
    for name in ds.dims:
        if name in ds.coords:
            line = _grid_line(name, ds[name].values)
            if ds[name].dtype.kind not in "OSU":
                line += f"  [{_scale(ds[name].attrs)}]"
            out.append(line)
        else:
            out.append(f"  {name:<24} {ds.sizes[name]:>6}  (index)")
    out.append("variables:")
    for name, var in ds.data_vars.items():
        dims = ", ".join(var.dims)
        units = var.attrs.get("units", "")
        out.append(
            f"  {name}({dims}) {var.dtype}  {var.attrs.get('long_name', '?')} [{units}]"
            f"  scale: {'a label (text)' if var.dtype.kind in 'OSUT' else _scale(var.attrs)}"
        )
    # by name: a Zarr store keeps no order of its attributes
    numerics = {k: ds.attrs[k] for k in sorted(ds.attrs) if k.startswith("numerics_")}
    if numerics:
        out.append("numerical settings and error estimates:")
        out.extend(f"  {k[len('numerics_') :]}: {v}" for k, v in numerics.items())
    if stage is not None:
        out.append("history:")
        out.extend(f"  {line}" for line in str(ds.attrs.get("history", "")).splitlines())
        out.append(f"references: {ds.attrs.get('references', '')}")
        out.extend(_info_intervals(ds))
    return "\n".join(out)


def _sampled_points(shape: tuple[int, ...], n: int = 8) -> list[tuple[int, ...]]:
    """About ``n`` sampled index tuples of a parameter grid (each axis sampled evenly)."""
    if not shape:
        return [()]
    per_axis = max(2, round(n ** (1.0 / len(shape))))
    axes = [_sampled(np.arange(size), per_axis) for size in shape]
    return [
        tuple(int(a[i]) for a, i in zip(axes, idx, strict=True))
        for idx in np.ndindex(*(len(a) for a in axes))
    ]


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

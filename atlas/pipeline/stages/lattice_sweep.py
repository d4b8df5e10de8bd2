"""A lattice parameter as a swept dimension: one cube set per lattice point and
the summary ``lattice_sweep.nc``.

A configuration whose ``[lattice]`` gives one numeric parameter (chain: ``gamma`` or ``beta``;
strip: ``rows`` or ``beta``; any lattice's) as a grid table (``{start, stop, step}`` or ``{values =
[...]}``; ``atlas.pipeline.config``) is run point by point: every point is an ordinary
configuration with one lattice (``AtlasConfig.lattice_points``), its cubes (profiles, each
configured criterion, admissibility) written by the ordinary stages to
``<output_dir>/lattice-<param>=<value>/`` (e.g. ``lattice-gamma=0.25/profiles.nc``), each cube
carrying the lattice's identity ``atlas_lattice`` (``Lattice.cube_attributes``) and the lattice in
its stored configuration and history. Why not one cube with a lattice dimension: every stage,
reader and figure keeps its layout; one point can be recomputed alone; the speed grid differs per
point (without a [grid.v], each lattice's default covering its supported range); the default run
is unchanged.

``lattice_sweep.nc`` (dimension ``gamma`` or ``beta``; CF-1.8) gathers per point, from the
point's cubes (refinements re-solve the Wiener-Hopf problem only at the few speeds brentq asks):

- ``brittle_v_min``: lowest brittle-admissible speed (profiles.nc ``brittle_admissible``),
  refined between its grid neighbours where the tip slope u'(0) changes sign (brentq, xtol
  1e-10; else where the peak ahead crosses 1; else the grid value); ``brittle_v_main``: the same
  for the lower end of the last (highest) admissible interval, the main branch;
  ``brittle_interval_count``: the number of admissible intervals on the grid;
- ``energy_ratio_min_speed``, ``energy_ratio_min``: the minimum of G/G0 over the grid, refined by
  a bounded minimisation of the closed form within one grid step either side (xatol 1e-9);
- ``incubation_v_min(tau_sel)``: admissibility.nc ``v_min_incubation`` at tau = 1 and 5
  (grid-limited: the smallest admissible grid speed; +inf if none);
- ``lattice_c``: the lattice's reference speed c (chain: sqrt(1 + 4 gamma)); speeds are v/v_c
  (units of sqrt(k/M)); divide by c for v/c.

Units: speeds in sqrt(k/M) (v_c of the nearest springs), tau in 1/v_c.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import xarray as xr

from atlas.core.files import atomic_write
from atlas.cubes import schema as md
from atlas.cubes.io import history_line, netcdf_bytes, read_cube, read_global_attrs
from atlas.pipeline.runner import check_output_dir, cube_path, run_stage, stage_names

__all__ = [
    "NAME",
    "TAU_SELECTED",
    "point_dir",
    "run_points",
    "summarise",
    "build",
    "write_sweep",
    "run_sweep",
    "point_scalars",
]

NAME = "lattice_sweep"
#: the IT incubation times of the summary (units of 1/v_c)
TAU_SELECTED = (1.0, 5.0)


def _parameter_text(lattice, key: str) -> tuple[str, str]:
    """(long_name, valid range) of the swept parameter, from the lattice's declaration."""
    valid = getattr(lattice, "parameter_text", {}).get(key, "")
    return f"lattice parameter {key} of {lattice.name}", valid


def point_dir(output_dir, key: str, value: float) -> Path:
    """``<output_dir>/lattice-<key>=<value>`` (value by ``%g``: lattice-gamma=0.25)."""
    return Path(output_dir) / f"lattice-{key}={value:g}"


def cube_is_current(path: Path, config) -> bool:
    """A cube at ``path`` written with exactly this configuration (stored sha256)."""
    if not path.exists():
        return False
    try:
        return read_global_attrs(path).get("atlas_config_sha256") == config.sha256
    except (OSError, ValueError):
        return False


def run_points(config, output_dir, ex, *, force: bool = False, verbose: bool = True) -> list:
    """Run the ordinary stages of every lattice point; returns [(value, config, directory)].
    Cubes already written with the same configuration are kept unless ``force``."""

    key = config.swept_parameter
    if key is None:
        raise ValueError(
            "the configuration sweeps no lattice parameter: give one numeric parameter "
            "of [lattice] (e.g. gamma or beta) as a grid table {start, stop, step} or "
            "{values = [...]}"
        )
    out = []
    for value, cfg in config.lattice_points():
        where = point_dir(output_dir, key, value)
        where.mkdir(parents=True, exist_ok=True)
        check_output_dir(where)
        for stage in stage_names(cfg):
            if not force and cube_is_current(cube_path(where, stage, cfg.store), cfg):
                continue
            run_stage(stage, cfg, where, ex, verbose=verbose)
        out.append((value, cfg, where))
    return out


def _refine_edge(lattice, v, tip_slope, peak, i: int) -> float:
    """The lower end of an admissible run starting at grid index i, refined between v[i-1] and
    v[i] where the tip slope or the peak ahead changes sign there (brentq, xtol 1e-10)."""
    from scipy.optimize import brentq

    from atlas.steady.profile import peak_ahead  # lazy: keeps scipy off this module's import

    # lazy: keeps scipy off this module's import
    from atlas.steady.profile import tip_slope as slope_fn

    if i == 0:
        return float(v[0])
    a, b = float(v[i - 1]), float(v[i])
    if tip_slope[i - 1] * tip_slope[i] < 0:
        return float(brentq(lambda x: float(slope_fn(x, lattice=lattice)), a, b, xtol=1e-10))
    if (peak[i - 1] - 1.0) * (peak[i] - 1.0) < 0:
        return float(
            brentq(lambda x: float(peak_ahead(x, lattice=lattice)) - 1.0, a, b, xtol=1e-10)
        )
    return b


def _runs(mask: np.ndarray) -> list[int]:
    """Grid indices where a run of True starts."""
    m = np.asarray(mask, dtype=bool)
    return [int(i) for i in np.flatnonzero(m & ~np.r_[False, m[:-1]])]


def point_scalars(config, profiles: xr.Dataset, admissibility: xr.Dataset | None) -> dict:
    """The summary scalars of one lattice point from its cubes (module docstring)."""
    from scipy.optimize import minimize_scalar

    from atlas.steady.energy import energy_ratio  # lazy: keeps scipy off this module's import

    lattice = config.lattice
    v = profiles["v"].values
    mask = profiles["brittle_admissible"].values.astype(bool)
    slope = profiles["tip_slope"].values
    peak = profiles["peak_ahead"].values
    starts = _runs(mask)
    out = {"lattice_c": lattice.c, "brittle_interval_count": len(starts)}
    if starts:
        out["brittle_v_min"] = _refine_edge(lattice, v, slope, peak, starts[0])
        out["brittle_v_main"] = _refine_edge(lattice, v, slope, peak, starts[-1])
    else:
        out["brittle_v_min"] = out["brittle_v_main"] = np.inf
    gg = profiles["energy_ratio"].values
    j = int(np.argmin(gg))
    lo, hi = float(v[max(j - 1, 0)]), float(v[min(j + 1, v.size - 1)])
    res = minimize_scalar(
        lambda x: float(energy_ratio(x, lattice)),
        bounds=(lo, hi),
        method="bounded",
        options={"xatol": 1e-9},
    )
    # the closed form is piecewise smooth (tangencies): keep the grid minimum if it is lower
    if res.fun <= gg[j]:
        out["energy_ratio_min_speed"], out["energy_ratio_min"] = float(res.x), float(res.fun)
    else:
        out["energy_ratio_min_speed"], out["energy_ratio_min"] = float(v[j]), float(gg[j])
    tv = np.full(len(TAU_SELECTED), np.nan)
    if admissibility is not None and "v_min_incubation" in admissibility:
        taus = admissibility["tau"].values
        for k, tau in enumerate(TAU_SELECTED):
            hit = np.flatnonzero(np.isclose(taus, tau, rtol=0, atol=1e-9))
            if hit.size:
                tv[k] = float(admissibility["v_min_incubation"].values[hit[0]])
    out["incubation_v_min"] = tv
    return out


_VARIABLES = {
    "lattice_c": ("reference long-wave speed c of the lattice", "sqrt(k/M)"),
    "brittle_v_min": (
        "lowest brittle-admissible crack speed (refined where the tip slope or the "
        "peak ahead changes sign; +inf if none)",
        "sqrt(k/M)",
    ),
    "brittle_v_main": (
        "lower end of the highest brittle-admissible speed interval (the main "
        "branch), refined as brittle_v_min",
        "sqrt(k/M)",
    ),
    "brittle_interval_count": ("number of brittle-admissible speed intervals on the grid", "1"),
    "energy_ratio_min_speed": (
        "crack speed of the minimum of G/G0 (refined closed form)",
        "sqrt(k/M)",
    ),
    "energy_ratio_min": ("minimum of the energy release ratio G/G0 over the speeds", "1"),
    "incubation_v_min": (
        "smallest incubation-time-admissible grid speed at tau = tau_sel (+inf if none)",
        "sqrt(k/M)",
    ),
}


def build(config, points: list, rows: list[dict]) -> xr.Dataset:
    """The ``lattice_sweep`` Dataset from the per-point scalars ``rows`` (CF-1.8)."""
    key = config.swept_parameter
    values = np.array([p[0] for p in points], dtype=float)
    long_name, valid = _parameter_text(config.lattice, key)
    ds = xr.Dataset()
    ds = ds.assign_coords(
        {
            key: xr.Variable(
                (key,), values, {"long_name": long_name, "units": "1", "comment": valid}
            ),
            "tau_sel": xr.Variable(
                ("tau_sel",),
                np.array(TAU_SELECTED),
                {"long_name": "incubation time of incubation_v_min", "units": "1/v_c"},
            ),
        }
    )
    for name, (text, units) in _VARIABLES.items():
        arr = np.array([r[name] for r in rows])
        dims = (key, "tau_sel") if arr.ndim == 2 else (key,)
        if name == "brittle_interval_count":
            arr = arr.astype(np.int64)
        ds[name] = xr.Variable(dims, arr, {"long_name": text, "units": units})
    history = [history_line(NAME, config, f"{values.size} lattice points")]
    ds.attrs = {
        "Conventions": md.CONVENTIONS,
        "title": f"{config.title} [lattice sweep over {key}]",
        "institution": "Admissibility Atlas project",
        "source": "admissibility-atlas (python package atlas), atlas.pipeline.stages.lattice_sweep",
        "history": "\n".join(history),
        "references": md.REFERENCES,
        "comment": f"Unit system: {md.UNIT_SYSTEM}. One cube set per lattice point in "
        f"lattice-{key}=<value>/ next to this file.",
        "unit_system": md.UNIT_SYSTEM,
        "atlas_stage": NAME,
        "atlas_config": config.to_json(),
        "atlas_config_sha256": config.sha256,
        "lattice_name": config.lattice.name,
        "lattice_swept_parameter": key,
        **{
            f"lattice_{name}": val for name, val in config.lattice.parameters.items() if name != key
        },
        "lattice_point_directories": json.dumps([p[2].name for p in points]),
    }
    return ds


def write_sweep(ds: xr.Dataset, path) -> Path:
    """NetCDF-4 rendered in memory, published atomically (atlas.core.files.atomic_write)."""
    enc = {name: {"_FillValue": None} for name in ds.variables}
    return atomic_write(path, netcdf_bytes(ds, enc))


def summarise(config, points) -> xr.Dataset:
    """Read each point's profiles and admissibility cubes and build the summary."""

    rows = []
    for _, cfg, where in points:
        profiles = read_cube(cube_path(where, "profiles", cfg.store), "profiles", config=cfg)
        adm_path = cube_path(where, "admissibility", cfg.store)
        adm = read_cube(adm_path, "admissibility", config=cfg) if adm_path.exists() else None
        rows.append(point_scalars(cfg, profiles, adm))
    return build(config, points, rows)


def run_sweep(config, output_dir, ex, *, force: bool = False, verbose: bool = True) -> Path:
    """All lattice points, then ``<output_dir>/lattice_sweep.nc``; returns its path."""
    t0 = time.perf_counter()
    points = run_points(config, output_dir, ex, force=force, verbose=verbose)
    ds = summarise(config, points)
    ds.attrs["numerics_wall_time_s"] = round(time.perf_counter() - t0, 1)
    return write_sweep(ds, Path(output_dir) / f"{NAME}.nc")

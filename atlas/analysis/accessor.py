"""``ds.atlas``: the atlas's questions asked of an opened cube (an xarray accessor).

``import atlas`` registers it (``xr.register_dataset_accessor("atlas")``, xarray's convention
for domain packages; atlas/__init__.py does it when xarray is first imported, so that the
command line starts without xarray). On any cube the atlas wrote
(``xr.open_dataset("outputs/incubation.nc")``, ``atlas.cubes.io.read_cube``, a Zarr store, or a
cube assembled in memory):

- ``ds.atlas.lattice``, ``ds.atlas.criterion`` (``ds.atlas.criteria`` for the admissibility
  cube): the objects, rebuilt from the cube's stored configuration;
- ``ds.atlas.query(v=0.3, tau=1.0)``: ``atlas.query`` on this cube (the same evaluation,
  error estimate and exact fallback; the lattice is the cube's);
- ``ds.atlas.intervals(tau=1.0)``: the maximal runs of admissible grid speeds
  [(v_lo, v_hi), ...]; ``ds.atlas.v_min(tau=1.0)``: the slowest admissible grid speed;
- ``ds.atlas.force(load="remote_point_force", tau=1.0)``: the force curve F/(k u_s) over v (a
  DataArray), or with ``v=`` the force at that speed from ``query``.

Parameter values select grid points exactly (a value off the grid is refused naming the nearest
grid values): intervals and v_min are properties of the stored masks, not interpolations.
Units: v in v_c; tau, D in spacing/v_c; forces F/(k u_s) (``units_scale`` of each variable).
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from atlas.analysis.query import QueryResult, query
from atlas.criteria.intervals import admissible_intervals
from atlas.criteria.registry import get_criterion
from atlas.cubes import schema as md
from atlas.cubes.io import stored_criteria, stored_lattice

__all__ = ["AtlasAccessor"]


class AtlasAccessor:
    """The atlas's questions on one cube (see the module docstring)."""

    def __init__(self, ds: xr.Dataset):
        self._ds = ds

    # ---- what the cube is ---------------------------------------------------------------------
    @property
    def stage(self) -> str:
        """The stage that wrote the cube (profiles, a criterion's name, admissibility, ...)."""
        stage = self._ds.attrs.get("atlas_stage")
        if not isinstance(stage, str) or not stage:
            raise ValueError("this dataset is not an atlas cube (it has no atlas_stage attribute)")
        return stage

    @property
    def lattice(self):
        """The lattice the cube was made on (``atlas.cubes.io.stored_lattice``)."""
        self.stage  # noqa: B018 - refuse a dataset that is not a cube
        return stored_lattice(self._ds)

    @property
    def criteria(self) -> tuple:
        """The configured criteria of the run that wrote the cube (built-ins, plug-ins)."""
        self.stage  # noqa: B018
        crits = stored_criteria(self._ds)
        return md.stage_criteria_default() if crits is None else crits

    @property
    def criterion(self):
        """The criterion of a criterion cube; the ideally brittle one for the profiles cube."""

        stage = self.stage
        if stage == "profiles":
            return get_criterion("brittle")
        for crit in self.criteria:
            if crit.name == stage:
                return crit
        names = [c.name for c in self.criteria]
        if stage == md.ADMISSIBILITY:
            raise ValueError(
                f"the admissibility cube summarises several criteria ({', '.join(names)}): use "
                "ds.atlas.criteria, or pass criterion=NAME to intervals, v_min and force"
            )
        raise ValueError(f"a cube of stage {stage!r} has no criterion")

    # ---- questions ----------------------------------------------------------------------------
    def query(self, v, *, load=None, exact: bool = False, **params) -> QueryResult:
        """``atlas.query`` at speed ``v`` and the parameters, on this cube (the criterion cube,
        or the profiles cube for the brittle criterion) and its lattice."""
        crit = self._own_criterion("query")
        # the cube's lattice: the one its exact answers (off its speeds, exact=True) solve
        return query(v, crit, load=load, exact=exact, lattice=self.lattice, cube=self._ds, **params)

    def intervals(self, criterion=None, **params) -> list[tuple[float, float]]:
        """Maximal runs of admissible grid speeds at the parameter point, [(v_lo, v_hi), ...]
        (inclusive grid values, units of v_c)."""
        mask, v = self._mask(criterion, params)
        return admissible_intervals(mask, v)

    def v_min(self, criterion=None, **params) -> float:
        """The slowest admissible grid speed at the parameter point (v_c); +inf if none."""
        mask, v = self._mask(criterion, params)
        return float(v[np.argmax(mask)]) if mask.any() else math.inf

    def force(self, load: str = "remote_point_force", *, v=None, **params):
        """The force F/(k u_s) at the parameter point: the stored curve over v (a DataArray),
        or, given ``v``, the value at that speed from ``query`` (from the cube's samples, with
        the exact fallback)."""
        crit = self._own_criterion("force")
        if v is not None:
            return self.query(v, load=load, **params).force[load]
        ds = self._ds
        _check_load(ds, load)
        if self.stage == "profiles":  # brittle: u0 = u_s, F/(k u_s) = F/(k u0)
            return ds["force_ratio"].sel(load=load)
        point = _select(ds, crit.parameter_names, params, crit.name)
        return ds["force"].sel(load=load, **point)

    # ---- helpers --------------------------------------------------------------------------------
    def _own_criterion(self, what: str):
        if self.stage == md.ADMISSIBILITY:
            raise ValueError(
                f"ds.atlas.{what} needs a criterion cube or the profiles cube (the admissibility "
                "cube stores masks only)"
            )
        return self.criterion

    def _mask(self, criterion, params) -> tuple[np.ndarray, np.ndarray]:
        """The 1-D admissibility mask over v at the parameter point, and the speeds."""
        ds, stage = self._ds, self.stage
        if stage == md.ADMISSIBILITY:
            crit = self._summarised(criterion)
            # the parameter coordinates by their declared names (d of structural_temporal is
            # stored as structural_temporal_d next to D)
            view = ds if crit is None else md.admissibility_view(ds, crit)
            name = "brittle" if crit is None else crit.name
            names = () if crit is None else crit.parameter_names
            point = _select(view, names, params, name)
            mask = view[name].sel(**point)
        else:
            if criterion is not None and criterion != self.criterion.name:
                raise ValueError(f"this is the cube of {stage!r}, not of {criterion!r}")
            crit = self.criterion
            name = "brittle_admissible" if stage == "profiles" else "admissible"
            point = _select(ds, () if stage == "profiles" else crit.parameter_names, params, stage)
            mask = ds[name].sel(**point)
        return np.asarray(mask.values, dtype=bool), np.asarray(ds["v"].values, dtype=float)

    def _summarised(self, criterion):
        """The admissibility cube's criterion named ``criterion`` (None or "brittle": the
        brittle mask)."""
        if criterion is None or _mask_elsewhere(criterion):
            return None
        name = getattr(criterion, "name", criterion)
        for crit in self.criteria:
            if crit.name == name:
                return crit
        names = ["brittle", *(c.name for c in self.criteria)]
        raise ValueError(f"criterion must be one of {names}; got {name!r}")


def _mask_elsewhere(criterion) -> bool:
    """Whether the criterion has no cube of its own, its mask being another cube's (brittle:
    the profiles cube's, stored in the admissibility cube as the brittle mask)."""
    try:
        return get_criterion(criterion).mask_source is not None
    except ValueError:  # not a criterion: the caller names the valid ones
        return False


def _check_load(ds: xr.Dataset, load) -> None:
    loads = [str(x) for x in ds["load"].values]
    if load not in loads:
        raise ValueError(f"load must be one of {loads}; got {load!r}")


def _select(ds: xr.Dataset, names, params: dict, owner: str) -> dict:
    """``{name: value}`` of grid points, each value exactly on the cube's grid (ValueError
    naming the parameter, its nearest grid values, or what is missing or unknown)."""
    unknown = sorted(set(params) - set(names))
    if unknown:
        raise ValueError(f"{owner} takes parameters {list(names)}; got unknown {unknown}")
    point = {}
    for name in names:
        if name not in params:
            raise ValueError(f"{owner}: give {name}= (one of its grid values)")
        grid = np.asarray(ds[name].values, dtype=float)
        x = float(params[name])
        hit = np.flatnonzero(np.isclose(grid, x, rtol=1e-12, atol=0.0))
        if hit.size == 0:
            below, above = grid[grid < x], grid[grid > x]
            near = [f"{g:g}" for g in (below[-1:].tolist() + above[:1].tolist())]
            raise ValueError(
                f"{name} = {x:g} is not on the cube's grid (nearest: {', '.join(near)}); "
                f"ds.atlas.query answers between grid points"
            )
        point[name] = grid[hit[0]]
    return point

"""Validated, immutable configuration of an atlas run: the grids and the numerical settings.

A configuration is read from TOML. The embedded default lives in the package
(``atlas/configs/default.toml``); a user file overrides any subset of its keys (deep merge),
so ``make atlas CONFIG=file.toml`` with a file holding only ``[grid.tau]`` changes only tau.

Units: lattice spacing 1, k = M = 1, v_c = 1. Speeds ``v`` are v/v_c for every lattice (the API,
the configuration and the cubes use the same unit); ``eta`` is the moving coordinate x - vt in
lattice spacings; ``tau`` and ``D`` are in units of spacing/v_c.

The configuration follows the criteria registry (``atlas.criteria.registry``): ``criteria`` lists
the criteria to build cubes for (registered names, ``"module:attribute"`` or
``"path/file.py:attribute"``, a relative file path being taken relative to the configuration file
that names it; default: the built-in criteria that have cubes), and each parameter of each listed
criterion gets a grid ``[grid.<parameter>]``, by default the parameter's ``default_grid``,
validated against its declared range. Grids of registered criteria that are not listed are
ignored (so the embedded defaults may carry them).

A grid is given either as ``{start, stop, step}`` (stop included) or as an explicit
``values = [...]`` list.

The lattice: ``[lattice]`` with ``name`` (a registered lattice, ``atlas.lattices.registry``:
"chain" with ``gamma``, ``beta``; "strip" with ``rows``, ``beta``; plug-ins) and its parameters,
parsed by ``atlas.lattices.registry.lattice_from_mapping`` (default: Slepyan's chain, the
paper's). Its mapping (``Lattice.to_mapping``) is part of the stored configuration and its hash.
Without a ``[grid.v]`` the speed grid covers the lattice's supported ranges
(``Lattice.default_speed_grid``: 0.02, 0.021, ..., 0.98 for Slepyan's chain); a given grid must
lie in the lattice's supported ranges, speeds in a band without a steady state being kept and
flagged in the cubes. One numeric parameter may be a grid table (a swept lattice,
``config.lattice_points()``; run by ``pipelines.lattice_sweep``, one cube set per point).

Every grid must be non-empty, finite, strictly increasing and of a sane size; every bad value
raises ``ValueError`` naming the key and its valid range.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from atlas.cubes.schema import STORES
from atlas.lattices.base import Lattice
from atlas.lattices.chain import CHAIN
from atlas.lattices.registry import get_lattice_class, lattice_from_mapping

__all__ = [
    "GRID_NAMES",
    "MAX_GRID_POINTS",
    "MAX_PROFILE_POINTS",
    "AtlasConfig",
    "GridSpec",
    "config_from_mapping",
    "load_config",
    "merge_config",
]

#: the grids every configuration has; the criteria's parameter grids follow them
BASE_GRIDS = ("v", "eta")
#: the grids of the default configuration (kept for readers that list them)
GRID_NAMES = ("v", "eta", "tau", "D")

# Largest number of points per grid. The default atlas uses 961 / 1921 / 200 / 200; ten times
# finer is still a legitimate study, a million speeds is a typo.
MAX_GRID_POINTS = {"v": 20_001, "eta": 200_001, "tau": 20_001, "D": 20_001}
MAX_PARAMETER_POINTS = 20_001  # any other criterion parameter
# w(v, eta) is held in memory as float64: 2.5e7 points = 200 MB, a tenth of the 2 GB budget.
MAX_PROFILE_POINTS = 25_000_000

# Open/closed ranges per grid, for the error messages and the checks below.
_RANGES = {
    "eta": (-math.inf, math.inf, "finite values containing the tip eta = 0 in its interior"),
    "tau": (0.0, math.inf, "tau > 0 (units of spacing/v_c)"),
    "D": (0.0, math.inf, "D > 0 (units of spacing/v_c)"),
}

_TOP_KEYS = {"title", "criteria", "grid", "loads", "numerics", "lattice", "output"}
#: keys of the ``[output]`` table: how the cubes are stored (not what they hold)
_OUTPUT_KEYS = {"store"}
_NUMERIC_KEYS = {"chunk_v", "ahead_step", "ahead_extent"}
# The criteria read w and W ahead of the tip on 0..ahead_extent (atlas.steady.samples.AheadSamples);
# window means need v*tau <= ahead_extent - AHEAD_MARGIN (the far-field check of
# atlas.criteria.incubation.window_mean_excess uses the last 10 spacings).
AHEAD_MARGIN = 10.0
MAX_AHEAD_POINTS = 100_001


@dataclass(frozen=True)
class GridSpec:
    """One 1-D grid: either an arithmetic progression (stop included) or explicit values."""

    name: str
    start: float | None = None
    stop: float | None = None
    step: float | None = None
    explicit: tuple[float, ...] | None = None

    @classmethod
    def from_mapping(cls, name: str, spec: Mapping[str, Any]) -> GridSpec:
        key = f"grid.{name}"
        if not isinstance(spec, Mapping):
            raise type_error(key, "a table {start, stop, step} or {values = [...]}", spec)
        keys = set(spec)
        if keys == {"values"}:
            vals = spec["values"]
            if not isinstance(vals, list | tuple):
                raise type_error(f"{key}.values", "a list of numbers", vals)
            for i, x in enumerate(vals):
                if not is_number(x):
                    raise type_error(f"{key}.values[{i}]", "a number", x)
            return cls(name, explicit=tuple(float(x) for x in vals))
        if keys == {"start", "stop", "step"}:
            for k in ("start", "stop", "step"):
                if not is_number(spec[k]):
                    raise type_error(f"{key}.{k}", "a number", spec[k])
            start, stop, step = (float(spec[k]) for k in ("start", "stop", "step"))
            return cls(name, start=start, stop=stop, step=step)
        raise ValueError(
            f"{key}: expected keys {{start, stop, step}} or {{values}}, got {sorted(keys)}"
        )

    def values(self) -> np.ndarray:
        """The grid points (float64, read-only), validated."""
        name = self.name
        if self.explicit is not None:
            x = np.asarray(self.explicit, dtype=np.float64)
        else:
            start, stop, step = self.start, self.stop, self.step
            if not all(math.isfinite(t) for t in (start, stop, step)):
                raise ValueError(f"grid.{name}: start, stop, step must be finite")
            if step <= 0:
                raise ValueError(f"grid.{name}.step must be > 0, got {step}")
            if stop < start:
                raise ValueError(
                    f"grid.{name}: stop ({stop}) must be >= start ({start}) (grid must be sorted)"
                )
            nsteps = (stop - start) / step
            if nsteps + 1 > _max_points(name):
                raise ValueError(
                    f"grid.{name}: {math.floor(nsteps) + 1} points exceeds the limit of "
                    f"{_max_points(name)}"
                )
            n = round(nsteps)
            # The step must divide the range: a silent truncation of the last point would
            # change the grid the user asked for.
            if abs(nsteps - n) > 1e-9 * max(1.0, abs(nsteps)):
                raise ValueError(
                    f"grid.{name}: step {step} does not divide [start, stop] = [{start}, {stop}]"
                )
            # Rounding to 12 decimals makes 0.02 + 3*0.001 the double nearest 0.023, so users
            # can select speeds by their decimal value; grids stay exactly reproducible.
            x = np.round(start + step * np.arange(n + 1, dtype=np.float64), 12)
        if x.ndim != 1 or x.size == 0:
            raise ValueError(f"grid.{name}: the grid is empty")
        if x.size > _max_points(name):
            raise ValueError(
                f"grid.{name}: {x.size} points exceeds the limit of {_max_points(name)}"
            )
        if not np.all(np.isfinite(x)):
            raise ValueError(f"grid.{name}: values must be finite")
        if x.size > 1 and not np.all(np.diff(x) > 0):
            raise ValueError(f"grid.{name}: values must be sorted, strictly increasing")
        # criterion parameters without an entry here are checked against their declared range
        lo, hi, text = _RANGES.get(name, (-math.inf, math.inf, ""))
        if name == "eta":
            if not (x[0] < 0.0 < x[-1]):
                raise ValueError(f"grid.eta: must be {text}, got [{x[0]}, {x[-1]}]")
        elif not (np.all(x > lo) and np.all(x < hi)):
            bad = x[(x <= lo) | (x >= hi)][0]
            raise ValueError(f"grid.{name}: values must satisfy {text}; got {bad}")
        x.flags.writeable = False
        return x

    def to_mapping(self) -> dict[str, Any]:
        if self.explicit is not None:
            return {"values": list(self.explicit)}
        return {"start": self.start, "stop": self.stop, "step": self.step}


@dataclass(frozen=True)
class AtlasConfig:
    """A complete, validated atlas configuration (immutable).

    Attributes
    ----------
    title : str
        Title written into every cube.
    grids : dict name -> GridSpec
        ``v`` (v/v_c), ``eta`` (lattice spacings), ``tau`` and ``D`` (spacing/v_c).
        Without ``v``: the lattice's default speed grid (``speed_grid_default``).
    loads : tuple of str
        Load cases (names from ``atlas.LOAD_CASES``) for the force relations.
    chunk_v : int
        Speeds per parallel task. Part of the configuration, not of the scheduler choice, so
        serial, threaded and distributed runs split the work identically.
    ahead_step, ahead_extent : float
        Sampling of w and W = int_0 w ahead of the tip stored for the criteria (lattice
        spacings): eta = 0, ahead_step, ..., ahead_extent.
    criteria : tuple of str
        The criteria with cubes, as named in the configuration (registry names,
        ``module:attribute`` or an absolute ``file.py:attribute``); ``grids`` holds a grid for
        each of their parameters. ``None``: the built-in criteria that have cubes.
    lattice : atlas.lattices.base.Lattice
        The lattice (default Slepyan's chain). For a swept configuration: the lattice with the
        swept parameter at its first grid value (the stages refuse swept configurations; see
        ``lattice_points``).
    lattice_sweep : GridSpec or None
        The swept lattice parameter (its ``name`` is the parameter's) and its grid.
    store : str
        ``[output] store``: "netcdf" (default: one ``<stage>.nc`` file per cube) or "zarr" (one
        ``<stage>.zarr`` store per cube, chunked along v, for large sweeps and clusters). How
        the cubes are stored, not what they hold: not part of ``to_mapping``, the stored
        configuration or its hash, so both stores hold identical cubes.
    """

    title: str
    grids: dict[str, GridSpec] = field(hash=False)
    loads: tuple[str, ...]
    chunk_v: int
    ahead_step: float = 1.0 / 256.0
    ahead_extent: float = 40.0
    criteria: tuple[str, ...] | None = None
    lattice: Lattice = CHAIN
    lattice_sweep: GridSpec | None = None
    store: str = "netcdf"

    def __post_init__(self) -> None:
        # lazy: keeps numba, scipy off this module's import
        from atlas.criteria.registry import default_criteria

        if not isinstance(self.lattice, Lattice):
            raise ValueError(
                f"lattice must be an atlas.lattices.base.Lattice; got {self.lattice!r}"
            )

        specs = default_criteria() if self.criteria is None else tuple(self.criteria)
        object.__setattr__(self, "criteria", specs)
        object.__setattr__(self, "_v_default", "v" not in self.grids)
        objects = _criteria_objects(specs)
        names = _grid_names(objects)
        missing = [n for n in names if n not in self.grids and n != "v"]
        if missing:
            raise ValueError(f"grid: missing grids {missing}")
        unknown = sorted(set(self.grids) - set(names))
        if unknown:
            raise ValueError(
                f"grid: unknown grids {unknown}; valid {list(names)} (v, eta and the parameters "
                "of the configured criteria)"
            )
        if self.lattice_sweep is None and "v" not in self.grids:
            grids = dict(self.grids)
            grids["v"] = GridSpec.from_mapping("v", self.lattice.default_speed_grid())
            object.__setattr__(self, "grids", {n: grids[n] for n in names})
        arrays = {name: self.grids[name].values() for name in names if name in self.grids}
        if self.lattice_sweep is not None:
            # every point is validated now (lattice, speeds, windows): a bad point writes nothing
            points = self.lattice_points()
            object.__setattr__(self, "_arrays", points[0][1]._arrays)
            object.__setattr__(self, "_criteria", points[0][1]._criteria)
            return
        _check_lattice_speeds(arrays["v"], self.lattice)
        for crit in objects:
            for par in crit.parameters:
                par.validate(arrays[par.name], where="grid.")
        v, eta = arrays["v"], arrays["eta"]
        if v.size * eta.size > MAX_PROFILE_POINTS:
            raise ValueError(
                f"grid: v x eta = {v.size} x {eta.size} profile points exceeds the limit of "
                f"{MAX_PROFILE_POINTS}"
            )
        step, extent = self.ahead_step, self.ahead_extent
        for key, val in (("ahead_step", step), ("ahead_extent", extent)):
            if isinstance(val, bool) or not isinstance(val, int | float) or not math.isfinite(val):
                raise ValueError(f"numerics.{key} must be a finite number, got {val!r}")
        if not 0 < step <= 0.25:
            raise ValueError(
                f"numerics.ahead_step must be in (0, 0.25] lattice spacings, got {step}"
            )
        n_ahead = extent / step
        if not 1 <= n_ahead <= MAX_AHEAD_POINTS or abs(n_ahead - round(n_ahead)) > 1e-9 * n_ahead:
            raise ValueError(
                f"numerics.ahead_extent / ahead_step must be an integer in [1, {MAX_AHEAD_POINTS}],"
                f" got {extent} / {step}"
            )
        if v.size * (round(n_ahead) + 1) > MAX_PROFILE_POINTS:
            raise ValueError(
                f"numerics: v x eta_ahead = {v.size} x {round(n_ahead) + 1} samples exceeds the "
                f"limit of {MAX_PROFILE_POINTS}"
            )
        # Each criterion's windows (e.g. [eta', eta' + v tau]) must fit inside the samples.
        for crit in objects:
            grid = {p: arrays[p] for p in crit.parameter_names}
            reach = float(crit.required_ahead_extent(float(v[-1]), grid))
            if extent < reach:
                rule = crit.ahead_extent_rule
                raise ValueError(
                    f"numerics.ahead_extent must be >= {rule + ' = ' if rule else ''}"
                    f"{reach:.6g} lattice spacings (criterion {crit.name}); got {extent}"
                )
        if not isinstance(self.chunk_v, int) or isinstance(self.chunk_v, bool):
            raise ValueError(
                f"numerics.chunk_v must be an integer in [1, 100000], got {self.chunk_v!r}"
            )
        if not 1 <= self.chunk_v <= 100_000:
            raise ValueError(f"numerics.chunk_v must be in [1, 100000], got {self.chunk_v}")
        if not self.loads:
            raise ValueError("loads: at least one load case is required")
        if len(set(self.loads)) != len(self.loads):
            raise ValueError(f"loads: duplicate load cases in {list(self.loads)}")
        object.__setattr__(self, "_arrays", arrays)
        object.__setattr__(self, "_criteria", objects)

    # ---- the lattice --------------------------------------------------------------------------
    @property
    def swept_parameter(self) -> str | None:
        """The swept lattice parameter's name if the configuration sweeps one, else None."""
        return None if self.lattice_sweep is None else self.lattice_sweep.name

    @property
    def speed_grid_default(self) -> bool:
        """The speed grid is the lattice's default (the configuration gives no [grid.v])."""
        return self._v_default

    def lattice_points(self) -> list[tuple[float, AtlasConfig]]:
        """(value, configuration of that single lattice) for each point of the swept
        parameter, in grid order; ``[(None, self)]`` for a configuration without a sweep.
        Without a [grid.v] each point gets its own lattice's default speed grid."""
        if self.lattice_sweep is None:
            return [(None, self)]
        from dataclasses import replace

        key = self.lattice_sweep.name
        base = self.lattice.to_mapping()
        grids = {n: g for n, g in self.grids.items() if not (n == "v" and self._v_default)}
        out = []
        for x in self.lattice_sweep.values():
            lat = lattice_from_mapping({**base, key: float(x)})
            title = f"{self.title} [{lat.label}]"
            out.append(
                (float(x), replace(self, title=title, lattice=lat, lattice_sweep=None, grids=grids))
            )
        return out

    def require_single_lattice(self) -> Lattice:
        """The lattice of a configuration without a sweep (the stages' entry check)."""
        if self.lattice_sweep is not None:
            raise ValueError(
                f"lattice.{self.lattice_sweep.name} is a grid (a swept lattice): run it with "
                "`python -m pipelines.lattice_sweep --config FILE` (make lattice-sweep), which "
                "writes one cube set per lattice point"
            )
        return self.lattice

    @property
    def grid_names(self) -> tuple[str, ...]:
        """v, eta, then the parameters of the criteria in their order (no repeats)."""
        return tuple(self._arrays)

    @property
    def cube_criteria(self) -> tuple:
        """The configured criteria (``atlas.criteria.Criterion`` objects), in order."""
        return self._criteria

    def criterion(self, name: str):
        """The configured criterion called ``name`` (its cube stage)."""
        for crit in self._criteria:
            if crit.name == name:
                return crit
        raise ValueError(
            f"criterion {name!r} is not in the configuration's criteria "
            f"{[c.name for c in self._criteria]}; add it to the `criteria` list"
        )

    def parameter_grid(self, criterion) -> dict[str, np.ndarray]:
        """The outer grid of ``criterion``: its parameters' arrays, in declaration order."""
        return {p: self._arrays[p] for p in criterion.parameter_names}

    @property
    def eta_ahead(self) -> np.ndarray:
        """Sample points eta = 0..ahead_extent of the stored w, W ahead of the tip."""
        return np.arange(round(self.ahead_extent / self.ahead_step) + 1) * self.ahead_step

    @property
    def v(self) -> np.ndarray:
        return self._arrays["v"]

    @property
    def eta(self) -> np.ndarray:
        return self._arrays["eta"]

    @property
    def tau(self) -> np.ndarray:
        return self.grid("tau")

    @property
    def D(self) -> np.ndarray:  # noqa: N802 - the paper's symbol
        return self.grid("D")

    def grid(self, name: str) -> np.ndarray:
        if name not in self._arrays:
            raise ValueError(f"grid name must be one of {list(self._arrays)}, got {name!r}")
        return self._arrays[name]

    def to_mapping(self) -> dict[str, Any]:
        """A plain mapping that round-trips through ``config_from_mapping``."""
        return {
            "title": self.title,
            "criteria": list(self.criteria),
            "grid": {
                name: self.grids[name].to_mapping()
                for name in self._arrays
                if name in self.grids
                and not (name == "v" and self._v_default and self.lattice_sweep)
            },
            "loads": list(self.loads),
            "lattice": self._lattice_mapping(),
            "numerics": {
                "chunk_v": self.chunk_v,
                "ahead_step": self.ahead_step,
                "ahead_extent": self.ahead_extent,
            },
        }

    def _lattice_mapping(self) -> dict[str, Any]:
        out: dict[str, Any] = self.lattice.to_mapping()
        if self.lattice_sweep is not None:
            out[self.lattice_sweep.name] = self.lattice_sweep.to_mapping()
        return out

    def to_json(self) -> str:
        """Canonical JSON text (sorted keys): stored in every cube."""
        return json.dumps(self.to_mapping(), sort_keys=True, separators=(",", ":"))

    @cached_property
    def sha256(self) -> str:
        return hashlib.sha256(self.to_json().encode()).hexdigest()

    def describe(self) -> str:
        """One-line summary of the grids, for history lines and progress output."""
        parts = []
        for name, x in self._arrays.items():
            parts.append(f"{name}=[{x[0]:g}..{x[-1]:g}]x{x.size}")
        if self.lattice_sweep is not None:
            x = self.lattice_sweep.values()
            swept = f"{self.lattice_sweep.name}=[{x[0]:g}..{x[-1]:g}]x{x.size}"
            lattice = f"lattice={self.lattice.name}({swept})"
        else:
            lattice = f"lattice={self.lattice.label}"
        return (
            " ".join(parts)
            + f" loads={','.join(self.loads)} ahead=0..{self.ahead_extent:g}/{self.ahead_step:g}"
            + f" {lattice}"
        )


def merge_config(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """Deep merge: tables merge key by key, everything else in ``override`` replaces.

    A grid table merges too (``[grid.v] step = 0.01`` keeps the default start and stop), unless
    the override switches its form between ``{start, stop, step}`` and ``{values}``: then it
    replaces the grid whole, since the two forms must not mix.
    """
    return _merge(base, override, ())


def _merge(base: Mapping[str, Any], override: Mapping[str, Any], where: tuple) -> dict[str, Any]:
    out = copy.deepcopy(dict(base))
    for key, val in override.items():
        if isinstance(val, Mapping) and isinstance(out.get(key), Mapping):
            if where == ("grid",) and grid_form(val) != grid_form(out[key]):
                out[key] = copy.deepcopy(dict(val))
            else:
                out[key] = _merge(out[key], val, (*where, key))
        else:
            out[key] = copy.deepcopy(val)
    return out


_RANGE_KEYS = frozenset({"start", "stop", "step"})


def grid_form(spec: Mapping[str, Any]) -> str:
    """``"range"`` (keys among start/stop/step), ``"values"`` ({values}) or ``"mixed"``."""
    keys = set(spec)
    if keys and keys <= _RANGE_KEYS:
        return "range"
    if keys == {"values"}:
        return "values"
    return "mixed"


def is_number(x: Any) -> bool:
    """A TOML number: int or float, never a bool (``True`` is an int in Python) or a string."""
    return isinstance(x, int | float) and not isinstance(x, bool)


def _type_name(x: Any) -> str:
    return {
        bool: "boolean",
        str: "string",
        int: "integer",
        float: "float",
        list: "array",
        tuple: "array",
        dict: "table",
    }.get(type(x), "table" if isinstance(x, Mapping) else type(x).__name__)


def type_error(key: str, expected: str, got: Any) -> ValueError:
    """One line naming the key, what was expected and what was given (never coerced)."""
    text = repr(got)
    if len(text) > 60:
        text = text[:57] + "..."
    return ValueError(f"{key}: expected {expected}, got {_type_name(got)} {text}")


def config_from_mapping(data: Mapping[str, Any]) -> AtlasConfig:
    """Validate a plain mapping (parsed TOML) into an ``AtlasConfig``."""
    if not isinstance(data, Mapping):
        raise type_error("config", "a table of keys", data)
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise ValueError(f"config: unknown keys {sorted(unknown)}; valid keys {sorted(_TOP_KEYS)}")
    if "grid" not in data:
        raise ValueError("config: missing table [grid]")
    grid = data["grid"]
    if not isinstance(grid, Mapping):
        raise type_error("grid", "a table of grids [grid.v], [grid.eta], ...", grid)
    criteria = _validate_criteria(data.get("criteria"))
    lattice, sweep = _parse_lattice(data.get("lattice"))
    grids = _criteria_grids(grid, criteria)

    numerics = data.get("numerics", {})
    if not isinstance(numerics, Mapping):
        raise type_error("numerics", "a table [numerics]", numerics)
    unknown = set(numerics) - _NUMERIC_KEYS
    if unknown:
        raise ValueError(f"numerics: unknown keys {sorted(unknown)}; valid {sorted(_NUMERIC_KEYS)}")
    chunk_v = numerics.get("chunk_v", 32)
    if not isinstance(chunk_v, int) or isinstance(chunk_v, bool):
        raise type_error("numerics.chunk_v", "an integer in [1, 100000]", chunk_v)
    ahead = {k: numerics[k] for k in ("ahead_step", "ahead_extent") if k in numerics}
    for k, val in ahead.items():
        if not is_number(val):
            raise type_error(f"numerics.{k}", "a number (lattice spacings)", val)

    loads = _validate_loads(data.get("loads", "all"))
    store = _parse_output(data.get("output", {}))
    title = data.get("title", "Admissibility atlas of Slepyan's chain")
    if not isinstance(title, str):
        raise type_error("title", "a non-empty string", title)
    if not title.strip():
        raise ValueError("title: expected a non-empty string, got an empty one")
    return AtlasConfig(
        title=title,
        grids=grids,
        loads=loads,
        chunk_v=chunk_v,
        criteria=criteria,
        lattice=lattice,
        lattice_sweep=sweep,
        store=store,
        **ahead,
    )


def _parse_output(table: Any) -> str:
    """The ``[output]`` table: the store of the cubes ("netcdf" or "zarr")."""
    if not isinstance(table, Mapping):
        raise type_error("output", 'a table [output] with store = "netcdf" or "zarr"', table)
    unknown = set(table) - _OUTPUT_KEYS
    if unknown:
        raise ValueError(f"output: unknown keys {sorted(unknown)}; valid {sorted(_OUTPUT_KEYS)}")
    store = table.get("store", "netcdf")
    if store not in STORES:
        raise ValueError(f"output.store must be one of {list(STORES)}; got {store!r}")
    return store


def _speed_grid_over_default(grid: Mapping[str, Any], lattice: Lattice) -> Mapping[str, Any]:
    """A partial [grid.v] range ({step = 0.01} alone, say) merged over the lattice's default
    speed grid, as any grid table merges over the embedded default's."""
    spec = grid.get("v")
    if not isinstance(spec, Mapping) or grid_form(spec) != "range" or set(spec) == _RANGE_KEYS:
        return grid
    default = lattice.default_speed_grid()
    if set(default) != _RANGE_KEYS:
        return grid  # the lattice's default is a list of values: nothing to merge into
    return {**grid, "v": {**default, **spec}}


def _check_lattice_speeds(v: np.ndarray, lattice: Lattice) -> None:
    """grid.v for ``lattice`` (units of v_c): every speed inside its supported ranges, or in a
    band between them where no steady state exists (kept, and flagged in the cubes)."""
    lo, hi = lattice.low_speed_limit, lattice.top_speed
    for x in v:
        problem = lattice.speed_problem(float(x), "grid.v")
        if problem is None:
            continue
        band = lattice.band(float(x))
        if lo <= x < hi and band is not None and not band.steady:
            continue  # a forbidden band between supported ones: no steady state, flagged
        raise ValueError(problem)


def _parse_lattice(table: Any) -> tuple[Lattice, GridSpec | None]:
    """The ``[lattice]`` table: (lattice, swept parameter grid or None). One numeric parameter
    may be a grid table ({start, stop, step} or {values})."""
    if table is None:
        return CHAIN, None
    if not isinstance(table, Mapping):
        raise type_error("lattice", 'a table {name = "chain", gamma = ..., beta = ...}', table)
    scalar = dict(table)
    try:
        cls = get_lattice_class(scalar.get("name", "chain"))
    except ValueError as exc:
        raise ValueError(f"lattice: {exc}".replace("lattice: lattice", "lattice")) from None
    swept = [k for k in cls.parameter_names() if isinstance(table.get(k), Mapping)]
    if len(swept) > 1:
        raise ValueError(
            f"lattice: at most one of {', '.join(cls.parameter_names())} may be a grid; got grids "
            f"for {swept}"
        )
    sweep = None
    if swept:
        key = swept[0]
        try:
            sweep = GridSpec.from_mapping(key, table[key])
            values = sweep.values()
        except ValueError as exc:
            raise ValueError(str(exc).replace(f"grid.{key}", f"lattice.{key}")) from None
        for x in values:  # each point must be a valid lattice (one line naming the parameter)
            try:
                lattice_from_mapping({**scalar, key: float(x)})
            except ValueError as exc:
                raise ValueError(f"lattice: {exc}".replace("lattice: lattice", "lattice")) from None
        scalar[key] = float(values[0])
    try:
        lattice = lattice_from_mapping(scalar)
    except ValueError as exc:
        raise ValueError(f"lattice: {exc}".replace("lattice: lattice", "lattice")) from None
    return lattice, sweep


def _max_points(name: str) -> int:
    return MAX_GRID_POINTS.get(name, MAX_PARAMETER_POINTS)


def _criteria_objects(specs) -> tuple:
    # lazy: keeps numba, scipy off this module's import
    from atlas.criteria.registry import get_criterion

    objects = tuple(get_criterion(s) for s in specs)
    names = [c.name for c in objects]
    for crit in objects:
        if not crit.has_cube:
            raise ValueError(
                f"criteria: {crit.name!r} has no cube of its own (the brittle mask is in "
                "profiles.nc); list only criteria with cubes"
            )
        if names.count(crit.name) > 1:
            raise ValueError(f"criteria: {crit.name!r} is listed twice")
    return objects


def _grid_names(objects) -> tuple[str, ...]:
    names = list(BASE_GRIDS)
    for crit in objects:
        names += [p for p in crit.parameter_names if p not in names]
    return tuple(names)


def _validate_criteria(criteria: Any) -> tuple[str, ...] | None:
    """The ``criteria`` list (None: the default); each entry resolved through the registry."""
    if criteria is None:
        return None
    if not isinstance(criteria, list | tuple) or not all(
        isinstance(x, str) and x.strip() for x in criteria
    ):
        raise ValueError(
            "criteria: expected a list of criterion names, 'module:attribute' or "
            "'file.py:attribute' strings"
        )
    if not criteria:  # it used to build the profiles only, silently
        raise ValueError(
            'criteria = [] names no criterion: list at least one (e.g. ["incubation"]) or leave '
            "the key out for the default ones; the profiles alone are `atlas stage profiles`"
        )
    return tuple(criteria)


def _criteria_grids(grid: Mapping[str, Any], criteria) -> dict[str, GridSpec]:
    """GridSpecs of v, eta and every parameter of the listed criteria (declared defaults for
    the parameters the configuration does not give)."""
    # lazy: keeps numba, scipy off this module's import
    from atlas.criteria.registry import default_criteria, get_criterion, registered

    specs = default_criteria() if criteria is None else criteria
    objects = _criteria_objects(specs)
    names = _grid_names(objects)
    # grids of registered criteria that are not listed are ignored; anything else is a typo
    known = set(names) | {p for n in registered() for p in get_criterion(n).parameter_names}
    unknown = sorted(set(grid) - known)
    if unknown:
        raise ValueError(
            f"grid: unknown grids {unknown}; valid {list(names)} (v, eta and the parameters "
            "of the configured criteria)"
        )
    # without [grid.v] the lattice's default speed grid is taken (AtlasConfig)
    missing = [g for g in BASE_GRIDS if g not in grid and g != "v"]
    if missing:
        raise ValueError(f"grid: missing grids {missing}")
    defaults = {}
    for crit in objects:
        for par in crit.parameters:
            defaults.setdefault(par.name, par.default_grid)
    return {
        name: GridSpec.from_mapping(name, grid[name] if name in grid else defaults[name])
        for name in names
        if name in grid or name != "v"
    }


def _resolve_plugin_paths(criteria: Any, base: Path) -> Any:
    """``file.py:attribute`` entries of a configuration file, made absolute relative to it."""
    if not isinstance(criteria, list | tuple):
        return criteria
    out = []
    for spec in criteria:
        if isinstance(spec, str) and ":" in spec:
            target, _, attr = spec.rpartition(":")
            if target.endswith(".py") and not Path(target).expanduser().is_absolute():
                spec = f"{(base / target).resolve()}:{attr}"
        out.append(spec)
    return out


def _validate_loads(loads: Any) -> tuple[str, ...]:
    from atlas.steady.loads import LOAD_CASES  # lazy: keeps scipy off this module's import

    expected = f'"all" or a list of names from {list(LOAD_CASES)}'
    if isinstance(loads, str) and loads == "all":
        return tuple(LOAD_CASES)
    if not isinstance(loads, list | tuple):
        raise type_error("loads", expected, loads)
    for i, x in enumerate(loads):
        if not isinstance(x, str):
            raise type_error(f"loads[{i}]", f"a load case name from {list(LOAD_CASES)}", x)
    bad = [x for x in loads if x not in LOAD_CASES]
    if bad:
        raise ValueError(f"loads: unknown load cases {bad}; valid {list(LOAD_CASES)}")
    return tuple(loads)


def load_config(
    path: str | Path | None = None, *, default: str | Path | None = None
) -> AtlasConfig:
    """Read and validate a configuration.

    Parameters
    ----------
    path : path-like, optional
        User TOML file; its keys override ``default``. ``None`` means the default alone.
    default : path-like, optional
        Base TOML file (the embedded default config). ``None`` means ``path`` is complete.
    """
    if path is None and default is None:
        raise ValueError("load_config: give a config path, a default path, or both")
    data: dict[str, Any] = {}
    for p in (default, path):
        if p is None:
            continue
        p = Path(p)
        if p.is_dir():
            raise ValueError(f"config file {str(p)!r} is a directory, not a TOML file")
        if not p.is_file():
            raise ValueError(f"config file {str(p)!r} does not exist")
        try:
            with p.open("rb") as fh:
                layer = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"config file {str(p)!r} is not valid TOML: {exc}") from None
        if "criteria" in layer:  # plug-in files are named relative to the file naming them
            layer["criteria"] = _resolve_plugin_paths(layer["criteria"], p.resolve().parent)
        data = merge_config(data, layer)
    if isinstance(data.get("grid"), Mapping):  # a partial [grid.v] over the lattice's default
        lattice = _parse_lattice(data.get("lattice"))[0]
        data["grid"] = _speed_grid_over_default(data["grid"], lattice)
    return config_from_mapping(data)

"""Validated, immutable configuration of an atlas run: the grids and the numerical settings.

A configuration is read from TOML. The embedded default lives in the package
(``atlas/configs/default.toml``); a user file overrides any subset of its keys (deep merge),
so ``make atlas CONFIG=file.toml`` with a file holding only ``[grid.tau]`` changes only tau.

Units: lattice spacing 1, k = M = 1, v_c = 1. Speeds ``v`` are v/v_c in (0, 1); ``eta`` is the
moving coordinate x - vt in lattice spacings; ``tau`` and ``D`` are in units of spacing/v_c.

A grid is given either as ``{start, stop, step}`` (stop included) or as an explicit
``values = [...]`` list. Every grid must be non-empty, finite, strictly increasing and of a
sane size; every bad value raises ``ValueError`` naming the key and its valid range.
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

from .parameters import MIN_SPEED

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

GRID_NAMES = ("v", "eta", "tau", "D")

# Largest number of points per grid. The default atlas uses 961 / 1921 / 200 / 200; ten times
# finer is still a legitimate study, a million speeds is a typo.
MAX_GRID_POINTS = {"v": 20_001, "eta": 200_001, "tau": 20_001, "D": 20_001}
# w(v, eta) is held in memory as float64: 2.5e7 points = 200 MB, a tenth of the 2 GB budget.
MAX_PROFILE_POINTS = 25_000_000

# Open/closed ranges per grid, for the error messages and the checks below.
_RANGES = {
    "v": (0.0, 1.0, "0 < v < 1 (subsonic speeds v/v_c, the open interval (0, 1))"),
    "eta": (-math.inf, math.inf, "finite values containing the tip eta = 0 in its interior"),
    "tau": (0.0, math.inf, "tau > 0 (units of spacing/v_c)"),
    "D": (0.0, math.inf, "D > 0 (units of spacing/v_c)"),
}

_TOP_KEYS = {"title", "grid", "loads", "numerics"}
_NUMERIC_KEYS = {"chunk_v", "ahead_step", "ahead_extent"}
# The criteria read w and W ahead of the tip on 0..ahead_extent (atlas.samples.AheadSamples);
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
        if not isinstance(spec, Mapping):
            raise ValueError(f"grid.{name}: expected a table {{start, stop, step}} or {{values}}")
        keys = set(spec)
        if keys == {"values"}:
            vals = spec["values"]
            if not isinstance(vals, list | tuple):
                raise ValueError(f"grid.{name}.values: expected a list of numbers")
            try:
                explicit = tuple(float(x) for x in vals)
            except (TypeError, ValueError):
                raise ValueError(f"grid.{name}.values: expected a list of numbers") from None
            return cls(name, explicit=explicit)
        if keys == {"start", "stop", "step"}:
            try:
                start, stop, step = (float(spec[k]) for k in ("start", "stop", "step"))
            except (TypeError, ValueError):
                raise ValueError(f"grid.{name}: start, stop, step must be numbers") from None
            return cls(name, start=start, stop=stop, step=step)
        raise ValueError(
            f"grid.{name}: expected keys {{start, stop, step}} or {{values}}, got {sorted(keys)}"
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
            if nsteps + 1 > MAX_GRID_POINTS[name]:
                raise ValueError(
                    f"grid.{name}: {math.floor(nsteps) + 1} points exceeds the limit of "
                    f"{MAX_GRID_POINTS[name]}"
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
        if x.size > MAX_GRID_POINTS[name]:
            raise ValueError(
                f"grid.{name}: {x.size} points exceeds the limit of {MAX_GRID_POINTS[name]}"
            )
        if not np.all(np.isfinite(x)):
            raise ValueError(f"grid.{name}: values must be finite")
        if x.size > 1 and not np.all(np.diff(x) > 0):
            raise ValueError(f"grid.{name}: values must be sorted, strictly increasing")
        lo, hi, text = _RANGES[name]
        if name == "eta":
            if not (x[0] < 0.0 < x[-1]):
                raise ValueError(f"grid.eta: must be {text}, got [{x[0]}, {x[-1]}]")
        elif not (np.all(x > lo) and np.all(x < hi)):
            bad = x[(x <= lo) | (x >= hi)][0]
            raise ValueError(f"grid.{name}: values must satisfy {text}; got {bad}")
        if name == "v" and np.min(x) < MIN_SPEED:  # the solver's lowest speed, refused up front
            raise ValueError(f"grid.v: values must be >= MIN_SPEED = {MIN_SPEED}; got {np.min(x)}")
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
    loads : tuple of str
        Load cases (names from ``atlas.LOAD_CASES``) for the force relations.
    chunk_v : int
        Speeds per parallel task. Part of the configuration, not of the scheduler choice, so
        serial, threaded and distributed runs split the work identically.
    ahead_step, ahead_extent : float
        Sampling of w and W = int_0 w ahead of the tip stored for the criteria (lattice
        spacings): eta = 0, ahead_step, ..., ahead_extent.
    """

    title: str
    grids: dict[str, GridSpec] = field(hash=False)
    loads: tuple[str, ...]
    chunk_v: int
    ahead_step: float = 1.0 / 256.0
    ahead_extent: float = 40.0

    def __post_init__(self) -> None:
        arrays = {name: self.grids[name].values() for name in GRID_NAMES}
        v, eta, tau = arrays["v"], arrays["eta"], arrays["tau"]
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
        # The incubation window [eta', eta' + v tau] must fit inside the stored samples.
        reach = float(v[-1] * tau[-1]) + AHEAD_MARGIN
        if extent < reach:
            raise ValueError(
                f"numerics.ahead_extent must be >= max(v) * max(tau) + {AHEAD_MARGIN:g} = "
                f"{reach:.6g} lattice spacings; got {extent}"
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
        return self._arrays["tau"]

    @property
    def D(self) -> np.ndarray:  # noqa: N802 - the paper's symbol
        return self._arrays["D"]

    def grid(self, name: str) -> np.ndarray:
        if name not in GRID_NAMES:
            raise ValueError(f"grid name must be one of {GRID_NAMES}, got {name!r}")
        return self._arrays[name]

    def to_mapping(self) -> dict[str, Any]:
        """A plain mapping that round-trips through ``config_from_mapping``."""
        return {
            "title": self.title,
            "grid": {name: self.grids[name].to_mapping() for name in GRID_NAMES},
            "loads": list(self.loads),
            "numerics": {
                "chunk_v": self.chunk_v,
                "ahead_step": self.ahead_step,
                "ahead_extent": self.ahead_extent,
            },
        }

    def to_json(self) -> str:
        """Canonical JSON text (sorted keys): stored in every cube."""
        return json.dumps(self.to_mapping(), sort_keys=True, separators=(",", ":"))

    @cached_property
    def sha256(self) -> str:
        return hashlib.sha256(self.to_json().encode()).hexdigest()

    def describe(self) -> str:
        """One-line summary of the grids, for history lines and progress output."""
        parts = []
        for name in GRID_NAMES:
            x = self._arrays[name]
            parts.append(f"{name}=[{x[0]:g}..{x[-1]:g}]x{x.size}")
        return (
            " ".join(parts)
            + f" loads={','.join(self.loads)} ahead=0..{self.ahead_extent:g}/{self.ahead_step:g}"
        )


def merge_config(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """Deep merge: tables merge key by key, everything else in ``override`` replaces."""
    out = copy.deepcopy(dict(base))
    for key, val in override.items():
        if isinstance(val, Mapping) and isinstance(out.get(key), Mapping):
            # A grid is replaced as a whole: {values} must not mix with {start, stop, step}.
            if key in GRID_NAMES and set(val) != set(out[key]):
                out[key] = copy.deepcopy(dict(val))
            else:
                out[key] = merge_config(out[key], val)
        else:
            out[key] = copy.deepcopy(val)
    return out


def config_from_mapping(data: Mapping[str, Any]) -> AtlasConfig:
    """Validate a plain mapping (parsed TOML) into an ``AtlasConfig``."""
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise ValueError(f"config: unknown keys {sorted(unknown)}; valid keys {sorted(_TOP_KEYS)}")
    grid = data.get("grid")
    if not isinstance(grid, Mapping):
        raise ValueError("config: missing table [grid]")
    unknown = set(grid) - set(GRID_NAMES)
    if unknown:
        raise ValueError(f"grid: unknown grids {sorted(unknown)}; valid {list(GRID_NAMES)}")
    missing = [g for g in GRID_NAMES if g not in grid]
    if missing:
        raise ValueError(f"grid: missing grids {missing}")
    grids = {name: GridSpec.from_mapping(name, grid[name]) for name in GRID_NAMES}

    numerics = data.get("numerics", {})
    unknown = set(numerics) - _NUMERIC_KEYS
    if unknown:
        raise ValueError(f"numerics: unknown keys {sorted(unknown)}; valid {sorted(_NUMERIC_KEYS)}")
    chunk_v = numerics.get("chunk_v", 32)
    ahead = {k: numerics[k] for k in ("ahead_step", "ahead_extent") if k in numerics}

    loads = _validate_loads(data.get("loads", "all"))
    title = data.get("title", "Admissibility atlas of Slepyan's chain")
    if not isinstance(title, str) or not title.strip():
        raise ValueError("title: must be a non-empty string")
    return AtlasConfig(title=title, grids=grids, loads=loads, chunk_v=chunk_v, **ahead)


def _validate_loads(loads: Any) -> tuple[str, ...]:
    from atlas import LOAD_CASES  # the core owns the list of load cases

    if loads == "all":
        return tuple(LOAD_CASES)
    if not isinstance(loads, list | tuple) or not all(isinstance(x, str) for x in loads):
        raise ValueError(f'loads: expected "all" or a list of names from {LOAD_CASES}')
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
        if not p.is_file():
            raise ValueError(f"config file {str(p)!r} does not exist")
        try:
            with p.open("rb") as fh:
                layer = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"config file {str(p)!r} is not valid TOML: {exc}") from None
        data = merge_config(data, layer)
    return config_from_mapping(data)

"""Atlas cubes on disk: assemble labelled CF datasets, write them atomically, read them checked.

- ``make_cube`` builds an ``xr.Dataset`` for one stage from plain arrays: it takes every
  attribute from ``atlas.cubes.schema`` (nothing inherited from computations), stores masks as int8
  with ``flag_values``/``flag_meanings``, checks the stage schema, and writes the CF global
  attributes (title, source with the atlas version, history with one line per stage, references,
  Conventions) plus the configuration and the numerical settings.
- ``write_cube`` encodes (no ``_FillValue`` on coordinates, zlib + shuffle, chunks along ``v``,
  load labels as char arrays), renders the whole file in memory, and publishes it with one
  ``os.replace``: the target is either the previous cube or the new complete one, never a partial
  file, whatever moment the process is killed.
- ``read_cube`` checks that a file is a cube of the expected stage, has every variable of the
  schema with the right dimensions, and (given a configuration) was made on the same grids.
- ``atomic_write`` publishes any bytes or text the same way (figures' index, reports).

The schema of a criterion cube and of the admissibility cube follows the configured criteria
(``atlas.cubes.schema.stage_tables``): from the configuration when one is given, else from the
``criteria`` list in the cube's stored configuration.

Every problem raises ``CubeError`` (a ``ValueError``) naming the file and what is wrong.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import os
import threading
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from atlas.core.files import atomic_write
from atlas.core.version import __version__
from atlas.cubes import schema as md
from atlas.cubes.schema import criteria_from_specs, stored_criteria

__all__ = [
    "SAMPLE_VARS",
    "CubeError",
    "ahead_step",
    "atomic_write",
    "criteria_from_specs",
    "sample_arrays",
    "samples_from_rows",
    "history_line",
    "HDF5_LOCK",
    "make_cube",
    "netcdf_bytes",
    "open_netcdf",
    "open_netcdf_raw",
    "probe_netcdf",
    "read_global_attrs",
    "read_cube",
    "stage_of",
    "write_cube",
]

#: grid coordinates besides the criteria parameters (which are grids of the configuration too)
GRID_COORDS = ("v", "eta", "eta_ahead")


class CubeError(ValueError):
    """A cube that is missing, from the wrong stage, incomplete, or on other grids."""


# ---- the one path to HDF5 ------------------------------------------------------------------
#: HDF5, as the netCDF4 wheels build it, is not thread-safe: two threads inside it at once
#: crash the process (a writer thread encoding one cube while the main thread opens another).
#: Every NetCDF call of the package holds this lock: the writes, the opens and loads, and the
#: reads of lazily opened datasets (xarray takes it as the file's lock). Re-entrant, so an
#: open inside a held section does not deadlock.
HDF5_LOCK = threading.RLock()


def _fresh_lock_after_fork() -> None:
    # a worker forked while another thread held the lock would inherit it held, forever
    global HDF5_LOCK
    HDF5_LOCK = threading.RLock()


os.register_at_fork(after_in_child=_fresh_lock_after_fork)


def open_netcdf(path: str | Path, *, lazy: bool = False) -> xr.Dataset:
    """``xr.open_dataset(path)`` under ``HDF5_LOCK``: loaded in memory and closed, or (``lazy``)
    left open with every later read of a variable taking the lock too. Raises what netCDF4
    raises (``OSError``, ``ValueError``); ``read_cube`` turns those into ``CubeError``."""
    with HDF5_LOCK:
        if lazy:
            return xr.open_dataset(path, engine="netcdf4", lock=_LockProxy())
        with xr.open_dataset(path, engine="netcdf4", lock=_LockProxy()) as ds:
            return ds.load()


def open_netcdf_raw(path: str | Path):
    """A ``netCDF4.Dataset`` opened under ``HDF5_LOCK``; read and close it inside
    ``with HDF5_LOCK:`` too."""
    import netCDF4

    with HDF5_LOCK:
        return netCDF4.Dataset(path)


def probe_netcdf(path: str | Path) -> None:
    """Open and close ``path`` as NetCDF (``OSError`` if it is not a readable NetCDF file)."""
    with HDF5_LOCK:
        open_netcdf_raw(path).close()


def read_global_attrs(path: str | Path) -> dict:
    """The global attributes of a NetCDF file (the file is closed again), under ``HDF5_LOCK``."""
    with HDF5_LOCK:
        nc = open_netcdf_raw(path)
        try:
            return {k: nc.getncattr(k) for k in nc.ncattrs()}
        finally:
            nc.close()


def netcdf_bytes(ds: xr.Dataset, encoding: Mapping[str, dict] | None = None) -> memoryview:
    """``ds`` rendered as a NetCDF-4 file in memory, under ``HDF5_LOCK``."""
    with HDF5_LOCK:
        return ds.to_netcdf(None, engine="netcdf4", format="NETCDF4", encoding=encoding)


class _LockProxy:
    """The lock xarray takes around each read of a lazily opened file: always the current
    ``HDF5_LOCK`` (it is replaced in a forked child, and a dataset opened before the fork must
    take the child's lock, not the parent's copy)."""

    def acquire(self, blocking: bool = True, timeout: float = -1) -> bool:
        return HDF5_LOCK.acquire(blocking, timeout)

    def release(self) -> None:
        HDF5_LOCK.release()

    def __enter__(self):
        HDF5_LOCK.acquire()
        return self

    def __exit__(self, *exc) -> None:
        HDF5_LOCK.release()

    def locked(self) -> bool:  # xarray's lock protocol asks for it; an RLock has no locked()
        if HDF5_LOCK.acquire(blocking=False):
            HDF5_LOCK.release()
            return False
        return True


def _timestamp() -> str:
    # SOURCE_DATE_EPOCH (reproducible-builds convention) pins the history timestamps; they are the
    # only time-dependent bytes in a cube.
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch is not None:
        t = _dt.datetime.fromtimestamp(int(epoch), tz=_dt.UTC)
    else:
        t = _dt.datetime.now(tz=_dt.UTC)
    return t.strftime("%Y-%m-%dT%H:%M:%SZ")


def history_line(stage: str, config: Any, detail: str = "") -> str:
    """One history entry: timestamp, package version, stage, grids, configuration hash."""
    text = f"{_timestamp()} atlas {__version__} stage {stage}: {config.describe()}"
    text += f" config_sha256={config.sha256[:16]}"
    if detail:
        text += f"; {detail}"
    return text


def _inherited_history(inputs: Iterable[xr.Dataset]) -> list[str]:
    lines: list[str] = []
    for ds in inputs:
        for line in str(ds.attrs.get("history", "")).splitlines():
            if line and line not in lines:
                lines.append(line)
    return lines


def _as_kind(stage: str, name: str, values: Any, entries: Mapping[str, dict]) -> np.ndarray:
    if name not in entries:
        raise CubeError(f"variable {name!r} is not in the metadata table of stage {stage!r}")
    kind = entries[name]["kind"]
    arr = np.asarray(values)
    if kind == "mask":
        if arr.dtype != bool and not (
            np.issubdtype(arr.dtype, np.integer) and np.isin(arr, (0, 1)).all()
        ):
            raise CubeError(f"{stage}.{name}: a mask must be boolean (or 0/1), got {arr.dtype}")
        return arr.astype(np.int8)
    if kind == "count":
        if not np.issubdtype(arr.dtype, np.integer):
            raise CubeError(f"{stage}.{name}: expected integers, got {arr.dtype}")
        return arr.astype(np.int32)
    if kind == "label":
        return np.asarray([str(x) for x in np.ravel(arr)], dtype=object).reshape(arr.shape)
    # no copy of what is float64 already (the profiles cube's samples are 160 MB): the cube
    # holds the stage's own arrays, which nothing writes to afterwards
    return arr.astype(np.float64, copy=False)


def make_cube(
    stage: str,
    coords: Mapping[str, Any],
    variables: Mapping[str, Any],
    *,
    config: Any,
    inputs: Sequence[xr.Dataset] = (),
    numerics: Mapping[str, Any] | None = None,
    detail: str = "",
) -> xr.Dataset:
    """Assemble the labelled cube of ``stage``.

    Parameters
    ----------
    stage : str
        One of ``atlas.cubes.schema.STAGES`` or a configured criterion's name.
    coords, variables : mapping name -> array
        Values only; dimensions come from ``atlas.cubes.schema.stage_tables`` (for criteria and
        admissibility: generated from ``config.cube_criteria``; extra coordinates for
        data-dependent dimensions, e.g. interval indices, may be given here too).
    config : AtlasConfig
        Stored as JSON with its hash; its title becomes the cube title.
    inputs : sequence of Dataset
        The cubes this stage read; their history lines are carried over.
    numerics : mapping, optional
        Numerical settings and achieved error estimates (str or numbers), stored as global
        attributes prefixed ``numerics_``.
    """
    # configurations without criteria (the time-domain campaigns) use the built-in ones
    tables = _tables(stage, getattr(config, "cube_criteria", None))
    schema = {"coords": tables.coords, "variables": tables.variables}
    missing = [
        n for n in (*schema["coords"], *schema["variables"]) if n not in {**coords, **variables}
    ]
    if missing:
        raise CubeError(f"stage {stage}: missing {missing} to build the cube")
    extra = [n for n in variables if n not in schema["variables"]]
    if extra:
        raise CubeError(f"stage {stage}: variables {extra} are not in the schema")

    ds = xr.Dataset()
    entries = tables.entries
    for name, values in coords.items():
        arr = _as_kind(stage, name, values, entries)
        attrs = md.entry_attributes(entries[name])
        ds = ds.assign_coords({name: xr.Variable((name,), arr, attrs)})
    for name, dims in schema["variables"].items():
        arr = _as_kind(stage, name, variables[name], entries)
        if arr.ndim != len(dims):
            raise CubeError(f"stage {stage}: {name} has {arr.ndim} dims, expected {dims}")
        ds[name] = xr.Variable(dims, arr, md.entry_attributes(entries[name]))
    for dim, size in ds.sizes.items():
        if dim in ds.coords and ds[dim].size != size:
            raise CubeError(f"stage {stage}: dimension {dim} has inconsistent sizes")

    history = _inherited_history(inputs)
    history.append(history_line(stage, config, detail))
    attrs = {
        "Conventions": md.CONVENTIONS,
        "title": f"{config.title} [{stage}]",
        "institution": "Admissibility Atlas project",
        "source": f"admissibility-atlas {__version__} (python package atlas), stage {stage}",
        "history": "\n".join(history),
        "references": md.REFERENCES,
        "comment": f"Unit system: {md.UNIT_SYSTEM}.",
        "unit_system": md.UNIT_SYSTEM,
        "atlas_stage": stage,
        "atlas_version": __version__,
        "atlas_config": config.to_json(),
        "atlas_config_sha256": config.sha256,
    }
    lattice = getattr(config, "lattice", None)  # atlas.lattices.chain.Lattice of an AtlasConfig
    if lattice is not None:
        attrs.update(
            lattice_name=lattice.name,
            lattice_gamma=lattice.gamma,
            lattice_beta=lattice.beta,
            lattice_c=lattice.c,
        )
        rows = getattr(lattice, "rows", None)  # the strip of N rows (atlas.lattices.strip.Strip)
        if rows is not None:
            attrs["lattice_rows"] = int(rows)
    if stage == md.ADMISSIBILITY:
        attrs["intervals_layout"] = md.INTERVALS_LAYOUT
    for key, val in (numerics or {}).items():
        if isinstance(val, bool):
            val = int(val)
        if not isinstance(val, str | int | float | np.integer | np.floating):
            raise CubeError(f"numerics[{key!r}] must be a string or a number, got {type(val)}")
        attrs[f"numerics_{key}"] = val
    ds.attrs = attrs
    return ds


def _encoding(ds: xr.Dataset, chunk_v: int) -> dict[str, dict]:
    enc: dict[str, dict] = {}
    for name, var in ds.variables.items():
        if var.dtype == object:  # string labels: CF char arrays (checkers reject vlen strings)
            enc[name] = {"dtype": "S1"}
            continue
        e: dict[str, Any] = {}
        if name in ds.coords or not np.issubdtype(var.dtype, np.floating):
            e["_FillValue"] = None  # no fill value on coordinates, masks or counts
        if name not in ds.coords and var.ndim > 0:
            chunks = tuple(
                min(chunk_v, n) if d == "v" else n for d, n in zip(var.dims, var.shape, strict=True)
            )
            e["chunksizes"] = chunks
            if _worth_compressing(var.values, chunks):
                # level 1: the shuffled doubles compress as well as at level 4 (the default
                # cubes: 162.5 MB against 161.3 MB) for 20 % less CPU per write
                e.update(zlib=True, complevel=1, shuffle=True)
        enc[name] = e
    return enc


#: a large variable is stored compressed when its sampled chunks shrink to at most this fraction
COMPRESSED_FRACTION = 2.0 / 3.0
#: variables below this size (bytes) are always compressed: deciding would cost more than it saves
ALWAYS_COMPRESSED_BYTES = 1 << 20


def _worth_compressing(values: np.ndarray, chunks: tuple[int, ...]) -> bool:
    """Whether zlib (level 1 after the byte shuffle, as netCDF4 writes it) shrinks the first,
    middle and last chunks along the first axis to <= COMPRESSED_FRACTION of their size.
    The profile samples do (w_ahead ~0.5, W ~0.4, w ~0.6 on the default atlas); the criteria
    cubes' float variables do not (0.73-0.80: 20-30 % smaller for ~3 s of the six cubes' 4.6 s
    write CPU), and are stored as they are. Masks, counts and small variables are always
    compressed. Decided by the data alone: identical files on rerun."""
    import zlib

    a = np.asarray(values)
    if a.nbytes < ALWAYS_COMPRESSED_BYTES or a.dtype.itemsize == 1 or a.ndim == 0:
        return True
    step = chunks[0]
    starts = sorted({0, (a.shape[0] // (2 * step)) * step, ((a.shape[0] - 1) // step) * step})
    raw_size = packed = 0
    for start in starts:
        block = np.ascontiguousarray(a[start : start + step])
        raw = block.view(np.uint8).reshape(-1, a.dtype.itemsize).T.tobytes()  # the shuffle
        raw_size += len(raw)
        packed += len(zlib.compress(raw, 1))
    return packed <= COMPRESSED_FRACTION * raw_size


def write_cube(ds: xr.Dataset, path: str | Path, *, chunk_v: int = 32) -> Path:
    """Encode ``ds`` as NetCDF-4 (CF) and publish it atomically at ``path``.

    The file is rendered in memory first (cubes are tens of MB at most), so a failure anywhere
    in encoding leaves the previous cube untouched.
    """
    path = Path(path)
    stage = ds.attrs.get("atlas_stage")
    if not isinstance(stage, str) or not stage:
        raise CubeError(f"refusing to write {path}: dataset has no valid atlas_stage attribute")
    check_schema(ds, stage, source="dataset to write")
    for name, var in ds.variables.items():
        for attr in ("long_name",) + (() if var.dtype == object else ("units",)):
            if attr not in var.attrs:
                raise CubeError(f"refusing to write {path}: variable {name!r} has no {attr}")
    data = netcdf_bytes(ds, _encoding(ds, chunk_v))
    return atomic_write(path, data)


def _tables(stage: str, criteria) -> md.StageTables:
    try:
        return md.stage_tables(stage, criteria)
    except ValueError as exc:
        raise CubeError(str(exc)) from None


def check_schema(ds: xr.Dataset, stage: str, *, source: str, criteria=None) -> None:
    """Raise ``CubeError`` unless ``ds`` has every coordinate and variable of ``stage``.

    ``criteria``: the configured criteria (default: those of the cube's stored configuration).
    """
    if criteria is None:
        criteria = stored_criteria(ds)
    tables = _tables(stage, criteria)
    for table in (tables.coords, tables.variables):
        for name, dims in table.items():
            if name not in ds.variables:
                raise CubeError(f"{source}: missing variable {name!r} required for stage {stage}")
            if tuple(ds[name].dims) != tuple(dims):
                raise CubeError(
                    f"{source}: variable {name!r} has dims {tuple(ds[name].dims)}, expected {dims}"
                )


def stage_of(ds: xr.Dataset) -> str | None:
    return ds.attrs.get("atlas_stage")


#: (resolved path, mtime_ns, size, stage) -> loaded Dataset, while ``cube_cache()`` is active
_CACHE: dict | None = None


@contextlib.contextmanager
def cube_cache():
    """Within this context ``read_cube`` reads each cube file once: a run of several stages
    (``atlas run``) reads profiles.nc once instead of once per criterion stage and again for
    the figures. Keyed by the file's path, modification time and size, so a cube rewritten
    in between is read again; the checks against the configuration run on every call. The
    callers treat the datasets as read-only."""
    global _CACHE
    outer = _CACHE
    _CACHE = {} if outer is None else outer
    try:
        yield
    finally:
        _CACHE = outer


def _cube_key(path: Path, lazy: bool) -> tuple:
    """A cube file's identity for the caches: resolved path, modification time, size (a cube
    rewritten in between is read again), and whether it was opened lazily."""
    st = path.stat()
    return (str(path.resolve()), st.st_mtime_ns, st.st_size, lazy)


def _load_cube(path: Path, lazy: bool = False) -> xr.Dataset:
    if _CACHE is not None:
        key = _cube_key(path, lazy)
        if key not in _CACHE:
            _CACHE[key] = _open_cube(path, lazy)
        return _CACHE[key]
    return _open_cube(path, lazy)


def _open_cube(path: Path, lazy: bool) -> xr.Dataset:
    try:  # lazy: variables are read (and kept) when first used
        return open_netcdf(path, lazy=lazy)
    except (OSError, ValueError) as exc:
        raise CubeError(f"cannot read {path} as a NetCDF cube: {exc}") from None


def read_cube(
    path: str | Path, stage: str, *, config: Any = None, lazy: bool = False
) -> xr.Dataset:
    """Open the cube written by ``stage`` at ``path``, fully loaded (``lazy``: opened, each
    variable read when first used) and checked.

    Checks: the file exists and is NetCDF; its ``atlas_stage`` is ``stage``; every variable of
    the stage schema is present with its dimensions; with ``config``, its grids (v, eta, the
    criteria parameters, eta_ahead, where present) equal the configuration's exactly and its
    load cases match.
    """
    path = Path(path)
    if not isinstance(stage, str) or not stage:
        raise CubeError(f"stage must be a stage name, got {stage!r}")
    if not path.is_file():
        raise CubeError(f"input cube {path} does not exist: run stage {stage!r} first")
    ds = _load_cube(path, lazy)
    found = stage_of(ds)
    if found != stage:
        raise CubeError(
            f"{path} was written by stage {found!r}, expected a cube of stage {stage!r}"
        )
    check_schema(
        ds, stage, source=str(path), criteria=None if config is None else config.cube_criteria
    )
    if config is not None:
        for name in dict.fromkeys((*config.grid_names, "eta_ahead")):
            if name not in ds.coords:
                continue
            have = ds[name].values
            want = config.eta_ahead if name == "eta_ahead" else config.grid(name)
            if have.shape != want.shape or not np.array_equal(have, want):
                raise CubeError(
                    f"{path}: grid {name!r} ({_grid_text(have)}) differs from the configuration "
                    f"({_grid_text(want)}); rerun stage {stage!r} with this configuration"
                )
        if "load" in ds.coords:
            have = tuple(str(x) for x in ds["load"].values)
            if have != tuple(config.loads):
                raise CubeError(
                    f"{path}: load cases {list(have)} differ from the configuration "
                    f"{list(config.loads)}; rerun stage {stage!r}"
                )
    return ds


def _grid_text(x: np.ndarray) -> str:
    if x.size == 0:
        return "empty"
    return f"{x.size} points, {x[0]:.6g}..{x[-1]:.6g}"


# --- profile samples stored in profiles.nc -> the criteria's AheadSamples ---------------------

#: profiles.nc variables that, per speed, rebuild ``atlas.steady.samples.AheadSamples``
SAMPLE_VARS = (
    "w_ahead",
    "w_integral_ahead",
    "tip_slope",
    "wave_number_ahead",
    "wave_amplitude_ahead",
    "remainder_bound",
)


def sample_arrays(profiles: xr.Dataset) -> tuple[np.ndarray, ...]:
    """``(v, *SAMPLE_VARS)`` from a profiles cube, each with speeds on the first axis (the
    arrays a chunked criteria stage slices and ships to its workers)."""
    return (profiles["v"].values, *(profiles[k].values for k in SAMPLE_VARS))


def ahead_step(profiles: xr.Dataset) -> float:
    """Sample spacing of ``eta_ahead`` (lattice spacings)."""
    eta = profiles["eta_ahead"].values
    return float(eta[1] - eta[0])


def samples_from_rows(v, w, W, tip_slope, wave_k, wave_amp, remainder, step):
    """``AheadSamples`` of one speed from its rows of ``sample_arrays`` (zero padding of the
    wave arrays dropped: a real wave has a positive amplitude)."""
    from atlas.steady.samples import AheadSamples

    real = np.asarray(wave_amp) > 0
    return AheadSamples(
        v=float(v),
        step=float(step),
        w=np.asarray(w, dtype=float),
        W=np.asarray(W, dtype=float),
        tip_slope=float(tip_slope),
        wave_k=np.asarray(wave_k, dtype=float)[real],
        wave_amp=np.asarray(wave_amp, dtype=float)[real],
        remainder_bound=float(remainder),
    )

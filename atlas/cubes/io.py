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
import json
import os
import threading
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from atlas.core.files import atomic_write, sweep_stale, temporary_name
from atlas.core.version import __version__
from atlas.cubes import schema as md
from atlas.cubes.schema import criteria_from_specs, stored_criteria
from atlas.lattices.chain import CHAIN
from atlas.lattices.registry import lattice_from_json, lattice_from_mapping

__all__ = [
    "SAMPLE_VARS",
    "CubeError",
    "ahead_step",
    "atomic_write",
    "criteria_from_specs",
    "find_cube",
    "open_cube",
    "open_zarr",
    "store_of",
    "store_path",
    "write_zarr",
    "STORES",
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
    "stored_criteria",
    "stored_lattice",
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


STORES = md.STORES
_SUFFIX = md.STORE_SUFFIX
store_path = md.store_path
store_of = md.store_of


def open_zarr(path: str | Path, *, lazy: bool = False) -> xr.Dataset:
    """A Zarr cube: loaded in memory (or, ``lazy``, read chunk by chunk when used). Zarr
    needs no lock (no HDF5); raises what zarr raises for a directory that is no store."""
    ds = xr.open_zarr(path, consolidated=False, chunks=None, zarr_format=3)
    # coordinates and variables by name, the order in which the NetCDF cubes list them (HDF5
    # keeps names sorted), so that both stores print alike (atlas info)
    ordered = xr.Dataset(
        {n: ds[n].variable for n in sorted(ds.data_vars)},
        coords={n: ds[n].variable for n in sorted(ds.coords)},
        attrs=ds.attrs,
    )
    ordered.set_close(ds._close)
    ds = ordered
    # labels come back as NumPy's StringDType; the NetCDF cubes (and make_cube) hold objects
    labels = [n for n, var in ds.variables.items() if var.dtype.kind == "T"]
    if labels:
        ds = ds.assign({n: ds[n].astype(object) for n in labels if n in ds.data_vars})
        ds = ds.assign_coords({n: ds[n].astype(object) for n in labels if n in ds.coords})
    if lazy:
        return ds
    with ds:
        return ds.load()


def open_cube(path: str | Path, *, lazy: bool = False) -> xr.Dataset:
    """A cube from either store (``open_netcdf`` for a file, ``open_zarr`` for a directory)."""
    if store_of(path) == "zarr":
        return open_zarr(path, lazy=lazy)
    return open_netcdf(path, lazy=lazy)


def probe_netcdf(path: str | Path) -> None:
    """Open and close ``path`` as NetCDF (``OSError`` if it is not a readable NetCDF file)."""
    with HDF5_LOCK:
        open_netcdf_raw(path).close()


def read_global_attrs(path: str | Path) -> dict:
    """The global attributes of a NetCDF file (the file is closed again), under ``HDF5_LOCK``,
    or of a Zarr store (a directory)."""
    if Path(path).is_dir():
        with open_zarr(path, lazy=True) as ds:
            return dict(ds.attrs)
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
    tables = _tables(
        stage, getattr(config, "cube_criteria", None), getattr(config, "lattice", None)
    )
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
        "units_scale_convention": md.UNITS_SCALE_CONVENTION,
        "atlas_stage": stage,
        "atlas_version": __version__,
        "atlas_config": config.to_json(),
        "atlas_config_sha256": config.sha256,
    }
    lattice = getattr(config, "lattice", None)  # atlas.lattices.base.Lattice of an AtlasConfig
    if lattice is not None:
        # the lattice's identity (atlas_lattice: its mapping as JSON, what read_cube checks)
        attrs.update(lattice.cube_attributes())
        if "v" in ds.dims:  # speeds are v/v_c; v/c of the lattice's reference speed beside them
            aux = md.entry_attributes(md.V_OVER_C_ENTRY)
            aux["comment"] = f"c = {lattice.c!r} (units of v_c) of {lattice.label}"
            v_c = np.asarray(ds["v"].values, dtype=float) / lattice.c
            ds = ds.assign_coords({md.V_OVER_C: xr.Variable(("v",), v_c, aux)})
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


def write_cube(
    ds: xr.Dataset, path: str | Path, *, chunk_v: int = 32, store: str | None = None, ex=None
) -> Path:
    """Encode ``ds`` as NetCDF-4 (CF) or as a Zarr store and publish it atomically at ``path``.

    ``store``: "netcdf" or "zarr" (default: from the suffix of ``path``, ``.zarr`` for Zarr).
    A NetCDF file is rendered in memory first (cubes are tens of MB at most), so a failure
    anywhere in encoding leaves the previous cube untouched. A Zarr store is written into a
    temporary directory beside ``path`` (its blocks along v by the executor ``ex``'s workers
    when one is given: ``write_zarr``) and renamed into place.
    """
    path = Path(path)
    if store is None:
        store = "zarr" if path.suffix == _SUFFIX["zarr"] else "netcdf"
    stage = ds.attrs.get("atlas_stage")
    if not isinstance(stage, str) or not stage:
        raise CubeError(f"refusing to write {path}: dataset has no valid atlas_stage attribute")
    check_schema(ds, stage, source="dataset to write")
    for name, var in ds.variables.items():
        for attr in ("long_name",) + (() if var.dtype == object else ("units",)):
            if attr not in var.attrs:
                raise CubeError(f"refusing to write {path}: variable {name!r} has no {attr}")
    if store == "zarr":
        return write_zarr(ds, path, chunk_v=chunk_v, ex=ex)
    if store != "netcdf":
        raise ValueError(f"store must be one of {list(STORES)}; got {store!r}")
    data = netcdf_bytes(ds, _encoding(ds, chunk_v))
    return atomic_write(path, data)


# ---- Zarr stores ---------------------------------------------------------------------------


def _zarr_encoding(ds: xr.Dataset, chunk_v: int) -> dict[str, dict]:
    """Chunks along v (``chunk_v`` speeds: the stages' own split), whole along every other
    dimension; no fill value on coordinates, masks and counts (as in the NetCDF cubes); zarr's
    default compressor (zstd) everywhere."""
    enc: dict[str, dict] = {}
    for name, var in ds.variables.items():
        e: dict[str, Any] = {}
        if var.dtype != object and (name in ds.coords or not np.issubdtype(var.dtype, np.floating)):
            e["_FillValue"] = None
        if var.ndim > 0 and var.dtype != object:
            e["chunks"] = tuple(
                min(chunk_v, n) if d == "v" else max(n, 1)
                for d, n in zip(var.dims, var.shape, strict=True)
            )
        enc[name] = e
    return enc


def _along_v(ds: xr.Dataset) -> list[str]:
    """The data variables with a v dimension (written block by block)."""
    return [n for n, var in ds.data_vars.items() if "v" in var.dims]


def _write_zarr_block(tmp: str, block: xr.Dataset, start: int, stop: int) -> int:
    """One block of speeds into the store's chunks (a worker's task: whole chunks only, so
    blocks written at once never share a chunk)."""
    block.to_zarr(tmp, region={"v": slice(start, stop)}, zarr_format=3, consolidated=False)
    return stop - start


#: a cube with at least this many bytes along v has its blocks written by the executor's
#: workers; a smaller one is written here in one pass. Creating a Zarr array costs ~10 ms of
#: zarr's I/O round trips whatever its size: the quick grids' cubes (~0.1-1 MB) took 2-3 times
#: longer through the workers than in one pass here; the default atlas's (160 MB profiles,
#: 300 MB criteria cubes) are where parallel writers pay
PARALLEL_WRITE_BYTES = 32 << 20


def _write_zarr_whole(tmp: str, ds: xr.Dataset, enc: dict) -> None:
    """The whole cube in one pass (a small cube, or no executor)."""
    ds.to_zarr(tmp, mode="w", encoding=enc, zarr_format=3, consolidated=False)


def write_zarr(ds: xr.Dataset, path: str | Path, *, chunk_v: int = 32, ex=None) -> Path:
    """``ds`` as a Zarr (format 3) store at ``path``, published by renaming a complete
    temporary store into place (``_publish_dir``).

    With an executor ``ex`` and a cube of at least ``PARALLEL_WRITE_BYTES`` along v: the store's
    metadata, coordinates and variables without v first, then every block of ``chunk_v``
    speeds of the variables along v by the executor's workers in parallel
    (``atlas.core.parallel.Executor.map``; whole chunks each, so no two writers touch one
    chunk). Otherwise the cube in one pass here. No consolidated metadata (not part of the
    Zarr 3 specification; a store's zarr.json files are all a reader needs). Values and
    attributes read back identical to the NetCDF cube's (``open_zarr``)."""
    import shutil

    # absolute: the workers that write the blocks may run elsewhere (a dask cluster), where a
    # relative path would name a directory under their own working directory
    path = Path(path)
    where = path.absolute()
    sweep_stale(where)  # the temporary and set-aside stores of killed writers
    tmp = temporary_name(where)
    enc = _zarr_encoding(ds, chunk_v)
    along = _along_v(ds)
    big = sum(ds[n].nbytes for n in along) >= PARALLEL_WRITE_BYTES
    try:
        if ex is None or not big or not along:
            _write_zarr_whole(str(tmp), ds, enc)
        else:
            _write_zarr_blocks(str(tmp), ds, enc, along, chunk_v, ex, path.name)
        _publish_dir(tmp, where)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return path


def _write_zarr_blocks(tmp: str, ds, enc, along, chunk_v: int, ex, label: str) -> None:
    """The layout and everything small here, the blocks along v by ``ex``'s workers."""
    # the variables along v as lazy placeholders (compute=False writes no dask data)
    template = ds.copy()
    for name in along:
        template[name] = ds[name].chunk({"v": chunk_v})
    template.to_zarr(tmp, mode="w", compute=False, encoding=enc, zarr_format=3, consolidated=False)
    n = ds.sizes["v"]
    blocks = ds[along].drop_vars([c for c in ds.coords if "v" not in ds[c].dims])
    tasks = [
        (tmp, blocks.isel(v=slice(a, min(a + chunk_v, n))), a, min(a + chunk_v, n))
        for a in range(0, n, chunk_v)
    ]
    sizes = [t[3] - t[2] for t in tasks]
    ex.map(_write_zarr_block, tasks, sizes=sizes, desc=f"write {label}")


def _publish_dir(tmp: Path, path: Path) -> None:
    """Put the complete directory ``tmp`` at ``path``: one rename onto a new name; over an
    existing store, the old one is renamed aside first and deleted after, so ``path`` is at
    every moment the old complete store, the new one, or (between two renames) absent; never
    a partial store. What a killed writer leaves (``tmp``, the store set aside) carries its
    pid (``temporary_name``) and is swept by the next write of the store."""
    import shutil

    if path.is_file():
        raise CubeError(f"refusing to write the Zarr store {path}: a file of that name exists")
    if not path.exists():
        os.replace(tmp, path)
        return
    old = temporary_name(path, "old")
    os.replace(path, old)
    os.replace(tmp, path)
    shutil.rmtree(old, ignore_errors=True)


def _tables(stage: str, criteria, lattice=None) -> md.StageTables:
    try:
        return md.stage_tables(stage, criteria, lattice)
    except ValueError as exc:
        raise CubeError(str(exc)) from None


def stored_lattice(ds: xr.Dataset):
    """The lattice a cube was made on, rebuilt from its attributes: the ``atlas_lattice`` JSON
    mapping where the cube has one, else the ``lattice`` table of its stored configuration;
    Slepyan's chain for a cube that records neither. Validated by
    ``atlas.lattices.registry.lattice_from_mapping`` (a ``CubeError`` naming the attribute if
    the record is not a valid lattice, e.g. a plug-in not registered in this process)."""
    try:
        if "atlas_lattice" in ds.attrs:
            return lattice_from_json(ds.attrs["atlas_lattice"])
        mapping = json.loads(ds.attrs.get("atlas_config", "{}")).get("lattice")
        return CHAIN if mapping is None else lattice_from_mapping(mapping)
    except (TypeError, ValueError, KeyError, AttributeError) as exc:
        raise CubeError(f"the cube's lattice record is not a valid lattice: {exc}") from None


def check_schema(ds: xr.Dataset, stage: str, *, source: str, criteria=None) -> None:
    """Raise ``CubeError`` unless ``ds`` has every coordinate and variable of ``stage``.

    ``criteria``: the configured criteria (default: those of the cube's stored configuration).
    """
    if criteria is None:
        criteria = stored_criteria(ds)
    tables = _tables(stage, criteria, _stored_lattice(ds))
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
    rewritten in between is read again), and whether it was opened lazily. A Zarr store's
    is its root zarr.json's (a new one with every store: ``_publish_dir``)."""
    st = (path / "zarr.json").stat() if path.is_dir() else path.stat()
    return (str(path.resolve()), st.st_mtime_ns, st.st_size, lazy)


def _load_cube(path: Path, lazy: bool = False) -> xr.Dataset:
    if _CACHE is not None:
        key = _cube_key(path, lazy)
        if key not in _CACHE:
            _CACHE[key] = _open_cube(path, lazy)
        return _CACHE[key]
    return _open_cube(path, lazy)


def _open_cube(path: Path, lazy: bool) -> xr.Dataset:
    store = store_of(path)
    try:  # lazy: variables are read (and kept) when first used
        return open_cube(path, lazy=lazy)
    except (OSError, ValueError, KeyError) as exc:
        kind = "a Zarr" if store == "zarr" else "a NetCDF"
        raise CubeError(f"cannot read {path} as {kind} cube: {exc}") from None


def find_cube(directory: str | Path, stage: str) -> Path:
    """The cube of ``stage`` in ``directory``: ``<stage>.nc``, or the Zarr store
    ``<stage>.zarr`` where only that exists (the NetCDF path when neither does, for the
    message of ``read_cube``)."""
    nc = Path(directory) / f"{stage}.nc"
    zarr = store_path(nc, "zarr")
    return zarr if zarr.exists() and not nc.exists() else nc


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
    if not path.exists():
        other = store_path(path, "netcdf" if path.suffix == _SUFFIX["zarr"] else "zarr")
        if other.exists():  # the same cube in the other store
            path = other
    if not path.exists():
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
        _check_lattice(ds, path, stage, getattr(config, "lattice", None))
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


def _stored_lattice(ds: xr.Dataset):
    """The lattice of a cube's ``atlas_lattice`` attribute; None if absent or not readable here
    (e.g. a plug-in lattice not registered in this process)."""
    if "atlas_lattice" not in ds.attrs:
        return None
    try:
        return stored_lattice(ds)
    except CubeError:
        return None


def _check_lattice(ds: xr.Dataset, path: Path, stage: str, lattice) -> None:
    """The cube was built on ``lattice``: its ``atlas_lattice`` attribute is the same mapping
    (cubes from before the attribute existed fall back to their stored configuration)."""
    if lattice is None:
        return
    stored = ds.attrs.get("atlas_lattice")
    if stored is None:
        try:
            stored = json.dumps(json.loads(ds.attrs["atlas_config"]).get("lattice"))
        except (KeyError, TypeError, ValueError):
            stored = None
    have = None
    if stored is not None:
        try:
            have = lattice_from_json(stored)
        except ValueError:
            have = None
    if have != lattice:
        text = have.label if have is not None else f"an unreadable lattice ({stored!r})"
        raise CubeError(
            f"{path}: built for the lattice {text}, the configuration has {lattice.label}; "
            f"rerun stage {stage!r} with this configuration"
        )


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
    # lazy: keeps numba, scipy off this module's import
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

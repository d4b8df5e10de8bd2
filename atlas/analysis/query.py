"""Point queries: what the atlas says about one crack speed and one criterion parameter point.

``query(v, criterion, load, exact, cube_dir, lattice, **params)`` answers, for each load case,

    u0/u_s (opening),  u_s/u0 (ratio: 1, Psi or Lambda),  F/(k u_s) = (F/(k u0))/ratio,
    admissible (no bond ahead meets the criterion first),  error estimate (on the ratio),

on one lattice: the lattice of the cube it reads, or the lattice asked for when it solves
exactly (Slepyan's chain by default). A lattice asked for that is not the cube's is refused;
the answer carries its lattice (``QueryResult.lattice``, the lattice's mapping).

Every answer comes with an error estimate that bounds its error (tests/analysis/
test_accuracy.py checks it against quadratures of the exact profile): Richardson's estimate of
the criterion's own quadrature error (``atlas.analysis.accuracy``: the criterion evaluated on
the samples at strides 8, 4, 2, 1) plus the bound on the error of w
(``atlas.steady.w_error``, stored in the profiles cube).

From the cube (source "cube"): at a speed of the cube's grid, the criterion is evaluated on the
samples ``profiles.nc`` stores for that speed (what the criterion stage read to build the cube)
at the asked parameters, which need not be grid points; where they are, the difference from
the cube's stored value (nonzero only if the criterion's code changed since) is added to the
estimate. Where that estimate exceeds CUBE_ESTIMATE_CHECKED the point is also solved exactly
and the answer with the smaller estimate returned (with a note if it is the exact one).
Between the cube's speeds, the profile is not in the cube, and interpolating the ratio has no
bound (the structural-temporal ratio dips by 0.2 between two speeds 0.05 apart, invisible at
both): the point is solved exactly on the cube's lattice (source "exact", with
a note), as is a speed outside the cube's range. A parameter outside the cube's grid is an
error unless ``exact=True``; the cube's grids, lattice and configuration define "the atlas".

Solved exactly (source "exact"): the steady state on the lattice, sampled at a quarter of the
cubes' step (EXACT_STEP), the criterion evaluated on it and its error estimated the same way.

F/(k u0) is the lattice's closed form of the load case (``atlas.force_ratio``, within 1e-10),
so the force's relative error is the ratio's. Units: v in v_c (absolute speed, also on other
lattices); parameters as their criterion declares (tau, D in 1/v_c); forces F/(k u_s).
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from atlas.analysis.accuracy import evaluate_with_error, w_error_bound
from atlas.analysis.lattices import (
    check_same,
    cube_lattice,
    default_lattice,
    from_mapping,
    lattice_mapping,
    parse_lattice,
)
from atlas.core.validation import as_float_array
from atlas.cubes.schema import W_ERROR_SAFETY, store_path
from atlas.solver.wiener_hopf import steady_state
from atlas.steady.loads import LOAD_CASES, force_ratio

__all__ = [
    "CUBE_DIR_ENV",
    "EXACT_STEP",
    "MissingCube",
    "QueryResult",
    "default_cube_dir",
    "query",
    "resolve_criterion",
]

#: the step of the samples of an exact answer: a quarter of the cubes' (1/1024), so that its
#: Richardson estimate (strides 4, 2, 1) ends at four times the cubes' resolution
EXACT_STEP = 1.0 / 1024.0
#: environment variable naming the directory of the cubes for ``atlas.query``
CUBE_DIR_ENV = "ATLAS_CUBE_DIR"
#: above this error estimate a cube answer is checked by the exact solve, and the answer with
#: the smaller estimate is returned: the cube's samples (step 1/256, compared down to stride 8,
#: 1/32) do not resolve a profile whose scale is the speed v at the lowest speeds, and there
#: Richardson's estimate sees its coarse levels' error (TB at v = 0.02, D = 1: 6.6e-3 from the
#: cube, true error 9.8e-7, 2.2e-7 from the exact solve); 100 times the 1e-6 on w
CUBE_ESTIMATE_CHECKED = 1e-4


class MissingCube(ValueError):
    """The cube a query needs is not there (``path``)."""

    def __init__(self, path: Path, hint: str) -> None:
        super().__init__(f"no cube {path}: {hint}")
        self.path = path


@dataclass(frozen=True)
class QueryResult:
    """The atlas' answer at one point (see the module docstring). Frozen; ``to_dict`` for JSON."""

    criterion: str
    v: float
    parameters: dict = field(default_factory=dict)
    opening: float = math.nan  # u0/u_s
    ratio: float = math.nan  # u_s/u0
    force: dict = field(default_factory=dict)  # load case -> F/(k u_s)
    admissible: bool = False
    error_estimate: float = math.nan  # absolute, on the ratio u_s/u0
    source: str = "exact"  # "cube" or "exact"
    note: str = ""  # why an answer from the cube was solved exactly, if it was
    lattice: dict = field(default_factory=dict)  # the lattice's mapping (name, parameters)
    lattice_label: str = ""  # e.g. chain(gamma=0, beta=1)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["admissible"] = bool(d["admissible"])
        return {k: _json_number(x) for k, x in d.items()}


def _json_number(x):
    if isinstance(x, dict):
        return {k: _json_number(y) for k, y in x.items()}
    if isinstance(x, float) and not math.isfinite(x):
        return "inf" if x > 0 else ("-inf" if x < 0 else "nan")
    return x


def resolve_criterion(criterion, params: dict):
    """The criterion object: named, or implied by the parameters (tau: IT, D: TB, none:
    brittle)."""
    from atlas.criteria import get_criterion  # lazy: keeps numba off this module's import

    if criterion is None:
        keys = set(params)
        if not keys:
            criterion = "brittle"
        elif keys == {"tau"}:
            criterion = "incubation"
        elif keys == {"D"}:
            criterion = "tuler_butcher"
        else:
            raise ValueError(
                f"parameters {sorted(keys)} do not name a criterion: give tau (incubation), "
                "D (tuler_butcher), or --criterion NAME"
            )
    return get_criterion(criterion)


def _loads(load) -> tuple[str, ...]:
    if load is None:
        return LOAD_CASES
    if load not in LOAD_CASES:
        raise ValueError(f"load must be one of {list(LOAD_CASES)}; got {load!r}")
    return (load,)


def _check_params(crit, params: dict) -> dict[str, float]:
    if not crit.parameters and params:
        raise ValueError(f"criterion {crit.name!r} takes no parameters; got {sorted(params)}")
    g = crit.validate_grid({k: [v] for k, v in params.items()}) if crit.parameters else {}
    return {k: float(x[0]) for k, x in g.items()}


def as_lattice(lattice):
    """A lattice given to ``query``/``fit``: None (not given), a lattice object, its mapping,
    or a ``--lattice`` text (``atlas.analysis.lattices.parse_lattice``)."""
    if lattice is None or hasattr(lattice, "force_ratio"):
        return lattice
    if isinstance(lattice, str):
        return parse_lattice(lattice)
    if isinstance(lattice, dict):
        return from_mapping(lattice)
    raise ValueError(
        f"lattice must be a lattice (atlas.chain(...)), its mapping or its label; got {lattice!r}"
    )


def _speed(v, lattice) -> float:
    """One speed on ``lattice`` (default Slepyan's chain), in the lattice's supported range
    (``Lattice.check_speed``: one line naming the range otherwise)."""

    lat = default_lattice() if lattice is None else lattice
    x = as_float_array(v, "v")
    if x.ndim != 0:
        raise ValueError("v must be one speed (a query is a point)")
    return lat.check_speed(float(x), "v")


def _is_default(lattice) -> bool:
    return lattice is None or lattice_mapping(lattice) == lattice_mapping(default_lattice())


def default_cube_dir() -> Path:
    """Where ``atlas.query`` looks for cubes without ``cube_dir``: ``$ATLAS_CUBE_DIR``, else
    the ``outputs/`` of the checkout the package runs from (what ``make atlas`` builds), never
    the current directory."""
    env = os.environ.get(CUBE_DIR_ENV)
    if env:
        return Path(env)
    checkout = Path(__file__).resolve().parents[2]
    if (checkout / "Makefile").is_file() and (checkout / "pyproject.toml").is_file():
        return checkout / "outputs"
    raise ValueError(
        f"atlas.query: no directory of cubes: pass cube_dir=..., set ${CUBE_DIR_ENV}, or solve "
        "exactly with exact=True"
    )


def query(
    v,
    criterion=None,
    load=None,
    exact: bool = False,
    cube_dir=None,
    lattice=None,
    *,
    cube=None,
    **params,
) -> QueryResult:
    """The atlas' answer at speed v and the criterion's parameters (see the module docstring).

    ``cube_dir``: the directory of the cubes (default ``default_cube_dir()``); ``lattice``: the
    lattice of an exact answer (default: that of the cube given by ``cube``/``cube_dir``, else
    Slepyan's chain), or the lattice the cube must hold.
    ``cube``: an opened cube (``xr.Dataset``, NetCDF or Zarr; the ``ds.atlas`` accessor passes
    its own) to read instead of ``<cube_dir>/<name>.nc``: the criterion's cube, or the profiles
    cube for the brittle criterion. Its samples are read from the ``profiles`` cube beside the
    file it was opened from; a dataset with no such file is solved exactly on its lattice.

    >>> r = query(0.3, "incubation", exact=True, tau=1.0)
    >>> r.source, r.admissible, round(r.ratio, 4)
    ('exact', True, 0.9081)
    """
    crit = resolve_criterion(criterion, params)
    p = _check_params(crit, params)
    loads = _loads(load)
    asked = as_lattice(lattice)
    if exact:
        lat = asked if asked is not None else _given_cube_lattice(cube, cube_dir)
        return _exact(crit, _speed(v, lat), p, loads, lat)
    if cube is not None:
        source = cube.encoding.get("source")
        directory = Path(source).parent if source else None
    else:
        directory = default_cube_dir() if cube_dir is None else Path(cube_dir)
    return _from_cube(crit, v, p, loads, directory, asked, cube)


def _given_cube_lattice(cube, cube_dir):
    """The lattice of an exact answer asked with a cube and no lattice: the given cube's (the
    dataset's, or that of the profiles cube in ``cube_dir``), else (no cube there) Slepyan's
    chain. An exact
    answer next to a cube of the double chain is the double chain's, not another lattice's."""
    if cube is not None:
        from atlas.cubes.io import CubeError, stored_lattice  # lazy: keeps xarray off import

        try:
            return stored_lattice(cube)
        except CubeError as exc:
            raise ValueError(f"the given cube: {exc}") from None
    if cube_dir is None:
        return default_lattice()
    path = Path(cube_dir) / "profiles.nc"
    _trim_cache()
    try:
        return _open_cube(path, (), ("v",), _build_hint(path)).lattice
    except MissingCube:  # no cubes there: what the missing cube's message offers (--exact)
        return default_lattice()


def _result(crit, v, p, loads, lattice, ratio, admissible, err, source, note="") -> QueryResult:
    from atlas.criteria.base import opening_from_ratio  # lazy: keeps numba off this module's import

    r = float(ratio)
    physics = None if _is_default(lattice) else lattice  # Slepyan's chain: its own arithmetic
    comps = tuple(getattr(physics, "load_components", ()))

    def over_ratio(f):
        return float(f) / r if r > 0 else math.inf

    force = {}
    for ld in loads:
        f = force_ratio(v, ld, lattice=physics)
        if comps:  # a lattice with several forces: one per component
            force[ld] = {c: over_ratio(x) for c, x in zip(comps, np.ravel(f), strict=True)}
        else:
            force[ld] = over_ratio(f)
    return QueryResult(
        criterion=crit.name,
        v=v,
        parameters=dict(p),
        opening=float(opening_from_ratio(r)),
        ratio=r,
        force=force,
        admissible=bool(admissible),
        error_estimate=float(err),
        source=source,
        note=note,
        lattice=lattice_mapping(lattice),
        lattice_label=str(lattice.label),
    )


@lru_cache(maxsize=8)
def _exact_samples(v: float, lattice):
    """Samples of the steady state at v on ``lattice`` at EXACT_STEP, and the bound on their w
    error (``atlas.steady.w_error.w_error_bound``). A speed where the solver misses its
    accuracy contract raises ``atlas.AccuracyError``."""
    # lazy: keeps numba off this module's import
    from atlas.steady.samples import samples_from_state

    state = steady_state(v) if _is_default(lattice) else steady_state(v, lattice=lattice)
    samples = samples_from_state(state, EXACT_STEP)
    return samples, w_error_bound(float(state.error_estimate), float(samples.w[0]))


def _exact(crit, v, p, loads, lattice, note="") -> QueryResult:

    samples, w_error = _exact_samples(v, lattice)
    grid = {k: np.array([x]) for k, x in p.items()}
    ev, err = evaluate_with_error(crit, samples, grid, w_error, extras=False)
    ratio = float(np.ravel(ev.ratio)[0])
    adm = bool(np.ravel(ev.admissible)[0])
    return _result(crit, v, p, loads, lattice, ratio, adm, float(np.ravel(err)[0]), "exact", note)


# ---- cubes ---------------------------------------------------------------------------------
_CACHE: dict = {}


class _Cube:
    """The coordinates, lattice and identity of one cube file (read once per file version);
    the values are read as small hyperslabs."""

    def __init__(self, path: Path, variables: tuple[str, ...], axes: tuple[str, ...]):
        # lazy: keeps xarray off this module's import
        from atlas.cubes.io import HDF5_LOCK, open_netcdf_raw

        self.path = path
        try:
            nc = open_netcdf_raw(path)
        except OSError as exc:
            raise ValueError(f"cannot read cube {path}: {exc}") from None
        with HDF5_LOCK:
            try:
                self._read_header(nc, path, variables, axes)
            except BaseException:
                nc.close()
                raise

    def _read_header(self, nc, path: Path, variables, axes) -> None:
        nc.set_auto_mask(False)
        self.nc = nc
        for name in variables:
            if name not in nc.variables:
                raise ValueError(f"cube {path} has no variable {name!r}")
        self.axes = axes
        self.coords = {}
        for a in axes:
            if a not in nc.variables:
                raise ValueError(f"cube {path} has no coordinate {a!r}")
            self.coords[a] = np.asarray(nc.variables[a][:], dtype=float)
        attrs = {k: nc.getncattr(k) for k in nc.ncattrs()}
        self.attrs = attrs
        self.lattice = cube_lattice(attrs, str(path))
        self.config_sha = str(attrs.get("atlas_config_sha256", ""))

    def close(self) -> None:
        """Close the file under the HDF5 lock (a close left to the garbage collector would run
        in whatever thread collects it)."""
        from atlas.cubes.io import HDF5_LOCK  # lazy: keeps xarray off this module's import

        with HDF5_LOCK:
            self.nc.close()

    def block(self, name, slices):
        from atlas.cubes.io import HDF5_LOCK  # lazy: keeps xarray off this module's import

        with HDF5_LOCK:
            return np.asarray(self.nc.variables[name][tuple(slices)], dtype=float)

    def dims(self, name) -> tuple[str, ...]:
        return tuple(self.nc.variables[name].dimensions)


class _DatasetCube(_Cube):
    """``_Cube`` over an opened dataset (an in-memory cube, or a Zarr store opened through
    ``atlas.cubes.io``): the same coordinates, lattice, identity and blocks."""

    def __init__(self, ds, path, variables: tuple[str, ...], axes: tuple[str, ...]):
        # lazy: keeps xarray off this module's import
        from atlas.cubes.io import CubeError, stored_lattice

        self.path, self.ds = path, ds
        for name in variables:
            if name not in ds.variables:
                raise ValueError(f"cube {path} has no variable {name!r}")
        self.axes = axes
        self.coords = {}
        for a in axes:
            if a not in ds.variables:
                raise ValueError(f"cube {path} has no coordinate {a!r}")
            self.coords[a] = np.asarray(ds[a].values, dtype=float)
        try:
            self.lattice = stored_lattice(ds)
        except CubeError as exc:
            raise ValueError(f"cube {path}: {exc}") from None
        self.config_sha = str(ds.attrs.get("atlas_config_sha256", ""))
        self.attrs = dict(ds.attrs)

    def close(self) -> None:
        pass  # the caller owns the dataset

    def block(self, name, slices):
        from atlas.cubes.io import HDF5_LOCK  # lazy: keeps xarray off this module's import

        with HDF5_LOCK:  # a dataset opened lazily from NetCDF reads under the lock
            return np.asarray(self.ds[name].values[tuple(slices)], dtype=float)

    def dims(self, name) -> tuple[str, ...]:
        return tuple(self.ds[name].dims)


def _open_cube(path: Path, variables: tuple[str, ...], axes: tuple[str, ...], hint: str) -> _Cube:
    if not path.exists():
        zarr = store_path(path, "zarr")
        if zarr.exists():  # the Zarr store of the same cube (atlas run --store zarr)
            from atlas.cubes.io import open_cube  # lazy: keeps xarray off this module's import

            return _DatasetCube(open_cube(zarr, lazy=True), zarr, variables, axes)
    try:
        st = os.stat(path)
    except OSError:
        raise MissingCube(path, hint) from None
    key = (str(path), st.st_mtime_ns, st.st_size, variables, axes)
    if key not in _CACHE:
        _CACHE[key] = _Cube(path, variables, axes)
    return _CACHE[key]


def _trim_cache(keep: int = 8) -> None:
    """Close the cached cubes if there are more than ``keep`` (a long session over many cube
    versions: keep few files open). Called before a query opens its cubes, never between: a
    query holds two (its criterion's and the profiles), and closing one it holds made its next
    read fail ("NetCDF: Not a valid ID")."""
    if len(_CACHE) > keep:
        for cube in _CACHE.values():
            cube.close()
        _CACHE.clear()


def _build_hint(path: Path) -> str:
    return f"build it with `atlas run --output-dir {path.parent}`, or solve exactly (exact=True)"


def _from_cube(crit, v, p, loads, cube_dir: Path | None, asked, dataset=None) -> QueryResult:
    _trim_cache()

    # a criterion without a cube whose mask another cube carries (brittle: profiles.nc); its
    # strength ratio is 1
    brittle = not crit.parameters and crit.mask_source is not None
    if not crit.has_cube and not brittle:
        lat = asked if asked is not None else default_lattice()
        note = f"criterion {crit.name!r} has no cube"
        return _exact(crit, _speed(v, lat), p, loads, lat, note=note)
    axes = ("v", *crit.parameter_names)
    variables = (crit.mask_source[1],) if brittle else (crit.ratio_name, "admissible")
    if dataset is not None:
        path = dataset.encoding.get("source", "(the given dataset)")
        cube = _DatasetCube(dataset, path, variables, axes)
    else:
        path = cube_dir / (f"{crit.mask_source[0]}.nc" if brittle else f"{crit.name}.nc")
        cube = _open_cube(path, variables, axes, _build_hint(path))
    if not brittle and cube.dims(crit.ratio_name) != axes:
        raise ValueError(
            f"cube {path}: {crit.ratio_name} has dims {cube.dims(crit.ratio_name)}, expected {axes}"
        )
    lat = cube.lattice
    check_same(asked, lat, str(path))
    vv = _speed(v, lat)
    for a in crit.parameter_names:
        x = cube.coords[a]
        if not (x[0] - 1e-12 <= p[a] <= x[-1] + 1e-12):
            raise ValueError(
                f"{a} = {p[a]:g} is outside the cube's grid [{x[0]:g}, {x[-1]:g}] "
                f"({path}); solve it exactly (--exact; exact=True in Python)"
            )
    xv = cube.coords["v"]
    if not (xv[0] <= vv <= xv[-1]):
        note = f"v outside the cube's range [{xv[0]:g}, {xv[-1]:g}]"
        return _exact(crit, vv, p, loads, lat, note=note)
    node = _node_index(xv, vv)
    if node is None:
        i = int(np.searchsorted(xv, vv)) - 1
        note = (
            f"v between the cube's speeds {xv[i]:g} and {xv[i + 1]:g}: solved exactly on its "
            "lattice (no interpolation between the cube's profiles can be bounded)"
        )
        return _exact(crit, vv, p, loads, lat, note=note)
    if brittle:  # u_s/u0 = 1 by definition; the cube's mask at that speed
        adm = bool(cube.block(crit.mask_source[1], [slice(node, node + 1)])[0])
        return _result(crit, vv, p, loads, lat, 1.0, adm, 0.0, "cube")
    stored = _stored_samples(cube_dir, cube, node)
    if stored is None:
        note = (
            "profiles.nc does not hold the samples this cube was built from"
            if cube_dir is not None
            else "a dataset not read from a file has no profiles cube beside it"
        ) + ": solved exactly on its lattice"
        return _exact(crit, vv, p, loads, lat, note=note)
    samples, w_error = stored
    grid = {k: np.array([x]) for k, x in p.items()}
    ev, err = evaluate_with_error(crit, samples, grid, w_error, extras=False)
    ratio = float(np.ravel(ev.ratio)[0])
    err = float(np.ravel(err)[0]) + _drift(crit, cube, node, p, ratio)
    adm = bool(np.ravel(ev.admissible)[0])
    answer = _result(crit, vv, p, loads, lat, ratio, adm, err, "cube")
    if not err <= CUBE_ESTIMATE_CHECKED:
        note = (
            f"the cube's samples give an error estimate of {err:.1e} here (above "
            f"{CUBE_ESTIMATE_CHECKED:g}): solved exactly on its lattice, a tighter estimate"
        )
        exact = _exact(crit, vv, p, loads, lat, note=note)
        if exact.error_estimate < err:
            return exact
    return answer


def _node_index(x: np.ndarray, t: float) -> int | None:
    """The index of the grid speed equal to t (to round-off), else None."""
    i = int(np.argmin(np.abs(x - t)))
    return i if abs(float(x[i]) - t) <= 1e-12 * max(1.0, abs(t)) else None


def _stored_samples(cube_dir: Path | None, cube: _Cube, node: int):
    """(the criteria's samples at the cube's speed number ``node``, read from ``profiles.nc``
    beside the cube, and their stored w error estimate), or None if that ``profiles.nc`` is not
    the one the cube was built from (another configuration, other speeds)."""
    # lazy: keeps xarray off this module's import
    from atlas.cubes.io import SAMPLE_VARS, samples_from_rows

    if cube_dir is None:  # a dataset not opened from a file: no profiles beside it
        return None
    try:
        prof = _open_cube(
            cube_dir / "profiles.nc", (*SAMPLE_VARS, "w_error_estimate"), ("v", "eta_ahead"), ""
        )
    except (MissingCube, ValueError):
        return None
    v = float(cube.coords["v"][node])
    row = _node_index(prof.coords["v"], v)
    if prof.config_sha != cube.config_sha or row is None:
        return None
    eta = prof.coords["eta_ahead"]
    at = [slice(row, row + 1)]
    arrays = [
        prof.block(name, at + [slice(None)] * (len(prof.dims(name)) - 1))[0] for name in SAMPLE_VARS
    ]
    samples = samples_from_rows(v, *arrays, float(eta[1] - eta[0]))
    stored = float(prof.block("w_error_estimate", at)[0])
    if f"numerics_{W_ERROR_SAFETY}" not in prof.attrs:  # written before it stored the bound:
        stored = w_error_bound(stored, float(samples.w[0]))  # the value is the solver's own
    return samples, stored


def _drift(crit, cube: _Cube, node: int, p: dict, ratio: float) -> float:
    """|the cube's stored ratio - the one recomputed from its samples| where the parameters
    are grid points of the cube (0 otherwise): nonzero only if the criterion's code changed
    since the cube was built, and then part of the error."""
    index = [slice(node, node + 1)]
    for a in crit.parameter_names:
        j = _node_index(cube.coords[a], p[a])
        if j is None:
            return 0.0
        index.append(slice(j, j + 1))
    stored = float(np.ravel(cube.block(crit.ratio_name, index))[0])
    return abs(stored - ratio) if math.isfinite(stored) and math.isfinite(ratio) else 0.0


# ---- human-readable form -----------------------------------------------------------------
#: one-line reminders of the load cases (atlas.LOAD_DESCRIPTIONS has the full text)
LOAD_SHORT = {
    "far_field_tension": "tension at a free end of the detached chain",
    "remote_point_force": "point force far behind the tip (the paper's setting)",
    "incident_wave": "incident step wave of strain a (force k a)",
    "paper_eq5": "the paper's eq:fove0 convention (sqrt 2 times the point force)",
}


def format_result(r: QueryResult, crit) -> str:
    """The answer in words, with units and load cases."""
    pars = ", ".join(f"{k} = {x:g}" for k, x in r.parameters.items())
    head = f"{crit.long_name} criterion ({crit.label}) at v = {r.v:g} v_c on {r.lattice_label}"
    if pars:
        head += (
            f", {pars} (units of spacing/v_c)" if set(r.parameters) <= {"tau", "D"} else f", {pars}"
        )
    src = "from the cube's samples of this speed" if r.source == "cube" else "solved exactly"
    lines = [head, f"  source: {src}" + (f" ({r.note})" if r.note else "")]
    rel = r.error_estimate / abs(r.ratio) if r.ratio not in (0.0,) else math.inf
    lines.append(f"  u_s/u0 ({crit.ratio_name}) = {r.ratio:.7g}  +- {r.error_estimate:.1e}")
    lines.append(f"  u0/u_s (opening)  = {r.opening:.7g}  (relative error {rel:.1e})")
    adm = "yes" if r.admissible else "no"
    lines.append(f"  admissible: {adm} ({crit.admissible_description})")
    lines.append("  force F/(k u_s) by load case (same relative error):")
    for ld, f in r.force.items():
        if isinstance(f, dict):  # a lattice with several forces: one line per component
            for c, x in f.items():
                lines.append(f"    {ld:<20} {c:<8} {x:.7g}    {LOAD_SHORT.get(ld, '')}")
        else:
            lines.append(f"    {ld:<20} {f:.7g}    {LOAD_SHORT.get(ld, '')}")
    return "\n".join(lines)

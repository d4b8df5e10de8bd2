"""Point queries: what the atlas says about one crack speed and one criterion parameter point.

``query(v, criterion, load, exact, cube_dir, **params)`` answers, for each load case,

    u0/u_s (opening),  u_s/u0 (ratio: 1, Psi or Lambda),  F/(k u_s) = (F/(k u0))/ratio,
    admissible (no bond ahead meets the criterion first),  error estimate,

either from the criterion's cube ``<cube_dir>/<name>.nc`` (source "cube") or by solving the
steady state (source "exact").

From the cube: the ratio is interpolated by tensor-product cubic Lagrange interpolation (4
nearest grid nodes per axis) along v and every parameter; its error estimate is the difference
to the multilinear interpolant on the enclosing cell (the linear error, an upper estimate of the
cubic's where the ratio is smooth and a warning sign where it is not) plus the cube's stored
numerics error. The admissibility is the mask of the cell's corners when they all agree;
otherwise, or when the stencil holds a non-finite ratio, the point is solved exactly. F/(k u0)
is the closed form of the load case (``atlas.force_ratio``), so the force's relative error is the
ratio's. A speed outside the cube's v range is solved exactly; a parameter outside the cube's
grid is an error unless ``exact=True``.

The lattice: the cube's own (its ``atlas_lattice`` attribute; Slepyan's chain for cubes without
it), or ``lattice=`` for an exact answer without a cube. The speed is checked against it (a speed
in a band without a steady state is refused naming the band), the exact solves and the force
relations use it, and a lattice with several forces (``load_components``) answers one force
per component: ``force[load]`` is then ``{component: F}``.

Units: v in v_c; parameters as their criterion declares (tau, D in 1/v_c); forces F/(k u_s).
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from atlas.steady.loads import LOAD_CASES, force_ratio

__all__ = ["QueryResult", "query", "resolve_criterion", "EXACT_ERROR_FLOOR"]

#: error floor of an exact answer: the criteria's sampled quadratures against a step-1/1024
#: reference (docs/accuracy.md: Psi within 6e-8, Lambda within 8e-7)
EXACT_ERROR_FLOOR = 1e-6


@dataclass(frozen=True)
class QueryResult:
    """The atlas' answer at one point (see the module docstring). Frozen; ``to_dict`` for JSON."""

    criterion: str
    v: float
    parameters: dict = field(default_factory=dict)
    opening: float = math.nan  # u0/u_s
    ratio: float = math.nan  # u_s/u0
    # load case -> F/(k u_s); with several forces load case -> {component: F/(k u_s)}
    force: dict = field(default_factory=dict)
    admissible: bool = False
    error_estimate: float = math.nan  # absolute, on the ratio u_s/u0
    source: str = "exact"  # "cube" or "exact"
    note: str = ""  # why an answer from the cube was solved exactly, if it was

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
    from atlas.criteria import get_criterion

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
    g = crit.validate_grid({k: [v] for k, v in params.items()}) if crit.parameters else {}
    if not crit.parameters and params:
        raise ValueError(f"criterion {crit.name!r} takes no parameters; got {sorted(params)}")
    return {k: float(x[0]) for k, x in g.items()}


def _speed(v, lattice=None) -> float:
    from atlas.core.validation import as_speeds

    x = as_speeds(v, "v") if lattice is None else lattice.check_speeds(v, "v")
    if np.ndim(x) != 0:
        raise ValueError("v must be one speed (a query is a point)")
    return float(x)


def _cube_lattice(path: Path, dataset=None):
    """The lattice a cube was built on (its ``atlas_lattice`` attribute), None without one."""
    from atlas.lattices.registry import lattice_from_json

    if dataset is not None:
        text = dataset.attrs.get("atlas_lattice")
    else:
        from atlas.cubes.io import HDF5_LOCK, open_netcdf_raw

        if not path.exists():
            return None
        try:
            nc = open_netcdf_raw(path)
        except OSError:
            return None
        with HDF5_LOCK:
            text = nc.getncattr("atlas_lattice") if "atlas_lattice" in nc.ncattrs() else None
            nc.close()
    return None if text is None else lattice_from_json(str(text))


def query(
    v,
    criterion=None,
    load=None,
    exact: bool = False,
    cube_dir="outputs",
    *,
    cube=None,
    lattice=None,
    **params,
) -> QueryResult:
    """The atlas' answer at speed v and the criterion's parameters (see the module docstring).

    ``cube``: an opened cube (``xr.Dataset``, NetCDF or Zarr; the ``ds.atlas`` accessor passes
    its own) to interpolate instead of ``<cube_dir>/<name>.nc``: the criterion's cube, or the
    profiles cube for the brittle criterion. ``lattice``: the lattice of an exact answer when
    there is no cube to take it from (default Slepyan's chain).

    >>> r = query(0.3, "incubation", exact=True, tau=1.0)
    >>> r.source, r.admissible, round(r.ratio, 4)
    ('exact', True, 0.9081)
    """
    crit = resolve_criterion(criterion, params)
    masked = not crit.parameters and crit.mask_source is not None  # brittle: profiles.nc
    path = Path(cube_dir) / (f"{crit.mask_source[0]}.nc" if masked else f"{crit.name}.nc")
    stored = _cube_lattice(path, cube)
    lat = stored if stored is not None else lattice
    vv = _speed(v, lat)
    p = _check_params(crit, params)
    loads = _loads(load)
    if exact:
        return _exact(crit, vv, p, loads, lattice=lat)
    return _from_cube(crit, vv, p, loads, Path(cube_dir), cube, lattice=lat)


def _result(
    crit, v, p, loads, ratio, admissible, err, source, note="", lattice=None
) -> QueryResult:
    from atlas.criteria.base import opening_from_ratio

    r = float(ratio)
    comps = tuple(getattr(lattice, "load_components", ()))

    def over_ratio(f):
        return float(f) / r if r > 0 else math.inf

    force = {}
    for ld in loads:
        f = force_ratio(v, ld) if lattice is None else force_ratio(v, ld, lattice=lattice)
        if comps:  # one force per component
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
    )


def _exact(crit, v, p, loads, note="", lattice=None) -> QueryResult:
    from atlas.solver.wiener_hopf import steady_state
    from atlas.steady.samples import ahead_samples

    grid = {k: np.array([x]) for k, x in p.items()}
    if lattice is None:
        samples, state = ahead_samples(v), steady_state(v)
    else:
        samples, state = ahead_samples(v, lattice), steady_state(v, lattice=lattice)
    ev = crit.evaluate(samples, grid)
    ratio = float(np.ravel(ev.ratio)[0])
    adm = bool(np.ravel(ev.admissible)[0])
    err = max(float(state.error_estimate), EXACT_ERROR_FLOOR)
    return _result(crit, v, p, loads, ratio, adm, err, "exact", note, lattice)


# ---- cubes ---------------------------------------------------------------------------------
_CACHE: dict = {}


class _Cube:
    """The coordinates and numerics error of one cube file (read once per file version); the
    values are read as small hyperslabs."""

    def __init__(self, path: Path, ratio_name: str, axes: tuple[str, ...]):
        from atlas.cubes.io import HDF5_LOCK, open_netcdf_raw

        self.path = path
        try:
            nc = open_netcdf_raw(path)
        except OSError as exc:
            raise ValueError(f"cannot read cube {path}: {exc}") from None
        with HDF5_LOCK:
            self._read_header(nc, path, ratio_name, axes)

    def _read_header(self, nc, path: Path, ratio_name: str, axes: tuple[str, ...]) -> None:
        nc.set_auto_mask(False)
        self.nc = nc
        for name in (ratio_name, "admissible") if ratio_name else ("brittle_admissible",):
            if name not in nc.variables:
                raise ValueError(f"cube {path} has no variable {name!r}")
        self.ratio_name = ratio_name
        self.axes = axes
        self.coords = {}
        for a in axes:
            if a not in nc.variables:
                raise ValueError(f"cube {path} has no coordinate {a!r}")
            self.coords[a] = np.asarray(nc.variables[a][:], dtype=float)
        if ratio_name:
            dims = nc.variables[ratio_name].dimensions
            if tuple(dims) != axes:
                raise ValueError(f"cube {path}: {ratio_name} has dims {dims}, expected {axes}")
        self.numerics_error = max(
            [
                float(nc.getncattr(k))
                for k in nc.ncattrs()
                if k.startswith("numerics_") and k.endswith("error_estimate_max")
            ]
            or [0.0]
        )

    def close(self) -> None:
        """Close the file under the HDF5 lock (a close left to the garbage collector would run
        in whatever thread collects it)."""
        from atlas.cubes.io import HDF5_LOCK

        with HDF5_LOCK:
            self.nc.close()

    def block(self, name, slices):
        from atlas.cubes.io import HDF5_LOCK

        with HDF5_LOCK:
            return np.asarray(self.nc.variables[name][tuple(slices)], dtype=float)


class _DatasetCube(_Cube):
    """``_Cube`` over an opened dataset (an in-memory cube, or a Zarr store opened through
    ``atlas.cubes.io``): the same coordinates, blocks and numerics error."""

    def __init__(self, ds, path, ratio_name: str, axes: tuple[str, ...]):
        self.path, self.ds = path, ds
        for name in (ratio_name, "admissible") if ratio_name else ("brittle_admissible",):
            if name not in ds.variables:
                raise ValueError(f"cube {path} has no variable {name!r}")
        self.ratio_name, self.axes = ratio_name, axes
        self.coords = {}
        for a in axes:
            if a not in ds.variables:
                raise ValueError(f"cube {path} has no coordinate {a!r}")
            self.coords[a] = np.asarray(ds[a].values, dtype=float)
        if ratio_name and tuple(ds[ratio_name].dims) != axes:
            raise ValueError(
                f"cube {path}: {ratio_name} has dims {ds[ratio_name].dims}, expected {axes}"
            )
        self.numerics_error = max(
            [
                float(x)
                for k, x in ds.attrs.items()
                if k.startswith("numerics_") and k.endswith("error_estimate_max")
            ]
            or [0.0]
        )

    def close(self) -> None:
        pass  # the caller owns the dataset

    def block(self, name, slices):
        from atlas.cubes.io import HDF5_LOCK

        with HDF5_LOCK:  # a dataset opened lazily from NetCDF reads under the lock
            return np.asarray(self.ds[name].values[tuple(slices)], dtype=float)


def _open_cube(path: Path, ratio_name, axes) -> _Cube:
    if not path.exists():
        from atlas.cubes.io import open_cube, store_path

        zarr = store_path(path, "zarr")
        if zarr.exists():  # the Zarr store of the same cube (atlas run --store zarr)
            return _DatasetCube(open_cube(zarr, lazy=True), zarr, ratio_name, axes)
    try:
        st = os.stat(path)
    except OSError:
        raise ValueError(
            f"no cube {path}: build it with 'atlas run --output-dir {path.parent}' or ask with "
            "--exact"
        ) from None
    key = (str(path), st.st_mtime_ns, st.st_size, ratio_name, axes)
    if key not in _CACHE:
        if len(_CACHE) > 8:  # a long session over many cube versions: keep few files open
            for cube in _CACHE.values():
                cube.close()
            _CACHE.clear()
        _CACHE[key] = _Cube(path, ratio_name, axes)
    return _CACHE[key]


def _stencil(x: np.ndarray, t: float):
    """Indices of the enclosing cell (i, i+1) and of the 4-point stencil around t (shifted
    inwards at the edges; fewer points on grids shorter than 4)."""
    n = x.size
    if n == 1:
        return 0, 0, 0, 1
    i = int(np.clip(np.searchsorted(x, t, side="right") - 1, 0, n - 2))
    lo = int(np.clip(i - 1, 0, max(n - 4, 0)))
    return i, i + 1, lo, min(lo + 4, n)


def _lagrange(xs: np.ndarray, t: float) -> np.ndarray:
    """Weights of the Lagrange interpolant through xs at t."""
    w = np.ones(xs.size)
    for j in range(xs.size):
        for m in range(xs.size):
            if m != j:
                w[j] *= (t - xs[m]) / (xs[j] - xs[m])
    return w


def _from_cube(crit, v, p, loads, cube_dir: Path, dataset=None, lattice=None) -> QueryResult:
    # a criterion without a cube whose mask another cube carries (brittle: profiles.nc); its
    # strength ratio is 1
    brittle = not crit.parameters and crit.mask_source is not None
    lat = {"lattice": lattice}
    if not crit.has_cube and not brittle:
        return _exact(crit, v, p, loads, note=f"criterion {crit.name!r} has no cube", **lat)
    axes = ("v", *crit.parameter_names)
    ratio_name = None if brittle else crit.ratio_name
    if dataset is not None:
        path = dataset.encoding.get("source", "(the given dataset)")
        cube = _DatasetCube(dataset, path, ratio_name, axes)
    else:
        path = cube_dir / (f"{crit.mask_source[0]}.nc" if brittle else f"{crit.name}.nc")
        cube = _open_cube(path, ratio_name, axes)
    point = {"v": v, **p}
    for a in crit.parameter_names:
        x = cube.coords[a]
        if not (x[0] - 1e-12 <= point[a] <= x[-1] + 1e-12):
            raise ValueError(
                f"{a} = {point[a]:g} is outside the cube's grid [{x[0]:g}, {x[-1]:g}] "
                f"({path}); use --exact to solve it"
            )
    xv = cube.coords["v"]
    if not (xv[0] <= v <= xv[-1]):
        note = f"v outside the cube's range [{xv[0]:g}, {xv[-1]:g}]"
        return _exact(crit, v, p, loads, note=note, **lat)
    cells, stencils, wc, wl = [], [], [], []
    for a in axes:
        x = cube.coords[a]
        i, j, lo, hi = _stencil(x, point[a])
        cells.append(slice(i, j + 1))
        stencils.append(slice(lo, hi))
        wc.append(_lagrange(x[lo:hi], point[a]))
        lin = np.zeros(hi - lo)
        if j > i:
            f = (point[a] - x[i]) / (x[j] - x[i])
            lin[i - lo], lin[j - lo] = 1.0 - f, f
        else:
            lin[i - lo] = 1.0
        wl.append(lin)
    mask_name = crit.mask_source[1] if brittle else "admissible"
    corners = cube.block(mask_name, cells)
    if brittle:
        cubic = linear = 1.0
    else:
        blk = cube.block(crit.ratio_name, stencils)
        if not np.all(np.isfinite(blk)):
            return _exact(crit, v, p, loads, note="non-finite ratio next to the point", **lat)
        cubic, linear = blk, blk
        for w_c, w_l in zip(wc, wl, strict=True):
            cubic = np.tensordot(w_c, cubic, axes=(0, 0))
            linear = np.tensordot(w_l, linear, axes=(0, 0))
        cubic, linear = float(cubic), float(linear)
    if np.all(corners == corners.flat[0]):
        err = abs(cubic - linear) + cube.numerics_error
        return _result(crit, v, p, loads, cubic, bool(corners.flat[0]), err, "cube", "", lattice)
    note = "the neighbouring grid points disagree on admissibility"
    return _exact(crit, v, p, loads, note=note, **lat)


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
    head = f"{crit.long_name} criterion ({crit.label}) at v = {r.v:g} v_c"
    if pars:
        head += (
            f", {pars} (units of spacing/v_c)" if set(r.parameters) <= {"tau", "D"} else f", {pars}"
        )
    src = "interpolated from the cube" if r.source == "cube" else "solved exactly"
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

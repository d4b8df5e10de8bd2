"""One table of CF metadata for every variable the atlas writes, and the cube schema.

Computations set values only; this module owns ``long_name``, ``units``, ``description`` and the
flag attributes of masks, so all cubes describe a quantity the same way (the xclim split between
indices and indicators). The schema is the contract between stages and with downstream readers:
the stage that writes each cube, its coordinates and its variables with their dimensions.

Two kinds of tables:

- fixed stages (``profiles``, and any stage added to ``_STAGE_VARS``/``_SCHEMA``): written out
  below, one entry per variable;
- the criteria: the cube ``<name>.nc`` of every criterion and the ``admissibility`` summary are
  generated from the ``atlas.criteria.Criterion`` declarations (ratio, parameters, extras), so a
  new criterion needs no edit here (``stage_tables``).

Units: every quantity is dimensionless in the unit system k = M = lattice spacing = v_c = 1
(``UNIT_SYSTEM``), so ``units = "1"`` throughout; ``units_scale`` says, machine-readably, what
each number is measured in (``SCALE_SYMBOLS``: "v_c", "spacing / v_c", "u0", "k u_s", "1" for
a pure number, ...), from this table for the fixed variables and from the criteria's
``Parameter.scale``/``ExtraVariable.scale`` for theirs; ``description`` says it in words.

Coordinates: the positions along the chain in the crack's frame (``eta``, ``eta_ahead``) are the
Cartesian x of the problem and say so with ``cartesian_axis = "X"``, which cf-xarray reads
(``ds.cf["X"]``, ``ds.cf.axes``). Not CF's ``axis = "X"``: CF reads that as longitude or, with
``standard_name = "projection_x_coordinate"``, as a length in metres, and the checker refuses
either on a coordinate in lattice spacings (units "1"). The other coordinates, crack speed and
criterion parameters, span a parameter space that no CF axis type (space and time) describes,
and no quantity of the atlas has a CF standard name (the table has no crack speed, incubation
time or dimensionless displacement), so none carries ``axis`` or ``standard_name``; cf-xarray
reaches the masks through their ``flag_values``/``flag_meanings``
(``ds["admissible"].cf == "admissible"``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any, NamedTuple

import numpy as np

from atlas.steady.w_error import W_ERROR_DEFINITION

__all__ = [
    "ADMISSIBILITY",
    "CONVENTIONS",
    "FLAG_MEANINGS",
    "FLAG_VALUES",
    "INTERVALS_LAYOUT",
    "REFERENCES",
    "SCALE_SYMBOLS",
    "SCHEMA",
    "STAGES",
    "STORES",
    "STORE_SUFFIX",
    "UNITS_SCALE_CONVENTION",
    "UNIT_SYSTEM",
    "VARIABLES",
    "W_ERROR_SAFETY",
    "StageTables",
    "attributes",
    "is_mask",
    "kind",
    "schema",
    "stage_names",
    "stage_tables",
    "store_of",
    "store_path",
]

CONVENTIONS = "CF-1.11"
UNIT_SYSTEM = (
    "dimensionless units: lattice spacing = 1, bond stiffness k = 1, mass M = 1, "
    "v_c = sqrt(k/M) = 1; speeds in units of v_c, lengths (eta) in lattice spacings, "
    "times (tau, D) in units of spacing/v_c, displacements normalised by the tip opening u0 "
    "or the static strength u_s, forces by k u0 or k u_s"
)
REFERENCES = (
    "N. Gorbushin, G. Vitucci, G. Volkov, G. Mishuris (2017), Influence of fracture criteria on "
    "dynamic fracture propagation in a discrete chain, International Journal of Fracture "
    "(2017), arXiv:1704.08222; "
    "L. I. Slepyan (2002), Models and Phenomena in Fracture Mechanics, Springer"
)

FLAG_VALUES = np.array([0, 1], dtype=np.int8)
#: key of the profiles cube's numerics (global attribute ``numerics_w_error_safety``): the factor
#: of the stored ``w_error_estimate`` bound (atlas.steady.w_error.W_SAFETY); a cube without it
#: was written when the variable held the solver's own estimate, which readers then bound
W_ERROR_SAFETY = "w_error_safety"
FLAG_MEANINGS = "not_admissible admissible"

INTERVALS_LAYOUT = (
    "Admissible speed intervals are stored as padded arrays: for a criterion C, "
    "C_interval_lo(..., C_interval) and C_interval_hi(..., C_interval) hold the first and last "
    "grid speed of each maximal run of admissible speeds, in increasing order; "
    "C_interval_count(...) says how many entries are used; unused entries are NaN. "
    "Example (xarray): ds.incubation_interval_lo.sel(tau=3.0)[: int(ds.incubation_interval_count"
    ".sel(tau=3.0))]."
)

#: the stores a cube can be written to: NetCDF-4 files (the default) and Zarr (format 3)
#: directories, chunked along the swept dimensions (large sweeps, clusters)
STORES = ("netcdf", "zarr")
#: the file suffix of each store
STORE_SUFFIX = MappingProxyType({"netcdf": ".nc", "zarr": ".zarr"})


def store_path(path: str | Path, store: str) -> Path:
    """``path`` with the suffix of ``store`` (``profiles.nc`` -> ``profiles.zarr``): a path
    rule only, so a reader can look for a cube without importing xarray."""
    if store not in STORES:
        raise ValueError(f"store must be one of {list(STORES)}; got {store!r}")
    return Path(path).with_suffix(STORE_SUFFIX[store])


def store_of(path: str | Path) -> str:
    """The store of an existing cube: a Zarr store is a directory, a NetCDF cube a file."""
    return "zarr" if Path(path).is_dir() else "netcdf"


#: stages with a fixed table below; every criterion with a cube is a stage of its own name
#: (between profiles and admissibility: ``stage_names``)
STAGES = ("profiles", "admissibility")
#: the summary stage, generated from the configured criteria
ADMISSIBILITY = "admissibility"

_MASK = "mask"
_COUNT = "count"

# --- scales: what each dimensionless number is measured in (the ``units_scale`` attribute) ---
#: the symbols a ``units_scale`` is written in; the quantity is the stored value times the
#: product of its symbols (powers written as "/ x" or "x^2"), "1" a pure number
SCALE_SYMBOLS = MappingProxyType(
    {
        "spacing": "the lattice spacing (lengths, eta)",
        "v_c": "sqrt(k/M), the long-wave speed of Slepyan's chain (speeds)",
        "k": "the bond stiffness",
        "M": "the mass of a particle",
        "u0": "the crack-tip opening u(0) of the steady state",
        "u_s": "the static strength of a bond (its critical elongation)",
        "G0": "k u0^2/2, the energy of the bond broken at the tip",
    }
)
UNITS_SCALE_CONVENTION = (
    'units_scale: every number is dimensionless (units = "1") and its units_scale says in '
    "what it is measured: the quantity is the value times units_scale, a product of the "
    "symbols " + "; ".join(f"{k} = {t}" for k, t in SCALE_SYMBOLS.items()) + "; "
    '"1" is a pure number (ratios, exponents, counts, flags); "spacing / v_c" is a time'
)
PURE = "1"
SPEED = "v_c"
LENGTH = "spacing"
TIME = "spacing / v_c"


def _var(
    long_name: str,
    description: str,
    *,
    kind: str = "float",
    units: str = "1",
    scale: str | None = None,
    cartesian_axis: str | None = None,
    flag_meanings: str | None = None,
) -> dict:
    """One metadata entry. ``scale`` (the ``units_scale`` attribute, ``SCALE_SYMBOLS``) is
    required of numbers; masks and counts are pure numbers, labels have none."""
    if scale is None:
        if kind == "float":
            raise ValueError(f"metadata entry {long_name!r}: a number needs its scale")
        scale = "" if kind == "label" else PURE
    return {
        "long_name": long_name,
        "units": units,
        "description": description,
        "kind": kind,
        "scale": scale,
        **({"cartesian_axis": cartesian_axis} if cartesian_axis else {}),
        **({"flag_meanings": flag_meanings} if flag_meanings else {}),
    }


def _flagged(entry: dict, meanings: str) -> dict:
    """``entry`` with its own flag meanings (flag values 0, 1, ... in their order)."""
    return {**entry, "flag_meanings": meanings}


_COORDS = {
    "v": _var(
        "crack speed", "steady crack-tip speed v/v_c, in units of v_c = sqrt(k/M)", scale=SPEED
    ),
    "eta": _var(
        "moving coordinate",
        "eta = x - v t in lattice spacings; crack tip at eta = 0, intact chain for eta >= 0",
        scale=LENGTH,
        cartesian_axis="X",
    ),
    "load": _var(
        "load case",
        "how the chain is loaded (names from atlas.LOAD_CASES): far_field_tension = tension in "
        "the detached far field; remote_point_force = point force far behind the tip; "
        "incident_wave = step wave of strain a arriving from far behind (the value is a/u0); "
        "paper_eq5 = the paper's eq:fove0 convention Phi = sqrt(2 (G/G0)(1+v)/(1-v))",
        kind="label",
        units="",
    ),
    "eta_ahead": _var(
        "moving coordinate ahead of the tip (criteria samples)",
        "eta = x - v t >= 0 in lattice spacings, uniform samples 0..ahead_extent on which w and "
        "W are stored for the criteria stages",
        scale=LENGTH,
        cartesian_axis="X",
    ),
}
#: the dimension of the load components of a lattice with several forces (Lattice.load_components,
#: e.g. one force per chain): the profiles' force_ratio and the criteria's force carry it last
LOAD_COMPONENT = "load_component"
_COORDS[LOAD_COMPONENT] = _var(
    "load component",
    "which of the lattice's forces (Lattice.load_components, e.g. one per chain); the force "
    "relations of every load case give one value per component",
    kind="label",
    units="",
)
#: the auxiliary coordinate every cube on a lattice carries along v (atlas.cubes.io.make_cube)
V_OVER_C = "v_over_c"
_COORDS[V_OVER_C] = _var(
    "crack speed over the lattice's reference speed",
    "v/c: the crack speed in units of the lattice's reference long-wave speed c (the first of "
    "its characteristic speeds, global attribute lattice_c; c = 1 for Slepyan's chain); an "
    "auxiliary coordinate along v, which is v/v_c",
    scale=PURE,
)
V_OVER_C_ENTRY = _COORDS[V_OVER_C]


def _interval_vars(crit: str, label: str, over: str) -> dict:
    return {
        f"{crit}_interval_lo": _var(
            f"lower end of {label} admissible speed interval",
            f"first grid speed v/v_c of each maximal run of {label}-admissible speeds{over}; "
            "NaN past the count",
            scale=SPEED,
        ),
        f"{crit}_interval_hi": _var(
            f"upper end of {label} admissible speed interval",
            f"last grid speed v/v_c of each maximal run of {label}-admissible speeds{over}; "
            "NaN past the count",
            scale=SPEED,
        ),
        f"{crit}_interval_count": _var(
            f"number of {label} admissible speed intervals",
            f"how many entries of {crit}_interval_lo/hi are used{over}",
            kind=_COUNT,
        ),
    }


_STAGE_VARS = {
    "profiles": {
        "w": _var(
            "normalised displacement profile",
            "steady-state displacement u(eta)/u0, u0 = u(0), solving eq:orig by Wiener-Hopf",
            scale="u0",
        ),
        "energy_ratio": _var(
            "energy release ratio G/G0",
            "G/G0, G0 = k u0^2/2 the bond energy released at the tip; closed form",
            scale="G0",
        ),
        "force_ratio": _var(
            "load per unit tip opening",
            "F/(k u0) for each load case (incident_wave: strain amplitude a/u0)",
            scale="k u0",
        ),
        "tip_slope": _var(
            "crack-tip slope", "u'(0)/u0 (u is C^1 at the tip)", scale="u0 / spacing"
        ),
        "peak_ahead": _var(
            "peak displacement ahead of the tip",
            "sup of w = u/u0 over eta > 0, far-field radiated waves included",
            scale="u0",
        ),
        "steady_state_exists": _var(
            "steady state exists",
            "1 where the lattice has a steady state at this speed, 0 in a band of its speed axis "
            "where none exists (Lattice.speed_bands: the kernel's index is not zero); there the "
            "profile quantities are NaN and every criterion's admissible is 0",
            kind=_MASK,
        ),
        "brittle_admissible": _var(
            "ideally brittle admissibility",
            "1 where w < 1 for all eta > 0 (no bond ahead of the tip reaches u_s = u0 first)",
            kind=_MASK,
        ),
        "far_field_slope": _var(
            "far-field slope behind the tip",
            "B/u0: behind the tip u ~ C - B eta (plus waves)",
            scale="u0 / spacing",
        ),
        "w_error_estimate": _var(
            "estimated error bound of w",
            "bound on max over eta of |error in w| per speed (atlas.steady.w_error): "
            f"{W_ERROR_DEFINITION}; checked against the solve at twice the resolution",
            scale="u0",
        ),
        "w_ahead": _var(
            "normalised displacement ahead of the tip",
            "w = u/u0 on eta_ahead (input of the criteria stages)",
            scale="u0",
        ),
        "w_integral_ahead": _var(
            "integrated displacement ahead of the tip",
            "W(eta) = int_0^eta w d eta' on eta_ahead, in lattice spacings (closed form plus "
            "spectral remainder; input of the criteria stages)",
            scale="u0 spacing",
        ),
        "wave_number_ahead": _var(
            "wavenumber of undamped waves ahead",
            "wavenumbers (1/spacing) of the non-decaying waves radiated ahead of the tip "
            "(v < ~0.23); padded with 0 where wave_amplitude_ahead = 0",
            scale="1 / spacing",
        ),
        "wave_amplitude_ahead": _var(
            "amplitude of undamped waves ahead",
            "amplitudes (units of u0) of the waves ahead that fill the far field beyond "
            "eta_ahead; 0 = padding (no wave)",
            scale="u0",
        ),
        "wave_number_behind": _var(
            "wavenumber of undamped waves behind",
            "wavenumbers (1/spacing) of the non-decaying waves radiated behind the tip into the "
            "broken chain; padded with 0 where wave_amplitude_behind = 0",
            scale="1 / spacing",
        ),
        "wave_amplitude_behind": _var(
            "amplitude of undamped waves behind",
            "amplitudes (units of u0) of the waves behind the tip; 0 = padding (no wave)",
            scale="u0",
        ),
        "remainder_bound": _var(
            "far-field remainder bound",
            "bound on |w - waves ahead| beyond the last eta_ahead sample",
            scale="u0",
        ),
        "link_strength_needed": _var(
            "horizontal link strength needed rho* = u_h/u_s (ideally brittle)",
            "smallest rho = u_h/u_s at which the steady state is link-admissible: no horizontal "
            "link (mass i to i+1, ideally brittle with strength u_h, failing in "
            "+-(u_{i+1} - u_i)) reaches u_h anywhere, far field behind (tension B) and radiated "
            "waves included; rho* = sup_eta |w(eta+1) - w(eta)| (atlas.links.strength)",
            scale="u_s",
        ),
    },
}

#: the criterion cubes' horizontal-link variable (criteria with a link functional)
LINK_VARIABLE = "link_strength_needed"

# name -> dims; coords first. The interval dimensions have data-dependent lengths.
_SCHEMA = {
    "profiles": {
        "coords": {"v": ("v",), "eta": ("eta",), "load": ("load",), "eta_ahead": ("eta_ahead",)},
        "variables": {
            "w": ("v", "eta"),
            "energy_ratio": ("v",),
            "force_ratio": ("v", "load"),
            "tip_slope": ("v",),
            "peak_ahead": ("v",),
            "steady_state_exists": ("v",),
            "brittle_admissible": ("v",),
            "far_field_slope": ("v",),
            "w_error_estimate": ("v",),
            "w_ahead": ("v", "eta_ahead"),
            "w_integral_ahead": ("v", "eta_ahead"),
            "wave_number_ahead": ("v", "wave"),
            "wave_amplitude_ahead": ("v", "wave"),
            "wave_number_behind": ("v", "wave_behind"),
            "wave_amplitude_behind": ("v", "wave_behind"),
            "remainder_bound": ("v",),
            "link_strength_needed": ("v",),
        },
    },
}


# --- tables generated from the criteria declarations ----------------------------------------


class StageTables(NamedTuple):
    """The schema of one cube: coordinate and variable dims, and each name's metadata entry."""

    coords: Mapping[str, tuple[str, ...]]
    variables: Mapping[str, tuple[str, ...]]
    entries: Mapping[str, dict]


def _adjective(crit) -> str:
    """'incubation-time', 'Tuler-Butcher': the criterion as an adjective in CF text."""
    name = crit.admissible_long_name or f"{crit.long_name} admissibility"
    return name.removesuffix(" admissibility")


def _parameter_entry(par) -> dict:
    return _var(par.long_name, par.description, units=par.units, scale=par.scale)


def criterion_tables(crit) -> StageTables:
    """The cube of one criterion: v, its parameters (declaration order), load; the ratio,
    opening, force, admissible and the declared extras (eq labels from the declaration)."""
    params = crit.parameter_names
    grid = ("v", *params)
    ratio = crit.ratio_name
    never = (
        f"; +inf where {ratio} <= 0 (the criterion is never met)"
        if (crit.ratio_may_be_nonpositive)
        else ""
    )
    opening_eq = f", {crit.opening_equation}" if crit.opening_equation else ""
    force_eq = f", {crit.force_equation}" if crit.force_equation else ""
    entries = {
        "v": _COORDS["v"],
        **{p.name: _parameter_entry(p) for p in crit.parameters},
        "load": _COORDS["load"],
        ratio: _var(crit.ratio_long_name, crit.ratio_description, scale=PURE),
        "opening": _var(
            f"crack-tip opening u0/u_s ({crit.long_name})",
            f"u0/u_s = 1/{ratio}{opening_eq}{never}",
            scale="u_s",
        ),
        "force": _var(
            f"load per unit static strength ({crit.long_name})",
            f"F/(k u_s) = force_ratio/{ratio} for each load case{force_eq}"
            + (f"; +inf where {ratio} <= 0" if crit.ratio_may_be_nonpositive else ""),
            scale="k u_s",
        ),
        "admissible": _var(
            crit.admissible_long_name or f"{crit.long_name} admissibility",
            crit.admissible_description,
            kind=_MASK,
        ),
    }
    variables = {ratio: grid, "opening": grid, "force": (*grid, "load"), "admissible": grid}
    if has_link_functional(crit):
        entries[LINK_VARIABLE] = _var(
            f"horizontal link strength needed rho* = u_h/u_s ({crit.long_name})",
            "smallest rho = u_h/u_s at which the steady state is link-admissible: no horizontal "
            "link (mass i to i+1, the same criterion and parameters as the bonds with static "
            "strength u_h, failing in +-(u_{i+1} - u_i)) meets its criterion anywhere, far "
            f"field behind (tension B) and radiated waves included; rho* = x*/{ratio} with x* "
            f"the criterion's link demand (Criterion.link_demand, atlas.links.strength); +inf "
            "where "
            f"{ratio} <= 0, NaN where {ratio} is NaN (no steady state)",
            scale="u_s",
        )
        variables[LINK_VARIABLE] = grid
    for name, extra in crit.extra_variables.items():
        entries[name] = _var(
            extra.long_name,
            extra.description,
            kind=extra.kind,
            units=extra.units,
            scale=_extra_scale(extra),
        )
        variables[name] = tuple(extra.dims)
    coords = {n: (n,) for n in ("v", *params, "load")}
    return StageTables(coords, variables, entries)


def _extra_scale(extra) -> str:
    """A declared extra's scale: masks and counts are pure numbers whatever is declared."""
    return PURE if extra.kind in (_MASK, _COUNT) else extra.scale


def has_link_functional(crit) -> bool:
    """Whether the criterion's cube carries ``link_strength_needed``: it defines its
    horizontal-link functional (overrides ``Criterion.link_demand``)."""
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.criteria.base import Criterion

    return type(crit).link_demand is not Criterion.link_demand


def star_parameter(crit) -> str | None:
    """The parameter of a one-parameter criterion whose threshold ``<p>_star(v)`` the
    admissibility cube carries (None for criteria with several parameters)."""
    return crit.parameters[0].name if len(crit.parameters) == 1 else None


def admissibility_extras(criteria: Sequence) -> dict[str, tuple[Any, str, str | None]]:
    """The (v)-only thresholds of the admissibility cube: name -> (criterion, source, extra).

    Every extra with dims ("v",) is copied from its criterion cube (``source = "extra"``); a
    one-parameter criterion whose ``<p>_star`` no criterion declares gets the grid-snapped
    threshold, the smallest grid value of p admitting v (``source = "grid"``). A name declared
    by two criteria is prefixed with the second criterion's name.
    """
    out: dict[str, tuple[Any, str, str | None]] = {}
    for crit in criteria:
        for name, extra in crit.extra_variables.items():
            if tuple(extra.dims) == ("v",):
                key = name if name not in out else f"{crit.name}_{name}"
                out[key] = (crit, "extra", name)
    for crit in criteria:
        par = star_parameter(crit)
        if par is not None and f"{par}_star" not in out:
            out[f"{par}_star"] = (crit, "grid", None)
    return out


def _interval_tables(label: str, prefix: str, over_dims: tuple[str, ...]):
    over = f" at each {', '.join(over_dims)}" if over_dims else ""
    entries = _interval_vars(prefix, label, over)
    entries[f"{prefix}_interval"] = _var(
        f"{label} interval index", "index of an admissible interval", kind=_COUNT
    )
    variables = {
        f"{prefix}_interval_lo": (*over_dims, f"{prefix}_interval"),
        f"{prefix}_interval_hi": (*over_dims, f"{prefix}_interval"),
        f"{prefix}_interval_count": over_dims,
    }
    return entries, variables


def admissibility_dims(criteria: Sequence) -> dict[tuple[str, str], str]:
    """The coordinate of each (criterion, parameter) in the admissibility cube.

    Criteria that share a parameter name share its grid and coordinate (tau of IT and of the
    structural-temporal criterion). A parameter whose name equals another coordinate's when
    case is ignored (the structural length d next to Tuler-Butcher's D) is stored there as
    ``<criterion>_<parameter>``: CF 2.3 asks that no two variable names differ only in case.
    The criterion cubes themselves keep the declared names.
    """
    out: dict[tuple[str, str], str] = {}
    taken = {"v": "v"}  # lower-case name -> coordinate
    for crit in criteria:
        for par in crit.parameters:
            name = par.name
            if taken.get(name.lower(), name) != name:
                name = f"{crit.name}_{par.name}"
            taken.setdefault(name.lower(), name)
            out[(crit.name, par.name)] = name
    return out


def admissibility_view(cube, crit):
    """The admissibility cube with ``crit``'s parameter coordinates under their declared
    names (undoes ``admissibility_dims``' renaming), for readers such as the figures."""
    stored = _stored_or_default(cube)
    if crit.name not in [c.name for c in stored]:
        stored = (*stored, crit)
    names = admissibility_dims(stored)  # in the cube's own order: it decides who is renamed
    rename = {
        names[(crit.name, p)]: p
        for p in crit.parameter_names
        if names[(crit.name, p)] != p and names[(crit.name, p)] in cube.dims
    }
    return cube.rename(rename) if rename else cube


def stored_criteria(ds) -> tuple | None:
    """The criteria named in a cube's stored configuration (None if it names none: a cube
    from before the registry, made with the built-in criteria)."""
    try:
        specs = json.loads(ds.attrs.get("atlas_config", "{}")).get("criteria")
    except (TypeError, ValueError, AttributeError):
        return None
    return criteria_from_specs(specs)


def criteria_from_specs(specs) -> tuple | None:
    """The criterion objects of a configuration's ``criteria`` list (names, module:attribute
    or file paths; ``atlas.criteria.registry.get_criterion``), or None if it is not a list."""
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.criteria.registry import get_criterion

    if not isinstance(specs, list):
        return None
    return tuple(get_criterion(s) for s in specs)


def _stored_or_default(cube) -> tuple:
    stored = stored_criteria(cube)
    return tuple(stage_criteria_default() if stored is None else stored)


def admissibility_tables(criteria: Sequence) -> StageTables:
    """The summary cube: the brittle mask and, for every criterion, its mask, v_min per
    parameter point, padded interval lists, and the (v)-only thresholds."""
    entries = {"v": _COORDS["v"]}
    coords = {"v": ("v",)}
    dims_of = admissibility_dims(criteria)
    for crit in criteria:
        for par in crit.parameters:
            name = dims_of[(crit.name, par.name)]
            if name not in coords:
                coords[name] = (name,)
                entries[name] = _parameter_entry(par)
    entries["brittle"] = _var(
        "ideally brittle admissibility", "1 where w < 1 for all eta > 0", kind=_MASK
    )
    variables = {"brittle": ("v",)}
    more, dims = _interval_tables("brittle", "brittle", ())
    entries |= more
    variables |= dims
    for crit in criteria:
        params = tuple(dims_of[(crit.name, p)] for p in crit.parameter_names)
        label = _adjective(crit)
        entries[crit.name] = _var(
            crit.admissible_long_name or f"{crit.long_name} admissibility",
            f"admissible(v, {', '.join(params)}) of {crit.name}.nc",
            kind=_MASK,
        )
        variables[crit.name] = ("v", *params)
        entries[f"v_min_{crit.name}"] = _var(
            f"slowest {crit.name.replace('_', ' ')}-admissible speed",
            f"smallest grid speed v/v_c at which the {label} criterion admits steady "
            f"propagation, per {', '.join(params) or 'cube'}; +inf if none",
            scale=SPEED,
        )
        variables[f"v_min_{crit.name}"] = params
        more, dims = _interval_tables(label, crit.name, params)
        entries |= more
        variables |= dims
    for name, (crit, source, extra) in admissibility_extras(criteria).items():
        if source == "extra":
            e = crit.extra_variables[extra]
            entries[name] = _var(
                e.long_name,
                f"{e.description} (from {crit.name}.nc)",
                kind=e.kind,
                units=e.units,
                scale=_extra_scale(e),
            )
        else:
            par = crit.parameters[0]
            entries[name] = _var(
                f"critical {par.long_name}",
                f"smallest grid {par.name} at which speed v is "
                f"{crit.name.replace('_', ' ')}-admissible; +inf if none on the grid "
                f"({par.description})",
                scale=par.scale,
            )
        variables[name] = ("v",)
    return StageTables(coords, variables, entries)


def stage_names(criteria: Sequence) -> tuple[str, ...]:
    """The stages of a run, in order: profiles, each criterion cube, admissibility."""
    return ("profiles", *(c.name for c in criteria if c.has_cube), ADMISSIBILITY)


def stage_criteria_default() -> tuple:
    """The default configuration's criteria objects (the built-ins that have cubes)."""
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.criteria.registry import default_criteria, get_criterion

    return tuple(get_criterion(n) for n in default_criteria())


def stage_tables(stage: str, criteria: Sequence | None = None, lattice=None) -> StageTables:
    """Schema and metadata of the cube of ``stage`` (``lattice``: the cube's lattice, whose
    load components, if several, add a dimension; see ``with_load_components``).

    ``criteria`` are the configured criteria (``AtlasConfig.cube_criteria``; default: the
    built-in ones with cubes): they define the admissibility cube, and a criterion stage is
    looked up among them first, then among the registered criteria.
    """
    tables = with_load_components(_stage_tables(stage, criteria), lattice)
    if V_OVER_C in tables.entries:
        return tables
    # every cube on a lattice carries v_over_c along v (atlas.cubes.io.make_cube)
    return StageTables(
        tables.coords, tables.variables, {**tables.entries, V_OVER_C: V_OVER_C_ENTRY}
    )


def with_load_components(tables: StageTables, lattice) -> StageTables:
    """``tables`` for a lattice with several forces (``lattice.load_components``): every
    variable over ``load`` gets the dimension ``load_component`` after it."""
    comps = getattr(lattice, "load_components", ())
    if not comps:
        return tables
    variables = {
        name: (*dims, LOAD_COMPONENT) if dims and dims[-1] == "load" else dims
        for name, dims in tables.variables.items()
    }
    if variables == dict(tables.variables):
        return tables
    coords = {**tables.coords, LOAD_COMPONENT: (LOAD_COMPONENT,)}
    entries = {**tables.entries, LOAD_COMPONENT: _COORDS[LOAD_COMPONENT]}
    return StageTables(coords, variables, entries)


def _stage_tables(stage: str, criteria: Sequence | None) -> StageTables:
    if stage in _SCHEMA:
        sch = _SCHEMA[stage]
        return StageTables(sch["coords"], sch["variables"], VARIABLES[stage])
    criteria = stage_criteria_default() if criteria is None else tuple(criteria)
    if stage == ADMISSIBILITY:
        return admissibility_tables(criteria)
    for crit in criteria:
        if crit.name == stage:
            return criterion_tables(crit)
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.criteria.registry import _REGISTRY, registered

    if stage in registered() and _REGISTRY[stage].has_cube:
        return criterion_tables(_REGISTRY[stage])
    raise ValueError(
        f"stage must be one of {list(stage_names(criteria))} or the name of a registered "
        f"criterion with a cube, got {stage!r}"
    )


def schema(stage: str, criteria: Sequence | None = None) -> dict:
    """``{"coords": name -> dims, "variables": name -> dims}`` of the cube of ``stage``."""
    t = stage_tables(stage, criteria)
    return {"coords": dict(t.coords), "variables": dict(t.variables)}


def _entry(stage: str, name: str, criteria) -> dict:
    entries = stage_tables(stage, criteria).entries
    try:
        return entries[name]
    except KeyError:
        raise ValueError(
            f"variable {name!r} is not in the metadata table of stage {stage!r}"
        ) from None


def attributes(stage: str, name: str, criteria: Sequence | None = None) -> dict:
    """CF attributes of variable ``name`` in the cube of ``stage`` (a fresh dict).

    Masks get ``flag_values``/``flag_meanings``; labels (strings) get no ``units``.
    """
    return entry_attributes(_entry(stage, name, criteria))


def entry_attributes(entry: Mapping[str, str]) -> dict:
    """CF attributes of one metadata entry (see ``attributes``); an entry with its own
    ``flag_meanings`` (``_flagged``) gets those instead of the masks' admissibility flags."""
    attrs = {"long_name": entry["long_name"], "description": entry["description"]}
    if entry["kind"] != "label":
        attrs["units"] = entry["units"]
        attrs["units_scale"] = entry["scale"]
    if "cartesian_axis" in entry:
        attrs["cartesian_axis"] = entry["cartesian_axis"]
    if "flag_meanings" in entry and entry["kind"] != _MASK:
        meanings = str(entry["flag_meanings"])
        attrs["flag_values"] = np.arange(len(meanings.split()), dtype=np.int8)
        attrs["flag_meanings"] = meanings
    elif entry["kind"] == _MASK:
        attrs["flag_values"] = FLAG_VALUES.copy()
        attrs["flag_meanings"] = entry.get("flag_meanings", FLAG_MEANINGS)
    return attrs


def is_mask(stage: str, name: str, criteria: Sequence | None = None) -> bool:
    return _entry(stage, name, criteria)["kind"] == _MASK


def kind(stage: str, name: str, criteria: Sequence | None = None) -> str:
    """ "float", "mask" (int8 0/1), "count" (integer) or "label" (string)."""
    return _entry(stage, name, criteria)["kind"]


# =============================================================================================
# Time-domain stages (atlas.simulation): "simulation" (make verify -> simulation.nc) and
# "regimes" (make regimes -> regimes.nc). A self-contained block: it extends SCHEMA and
# VARIABLES without touching the steady-state tables above, and is not part of STAGES (the
# ``atlas stage`` pipeline), because these datasets come from their own entry points.
# =============================================================================================
TIME_DOMAIN_STAGES = ("simulation", "regimes", "run", "stability")
REGIME_FLAG_VALUES = np.array([0, 1, 2, 3, 4], dtype=np.int8)
REGIME_FLAG_MEANINGS = "arrest steady periodic irregular unsettled"

_RUN_LABELS = {
    "criterion": _var(
        "fracture criterion",
        "name of the criterion whose kernel ran (atlas.simulation.kernels): brittle "
        "(eq:idbrit0), incubation (eq:itor0, ring buffer), incubation_pseudo (threshold "
        "u_s/Psi(v~, tau), eq:uous), tuler_butcher (eq:TBcrit0), generalised_tuler_butcher "
        "(damage rate (u/u_s - 1)_+^p), structural_temporal (mean over tau of the mean over d)",
        kind="label",
    ),
    "load": _var(
        "load case",
        "remote_point_force, far_field_tension or incident_wave (strain amplitude a/u_s)",
        kind="label",
    ),
    "start": _var(
        "initial state",
        "rest (chain at rest, undeformed) or steady (Wiener-Hopf steady state at the start "
        "speed, scaled so that F = Phi_load(v) u0)",
        kind="label",
    ),
    "parameters": _var(
        "criterion parameters", "the criterion's parameters as name=value text", kind="label"
    ),
}
_RUN_PARAMS = {
    name: _var(long_name, f"{text}; NaN where the criterion has no such parameter", scale=scale)
    for name, long_name, text, scale in (
        ("tau", "incubation time", "tau in units of spacing/v_c", TIME),
        (
            "D",
            "damage threshold",
            "D of the (generalised) Tuler-Butcher criterion, spacing/v_c",
            TIME,
        ),
        ("p", "damage exponent", "exponent p of the damage rate (u/u_s - 1)_+^p", PURE),
        (
            "d",
            "structural length",
            "d of the structural-temporal criterion, lattice spacings",
            LENGTH,
        ),
    )
}
_RUN_COMMON = {
    "force": _var(
        "applied force",
        "F/(k u_s); incident_wave: the strain amplitude a/u_s of the step wave (force k a)",
        scale="k u_s",
    ),
    "speed": _var(
        "measured crack speed",
        "mean crack speed over the last part of the run, units of v_c",
        scale=SPEED,
    ),
    "speed_spread": _var(
        "spread of the crack speed",
        "speed times the relative standard deviation of the failure intervals over the same "
        "part of the run, units of v_c",
        scale=SPEED,
    ),
    "n_failures": _var("number of failures", "bond failures during the run", kind=_COUNT),
    "wall_time": _var(
        "simulation wall time",
        "wall-clock time of the run in seconds (machine dependent; excluded from the "
        "serial-parallel identity)",
        units="s",
        scale=PURE,
    ),
    "mass_steps_per_s": _var(
        "simulation throughput",
        "masses times Verlet steps per second of wall time (machine dependent)",
        units="s-1",
        scale=PURE,
    ),
}
_SIM_STAGE_VARS = {
    "simulation": {
        "run": _var("simulation run index", "index of the run", kind=_COUNT),
        "curve": _var("atlas curve index", "index of the tabulated atlas curve", kind=_COUNT),
        "curve_v": _var("crack speed of the atlas curve", "v/v_c", scale=SPEED),
        "root": _var(
            "steady-state root index", "index of a steady speed at the force", kind=_COUNT
        ),
        **_RUN_LABELS,
        **_RUN_PARAMS,
        **_RUN_COMMON,
        "parameter": _var(
            "first criterion parameter",
            "tau (incubation*, structural_temporal) or D (tuler_butcher*), in units of "
            "spacing/v_c; NaN for brittle",
            scale=TIME,
        ),
        "regime": _var(
            "propagation regime",
            "steady, clustered (periodic or irregular intervals), arrested, or ahead (a bond "
            "ahead of the tip failed first) over the last half of the failures",
            kind="label",
        ),
        "predicted_speed": _var(
            "atlas steady speed",
            "the admissible steady speed at the applied force nearest to the measured speed "
            "(the start speed for runs from the steady state); NaN if none; units of v_c",
            scale=SPEED,
        ),
        "steady_speed": _var(
            "steady speeds at the applied force",
            "every speed where the atlas force relation of the same criterion and load equals "
            "the force, highest first; NaN past the count; units of v_c",
            scale=SPEED,
        ),
        "steady_admissible": _var(
            "admissibility of each steady speed",
            "1 where that steady state is admissible (no bond ahead meets the criterion "
            "first); 0 otherwise and past the count",
            kind=_MASK,
        ),
        "force_atlas_at_speed": _var(
            "atlas force at the measured speed",
            "Phi_load(v) u_s/u0(v) at the measured v",
            scale="k u_s",
        ),
        "force_paper_eq5": _var(
            "paper eq:fove0 force at the measured speed",
            "sqrt(2 (G/G0)(1+v)/(1-v)) u_s/u0 at the measured v, read as a point force "
            "(halved for incident_wave), F/(k u_s); NaN for far_field_tension",
            scale="k u_s",
        ),
        "opening": _var(
            "mean opening at failure", "u at failure over the fitted window, u/u_s", scale="u_s"
        ),
        "max_u_beyond_window": _var(
            "max |u| beyond the criterion window",
            "largest |u|/u_s ahead of the criterion window during the run",
            scale="u_s",
        ),
        "simulated_time": _var(
            "simulated time", "time at which the run ended, units of spacing/v_c", scale=TIME
        ),
        "stop_reason": _var(
            "why the run ended",
            "t_end, right_end (the tip reached the stopping margin), max_failures, settled or "
            "arrested (the early-stopping rule, atlas.simulation.stopping)",
            kind="label",
        ),
        "curve_criterion": _var(
            "criterion of the atlas curve",
            "criterion name (the IT schemes share the incubation curve)",
            kind="label",
        ),
        "curve_load": _var("load case of the atlas curve", "load case name", kind="label"),
        "curve_parameters": _var("parameters of the atlas curve", "name=value text", kind="label"),
        "curve_parameter": _var(
            "first parameter of the atlas curve",
            "tau or D in units of spacing/v_c; NaN for brittle",
            scale=TIME,
        ),
        "curve_force": _var(
            "atlas force at steady speed",
            "Phi_load(v) u_s/u0(v) (eq:fove, eq:itforce, eq:TBforce), F/(k u_s); incident_wave: "
            "strain amplitude a/u_s; NaN where the steady state has no finite force",
            scale="k u_s",
        ),
        "curve_admissible": _var(
            "atlas admissibility of the steady state",
            "1 where the steady state is admissible",
            kind=_MASK,
        ),
    },
    "regimes": {
        "run": _var("regime run index", "index of the run", kind=_COUNT),
        "root": _var(
            "steady-state root index", "index of a steady speed at the force", kind=_COUNT
        ),
        "curve": _var("atlas curve index", "index of the tabulated atlas curve", kind=_COUNT),
        "curve_v": _var("crack speed of the atlas curve", "v/v_c", scale=SPEED),
        **_RUN_LABELS,
        **_RUN_PARAMS,
        **_RUN_COMMON,
        "regime": _flagged(
            _var(
                "propagation regime",
                "0 arrest (the crack stops), 1 steady (failure intervals constant to 2 %, the "
                "speed settled, speed_error_estimate <= 2e-3, and within 2e-3 of an atlas steady "
                "speed at the force, |atlas_speed_offset| <= 2e-3), 2 periodic (intervals repeat "
                "with the period in failures given by `period`: 2 = alternation, > 2 = clusters), "
                "3 irregular, 4 unsettled (intervals constant to 2 % but the speed not settled, or "
                "not within 2e-3 of an atlas steady speed at the force, or no atlas speed to "
                "compare with); over the last half of the failures",
                kind=_COUNT,
            ),
            REGIME_FLAG_MEANINGS,
        ),
        "period": _var(
            "regime period", "period in failures of a periodic regime; 0 otherwise", kind=_COUNT
        ),
        "speed_min": _var(
            "lowest period-averaged speed",
            "minimum over the window of the speed averaged over one period "
            "(one failure for non-periodic runs), units of v_c",
            scale=SPEED,
        ),
        "speed_max": _var(
            "highest period-averaged speed", "as speed_min, the maximum", scale=SPEED
        ),
        "steady_speed": _var(
            "steady speeds at the applied force",
            "every speed where the atlas force relation equals the force, highest first; NaN "
            "past the count; units of v_c",
            scale=SPEED,
        ),
        "steady_admissible": _var(
            "admissibility of each steady speed",
            "1 where that steady state is admissible",
            kind=_MASK,
        ),
        "n_admissible": _var(
            "number of admissible steady speeds at the force",
            "how many entries of steady_speed are admissible",
            kind=_COUNT,
        ),
        "reached_admissible": _var(
            "reached an admissible steady state",
            "1 where the run is steady and its speed is within 0.5 % of an admissible steady "
            "speed at that force",
            kind=_MASK,
        ),
        "nearest_steady_speed": _var(
            "nearest admissible steady speed",
            "the admissible steady speed closest to the measured speed; NaN if none",
            scale=SPEED,
        ),
        "speed_error_estimate": _var(
            "speed error estimate of the run",
            "max(|s4 - s3|, d/2): s3, s4 the mean speeds of the 3rd and 4th quarters of the "
            "failures, d the largest deviation of a 20-failure mean speed from their mean "
            "(atlas.simulation.observables.speed_accuracy); NaN with < 16 failures; units of v_c",
            scale=SPEED,
        ),
        "atlas_speed_offset": _var(
            "offset from the nearest atlas steady speed",
            "measured speed minus the nearest steady speed of the atlas at the force "
            "(admissible or not; on the exact curve near the measured speed where the "
            "tabulated one has no root within 0.5 %); NaN when the force has none or the run "
            "arrested; units of v_c",
            scale=SPEED,
        ),
        "target_speed": _var(
            "atlas speed the force was chosen for",
            "admissible atlas speed whose force F(v) is the applied force (the force grid is "
            "spaced in speed); NaN for the forces below the smallest admissible force",
            scale=SPEED,
        ),
        "start_speed": _var(
            "speed of the initial steady state",
            "speed of the Wiener-Hopf state a steady start begins in; NaN for runs from rest",
            scale=SPEED,
        ),
        "stop_reason": _flagged(
            _var(
                "why the run ended",
                "0 t_end reached, 1 crack reached the end of the chain or max_failures, "
                "2 stopped early: arrested, 3 stopped early: settled (atlas.simulation.stopping)",
                kind=_COUNT,
            ),
            "t_end chain_end arrested settled",
        ),
        "simulated_time": _var(
            "simulated time", "time at which the run ended, units of spacing/v_c", scale=TIME
        ),
        "mass_steps": _var(
            "mass-steps of the run",
            "chain masses times Verlet steps of the run (the campaign's work measure)",
            kind=_COUNT,
        ),
        "curve_criterion": _var("criterion of the atlas curve", "criterion name", kind="label"),
        "curve_load": _var("load case of the atlas curve", "load case name", kind="label"),
        "curve_parameters": _var("parameters of the atlas curve", "name=value text", kind="label"),
        "curve_force": _var(
            "atlas force at steady speed", "Phi_load(v) u_s/u0(v), F/(k u_s)", scale="k u_s"
        ),
        "curve_admissible": _var(
            "atlas admissibility of the steady state",
            "1 where the steady state is admissible",
            kind=_MASK,
        ),
    },
}
# "run": one simulation (``atlas simulate --output``): its failure history along ``failure``,
# the lattice's final state along ``row`` (the rows of masses of its time-domain model: one for
# a chain) and ``site``, the observables as scalars
_SIM_STAGE_VARS["run"] = {
    "failure": _var("failure index", "index of a bond failure, in order of time", kind=_COUNT),
    "row": _var(
        "row of masses",
        "index of a row of masses of the lattice's time-domain model (0 for a chain; the "
        "strip's rows from the bonded one)",
        kind=_COUNT,
    ),
    "site": _var(
        "mass index",
        "position of a mass along the chain in lattice spacings (mass i at x = i); the "
        "crack runs towards increasing site",
        scale=LENGTH,
        cartesian_axis="X",
    ),
    **_RUN_LABELS,
    # the parameters; d as structural_temporal_d next to D (CF 2.3: no two names that differ
    # only in case; the admissibility cube's name for it)
    **{n: e for n, e in _RUN_PARAMS.items() if n != "d"},
    "structural_temporal_d": _RUN_PARAMS["d"],
    **_RUN_COMMON,
    "lattice": _var(
        "lattice", "the simulated lattice, e.g. chain(gamma=0.1, beta=1)", kind="label"
    ),
    "start_speed": _var(
        "speed of the initial steady state",
        "speed of the Wiener-Hopf state the run starts in; NaN for a start from rest; units of v_c",
        scale=SPEED,
    ),
    "fail_site": _var(
        "site of each failure",
        "index of the bond (mass) that failed, in order of failure time",
        kind=_COUNT,
    ),
    "fail_time": _var("time of each failure", "failure time, units of spacing/v_c", scale=TIME),
    "fail_opening": _var(
        "opening at each failure", "displacement of the failing mass at failure, u/u_s", scale="u_s"
    ),
    "fail_ahead": _var(
        "failure ahead of the crack tip",
        "1 where a bond behind the failing one was still intact (the crack jumped ahead)",
        kind=_MASK,
        flag_meanings="at_the_tip ahead_of_the_tip",
    ),
    "displacement": _var(
        "displacement at the end of the run",
        "u_(r,i)/u_s of every mass (row r, site i) at t_end",
        scale="u_s",
    ),
    "velocity": _var(
        "velocity at the end of the run",
        "du_(r,i)/dt of every mass (row r, site i) at t_end, units of u_s v_c/spacing",
        scale="u_s v_c / spacing",
    ),
    "intact": _var(
        "bond intact at the end of the run",
        "1 where the bond of mass i holds",
        kind=_MASK,
        flag_meanings="broken intact",
    ),
    "regime": _var(
        "propagation regime",
        "steady, clustered (periodic or irregular intervals), arrested, or ahead (a bond ahead "
        "of the tip failed first) over the last half of the failures "
        "(atlas.simulation.observables.crack_observables)",
        kind="label",
    ),
    "opening": _var(
        "mean opening at failure", "u at failure over the fitted window, u/u_s", scale="u_s"
    ),
    "simulated_time": _var(
        "simulated time", "time at which the run ended, units of spacing/v_c", scale=TIME
    ),
    "stop_reason": _var(
        "why the run ended",
        "t_end, right_end (the tip reached the stopping margin), max_failures, settled or "
        "arrested (atlas.simulation.stopping)",
        kind="label",
    ),
    "force_atlas_at_speed": _var(
        "atlas force at the measured speed",
        "Phi_load(v) u_s/u0(v) of the same criterion and load at the measured v, F/(k u_s); "
        "NaN where the atlas has no steady state there",
        scale="k u_s",
    ),
}


STABILITY_FLAG_MEANINGS = "stable marginal unstable"
LAW_FLAG_MEANINGS = "undecided geometric algebraic"
OUTCOME_FLAG_MEANINGS = "not_run holds leaves"
_PER_FAILURE = "per failure (dimensionless)"
_STABILITY_VARS = {
    "state": _var("steady state index", "index of the steady state", kind=_COUNT),
    "criterion": _RUN_LABELS["criterion"],
    "parameters": _RUN_LABELS["parameters"],
    **_RUN_PARAMS,
    "load": _RUN_LABELS["load"],
    "lattice": _var(
        "lattice",
        "the simulated lattice (atlas.lattices label, e.g. chain(gamma=0, beta=1))",
        kind="label",
    ),
    "role": _var(
        "role of the state",
        "map (the stability map, K = n_failures failures) or law (a longer run, K = 600, "
        "that tells a geometric from an algebraic decay)",
        kind="label",
    ),
    "speed": _var(
        "steady crack speed", "speed v/v_c of the steady state, units of v_c", scale=SPEED
    ),
    "force": _RUN_COMMON["force"],
    "n_failures": _var(
        "failures tracked", "bond failures each run of the state is run for (K)", kind=_COUNT
    ),
    "n0": _var(
        "left part of the chain",
        "first intact bond at t = 0 (lattice spacings; atlas.simulation.stability.left_part: "
        "nothing from the left end reaches the tip within K failures)",
        kind=_COUNT,
    ),
    "n_masses": _var("chain length", "masses of the simulated chain", kind=_COUNT),
    "holds": _flagged(
        _var(
            "reference holds its state",
            "1 if the unperturbed run breaks all K bonds with every failure interval within "
            "1 % of 1/v",
            kind=_MASK,
        ),
        "does_not_hold holds",
    ),
    "reference_failures": _var(
        "failures of the reference", "bonds the unperturbed run broke", kind=_COUNT
    ),
    "reference_deviation": _var(
        "reference deviation from 1/v",
        "max over the reference run of |interval v - 1| (its own numerical deviation where it "
        "holds), dimensionless",
        scale=PURE,
    ),
    "stability": _flagged(
        _var(
            "stability of the steady state",
            "0 stable: the reference holds and the response to the advance decays, tail "
            "exponent - 3 SE > 0.5 or tail multiplier + 3 SE < 0.998; 2 unstable: the "
            "reference does not hold, or the tail grows, multiplier - 1 > max(3 SE, 2e-3); "
            "1 marginal: neither (atlas.simulation.stability.classify)",
            kind=_COUNT,
        ),
        STABILITY_FLAG_MEANINGS,
    ),
    "coarse_stability": _flagged(
        _var(
            "stability at the base time step",
            "the label at dt = 0.01 (atlas.simulation.stability.DT); a state that holds but is "
            "not stable there is run again at dt/2 and labelled from that run (stability)",
            kind=_COUNT,
        ),
        STABILITY_FLAG_MEANINGS,
    ),
    "dt": _var(
        "time step of the reported numbers",
        "Verlet time step of the runs whose numbers are stored, units of spacing/v_c",
        scale=TIME,
    ),
    "law": _flagged(
        _var(
            "growth or decay law",
            "of the advance's response tail (the reference's own growth where it does not "
            "hold): log e = a + b n + c log n fitted to the envelope e; 1 geometric (b "
            "differs from 0 by > 3 SE, c does not), 2 algebraic (c does, b does not), 0 "
            "undecided (over K = 200 the two terms are nearly collinear: see role law)",
            kind=_COUNT,
        ),
        LAW_FLAG_MEANINGS,
    ),
    "multiplier": _var(
        "growth multiplier per failure",
        "mu of the geometric fit log e = a + n log mu to the envelope of |response| on the "
        "tail [50, K) (blocks of 10 failures), or of |interval v - 1| of a reference that "
        f"does not hold over its growth window; {_PER_FAILURE}",
        scale=PURE,
    ),
    "multiplier_error": _var(
        "standard error of the multiplier",
        f"of the least-squares slope; {_PER_FAILURE}",
        scale=PURE,
    ),
    "exponent": _var(
        "decay exponent",
        "alpha of the algebraic fit log e = a - alpha log n on the same envelope (|D_n| ~ "
        "n^-alpha); NaN where the reference does not hold; dimensionless",
        scale=PURE,
    ),
    "exponent_error": _var("standard error of the exponent", "dimensionless", scale=PURE),
    "period": _var(
        "period of the dominant mode",
        "in failures: 2 pi/theta of the periodogram peak of the response (1 monotone, 2 "
        "alternation); the reference's growth where it does not hold; failures",
        scale=PURE,
    ),
    "early_multiplier": _var(
        "early multiplier",
        f"mu of the geometric fit on [3, 43) (blocks of 5); {_PER_FAILURE}",
        scale=PURE,
    ),
    "early_multiplier_error": _var(
        "standard error of the early multiplier", _PER_FAILURE, scale=PURE
    ),
    "response_first": _var(
        "first response",
        "r_0 = D_0/delta, the advance's first interval change per delta",
        scale=PURE,
    ),
    "multiplier_half": _var(
        "tail multiplier at delta/2",
        f"the linearity check's multiplier; {_PER_FAILURE}",
        scale=PURE,
    ),
    "exponent_half": _var("tail exponent at delta/2", "dimensionless", scale=PURE),
    "linearity_deviation": _var(
        "nonlinearity of the response",
        "max |r(delta) - r(delta/2)| / max |r(delta)| over the bonds both runs compared",
        scale=PURE,
    ),
    "linear": _flagged(
        _var(
            "linear response",
            "2 linear: delta and delta/2 give the same tail multiplier within 3 SE and the "
            "responses agree within 5 % of the largest; 1 nonlinear: they do not; 0 not "
            "checked (the reference does not hold, or no delta/2 run)",
            kind=_COUNT,
        ),
        "not_checked nonlinear linear",
    ),
    "kick_multiplier": _var(
        "tail multiplier of the kick",
        f"response to the displacement kick; {_PER_FAILURE}",
        scale=PURE,
    ),
    "kick_exponent": _var("tail exponent of the kick", "dimensionless", scale=PURE),
    "compared_failures": _var(
        "failures compared", "bonds the reference and the advance both broke", kind=_COUNT
    ),
    "regime_outcome": _flagged(
        _var(
            "regime atlas outcome of the steady start",
            "the point-force steady start at this state in regimes.nc: 1 holds (steady "
            "within 0.5 % of its start speed), 2 leaves (anything else), 0 no such run",
            kind=_COUNT,
        ),
        OUTCOME_FLAG_MEANINGS,
    ),
}
_RUN_VARS = (*_RUN_LABELS, *_RUN_PARAMS, *_RUN_COMMON)
_CURVE_VARS = {
    "curve_criterion": ("curve",),
    "curve_load": ("curve",),
    "curve_parameters": ("curve",),
    "curve_force": ("curve", "curve_v"),
    "curve_admissible": ("curve", "curve_v"),
}
_SIM_SCHEMA = {
    "simulation": {
        "coords": {
            "run": ("run",),
            "curve": ("curve",),
            "curve_v": ("curve_v",),
            "root": ("root",),
        },
        "variables": {
            **{n: ("run",) for n in _RUN_VARS},
            **{
                n: ("run",)
                for n in (
                    "parameter",
                    "regime",
                    "predicted_speed",
                    "force_atlas_at_speed",
                    "force_paper_eq5",
                    "opening",
                    "max_u_beyond_window",
                    "simulated_time",
                    "stop_reason",
                )
            },
            "steady_speed": ("run", "root"),
            "steady_admissible": ("run", "root"),
            **_CURVE_VARS,
            "curve_parameter": ("curve",),
        },
    },
    "regimes": {
        "coords": {
            "run": ("run",),
            "root": ("root",),
            "curve": ("curve",),
            "curve_v": ("curve_v",),
        },
        "variables": {
            **{n: ("run",) for n in _RUN_VARS},
            **{
                n: ("run",)
                for n in (
                    "regime",
                    "period",
                    "speed_min",
                    "speed_max",
                    "n_admissible",
                    "reached_admissible",
                    "nearest_steady_speed",
                    "target_speed",
                    "start_speed",
                    "stop_reason",
                    "simulated_time",
                    "mass_steps",
                    "speed_error_estimate",
                    "atlas_speed_offset",
                )
            },
            "steady_speed": ("run", "root"),
            "steady_admissible": ("run", "root"),
            **_CURVE_VARS,
        },
    },
}
_SIM_SCHEMA["run"] = {
    "coords": {"failure": ("failure",), "row": ("row",), "site": ("site",)},
    "variables": {
        **{n: () for n in _RUN_VARS if n != "d"},
        **{
            n: ()
            for n in (
                "structural_temporal_d",
                "lattice",
                "start_speed",
                "regime",
                "opening",
                "simulated_time",
                "stop_reason",
                "force_atlas_at_speed",
            )
        },
        **{n: ("failure",) for n in ("fail_site", "fail_time", "fail_opening", "fail_ahead")},
        **{n: ("row", "site") for n in ("displacement", "velocity")},
        "intact": ("site",),
    },
}
_SIM_STAGE_VARS["stability"] = _STABILITY_VARS
_SIM_SCHEMA["stability"] = {
    "coords": {"state": ("state",)},
    "variables": {n: ("state",) for n in _STABILITY_VARS if n != "state"},
}
# The fixed stages' tables, steady-state and simulation stages together (read-only views;
# stage_tables() looks the fixed stages up in _SCHEMA and VARIABLES).
_SCHEMA.update(_SIM_SCHEMA)
_STAGE_VARS.update(_SIM_STAGE_VARS)
SCHEMA = MappingProxyType(
    {
        s: MappingProxyType({k: MappingProxyType(v) for k, v in d.items()})
        for s, d in _SCHEMA.items()
    }
)
VARIABLES = MappingProxyType({s: MappingProxyType({**_COORDS, **_STAGE_VARS[s]}) for s in _SCHEMA})

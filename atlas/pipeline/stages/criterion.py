"""Stage ``<criterion name>``: one generic stage for every criterion with a cube -> ``<name>.nc``.

Reads ``profiles.nc`` (w and W = int_0 w sampled ahead of the tip, tip slope, waves ahead, force
relations) and evaluates the criterion's steady-state functional (``Criterion.evaluate``) at
every speed on its outer parameter grid, from the stored samples (the profile is never
recomputed; work is chunked along v). The cube holds, on v, the parameters (declaration order)
and load:

    <ratio_name>(v, *params) = u_s/u0,        opening(v, *params) = u0/u_s = 1/ratio,
    force(v, *params, load) = F/(k u_s) = (F/(k u0))/ratio,   admissible(v, *params),

plus every extra variable the criterion declares and, for criteria with a horizontal-link
functional (``Criterion.link_demand`` or a built-in of ``atlas.links.strength``),

    link_strength_needed(v, *params) = rho* = u_h/u_s,

the smallest link strength at which the steady state is link-admissible (computed per chunk
with the criterion, from the profile rows w(eta), far-field slope and waves). Opening and force
come only from
``atlas.criteria.base.opening_from_ratio`` / ``force_from_ratio`` (paper eq:uous, eq:itforce,
eq:lambda, eq:TBforce), for every criterion alike.

Each evaluation is checked (``check_evaluation``): shapes equal the outer grid, the mask is
boolean, the ratio is finite and positive unless the criterion declares otherwise; a violation is
a ``ValueError`` in one line naming the criterion, the speed and what is wrong, and nothing is
written.
"""

from __future__ import annotations

import numpy as np

from atlas.core.errors import CriterionFailure
from atlas.core.parallel import map_speeds
from atlas.criteria.base import Criterion, Evaluation, force_from_ratio, opening_from_ratio
from atlas.criteria.registry import plugin_file
from atlas.cubes.io import ahead_step, make_cube, sample_arrays, samples_from_rows
from atlas.cubes.schema import LINK_VARIABLE, LOAD_COMPONENT, has_link_functional
from atlas.links.strength import link_strength_rows

__all__ = ["INPUTS", "build", "check_evaluation", "compute_chunk", "evaluate_speeds"]

INPUTS: tuple[str, ...] = ("profiles",)


def check_evaluation(crit: Criterion, v: float, result, shape: tuple[int, ...]) -> Evaluation:
    """``result`` of ``crit.evaluate`` at speed ``v``, checked against the declaration."""
    where = f"criterion {crit.name!r} at v = {v:g}"
    if not isinstance(result, Evaluation):
        raise ValueError(f"{where}: evaluate returned {type(result).__name__}, not an Evaluation")
    ratio = np.asarray(result.ratio)
    admissible = np.asarray(result.admissible)
    for label, arr in (("ratio", ratio), ("admissible", admissible)):
        if arr.shape != shape:
            raise ValueError(
                f"{where}: {label} has shape {arr.shape}, expected the parameter grid {shape}"
            )
    if admissible.dtype != bool:
        raise ValueError(f"{where}: admissible must be boolean, got dtype {admissible.dtype}")
    if not np.issubdtype(ratio.dtype, np.floating) and not np.issubdtype(ratio.dtype, np.integer):
        raise ValueError(f"{where}: ratio must be real numbers, got dtype {ratio.dtype}")
    ratio = ratio.astype(float)
    nan = np.isnan(ratio)
    if np.any(nan) and not crit.ratio_may_be_nan:
        raise ValueError(f"{where}: ratio is NaN at {int(nan.sum())} parameter points")
    if np.any(nan & admissible):
        raise ValueError(f"{where}: ratio is NaN at an admissible parameter point")
    if np.any(np.isinf(ratio)):
        raise ValueError(f"{where}: ratio is infinite at {int(np.isinf(ratio).sum())} points")
    if not crit.ratio_may_be_nonpositive and np.any(ratio[~nan] <= 0):
        bad = float(ratio[~nan][ratio[~nan] <= 0][0])
        raise ValueError(
            f"{where}: ratio = {bad:g} <= 0 (declare ratio_may_be_nonpositive if legitimate)"
        )
    extras = {}
    for name, extra in crit.extra_variables.items():
        if name not in result.extras:
            raise ValueError(f"{where}: evaluate did not return the declared extra {name!r}")
        want = tuple(shape[crit.parameter_names.index(d)] for d in extra.dims[1:])
        value = np.asarray(result.extras[name])
        if value.shape != want:
            raise ValueError(f"{where}: extra {name!r} has shape {value.shape}, expected {want}")
        extras[name] = value
    unknown = sorted(set(result.extras) - set(crit.extra_variables))
    if unknown:
        raise ValueError(f"{where}: evaluate returned undeclared extras {unknown}")
    return Evaluation(ratio=ratio, admissible=admissible, extras=extras)


def _evaluate(crit: Criterion, s, grid):
    """``crit.evaluate(s, grid)``; an exception of the criterion's own code becomes one
    ``CriterionFailure`` naming the criterion, its file, the speed and the frame that raised
    (built here, in the process that ran it, where the traceback is still whole)."""
    try:
        return crit.evaluate(s, grid)
    except Exception as exc:  # noqa: BLE001 - whatever a plug-in raises is its failure
        raise CriterionFailure.wrap(exc, crit.name, _source(crit), s.v) from None


def _source(crit: Criterion) -> str | None:
    """The file a plug-in criterion came from, or its module (None: the package's own)."""

    path = plugin_file(crit.name)
    if path is None:
        module = type(crit).__module__
        return None if module.startswith("atlas.") else f"module {module}"
    return str(path)


def _no_steady_state(crit: Criterion, shape: tuple[int, ...]) -> Evaluation:
    """What the cube holds at a speed where no steady state exists: ratio NaN, not
    admissible, extras NaN (masks False, counts 0)."""
    extras = {}
    for name, extra in crit.extra_variables.items():
        want = tuple(shape[crit.parameter_names.index(d)] for d in extra.dims[1:])
        if extra.kind == "mask":
            extras[name] = np.zeros(want, dtype=bool)
        elif extra.kind == "count":
            extras[name] = np.zeros(want, dtype=np.int64)
        else:
            extras[name] = np.full(want, np.nan)
    return Evaluation(np.full(shape, np.nan), np.zeros(shape, dtype=bool), extras)


def evaluate_speeds(crit: Criterion, samples, grid: dict[str, np.ndarray]) -> dict:
    """``evaluate`` at each speed's samples, checked; arrays with speeds on the first axis.
    A sample of None stands for a speed where no steady state exists (``_no_steady_state``)."""
    shape = tuple(len(g) for g in grid.values())
    results = [
        _no_steady_state(crit, shape)
        if s is None
        else check_evaluation(crit, s.v, _evaluate(crit, s, grid), shape)
        for s in samples
    ]
    out = {
        crit.ratio_name: np.stack([r.ratio for r in results]),
        "admissible": np.stack([r.admissible for r in results]),
    }
    for name in crit.extra_variables:
        out[name] = np.stack([np.asarray(r.extras[name]) for r in results])
    return out


def compute_chunk(
    v,
    w,
    W,
    tip_slope,
    wave_number,
    wave_amplitude,
    remainder,
    *link_rows,  # noqa: N803
    step: float,
    crit: Criterion,
    grid: dict[str, np.ndarray],
    eta=None,
    exists=None,
) -> dict:
    """The criterion on one chunk of speeds, from the rows of the stored samples; with
    ``link_rows`` (``LINK_ROWS`` of the profiles cube) and ``eta`` also its
    ``link_strength_needed`` (the vectorised ``atlas.links.strength.link_strength_rows``).
    ``exists``: the profiles' steady_state_exists rows (False: no steady state, nothing is
    evaluated there)."""
    exists = np.ones(v.size, dtype=bool) if exists is None else np.asarray(exists, dtype=bool)
    samples = [
        samples_from_rows(
            v[i], w[i], W[i], tip_slope[i], wave_number[i], wave_amplitude[i], remainder[i], step
        )
        if exists[i]
        else None
        for i in range(v.size)
    ]
    out = evaluate_speeds(crit, samples, grid)
    if link_rows:
        link = np.full(out[crit.ratio_name].shape, np.nan)
        if np.any(exists):
            link[exists] = link_strength_rows(
                crit,
                grid,
                out[crit.ratio_name][exists],
                v[exists],
                eta,
                *(row[exists] for row in link_rows),
            )
        out[LINK_VARIABLE] = link
    return out


#: profiles.nc rows the link functional reads (after v): w(v, eta), the far-field slope and the
#: waves on both sides (atlas.links.strength.history_from_rows)
LINK_ROWS = (
    "w",
    "far_field_slope",
    "wave_number_ahead",
    "wave_amplitude_ahead",
    "wave_number_behind",
    "wave_amplitude_behind",
)


def _chunk(*args):
    """``compute_chunk`` with the shared arguments last (the executor's calling convention);
    the last row is the profiles' steady_state_exists."""
    *rows, exists, step, crit, grid, eta = args
    return compute_chunk(*rows, step=step, crit=crit, grid=grid, eta=eta, exists=exists)


def _force(ratio: np.ndarray, force_ratio: np.ndarray) -> np.ndarray:
    """F/(k u_s) per load case (``force_from_ratio``), per load component for a lattice with
    several forces (force_ratio (v, load, component) -> (v, *params, load, component))."""
    if force_ratio.ndim == 2:
        return force_from_ratio(ratio, force_ratio)
    return np.stack(
        [force_from_ratio(ratio, force_ratio[..., c]) for c in range(force_ratio.shape[-1])],
        axis=-1,
    )


def build(config, inputs, ex, criterion: Criterion | str, *, links: bool = True):
    """The cube of ``criterion`` (an object or a configured criterion's name); ``links=False``
    leaves out ``link_strength_needed`` (an in-memory cube for measuring the stage without
    it: such a cube does not pass the schema check of ``write_cube``)."""
    crit = config.criterion(criterion) if isinstance(criterion, str) else criterion
    profiles = inputs["profiles"]
    grid = config.parameter_grid(crit)
    step = ahead_step(profiles)
    links = links and has_link_functional(crit)
    rows = (
        *sample_arrays(profiles),
        *((profiles[k].values for k in LINK_ROWS) if links else ()),
        profiles["steady_state_exists"].values.astype(bool),
    )
    eta = profiles["eta"].values if links else None
    data = map_speeds(ex, _chunk, config.chunk_v, rows, (step, crit, grid, eta), desc=crit.name)
    ratio = data[crit.ratio_name]
    if not links and has_link_functional(crit):  # measured without it: NaN, said in numerics
        data[LINK_VARIABLE] = np.full(ratio.shape, np.nan)
    force_ratio = profiles["force_ratio"].values  # (v, load) or (v, load, load_component)
    admissible = data["admissible"]
    numerics = {
        "method": crit.numerics_method or f"{type(crit).__module__}.{type(crit).__name__}.evaluate",
        "ahead_step": step,
        "ahead_extent": float(profiles["eta_ahead"].values[-1]),
        **crit.numerics(data, profiles),
        **(
            {}
            if links or not has_link_functional(crit)
            else {"link_strength_needed": "not computed (build(links=False))"}
        ),
        "chunk_v": config.chunk_v,
    }
    params = ", ".join(crit.parameter_names)
    coords = {"v": config.v, **grid, "load": list(config.loads)}
    if LOAD_COMPONENT in profiles.coords:
        coords[LOAD_COMPONENT] = list(profiles[LOAD_COMPONENT].values)
    return make_cube(
        crit.name,
        coords=coords,
        variables={
            **data,
            "opening": opening_from_ratio(ratio),
            "force": _force(ratio, force_ratio),
        },
        config=config,
        inputs=[profiles],
        numerics=numerics,
        detail=f"{int(admissible.sum())} of {admissible.size} (v, {params}) admissible",
    )

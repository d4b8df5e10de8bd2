"""Stage ``profiles``: steady-state profiles and speed-only quantities -> ``profiles.nc``.

For every speed of the configuration: w(v, eta) = u/u0 (eq:orig, Wiener-Hopf), G/G0, the force
relations F/(k u0) of each load case, the tip slope u'(0)/u0, the peak of w ahead of the tip
(far field included), the ideally brittle admissibility mask and the brittle horizontal
links' ``link_strength_needed`` (rho* = sup |w(eta+1) - w(eta)|, atlas.links.strength); and, for the
criteria stages,
w and W = int_0 w sampled ahead of the tip with the undamped waves that continue them
(``atlas.steady.samples.AheadSamples``), so no later stage solves the Wiener-Hopf problem again.
Work is split into chunks of speeds (``numerics.chunk_v``) run by the executor. No input cube.

Run it with ``atlas stage profiles``.
"""

from __future__ import annotations

import numpy as np

from atlas.core.parallel import concat_chunks, map_speeds
from atlas.cubes.io import make_cube
from atlas.cubes.schema import LINK_VARIABLE, LOAD_COMPONENT, W_ERROR_SAFETY
from atlas.lattices.base import Lattice
from atlas.lattices.chain import CHAIN
from atlas.links.strength import link_strength_rows
from atlas.solver.wiener_hopf import DEFAULT_RESOLUTION
from atlas.steady.energy import energy_ratio
from atlas.steady.profile import profile_summary
from atlas.steady.w_error import W_SAFETY

NAME = "profiles"
INPUTS: tuple[str, ...] = ()

# profile_summary keys -> cube variable names
_RENAME = {
    "B": "far_field_slope",
    "error_estimate": "w_error_estimate",
    "W_ahead": "w_integral_ahead",
}
_WAVES = (
    ("wave_number_ahead", "wave_amplitude_ahead"),
    ("wave_number_behind", "wave_amplitude_behind"),
)


def compute_chunk(
    v: np.ndarray,
    eta: np.ndarray,
    loads: tuple[str, ...],
    ahead_step: float,
    ahead_extent: float,
    lattice: Lattice = CHAIN,
) -> dict[str, np.ndarray]:
    """All profile-stage quantities for the speeds ``v`` (first axis of every result), from one
    Wiener-Hopf solution per speed (``atlas.steady.profile.profile_summary``) of ``lattice``.

    Speeds in a band of the lattice where no steady state exists (``Lattice.speed_bands``) are
    not solved: ``steady_state_exists`` is False there, the profile quantities NaN (waves: none),
    ``brittle_admissible`` False. A lattice with several forces gives ``force_ratio`` a last
    axis over its ``load_components``."""
    vv = np.asarray(v, dtype=float)
    exists = np.asarray(lattice.steady_exists(vv), dtype=bool)
    ve = vv[exists]
    if ve.size:
        summary = profile_summary(
            ve, eta, ahead_step=ahead_step, ahead_extent=ahead_extent, lattice=lattice
        )
        part = {_RENAME.get(k, k): np.asarray(val) for k, val in summary.items()}
        gg = energy_ratio(ve, lattice)
        part["energy_ratio"] = gg
        # each load's relation from this G/G0 (atlas.force_ratio would recompute it per load)
        part["force_ratio"] = np.stack(
            [lattice.force_ratio(ve, load, gg) for load in loads], axis=1
        )
        # the brittle horizontal links (ratio u_s/u0 = 1): rho* = sup|w(eta+1) - w(eta)|
        part[LINK_VARIABLE] = link_strength_rows(
            "brittle",
            {},
            np.ones(ve.size),
            ve,
            eta,
            part["w"],
            part["far_field_slope"],
            *(part[k] for pair in _WAVES for k in pair),
        )
    else:
        part = _empty_part(eta, loads, ahead_step, ahead_extent, lattice)
    out = {k: _spread(val, exists, k) for k, val in part.items()}
    out["steady_state_exists"] = exists
    return out


def _spread(values: np.ndarray, exists: np.ndarray, key: str) -> np.ndarray:
    """Rows of the solved speeds placed among all speeds: NaN where no steady state exists
    (False for masks, 0 for the wave padding, whose zeros mean "no wave")."""
    if np.all(exists):
        return values
    out_shape = (exists.size, *values.shape[1:])
    if values.dtype == bool:
        out = np.zeros(out_shape, dtype=bool)
    elif key.startswith("wave_"):
        out = np.zeros(out_shape)
    else:
        out = np.full(out_shape, np.nan)
    out[exists] = values
    return out


def _empty_part(eta, loads, ahead_step, ahead_extent, lattice) -> dict[str, np.ndarray]:
    """The profile-stage arrays of a chunk with no steady state at all (zero rows)."""
    n_ahead = round(ahead_extent / ahead_step) + 1
    comps = len(lattice.load_components)
    force_shape = (0, len(loads), comps) if comps else (0, len(loads))
    out = {
        "w": np.zeros((0, np.size(eta))),
        "tip_slope": np.zeros(0),
        "peak_ahead": np.zeros(0),
        "brittle_admissible": np.zeros(0, dtype=bool),
        "w_error_estimate": np.zeros(0),
        "far_field_slope": np.zeros(0),
        "w_ahead": np.zeros((0, n_ahead)),
        "w_integral_ahead": np.zeros((0, n_ahead)),
        "remainder_bound": np.zeros(0),
        "energy_ratio": np.zeros(0),
        "force_ratio": np.zeros(force_shape),
        LINK_VARIABLE: np.zeros(0),
    }
    for pair in _WAVES:
        for k in pair:
            out[k] = np.zeros((0, 1))
    return out


def _pad_waves(parts: list[dict]) -> list[dict]:
    """Chunks list as many waves as their speeds radiate: pad all to the widest with zeros."""
    for pair in _WAVES:
        n = max(p[pair[0]].shape[1] for p in parts)
        for p in parts:
            for key in pair:
                a = p[key]
                p[key] = np.pad(a, ((0, 0), (0, n - a.shape[1])))
    return parts


def build(config, inputs, ex):
    """The ``profiles`` cube for ``config`` (``inputs`` is empty)."""
    lattice = config.require_single_lattice()
    data = map_speeds(
        ex,
        compute_chunk,
        config.chunk_v,
        (config.v,),
        (config.eta, config.loads, config.ahead_step, config.ahead_extent, lattice),
        desc=NAME,
        join=lambda parts: concat_chunks(_pad_waves(parts)),
    )
    err = data["w_error_estimate"]
    solved = np.isfinite(err)  # NaN where no steady state exists
    worst = int(np.argmax(np.where(solved, err, -np.inf)))
    res = DEFAULT_RESOLUTION
    numerics = {
        "transform": "Wiener-Hopf factorisation L0 = S T, FFT inversion with analytic "
        "subtraction of the real poles, far field and tip jumps (atlas.solver.wiener_hopf)",
        "resolution": ", ".join(f"{k}={getattr(res, k)}" for k in res.__dataclass_fields__),
        W_ERROR_SAFETY: W_SAFETY,  # w_error_estimate is the bound (atlas.steady.w_error)
        "w_error_estimate_max": float(err[worst]),
        "w_error_estimate_max_at_v": float(config.v[worst]),
        "w_error_estimate_median": float(np.median(err[solved])) if np.any(solved) else np.nan,
        "remainder_bound_max": float(np.nanmax(data["remainder_bound"]))
        if np.any(solved)
        else np.nan,
        "speeds_without_steady_state": int(np.sum(~solved)),
        "ahead_step": config.ahead_step,
        "ahead_extent": config.ahead_extent,
        "chunk_v": config.chunk_v,
    }
    coords = {
        "v": config.v,
        "eta": config.eta,
        "load": list(config.loads),
        "eta_ahead": config.eta_ahead,
    }
    if lattice.load_components:
        coords[LOAD_COMPONENT] = list(lattice.load_components)
    return make_cube(
        NAME,
        coords=coords,
        variables=data,
        config=config,
        numerics=numerics,
        detail=f"max estimated |error in w| {err[worst]:.2e}",
    )

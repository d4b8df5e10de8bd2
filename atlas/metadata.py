"""One table of CF metadata for every variable the atlas writes, and the cube schema.

Computations set values only; this module owns ``long_name``, ``units``, ``description`` and the
flag attributes of masks, so all cubes describe a quantity the same way (the xclim split between
indices and indicators). ``SCHEMA`` is the contract between stages and with downstream readers:
the stage that writes each cube, its coordinates and its variables with their dimensions.

Units: every quantity is dimensionless in the unit system k = M = lattice spacing = v_c = 1
(``UNIT_SYSTEM``), so ``units = "1"`` throughout, and ``description`` says what the number is
measured in.
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np

__all__ = [
    "CONVENTIONS",
    "FLAG_MEANINGS",
    "FLAG_VALUES",
    "INTERVALS_LAYOUT",
    "REFERENCES",
    "SCHEMA",
    "STAGES",
    "UNIT_SYSTEM",
    "VARIABLES",
    "attributes",
    "is_mask",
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
    "dynamic fracture propagation in a discrete chain, arXiv:1701.02725; "
    "L. I. Slepyan (2002), Models and Phenomena in Fracture Mechanics, Springer"
)

FLAG_VALUES = np.array([0, 1], dtype=np.int8)
FLAG_MEANINGS = "not_admissible admissible"

INTERVALS_LAYOUT = (
    "Admissible speed intervals are stored as padded arrays: for a criterion C, "
    "C_interval_lo(..., C_interval) and C_interval_hi(..., C_interval) hold the first and last "
    "grid speed of each maximal run of admissible speeds, in increasing order; "
    "C_interval_count(...) says how many entries are used; unused entries are NaN. "
    "Example (xarray): ds.incubation_interval_lo.sel(tau=3.0)[: int(ds.incubation_interval_count"
    ".sel(tau=3.0))]."
)

STAGES = ("profiles", "incubation", "tuler_butcher", "admissibility")

_MASK = "mask"
_COUNT = "count"


def _var(long_name: str, description: str, *, kind: str = "float", units: str = "1") -> dict:
    return {"long_name": long_name, "units": units, "description": description, "kind": kind}


_COORDS = {
    "v": _var("crack speed", "steady crack-tip speed v/v_c, in units of v_c = sqrt(k/M)"),
    "eta": _var(
        "moving coordinate",
        "eta = x - v t in lattice spacings; crack tip at eta = 0, intact chain for eta >= 0",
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
    ),
    "tau": _var("incubation time", "incubation time tau of eq:itor0, in units of spacing/v_c"),
    "D": _var(
        "Tuler-Butcher damage parameter",
        "maximum overstretch work D of eq:TBcrit0, in units of spacing/v_c",
    ),
}


def _interval_vars(crit: str, label: str, over: str) -> dict:
    return {
        f"{crit}_interval_lo": _var(
            f"lower end of {label} admissible speed interval",
            f"first grid speed v/v_c of each maximal run of {label}-admissible speeds{over}; "
            "NaN past the count",
        ),
        f"{crit}_interval_hi": _var(
            f"upper end of {label} admissible speed interval",
            f"last grid speed v/v_c of each maximal run of {label}-admissible speeds{over}; "
            "NaN past the count",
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
        ),
        "energy_ratio": _var(
            "energy release ratio G/G0",
            "G/G0, G0 = k u0^2/2 the bond energy released at the tip; closed form",
        ),
        "force_ratio": _var(
            "load per unit tip opening",
            "F/(k u0) for each load case (incident_wave: strain amplitude a/u0)",
        ),
        "tip_slope": _var("crack-tip slope", "u'(0)/u0 (u is C^1 at the tip)"),
        "peak_ahead": _var(
            "peak displacement ahead of the tip",
            "sup of w = u/u0 over eta > 0, far-field radiated waves included",
        ),
        "brittle_admissible": _var(
            "ideally brittle admissibility",
            "1 where w < 1 for all eta > 0 (no bond ahead of the tip reaches u_s = u0 first)",
            kind=_MASK,
        ),
        "far_field_slope": _var(
            "far-field slope behind the tip", "B/u0: behind the tip u ~ C - B eta (plus waves)"
        ),
        "w_error_estimate": _var(
            "estimated error bound of w",
            "bound on |error in w| of the Wiener-Hopf transform (neglected spectral tail and "
            "aliasing), per speed",
        ),
        "w_ahead": _var(
            "normalised displacement ahead of the tip",
            "w = u/u0 on eta_ahead (input of the criteria stages)",
        ),
        "w_integral_ahead": _var(
            "integrated displacement ahead of the tip",
            "W(eta) = int_0^eta w d eta' on eta_ahead, in lattice spacings (closed form plus "
            "spectral remainder; input of the criteria stages)",
        ),
        "wave_number_ahead": _var(
            "wavenumber of undamped waves ahead",
            "wavenumbers (1/spacing) of the non-decaying waves radiated ahead of the tip "
            "(v < ~0.23); padded with 0 where wave_amplitude_ahead = 0",
        ),
        "wave_amplitude_ahead": _var(
            "amplitude of undamped waves ahead",
            "amplitudes (units of u0) of the waves ahead that fill the far field beyond "
            "eta_ahead; 0 = padding (no wave)",
        ),
        "wave_number_behind": _var(
            "wavenumber of undamped waves behind",
            "wavenumbers (1/spacing) of the non-decaying waves radiated behind the tip into the "
            "broken chain; padded with 0 where wave_amplitude_behind = 0",
        ),
        "wave_amplitude_behind": _var(
            "amplitude of undamped waves behind",
            "amplitudes (units of u0) of the waves behind the tip; 0 = padding (no wave)",
        ),
        "remainder_bound": _var(
            "far-field remainder bound",
            "bound on |w - waves ahead| beyond the last eta_ahead sample",
        ),
    },
    "incubation": {
        "Psi": _var(
            "incubation-time strength ratio Psi = u_s/u0",
            "Psi(v, tau) = (1/(v tau)) int_0^{v tau} w d eta, eq:itchain",
        ),
        "opening": _var(
            "crack-tip opening u0/u_s (incubation time)",
            "u0/u_s = 1/Psi, eq:uous; +inf where Psi <= 0 (the criterion is never met)",
        ),
        "force": _var(
            "load per unit static strength (incubation time)",
            "F/(k u_s) = force_ratio/Psi for each load case, eq:itforce; +inf where Psi <= 0",
        ),
        "admissible": _var(
            "incubation-time admissibility",
            "1 where Psi > 0 and every window mean of w over (eta', eta' + v tau), eta' > 0, "
            "stays below Psi",
            kind=_MASK,
        ),
    },
    "tuler_butcher": {
        "Lambda": _var(
            "Tuler-Butcher strength ratio Lambda = u_s/u0",
            "root of (1/(v D)) int_0^inf (w - Lambda)_+^2 d eta = Lambda^2, eq:tbcr; where no "
            "root exists (undamped waves ahead make the damage diverge) the far-field sup of w, "
            "with admissible = 0",
        ),
        "opening": _var("crack-tip opening u0/u_s (Tuler-Butcher)", "u0/u_s = 1/Lambda"),
        "force": _var(
            "load per unit static strength (Tuler-Butcher)",
            "F/(k u_s) = force_ratio/Lambda for each load case, eq:TBforce",
        ),
        "admissible": _var(
            "Tuler-Butcher admissibility",
            "1 where Lambda <= 1, i.e. D >= D_star(v) (u0 >= u_s)",
            kind=_MASK,
        ),
        "D_star": _var(
            "critical Tuler-Butcher parameter",
            "D*(v) = J(v)/v, J = int_0^inf (w - 1)_+^2 d eta; admissible iff D >= D*; "
            "0 at brittle-admissible speeds, inf where undamped waves ahead exceed u0",
        ),
    },
    "admissibility": {
        "brittle": _var(
            "ideally brittle admissibility", "1 where w < 1 for all eta > 0", kind=_MASK
        ),
        "incubation": _var(
            "incubation-time admissibility", "admissible(v, tau) of incubation.nc", kind=_MASK
        ),
        "tuler_butcher": _var(
            "Tuler-Butcher admissibility", "admissible(v, D) of tuler_butcher.nc", kind=_MASK
        ),
        "v_min_incubation": _var(
            "slowest incubation-admissible speed",
            "smallest grid speed v/v_c at which the incubation-time criterion admits steady "
            "propagation, per tau; +inf if none",
        ),
        "tau_star": _var(
            "critical incubation time",
            "smallest grid tau (spacing/v_c) at which speed v is incubation-admissible; "
            "+inf if none on the grid",
        ),
        "D_star": _var(
            "critical Tuler-Butcher parameter",
            "D*(v) = J(v)/v: speed v is Tuler-Butcher admissible iff D >= D*",
        ),
        **_interval_vars("brittle", "brittle", ""),
        **_interval_vars("incubation", "incubation-time", " at each tau"),
        **_interval_vars("tuler_butcher", "Tuler-Butcher", " at each D"),
        "brittle_interval": _var(
            "brittle interval index", "index of an admissible interval", kind=_COUNT
        ),
        "incubation_interval": _var(
            "incubation interval index", "index of an admissible interval", kind=_COUNT
        ),
        "tuler_butcher_interval": _var(
            "Tuler-Butcher interval index", "index of an admissible interval", kind=_COUNT
        ),
    },
}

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
        },
    },
    "incubation": {
        "coords": {"v": ("v",), "tau": ("tau",), "load": ("load",)},
        "variables": {
            "Psi": ("v", "tau"),
            "opening": ("v", "tau"),
            "force": ("v", "tau", "load"),
            "admissible": ("v", "tau"),
        },
    },
    "tuler_butcher": {
        "coords": {"v": ("v",), "D": ("D",), "load": ("load",)},
        "variables": {
            "Lambda": ("v", "D"),
            "opening": ("v", "D"),
            "force": ("v", "D", "load"),
            "admissible": ("v", "D"),
            "D_star": ("v",),
        },
    },
    "admissibility": {
        "coords": {"v": ("v",), "tau": ("tau",), "D": ("D",)},
        "variables": {
            "brittle": ("v",),
            "incubation": ("v", "tau"),
            "tuler_butcher": ("v", "D"),
            "v_min_incubation": ("tau",),
            "tau_star": ("v",),
            "D_star": ("v",),
            "brittle_interval_lo": ("brittle_interval",),
            "brittle_interval_hi": ("brittle_interval",),
            "brittle_interval_count": (),
            "incubation_interval_lo": ("tau", "incubation_interval"),
            "incubation_interval_hi": ("tau", "incubation_interval"),
            "incubation_interval_count": ("tau",),
            "tuler_butcher_interval_lo": ("D", "tuler_butcher_interval"),
            "tuler_butcher_interval_hi": ("D", "tuler_butcher_interval"),
            "tuler_butcher_interval_count": ("D",),
        },
    },
}

SCHEMA = MappingProxyType(
    {
        s: MappingProxyType({k: MappingProxyType(v) for k, v in d.items()})
        for s, d in _SCHEMA.items()
    }
)
VARIABLES = MappingProxyType({s: MappingProxyType({**_COORDS, **_STAGE_VARS[s]}) for s in STAGES})


def attributes(stage: str, name: str) -> dict:
    """CF attributes of variable ``name`` in the cube of ``stage`` (a fresh dict).

    Masks get ``flag_values``/``flag_meanings``; labels (strings) get no ``units``.
    """
    if stage not in VARIABLES:
        raise ValueError(f"stage must be one of {STAGES}, got {stage!r}")
    try:
        entry = VARIABLES[stage][name]
    except KeyError:
        raise ValueError(
            f"variable {name!r} is not in the metadata table of stage {stage!r}"
        ) from None
    attrs = {"long_name": entry["long_name"], "description": entry["description"]}
    if entry["kind"] != "label":
        attrs["units"] = entry["units"]
    if entry["kind"] == _MASK:
        attrs["flag_values"] = FLAG_VALUES.copy()
        attrs["flag_meanings"] = FLAG_MEANINGS
    return attrs


def is_mask(stage: str, name: str) -> bool:
    return VARIABLES[stage][name]["kind"] == _MASK


def kind(stage: str, name: str) -> str:
    """ "float", "mask" (int8 0/1), "count" (integer) or "label" (string)."""
    return VARIABLES[stage][name]["kind"]


# =============================================================================================
# Time-domain stages (atlas.simulation): "simulation" (make verify -> simulation.nc) and
# "regimes" (make regimes -> regimes.nc). A self-contained block: it extends SCHEMA and
# VARIABLES without touching the steady-state tables above, and is not part of STAGES (the
# ``atlas stage`` pipeline), because these datasets come from their own entry points.
# =============================================================================================
TIME_DOMAIN_STAGES = ("simulation", "regimes")
REGIME_FLAG_VALUES = np.array([0, 1, 2, 3], dtype=np.int8)
REGIME_FLAG_MEANINGS = "arrest steady periodic irregular"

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
    name: _var(
        long_name,
        f"{text}; NaN where the criterion has no such parameter",
    )
    for name, long_name, text in (
        ("tau", "incubation time", "tau in units of spacing/v_c"),
        ("D", "damage threshold", "D of the (generalised) Tuler-Butcher criterion, spacing/v_c"),
        ("p", "damage exponent", "exponent p of the damage rate (u/u_s - 1)_+^p"),
        ("d", "structural length", "d of the structural-temporal criterion, lattice spacings"),
    )
}
_RUN_COMMON = {
    "force": _var(
        "applied force",
        "F/(k u_s); incident_wave: the strain amplitude a/u_s of the step wave (force k a)",
    ),
    "speed": _var(
        "measured crack speed", "mean crack speed over the last part of the run, units of v_c"
    ),
    "speed_spread": _var(
        "spread of the crack speed",
        "speed times the relative standard deviation of the failure intervals over the same "
        "part of the run, units of v_c",
    ),
    "n_failures": _var("number of failures", "bond failures during the run", kind=_COUNT),
    "wall_time": _var(
        "simulation wall time",
        "wall-clock time of the run in seconds (machine dependent; excluded from the "
        "serial-parallel identity)",
        units="s",
    ),
    "mass_steps_per_s": _var(
        "simulation throughput",
        "masses times Verlet steps per second of wall time (machine dependent)",
        units="s-1",
    ),
}
_SIM_STAGE_VARS = {
    "simulation": {
        "run": _var("simulation run index", "index of the run", kind=_COUNT),
        "curve": _var("atlas curve index", "index of the tabulated atlas curve", kind=_COUNT),
        "curve_v": _var("crack speed of the atlas curve", "v/v_c"),
        "root": _var("steady-state root index", "index of a steady speed at the force",
                     kind=_COUNT),
        **_RUN_LABELS,
        **_RUN_PARAMS,
        **_RUN_COMMON,
        "parameter": _var(
            "first criterion parameter",
            "tau (incubation*, structural_temporal) or D (tuler_butcher*), in units of "
            "spacing/v_c; NaN for brittle",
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
        ),
        "steady_speed": _var(
            "steady speeds at the applied force",
            "every speed where the atlas force relation of the same criterion and load equals "
            "the force, highest first; NaN past the count; units of v_c",
        ),
        "steady_admissible": _var(
            "admissibility of each steady speed",
            "1 where that steady state is admissible (no bond ahead meets the criterion "
            "first); 0 otherwise and past the count",
            kind=_MASK,
        ),
        "force_atlas_at_speed": _var(
            "atlas force at the measured speed", "Phi_load(v) u_s/u0(v) at the measured v"
        ),
        "force_paper_eq5": _var(
            "paper eq:fove0 force at the measured speed",
            "sqrt(2 (G/G0)(1+v)/(1-v)) u_s/u0 at the measured v, read as a point force "
            "(halved for incident_wave), F/(k u_s); NaN for far_field_tension",
        ),
        "opening": _var("mean opening at failure", "u at failure over the fitted window, u/u_s"),
        "max_u_beyond_window": _var(
            "max |u| beyond the criterion window",
            "largest |u|/u_s ahead of the criterion window during the run",
        ),
        "curve_criterion": _var("criterion of the atlas curve", "criterion name (the IT "
                                "schemes share the incubation curve)", kind="label"),
        "curve_load": _var("load case of the atlas curve", "load case name", kind="label"),
        "curve_parameters": _var("parameters of the atlas curve", "name=value text",
                                 kind="label"),
        "curve_parameter": _var("first parameter of the atlas curve",
                                "tau or D in units of spacing/v_c; NaN for brittle"),
        "curve_force": _var(
            "atlas force at steady speed",
            "Phi_load(v) u_s/u0(v) (eq:fove, eq:itforce, eq:TBforce), F/(k u_s); incident_wave: "
            "strain amplitude a/u_s; NaN where the steady state has no finite force",
        ),
        "curve_admissible": _var("atlas admissibility of the steady state",
                                 "1 where the steady state is admissible", kind=_MASK),
    },
    "regimes": {
        "run": _var("regime run index", "index of the run", kind=_COUNT),
        "root": _var("steady-state root index", "index of a steady speed at the force",
                     kind=_COUNT),
        "curve": _var("atlas curve index", "index of the tabulated atlas curve", kind=_COUNT),
        "curve_v": _var("crack speed of the atlas curve", "v/v_c"),
        **_RUN_LABELS,
        **_RUN_PARAMS,
        **_RUN_COMMON,
        "regime": _var(
            "propagation regime",
            "0 arrest (the crack stops), 1 steady (failure intervals constant to 2 %), "
            "2 periodic (intervals repeat with the period in failures given by `period`: "
            "2 = alternation, > 2 = clusters), 3 irregular; over the last half of the failures",
            kind=_COUNT,
        ),
        "period": _var("regime period", "period in failures of a periodic regime; 0 otherwise",
                       kind=_COUNT),
        "speed_min": _var("lowest period-averaged speed",
                          "minimum over the window of the speed averaged over one period "
                          "(one failure for non-periodic runs), units of v_c"),
        "speed_max": _var("highest period-averaged speed", "as speed_min, the maximum"),
        "steady_speed": _var(
            "steady speeds at the applied force",
            "every speed where the atlas force relation equals the force, highest first; NaN "
            "past the count; units of v_c",
        ),
        "steady_admissible": _var("admissibility of each steady speed",
                                  "1 where that steady state is admissible", kind=_MASK),
        "n_admissible": _var("number of admissible steady speeds at the force",
                             "how many entries of steady_speed are admissible", kind=_COUNT),
        "reached_admissible": _var(
            "reached an admissible steady state",
            "1 where the run is steady and its speed is within 0.5 % of an admissible steady "
            "speed at that force",
            kind=_MASK,
        ),
        "nearest_steady_speed": _var(
            "nearest admissible steady speed",
            "the admissible steady speed closest to the measured speed; NaN if none",
        ),
        "curve_criterion": _var("criterion of the atlas curve", "criterion name", kind="label"),
        "curve_load": _var("load case of the atlas curve", "load case name", kind="label"),
        "curve_parameters": _var("parameters of the atlas curve", "name=value text",
                                 kind="label"),
        "curve_force": _var("atlas force at steady speed", "Phi_load(v) u_s/u0(v), F/(k u_s)"),
        "curve_admissible": _var("atlas admissibility of the steady state",
                                 "1 where the steady state is admissible", kind=_MASK),
    },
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
        "coords": {"run": ("run",), "curve": ("curve",), "curve_v": ("curve_v",),
                   "root": ("root",)},
        "variables": {
            **{n: ("run",) for n in _RUN_VARS},
            **{n: ("run",) for n in ("parameter", "regime", "predicted_speed",
                                     "force_atlas_at_speed", "force_paper_eq5", "opening",
                                     "max_u_beyond_window")},
            "steady_speed": ("run", "root"),
            "steady_admissible": ("run", "root"),
            **_CURVE_VARS,
            "curve_parameter": ("curve",),
        },
    },
    "regimes": {
        "coords": {"run": ("run",), "root": ("root",), "curve": ("curve",),
                   "curve_v": ("curve_v",)},
        "variables": {
            **{n: ("run",) for n in _RUN_VARS},
            **{n: ("run",) for n in ("regime", "period", "speed_min", "speed_max",
                                     "n_admissible", "reached_admissible",
                                     "nearest_steady_speed")},
            "steady_speed": ("run", "root"),
            "steady_admissible": ("run", "root"),
            **_CURVE_VARS,
        },
    },
}
SCHEMA = MappingProxyType(
    {
        **SCHEMA,
        **{
            s: MappingProxyType({k: MappingProxyType(v) for k, v in d.items()})
            for s, d in _SIM_SCHEMA.items()
        },
    }
)
VARIABLES = MappingProxyType(
    {**VARIABLES, **{s: MappingProxyType({**_COORDS, **v}) for s, v in _SIM_STAGE_VARS.items()}}
)

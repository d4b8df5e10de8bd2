"""Admissibility Atlas: steady crack propagation in Slepyan's chain.

Units throughout: lattice spacing 1, k = M = 1, v_c = sqrt(k/M) = 1; speeds are v/v_c,
lengths are in lattice spacings, times (tau, D) are in units of 1/v_c.

The flat public API (see docs/API.md):

>>> from atlas import energy_ratio, profile, force_ratio
>>> round(float(energy_ratio(0.3)), 6)
1.155079
"""

import importlib
import importlib.abc
import importlib.util
import sys

from atlas.core.version import __version__

# The flat API is loaded on first use (PEP 562 module __getattr__), not here: every
# `import atlas.<module>` runs this file first (the command line's start-up, each worker
# process, `atlas --version`), and importing the whole physics eagerly would load SciPy and
# numba for all of them (~0.4 s) whatever they use. The names and their modules:
_EXPORTS = {
    "atlas.analysis.fit": ("fit",),
    "atlas.analysis.query": ("QueryResult", "query"),
    "atlas.core.errors": ("AccuracyError", "SolverError"),
    "atlas.core.validation": ("MIN_SPEED",),
    "atlas.criteria": (
        "D_star",
        "incubation_admissible",
        "incubation_force",
        "incubation_opening",
        "lambda_",
        "psi",
        "ramp_failure_time",
        "tau_star",
        "tuler_butcher_admissible",
        "tuler_butcher_force",
        "tuler_butcher_opening",
    ),
    "atlas.criteria.generalised_tuler_butcher": (
        "D_star_generalised",
        "D_upper_generalised",
        "lambda_generalised",
    ),
    "atlas.criteria.incubation": ("v_min_incubation",),
    "atlas.criteria.intervals": ("admissible_intervals", "v_min"),
    "atlas.criteria.structural_temporal": ("psi_structural", "structural_temporal_admissible"),
    "atlas.criteria.tuler_butcher": ("D_upper",),
    "atlas.lattices.base": ("Lattice",),
    "atlas.lattices.chain": ("chain", "real_roots"),
    "atlas.lattices.registry": ("lattice_from_mapping",),
    "atlas.lattices.strip": ("strip",),
    "atlas.links.strength": ("link_strength_needed",),
    "atlas.solver.wiener_hopf": ("AccuracyWarning", "Resolution", "steady_state"),
    "atlas.steady.energy": (
        "RadiatedWaves",
        "energy_ratio",
        "energy_ratio_numeric",
        "radiated_waves",
    ),
    "atlas.steady.loads": ("DEFAULT_LOAD", "LOAD_CASES", "LOAD_DESCRIPTIONS", "force_ratio"),
    "atlas.steady.profile": (
        "brittle_admissible",
        "brittle_threshold",
        "displacement",
        "far_field",
        "peak_ahead",
        "profile",
        "profile_integral",
        "profile_summary",
        "tip_slope",
    ),
}
_MODULE_OF = {name: module for module, names in _EXPORTS.items() for name in names}


def __getattr__(name: str):
    """A name of the flat API, or ``atlas.<lattice name>``: the class of any registered lattice
    (atlas.lattices.registry), so ``atlas.double_chain(k2, m2, kappa)`` works for a lattice
    module that only registers itself."""
    module = _MODULE_OF.get(name)
    if module is None:
        from atlas.lattices.registry import get_lattice_class, registered  # the registry: lazy

        if not name.startswith("_") and name in registered():
            return get_lattice_class(name)
        raise AttributeError(f"module 'atlas' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_MODULE_OF})


__all__ = [
    "__version__",
    "D_star",
    "D_star_generalised",
    "D_upper",
    "D_upper_generalised",
    "admissible_intervals",
    "incubation_admissible",
    "incubation_force",
    "incubation_opening",
    "lambda_",
    "lambda_generalised",
    "psi",
    "psi_structural",
    "ramp_failure_time",
    "structural_temporal_admissible",
    "tau_star",
    "tuler_butcher_admissible",
    "tuler_butcher_force",
    "tuler_butcher_opening",
    "v_min",
    "v_min_incubation",
    "AccuracyError",
    "AccuracyWarning",
    "DEFAULT_LOAD",
    "LOAD_CASES",
    "LOAD_DESCRIPTIONS",
    "Lattice",
    "chain",
    "strip",
    "lattice_from_mapping",
    "MIN_SPEED",
    "RadiatedWaves",
    "Resolution",
    "brittle_admissible",
    "brittle_threshold",
    "energy_ratio",
    "energy_ratio_numeric",
    "far_field",
    "force_ratio",
    "peak_ahead",
    "profile",
    "profile_integral",
    "profile_summary",
    "displacement",
    "radiated_waves",
    "real_roots",
    "SolverError",
    "steady_state",
    "tip_slope",
    "QueryResult",
    "fit",
    "link_strength_needed",
    "query",
]


# ``ds.atlas`` (atlas.analysis.accessor.AtlasAccessor) is registered on xarray when xarray is
# imported, not here: importing xarray costs ~0.3 s, more than the whole start-up of the
# command line. The registered factory imports the accessor's module on first use, so that
# registering it never imports atlas.cubes while that package is itself importing xarray.
def _atlas_accessor(ds):
    # lazy: the command line's start-up imports this module; deferred to keep it light
    from atlas.analysis.accessor import AtlasAccessor

    return AtlasAccessor(ds)


def _register_accessor(xarray) -> None:
    xarray.register_dataset_accessor("atlas")(_atlas_accessor)


class _RegisterAccessorAfterXarray(importlib.abc.MetaPathFinder):
    """A one-shot import hook: after ``xarray`` executes, register ``ds.atlas``."""

    def find_spec(self, name, path=None, target=None):
        if name != "xarray":
            return None
        sys.meta_path.remove(self)  # the real finders locate xarray; this hook runs once
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module

        def exec_then_register(module):
            exec_module(module)
            _register_accessor(module)

        spec.loader.exec_module = exec_then_register
        return spec


if "xarray" in sys.modules:
    _register_accessor(sys.modules["xarray"])
else:
    sys.meta_path.insert(0, _RegisterAccessorAfterXarray())

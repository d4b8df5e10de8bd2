"""The registry of fracture criteria: built-ins, entry points, and plug-ins named in a config.

Lookup order of ``get_criterion(spec)``:

1. a registered name (the built-ins, anything passed to ``register``);
2. a Python entry point of the group ``atlas.criteria`` (``pip install`` of a package that
   declares ``[project.entry-points."atlas.criteria"] myname = "mypkg.mod:CRITERION"``);
3. ``"module:attribute"`` (an importable module) or ``"path/to/file.py:attribute"`` (a file of
   the user's own, imported without touching ``sys.path``).

The attribute may be a ``Criterion`` instance or a ``Criterion`` subclass (instantiated with no
arguments). Every failure is a ``ValueError`` in one line naming the spec and the cause.
"""

from __future__ import annotations

import importlib
import importlib.util
from importlib.metadata import entry_points
from pathlib import Path

from atlas.core.plugins import load_attribute
from atlas.criteria.base import Criterion, ExtraVariable, Parameter

__all__ = [
    "ENTRY_POINT_GROUP",
    "default_criteria",
    "get_criterion",
    "load_criterion",
    "register",
    "registered",
]

ENTRY_POINT_GROUP = "atlas.criteria"

_REGISTRY: dict[str, Criterion] = {}
#: plug-in specs already imported ("module:attribute", "file.py:attribute", entry-point names):
#: a file is executed once per process, however often a configuration names it
_BY_SPEC: dict[str, Criterion] = {}
#: criterion name -> the file it was loaded from (plug-ins named as "file.py:attribute")
_FILES: dict[str, Path] = {}


def register(criterion: Criterion | type[Criterion]) -> Criterion:
    """Add a criterion (instance or class) under its ``name``; returns the instance.

    A plug-in may not take the name of a built-in (its cube would overwrite the built-in's).
    """
    crit = _as_instance(criterion, repr(criterion))
    _load_builtins()
    builtin = _REGISTRY.get(crit.name)
    if crit.name in _BUILTIN_NAMES and builtin is not crit:
        raise ValueError(
            f"criterion {crit.name!r} is the name of a built-in criterion; choose another name"
        )
    _REGISTRY[crit.name] = crit
    return crit


def default_criteria() -> tuple[str, ...]:
    """The configuration's default ``criteria``: the built-ins that have a cube."""
    _load_builtins()
    return tuple(n for n in _BUILTIN_NAMES if _REGISTRY[n].has_cube)


def registered() -> tuple[str, ...]:
    """Names of the registered criteria (built-ins first, in registration order)."""
    _load_builtins()
    return tuple(_REGISTRY)


def get_criterion(spec: str | Criterion) -> Criterion:
    """The criterion named by ``spec`` (see the module docstring for the lookup order)."""
    if isinstance(spec, Criterion):
        return spec
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"criterion must be a name or 'module:attribute', got {spec!r}")
    _load_builtins()
    if spec in _REGISTRY:
        return _REGISTRY[spec]
    if spec in _BY_SPEC:
        return _BY_SPEC[spec]
    crit = _resolve_plugin(spec)
    _BY_SPEC[spec] = crit
    return crit


def _resolve_plugin(spec: str) -> Criterion:
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == spec:
            try:
                obj = ep.load()
            except Exception as exc:  # noqa: BLE001 - any import failure is the plug-in's
                raise ValueError(
                    f"criterion {spec!r}: entry point cannot be loaded: {exc}"
                ) from None
            return register(_as_instance(obj, spec))
    if ":" in spec:
        return register(load_criterion(spec))
    # the built-ins only: what else this process registered is not the user's to know about,
    # and the message stays the same whatever ran before
    builtin = [n for n in _REGISTRY if n in _BUILTIN_NAMES]
    raise ValueError(
        f"unknown criterion {spec!r}; built-in: {builtin} "
        "(or a registered plug-in, an entry point, 'module:attribute' or 'file.py:attribute')"
    )


def load_criterion(spec: str) -> Criterion:
    """Import ``module:attribute`` or ``file.py:attribute`` and return the criterion."""
    obj, path = load_attribute(spec, "criterion", "attribute", "_atlas_plugin_")
    crit = _as_instance(obj, spec)
    if path is not None:
        _FILES[crit.name] = path.resolve()
    return crit


def plugin_file(name: str) -> Path | None:
    """The file a plug-in criterion called ``name`` was loaded from (None for modules)."""
    return _FILES.get(name)


def _as_instance(obj, spec: str) -> Criterion:
    if isinstance(obj, type) and issubclass(obj, Criterion):
        obj = obj()
    if not isinstance(obj, Criterion):
        raise ValueError(
            f"criterion {spec!r} is not an atlas.criteria.Criterion (got {type(obj).__name__})"
        )
    for attr in ("name", "label", "ratio_name"):
        if not isinstance(getattr(obj, attr, None), str):
            raise ValueError(f"criterion {spec!r} does not declare {attr!r}")
    _check_declarations(obj, spec)
    return obj


# names the generic stage writes into every criterion cube besides the ratio and the extras
_RESERVED = ("v", "load", "opening", "force", "admissible")


def _check_declarations(crit: Criterion, spec: str) -> None:
    """What the generic stage relies on: identifiers, distinct names, extras over known dims."""
    where = f"criterion {spec!r}"
    if not crit.name.isidentifier():
        raise ValueError(f"{where}: name {crit.name!r} must be a Python identifier")
    for p in crit.parameters:
        if not isinstance(p, Parameter):
            raise ValueError(f"{where}: parameters must be atlas.criteria.Parameter objects")
    names = [crit.ratio_name, *crit.parameter_names, *crit.extra_variables]
    clash = sorted({n for n in names if names.count(n) > 1 or n in _RESERVED})
    if clash:
        raise ValueError(f"{where}: names {clash} are repeated or reserved {list(_RESERVED)}")
    dims_ok = {"v", *crit.parameter_names}
    for name, extra in crit.extra_variables.items():
        if not isinstance(extra, ExtraVariable):
            raise ValueError(f"{where}: extra {name!r} must be an atlas.criteria.ExtraVariable")
        if extra.dims[:1] != ("v",) or not set(extra.dims) <= dims_ok:
            raise ValueError(
                f"{where}: extra {name!r} has dims {extra.dims}; they must start with 'v' and "
                f"use only {sorted(dims_ok)}"
            )
        if extra.kind not in ("float", "mask", "count"):
            raise ValueError(f"{where}: extra {name!r} kind must be float, mask or count")


_BUILTINS_LOADED = False
_BUILTIN_NAMES: list[str] = []


def _load_builtins() -> None:
    """Register the built-in criteria once (imported lazily: their modules import this one)."""
    global _BUILTINS_LOADED
    if _BUILTINS_LOADED:
        return
    _BUILTINS_LOADED = True
    for crit in builtin_criteria():
        _REGISTRY.setdefault(crit.name, crit)
        _BUILTIN_NAMES.append(crit.name)


def builtin_criteria() -> list[Criterion]:
    """The paper's criteria first (BUILTINS, in the paper's order), then every Criterion
    instance defined at module level in any other module of this package, by module name: a
    new built-in criterion is one new module (and its tests), with no edit here."""
    import pkgutil

    # the modules next to this one (the package is not imported: it imports this module)
    package_name = __name__.rpartition(".")[0]
    found = [getattr(importlib.import_module(module), attr) for module, attr in BUILTINS]
    listed = {m for m, _ in BUILTINS}
    for info in sorted(pkgutil.iter_modules([str(Path(__file__).parent)]), key=lambda i: i.name):
        module_name = f"{package_name}.{info.name}"
        if info.name.startswith("_") or info.name in _NOT_CRITERIA or module_name in listed:
            continue
        module = importlib.import_module(module_name)
        found += [
            obj
            for obj in vars(module).values()
            if isinstance(obj, Criterion) and type(obj).__module__ == module_name
        ]
    return found


#: (module, attribute) of the paper's criteria, in registry order (others are discovered)
BUILTINS: tuple[tuple[str, str], ...] = (
    ("atlas.criteria.brittle", "BRITTLE"),
    ("atlas.criteria.incubation", "INCUBATION"),
    ("atlas.criteria.tuler_butcher", "TULER_BUTCHER"),
)
#: modules of the package that define no criterion (the interface and its helpers)
_NOT_CRITERIA = frozenset({"base", "compiled", "intervals", "kernels", "registry", "single_bond"})

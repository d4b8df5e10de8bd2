"""The registry of lattices: built-ins, entry points, and plug-ins named in a configuration.

Lookup order of ``get_lattice_class(spec)``:

1. a registered name: the built-ins (every ``Lattice`` subclass with a ``name`` defined in a
   module of this package, found by scanning them: a new built-in lattice is one module and
   its tests, with no edit here) and anything passed to ``register``;
2. a Python entry point of the group ``atlas.lattices`` (``[project.entry-points."atlas.lattices"]
   mylattice = "mypkg.mod:MyLattice"``);
3. ``"module:Class"`` (an importable module) or ``"path/to/file.py:Class"`` (a file of the
   user's own, imported without touching ``sys.path``).

``lattice_from_mapping(mapping)`` turns ``{"name": ..., parameters...}`` (a configuration's
``[lattice]`` table, a cube's ``atlas_lattice`` attribute) into the validated lattice; it is the
inverse of ``Lattice.to_mapping``. Every failure is a ValueError in one line.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
from importlib.metadata import entry_points
from pathlib import Path

from atlas.core.plugins import load_attribute
from atlas.lattices.base import Lattice

__all__ = [
    "ENTRY_POINT_GROUP",
    "builtin_names",
    "check_keys",
    "get_lattice_class",
    "lattice_from_json",
    "lattice_from_mapping",
    "register",
    "registered",
]

ENTRY_POINT_GROUP = "atlas.lattices"
#: modules of this package that define no lattice (the protocol and its helpers)
_NOT_LATTICES = frozenset({"base", "registry", "roots", "time_domain"})

_REGISTRY: dict[str, type[Lattice]] = {}
_BUILTIN_NAMES: list[str] = []
_BY_SPEC: dict[str, type[Lattice]] = {}
_LOADED = False


def _load_builtins() -> None:
    global _LOADED
    if _LOADED:
        return
    _LOADED = True
    import pkgutil

    package = __name__.rpartition(".")[0]
    for info in sorted(pkgutil.iter_modules([str(Path(__file__).parent)]), key=lambda i: i.name):
        if info.name.startswith("_") or info.name in _NOT_LATTICES:
            continue
        module_name = f"{package}.{info.name}"
        module = importlib.import_module(module_name)
        for obj in vars(module).values():
            if (
                isinstance(obj, type)
                and issubclass(obj, Lattice)
                and obj.__module__ == module_name
                and obj.name
            ):
                _REGISTRY.setdefault(obj.name, obj)
                _BUILTIN_NAMES.append(obj.name)
    # Slepyan's chain first: it is the default
    _BUILTIN_NAMES.sort(key=lambda n: (n != "chain", n))


def builtin_names() -> tuple[str, ...]:
    _load_builtins()
    return tuple(_BUILTIN_NAMES)


def registered() -> tuple[str, ...]:
    """Names of the registered lattices (built-ins first)."""
    _load_builtins()
    return tuple(_BUILTIN_NAMES) + tuple(n for n in _REGISTRY if n not in _BUILTIN_NAMES)


def register(cls: type[Lattice]) -> type[Lattice]:
    """Add a lattice class under its ``name`` (not the name of a built-in); returns it."""
    _check_class(cls, repr(cls))
    _load_builtins()
    if cls.name in _BUILTIN_NAMES and _REGISTRY[cls.name] is not cls:
        raise ValueError(f"lattice {cls.name!r} is the name of a built-in lattice; choose another")
    _REGISTRY[cls.name] = cls
    return cls


def get_lattice_class(spec: str) -> type[Lattice]:
    """The lattice class named by ``spec`` (see the module docstring for the lookup order)."""
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"lattice name must be a non-empty string; got {spec!r}")
    _load_builtins()
    if spec in _REGISTRY:
        return _REGISTRY[spec]
    if spec in _BY_SPEC:
        return _BY_SPEC[spec]
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == spec:
            try:
                obj = ep.load()
            except Exception as exc:  # noqa: BLE001 - any import failure is the plug-in's
                raise ValueError(f"lattice {spec!r}: entry point cannot be loaded: {exc}") from None
            _BY_SPEC[spec] = register(_check_class(obj, spec))
            return _BY_SPEC[spec]
    if ":" in spec:
        _BY_SPEC[spec] = _load_plugin(spec)
        return _BY_SPEC[spec]
    raise ValueError(
        f"lattice name must be one of {list(builtin_names())} (or a registered plug-in, an entry "
        f"point of {ENTRY_POINT_GROUP!r}, 'module:Class' or 'file.py:Class'); got {spec!r}"
    )


def _load_plugin(spec: str) -> type[Lattice]:
    obj, _ = load_attribute(spec, "lattice", "Class", "_atlas_lattice_")
    cls = _check_class(obj, spec)
    _REGISTRY.setdefault(cls.name, cls)
    return cls


def _check_class(obj, spec: str) -> type[Lattice]:
    if not (isinstance(obj, type) and issubclass(obj, Lattice)):
        raise ValueError(
            f"lattice {spec!r} is not an atlas.lattices.base.Lattice subclass "
            f"(got {type(obj).__name__})"
        )
    if not isinstance(obj.name, str) or not obj.name.isidentifier():
        raise ValueError(f"lattice {spec!r} must declare a name (a Python identifier)")
    return obj


def _others_text(name: str) -> str:
    parts = []
    for other in builtin_names():
        if other != name:
            parts.append(f"{other}({', '.join(get_lattice_class(other).parameter_names())})")
    return "; other lattices: " + ", ".join(parts) if parts else ""


def check_keys(cls: type[Lattice], mapping) -> None:
    """``Lattice.check_keys`` of ``cls``, an unknown key's message naming the other registered
    lattices' parameters too."""
    cls.check_keys(mapping, others=_others_text(cls.name))


def lattice_from_mapping(mapping) -> Lattice:
    """The validated lattice of ``{"name": ..., parameters}`` (name defaults to "chain",
    Slepyan's chain; missing parameters take their defaults): the inverse of to_mapping."""
    if isinstance(mapping, Lattice):
        return mapping
    if not isinstance(mapping, dict):
        raise ValueError(
            f'lattice must be a table {{name = ..., parameters}} (e.g. name = "chain", '
            f"gamma, beta); got {mapping!r}"
        )
    cls = get_lattice_class(mapping.get("name", "chain"))  # a name or a plug-in spec
    params = {k: v for k, v in mapping.items() if k != "name"}
    check_keys(cls, params)
    return cls(**params)


def lattice_from_json(text: str) -> Lattice:
    """The lattice of a cube's ``atlas_lattice`` attribute."""
    try:
        mapping = json.loads(text)
    except (TypeError, ValueError):
        raise ValueError(f"atlas_lattice is not a JSON lattice mapping: {text!r}") from None
    return lattice_from_mapping(mapping)

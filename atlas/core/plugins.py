"""Loading a plug-in object named by ``module:attribute`` or ``file.py:attribute``: the one loader
behind the criteria's and the lattices' registries (``atlas.criteria.registry``,
``atlas.lattices.registry``). Every failure is a one-line ``ValueError`` naming the spec."""

from __future__ import annotations

import importlib
import importlib.util
from pathlib import Path

__all__ = ["load_attribute"]


def load_attribute(spec: str, kind: str, noun: str, prefix: str) -> tuple[object, Path | None]:
    """(the attribute named by ``spec``, the file it came from or None for a module).

    ``kind`` names the thing in messages ("criterion", "lattice"), ``noun`` the attribute's
    role in the expected form ("attribute", "Class"), ``prefix`` the module name given to a
    file loaded by path (``prefix + stem``)."""
    target, _, attr = spec.rpartition(":")
    if not target or not attr:
        raise ValueError(f"{kind} {spec!r}: expected 'module:{noun}' or 'file.py:{noun}'")
    path = None
    try:
        if target.endswith(".py"):
            path = Path(target).expanduser()
            if not path.is_file():
                raise ValueError(f"{kind} {spec!r}: file {path} does not exist")
            mod_spec = importlib.util.spec_from_file_location(f"{prefix}{path.stem}", path)
            module = importlib.util.module_from_spec(mod_spec)
            mod_spec.loader.exec_module(module)
        else:
            module = importlib.import_module(target)
    except ValueError:
        raise
    except Exception as exc:  # noqa: BLE001 - any import failure is the plug-in's
        raise ValueError(
            f"{kind} {spec!r} cannot be imported: {type(exc).__name__}: {exc}"
        ) from None
    try:
        return getattr(module, attr), path
    except AttributeError:
        raise ValueError(f"{kind} {spec!r}: {target} has no attribute {attr!r}") from None

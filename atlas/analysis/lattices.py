"""Which lattice an answer is about: the lattice of a cube, of a configuration, or named on
the command line, and the one comparison that keeps answers from mixing two lattices.

An answer of ``atlas query`` or ``atlas fit`` is computed on one lattice only: the lattice of
the cube it reads (``cube_lattice``), or, solving exactly, the lattice asked for
(``parse_lattice``: ``chain(gamma=-0.1, beta=2)``, ``chain:gamma=-0.1,beta=2``,
``strip(rows=3)``, or a configuration's ``[lattice]``). A lattice asked for that differs from
the cube's is refused (``check_same``), naming both.

The lattice's identity is its mapping (name and every parameter, ``lattice_mapping``); the
label (``chain(gamma=0.1, beta=1)``) is what the text output prints.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from typing import Any

__all__ = [
    "check_same",
    "cube_lattice",
    "default_lattice",
    "from_mapping",
    "lattice_label",
    "lattice_mapping",
    "parse_lattice",
]


def default_lattice():
    """Slepyan's chain, the paper's lattice and the default of every exact answer."""
    from atlas.lattices.chain import CHAIN

    return CHAIN


def from_mapping(mapping: Mapping[str, Any]):
    """The validated lattice of a mapping {name, parameters...} (unknown keys refused)."""
    from atlas.lattices.chain import lattice_from_mapping

    return lattice_from_mapping(dict(mapping))


def lattice_mapping(lattice) -> dict[str, Any]:
    """The identity of a lattice: its name and every parameter."""
    to_mapping = getattr(lattice, "to_mapping", None)
    if callable(to_mapping):
        return dict(to_mapping())
    out: dict[str, Any] = {"name": lattice.name, "beta": float(lattice.beta)}
    rows = getattr(lattice, "rows", None)
    if rows is not None:
        out["rows"] = int(rows)
    else:
        out["gamma"] = float(lattice.gamma)
    return out


def lattice_label(lattice) -> str:
    return str(lattice.label)


def cube_lattice(attrs: Mapping[str, Any], source: str = "the cube"):
    """The lattice a cube was built on, from its global attributes: the mapping stored as
    JSON in ``atlas_lattice`` where the cube has it, else (cubes written before it existed) the
    lattice attributes every cube carries (``lattice_name``, ``lattice_gamma``,
    ``lattice_beta``, ``lattice_rows``); a cube with neither is from before the lattice was an
    input: Slepyan's chain."""
    text = attrs.get("atlas_lattice")
    if text is not None:
        try:
            mapping = json.loads(str(text))
        except ValueError:
            raise ValueError(f"{source}: atlas_lattice is not JSON: {text!r}") from None
        return from_mapping(mapping)
    name = attrs.get("lattice_name")
    if name is None:
        return default_lattice()
    mapping: dict[str, Any] = {"name": str(name), "beta": float(attrs.get("lattice_beta", 1.0))}
    if "lattice_rows" in attrs:
        mapping["rows"] = int(attrs["lattice_rows"])
    else:
        mapping["gamma"] = float(attrs.get("lattice_gamma", 0.0))
    return from_mapping(mapping)


_CALL = re.compile(r"^\s*([A-Za-z_]\w*)\s*\((.*)\)\s*$")
_COLON = re.compile(r"^\s*([A-Za-z_]\w*)\s*(?::(.*))?$")


def parse_lattice(spec: str):
    """The lattice of a ``--lattice`` value: ``NAME(KEY=VALUE, ...)`` (what the output prints,
    e.g. ``chain(gamma=-0.1, beta=2)``), ``NAME:KEY=VALUE,...`` or ``NAME`` (its defaults)."""
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(
            f"--lattice must name a lattice, e.g. chain(gamma=0.1, beta=1); got {spec!r}"
        )
    m = _CALL.match(spec) or _COLON.match(spec)
    if m is None:
        raise ValueError(
            f"--lattice {spec!r}: expected NAME(KEY=VALUE, ...), e.g. chain(gamma=0.1, beta=1) "
            "or strip(rows=3)"
        )
    name, body = m.group(1), (m.group(2) or "").strip()
    mapping: dict[str, Any] = {"name": name}
    for item in filter(None, (x.strip() for x in body.split(","))):
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--lattice {spec!r}: {item!r} is not KEY=VALUE")
        key = key.strip()
        if key in mapping:
            raise ValueError(f"--lattice {spec!r}: {key} given twice")
        try:
            number = float(value)
        except ValueError:
            raise ValueError(
                f"--lattice {spec!r}: {key} = {value.strip()!r} is not a number"
            ) from None
        mapping[key] = int(number) if number.is_integer() and key == "rows" else number
    return from_mapping(mapping)


def check_same(asked, found, source: str) -> None:
    """Refuse a lattice asked for that is not the lattice of ``source`` (a cube)."""
    if asked is not None and lattice_mapping(asked) != lattice_mapping(found):
        raise ValueError(
            f"{source} holds {lattice_label(found)}, not {lattice_label(asked)}: its answers are "
            f"about {lattice_label(found)}; ask for that lattice, or solve the other exactly "
            "(--exact)"
        )

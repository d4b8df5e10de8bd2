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

from atlas.lattices.chain import CHAIN
from atlas.lattices.registry import lattice_from_json, lattice_from_mapping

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

    return CHAIN


def from_mapping(mapping: Mapping[str, Any]):
    """The validated lattice of a mapping {name, parameters...} (unknown keys refused)."""

    return lattice_from_mapping(dict(mapping))


def lattice_mapping(lattice) -> dict[str, Any]:
    """The identity of a lattice: its name and every parameter (``Lattice.to_mapping``)."""
    return dict(lattice.to_mapping())


def lattice_label(lattice) -> str:
    return str(lattice.label)


def cube_lattice(attrs: Mapping[str, Any], source: str = "the cube"):
    """The lattice a cube was built on, from its global attributes: the mapping stored as
    JSON in ``atlas_lattice`` where the cube has it, else the ``lattice`` table of its stored
    configuration (``atlas_config``); a cube with neither is from before the lattice was an
    input: Slepyan's chain. (``atlas.cubes.io.stored_lattice`` reads the same record of an
    opened Dataset; this reads the attributes of a file opened without xarray.)"""

    try:
        if "atlas_lattice" in attrs:
            return lattice_from_json(str(attrs["atlas_lattice"]))
        mapping = json.loads(str(attrs.get("atlas_config", "{}"))).get("lattice")
        return default_lattice() if mapping is None else lattice_from_mapping(mapping)
    except (TypeError, ValueError, KeyError, AttributeError) as exc:
        raise ValueError(f"{source}: its lattice record is not a valid lattice: {exc}") from None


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
        mapping[key] = number  # the lattice validates and converts its own parameters
    return from_mapping(mapping)


def check_same(asked, found, source: str) -> None:
    """Refuse a lattice asked for that is not the lattice of ``source`` (a cube)."""
    if asked is not None and lattice_mapping(asked) != lattice_mapping(found):
        raise ValueError(
            f"{source} holds {lattice_label(found)}, not {lattice_label(asked)}: its answers are "
            f"about {lattice_label(found)}; ask for that lattice, or solve the other exactly "
            "(--exact)"
        )

"""A criterion is one object: no code outside ``atlas/criteria/`` asks for a built-in's name.

The simulator and the links reach a criterion through its hooks (``Criterion.kernel``,
``Criterion.link_demand``) and its declarations, never by comparing its name with a built-in's.
This walks the AST of every module of the package outside ``atlas/criteria/`` and of
``pipelines/`` and fails on any comparison (``==``, ``!=``, ``in``, ``not in``, ``is``) or
``match`` case with a built-in criterion's name as one of its operands (inside tuples, lists and
sets too). Configuration data that names criteria (the cases a pipeline runs) is not a
comparison and is allowed.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from atlas.criteria.registry import builtin_criteria

ROOT = Path(__file__).resolve().parents[1]
NAMES = frozenset(c.name for c in builtin_criteria())


def _sources():
    for top in ("atlas", "pipelines"):
        for path in sorted((ROOT / top).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            if not rel.startswith("atlas/criteria/"):
                yield rel, path


def _named(node) -> list[str]:
    return [
        sub.value
        for sub in ast.walk(node)
        if isinstance(sub, ast.Constant) and isinstance(sub.value, str) and sub.value in NAMES
    ]


def name_comparisons(source: str) -> list[tuple[int, str]]:
    """(line, name) of every comparison or match case against a built-in criterion's name."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Compare):
            out += [(node.lineno, n) for c in (node.left, *node.comparators) for n in _named(c)]
        elif isinstance(node, ast.match_case):
            out += [(node.pattern.lineno, n) for n in _named(node.pattern)]
    return out


def test_the_scan_finds_what_it_looks_for():
    # the scanner itself: each form it must catch, and configuration data it must not
    caught = name_comparisons(
        "a == 'brittle'\n"
        "b = c in ('x', 'incubation')\n"
        "if 'tuler_butcher' != d: pass\n"
        "match e:\n    case 'structural_temporal':\n        pass\n"
    )
    assert [n for _, n in caught] == [
        "brittle",
        "incubation",
        "tuler_butcher",
        "structural_temporal",
    ]
    assert name_comparisons("cases = [{'criterion': 'brittle'}]\nf('incubation')\n") == []
    assert {"brittle", "incubation", "tuler_butcher", "structural_temporal"} <= NAMES


@pytest.mark.parametrize("rel", [rel for rel, _ in _sources()])
def test_no_name_comparisons_outside_the_criteria(rel):
    found = name_comparisons((ROOT / rel).read_text())
    assert not found, f"{rel} compares against built-in criterion names: {found}"

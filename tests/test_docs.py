"""docs/API.md matches the code.

Every name of ``atlas.__all__`` has an entry (a bullet starting with the name in backticks)
whose signature equals ``inspect.signature`` (parameter names, kinds and defaults); every
documented name, dotted paths included, exists; a function documented as vectorised accepts an
array of speeds and one documented as "not vectorised" refuses it. Also: every CLI subcommand
and option has help text that shows its default.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import re
from pathlib import Path

import numpy as np
import pytest

import atlas
from atlas.cli import commands as cli

API_MD = Path(__file__).resolve().parents[1] / "docs" / "API.md"


def _entries() -> dict[str, str]:
    """name -> the whole bullet text, for every backticked `name(...)`/`name` in a bullet."""
    bullets, cur = [], None
    for line in API_MD.read_text().splitlines():
        if line.startswith("- "):
            cur = [line[2:]]
            bullets.append(cur)
        elif cur is not None and line.startswith("  "):
            cur.append(line.strip())
        else:
            cur = None
    out = {}
    for parts in bullets:
        text = " ".join(parts)
        spans = re.findall(r"`([^`]+)`", text)
        for i, span in enumerate(spans):
            m = re.match(r"([A-Za-z_][\w.]*)", span)
            if not m:
                continue
            name = m.group(1)
            # the bullet's first span is its entry; later spans count when they are dotted
            # atlas paths with a call (several functions documented in one bullet)
            if i == 0 or (name.startswith("atlas.") and "(" in span):
                out[span] = text
    return out


def _resolve(name: str):
    if not name.startswith("atlas."):
        return getattr(atlas, name)
    mod, _, attr = name.rpartition(".")
    return getattr(importlib.import_module(mod), attr)


def _split(span: str) -> tuple[str, str | None, str | None]:
    """(name, '(...)' or None, '= value' text or None) of an entry span."""
    name = re.match(r"[A-Za-z_][\w.]*", span).group(0)
    rest = span[len(name) :]
    if rest.startswith("("):
        depth = 0
        for j, ch in enumerate(rest):
            depth += {"(": 1, ")": -1}.get(ch, 0)
            if depth == 0:
                return name, rest[: j + 1], None
        raise AssertionError(f"unbalanced parentheses in {span!r}")
    if rest.startswith(" = "):
        return name, None, rest[3:]
    return name, None, None


def _documented_params(sig_text: str):
    text = re.sub(r"(,\s*)?\.\.\.", "", sig_text).replace("(, ", "(")
    text = re.sub(r",\s*\*\s*\)", ")", text)  # "*, ..." with nothing listed after the star
    fn = ast.parse(f"def f{text}: pass").body[0]
    a = fn.args
    out = []
    pos = a.posonlyargs + a.args
    defaults = [None] * (len(pos) - len(a.defaults)) + list(a.defaults)
    for arg, d in zip(pos, defaults, strict=True):
        out.append((arg.arg, "positional", d))
    if a.vararg:
        out.append((a.vararg.arg, "var", None))
    for arg, d in zip(a.kwonlyargs, a.kw_defaults, strict=True):
        out.append((arg.arg, "keyword", d))
    if a.kwarg:  # "**params": any further keywords (e.g. a criterion's parameters)
        out.append((a.kwarg.arg, "var_keyword", None))
    return out


def _real_default(obj, p: inspect.Parameter):
    """The default of parameter ``p``; a dataclass field's ``default_factory`` is called (its
    signature shows ``<factory>``), so `parameters={}` documents ``field(default_factory=dict)``."""
    if dataclasses.is_dataclass(obj) and repr(p.default) == "<factory>":
        field = next(f for f in dataclasses.fields(obj) if f.name == p.name)
        return field.default_factory()
    return p.default


def _value(node, namespace):
    try:
        return ast.literal_eval(node)
    except ValueError:
        return eval(compile(ast.Expression(node), "<doc>", "eval"), namespace)  # noqa: S307


def _check_signature(name: str, sig_text: str) -> None:
    obj = _resolve(name)
    real = inspect.signature(obj)
    doc = _documented_params(sig_text)
    params = list(real.parameters.values())
    if "..." in sig_text:  # an abridged entry: the listed parameters only, in order
        params = [p for p in params if p.name in {d[0] for d in doc}]
    kinds = {
        inspect.Parameter.POSITIONAL_OR_KEYWORD: "positional",
        inspect.Parameter.POSITIONAL_ONLY: "positional",
        inspect.Parameter.VAR_POSITIONAL: "var",
        inspect.Parameter.KEYWORD_ONLY: "keyword",
        inspect.Parameter.VAR_KEYWORD: "var_keyword",
    }
    assert [d[0] for d in doc] == [p.name for p in params], f"{name}: parameter names"
    module = importlib.import_module(getattr(obj, "__module__", "atlas"))
    for (pname, kind, default), p in zip(doc, params, strict=True):
        assert kind == kinds[p.kind], f"{name}({pname}): documented {kind}, is {p.kind}"
        if default is None:
            assert p.default is inspect.Parameter.empty, f"{name}({pname}) has a default"
        else:
            doc_default, real_default = _value(default, vars(module)), _real_default(obj, p)
            same = doc_default == real_default or (  # a NaN default ("not computed yet")
                isinstance(doc_default, float)
                and isinstance(real_default, float)
                and doc_default != doc_default
                and real_default != real_default
            )
            assert same, f"{name}({pname}) default"


ENTRIES = _entries()


def test_every_public_name_is_documented():
    names = {_split(s)[0] for s in ENTRIES}
    missing = sorted(set(atlas.__all__) - names)
    assert not missing, f"docs/API.md lacks {missing}"


def test_every_documented_name_exists():
    for span in ENTRIES:
        name = _split(span)[0]
        try:
            _resolve(name)
        except (AttributeError, ImportError) as exc:
            raise AssertionError(f"docs/API.md documents {name!r}, which does not exist") from exc


@pytest.mark.parametrize("span", sorted(ENTRIES))
def test_documented_signatures_are_the_real_ones(span):
    name, sig, value = _split(span)
    obj = _resolve(name)
    if sig is not None:
        _check_signature(name, sig)
    elif value is not None:
        assert ast.literal_eval(value) == obj, f"{name} = {value}"
    elif inspect.isfunction(obj):
        params = inspect.signature(obj).parameters
        assert not params, f"{name} takes arguments: document its signature"


def test_functions_of_v_are_vectorised_as_documented():
    v = np.array([0.3, 0.5])
    for span, text in ENTRIES.items():
        name, sig, _ = _split(span)
        if name.startswith("atlas.") or sig is None or not re.match(r"\(v\b", sig):
            continue
        says_not = "not vectorised" in text
        says = "vectorised" in text and not says_not
        if not (says or says_not):
            continue
        f = getattr(atlas, name)
        extra = {
            "psi": (1.0,),
            "incubation_admissible": (1.0,),
            "incubation_opening": (1.0,),
            "incubation_force": (1.0,),
            "lambda_": (0.1,),
            "tuler_butcher_admissible": (0.1,),
            "tuler_butcher_opening": (0.1,),
            "tuler_butcher_force": (0.1,),
            "profile": ([0.0],),
            "profile_integral": ([0.0],),
            "profile_summary": ([0.0],),
            "displacement": ([0.0], "u"),
        }.get(name, ())
        if says:
            out = f(v, *extra)
            first = out[0] if isinstance(out, tuple) else out
            first = first["w"] if isinstance(first, dict) else first
            assert len(first) == 2, f"{name} is documented vectorised"
        else:
            with pytest.raises(ValueError, match=r"\bv\b"):
                f(v, *extra)


# ---- the command line: every subcommand and option explains itself with its default -------
def _parsers(parser, label="atlas"):
    import argparse

    yield label, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for choice in action._choices_actions:  # the subcommand list of `atlas --help`
                assert choice.help, f"subcommand {choice.dest} has no help text"
            for name, sub in action.choices.items():
                yield from _parsers(sub, f"{label} {name}")


def test_every_cli_option_has_help_with_its_default():
    import argparse

    seen = 0
    for label, parser in _parsers(cli._parser()):
        shows_defaults = issubclass(parser.formatter_class, argparse.ArgumentDefaultsHelpFormatter)
        text = " ".join(parser.format_help().split())
        for action in parser._actions:
            if isinstance(
                action, argparse._HelpAction | argparse._VersionAction | argparse._SubParsersAction
            ):
                continue
            seen += 1
            name = "/".join(action.option_strings) or action.dest
            assert action.help, f"{label} {name} has no help text"
            if not action.option_strings:
                continue  # positionals are required
            assert shows_defaults or "%(default)" in action.help, f"{label} {name}"
            help_text = " ".join(parser._get_formatter()._expand_help(action).split())
            if action.required:  # no default to show (atlas query --v): it says so
                assert help_text.endswith("(required)") and help_text in text, f"{label} {name}"
                continue
            # the rendered help states it: "(default: outputs)", "(default: none)", "off"
            default = (
                "off"
                if action.nargs == 0
                else "none"
                if action.default is None
                else str(action.default)
            )
            assert f"(default: {default})" in help_text and help_text in text, (
                f"{label} {name}: default not shown"
            )
    assert seen > 20


def test_help_output_renders_defaults(capsys):
    with pytest.raises(SystemExit):
        cli.main(["run", "--help"])
    text = capsys.readouterr().out
    assert "(default: outputs)" in text and "--figures" in text

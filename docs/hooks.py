"""mkdocs hooks: the pages generated from the code, so that they cannot go stale.

- ``cube_schema.md``: every cube the atlas writes, its coordinates and variables with their
  dimensions and CF attributes, from the metadata table ``atlas.cubes.schema``;
- ``reference/<layer>.md``: the API reference of each layer of the package (every public
  module, rendered by mkdocstrings from its docstrings), found by walking the package;
- ``tutorial.md``: the tutorial notebook ``docs/tutorial.ipynb`` as a page (markdown cells as
  text, code cells as code; the notebook itself is run by ``tests/test_tutorial.py``);
- ``changelog.md`` and ``contributing.md``: the repository's CHANGELOG.md and CONTRIBUTING.md.

Registered in ``mkdocs.yml`` (``hooks:``); ``make docs`` builds the site with ``--strict``.
"""

from __future__ import annotations

import importlib
import json
import pkgutil
import re
from pathlib import Path

import griffe
from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[1]

#: the layers, top to bottom as in docs/architecture.md, with one line each for the reference
LAYERS = {
    "atlas.cli": "The `atlas` command.",
    "atlas.pipeline": "Configuration, runner and stages of the batch pipeline.",
    "atlas.plotting": "Figures drawn from the cubes.",
    "atlas.analysis": "Questions to the atlas: point queries and fits to measured data.",
    "atlas.cubes": "The cube schema (CF metadata) and the one path to NetCDF.",
    "atlas.simulation": "The time-domain chain: settings, model, kernels, engines, campaigns.",
    "atlas.links": "Horizontal links: the link strength a steady state needs.",
    "atlas.criteria": "Fracture criteria: the interface, the registry and the built-ins.",
    "atlas.steady": "Steady state: profile, energy release, load cases, samples.",
    "atlas.solver": "The Wiener-Hopf solver in named steps.",
    "atlas.lattices": "Lattices: the kernel objects and their roots.",
    "atlas.core": "Validation, errors, files, version and executors.",
}


def _modules(package: str) -> list[str]:
    """The public modules of ``package`` (names without a leading underscore), sorted."""
    pkg = importlib.import_module(package)
    out = []
    for info in pkgutil.walk_packages(pkg.__path__, prefix=f"{package}."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        out.append(info.name)
    return sorted(out)


def reference_page(layer: str) -> str:
    """The reference page of one layer: its package docstring, then each public module."""
    lines = [f"# `{layer}`", "", LAYERS[layer], ""]
    lines += [f"::: {layer}", "    options:", "      members: false", ""]
    for module in _modules(layer):
        lines += [f"::: {module}", "    options:", "      heading_level: 2", ""]
    return "\n".join(lines)


#: the metadata keys with a column of their own on the cube schema page
_SHOWN = ("long_name", "description", "kind", "units")


def _cell(text: str) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def cube_schema_page() -> str:
    """Every cube kind: its coordinates and variables with dims, units and CF text."""
    from atlas.cubes import schema as md

    stages = [*md.stage_names(md.stage_criteria_default()), *md.TIME_DOMAIN_STAGES]
    out = [
        "# Cube schema",
        "",
        "Generated from the metadata table `atlas.cubes.schema` when the site is built, so it",
        "is the table the stages write with. Every cube is a CF-"
        f"{md.CONVENTIONS.removeprefix('CF-')} NetCDF file.",
        "",
        f"**Units.** {md.UNIT_SYSTEM}. Masks are int8 with `flag_values = 0, 1` and",
        f'`flag_meanings = "{md.FLAG_MEANINGS}"`.',
        "",
        f"**Interval lists.** {md.INTERVALS_LAYOUT}",
        "",
        f"**References** (every cube's `references` attribute): {md.REFERENCES}.",
        "",
        "The criterion cubes and `admissibility.nc` follow from the criteria's declarations",
        "(`atlas.cubes.schema.stage_tables`); the tables below are those of the default",
        "configuration's criteria. `simulation.nc` (`make verify`) and `regimes.nc`",
        "(`make regimes`) come from the time-domain campaigns.",
        "",
    ]
    for stage in stages:
        tables = md.stage_tables(stage)
        out += [f"## `{stage}.nc`", "", "| name | dims | kind | units | long_name | description |"]
        out += ["| --- | --- | --- | --- | --- | --- |"]
        rows = [*tables.coords.items(), *tables.variables.items()]
        for name, dims in rows:
            entry = tables.entries.get(name, {})
            # any further attribute of the table (a scale, a standard_name, ...) is shown too
            more = "; ".join(
                f"`{k} = {_cell(v)}`"
                for k, v in entry.items()
                if k not in _SHOWN and v is not None and str(v) != ""
            )
            description = _cell(entry.get("description", "")) + (f" ({more})" if more else "")
            out.append(
                f"| `{name}` | ({', '.join(dims)}) | {entry.get('kind', '')} | "
                f"{entry.get('units', '')} | {_cell(entry.get('long_name', ''))} | "
                f"{description} |"
            )
        out.append("")
    return "\n".join(out)


def notebook_page(path: Path) -> str:
    """A notebook as markdown: markdown cells verbatim, code cells as Python blocks."""
    nb = json.loads(path.read_text())
    out = [
        "<!-- generated from docs/tutorial.ipynb by docs/hooks.py -->",
        "",
    ]
    for cell in nb["cells"]:
        source = "".join(cell["source"]).rstrip()
        if cell["cell_type"] == "markdown":
            out += [source, ""]
        elif cell["cell_type"] == "code" and source:
            out += ["```python", source, "```", ""]
    return "\n".join(out)


def _rewrite_repo_links(text: str) -> str:
    """Links of the root Markdown files into docs/ point at the site's pages."""
    return text.replace("](docs/", "](")


def on_files(files, config):
    """Add the generated pages to the site."""
    docs = Path(config["docs_dir"])
    pages = {
        "cube_schema.md": cube_schema_page(),
        "tutorial.md": notebook_page(docs / "tutorial.ipynb"),
        "changelog.md": _rewrite_repo_links((ROOT / "CHANGELOG.md").read_text()),
        "contributing.md": _rewrite_repo_links((ROOT / "CONTRIBUTING.md").read_text()),
    }
    for layer in LAYERS:
        pages[f"reference/{layer}.md"] = reference_page(layer)
    for uri, content in pages.items():
        files.append(File.generated(config, uri, content=content))
    return files


class EscapeMathLinks(griffe.Extension):
    """A griffe extension: docstrings write jumps as ``[u''](0)`` and products as
    ``[a]·[b]``, which Markdown would read as links; escape the brackets' link syntax so the
    reference shows the formula as written."""

    def on_instance(self, *, obj, **kwargs) -> None:
        if obj.docstring is not None:
            text = obj.docstring.value
            obj.docstring.value = re.sub(r"\](\s?)([(\[])", r"]\1\\\2", text)

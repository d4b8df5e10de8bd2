"""The documentation site builds, strictly and offline.

``make docs`` runs ``mkdocs build --strict``: a broken link, a page left out of the navigation
or an unresolved reference in the API pages fails it. This test runs the same build into a
temporary folder (no network: the theme's fonts are off and no plugin fetches anything), then
checks what the generated pages say against the code they are generated from.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from atlas.cubes import schema as md

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    r = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={"NO_MKDOCS_2_WARNING": "1", "PATH": str(Path(sys.executable).parent)},
        timeout=300,
    )
    warnings = [line for line in r.stderr.splitlines() if "WARNING" in line]
    assert r.returncode == 0, "mkdocs build --strict failed:\n" + "\n".join(warnings or [r.stderr])
    return out


def _text(page: Path) -> str:
    """The visible text of a built page (tags dropped, whitespace collapsed)."""
    return " ".join(re.sub(r"<[^>]+>", " ", page.read_text()).split())


def test_every_page_of_the_navigation_is_built(site):
    for page in [
        "getting_started",
        "tutorial",
        "criteria",
        "lattices",
        "cube_schema",
        "bad_input",
        "physics",
        "science",
        "performance",
        "accuracy",
        "architecture",
        "changelog",
    ]:
        assert (site / page / "index.html").is_file(), page


def test_the_cube_schema_page_lists_every_variable_of_every_cube(site):
    text = (site / "cube_schema" / "index.html").read_text()
    stages = [*md.stage_names(md.stage_criteria_default()), *md.TIME_DOMAIN_STAGES]
    assert len(stages) >= 8  # profiles, 4 criteria, admissibility, simulation, regimes
    for stage in stages:
        tables = md.stage_tables(stage)
        assert f"{stage}.nc" in text, stage
        for name in [*tables.coords, *tables.variables]:
            assert f"<code>{name}</code>" in text, f"{stage}: {name}"


def test_the_api_reference_renders_the_docstrings(site):
    # one function per layer, its docstring's first words on its layer's page
    import atlas.criteria.registry
    import atlas.solver.wiener_hopf

    for layer, obj in [
        ("atlas.solver", atlas.solver.wiener_hopf.steady_state),
        ("atlas.criteria", atlas.criteria.registry.get_criterion),
    ]:
        first = " ".join(obj.__doc__.split()[:4])
        assert first in _text(site / "reference" / layer / "index.html"), layer


def test_the_tutorial_page_carries_every_cell_of_the_notebook(site):
    import json

    nb = json.loads((ROOT / "docs" / "tutorial.ipynb").read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code" and "".join(c["source"]).strip()]
    headings = [
        line.lstrip("#").strip()
        for c in nb["cells"]
        if c["cell_type"] == "markdown"
        for line in "".join(c["source"]).splitlines()
        if line.startswith("## ")
    ]
    assert len(code) >= 6 and len(headings) >= 6
    html = (site / "tutorial" / "index.html").read_text()
    assert html.count("<pre") == len(code)  # one highlighted block per code cell
    text = _text(site / "tutorial" / "index.html")
    for heading in headings:
        assert heading in text, heading


def test_every_layer_of_the_package_has_a_reference_page():
    """A new subpackage gets its page: add it to LAYERS in docs/hooks.py and to the API
    section of mkdocs.yml."""
    import importlib.util
    import pkgutil

    import atlas

    spec = importlib.util.spec_from_file_location("docs_hooks", ROOT / "docs" / "hooks.py")
    hooks = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hooks)
    packages = {
        f"atlas.{m.name}"
        for m in pkgutil.iter_modules(atlas.__path__)
        if m.ispkg and not m.name.startswith("_") and m.name != "configs"
    }
    assert packages == set(hooks.LAYERS)
    nav = (ROOT / "mkdocs.yml").read_text()
    for layer in hooks.LAYERS:
        assert f"reference/{layer}.md" in nav, layer

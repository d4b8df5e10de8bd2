"""The start-up of the package and the command line: ``import atlas`` and ``atlas --version``
load none of the heavy libraries (numba, SciPy, xarray, dask, matplotlib, netCDF4), and the
flat API that ``atlas/__init__.py`` loads on first use is exactly the objects of its modules.

(How long the start-up takes is measured by ``make bench``, figure ``cli_startup``.)
"""

from __future__ import annotations

import importlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

import atlas

HEAVY = ("numba", "scipy", "xarray", "dask", "distributed", "matplotlib", "netCDF4", "pandas")


def _imported_by(code: str) -> list[str]:
    """The heavy libraries a fresh interpreter has imported after running ``code``."""
    probe = (
        f"{code}\nimport json, sys\nprint(json.dumps(sorted(set({HEAVY!r}) & set(sys.modules))))"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, cwd="/"
    )
    return json.loads(out.stdout.splitlines()[-1])


def test_import_atlas_loads_no_heavy_library():
    assert _imported_by("import atlas") == []


def test_the_command_line_starts_without_heavy_libraries():
    # what `atlas --version` runs: the entry point's module, then the version
    code = "from atlas.cli import main\nimport contextlib, io\n"
    code += "with contextlib.suppress(SystemExit), contextlib.redirect_stdout(io.StringIO()):\n"
    code += "    main(['--version'])"
    assert _imported_by(code) == []
    exe = Path(sys.executable).parent / "atlas"
    out = subprocess.run([str(exe), "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == f"atlas {atlas.__version__}"


def test_the_flat_api_is_its_modules_objects():
    names = set(atlas.__all__) - {"__version__"}
    assert names == set(atlas._MODULE_OF)  # one table: every export, nothing else
    for name in sorted(names):
        module = importlib.import_module(atlas._MODULE_OF[name])
        assert getattr(atlas, name) is getattr(module, name), name
    assert names <= set(dir(atlas))
    from atlas import profile  # the from-import form goes through the same look-up

    assert profile is importlib.import_module("atlas.steady.profile").profile


def test_an_unknown_name_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        atlas.nonsense  # noqa: B018
    assert not hasattr(atlas, "nonsense")


def test_an_exact_query_without_cubes_reads_no_cube_library(tmp_path):
    # `atlas query --exact` beside no cube (an empty cube directory) solves and answers: it
    # needs the solver (numba, SciPy) but not xarray, pandas, dask or netCDF4, whose imports
    # were most of its start-up before
    code = (
        "import atlas\n"
        f"r = atlas.query(0.3, 'incubation', exact=True, cube_dir={str(tmp_path)!r}, tau=1.0)\n"
        "assert r.source == 'exact' and r.admissible"
    )
    assert set(_imported_by(code)) & {"xarray", "pandas", "dask", "distributed", "netCDF4"} == set()

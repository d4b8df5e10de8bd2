"""The tutorial notebook runs, top to bottom, on the quick configuration.

``docs/tutorial.ipynb`` is executed in a fresh kernel (nbclient) inside a temporary folder, so
its quick atlas is written there. A cell that raises fails the test with the cell's error; the
notebook's own assertions check the numbers its text quotes (Psi(0.3; tau = 1), tau*(0.2), the
fitted tau and u_s, the simulated speed). Budget: under 60 s on 2 cores.
"""

from __future__ import annotations

import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

NOTEBOOK = Path(__file__).resolve().parents[1] / "docs" / "tutorial.ipynb"


def test_the_tutorial_runs_and_its_numbers_hold(tmp_path, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("MPLCONFIGDIR", str(tmp_path / "mpl"))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert not any(c.get("outputs") for c in nb.cells if c.cell_type == "code"), (
        "docs/tutorial.ipynb is stored with outputs: clear them before committing"
    )
    client = NotebookClient(
        nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    start = time.perf_counter()
    try:
        client.execute()
    except CellExecutionError as exc:  # the failing cell and its traceback, without the noise
        raise AssertionError(f"a cell of docs/tutorial.ipynb failed:\n{exc}") from None
    elapsed = time.perf_counter() - start
    assert sorted(p.name for p in (tmp_path / "tutorial_outputs").glob("*.nc")) == [
        "admissibility.nc",
        "generalised_tuler_butcher.nc",
        "incubation.nc",
        "profiles.nc",
        "structural_temporal.nc",
        "tuler_butcher.nc",
    ]
    print(f"tutorial executed in {elapsed:.1f} s")

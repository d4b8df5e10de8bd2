"""The overlapped `atlas run`: what it changes must change no number.

- chunk rows reach the local worker processes through shared files (``SharedArrays``) with the
  same values as the pickled path;
- the chunks start in chunk order (``chunk_keys``: dask runs the greatest key first), one per
  dispatch;
- the generalised TB's crossing cells found by two searchsorted calls are exactly the cells of
  the levels x cells table they replace, in the same order (so the sums are the same numbers);
- ``save_figure`` lays a figure out once: the PNG is byte-identical to a plain save, the PDF
  to a save with matplotlib's "none" layout placeholder while drawing once instead of twice,
  and the layout engine is restored;
- ``atlas run --figures --processes 2`` (figures drawn by the worker pool while the stages
  go on) writes the same figure files and index as ``atlas figures`` after the cubes.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from atlas.core import parallel


def test_shared_rows_give_the_pickled_results(monkeypatch):
    """processes=2 with the rows in shared files (threshold 0) and pickled (threshold inf),
    and the serial run: identical arrays (the function is pure; only the transport differs)."""
    rng = np.random.default_rng(7)
    v = np.linspace(0.1, 0.9, 37)
    w = rng.normal(size=(37, 300))

    def run(threshold, **how):
        monkeypatch.setattr(parallel, "SHARED_MIN_BYTES", threshold)
        with parallel.executor(**how) as ex:
            return parallel.map_speeds(ex, _chunk, 5, (v, w), (2.0,), desc="t")

    shared = run(0, processes=2)
    pickled = run(float("inf"), processes=2)
    serial = run(0, serial=True)
    for out in (shared, pickled):
        assert set(out) == {"v", "s"}
        for key in out:
            assert np.array_equal(out[key], serial[key])
    assert np.array_equal(serial["s"], 2.0 * w.sum(axis=1))


def _chunk(v, w, scale):
    """A chunk function with an exact answer: per speed, scale * sum of its row."""
    return {"v": v, "s": scale * w.sum(axis=1)}


@pytest.mark.parametrize("how", ["memfd", "files"])
def test_shared_rows_are_released(monkeypatch, how):
    """The rows exist while the map runs (readable as the workers read them) and are gone
    after it: the anonymous memory files are closed, the fallback's run directory removed;
    with memfd nothing was ever named in /dev/shm."""
    import os

    monkeypatch.setenv("ATLAS_SHARED_ROWS", how)
    shm_before = set(os.listdir("/dev/shm")) if os.path.isdir("/dev/shm") else set()
    block = parallel.SharedArrays([np.arange(10.0), np.ones((3, 4))])
    with block:
        token, *paths = block.handle
        assert all(os.path.isfile(p) for p in paths)
        assert np.array_equal(np.load(paths[1], mmap_mode="r"), np.ones((3, 4)))
        if how == "memfd":
            assert all(p.startswith(f"/proc/{os.getpid()}/fd/") for p in paths)
            assert set(os.listdir("/dev/shm")) == shm_before
        else:
            assert os.path.basename(os.path.dirname(paths[0])).startswith(
                f"atlas-run-{os.getpid()}-{token}"
            )
    assert not any(os.path.exists(p) for p in paths)
    if how == "files":
        assert not os.path.exists(os.path.dirname(paths[0]))


def test_stale_run_directories_are_swept(tmp_path):
    """A run directory whose pid is dead is removed; one of a live process (this one, or
    another live pid) is kept; other names are left alone."""
    import subprocess
    import sys

    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    )
    dead_pid = int(dead.stdout)
    stale = tmp_path / f"atlas-run-{dead_pid}-abc"
    mine = tmp_path / f"atlas-run-{os.getpid()}-def"
    parent = tmp_path / f"atlas-run-{os.getppid()}-ghi"
    other = tmp_path / "atlas-other"
    for d in (stale, mine, parent, other):
        d.mkdir()
        (d / "0.npy").write_bytes(b"x")
    removed = parallel.sweep_stale_run_dirs(str(tmp_path))
    assert removed == [str(stale)]
    assert not stale.exists() and mine.exists() and parent.exists() and other.exists()


@pytest.mark.parametrize("n", [1, 2, 9, 10, 11, 31, 100])
def test_chunks_start_in_chunk_order(n):
    """dask's order of independent tasks (the local schedulers follow it) runs chunk 0 first
    and the last chunk last: the expensive low speeds start at once (longest first)."""
    import dask
    from dask.order import order

    keys = parallel.chunk_keys(n)
    assert len(set(keys)) == n
    tasks = [dask.delayed(abs, pure=True)(i, dask_key_name=k) for i, k in enumerate(keys)]
    graph = dict(dask.delayed(tuple)(tasks).__dask_graph__())
    rank = order(graph)
    started = sorted(keys, key=lambda k: rank[k])
    assert started == keys


def test_one_chunk_per_dispatch(monkeypatch):
    """The local multiprocessing scheduler is asked for one chunk per dispatch (chunksize 1):
    dask's default batches of six left a worker idle at the end of a stage."""
    seen = {}
    import dask

    real = dask.compute

    def spy(*args, **kwargs):
        seen.update(kwargs)
        return real(*args, **kwargs)

    monkeypatch.setattr(dask, "compute", spy)
    with parallel.executor(processes=2) as ex:
        parallel.map_speeds(ex, _chunk, 3, (np.arange(7.0), np.ones((7, 2))), (1.0,), desc="t")
    assert seen.get("chunksize") == 1 and seen.get("pool") is not None


def test_save_figure_lays_out_once_and_restores_the_engine(tmp_path, monkeypatch):
    """PNG bytes equal a plain savefig of the same figure (the first save lays it out as
    before); the PDF is written with the layout engine off; afterwards the engine is back."""
    from matplotlib.figure import Figure

    from atlas.plotting.style import (
        PDF_METADATA,
        PNG_METADATA,
        _lean_pdf_fonts,
        figure_style,
        save_figure,
    )

    def figure():
        with figure_style():
            fig = Figure(figsize=(3.4, 2.5), layout="constrained")
            ax = fig.subplots()
            ax.plot([0, 1, 2], [1, 0, 2], label="$u/u_0$")
            ax.set_xlabel("crack speed $v/v_c$")
            ax.legend()
        return fig

    fig = figure()
    engine = fig.get_layout_engine()
    draws = []
    original_draw = Figure.draw
    monkeypatch.setattr(
        Figure, "draw", lambda self, r: (draws.append(type(r).__name__), original_draw(self, r))[1]
    )
    paths = save_figure(fig, tmp_path / "a")
    monkeypatch.setattr(Figure, "draw", original_draw)
    assert [p.suffix for p in paths] == [".png", ".pdf"]
    assert fig.get_layout_engine() is engine
    # the PNG: matplotlib's invisible layout draw, then the real one; the PDF: one draw (with
    # matplotlib's "none" placeholder engine it would draw twice too)
    assert draws == ["RendererAgg", "RendererAgg", "MixedModeRenderer"], draws
    plain = figure()
    with figure_style():
        plain.savefig(tmp_path / "b.png", format="png", metadata=PNG_METADATA, dpi=300)
        plain.set_layout_engine("none")
        with _lean_pdf_fonts():
            plain.savefig(tmp_path / "b.pdf", format="pdf", metadata=PDF_METADATA, dpi=300)
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    # the same positions as matplotlib's own "layout off" route: identical PDF bytes
    assert (tmp_path / "a.pdf").read_bytes() == (tmp_path / "b.pdf").read_bytes()
    with pytest.raises(ValueError, match="formats must be among"):
        save_figure(fig, tmp_path / "c", formats=("svg",))
    assert not (tmp_path / "c.png").exists()


def test_overlapped_figures_equal_the_figures_stage(tmp_path):
    """`atlas run --figures --processes 2` on the quick configuration, then `atlas figures`
    on its cubes into another folder: every PNG byte-identical, the same index.md."""
    import shutil

    from atlas.cli import commands as cli

    out = tmp_path / "run"
    assert (
        cli.main(
            ["run", "--config", "quick", "--output-dir", str(out), "--processes", "2", "--figures"]
        )
        == 0
    )
    again = tmp_path / "again"
    again.mkdir()
    for cube in out.glob("*.nc"):
        shutil.copy(cube, again / cube.name)
    assert cli.main(["figures", "--output-dir", str(again)]) == 0
    first = sorted(p.name for p in (out / "figures").iterdir())
    second = sorted(p.name for p in (again / "figures").iterdir())
    assert first == second and "index.md" in first
    assert len([n for n in first if n.endswith(".png")]) >= 10
    for name in first:
        if name.endswith(".png") or name == "index.md":
            assert (out / "figures" / name).read_bytes() == (
                again / "figures" / name
            ).read_bytes(), name

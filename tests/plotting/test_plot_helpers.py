"""Drawing helpers of atlas/plotting/style.py: on custom grids no curve is
drawn twice, no legend entry names something not drawn, contour labels stay inside the axes
and every colour of a map has a key."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import xarray as xr  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from atlas.cubes.io import read_cube  # noqa: E402
from atlas.plotting import criteria, maps  # noqa: E402
from atlas.plotting import style as st  # noqa: E402
from tests.pipeline.test_pipeline import tiny_atlas  # noqa: E402


def _ax():
    return Figure().subplots()


def test_only_drawn_artists_reach_the_legend():
    ax = _ax()
    ax.plot([0, 1], [0, 1], label="drawn")
    ax.plot([0, 1], [np.nan, np.nan], label="all NaN")
    ax.plot([], [], label="empty")
    ax.plot([0, 1, 2], [1.0, np.nan, 2.0], label="isolated points, no marker")
    ax.plot([0.5], [0.5], "o", label="one marker")
    ax.plot([0, 1], [1, 0], label="drawn")  # the same label twice: listed once
    ax.fill_between([0.0, 1.0], [0.0, 0.0], [1.0, 1.0], label="area")
    handles, labels = st.drawn_handles(ax)
    assert labels == ["drawn", "one marker", "area"]
    assert len(handles) == 3


def test_no_legend_when_nothing_labelled_was_drawn():
    ax = _ax()
    ax.plot([], [], label="nothing")
    assert st.legend_drawn(ax) is None and ax.get_legend() is None
    leg = st.legend_drawn(ax, extra=st.color_key({"admissible": "#f0a3ad"}))
    assert [t.get_text() for t in leg.get_texts()] == ["admissible"]


@pytest.mark.parametrize("logy", [False, True])
def test_contour_labels_lie_inside_the_axes(logy):
    fig = Figure(figsize=(3.4, 2.7))
    ax = fig.subplots()
    v = np.linspace(0.05, 0.95, 19)
    p = np.linspace(0.05, 1.0, 20)
    # force-like field diverging at v -> 1, levels crossing the top and bottom edges
    F = (1.0 / (1.0 - v))[None, :] / np.sqrt(p)[:, None]
    cs = ax.contour(v, p, F, levels=[2, 4, 6, 8, 12])
    if logy:
        ax.set_yscale("log")
    ax.set_xlim(v[0], v[-1])
    ax.set_ylim(p[0], p[-1])
    margin = 0.06
    texts = st.contour_labels_inside(ax, cs, margin=margin, fontsize=5, fmt="%g")
    assert len(texts) == 5  # every level crosses the inner box, so each gets one label
    to_axes = ax.transData + ax.transAxes.inverted()
    for t in texts:
        x, y = to_axes.transform(t.get_position())
        # the label centre is on the contour inside the margin (clabel snaps to the line)
        assert margin - 0.02 < x < 1 - margin + 0.02 and margin - 0.02 < y < 1 - margin + 0.02


def _tb_cube(mask, d_star):
    v = np.linspace(0.05, 0.95, 19)
    D = np.linspace(0.05, 1.0, 20)
    force = (1.0 / (1.0 - v))[:, None, None] / np.sqrt(D)[None, :, None] * np.ones((1, 1, 1))
    return xr.Dataset(
        {
            "admissible": (("v", "D"), mask(v[:, None], D[None, :]).astype(np.int8)),
            "force": (("v", "D", "load"), force),
            "D_star": (("v",), d_star(v)),
        },
        coords={"v": v, "D": D, "load": ["remote_point_force"]},
    )


def _legend_texts(fig):
    leg = fig.axes[0].get_legend()
    return [t.get_text() for t in leg.get_texts()]


def test_the_map_keys_every_colour_and_lists_the_boundary_only_where_drawn():
    # every speed admissible on the grid, D* below the grid: no boundary line, one colour
    cube = _tb_cube(
        lambda v, D: np.ones(np.broadcast(v, D).shape, bool), lambda v: np.full(v.shape, 0.01)
    )
    assert _legend_texts(maps.fig_map_tuler_butcher(cube)) == ["admissible"]
    # a boundary crossing the grid: drawn and listed, with both colours keyed
    cube = _tb_cube(lambda v, D: D >= 0.5 * (1 - v), lambda v: 0.5 * (1 - v))
    assert _legend_texts(maps.fig_map_tuler_butcher(cube)) == [
        r"$D^*(v)$",
        "admissible",
        "not admissible",
    ]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out, _ = tiny_atlas(tmp_path_factory.getbasetemp() / "tiny")
    return {s: read_cube(out / f"{s}.nc", s) for s in ("profiles", "incubation", "tuler_butcher")}


def test_dipara_on_a_coarse_grid_draws_each_grid_speed_once(tiny):
    # the tiny grid's speeds are 0.2, 0.3, ...: the paper's 0.14 and 0.2 both select 0.2
    fig = criteria.fig_itdipara(tiny["profiles"], tiny["incubation"])
    ax = fig.axes[0]
    curves = [ln for ln in ax.get_lines() if ln.get_label().startswith("$v/v_c")]
    assert len(curves) == 1 and "0.2" in curves[0].get_label()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert len(labels) == len(set(labels))
    fig = criteria.fig_tbdipara(tiny["profiles"], tiny["tuler_butcher"], speeds=(0.2, 0.21, 0.3))
    curves = [ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("$v/v_c")]
    assert len(curves) == 2


def test_steady_figures_draw_each_selected_grid_speed_once(tiny, monkeypatch):
    from atlas.plotting import steady

    fig = steady.fig_dispb(tiny["profiles"], speeds=(0.2, 0.21, 0.3))
    curves = [ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("$v/v_c")]
    assert [c.get_label()[:12] for c in curves] == ["$v/v_c = 0.2", "$v/v_c = 0.3"]
    monkeypatch.setattr(steady, "DISPB_SPEEDS", (0.2, 0.22, 0.3))
    fig = steady.fig_err1(tiny["profiles"])
    marks = [ln for ln in fig.axes[0].get_lines() if ln.get_marker() == "o"]
    assert len(marks) == 2
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert len(labels) == len(set(labels)) == 3


def test_a_curve_admissible_nowhere_is_drawn_thin_and_still_listed():
    ax = _ax()
    x = np.linspace(0.1, 0.9, 9)
    st.thick_thin(ax, x, x**2, np.zeros(9, bool), color="C1", label="never admissible")
    st.thick_thin(ax, x, x, np.ones(9, bool), color="C2", label="always admissible")
    handles, labels = st.drawn_handles(ax)
    assert labels == ["never admissible", "always admissible"]
    assert handles[0].get_linewidth() == 0.6 and handles[1].get_linewidth() == 1.6


def test_mask_blocks_cover_exactly_the_mesh_cells():
    """The rectangles of ``mask_blocks`` fill exactly the cells pcolormesh (nearest shading)
    fills: rebuilt on the cell grid they give the mask back, and runs repeated on consecutive
    rows are one rectangle. The grid is non-uniform so cell edges are the midpoints."""
    rng = np.random.default_rng(1)
    x = np.cumsum(rng.uniform(0.5, 1.5, 40))
    y = np.cumsum(rng.uniform(0.5, 1.5, 25))
    mask = rng.random((25, 40)) < 0.4
    mask[5:12, 10:30] = True  # a block spanning rows
    mask[5:12, [9, 30]] = False
    blocks = st.mask_blocks(mask, x, y)
    ex, ey = st.cell_edges(x), st.cell_edges(y)
    rebuilt = np.zeros_like(mask)
    for x0, y0, w, h in blocks:
        # each rectangle starts and ends on cell edges (exact: they are the edges)
        i0, i1 = np.searchsorted(ex, [x0, x0 + w])
        j0, j1 = np.searchsorted(ey, [y0, y0 + h])
        assert ex[i0] == x0 and ey[j0] == y0
        assert not rebuilt[j0:j1, i0:i1].any(), "rectangles never overlap"
        rebuilt[j0:j1, i0:i1] = True
    assert np.array_equal(rebuilt, mask)
    runs = sum(len(st.mask_runs(row, x)) for row in mask)
    assert len(blocks) < runs  # the 7-row block is one rectangle, not seven
    assert (ex[10], ey[5], ex[30] - ex[10], ey[12] - ey[5]) in blocks
    np.testing.assert_allclose(st.cell_edges(np.array([1.0, 2.0, 4.0])), [0.5, 1.5, 3.0, 5.0])
    assert st.mask_blocks(np.zeros((3, 2)), [0, 1], [0, 1, 2]) == []
    with pytest.raises(ValueError, match="shape"):
        st.mask_blocks(mask, y, x)


def test_map_mask_draws_the_mesh_pixels():
    """The map's mask (blocks of rectangles) renders the same pixels as the pcolormesh it
    replaces, on a linear and on a log parameter axis."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import ListedColormap

    v = np.round(np.arange(0.02, 0.98, 0.004), 3)
    p = np.round(np.arange(1, 61) * 0.02, 3)
    V, P = np.meshgrid(v, p)
    mask = (P < 0.8 * V + 0.1) | (np.sin(30 * V) > 0.8)
    colors = ("#c8c8c8", "#9ec3ec")

    def pixels(draw, log):
        fig = Figure(figsize=(3.4, 2.7))
        ax = fig.subplots()
        draw(ax)
        if log:
            ax.set_yscale("log")
        ax.set_xlim(v[0], v[-1])
        ax.set_ylim(p[0], p[-1])
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())

    def mesh(ax):
        cmap = ListedColormap(list(colors))
        ax.pcolormesh(v, p, mask.astype(float), cmap=cmap, vmin=0, vmax=1, shading="nearest")

    def blocks(ax):
        maps._draw_mask(ax, v, p, mask, *colors)

    for log in (False, True):
        a, b = pixels(mesh, log), pixels(blocks, log)
        # unantialiased fills at the same edges: identical pixels, up to a few edge pixels
        assert np.mean(np.any(a != b, axis=-1)) < 1e-4  # measured 0; one cell off: 7e-3


def test_finish_draws_unless_the_save_will():
    fig = Figure()
    ax = fig.subplots()
    ax.plot([0, 1], [0, 1])
    with st.drawn_when_saved():
        st.finish(fig)
    assert ax.xaxis.majorTicks[0].label1.get_text() == ""  # not drawn: no tick text yet
    st.finish(fig)
    assert any(t.label1.get_text() for t in ax.xaxis.majorTicks)  # drawn: ticks labelled


def test_mathtext_layouts_are_made_once_per_process_while_saving(tmp_path):
    """Inside ``_lasting_mathtext`` two parsers of one output type (two renderers, as two
    figures have) share each layout; the vector parser's layouts stay apart; outside it
    matplotlib's own method is back. A label saved twice, in two figures, gives the same PNG
    bytes (the layout reused is the layout made)."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.mathtext import MathTextParser

    original = MathTextParser.__dict__["_parse_cached"]
    prop = FontProperties(size=9)
    with st._lasting_mathtext():
        first = MathTextParser("agg").parse(r"$\tau v_c / a$", 300, prop)
        again = MathTextParser("agg").parse(r"$\tau v_c / a$", 300, prop.copy())
        vector = MathTextParser("path").parse(r"$\tau v_c / a$", 300, prop)
        assert again is first
        assert vector is not first and type(vector) is not type(first)
    assert MathTextParser.__dict__["_parse_cached"] is original
    assert MathTextParser("agg").parse(r"$\tau v_c / a$", 300, prop) is not first

    def saved(name):
        fig = Figure(figsize=(2, 1))
        fig.add_subplot().set_xlabel(r"$v\tau / a$")
        return st.save_figure(fig, tmp_path / name, formats=("png",))[0].read_bytes()

    assert saved("a") == saved("b")


def _child_reports(report) -> dict:
    """``report()`` evaluated in a forked child (sent back through a pipe)."""
    import json
    import os

    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: report and leave without running the parent's cleanup
        try:
            os.write(w, json.dumps(report()).encode())
        finally:
            os._exit(0)
    os.close(w)
    with os.fdopen(r, "rb") as f:
        out = f.read()
    os.waitpid(pid, 0)
    return json.loads(out)


def test_a_forked_child_makes_its_own_mathtext_layouts():
    """The layouts kept by ``_lasting_mathtext`` and by matplotlib's parse cache hold the
    parent's FT2Font objects, which read their font file through a descriptor the fork
    shares: a child starts with both caches empty, whether it is forked between saves or
    during one."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.mathtext import MathTextParser

    prop = FontProperties(size=9)

    def sizes():
        cached = MathTextParser.__dict__["_parse_cached"]
        theirs = cached.cache_info().currsize if hasattr(cached, "cache_info") else None
        return {"ours": len(st._MATH_PARSES), "theirs": theirs}

    MathTextParser("path").parse(r"$\Psi(v, \tau)$", 300, prop)  # matplotlib's cache
    with st._lasting_mathtext():
        MathTextParser("agg").parse(r"$\Lambda(v, D)$", 300, prop)  # ours
        parent = sizes()
        during = _child_reports(sizes)
    assert parent["ours"] >= 1  # there was something to forget
    assert during == {"ours": 0, "theirs": None}  # matplotlib's method is patched meanwhile
    assert sizes()["theirs"] >= 1
    assert _child_reports(sizes) == {"ours": 0, "theirs": 0}


def _mathtext_figure_png(stem: str) -> bytes:
    fig = Figure(figsize=(2, 2))
    ax = fig.add_subplot()
    for i in range(24):
        ax.text(0.02, i / 24, rf"$\Psi_{{{i}}} = \frac{{u_{i}}}{{\sqrt{{\eta^{i}}}}}$", fontsize=4)
    ax.set_xlabel(r"$v/v_c$")
    return st.save_figure(fig, stem, formats=("png",))[0].read_bytes()


def test_forked_workers_draw_the_parents_mathtext_figure_byte_for_byte(tmp_path):
    """Two forked workers saving a mathtext figure the parent saved before the fork get the
    parent's bytes, every time. With the parent's layouts kept in the children, their
    shared font-file offsets made 15 of 48 such saves fail (FreeType "invalid outline",
    "too many hints")."""
    import multiprocessing as mp

    parent = _mathtext_figure_png(str(tmp_path / "parent"))
    with mp.get_context("fork").Pool(2) as pool:
        saved = pool.map(_mathtext_figure_png, [str(tmp_path / f"w{i}") for i in range(6)], 1)
    assert all(png == parent for png in saved)

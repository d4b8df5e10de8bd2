"""Figure style, deterministic saving and small display helpers shared by every figure.

Nothing here computes physics: helpers select values from cubes (nearest grid point, with the
value actually used returned for the label) and turn 0/1 masks into drawable pieces.

Units: the unit system of the cubes (k = M = lattice spacing = v_c = 1); axis labels say what
each number is measured in, with the paper's symbols.
"""

from __future__ import annotations

import contextlib
import contextvars
import io
import os
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

import matplotlib as mpl
import matplotlib.style
import numpy as np
import xarray as xr

__all__ = [
    "COLUMN_WIDTH",
    "STYLE",
    "LABELS",
    "COLORS",
    "PNG_METADATA",
    "PDF_METADATA",
    "figure_style",
    "new_figure",
    "finish",
    "drawn_when_saved",
    "save_figure",
    "nearest",
    "nearest_values",
    "mask_runs",
    "mask_blocks",
    "cell_edges",
    "thick_thin",
    "fmt",
    "drawn_handles",
    "legend_drawn",
    "note_not_drawn",
    "color_key",
    "contour_labels_inside",
]

#: the paper's column width (two-column A4 article), inches
COLUMN_WIDTH = 3.4
STYLE = Path(__file__).with_name("atlas.mplstyle")

#: axis labels with the paper's symbols and the unit each number is measured in
LABELS = {
    "v": r"crack speed $v/v_c$",
    "eta": r"$\eta$ (lattice spacings)",
    "w": r"$u/u_0$",
    "u_us": r"$u/u_s$",
    "G0_G": r"$G_0/G$",
    "F_u0": r"$F/(k u_0)$",
    "F_us": r"$F/(k u_s)$",
    "tau": r"incubation time $\tau v_c$",
    "D": r"damage parameter $D v_c$",
    "Psi": r"$\Psi(v,\tau) = u_s/u_0$",
    "opening_tb": r"$u_0/u_s = 1/\Lambda(v,D)$",
    "amp": r"wave amplitude $A/u_0$",
}

#: the paper's caption of fig:admiss: grey not admissible, blue IT, red TB
COLORS = {
    "brittle": "#222222",
    "incubation": "#1f5fbf",
    "tuler_butcher": "#c8102e",
    "not_admissible": "#c8c8c8",
    # a band of the speed axis without a steady state: not "not admissible" (nothing to admit)
    "no_steady_state": "#e3cfa4",
    "threshold": "#777777",
}

# Deterministic bytes: no software version or timestamp in the files.
PNG_METADATA = {"Software": None}
PDF_METADATA = {"CreationDate": None, "Producer": None, "Creator": None}


@contextlib.contextmanager
def figure_style() -> Iterator[None]:
    """The package style (atlas.mplstyle) on top of matplotlib's defaults."""
    with mpl.rc_context():
        mpl.style.use(["default", str(STYLE)])
        yield


def new_figure(height: float = 2.5, width: float = COLUMN_WIDTH, **subplots_kw):
    """A figure at column width with ``plt.subplots``-like axes (call inside figure_style)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    axes = fig.subplots(**subplots_kw)
    return fig, axes


#: False while figures are made only to be saved by ``save_figure`` (``drawn_when_saved``)
_FINISH_DRAWS: contextvars.ContextVar[bool] = contextvars.ContextVar("finish_draws", default=True)


def finish(fig):
    """Lay out and draw once inside the style, so ticks and text take the package style.

    Matplotlib creates tick labels lazily at draw time; drawing here (still inside
    ``figure_style``) fixes their sizes even if the caller saves under another style. Inside
    ``drawn_when_saved`` it does nothing: ``save_figure`` lays out and draws in the style.
    """
    if _FINISH_DRAWS.get():
        fig.draw_without_rendering()
    return fig


@contextlib.contextmanager
def drawn_when_saved() -> Iterator[None]:
    """The figures made inside are saved by ``save_figure`` only, which lays them out and
    draws them inside the package style: ``finish`` skips its own layout and draw (a third of
    the time of a figure). Positions may differ from a finished figure's by a fraction of a
    pixel (the layout converges from another start)."""
    token = _FINISH_DRAWS.set(False)
    try:
        yield
    finally:
        _FINISH_DRAWS.reset(token)


#: OpenType layout tables: text shaping data (ligatures, kerning pairs, mark positioning) that
#: matplotlib has already applied when it places each glyph. A PDF viewer never reads them
#: from an embedded Type 42 font (the PDF gives every glyph's position), so the embedded
#: subsets leave them out: subsetting them was about a third of each PDF save.
PDF_SKIPPED_FONT_TABLES = ("GSUB", "GPOS", "GDEF", "BASE", "JSTF", "MATH")


#: embedded font subsets of this process: (font file, face, glyph indices) -> (the subset's
#: bytes, its glyph index map); the same glyphs of a font subset to the same bytes, so a later
#: figure (or a PDF saved twice) reuses them. About two in five subsets of the default
#: figures repeat one of an earlier figure in the same process. Bounded (``_SUBSETS_KEPT``).
_SUBSETS: dict = {}
_SUBSETS_KEPT = 128


class _SavedSubset:
    """A font subset already written out: ``font_as_file`` returns its bytes again."""

    def __init__(self, data: bytes) -> None:
        self.data = data

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        return None

    def close(self) -> None:
        return None


#: mathtext layouts of this process: (output type, text, dpi, font properties, antialiasing,
#: glyph loading flags) -> matplotlib's parse. matplotlib caches 50 per parser, and each
#: renderer has its own parser, so a label's layout is made again in every figure and format;
#: the default figures lay out 224 distinct ones 392 times. Bounded (``_MATH_PARSES_KEPT``).
_MATH_PARSES: dict = {}
_MATH_PARSES_KEPT = 2048


def _forget_fonts_after_fork() -> None:
    """In a forked child: drop the mathtext layouts made before the fork (``_MATH_PARSES``
    and matplotlib's own cache of them). A layout holds the FT2Font objects of its glyphs, and
    an FT2Font reads its font file lazily through a file descriptor that the fork shares: the
    children of one parent then share that file's offset, so a glyph loaded in two of them
    at once reads another glyph's bytes (FreeType's "invalid outline", "too many hints", or a
    wrong glyph). Measured before this hook: 15 of 48 saves of a mathtext figure failed in
    two forked workers after the parent had saved it once. matplotlib empties its font cache
    (``font_manager._get_font``) at a fork for the same reason; the child makes its fonts
    and layouts again."""
    _MATH_PARSES.clear()
    mathtext = sys.modules.get("matplotlib.mathtext")  # nothing to clear if never imported
    if mathtext is not None:
        parse = mathtext.MathTextParser.__dict__.get("_parse_cached")
        clear = getattr(parse, "cache_clear", None)  # patched by a save under way: its own
        if clear is not None:
            clear()


os.register_at_fork(after_in_child=_forget_fonts_after_fork)


@contextlib.contextmanager
def _lasting_mathtext() -> Iterator[None]:
    """While saving: each mathtext layout is made once per process (``_MATH_PARSES``), keyed
    by everything matplotlib's own cache keys it by except the parser object: the parse
    depends on the parser only through its output type. The same layouts, so the same
    files. Without matplotlib's cached parse method (another version), nothing changes."""
    from matplotlib.mathtext import MathTextParser

    original = MathTextParser.__dict__.get("_parse_cached")
    parse = getattr(original, "__wrapped__", None)
    if parse is None:
        yield
        return

    def parse_cached(self, s, dpi, prop, antialiased, load_glyph_flags):
        key = (self._output_type, s, dpi, prop, antialiased, load_glyph_flags)
        made = _MATH_PARSES.get(key)
        if made is None:
            if len(_MATH_PARSES) >= _MATH_PARSES_KEPT:
                _MATH_PARSES.clear()
            made = _MATH_PARSES[key] = parse(self, s, dpi, prop, antialiased, load_glyph_flags)
        return made

    parse_cached.cache_clear = getattr(original, "cache_clear", _MATH_PARSES.clear)  # a fork
    MathTextParser._parse_cached = parse_cached
    try:
        yield
    finally:
        MathTextParser._parse_cached = original


@contextlib.contextmanager
def _lean_pdf_fonts() -> Iterator[None]:
    """While saving: fontTools subsetting (matplotlib's Type 42 font embedding) drops the
    layout tables; glyph outlines, metrics, hinting, cmap and names are embedded as before,
    and the text stays text (matplotlib writes its own ToUnicode map). Each subset is made
    once per process (``_SUBSETS``): the embedded bytes are those the subsetter writes."""
    from fontTools import subset
    from matplotlib.backends import _backend_pdf_ps as pdf_ps

    original = subset.Options
    made, as_file = pdf_ps.get_glyphs_subset, pdf_ps.font_as_file

    class Options(original):
        def __init__(self, **kwargs):
            super().__init__(**kwargs)
            self.layout_features = []
            self.drop_tables = [*self.drop_tables, *PDF_SKIPPED_FONT_TABLES]

    def glyphs_subset(fontfile, glyphs):
        key = (str(fontfile.path), fontfile.face_index, frozenset(glyphs))
        if key not in _SUBSETS:
            with made(fontfile, glyphs) as res:
                data = as_file(res.font).getvalue()
                if len(_SUBSETS) >= _SUBSETS_KEPT:
                    _SUBSETS.clear()
                _SUBSETS[key] = (data, dict(res.glyph_index_map))
        data, index_map = _SUBSETS[key]
        return contextlib.nullcontext(pdf_ps.SubsetResults(_SavedSubset(data), dict(index_map)))

    def font_as_file(font):
        return io.BytesIO(font.data) if isinstance(font, _SavedSubset) else as_file(font)

    subset.Options = Options
    pdf_ps.get_glyphs_subset, pdf_ps.font_as_file = glyphs_subset, font_as_file
    try:
        yield
    finally:
        subset.Options = original
        pdf_ps.get_glyphs_subset, pdf_ps.font_as_file = made, as_file


def _layout_off(fig) -> None:
    """No layout engine at all (not matplotlib's "none" placeholder, which still makes every
    savefig draw the whole figure once, invisibly, before the real draw): the positions stay
    those of the last layout, and the next save draws once."""
    with mpl.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
        fig.set_layout_engine(None)


def save_figure(fig, stem: str | Path, *, formats: Sequence[str] = ("png", "pdf")) -> list[Path]:
    """Write ``stem.png`` / ``stem.pdf`` with fixed metadata (identical bytes on rerun).

    The first format's save lays the figure out (constrained layout at 300 dpi); the others
    keep those positions (no layout engine while they are written, restored after), instead of
    running the layout again, and draw the figure once instead of twice: together about half
    the drawing time of the later formats."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    for ext in formats:
        if ext not in ("png", "pdf"):
            raise ValueError(f"formats must be among ('png', 'pdf'), got {ext!r}")
    out = []
    engine = fig.get_layout_engine()
    try:
        with figure_style(), _lean_pdf_fonts(), _lasting_mathtext():
            for ext in formats:
                path = stem.with_suffix(f".{ext}")
                meta = {"png": PNG_METADATA, "pdf": PDF_METADATA}[ext]
                tmp = path.with_name(f".{path.name}.tmp")
                fig.savefig(tmp, format=ext, metadata=meta, dpi=300)
                tmp.replace(path)  # readers (make, viewers) never see a half-written figure
                out.append(path)
                if engine is not None:
                    _layout_off(fig)
    finally:
        if engine is not None:
            fig.set_layout_engine(engine)
    return out


def nearest(ds: xr.Dataset | xr.DataArray, **where: float):
    """``ds.sel(..., method="nearest")`` and the coordinate values actually selected.

    >>> import xarray as xr
    >>> d = xr.DataArray([1.0, 2.0], coords={"tau": [0.5, 1.0]}, dims="tau")
    >>> sel, got = nearest(d, tau=0.8)
    >>> got
    {'tau': 1.0}
    """
    sel = ds.sel(where, method="nearest")
    return sel, {k: float(sel[k]) for k in where}


def nearest_values(coord: xr.DataArray, wanted: Sequence[float]) -> list[float]:
    """Grid values nearest to each wanted value, in order, without duplicates."""
    grid = np.asarray(coord.values, dtype=float)
    out: list[float] = []
    for w in wanted:
        g = float(grid[np.argmin(np.abs(grid - w))])
        if g not in out:
            out.append(g)
    return out


def mask_runs(mask, v) -> list[tuple[float, float]]:
    """Admissible runs of a 0/1 mask on the speed grid as (left edge, width) for broken_barh.

    Each grid speed stands for the cell between the midpoints to its neighbours (clipped to the
    grid ends), so adjacent admissible speeds join into one bar and a lone one keeps a width.
    """
    m = np.asarray(mask).astype(bool)
    v = np.asarray(v, dtype=float)
    if m.shape != v.shape:
        raise ValueError(f"mask and v must have the same shape, got {m.shape} and {v.shape}")
    from atlas.criteria.intervals import admissible_runs  # the one interval finder

    mid = 0.5 * (v[1:] + v[:-1])
    lo = np.concatenate([[v[0]], mid])
    hi = np.concatenate([mid, [v[-1]]])
    return [(float(lo[a]), float(hi[b] - lo[a])) for a, b in admissible_runs(m)]


def cell_edges(x) -> np.ndarray:
    """Edges of the cells centred on grid values ``x`` (the midpoints, half a step beyond the
    ends): the cells pcolormesh's ``shading="nearest"`` draws."""
    x = np.asarray(x, dtype=float)
    if x.size == 1:
        return np.array([x[0] - 0.5, x[0] + 0.5])
    mid = 0.5 * (x[1:] + x[:-1])
    return np.concatenate([[2 * x[0] - mid[0]], mid, [2 * x[-1] - mid[-1]]])


def mask_blocks(mask, x, y) -> list[tuple[float, float, float, float]]:
    """The True cells of a 2-D mask over (y, x) grid values as rectangles (x0, y0, width,
    height) covering exactly the cells ``pcolormesh(x, y, mask, shading="nearest")`` fills:
    each row's runs along x (``admissible_runs``), a run repeated on consecutive rows merged
    into one rectangle. A few hundred rectangles instead of a quad per grid point."""
    m = np.asarray(mask).astype(bool)
    ex, ey = cell_edges(x), cell_edges(y)
    if m.shape != (ey.size - 1, ex.size - 1):
        raise ValueError(f"mask must have shape (len(y), len(x)), got {m.shape}")
    from atlas.criteria.intervals import admissible_runs  # the one interval finder

    blocks, open_ = [], {}  # open_: run (a, b) -> first row of its block
    for j in range(m.shape[0] + 1):
        runs = set(admissible_runs(m[j])) if j < m.shape[0] else set()
        for run in [r for r in open_ if r not in runs]:
            j0 = open_.pop(run)
            blocks.append((j0, j, run))
        for run in runs - set(open_):
            open_[run] = j
    blocks.sort()
    return [
        (float(ex[a]), float(ey[j0]), float(ex[b + 1] - ex[a]), float(ey[j] - ey[j0]))
        for j0, j, (a, b) in blocks
    ]


#: the cube dimension of a lattice's several forces (atlas.cubes.schema LOAD_COMPONENT)
LOAD_COMPONENT_DIM = "load_component"

#: the load case of every force in the figures (the F/(k u_s) curves and the maps' contours)
#: unless a figure is given one: the remote point force, the paper's setting and the default of
#: ``atlas query`` and ``atlas fit``. A cube without it (a configuration that left it out)
#: draws its configuration's first load case, and the figure's note names the case drawn.
FIGURE_LOAD = "remote_point_force"


def figure_load(ds: xr.Dataset, load: str | None = None) -> str:
    """The load case a figure draws from cube ``ds``: ``load`` if given (one of the cube's),
    else FIGURE_LOAD if the cube has it, else the cube's first (the configuration's order)."""
    names = [str(x) for x in ds["load"].values]
    if load is None:
        return FIGURE_LOAD if FIGURE_LOAD in names else names[0]
    if load not in names:
        raise ValueError(f"load must be one of {names} (the cube's load cases), got {load!r}")
    return load


def first_component(da: xr.DataArray) -> xr.DataArray:
    """``da`` on a lattice's first load component (the force that sets the speed, e.g. chain 1 of
    the double chain), or ``da`` itself when the cube has one force."""
    if LOAD_COMPONENT_DIM in da.dims:
        return da.isel({LOAD_COMPONENT_DIM: 0}, drop=True)
    return da


def component_names(ds: xr.Dataset) -> list[str | None]:
    """The load components of a cube ([None] for one force)."""
    if LOAD_COMPONENT_DIM in ds.coords:
        return [str(x) for x in ds[LOAD_COMPONENT_DIM].values]
    return [None]


def no_steady_mask(profiles: xr.Dataset | None, v) -> np.ndarray | None:
    """True at the grid speeds ``v`` where the profiles cube flags no steady state
    (``steady_state_exists`` = 0, the lattice's forbidden bands), None when it flags none (or
    there is no flag or cube: every lattice without a band). Read from the cube, not computed."""
    if profiles is None or "steady_state_exists" not in profiles:
        return None
    flag = profiles["steady_state_exists"]
    v = np.asarray(v, dtype=float)
    pv = np.asarray(profiles["v"].values, dtype=float)
    if pv.shape != v.shape or not np.array_equal(pv, v):
        raise ValueError("the profiles cube's v grid differs from the figure's: not one atlas run")
    bad = ~np.asarray(flag.values).astype(bool)
    return bad if bad.any() else None


def shade_no_steady(ax, profiles: xr.Dataset, *, label: str = "no steady state") -> None:
    """Shade the speed bands of the grid where no steady state exists (the profiles cube's
    ``steady_state_exists`` = 0): one span per run of such speeds over its grid cells (the
    midpoints to the neighbours, as ``mask_runs``: a band between two grid speeds shows as a
    strip around it)."""
    if "steady_state_exists" not in profiles or profiles["v"].size < 2:
        return
    v = np.asarray(profiles["v"].values, dtype=float)
    bad = no_steady_mask(profiles, v)
    if bad is None:
        return
    for k, (left, width) in enumerate(mask_runs(bad, v)):
        ax.axvspan(
            left,
            left + width,
            color=COLORS["no_steady_state"],
            alpha=0.6,
            lw=0,
            zorder=0,
            label=label if k == 0 else None,
        )


def speed_xlim(v) -> tuple[float, float]:
    """x-range of a curve against v: from 0 to 1 (v_c), or to the grid's top when above it (a
    lattice whose fastest chain is faster than v_c)."""
    v = np.asarray(v, dtype=float)
    return 0.0, float(max(1.0, np.nanmax(v))) if v.size else 1.0


def thick_thin(ax, x, y, mask, *, color, label=None, thick=1.6, thin=0.6, **kw):
    """Draw y(x) thin everywhere and thick where ``mask`` (admissible), the paper's convention."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    y = np.where(np.isfinite(y), y, np.nan)  # +inf (criterion never met) is a gap, not a spike
    m = np.asarray(mask).astype(bool)
    # thin where not admissible, reaching one point into each admissible run so the pieces
    # join; thick where admissible. No segment is drawn twice except at the joins.
    bad = ~m
    near_bad = bad | np.concatenate([bad[1:], [False]]) | np.concatenate([[False], bad[:-1]])
    thick_y = np.where(m, y, np.nan)
    # the label goes on the thick piece when it has ink, else on the thin one: a curve that is
    # nowhere admissible is still drawn (thin) and must still be listed
    has_thick = bool(np.any(np.isfinite(thick_y[1:]) & np.isfinite(thick_y[:-1])))
    ax.plot(
        x,
        np.where(near_bad, y, np.nan),
        color=color,
        lw=thin,
        label=None if has_thick else label,
        **kw,
    )
    ax.plot(x, thick_y, color=color, lw=thick, label=label if has_thick else None, **kw)


def fmt(x: float) -> str:
    """Short label text for a grid value (the value actually plotted)."""
    return f"{x:.3g}"


# ---- legends and keys that describe only what is drawn ---------------------------------------
def _draws_something(artist) -> bool:
    """True if the artist puts ink on the axes (a line with a finite segment or marker, a
    non-empty collection, a patch)."""
    from matplotlib.collections import Collection
    from matplotlib.lines import Line2D

    if not artist.get_visible():
        return False
    if isinstance(artist, Line2D):
        x = np.asarray(artist.get_xdata(), dtype=float)
        y = np.asarray(artist.get_ydata(), dtype=float)
        ok = np.isfinite(x) & np.isfinite(y)
        if artist.get_marker() not in (None, "None", "", " ", "none"):
            return bool(ok.any())
        return bool(np.any(ok[1:] & ok[:-1]))  # a line needs two consecutive finite points
    if isinstance(artist, Collection):
        return len(artist.get_paths()) > 0
    return True


def drawn_handles(*axes) -> tuple[list, list[str]]:
    """Legend handles and labels of the artists that actually drew something, first label
    wins (a curve on a coarse grid selected twice, or an empty one, is never listed)."""
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab in labels or not _draws_something(h):
                continue
            handles.append(h)
            labels.append(lab)
    return handles, labels


def legend_drawn(ax, *, extra: Sequence = (), **kw):
    """``ax.legend`` over the drawn artists (plus ``extra`` (handle, label) pairs such as a
    colour key); no legend at all when nothing labelled was drawn."""
    handles, labels = drawn_handles(ax)
    for h, lab in extra:
        handles.append(h)
        labels.append(lab)
    if not handles:
        return None
    return ax.legend(handles, labels, **kw)


def note_not_drawn(ax, items: Sequence[str], *, loc=(0.02, 0.02)) -> None:
    """Say in the axes what was asked for but has nothing to draw (instead of a legend entry
    without a line)."""
    if items:
        ax.text(
            *loc,
            "not drawn: " + "; ".join(items),
            transform=ax.transAxes,
            fontsize=5,
            ha="left",
            va="bottom",
            color="0.3",
        )


def color_key(colors: dict[str, str]) -> list[tuple]:
    """(patch, label) pairs for a legend: the key of every colour of a filled map."""
    from matplotlib.patches import Patch

    return [(Patch(facecolor=c, edgecolor="none"), label) for label, c in colors.items()]


def contour_labels_inside(ax, cs, *, margin: float = 0.06, **clabel_kw):
    """``ax.clabel`` with one label per level placed on its longest piece inside the axes,
    at least ``margin`` (axes fraction) from every edge, so no label is clipped.

    Call after the limits and scales are final (positions are taken in axes coordinates).
    Levels with no point inside the margin get no label.
    """
    to_axes = ax.transData + ax.transAxes.inverted()
    to_data = ax.transAxes + ax.transData.inverted()
    positions = []
    for segs in cs.allsegs:
        best = None
        for seg in segs:
            if len(seg) == 0:
                continue
            a = to_axes.transform(np.asarray(seg, dtype=float))
            inside = np.all((a > margin) & (a < 1.0 - margin), axis=1)
            if inside.sum() > (0 if best is None else best[0]):
                pts = a[inside]
                best = (int(inside.sum()), pts[len(pts) // 2])
        if best is not None:
            positions.append(tuple(to_data.transform(best[1])))
    if not positions:
        return []
    return ax.clabel(cs, manual=positions, **clabel_kw)

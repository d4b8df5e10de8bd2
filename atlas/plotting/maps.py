"""Admissibility figures: the paper's bars (fig:admiss, from ``admissibility.nc``, one block per
criterion) and the atlas map of any criterion over (v, parameter) with force contours and its
threshold p*(v) (for a two-parameter criterion, one panel per drawn value of the second).

Masks are drawn as they are stored on the speed grid (each grid speed covers the cell between
the midpoints to its neighbours). Units: v in v_c, tau and D in spacing/v_c, F/(k u_s).
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from matplotlib.collections import PatchCollection
from matplotlib.colors import to_hex, to_rgb
from matplotlib.patches import Rectangle
from matplotlib.ticker import MaxNLocator

from atlas.cubes import schema as md
from atlas.cubes.schema import stage_criteria_default, stored_criteria
from atlas.plotting.criteria import IT_TAUS, TB_DS, curve_values, panels, symbol
from atlas.plotting.steady import LOAD_LABELS
from atlas.plotting.style import (
    COLORS,
    LABELS,
    cell_edges,
    color_key,
    contour_labels_inside,
    figure_load,
    figure_style,
    finish,
    first_component,
    fmt,
    legend_drawn,
    mask_blocks,
    mask_runs,
    nearest_values,
    new_figure,
    no_steady_mask,
    speed_xlim,
)

__all__ = [
    "criterion_color",
    "fig_admiss",
    "fig_map",
    "fig_map_incubation",
    "fig_map_tuler_butcher",
]

#: admissible colour of the maps: tints of the fig:admiss blue and red
MAP_TINTS = {"incubation": "#9ec3ec", "tuler_butcher": "#f0a3ad"}
#: bar colours of criteria beyond the paper's two, in configuration order (Okabe-Ito)
EXTRA_COLORS = ("#009E73", "#E69F00", "#56B4E9", "#CC79A7", "#D55E00", "#0072B2")


def criterion_color(name: str, index: int = 0, *, tint: bool = False) -> str:
    """The bar colour of a criterion (its map tint with ``tint``); ``index`` counts the
    criteria without a colour of their own."""
    if name in COLORS:
        return MAP_TINTS[name] if tint and name in MAP_TINTS else COLORS[name]
    color = EXTRA_COLORS[index % len(EXTRA_COLORS)]
    if not tint:
        return color
    return to_hex(0.45 * np.array(to_rgb(color)) + 0.55)  # towards white, as the paper's tints


def _bars(ax, rows, v, color, no_steady=None):
    """One horizontal bar per row: grey over the whole grid, coloured where admissible, and the
    grid speeds where no steady state exists (``no_steady``, a mask over v, or None) in their
    own colour over the grey: a forbidden band is not a speed a criterion refuses."""
    span = (float(v[0]), float(v[-1] - v[0]))
    for i, (_, mask) in enumerate(rows):
        y = (len(rows) - 1 - i, 0.7)
        ax.broken_barh([span], y, color=COLORS["not_admissible"], lw=0)
        if no_steady is not None:
            ax.broken_barh(mask_runs(no_steady, v), y, color=COLORS["no_steady_state"], lw=0)
        ax.broken_barh(mask_runs(mask, v), y, color=color, lw=0)
    ax.set_yticks(
        [len(rows) - 1 - i + 0.35 for i in range(len(rows))], [label for label, _ in rows]
    )
    ax.set_ylim(-0.2, len(rows) - 0.1)
    ax.tick_params(axis="y", length=0)
    ax.grid(False)
    ax.set_xlim(*speed_xlim(v))


def _bar_rows(crit, a: xr.Dataset, wanted) -> list[tuple[str, np.ndarray]]:
    """(label, mask over v) per drawn parameter point of one criterion's block of bars."""
    params = crit.parameter_names
    if not params:
        return [(crit.label, a[crit.name].values)]
    first = params[0]
    values = (
        nearest_values(a[first], wanted)
        if wanted is not None
        else curve_values(crit, a[first], 6 if len(params) == 1 else 3)
    )
    rows = []
    for _, fixed in panels(crit, a, 3):
        sub = a[crit.name].sel(fixed) if fixed else a[crit.name]
        for x in values:
            text = ", ".join(
                f"{symbol(p, True)} = {fmt(y)}" for p, y in {first: x, **fixed}.items()
            )
            rows.append((f"${text}$", sub.sel({first: x}).values))
    return rows


def fig_admiss(
    admissibility: xr.Dataset,
    criteria=None,
    *,
    taus=IT_TAUS,
    Ds=TB_DS,  # noqa: N803
    profiles: xr.Dataset | None = None,
):
    """fig:admiss: admissible speeds; brittle on top, then one block of bars per criterion (IT
    blue, TB red, as the paper; others in their own colours), grey = not admissible (the
    paper's caption). IT and TB use the grid values nearest the paper's ``taus``/``Ds``.

    ``criteria``: the criteria to draw, in order (default: those whose masks the cube holds,
    in the order of its stored configuration). ``profiles``: the same run's profiles cube; where
    its ``steady_state_exists`` flag is 0 (a forbidden band of the lattice) every bar shows
    "no steady state" in its own colour instead of "not admissible", with a key of both.
    """

    a = admissibility
    v = a["v"].values
    if criteria is None:
        stored = stored_criteria(a)
        criteria = [
            c for c in (stage_criteria_default() if stored is None else stored) if c.name in a
        ]
    wanted = {"incubation": taus, "tuler_butcher": Ds}
    blocks = [(c, _bar_rows(c, md.admissibility_view(a, c), wanted.get(c.name))) for c in criteria]
    n_rows = sum(len(rows) for _, rows in blocks)
    with figure_style():
        # 3.4 in for the paper's 1 + 6 + 6 rows; the same height per row for other sets (and
        # room for the titles and the v axis when there are few rows)
        height = max(1.0 + 0.45 * len(blocks), 3.4 * (1.3 + n_rows) / 13.3)
        fig, axes = new_figure(
            height,
            nrows=1 + len(blocks),
            sharex=True,
            gridspec_kw={"height_ratios": [1.3, *(len(r) for _, r in blocks)]},
        )
        axes = np.atleast_1d(axes)
        no_steady = no_steady_mask(profiles, v)
        _bars(axes[0], [("brittle", a["brittle"].values)], v, COLORS["brittle"], no_steady)
        axes[0].set_title("ideally brittle", loc="left", pad=2)
        if no_steady is not None:
            handles, labels = zip(
                *color_key(
                    {
                        "not admissible": COLORS["not_admissible"],
                        "no steady state": COLORS["no_steady_state"],
                    }
                ),
                strict=True,
            )
            axes[0].legend(
                handles,
                labels,
                loc="lower right",
                bbox_to_anchor=(1.0, 1.0),
                ncol=2,
                frameon=False,
                fontsize=5.5,
                borderaxespad=0.1,
                handlelength=1.2,
            )
        extra = 0
        for ax, (crit, rows) in zip(axes[1:], blocks, strict=True):
            color = criterion_color(crit.name, extra)
            extra += crit.name not in COLORS
            _bars(ax, rows, v, color, no_steady)
            ax.set_title(f"{crit.long_name} ({crit.label})", loc="left", pad=2)
        axes[-1].set_xlabel(LABELS["v"])
        for ax in axes:
            ax.tick_params(axis="x", top=False)
        return finish(fig)


def _force_levels(force: np.ndarray) -> np.ndarray:
    """Contour levels spanning the bulk of the force values (it diverges as v -> 1)."""
    f = force[np.isfinite(force)]
    if f.size == 0:
        return np.array([])
    lo, hi = float(np.min(f)), float(np.percentile(f, 90))
    levels = MaxNLocator(nbins=7).tick_values(lo, hi)
    return levels[(levels > lo) & (levels < hi)]


def _map(cube, par, boundary, boundary_label, color, ylabel, load, logy, profiles=None):
    load = figure_load(cube, load)
    no_steady = no_steady_mask(profiles, cube["v"].values)
    with figure_style():
        fig, ax = new_figure(2.7)
        _map_axes(
            ax, cube, par, boundary, boundary_label, color, ylabel, load, logy, no_steady=no_steady
        )
        return finish(fig)


def _map_axes(
    ax,
    cube,
    par,
    boundary,
    boundary_label,
    color,
    ylabel,
    load,
    logy,
    title=None,
    xlabel=True,
    no_steady=None,
):
    """One (v, par) map on ``ax``: admissible tint / grey, force contours, the boundary; the
    columns of the grid speeds without a steady state (``no_steady``, a mask over v) in their
    own colour."""
    v = cube["v"].values
    p = cube[par].values
    admissible = cube["admissible"].transpose(par, "v").values.astype(float)
    # several forces: the contours of the first component (the force that sets the speed)
    force = first_component(cube["force"].sel(load=load)).transpose(par, "v").values
    # light tints of the bar colours, so the contours and their labels stay readable
    _draw_mask(ax, v, p, admissible, COLORS["not_admissible"], color)
    if no_steady is not None:
        _draw_columns(ax, v, p, no_steady, COLORS["no_steady_state"])
    levels = _force_levels(force)
    cs = None
    if levels.size:
        cs = ax.contour(
            v,
            p,
            np.where(np.isfinite(force), force, np.nan),
            levels=levels,
            colors="k",
            linewidths=0.5,
        )
    if boundary is not None:
        b = np.asarray(boundary, dtype=float)
        # 0 or the grid's first value: admissible over the whole plotted range, no boundary
        # inside it; +inf: not admissible anywhere on the grid
        b = np.where(np.isfinite(b) & (b > p[0]), b, np.nan)
        ax.plot(boundary["v"].values, b, color="w", lw=2.2)
        ax.plot(boundary["v"].values, b, color="k", lw=1.0, ls="--", label=boundary_label)
    _upper_boundary(ax, cube, par, p)
    if title:
        ax.set_title(title, loc="left", pad=2, fontsize=6)
    if logy:
        ax.set_yscale("log")
    ax.set_xlim(v[0], v[-1])
    ax.set_ylim(p[0], p[-1])
    if xlabel:
        ax.set_xlabel(LABELS["v"])
    ax.set_ylabel(ylabel)
    ax.grid(False)
    if cs is not None:  # after the limits and scale: labels placed inside the axes
        contour_labels_inside(ax, cs, fontsize=5, fmt="%g", inline_spacing=2)
    # every colour has a key; the boundary is listed only where it is drawn
    present = {int(x) for x in np.unique(admissible[np.isfinite(admissible)])}
    if no_steady is not None:  # the band's columns are drawn over the grey, not as refusals
        present = {int(x) for x in np.unique(admissible[:, ~no_steady])}
    key = {
        lab: c
        for k, lab, c in ((1, "admissible", color), (0, "not admissible", COLORS["not_admissible"]))
        if k in present
    }
    if no_steady is not None:
        key["no steady state"] = COLORS["no_steady_state"]
    legend_drawn(
        ax,
        extra=color_key(key),
        loc="upper right",
        frameon=True,
        framealpha=0.85,
        edgecolor="none",
        title=f"contours: $F/(k u_s)$, {LOAD_LABELS.get(load, load)}",
        title_fontsize=5.5,
    )


def _draw_columns(ax, x, y, mask, color: str) -> None:
    """Full-height columns over the grid cells of the x values where ``mask`` is true (the
    cells ``mask_runs`` draws: midpoints to the neighbours), rasterised like ``_draw_mask``."""
    ey = cell_edges(y)
    cols = [Rectangle((x0, ey[0]), w, ey[-1] - ey[0]) for x0, w in mask_runs(mask, x)]
    cells = PatchCollection(cols, facecolor=color, edgecolor="none", linewidth=0, antialiased=False)
    cells.set_rasterized(True)
    ax.add_collection(cells, autolim=False)


def _draw_mask(ax, x, y, mask, off: str, on: str) -> None:
    """A 0/1 mask over (y, x) as pcolormesh with nearest shading draws it (each grid point
    fills the cell between the midpoints to its neighbours): one rectangle of ``off`` under the
    blocks of ``on`` cells (``mask_blocks``), unantialiased and rasterised like the mesh. The
    same pixels as the mesh's ~2e5 quads on the default grids, at a fraction of the drawing
    time."""
    ex, ey = cell_edges(x), cell_edges(y)
    background = Rectangle((ex[0], ey[0]), ex[-1] - ex[0], ey[-1] - ey[0])
    on_cells = [Rectangle((x0, y0), w, h) for x0, y0, w, h in mask_blocks(mask, x, y)]
    for patches, c in (([background], off), (on_cells, on)):
        cells = PatchCollection(
            patches, facecolor=c, edgecolor="none", linewidth=0, antialiased=False
        )
        cells.set_rasterized(True)  # as the mesh was: no seams between blocks in a PDF viewer
        ax.add_collection(cells, autolim=False)


def _upper_boundary(ax, cube, par, p) -> None:
    """The upper bound ``<par>_upper`` (Tuler-Butcher's D**(v): beyond it the waves ahead make
    the damage diverge, no steady state) where the cube has it and it lies inside the plotted
    range; nothing (and no legend entry) otherwise."""
    name = f"{par}_upper"
    if name not in cube or cube[name].dims != ("v",):
        return
    upper = cube[name].values.astype(float)
    inside = np.isfinite(upper) & (upper > p[0]) & (upper < p[-1])
    if not np.any(inside):
        return
    b = np.where(inside, upper, np.nan)
    ax.plot(cube["v"].values, b, color="w", lw=2.2)
    ax.plot(
        cube["v"].values,
        b,
        color="k",
        lw=1.0,
        ls=":",
        label=rf"${symbol(par)}^{{**}}(v)$ (upper bound)",
    )


def map_boundary(crit, cube: xr.Dataset, admissibility: xr.Dataset | None):
    """The threshold p*(v) of a one-parameter criterion: its own extra ``<p>_star`` if it
    declares one, else the admissibility cube's (grid-snapped) one; None if neither."""
    if len(crit.parameter_names) != 1:
        return None
    name = f"{crit.parameter_names[0]}_star"
    if name in crit.extra_variables and name in cube:
        return cube[name]
    if admissibility is not None and name in admissibility:
        return admissibility[name]
    return None


def fig_map(
    crit,
    cube: xr.Dataset,
    admissibility: xr.Dataset | None = None,
    *,
    load=None,
    color=None,
    profiles: xr.Dataset | None = None,
):
    """Atlas map of any criterion over (v, first parameter): admissible (tint) / not (grey),
    F/(k u_s) contours (``style.figure_load``: the remote point force), the threshold p*(v)
    of a one-parameter criterion; one panel per drawn value of the second parameter (log axis
    for grids spanning > 2 decades). ``profiles``: the run's profiles cube; the speeds its
    steady_state_exists flags 0 show as "no steady state"."""
    par = crit.parameter_names[0]
    p = cube[par].values
    logy = bool(p[0] > 0 and p[-1] / p[0] > 100)
    color = color or criterion_color(crit.name, tint=True)
    load = figure_load(cube, load)
    boundary = map_boundary(crit, cube, admissibility)
    ylabel = LABELS.get(par, rf"${symbol(par, True)}$")
    layout = panels(crit, cube)
    no_steady = no_steady_mask(profiles, cube["v"].values)
    with figure_style():
        if len(layout) == 1:
            fig, ax = new_figure(2.7)
            axes = [ax]
        else:
            fig, axes = new_figure(1.9 * len(layout) + 0.4, nrows=len(layout), sharex=True)
        for k, (ax, (title, fixed)) in enumerate(zip(axes, layout, strict=True)):
            sub = cube.sel(fixed) if fixed else cube
            _map_axes(
                ax,
                sub,
                par,
                boundary,
                rf"${symbol(par)}^*(v)$",
                color,
                ylabel,
                load,
                logy,
                title,
                xlabel=k == len(layout) - 1,
                no_steady=no_steady,
            )
        return finish(fig)


def fig_map_incubation(
    incubation: xr.Dataset, admissibility: xr.Dataset, *, load=None, profiles=None
):
    """Atlas map over (v, tau): IT-admissible (blue) / not (grey), F/(k u_s) contours, tau*(v);
    the speeds without a steady state (``profiles``' flag) in their own colour."""
    return _map(
        incubation,
        "tau",
        admissibility["tau_star"],
        r"$\tau^*(v)$",
        MAP_TINTS["incubation"],
        LABELS["tau"],
        load,
        logy=False,
        profiles=profiles,
    )


def fig_map_tuler_butcher(tuler_butcher: xr.Dataset, *, load=None, profiles=None):
    """Atlas map over (v, D) (log D): TB-admissible (red) / not (grey), F/(k u_s), D*(v); the
    speeds without a steady state (``profiles``' flag) in their own colour."""
    return _map(
        tuler_butcher,
        "D",
        tuler_butcher["D_star"],
        r"$D^*(v)$",
        MAP_TINTS["tuler_butcher"],
        LABELS["D"],
        load,
        logy=True,
        profiles=profiles,
    )

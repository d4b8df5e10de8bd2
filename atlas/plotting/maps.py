"""Admissibility figures: the paper's bars (fig:admiss, from ``admissibility.nc``) and the
atlas maps over (v, tau) and (v, D) with force contours and the tau*(v), D*(v) boundaries.

Masks are drawn as they are stored on the speed grid (each grid speed covers the cell between
the midpoints to its neighbours). Units: v in v_c, tau and D in spacing/v_c, F/(k u_s).
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from matplotlib.colors import ListedColormap
from matplotlib.ticker import MaxNLocator

from .criteria import IT_TAUS, TB_DS
from .steady import LOAD_LABELS
from .style import (
    COLORS,
    LABELS,
    color_key,
    contour_labels_inside,
    figure_style,
    finish,
    fmt,
    legend_drawn,
    mask_runs,
    nearest_values,
    new_figure,
)

__all__ = ["fig_admiss", "fig_map_incubation", "fig_map_tuler_butcher"]

MAP_LOAD = "remote_point_force"
#: admissible colour of the maps: tints of the fig:admiss blue and red
MAP_TINTS = {"incubation": "#9ec3ec", "tuler_butcher": "#f0a3ad"}


def _bars(ax, rows, v, color):
    """One horizontal bar per row: grey over the whole grid, coloured where admissible."""
    span = (float(v[0]), float(v[-1] - v[0]))
    for i, (_, mask) in enumerate(rows):
        y = (len(rows) - 1 - i, 0.7)
        ax.broken_barh([span], y, color=COLORS["not_admissible"], lw=0)
        ax.broken_barh(mask_runs(mask, v), y, color=color, lw=0)
    ax.set_yticks([len(rows) - 1 - i + 0.35 for i in range(len(rows))],
                  [label for label, _ in rows])
    ax.set_ylim(-0.2, len(rows) - 0.1)
    ax.tick_params(axis="y", length=0)
    ax.grid(False)
    ax.set_xlim(0, 1)


def fig_admiss(admissibility: xr.Dataset, *, taus=IT_TAUS, Ds=TB_DS):  # noqa: N803
    """fig:admiss: admissible speeds; brittle on top, then IT (blue) and TB (red) bars, grey =
    not admissible (the paper's caption). Parameters are the grid values nearest the paper's."""
    a = admissibility
    v = a["v"].values
    it = [(rf"$\tau v_c = {fmt(t)}$", a["incubation"].sel(tau=t).values)
          for t in nearest_values(a["tau"], taus)]
    tb = [(rf"$D v_c = {fmt(d)}$", a["tuler_butcher"].sel(D=d).values)
          for d in nearest_values(a["D"], Ds)]
    with figure_style():
        fig, axes = new_figure(3.4, nrows=3, sharex=True,
                               gridspec_kw={"height_ratios": [1.3, len(it), len(tb)]})
        _bars(axes[0], [("brittle", a["brittle"].values)], v, COLORS["brittle"])
        axes[0].set_title("ideally brittle", loc="left", pad=2)
        _bars(axes[1], it, v, COLORS["incubation"])
        axes[1].set_title("incubation time (IT)", loc="left", pad=2)
        _bars(axes[2], tb, v, COLORS["tuler_butcher"])
        axes[2].set_title("Tuler-Butcher (TB)", loc="left", pad=2)
        axes[2].set_xlabel(LABELS["v"])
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


def _map(cube, par, boundary, boundary_label, color, ylabel, load, logy):
    load = load if load is not None else MAP_LOAD
    names = [str(x) for x in cube["load"].values]
    if load not in names:
        load = names[0]
    v = cube["v"].values
    p = cube[par].values
    adm = cube["admissible"].transpose(par, "v").values.astype(float)
    force = cube["force"].sel(load=load).transpose(par, "v").values
    with figure_style():
        fig, ax = new_figure(2.7)
        # light tints of the bar colours, so the contours and their labels stay readable
        cmap = ListedColormap([COLORS["not_admissible"], color])
        ax.pcolormesh(v, p, adm, cmap=cmap, vmin=0, vmax=1, shading="nearest",
                      rasterized=True)
        levels = _force_levels(force)
        cs = None
        if levels.size:
            cs = ax.contour(v, p, np.where(np.isfinite(force), force, np.nan), levels=levels,
                            colors="k", linewidths=0.5)
        b = np.asarray(boundary, dtype=float)
        # 0 or the grid's first value: admissible over the whole plotted range, no boundary
        # inside it; +inf: not admissible anywhere on the grid
        b = np.where(np.isfinite(b) & (b > p[0]), b, np.nan)
        ax.plot(boundary["v"].values, b, color="w", lw=2.2)
        ax.plot(boundary["v"].values, b, color="k", lw=1.0, ls="--", label=boundary_label)
        if logy:
            ax.set_yscale("log")
        ax.set_xlim(v[0], v[-1])
        ax.set_ylim(p[0], p[-1])
        ax.set_xlabel(LABELS["v"])
        ax.set_ylabel(ylabel)
        ax.grid(False)
        if cs is not None:  # after the limits and scale: labels placed inside the axes
            contour_labels_inside(ax, cs, fontsize=5, fmt="%g", inline_spacing=2)
        # every colour has a key; the boundary is listed only where it is drawn
        present = {int(x) for x in np.unique(adm[np.isfinite(adm)])}
        key = {lab: c for k, lab, c in ((1, "admissible", color),
                                         (0, "not admissible", COLORS["not_admissible"]))
               if k in present}
        legend_drawn(ax, extra=color_key(key), loc="upper right", frameon=True,
                     framealpha=0.85, edgecolor="none",
                     title=f"contours: $F/(k u_s)$, {LOAD_LABELS.get(load, load)}",
                     title_fontsize=5.5)
        return finish(fig)


def fig_map_incubation(incubation: xr.Dataset, admissibility: xr.Dataset, *, load=None):
    """Atlas map over (v, tau): IT-admissible (blue) / not (grey), F/(k u_s) contours, tau*(v)."""
    return _map(incubation, "tau", admissibility["tau_star"], r"$\tau^*(v)$",
                MAP_TINTS["incubation"], LABELS["tau"], load, logy=False)


def fig_map_tuler_butcher(tuler_butcher: xr.Dataset, *, load=None):
    """Atlas map over (v, D) (log D): TB-admissible (red) / not (grey), F/(k u_s), D*(v)."""
    return _map(tuler_butcher, "D", tuler_butcher["D_star"], r"$D^*(v)$",
                MAP_TINTS["tuler_butcher"], LABELS["D"], load, logy=True)

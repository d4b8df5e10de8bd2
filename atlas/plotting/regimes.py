"""Regime atlas figure: what the chain reaches, on the atlas force-speed curves.

Reads ``regimes.nc`` only (stage "regimes"). One figure per criterion; a panel per parameter
value (columns) and load case (rows). In each panel: the atlas curve F(v) (thick where the steady
state is admissible, thin where not), the simulated mean speeds at each applied force as points
coloured by regime (steady, periodic, irregular; arrests as crosses at the left edge), the speed
spread as horizontal bars; circles start from rest, diamonds from the Wiener-Hopf steady state.

Units: F/(k u_s) (incident wave: strain amplitude a/u_s), speeds v/v_c, tau and D in 1/v_c.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from .style import LABELS, figure_style, finish, new_figure, thick_thin

__all__ = ["REGIME_COLORS", "plot_regimes"]

#: regime code -> colour (flag_values of the dataset's ``regime``)
REGIME_COLORS = {0: "#444444", 1: "#1f77b4", 2: "#d95f02", 3: "#7570b3"}
_REGIME_NAMES = {0: "arrest", 1: "steady", 2: "periodic", 3: "irregular"}
_LOAD_LABEL = {"remote_point_force": "point force", "incident_wave": "incident wave",
               "far_field_tension": "tension"}


def plot_regimes(ds: xr.Dataset, criterion: str, *, panel: float = 2.2):
    """Figure of one criterion's regime runs (see the module docstring)."""
    needed = ("curve_force", "curve_admissible", "curve_criterion", "curve_parameters",
              "curve_load", "speed", "force", "regime", "criterion", "parameters", "load")
    missing = [n for n in needed if n not in ds]
    if missing:
        raise ValueError(f"ds lacks the regime variables {missing}")
    cc = [str(x) for x in ds.curve_criterion.values]
    if criterion not in cc:
        raise ValueError(f"criterion {criterion!r} is not in the dataset; it has {sorted(set(cc))}")
    params = list(dict.fromkeys(
        str(p) for c, p in zip(cc, ds.curve_parameters.values, strict=True) if c == criterion
    ))
    loads = list(dict.fromkeys(str(x) for x in ds.curve_load.values))
    v = ds.curve_v.values
    crit = np.array([str(x) for x in ds.criterion.values])
    rp = np.array([str(x) for x in ds.parameters.values])
    rl = np.array([str(x) for x in ds["load"].values])
    start = np.array([str(x) for x in ds.start.values])
    with figure_style():
        fig, axes = new_figure(height=panel * len(loads), width=panel * len(params),
                               nrows=len(loads), ncols=len(params), squeeze=False)
        for i, load in enumerate(loads):
            for j, p in enumerate(params):
                ax = axes[i, j]
                k = [n for n in range(len(cc)) if cc[n] == criterion
                     and str(ds.curve_parameters.values[n]) == p
                     and str(ds.curve_load.values[n]) == load]
                top, bottom = 1.0, np.inf
                if k:
                    F = ds.curve_force.values[k[0]]
                    thick_thin(ax, v, F, ds.curve_admissible.values[k[0]], color="0.25")
                    fin = F[np.isfinite(F) & (v <= 0.9)]
                    if fin.size:
                        top, bottom = float(fin.max()), float(fin.min())
                sel = np.flatnonzero((crit == criterion) & (rp == p) & (rl == load))
                for r in sel:
                    code = int(ds.regime.values[r])
                    col = REGIME_COLORS.get(code, "k")
                    f = float(ds.force.values[r])
                    top, bottom = max(top, f), min(bottom, f)
                    mk = "D" if start[r] == "steady" else "o"
                    if code == 0:
                        ax.plot([v[0]], [f], marker="x", color=col, ms=4, ls="none",
                                clip_on=False)
                        continue
                    s = float(ds.speed.values[r])
                    ax.errorbar([s], [f], xerr=[[min(float(ds.speed_spread.values[r]), s)]],
                                fmt=mk, color=col, ms=3 if mk == "o" else 3.5, mfc=col
                                if mk == "o" else "none", elinewidth=0.6, capsize=0)
                ax.set_xlim(v[0], v[-1])
                # log force axis: F(v) grows steeply towards v = 1, and on a linear axis the
                # low subsonic range (the interesting part) is squeezed into the bottom row
                ax.set_yscale("log")
                ax.set_ylim(0.85 * (bottom if np.isfinite(bottom) else 1.0), 1.2 * top)
                title = f"{_LOAD_LABEL.get(load, load)}" + (f", {p}" if p else "")
                ax.set_title(title, fontsize="small")
                if i == len(loads) - 1:
                    ax.set_xlabel(LABELS["v"])
                if j == 0:
                    ax.set_ylabel(LABELS["F_us"])
        from matplotlib.lines import Line2D

        key = [Line2D([], [], marker="o", color=REGIME_COLORS[c], ls="none", ms=3,
                      label=_REGIME_NAMES[c]) for c in (1, 2, 3)]
        key += [Line2D([], [], marker="x", color=REGIME_COLORS[0], ls="none", ms=4,
                       label="arrest"),
                Line2D([], [], marker="D", mfc="none", mec="0.3", ls="none", ms=3.5,
                       label="from steady state")]
        axes[0, -1].legend(handles=key, fontsize="x-small", frameon=False, loc="lower right")
        fig.suptitle(f"regimes: {criterion}", fontsize="medium")
        return finish(fig)

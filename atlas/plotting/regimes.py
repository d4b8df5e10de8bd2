"""Regime atlas figure: what the chain reaches, on the atlas force-speed curves.

Reads ``regimes.nc`` only (stage "regimes"). One figure per criterion; a panel per parameter
value (columns) and load case (rows). In each panel: the atlas curve F(v) (thick where the steady
state is admissible, thin where not), the simulated mean speeds at each applied force as points
coloured by regime (steady, periodic, irregular; arrests as crosses at v = 0), the speed spread
as horizontal bars; filled circles start from rest, hollow diamonds from the Wiener-Hopf steady
state (at the target speed of the force). ``plot_speed_error``: every run with uniform failure
intervals (steady or unsettled), its distance from the nearest atlas steady speed at its force
and its own error estimate against its speed, with the tolerance that decides the label.

Units: F/(k u_s) (incident wave: strain amplitude a/u_s), speeds v/v_c, tau and D in 1/v_c.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from atlas.plotting.style import LABELS, figure_style, finish, new_figure, thick_thin

__all__ = ["REGIME_COLORS", "plot_regimes", "plot_speed_error"]

#: regime code -> colour (flag_values of the dataset's ``regime``)
REGIME_COLORS = {0: "#444444", 1: "#1f77b4", 2: "#d95f02", 3: "#7570b3", 4: "#e7298a"}
_REGIME_NAMES = {0: "arrest", 1: "steady", 2: "periodic", 3: "irregular", 4: "unsettled"}
_LOAD_LABEL = {
    "remote_point_force": "point force",
    "incident_wave": "incident wave",
    "far_field_tension": "tension",
}


#: the inset's speed range: the low subsonic range, where the curves oscillate and the
#: history-dependent criteria admit states that the brittle one does not
ZOOM_V = 0.4


def _draw(ax, v, F, adm, runs, *, arrest_x=0.0, small=False):
    """Curve (thick where admissible) and the runs (speed, force, spread, regime, start)."""
    if F is not None:
        thick_thin(
            ax, v, F, adm, color="0.25", thick=1.3 if small else 1.6, thin=0.5 if small else 0.6
        )
    ms = 0.8 if small else 1.0
    for s, f, spread, code, start in runs:
        col = REGIME_COLORS.get(code, "k")
        if code == 0:  # arrest: speed 0, on the force axis
            ax.plot(
                [arrest_x],
                [f],
                marker="x",
                color=col,
                ms=4 * ms,
                ls="none",
                clip_on=False,
                zorder=4,
            )
            continue
        spread = min(spread, s)
        if spread > 0:
            ax.errorbar(
                [s],
                [f],
                xerr=[[spread]],
                fmt="none",
                ecolor=col,
                elinewidth=0.7,
                capsize=0,
                zorder=3,
            )
        if start == "steady":  # hollow diamonds over the filled rest circles
            ax.plot(
                [s], [f], marker="D", ms=4.5 * ms, mfc="none", mec=col, mew=0.8, ls="none", zorder=5
            )
        else:
            ax.plot([s], [f], marker="o", ms=2.6 * ms, color=col, ls="none", zorder=4)


def _plain_log_ticks(ax):
    from matplotlib.ticker import FuncFormatter, LogLocator

    ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_minor_locator(LogLocator(base=10, subs=np.arange(1, 10) * 1.0))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:g}"))
    ax.yaxis.set_minor_formatter(FuncFormatter(lambda y, _: ""))


def plot_regimes(ds: xr.Dataset, criterion: str, *, panel: float = 2.6, zoom: bool = True):
    """Figure of one criterion's regime runs (see the module docstring); ``zoom``: under each
    row a row on v <= ZOOM_V with a linear force axis (the low subsonic range)."""
    needed = (
        "curve_force",
        "curve_admissible",
        "curve_criterion",
        "curve_parameters",
        "curve_load",
        "speed",
        "force",
        "regime",
        "criterion",
        "parameters",
        "load",
    )
    missing = [n for n in needed if n not in ds]
    if missing:
        raise ValueError(f"ds lacks the regime variables {missing}")
    cc = [str(x) for x in ds.curve_criterion.values]
    if criterion not in cc:
        raise ValueError(f"criterion {criterion!r} is not in the dataset; it has {sorted(set(cc))}")
    params = list(
        dict.fromkeys(
            str(p) for c, p in zip(cc, ds.curve_parameters.values, strict=True) if c == criterion
        )
    )
    loads = list(dict.fromkeys(str(x) for x in ds.curve_load.values))
    v = ds.curve_v.values
    crit = np.array([str(x) for x in ds.criterion.values])
    rp = np.array([str(x) for x in ds.parameters.values])
    rl = np.array([str(x) for x in ds["load"].values])
    start = np.array([str(x) for x in ds.start.values])
    rows = 2 if zoom else 1  # per load: the whole curve (log force), the low speeds (linear)
    with figure_style():
        fig, axes = new_figure(
            height=panel * len(loads) * (0.85 if zoom else 1.0) * rows,
            width=panel * len(params),
            nrows=rows * len(loads),
            ncols=len(params),
            squeeze=False,
        )
        for i, load in enumerate(loads):
            for j, p in enumerate(params):
                ax = axes[rows * i, j]
                k = [
                    n
                    for n in range(len(cc))
                    if cc[n] == criterion
                    and str(ds.curve_parameters.values[n]) == p
                    and str(ds.curve_load.values[n]) == load
                ]
                F = adm = None
                top, bottom = 1.0, np.inf
                if k:
                    F = ds.curve_force.values[k[0]]
                    adm = ds.curve_admissible.values[k[0]]
                    fin = F[np.isfinite(F) & (v <= 0.9)]
                    if fin.size:
                        top, bottom = float(fin.max()), float(fin.min())
                sel = np.flatnonzero((crit == criterion) & (rp == p) & (rl == load))
                runs = [
                    (
                        float(ds.speed.values[r]),
                        float(ds.force.values[r]),
                        float(ds.speed_spread.values[r]),
                        int(ds.regime.values[r]),
                        start[r],
                    )
                    for r in sel
                ]
                for _, f, *_ in runs:
                    top, bottom = max(top, f), min(bottom, f)
                _draw(ax, v, F, adm, runs)
                ax.set_xlim(0.0, max(float(v[-1]), 0.95))
                # log force axis: F(v) grows steeply towards v = 1, and on a linear axis the
                # low subsonic range (the interesting part) is squeezed into the bottom row
                ax.set_yscale("log")
                ax.set_ylim(0.85 * (bottom if np.isfinite(bottom) else 1.0), 1.2 * top)
                _plain_log_ticks(ax)
                title = f"{_LOAD_LABEL.get(load, load)}" + (f", {p}" if p else "")
                ax.set_title(title, fontsize="small")
                if zoom:
                    zx = axes[rows * i + 1, j]
                    if F is not None:
                        _zoom(zx, v, F, adm, runs)
                    zx.set_title(f"{title}: v <= {ZOOM_V:g}", fontsize="x-small")
                    if j == 0:
                        zx.set_ylabel(LABELS["F_us"])
                if j == 0:
                    ax.set_ylabel(LABELS["F_us"])
        for j in range(len(params)):
            axes[-1, j].set_xlabel(LABELS["v"])
        from matplotlib.lines import Line2D

        key = [
            Line2D(
                [], [], marker="o", color=REGIME_COLORS[c], ls="none", ms=3, label=_REGIME_NAMES[c]
            )
            for c in (1, 2, 3, 4)
        ]
        key += [
            Line2D([], [], marker="x", color=REGIME_COLORS[0], ls="none", ms=4, label="arrest"),
            Line2D(
                [],
                [],
                marker="D",
                mfc="none",
                mec="0.3",
                ls="none",
                ms=3.5,
                label="from steady state",
            ),
        ]
        # upper left: the curves rise to the right, so high forces at low speeds stay empty
        axes[0, -1].legend(handles=key, fontsize="x-small", frameon=False, loc="upper left")
        fig.suptitle(
            f"regimes: {criterion}"
            + (f"\n(every second row: v <= {ZOOM_V:g}, linear force axis)" if zoom else ""),
            fontsize="small" if len(params) < 3 else "medium",
        )
        return finish(fig)


def _zoom(ax, v, F, adm, runs):
    """The low subsonic range v <= ZOOM_V on a linear force axis: the curve there, and the
    runs whose force lies in its range (arrests at v = 0)."""
    low = (v <= ZOOM_V) & np.isfinite(F)
    if not np.any(low):
        return
    lo_runs = [r for r in runs if r[0] <= ZOOM_V or r[3] == 0]
    fs = [r[1] for r in lo_runs if r[1] <= 1.05 * float(np.max(F[low]))]
    ylo = min([float(np.min(F[low]))] + fs)
    yhi = max([float(np.max(F[low]))] + fs)
    pad = 0.06 * (yhi - ylo if yhi > ylo else 1.0)
    _draw(ax, v, F, adm, [r for r in lo_runs if ylo - pad <= r[1] <= yhi + pad])
    ax.set_xlim(0.0, ZOOM_V)
    ax.set_ylim(ylo - pad, yhi + pad)


_START_MARKERS = {"rest": "o", "steady": "D"}
_LOAD_COLORS = {"remote_point_force": "#1f77b4", "incident_wave": "#2ca02c"}


def plot_speed_error(ds: xr.Dataset, *, panel: float = 3.0):
    """The regime runs' speed error against their speed: |atlas_speed_offset| (left) and
    speed_error_estimate (right), log scale, for the runs with uniform intervals (regime
    steady or unsettled); colour = load, marker = start (circles from rest, diamonds from the
    steady state), unsettled runs hollow; the dashed line is the cube's tolerance of the
    steady label (numerics_steady_atlas_tolerance, numerics_steady_estimate_tolerance).
    Values below 1e-8 are drawn at 1e-8."""
    needed = ("speed", "regime", "atlas_speed_offset", "speed_error_estimate", "start", "load")
    missing = [n for n in needed if n not in ds]
    if missing:
        raise ValueError(f"ds lacks the regime variables {missing}")
    regime = ds.regime.values.astype(int)
    sel = (regime == 1) | (regime == 4)
    speed = ds.speed.values
    start = np.array([str(x) for x in ds.start.values])
    load = np.array([str(x) for x in ds["load"].values])
    floor = 1e-8
    columns = (
        ("atlas_speed_offset", "numerics_steady_atlas_tolerance", "|speed - atlas speed|"),
        ("speed_error_estimate", "numerics_steady_estimate_tolerance", "speed error estimate"),
    )
    with figure_style():
        fig, axes = new_figure(height=panel, width=2 * panel, ncols=2, squeeze=False)
        for ax, (name, tol_key, label) in zip(axes[0], columns, strict=True):
            y = np.maximum(np.abs(ds[name].values), floor)
            for ld in dict.fromkeys(load[sel]):
                for st, mk in _START_MARKERS.items():
                    for code, face in ((1, None), (4, "none")):
                        k = sel & (load == ld) & (start == st) & (regime == code)
                        if not np.any(k):
                            continue
                        col = _LOAD_COLORS.get(ld, "0.3")
                        ax.plot(
                            speed[k],
                            y[k],
                            marker=mk,
                            ls="none",
                            ms=2.5 if st == "rest" else 3.0,
                            mfc=col if face is None else "none",
                            mec=col,
                            mew=0.6,
                            label=f"{_LOAD_LABEL.get(ld, ld)}, {st}"
                            + (" (unsettled)" if code == 4 else ""),
                        )
            tol = ds.attrs.get(tol_key)
            if tol is not None:
                ax.axhline(float(tol), color="0.3", ls="--", lw=0.8)
            ax.set_yscale("log")
            ax.set_xlim(0.0, 1.0)
            ax.set_xlabel(LABELS["v"])
            ax.set_ylabel(label + r" ($v_c$)")
        axes[0, 0].legend(fontsize="xx-small", frameon=False, loc="upper left")
        n1, n4 = int(np.sum(regime == 1)), int(np.sum(regime == 4))
        fig.suptitle(
            f"regime runs with uniform intervals: {n1} steady, {n4} unsettled", fontsize="small"
        )
        return finish(fig)

"""Verification figure: simulated crack speeds on the atlas force-speed curves.

Reads the verify stage's ``simulation.nc`` only (``curve_*`` variables: the atlas curves the
stage tabulated; ``run`` variables: the simulations). One panel per criterion (brittle,
incubation time, Tuler-Butcher); curves thick where the atlas says the steady state is
admissible and thin where not (the paper's convention); one line style per load case, one
colour per parameter (tau or D). Points: filled circle = steady run, open = clustered or
bonds breaking ahead, cross = arrested (drawn at the left edge: it has no steady speed);
pseudo-instantaneous IT runs are open squares on the incubation panel.

Units: F/(k u_s) (incident wave: strain amplitude a/u_s), speeds v/v_c, tau and D in 1/v_c.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from atlas.criteria.registry import get_criterion
from atlas.plotting.style import COLORS, LABELS, figure_style, finish, fmt, new_figure, thick_thin

__all__ = ["PANELS", "plot_verification"]

#: panel order and titles; incubation_pseudo runs are drawn on the incubation panel
PANELS = {
    "brittle": "ideally brittle",
    "incubation": "incubation time",
    "tuler_butcher": "Tuler-Butcher",
    "generalised_tuler_butcher": "generalised Tuler-Butcher",
    "structural_temporal": "structural-temporal",
}
_LOAD_STYLE = {"remote_point_force": "-", "incident_wave": "--", "far_field_tension": ":"}
_LOAD_LABEL = {
    "remote_point_force": "point force",
    "incident_wave": "incident wave",
    "far_field_tension": "tension",
}
# colour per parameter within a panel (the first is the criterion's colour)
_SHADES = {
    "brittle": ["#222222"],
    "incubation": [COLORS["incubation"], "#6aa84f", "#8e44ad", "#e377c2"],
    "tuler_butcher": [COLORS["tuler_butcher"], "#e69138", "#8e44ad"],
    "generalised_tuler_butcher": ["#b8860b", "#2e8b57"],
    "structural_temporal": ["#008080", "#9932cc"],
}


def _family(criterion: str) -> str:
    """The panel of a run: the criterion whose steady states its rule shares (the
    pseudo-instantaneous IT scheme's runs are drawn on the incubation panel)."""
    return get_criterion(str(criterion)).steady_criterion.name


#: text of a parameter in the legend
_SYMBOL = {"tau": "τ"}


def _param_key(p) -> float | str | None:
    if isinstance(p, str):
        return p or None
    return None if not np.isfinite(p) else float(p)


def _run_params(ds, j):
    return str(ds.parameters.values[j]) if "parameters" in ds else float(ds.parameter.values[j])


def _curve_params(ds, i):
    if "curve_parameters" in ds:
        return str(ds.curve_parameters.values[i])
    return float(ds.curve_parameter.values[i])


def plot_verification(ds: xr.Dataset, *, height: float = 2.6):
    """Figure overlaying the simulated (speed, force) points on the atlas curves.

    Parameters
    ----------
    ds : the verify stage's Dataset (``run`` and ``curve`` dimensions).
    height : figure height (inches); the width is three columns' worth of panels.
    """
    needed = ("curve_force", "curve_admissible", "curve_criterion", "speed", "force", "regime")
    missing = [n for n in needed if n not in ds]
    if missing:
        raise ValueError(f"ds lacks the verify variables {missing}")
    fams = [
        f
        for f in PANELS
        if f in set(ds.curve_criterion.values) or f in {_family(c) for c in ds.criterion.values}
    ]
    v = ds.curve_v.values
    with figure_style():
        fig, axes = new_figure(height=height, width=2.3 * len(fams), ncols=len(fams), squeeze=False)
        axes = axes[0]
        for ax, fam in zip(axes, fams, strict=True):
            params = []  # colour order by parameter, as first met
            for i in range(ds.sizes["curve"]):
                if ds.curve_criterion.values[i] != fam:
                    continue
                p = _param_key(_curve_params(ds, i))
                if p not in params:
                    params.append(p)
                color = _SHADES[fam][params.index(p) % len(_SHADES[fam])]
                load = str(ds.curve_load.values[i])
                lab = _LOAD_LABEL.get(load, load)
                if isinstance(p, str):
                    lab = f"{lab}, {p.replace('tau', 'τ')}"
                elif p is not None:
                    par = get_criterion(fam).parameter_names[0]
                    lab = f"{lab}, {_SYMBOL.get(par, par)} = {fmt(p)}"
                thick_thin(
                    ax,
                    v,
                    ds.curve_force.values[i],
                    ds.curve_admissible.values[i],
                    color=color,
                    label=lab,
                    ls=_LOAD_STYLE.get(load, "-"),
                )
            sel = np.flatnonzero([_family(c) == fam for c in ds.criterion.values])
            for j in sel:
                p = _param_key(_run_params(ds, j))
                color = _SHADES[fam][params.index(p) % len(_SHADES[fam])] if p in params else "0.3"
                # a time-domain variant of the panel's rule (the pseudo-instantaneous scheme)
                pseudo = str(ds.criterion.values[j]) != fam
                marker = "s" if pseudo else "o"
                regime = str(ds.regime.values[j])
                F = float(ds.force.values[j])
                s = float(ds.speed.values[j])
                if regime == "arrested" or not np.isfinite(s):
                    ax.plot(
                        [v[0]],
                        [F],
                        marker="x",
                        color=color,
                        ms=5,
                        ls="none",
                        mew=1.0,
                        clip_on=False,
                    )
                    continue
                # pseudo: a larger open square around the integral-scheme circle at equal F
                face = color if regime == "steady" and not pseudo else "none"
                ax.plot(
                    [s],
                    [F],
                    marker=marker,
                    mfc=face,
                    mec=color,
                    ms=7 if pseudo else 4,
                    ls="none",
                    mew=0.8,
                )
            ax.set_title(PANELS[fam], fontsize="medium")
            ax.set_xlabel(LABELS["v"])
            ax.set_xlim(v[0], v[-1])
            fin = ds.curve_force.values[
                [k for k in range(ds.sizes["curve"]) if ds.curve_criterion.values[k] == fam]
            ]
            top = np.nanmax(ds.force.values[sel]) if sel.size else np.nanmax(fin)
            ax.set_ylim(0.0, 1.25 * top)
            ax.legend(fontsize="x-small", frameon=False, loc="upper left")
        axes[0].set_ylabel(LABELS["F_us"] + r"  (wave: $a/u_s$)")
        # marker key, once, in the last panel's lower right
        from matplotlib.lines import Line2D

        key = [
            Line2D([], [], marker="o", color="0.3", ls="none", ms=4, label="steady"),
            Line2D(
                [], [], marker="o", mfc="none", mec="0.3", ls="none", ms=4, label="clustered/ahead"
            ),
            Line2D([], [], marker="x", color="0.3", ls="none", ms=5, label="arrested"),
            Line2D([], [], marker="s", mfc="none", mec="0.3", ls="none", ms=7, label="pseudo IT"),
        ]
        axes[-1].add_artist(
            axes[-1].legend(handles=key, fontsize="x-small", frameon=False, loc="lower right")
        )
        axes[-1].legend(fontsize="x-small", frameon=False, loc="upper left")
        return finish(fig)

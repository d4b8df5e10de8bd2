"""Figures of the history-dependent criteria, from ``incubation.nc``, ``tuler_butcher.nc`` and
``profiles.nc``: Psi and 1/Lambda versus v (fig:usu0it, fig:usu0tb), the force versus v
(fig:fvsit, fig:fvstb; thick = admissible), and the profiles that show u0 < u_s at low speed
(fig:itdipara with the incubation window, fig:tbdipara with the overstretch areas).

Values are read from the cubes and selected at the nearest grid point; the value actually
used is the one in the legend. Units: v in v_c, tau and D in spacing/v_c, eta in lattice
spacings, u/u_s, F/(k u_s).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from .steady import LOAD_LABELS, force_ylim
from .style import (
    COLORS,
    LABELS,
    drawn_handles,
    figure_style,
    finish,
    fmt,
    legend_drawn,
    nearest,
    nearest_values,
    new_figure,
    note_not_drawn,
    thick_thin,
)

__all__ = [
    "IT_TAUS",
    "TB_DS",
    "fig_usu0it",
    "fig_fvsit",
    "fig_itdipara",
    "fig_usu0tb",
    "fig_fvstb",
    "fig_tbdipara",
]

#: parameter values of the paper's curves (fig:admiss, fig:usu0it, fig:usu0tb)
IT_TAUS = (0.5, 1.0, 2.0, 3.0, 5.0, 10.0)
TB_DS = (0.01, 0.03, 0.05, 0.1, 0.13, 0.2)
PAPER_LOAD = "paper_eq5"

_CRIT = {
    "incubation": {"par": "tau", "sym": r"\tau", "ratio": "Psi"},
    "tuler_butcher": {"par": "D", "sym": "D", "ratio": "opening"},
}


def _pick_load(ds: xr.Dataset, load: str | None) -> str:
    names = [str(x) for x in ds["load"].values]
    if load is None:
        load = PAPER_LOAD if PAPER_LOAD in names else names[0]
    if load not in names:
        raise ValueError(f"load must be one of {names} (the cube's load cases), got {load!r}")
    return load


def _legend_above(fig, ax, title):
    """Legend in a band above the axes, so it never hides a curve."""
    handles, labels = drawn_handles(ax)  # only curves that were drawn, each once
    fig.legend(handles, labels, loc="outside upper center", ncols=3, title=title,
               title_fontsize=6, columnspacing=1.0, handlelength=1.6)


def _brittle_reference(ax, profiles, y, label):
    thick_thin(ax, profiles["v"].values, y, profiles["brittle_admissible"].values,
               color=COLORS["brittle"], ls="--", label=label)


def _ratio_figure(crit: str, cube: xr.Dataset, profiles: xr.Dataset, wanted, ylabel, note):
    c = _CRIT[crit]
    par, sym = c["par"], c["sym"]
    v = cube["v"].values
    with figure_style():
        fig, ax = new_figure(2.9)
        _brittle_reference(ax, profiles, np.ones(profiles["v"].size),
                           rf"${sym} \to 0$ (ideally brittle)")
        for i, p in enumerate(nearest_values(cube[par], wanted)):
            sel = cube.sel({par: p})
            thick_thin(ax, v, sel[c["ratio"]].values, sel["admissible"].values,
                       color=f"C{i + 1}", label=rf"${sym} v_c = {fmt(p)}$")
        ax.set_xlim(0, 1)
        ax.set_xlabel(LABELS["v"])
        ax.set_ylabel(ylabel)
        _legend_above(fig, ax, note)
        return finish(fig)


def _force_figure(crit: str, cube: xr.Dataset, profiles: xr.Dataset, wanted, load):
    c = _CRIT[crit]
    par, sym = c["par"], c["sym"]
    load = _pick_load(cube, load)
    v = cube["v"].values
    force = cube["force"].sel(load=load)
    brittle = profiles["force_ratio"].sel(load=load).values  # u0 = u_s: F/(k u_s) = F/(k u0)
    params = nearest_values(cube[par], wanted)
    with figure_style():
        fig, ax = new_figure(2.9)
        _brittle_reference(ax, profiles, brittle, rf"${sym} \to 0$ (ideally brittle)")
        for i, p in enumerate(params):
            sel = cube.sel({par: p})
            thick_thin(ax, v, force.sel({par: p}).values, sel["admissible"].values,
                       color=f"C{i + 1}", label=rf"${sym} v_c = {fmt(p)}$")
        ax.set_xlim(0, 1)
        # the low-speed, non-monotonic part is the paper's point; large tau/D diverge early
        ax.set_ylim(*force_ylim([force.sel({par: params}).values, brittle], v, v_max=0.6))
        ax.set_xlabel(LABELS["v"])
        ax.set_ylabel(LABELS["F_us"])
        _legend_above(fig, ax, f"load: {LOAD_LABELS.get(load, load)}; thick: admissible")
        return finish(fig)


def fig_usu0it(incubation: xr.Dataset, profiles: xr.Dataset, *, taus=IT_TAUS):
    """fig:usu0it: Psi(v, tau) = u_s/u0 (eq:itchain) versus v; thick where IT-admissible."""
    return _ratio_figure("incubation", incubation, profiles, taus, LABELS["Psi"],
                         "thick: admissible")


def fig_fvsit(incubation: xr.Dataset, profiles: xr.Dataset, *, taus=IT_TAUS, load=None):
    """fig:fvsit: F/(k u_s) = Phi/Psi (eq:itforce) versus v; thick where IT-admissible.

    ``load`` defaults to the paper's eq:fove0 convention when the cube has it (the paper's
    figure); the legend names the load case.
    """
    return _force_figure("incubation", incubation, profiles, taus, load)


def fig_usu0tb(tuler_butcher: xr.Dataset, profiles: xr.Dataset, *, Ds=TB_DS):  # noqa: N803
    """fig:usu0tb: the opening u0/u_s = 1/Lambda(v, D) (eq:lambda) versus v; thick = admissible."""
    return _ratio_figure("tuler_butcher", tuler_butcher, profiles, Ds, LABELS["opening_tb"],
                         "thin: unphysical")


def fig_fvstb(tuler_butcher: xr.Dataset, profiles: xr.Dataset, *, Ds=TB_DS, load=None):  # noqa: N803
    """fig:fvstb: F/(k u_s) = Phi/Lambda (eq:TBforce) versus v; thick where TB-admissible."""
    return _force_figure("tuler_butcher", tuler_butcher, profiles, Ds, load)


def _dipara(profiles, cube, par, p_want, speeds, eta_range, shade, title, y_max=2.2):
    """u/u_s = w * (u0/u_s) at two speeds; ``shade(ax, eta, u_us, color, sel)`` marks areas."""
    lo, hi = eta_range
    with figure_style():
        fig, ax = new_figure(2.5)
        p = nearest_values(cube[par], [p_want])[0]
        missing = []
        # distinct grid speeds: two wanted speeds nearest to one grid speed draw one curve
        for i, want in enumerate(nearest_values(cube["v"], speeds)):
            sel, got = nearest(cube.sel({par: p}), v=want)
            w = profiles["w"].sel(v=got["v"]).sel(eta=slice(lo, hi))  # same v grid (schema)
            opening = float(sel["opening"])
            color = f"C{i + 1}"
            ok = bool(sel["admissible"])
            status = "admissible" if ok else "not admissible"
            if not np.isfinite(opening):
                missing.append(rf"$v/v_c = {fmt(got['v'])}$ (no opening)")
                continue
            eta = w["eta"].values
            u_us = w.values * opening
            ax.plot(eta, u_us, color=color,
                    label=rf"$v/v_c = {fmt(got['v'])}$, $u_0/u_s = {opening:.3f}$ ({status})")
            shade(ax, eta, u_us, color, sel, got["v"], p)
        ax.axhline(1.0, color=COLORS["threshold"], lw=0.8, ls=":", label=r"$u = u_s$")
        ax.axvline(0.0, color="0.4", lw=0.5)
        ax.set_xlim(lo, hi)
        # zoom on the tip: the criteria act at eta >= 0, where w is of order 1
        ax.set_ylim(-0.5, y_max)
        ax.set_xlabel(LABELS["eta"])
        ax.set_ylabel(LABELS["u_us"])
        ax.set_title(title(p))
        note_not_drawn(ax, missing)
        legend_drawn(ax, loc="upper right", frameon=True, framealpha=0.9, edgecolor="none")
        return finish(fig)


def fig_itdipara(profiles: xr.Dataset, incubation: xr.Dataset, *, tau=5.0, speeds=(0.14, 0.2),
                 eta_range=(-2.0, 6.0)):
    """fig:itdipara: u/u_s at tau = 5, v = 0.14 and 0.2, incubation window [0, v tau] shaded."""

    def shade(ax, eta, u_us, color, sel, v, p):
        # the area under u/u_s over the window is what eq:itchain averages
        win = (eta >= 0.0) & (eta <= v * p + 1e-12)
        ax.fill_between(eta[win], 0.0, u_us[win], color=color, alpha=0.25, lw=0)

    return _dipara(profiles, incubation, "tau", tau, speeds, eta_range, shade,
                   lambda p: rf"$\tau v_c = {fmt(p)}$; shaded: $u/u_s$ on $[0, v\tau]$")


def fig_tbdipara(profiles: xr.Dataset, tuler_butcher: xr.Dataset, *, D=0.03,  # noqa: N803
                 speeds=(0.14, 0.2), eta_range=(-2.0, 6.0)):
    """fig:tbdipara: u/u_s at D = 0.03, v = 0.14 and 0.2; overstretch u > u_s (eta > 0) shaded,
    the integrand region of eq:tbcr."""

    def shade(ax, eta, u_us, color, sel, v, p):
        ahead = eta >= 0
        ax.fill_between(eta[ahead], 1.0, u_us[ahead], where=u_us[ahead] > 1.0, color=color,
                        alpha=0.3, lw=0, interpolate=True)

    return _dipara(profiles, tuler_butcher, "D", D, speeds, eta_range, shade,
                   lambda p: rf"$D v_c = {fmt(p)}$; shaded: overstretch $u > u_s$, $\eta > 0$")

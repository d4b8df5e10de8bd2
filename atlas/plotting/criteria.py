"""Figures of the history-dependent criteria, from the criterion cubes and ``profiles.nc``: the
strength ratio (or opening) versus v for any criterion (``fig_ratio``; the paper's fig:usu0it,
fig:usu0tb), the force versus v (``fig_force``; fig:fvsit, fig:fvstb; thick = admissible), and
the profiles that show u0 < u_s at low speed (fig:itdipara with the incubation window,
fig:tbdipara with the overstretch areas).

A criterion with one parameter gives one family of curves; with two, one panel per drawn value
of the second parameter (the same colours per value of the first, legend once); further
parameters are held at their first grid value (said in the panel title).

Values are read from the cubes and selected at the nearest grid point; the value actually
used is the one in the legend. Units: v in v_c, tau and D in spacing/v_c, eta in lattice
spacings, u/u_s, F/(k u_s).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from atlas.plotting.steady import LOAD_LABELS, force_ylim
from atlas.plotting.style import (
    COLORS,
    LABELS,
    component_names,
    drawn_handles,
    figure_load,
    figure_style,
    finish,
    first_component,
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
    "PAPER_VALUES",
    "TB_DS",
    "curve_values",
    "fig_force",
    "fig_ratio",
    "panels",
    "symbol",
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

#: the paper's parameter values per built-in criterion (first parameter)
PAPER_VALUES = {"incubation": IT_TAUS, "tuler_butcher": TB_DS}
#: TeX symbol of a parameter and of its value in the atlas units (times are tau v_c, D v_c)
SYMBOLS = {"tau": (r"\tau", r"\tau v_c"), "D": ("D", "D v_c")}


_GREEK = {
    "alpha",
    "beta",
    "gamma",
    "delta",
    "epsilon",
    "eta",
    "theta",
    "kappa",
    "lambda",
    "mu",
    "nu",
    "xi",
    "pi",
    "rho",
    "sigma",
    "tau",
    "phi",
    "chi",
    "psi",
    "omega",
}


def tex_name(name: str) -> str:
    """A cube variable name as TeX math: Greek letters by name, the part after the first
    underscore as an upright subscript ('Psi_N' -> \\Psi_{\\mathrm{N}})."""
    base, _, sub = name.partition("_")
    base = f"\\{base}" if base.lower() in _GREEK else rf"\mathrm{{{base}}}"
    return base + (rf"_{{\mathrm{{{sub.replace('_', ' ')}}}}}" if sub else "")


def symbol(par: str, value: bool = False) -> str:
    """TeX symbol of parameter ``par`` (``value=True``: the dimensionless value, e.g. tau v_c)."""
    sym, val = SYMBOLS.get(par, (par, par))
    return val if value else sym


def curve_values(crit, coord: xr.DataArray, n: int = 6) -> list[float]:
    """Grid values of a parameter to draw: the paper's for the built-ins' first parameter, else
    about ``n`` values evenly spread over the grid's indices."""
    wanted = PAPER_VALUES.get(crit.name)
    if wanted is not None and coord.name == crit.parameter_names[0]:
        return nearest_values(coord, wanted)
    grid = np.asarray(coord.values, dtype=float)
    index = np.unique(np.linspace(0, grid.size - 1, min(n, grid.size)).round().astype(int))
    return [float(grid[i]) for i in index]


def panels(crit, cube: xr.Dataset, n: int = 4) -> list[tuple[str | None, dict]]:
    """(title, selection) per panel: one panel for a one-parameter criterion, else one per drawn
    value of the second parameter, further parameters at their first grid value."""
    params = crit.parameter_names
    if len(params) < 2:
        return [(None, {})]
    fixed = {p: float(cube[p].values[0]) for p in params[2:]}
    out = []
    for value in curve_values(crit, cube[params[1]], n):
        sel = {params[1]: value, **fixed}
        title = ", ".join(f"${symbol(p, True)} = {fmt(x)}$" for p, x in sel.items())
        out.append((title, sel))
    return out


def _paper_load(ds: xr.Dataset, load: str | None) -> str | None:
    """The load of the paper's force figures (fig:fvsit, fig:fvstb): ``load`` if given, else
    the paper's eq:fove0 convention when the cube has it (they reproduce the paper's figures),
    else None (``figure_load``'s choice)."""
    if load is None and PAPER_LOAD in [str(x) for x in ds["load"].values]:
        return PAPER_LOAD
    return load


def _legend_above(fig, ax, title):
    """Legend in a band above the axes, so it never hides a curve."""
    handles, labels = drawn_handles(ax)  # only curves that were drawn, each once
    fig.legend(
        handles,
        labels,
        loc="outside upper center",
        ncols=3,
        title=title,
        title_fontsize=6,
        columnspacing=1.0,
        handlelength=1.6,
    )


def _brittle_reference(ax, profiles, y, label):
    thick_thin(
        ax,
        profiles["v"].values,
        y,
        profiles["brittle_admissible"].values,
        color=COLORS["brittle"],
        ls="--",
        label=label,
    )


def _panel_axes(n: int):
    """One axis (the paper's single-panel layout) or ``n`` stacked panels sharing v."""
    if n == 1:
        fig, ax = new_figure(2.9)
        return fig, [ax]
    fig, axes = new_figure(1.5 * n + 0.9, nrows=n, sharex=True)
    return fig, list(axes)


def _brittle_label(crit) -> str:
    limit = ", ".join(rf"{symbol(p)} \to {fmt(x)}" for p, x in crit.brittle_limit.items())
    return rf"${limit}$ (ideally brittle)" if limit else "ideally brittle"


def _curve_figure(crit, cube, profiles, wanted, variable, brittle_y, ylabel, note, *, ylim=None):
    """Curves ``variable`` versus v for the drawn values of the first parameter, one panel per
    value of the second; thick where admissible; the brittle reference dashed. A criterion
    without parameters gives one curve."""
    par = crit.parameter_names[0] if crit.parameters else None
    v = cube["v"].values
    if par is None:
        values = [None]
    else:
        values = (
            nearest_values(cube[par], wanted)
            if wanted is not None
            else curve_values(crit, cube[par])
        )
    with figure_style():
        layout = panels(crit, cube)
        fig, axes = _panel_axes(len(layout))
        for k, (ax, (title, fixed)) in enumerate(zip(axes, layout, strict=True)):
            sub = cube.sel(fixed) if fixed else cube
            first = k == 0  # legend entries once: the colours mean the same in every panel
            _brittle_reference(ax, profiles, brittle_y, _brittle_label(crit) if first else None)
            for i, p in enumerate(values):
                sel = sub if par is None else sub.sel({par: p})
                label = crit.label if par is None else rf"${symbol(par, True)} = {fmt(p)}$"
                thick_thin(
                    ax,
                    v,
                    sel[variable].values,
                    sel["admissible"].values,
                    color=f"C{i + 1}",
                    label=label if first else None,
                )
            ax.set_xlim(0, 1)
            if ylim is not None:
                drawn = sub if par is None else sub.sel({par: values})
                ax.set_ylim(*ylim(drawn[variable].values))
            if len(layout) == 1:
                ax.set_xlabel(LABELS["v"])
            if title:
                ax.set_title(title, loc="left", pad=2, fontsize=6)
            ax.set_ylabel(ylabel)
        if len(layout) > 1:
            axes[-1].set_xlabel(LABELS["v"])
        _legend_above(fig, axes[0], note)
        return finish(fig)


def fig_ratio(
    crit,
    cube: xr.Dataset,
    profiles: xr.Dataset,
    *,
    wanted=None,
    variable=None,
    ylabel=None,
    note="thick: admissible",
):
    """The strength ratio u_s/u0 (or ``variable``, e.g. the opening) of any criterion versus v;
    thick where admissible, the brittle criterion (ratio 1) dashed."""
    variable = variable or crit.ratio_name
    if ylabel is None:
        args = ", ".join(["v", *(symbol(p) for p in crit.parameter_names)])
        ratio = tex_name(crit.ratio_name)
        ylabel = (
            rf"$u_0/u_s = 1/{ratio}({args})$"
            if variable == "opening"
            else rf"${ratio}({args}) = u_s/u_0$"
        )
    return _curve_figure(
        crit, cube, profiles, wanted, variable, np.ones(profiles["v"].size), ylabel, note
    )


def fig_force(crit, cube: xr.Dataset, profiles: xr.Dataset, *, wanted=None, load=None):
    """F/(k u_s) = (F/(k u0))/ratio of any criterion versus v for one load case (default
    ``style.figure_load``'s: the remote point force, the maps' load); thick where admissible."""
    load = figure_load(cube, load)
    # u0 = u_s: F/(k u_s) = F/(k u0); several forces: the first component's (it sets the speed)
    brittle = first_component(profiles["force_ratio"].sel(load=load)).values
    sub = cube.drop_vars("force").assign(
        force=first_component(cube["force"].sel(load=load, drop=True))
    )
    v = cube["v"].values

    def ylim(values):
        # the low-speed, non-monotonic part is the paper's point; large tau/D diverge early
        return force_ylim([values, brittle], v, v_max=0.6)

    return _curve_figure(
        crit,
        sub,
        profiles,
        wanted,
        "force",
        brittle,
        LABELS["F_us"],
        f"load: {LOAD_LABELS.get(load, load)}{_component_note(profiles)}; thick: admissible",
        ylim=ylim,
    )


def _component_note(ds: xr.Dataset) -> str:
    names = component_names(ds)
    return "" if names == [None] else f" on {names[0]}"


def _criterion(name: str):
    # lazy: keeps numba, scipy off this module's import
    from atlas.criteria.registry import get_criterion

    return get_criterion(name)


def fig_usu0it(incubation: xr.Dataset, profiles: xr.Dataset, *, taus=IT_TAUS):
    """fig:usu0it: Psi(v, tau) = u_s/u0 (eq:itchain) versus v; thick where IT-admissible."""
    return fig_ratio(
        _criterion("incubation"), incubation, profiles, wanted=taus, ylabel=LABELS["Psi"]
    )


def fig_fvsit(incubation: xr.Dataset, profiles: xr.Dataset, *, taus=IT_TAUS, load=None):
    """fig:fvsit: F/(k u_s) = Phi/Psi (eq:itforce) versus v; thick where IT-admissible.

    ``load`` defaults to the paper's eq:fove0 convention when the cube has it (the paper's
    figure); the legend names the load case.
    """
    load = _paper_load(incubation, load)
    return fig_force(_criterion("incubation"), incubation, profiles, wanted=taus, load=load)


def fig_usu0tb(tuler_butcher: xr.Dataset, profiles: xr.Dataset, *, Ds=TB_DS):  # noqa: N803
    """fig:usu0tb: the opening u0/u_s = 1/Lambda(v, D) (eq:lambda) versus v; thick = admissible."""
    return fig_ratio(
        _criterion("tuler_butcher"),
        tuler_butcher,
        profiles,
        wanted=Ds,
        variable="opening",
        ylabel=LABELS["opening_tb"],
        note="thin: unphysical",
    )


def fig_fvstb(tuler_butcher: xr.Dataset, profiles: xr.Dataset, *, Ds=TB_DS, load=None):  # noqa: N803
    """fig:fvstb: F/(k u_s) = Phi/Lambda (eq:TBforce) versus v; thick where TB-admissible.
    ``load`` defaults to the paper's eq:fove0 convention when the cube has it, as fig_fvsit."""
    load = _paper_load(tuler_butcher, load)
    return fig_force(_criterion("tuler_butcher"), tuler_butcher, profiles, wanted=Ds, load=load)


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
            ax.plot(
                eta,
                u_us,
                color=color,
                label=rf"$v/v_c = {fmt(got['v'])}$, $u_0/u_s = {opening:.3f}$ ({status})",
            )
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


def fig_itdipara(
    profiles: xr.Dataset,
    incubation: xr.Dataset,
    *,
    tau=5.0,
    speeds=(0.14, 0.2),
    eta_range=(-2.0, 6.0),
):
    """fig:itdipara: u/u_s at tau = 5, v = 0.14 and 0.2, incubation window [0, v tau] shaded."""

    def shade(ax, eta, u_us, color, sel, v, p):
        # the area under u/u_s over the window is what eq:itchain averages
        win = (eta >= 0.0) & (eta <= v * p + 1e-12)
        ax.fill_between(eta[win], 0.0, u_us[win], color=color, alpha=0.25, lw=0)

    return _dipara(
        profiles,
        incubation,
        "tau",
        tau,
        speeds,
        eta_range,
        shade,
        lambda p: rf"$\tau v_c = {fmt(p)}$; shaded: $u/u_s$ on $[0, v\tau]$",
    )


def fig_tbdipara(
    profiles: xr.Dataset,
    tuler_butcher: xr.Dataset,
    *,
    D=0.03,  # noqa: N803
    speeds=(0.14, 0.2),
    eta_range=(-2.0, 6.0),
):
    """fig:tbdipara: u/u_s at D = 0.03, v = 0.14 and 0.2; overstretch u > u_s (eta > 0) shaded,
    the integrand region of eq:tbcr."""

    def shade(ax, eta, u_us, color, sel, v, p):
        ahead = eta >= 0
        ax.fill_between(
            eta[ahead],
            1.0,
            u_us[ahead],
            where=u_us[ahead] > 1.0,
            color=color,
            alpha=0.3,
            lw=0,
            interpolate=True,
        )

    return _dipara(
        profiles,
        tuler_butcher,
        "D",
        D,
        speeds,
        eta_range,
        shade,
        lambda p: rf"$D v_c = {fmt(p)}$; shaded: overstretch $u > u_s$, $\eta > 0$",
    )

"""Figure of the horizontal links: rho*(v), the link strength u_h/u_s each steady state needs.

rho* (atlas.links.strength) for the brittle criterion and for IT tau in {1, 5} and TB D in {0.03,
0.1} (nearest grid values, named in the legend), against v/v_c; thick where the bonds' criterion
admits the state (the paper's convention), thin where it does not; the dotted line rho = 1 is "the
same dynamic resistance as the vertical bonds". Reads ``link_strength_needed`` from the cubes
(profiles.nc for brittle, incubation.nc and tuler_butcher.nc); computes no physics.
"""

from __future__ import annotations

from pathlib import Path

import xarray as xr

from atlas.cubes.io import find_cube, read_cube
from atlas.plotting.style import (
    COLORS,
    LABELS,
    figure_style,
    finish,
    nearest_values,
    new_figure,
    thick_thin,
)

__all__ = ["IT_TAUS", "TB_DS", "fig_links", "link_curves"]

IT_TAUS = (1.0, 5.0)
TB_DS = (0.03, 0.1)


def link_curves(
    profiles: xr.Dataset,
    incubation: xr.Dataset | None = None,
    tuler_butcher: xr.Dataset | None = None,
) -> list[dict]:
    """[{label, criterion, v, rho, admissible}] for the figure's curves, read from the cubes'
    ``link_strength_needed`` (profiles.nc for brittle; the criterion cubes for IT and TB)."""
    v = profiles["v"].values
    out = [
        dict(
            label="brittle",
            criterion="brittle",
            v=v,
            rho=profiles["link_strength_needed"].values,
            admissible=profiles["brittle_admissible"].values.astype(bool),
        )
    ]
    for ds, name, par, wanted, sym, short in (
        (incubation, "incubation", "tau", IT_TAUS, r"\tau", "IT"),
        (tuler_butcher, "tuler_butcher", "D", TB_DS, "D", "TB"),
    ):
        if ds is None:
            continue
        got = nearest_values(ds[par], wanted)
        sub = ds.sel({par: got})
        for x in got:
            col = sub.sel({par: x})
            out.append(
                dict(
                    label=f"{short} ${sym}$ = {x:g}",
                    criterion=name,
                    v=col["v"].values,
                    rho=col["link_strength_needed"].values,
                    admissible=col["admissible"].values.astype(bool),
                )
            )
    return out


def fig_links(profiles, incubation=None, tuler_butcher=None, curves=None):
    """rho*(v) per criterion (see the module docstring); returns the Figure."""
    curves = link_curves(profiles, incubation, tuler_butcher) if curves is None else curves
    styles = {"brittle": ("-",), "incubation": ("-", "--"), "tuler_butcher": ("-", "--")}
    seen: dict[str, int] = {}
    with figure_style():
        fig, ax = new_figure(height=2.8)
        for c in curves:
            k = seen.get(c["criterion"], 0)
            seen[c["criterion"]] = k + 1
            ls = styles[c["criterion"]][k % len(styles[c["criterion"]])]
            thick_thin(
                ax,
                c["v"],
                c["rho"],
                c["admissible"],
                color=COLORS[c["criterion"]],
                ls=ls,
                label=c["label"],
            )
        ax.axhline(1.0, color=COLORS["threshold"], ls=":", lw=0.8)
        ax.text(
            0.03,
            1.02,
            r"$\rho = 1$",
            fontsize=6,
            color=COLORS["threshold"],
            transform=ax.get_yaxis_transform(),
            va="bottom",
        )
        ax.set_xlabel(LABELS["v"])
        ax.set_ylabel(r"link strength needed $\rho^* = u_h/u_s$")
        ax.set_ylim(0.8, 4.0)
        ax.set_xlim(0.0, 1.0)
        ax.legend(fontsize=6, loc="lower right", ncol=2)
        finish(fig)
    return fig


def main(cube_dir="outputs", out="outputs/figures/links") -> list[Path]:
    """Draw the figure from the cubes in ``cube_dir`` and save PNG + PDF."""
    # lazy: cycle: atlas.plotting.style imports atlas.plotting.links
    from atlas.plotting.style import save_figure

    d = Path(cube_dir)
    prof = read_cube(find_cube(d, "profiles"), "profiles")
    it_path, tb_path = find_cube(d, "incubation"), find_cube(d, "tuler_butcher")
    it = read_cube(it_path, "incubation") if it_path.exists() else None
    tb = read_cube(tb_path, "tuler_butcher") if tb_path.exists() else None
    return save_figure(fig_links(prof, it, tb), out)

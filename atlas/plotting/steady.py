"""Steady-state figures from ``profiles.nc``: G0/G (fig:err1), force per load case (fig:fvs1),
profiles around the brittle threshold (fig:dispb) and the waves radiated ahead.

Each function takes the cube(s) as xarray Datasets and returns a matplotlib Figure; it reads
values only (never calls the physics). Units: v in v_c, eta in lattice spacings, w = u/u0.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from atlas.plotting.style import (
    COLORS,
    LABELS,
    component_names,
    figure_style,
    finish,
    fmt,
    legend_drawn,
    nearest,
    nearest_values,
    new_figure,
    shade_no_steady,
    speed_xlim,
    thick_thin,
)

__all__ = ["fig_err1", "fig_fvs1", "fig_dispb", "fig_waves", "LOAD_LABELS", "force_ylim"]

#: legend text per load case (names from atlas.LOAD_CASES, stored in the cube's load coordinate)
LOAD_LABELS = {
    "far_field_tension": "far-field tension",
    "remote_point_force": "remote point force",
    "incident_wave": r"incident wave (strain $a/u_0$)",
    "paper_eq5": r"paper's eq:fove0 $\Phi(v)$ (convention)",
}

#: load-case colours (kept apart from the speed colours C1-C3 of fig:err1/fig:dispb)
LOAD_COLORS = ("#000000", "#0072B2", "#CC79A7", "#009E73")

#: speeds highlighted in fig:err1/fig:fvs1 and drawn in fig:dispb (paper, section 2.1)
DISPB_SPEEDS = (0.2, 0.3, 0.47)


def _load_names(ds: xr.Dataset) -> list[str]:
    return [str(x) for x in ds["load"].values]


def force_ylim(curves, v, *, v_max: float = 0.9) -> tuple[float, float]:
    """y-range for force curves that diverge as v -> 1: up to their largest value for v <= v_max
    (down to their smallest where some are negative, a lattice whose chains pull apart, but
    not below -2 times the top)."""
    v = np.asarray(v, dtype=float)
    keep = v <= v_max if np.any(v <= v_max) else np.ones_like(v, dtype=bool)
    vals = np.concatenate([np.asarray(c, dtype=float)[keep].ravel() for c in curves])
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return 0.0, 1.0
    hi = float(1.08 * vals.max())
    # a force that diverges downwards (a chain's force as v approaches its speed) is cut at
    # twice the top, so the other curves stay readable
    lo = float(min(0.0, 1.08 * vals.min()))
    return (max(lo, -2.0 * hi) if hi > 0 else lo), hi


def fig_err1(profiles: xr.Dataset):
    """fig:err1: G0/G versus v, with the speeds of fig:dispb marked and the speeds without a
    steady state shaded."""
    v = profiles["v"].values
    g0_g = 1.0 / profiles["energy_ratio"].values  # the cube stores G/G0
    with figure_style():
        fig, ax = new_figure(2.3)
        shade_no_steady(ax, profiles)
        ax.plot(v, g0_g, color="C0", label=r"$G_0/G$")
        # distinct grid speeds: on a coarse grid two wanted speeds may select one
        for i, want in enumerate(nearest_values(profiles["v"], DISPB_SPEEDS)):
            sel, got = nearest(profiles["energy_ratio"], v=want)
            ax.plot(
                got["v"],
                1.0 / float(sel),
                "o",
                color=f"C{i + 1}",
                ms=3.5,
                label=rf"$v/v_c = {fmt(got['v'])}$",
            )
        ax.set_xlim(*speed_xlim(v))
        ax.set_ylim(0, 1.02 * max(1.0, float(np.nanmax(g0_g))))
        ax.set_xlabel(LABELS["v"])
        ax.set_ylabel(LABELS["G0_G"])
        legend_drawn(ax, loc="upper right")
        return finish(fig)


def fig_fvs1(profiles: xr.Dataset):
    """fig:fvs1: F/(k u0) versus v for every load case in the cube; thick = brittle-admissible.

    The paper's eq:fove0 (load case ``paper_eq5``) is dashed and labelled as a convention: it is
    sqrt(2) times the remote point-force relation (docs/physics.md). A lattice with several
    forces (a ``load_component`` dimension) draws one curve per component, the first solid, the
    others dotted and dash-dotted; speeds without a steady state are shaded.
    """
    v = profiles["v"].values
    admissible = profiles["brittle_admissible"].values
    loads = _load_names(profiles)
    force_ratio = profiles["force_ratio"]
    comps = component_names(profiles)
    with figure_style():
        fig, ax = new_figure(2.5)
        shade_no_steady(ax, profiles)
        for i, load in enumerate(loads):
            color = LOAD_COLORS[i % len(LOAD_COLORS)]
            for j, comp in enumerate(comps):
                y = force_ratio.sel(load=load)
                if comp is not None:
                    y = y.sel(load_component=comp)
                ls = "--" if load == "paper_eq5" else ("-", ":", "-.")[j % 3]
                label = LOAD_LABELS.get(load, load) + ("" if comp is None else f", {comp}")
                thick_thin(ax, v, y.values, admissible, color=color, ls=ls, label=label)
        # the speeds of fig:dispb, as in the paper's figure, each grid speed once
        for want in nearest_values(force_ratio["v"], DISPB_SPEEDS):
            sel, got = nearest(force_ratio, v=want)
            ax.plot(
                np.full(sel.size, got["v"]),
                sel.values.ravel(),
                "o",
                color="0.15",
                mfc="white",
                ms=3,
                mew=0.7,
                zorder=3,
            )
        ax.set_xlim(*speed_xlim(v))
        ax.set_ylim(*force_ylim([force_ratio.values], v))
        ax.set_xlabel(LABELS["v"])
        ax.set_ylabel(LABELS["F_u0"])
        legend_drawn(ax, loc="upper left", title="thick: brittle-admissible", title_fontsize=6)
        return finish(fig)


def fig_dispb(
    profiles: xr.Dataset, *, speeds=DISPB_SPEEDS, eta_range=(-10.0, 10.0), y_max: float = 3.0
):
    """fig:dispb: w = u/u0 over eta at the speeds nearest 0.2, 0.3, 0.47, threshold w = 1."""
    with figure_style():
        fig, ax = new_figure(2.4)
        lo, hi = eta_range
        for i, want in enumerate(nearest_values(profiles["v"], speeds)):
            sel, got = nearest(profiles[["w", "brittle_admissible"]], v=want)
            part = sel["w"].sel(eta=slice(lo, hi))
            status = "admissible" if bool(sel["brittle_admissible"]) else "not admissible"
            ax.plot(
                part["eta"], part, color=f"C{i + 1}", label=rf"$v/v_c = {fmt(got['v'])}$ ({status})"
            )
        ax.axhline(
            1.0, color=COLORS["threshold"], lw=0.8, ls=":", label=r"threshold $u = u_s = u_0$"
        )
        ax.axvline(0.0, color="0.4", lw=0.5)
        ax.set_xlim(lo, hi)
        # the story is ahead of the tip (w crossing 1 at v = 0.2): clip the linear rise behind
        ax.set_ylim(-0.4, y_max)
        ax.set_xlabel(LABELS["eta"])
        ax.set_ylabel(LABELS["w"])
        legend_drawn(ax, loc="upper right", frameon=True, framealpha=0.9, edgecolor="none")
        return finish(fig)


def fig_waves(profiles: xr.Dataset):
    """Amplitudes of the non-decaying waves radiated ahead (and behind, if the cube has them).

    Reads ``wave_amplitude_ahead(v, wave)`` and ``wave_number_ahead(v, wave)`` (zero entries pad
    speeds with fewer waves); optional ``wave_amplitude_behind``/``wave_number_behind``. Each
    wave is a point coloured by its wavenumber; the black line is the sum of the amplitudes
    ahead, the sup of w far ahead (what the TB integral and the brittle check see at infinity).
    """
    sides = [s for s in ("ahead", "behind") if f"wave_amplitude_{s}" in profiles]
    if "ahead" not in sides:
        raise ValueError("profiles cube has no wave_amplitude_ahead: rerun the profiles stage")
    v = profiles["v"].values
    kmax = max(float(np.nanmax(profiles[f"wave_number_{s}"].values)) for s in sides)
    with figure_style():
        fig, axes = new_figure(1.5 * len(sides) + 0.5, nrows=len(sides), sharex=True, squeeze=False)
        for ax, side in zip(axes[:, 0], sides, strict=True):
            amp = profiles[f"wave_amplitude_{side}"].transpose("v", ...).values
            k = profiles[f"wave_number_{side}"].transpose("v", ...).values
            vv = np.broadcast_to(v[:, None], amp.shape)
            real = amp > 0  # zero entries pad speeds with fewer waves
            sc = ax.scatter(
                vv[real],
                amp[real],
                c=k[real],
                s=5.0,
                vmin=0,
                vmax=kmax,
                cmap="viridis",
                linewidths=0,
                zorder=3,
            )
            if side == "ahead":
                total = amp.sum(axis=1)
                ax.plot(
                    v,
                    np.where(total > 0, total, np.nan),
                    color="k",
                    lw=0.8,
                    label=r"$\sum A$ = sup of $u/u_0$ far ahead",
                )
                legend_drawn(ax, loc="upper right")
                ax.set_ylim(0, 1.25 * max(float(np.max(total)), 1e-3))
            else:  # the waves behind grow without bound as v -> 1
                ax.set_yscale("log")
            ax.set_ylabel(rf"$A/u_0$ {side} ($\eta {'>' if side == 'ahead' else '<'} 0$)")
        axes[-1, 0].set_xlim(0, 1)
        axes[-1, 0].set_xlabel(LABELS["v"])
        fig.colorbar(
            sc,
            ax=axes[:, 0].tolist(),
            label=r"wavenumber $k$ (1/spacing)",
            shrink=0.9,
            pad=0.02,
            aspect=30,
        )
        return finish(fig)

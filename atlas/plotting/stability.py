"""Stability map figure: the stability of the steady states over the admissibility maps.

Reads ``stability.nc`` (stage "stability") and, where given, ``admissibility.nc``. One panel
per criterion (and per value of a criterion's second parameter: generalised TB per p,
structural-temporal per d): the admissibility mask over (v, parameter) as the background (grey
not admissible, a light tint admissible; brittle: a band over v), and each measured steady
state as a point: admissible and stable (filled), admissible but unstable (crosses), marginal
(hollow). States run only for the decay law (role "law") are left out.

Units: v in v_c, tau and D in spacing/v_c, d in lattice spacings.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from atlas.cubes import schema as md
from atlas.plotting.style import LABELS, figure_style, finish, new_figure

__all__ = ["STABILITY_STYLE", "plot_stability_map"]

#: label code (flag value of ``stability``) -> (name, marker, colour, filled)
STABILITY_STYLE = {
    0: ("admissible and stable", "o", "#1b9e77", True),
    1: ("marginal", "o", "#7570b3", False),
    2: ("admissible but unstable", "x", "#d95f02", True),
}
_ADMISSIBLE = "#e3ecf7"
_NOT_ADMISSIBLE = "#c8c8c8"
_PARAM_LABELS = {"tau": LABELS["tau"], "D": LABELS["D"], "d": r"structural length $d$"}


def _panels(ds: xr.Dataset):
    """[(criterion, (y parameter or None), {second parameter: value} or {})] in cube order."""
    from atlas.criteria.registry import get_criterion  # the declarations (parameter names)

    role = np.array([str(x) for x in ds.role.values])
    crit = np.array([str(x) for x in ds.criterion.values])
    out = []
    for name in dict.fromkeys(crit[role == "map"]):
        names = get_criterion(name).parameter_names
        if len(names) < 2:
            out.append((name, names[0] if names else None, {}))
            continue
        second = names[1]
        sel = (role == "map") & (crit == name)
        for value in sorted(set(ds[second].values[sel].tolist())):
            out.append((name, names[0], {second: float(value)}))
    return out


def _mask(adm: xr.Dataset | None, name: str, fixed: dict):
    """The admissibility mask of criterion ``name`` from the admissibility cube (dims v and
    its first parameter), the second parameter at the value nearest ``fixed``; None if absent."""
    if adm is None:
        return None
    # lazy: keeps numba, scipy off this module's import
    from atlas.criteria.registry import get_criterion

    view = md.admissibility_view(adm, get_criterion(name))
    if name not in view:
        return None
    mask = view[name]
    for par, value in fixed.items():
        mask = mask.sel({par: value}, method="nearest")
    return mask


def _background(ax, mask, ypar):
    from matplotlib.colors import ListedColormap

    cmap = ListedColormap([_NOT_ADMISSIBLE, _ADMISSIBLE])
    v = mask.v.values
    if ypar is None:
        ax.pcolormesh(
            v,
            [0.0, 1.0],
            np.vstack([mask.values, mask.values]).astype(float),
            cmap=cmap,
            vmin=0,
            vmax=1,
            shading="nearest",
            rasterized=True,
        )
        return
    y = mask[ypar].values
    ax.pcolormesh(
        v,
        y,
        mask.transpose(ypar, "v").values.astype(float),
        cmap=cmap,
        vmin=0,
        vmax=1,
        shading="nearest",
        rasterized=True,
    )


def plot_stability_map(
    ds: xr.Dataset, admissibility: xr.Dataset | None = None, *, panel: float = 2.4, ncols: int = 4
):
    """The figure of the module docstring; ``admissibility``: the admissibility cube of the
    same lattice (None: the points alone)."""
    needed = ("criterion", "role", "speed", "stability")
    missing = [n for n in needed if n not in ds]
    if missing:
        raise ValueError(f"ds lacks the stability variables {missing}")
    layout = _panels(ds)
    if not layout:
        raise ValueError("ds has no map states to draw")
    rows = -(-len(layout) // ncols)
    cols = min(ncols, len(layout))
    role = np.array([str(x) for x in ds.role.values])
    crit = np.array([str(x) for x in ds.criterion.values])
    code = ds.stability.values.astype(int)
    speed = ds.speed.values
    with figure_style():
        fig, axes = new_figure(
            height=panel * rows, width=panel * cols, nrows=rows, ncols=cols, squeeze=False
        )
        for ax in axes.flat[len(layout) :]:
            ax.set_visible(False)
        for ax, (name, ypar, fixed) in zip(axes.flat, layout, strict=False):
            sel = (role == "map") & (crit == name)
            for par, value in fixed.items():
                sel &= np.isclose(ds[par].values, value)
            mask = _mask(admissibility, name, fixed)
            if mask is not None:
                _background(ax, mask, ypar)
            y = np.full(speed.shape, 0.5) if ypar is None else ds[ypar].values
            for c, (label, marker, color, filled) in STABILITY_STYLE.items():
                k = sel & (code == c)
                if np.any(k):
                    ax.plot(
                        speed[k],
                        y[k],
                        marker=marker,
                        ls="none",
                        ms=3.2,
                        mew=0.8,
                        mec=color,
                        mfc=color if filled else "none",
                        label=label,
                    )
            ax.set_xlim(0.0, 1.0)
            if ypar is None:
                ax.set_ylim(0.0, 1.0)
                ax.set_yticks([])
            else:
                ax.set_yscale("log")
                vals = ds[ypar].values[sel]
                lo, hi = float(np.nanmin(vals)), float(np.nanmax(vals))
                ax.set_ylim(lo / 1.6, hi * 1.6)
                ax.set_ylabel(_PARAM_LABELS.get(ypar, ypar))
            extra = ", ".join(f"{k} = {v:g}" for k, v in fixed.items())
            ax.set_title(
                name.replace("_", " ") + (f" ({extra})" if extra else ""), fontsize="x-small"
            )
            ax.set_xlabel(LABELS["v"])
        from matplotlib.lines import Line2D
        from matplotlib.patches import Patch

        key = [
            Line2D([], [], marker=m, ls="none", mec=col, mfc=col if f else "none", label=lab)
            for lab, m, col, f in STABILITY_STYLE.values()
        ]
        if admissibility is not None:
            key += [
                Patch(facecolor=_ADMISSIBLE, edgecolor="0.6", label="admissible"),
                Patch(facecolor=_NOT_ADMISSIBLE, edgecolor="0.6", label="not admissible"),
            ]
        fig.legend(
            handles=key,
            loc="outside lower center",
            ncol=len(key),
            fontsize="x-small",
            frameon=False,
        )
        fig.suptitle("stability of the steady states over the admissibility maps", fontsize="small")
        return finish(fig)

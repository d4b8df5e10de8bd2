"""Figure of a material fit (atlas fit --plot): data, fitted force-speed curve and its band.

Data with error bars (F/k in lattice spacings against v/v_c); the fitted relation
F/k = u_s Phi_load(v)/R(v, theta) solid where the criterion admits the steady state and dashed
grey where it does not; the band is the envelope of the curves inside the 95 % intervals.
Reads only the FitResult and the curve dictionary of ``atlas.analysis.fit.fit`` (no physics here).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from atlas.core.formatting import format_interval
from atlas.plotting.style import COLORS, LABELS, figure_style, finish, new_figure

__all__ = ["plot_fit"]


def _runs(mask):
    m = np.asarray(mask, dtype=bool)
    edges = np.diff(np.concatenate([[0], m.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def plot_fit(result, curve, data, path) -> Path:
    """Draw the fit and write it to ``path`` (temporary file, then rename)."""
    v, F, err = data
    path = Path(path)
    color = COLORS.get(result.criterion, "#1f5fbf")
    with figure_style():
        fig, ax = new_figure(height=2.7)
        cv, cf = curve["v"], np.where(np.isfinite(curve["force"]), curve["force"], np.nan)
        if "band_low" in curve:
            ax.fill_between(
                cv,
                curve["band_low"],
                curve["band_high"],
                color=color,
                alpha=0.18,
                lw=0,
                label="95 % band",
            )
        adm = np.asarray(curve["admissible"], dtype=bool)
        ax.plot(
            cv,
            np.where(~adm, cf, np.nan),
            color=COLORS["not_admissible"],
            ls="--",
            lw=1.0,
            label="not admissible",
        )
        for k, (a, b) in enumerate(_runs(adm)):  # solid pieces, one point past each end
            sl = slice(max(a - 1, 0) if a > 0 and not adm[a - 1] else a, min(b + 1, cv.size))
            ax.plot(cv[sl], cf[sl], color=color, lw=1.5, label="fit" if k == 0 else None)
        ax.errorbar(v, F, yerr=err, fmt="o", ms=3, color="k", capsize=2, lw=0.8, label="data")
        bad = ~np.asarray(result.admissible, dtype=bool)
        if np.any(bad):
            ax.plot(
                np.asarray(v)[bad],
                np.asarray(F)[bad],
                "x",
                color="#c8102e",
                ms=6,
                label="non-admissible at fit",
            )
        ax.set_xlabel(LABELS["v"])
        ax.set_ylabel(r"force $F/k$ (lattice spacings)")
        title = result.criterion
        if result.parameter is not None:
            # as many digits as the interval needs, ends rounded outwards (2.995 stays 2.995)
            val, lo, hi = format_interval(result.value, result.ci_low, result.ci_high)
            title += f": {result.parameter} = {val} [{lo}, {hi}]"
        us = result.us if result.us is not None else result.us_fixed
        if result.us is not None:
            val, lo, hi = format_interval(result.us, result.us_ci_low, result.us_ci_high)
            title += f", $u_s$ = {val} [{lo}, {hi}]"
        else:
            title += f", $u_s$ = {us:.6g} (fixed)"
        ax.set_title(title, fontsize=7)
        ax.legend(fontsize=6, loc="best")
        finish(fig)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp")
        fig.savefig(tmp, format=path.suffix.lstrip(".").lower(), dpi=200)
        tmp.replace(path)
    return path

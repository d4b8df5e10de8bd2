"""The list of atlas figures: file name, the paper figure it reproduces, what it reads, and
how to render it from the cubes (a mapping stage name -> Dataset)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import xarray as xr

from . import criteria, maps, steady

__all__ = ["FigureSpec", "FIGURES", "figure_names", "get"]


@dataclass(frozen=True)
class FigureSpec:
    """One figure: ``name`` is the file stem under outputs/figures/."""

    name: str
    paper: str | None  # the paper's figure label, or None for figures beyond the paper
    caption: str
    reads: Mapping[str, tuple[str, ...]]  # stage -> variables read
    draw: Callable[[Mapping[str, xr.Dataset]], object]
    optional: tuple[str, ...] = ()  # variables drawn only if present (stage.variable)

    @property
    def stages(self) -> tuple[str, ...]:
        return tuple(self.reads)

    def missing(self, cubes: Mapping[str, xr.Dataset]) -> list[str]:
        """``stage.variable`` entries this figure needs and the cubes do not have."""
        out = []
        for stage, names in self.reads.items():
            ds = cubes.get(stage)
            out += [f"{stage}.{n}" for n in names if ds is None or n not in ds]
        return out

    def render(self, cubes: Mapping[str, xr.Dataset]):
        miss = self.missing(cubes)
        if miss:
            raise ValueError(f"figure {self.name}: the cubes lack {miss}")
        return self.draw(cubes)


FIGURES: tuple[FigureSpec, ...] = (
    FigureSpec(
        "err1", "fig:err1", "Energy release ratio G0/G versus crack speed.",
        {"profiles": ("energy_ratio",)},
        lambda c: steady.fig_err1(c["profiles"]),
    ),
    FigureSpec(
        "fvs1", "fig:fvs1",
        "Force F/(k u0) versus crack speed for every load case (thick: brittle-admissible); "
        "the paper's eq:fove0 is drawn dashed as a labelled convention.",
        {"profiles": ("force_ratio", "brittle_admissible")},
        lambda c: steady.fig_fvs1(c["profiles"]),
    ),
    FigureSpec(
        "dispb", "fig:dispb",
        "Profiles u/u0 at v = 0.2, 0.3, 0.47 (nearest grid speeds) with the threshold u = u_s.",
        {"profiles": ("w", "brittle_admissible")},
        lambda c: steady.fig_dispb(c["profiles"]),
    ),
    FigureSpec(
        "admiss", "fig:admiss",
        "Admissible crack speeds: brittle, IT (blue) and TB (red) bars; grey = not admissible.",
        {"admissibility": ("brittle", "incubation", "tuler_butcher")},
        lambda c: maps.fig_admiss(c["admissibility"]),
    ),
    FigureSpec(
        "usu0it", "fig:usu0it", "Psi(v, tau) = u_s/u0 versus v; thick = IT-admissible.",
        {"incubation": ("Psi", "admissible"), "profiles": ("brittle_admissible",)},
        lambda c: criteria.fig_usu0it(c["incubation"], c["profiles"]),
    ),
    FigureSpec(
        "fvsit", "fig:fvsit",
        "F/(k u_s) = Phi/Psi versus v (paper's eq:fove0 load convention); thick = admissible.",
        {"incubation": ("force", "admissible"),
         "profiles": ("force_ratio", "brittle_admissible")},
        lambda c: criteria.fig_fvsit(c["incubation"], c["profiles"]),
    ),
    FigureSpec(
        "itdipara", "fig:itdipara",
        "u/u_s at tau = 5 for v = 0.14 and 0.2; incubation window [0, v tau] shaded.",
        {"profiles": ("w",), "incubation": ("opening", "admissible")},
        lambda c: criteria.fig_itdipara(c["profiles"], c["incubation"]),
    ),
    FigureSpec(
        "usu0tb", "fig:usu0tb", "Opening u0/u_s = 1/Lambda(v, D) versus v; thin = unphysical.",
        {"tuler_butcher": ("opening", "admissible"), "profiles": ("brittle_admissible",)},
        lambda c: criteria.fig_usu0tb(c["tuler_butcher"], c["profiles"]),
    ),
    FigureSpec(
        "fvstb", "fig:fvstb",
        "F/(k u_s) = Phi/Lambda versus v (paper's eq:fove0 load convention); thick = admissible.",
        {"tuler_butcher": ("force", "admissible"),
         "profiles": ("force_ratio", "brittle_admissible")},
        lambda c: criteria.fig_fvstb(c["tuler_butcher"], c["profiles"]),
    ),
    FigureSpec(
        "tbdipara", "fig:tbdipara",
        "u/u_s at D = 0.03 for v = 0.14 and 0.2; overstretch areas u > u_s ahead shaded.",
        {"profiles": ("w",), "tuler_butcher": ("opening", "admissible")},
        lambda c: criteria.fig_tbdipara(c["profiles"], c["tuler_butcher"]),
    ),
    FigureSpec(
        "map_incubation", None,
        "Incubation-time admissibility over (v, tau) with F/(k u_s) contours (remote point "
        "force) and tau*(v).",
        {"incubation": ("admissible", "force"), "admissibility": ("tau_star",)},
        lambda c: maps.fig_map_incubation(c["incubation"], c["admissibility"]),
    ),
    FigureSpec(
        "map_tuler_butcher", None,
        "Tuler-Butcher admissibility over (v, D) with F/(k u_s) contours (remote point force) "
        "and D*(v).",
        {"tuler_butcher": ("admissible", "force", "D_star")},
        lambda c: maps.fig_map_tuler_butcher(c["tuler_butcher"]),
    ),
    FigureSpec(
        "waves", None,
        "Amplitudes of the non-decaying waves radiated ahead of the tip (behind too when the "
        "cube has them), coloured by wavenumber.",
        {"profiles": ("wave_amplitude_ahead", "wave_number_ahead")},
        lambda c: steady.fig_waves(c["profiles"]),
        optional=("profiles.wave_amplitude_behind", "profiles.wave_number_behind"),
    ),
)

_BY_NAME = {f.name: f for f in FIGURES}


def figure_names() -> tuple[str, ...]:
    return tuple(_BY_NAME)


def get(name: str) -> FigureSpec:
    try:
        return _BY_NAME[name]
    except KeyError:
        raise ValueError(f"figure name must be one of {list(_BY_NAME)}, got {name!r}") from None

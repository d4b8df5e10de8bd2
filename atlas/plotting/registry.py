"""The list of atlas figures: file name, the paper figure it reproduces, what it reads, and
how to render it from the cubes (a mapping stage name -> Dataset).

The list follows the configured criteria (``figures_for``): the built-in incubation-time and
Tuler-Butcher criteria keep the paper's figures (usu0it, fvsit, itdipara, map_incubation, ...),
and any other criterion with a cube gets ``ratio_<name>``, ``force_<name>`` and ``map_<name>``
and its block of bars in ``admiss``, drawn from its declaration alone."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import xarray as xr

from atlas.cubes.schema import stage_criteria_default
from atlas.plotting import criteria, links, maps, steady

__all__ = ["FigureSpec", "FIGURES", "criterion_figures", "figure_names", "figures_for", "get"]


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


_STEADY: tuple[FigureSpec, ...] = (
    FigureSpec(
        "err1",
        "fig:err1",
        "Energy release ratio G0/G versus crack speed.",
        {"profiles": ("energy_ratio",)},
        lambda c: steady.fig_err1(c["profiles"]),
    ),
    FigureSpec(
        "fvs1",
        "fig:fvs1",
        "Force F/(k u0) versus crack speed for every load case (thick: brittle-admissible); "
        "the paper's eq:fove0 is drawn dashed as a labelled convention.",
        {"profiles": ("force_ratio", "brittle_admissible")},
        lambda c: steady.fig_fvs1(c["profiles"]),
    ),
    FigureSpec(
        "dispb",
        "fig:dispb",
        "Profiles u/u0 at v = 0.2, 0.3, 0.47 (nearest grid speeds) with the threshold u = u_s.",
        {"profiles": ("w", "brittle_admissible")},
        lambda c: steady.fig_dispb(c["profiles"]),
    ),
)

_WAVES = FigureSpec(
    "waves",
    None,
    "Amplitudes of the non-decaying waves radiated ahead of the tip (behind too when the "
    "cube has them), coloured by wavenumber.",
    {"profiles": ("wave_amplitude_ahead", "wave_number_ahead")},
    lambda c: steady.fig_waves(c["profiles"]),
    optional=("profiles.wave_amplitude_behind", "profiles.wave_number_behind"),
)

#: the paper's figures of the two built-in history-dependent criteria: (curves, map)
_PAPER: dict[str, tuple[tuple[FigureSpec, ...], FigureSpec]] = {
    "incubation": (
        (
            FigureSpec(
                "usu0it",
                "fig:usu0it",
                "Psi(v, tau) = u_s/u0 versus v; thick = IT-admissible.",
                {"incubation": ("Psi", "admissible"), "profiles": ("brittle_admissible",)},
                lambda c: criteria.fig_usu0it(c["incubation"], c["profiles"]),
            ),
            FigureSpec(
                "fvsit",
                "fig:fvsit",
                "F/(k u_s) = Phi/Psi versus v (paper's eq:fove0 load convention); thick = "
                "admissible.",
                {
                    "incubation": ("force", "admissible"),
                    "profiles": ("force_ratio", "brittle_admissible"),
                },
                lambda c: criteria.fig_fvsit(c["incubation"], c["profiles"]),
            ),
            FigureSpec(
                "itdipara",
                "fig:itdipara",
                "u/u_s at tau = 5 for v = 0.14 and 0.2; incubation window [0, v tau] shaded.",
                {"profiles": ("w",), "incubation": ("opening", "admissible")},
                lambda c: criteria.fig_itdipara(c["profiles"], c["incubation"]),
            ),
        ),
        FigureSpec(
            "map_incubation",
            None,
            "Incubation-time admissibility over (v, tau) with F/(k u_s) contours (remote point "
            "force) and tau*(v); sand = no steady state.",
            {"incubation": ("admissible", "force"), "admissibility": ("tau_star",), "profiles": ()},
            lambda c: maps.fig_map_incubation(
                c["incubation"], c["admissibility"], profiles=c.get("profiles")
            ),
            optional=("profiles.steady_state_exists",),
        ),
    ),
    "tuler_butcher": (
        (
            FigureSpec(
                "usu0tb",
                "fig:usu0tb",
                "Opening u0/u_s = 1/Lambda(v, D) versus v; thin = unphysical.",
                {"tuler_butcher": ("opening", "admissible"), "profiles": ("brittle_admissible",)},
                lambda c: criteria.fig_usu0tb(c["tuler_butcher"], c["profiles"]),
            ),
            FigureSpec(
                "fvstb",
                "fig:fvstb",
                "F/(k u_s) = Phi/Lambda versus v (paper's eq:fove0 load convention); thick = "
                "admissible.",
                {
                    "tuler_butcher": ("force", "admissible"),
                    "profiles": ("force_ratio", "brittle_admissible"),
                },
                lambda c: criteria.fig_fvstb(c["tuler_butcher"], c["profiles"]),
            ),
            FigureSpec(
                "tbdipara",
                "fig:tbdipara",
                "u/u_s at D = 0.03 for v = 0.14 and 0.2; overstretch areas u > u_s ahead shaded.",
                {"profiles": ("w",), "tuler_butcher": ("opening", "admissible")},
                lambda c: criteria.fig_tbdipara(c["profiles"], c["tuler_butcher"]),
            ),
        ),
        FigureSpec(
            "map_tuler_butcher",
            None,
            "Tuler-Butcher admissibility over (v, D) with F/(k u_s) contours (remote point "
            "force) and D*(v); sand = no steady state.",
            {"tuler_butcher": ("admissible", "force", "D_star"), "profiles": ()},
            lambda c: maps.fig_map_tuler_butcher(c["tuler_butcher"], profiles=c.get("profiles")),
            optional=("profiles.steady_state_exists",),
        ),
    ),
}


def _over(crit) -> str:
    params = crit.parameter_names
    if len(params) < 2:
        return ""
    return f"; one panel per drawn {params[1]}" + (
        f" ({', '.join(params[2:])} at their first grid value)" if len(params) > 2 else ""
    )


def criterion_figures(crit) -> tuple[tuple[FigureSpec, ...], FigureSpec | None]:
    """(curve figures, map) of one criterion: the paper's for the built-ins, else
    ``ratio_<name>``, ``force_<name>`` and ``map_<name>`` drawn from its declaration."""
    if crit.name in _PAPER:
        return _PAPER[crit.name]
    name, ratio = crit.name, crit.ratio_name
    args = ", ".join(["v", *crit.parameter_names])
    curves = (
        FigureSpec(
            f"ratio_{name}",
            None,
            f"{crit.long_name}: {ratio}({args}) = u_s/u0 versus v; thick = admissible"
            f"{_over(crit)}.",
            {name: (ratio, "admissible"), "profiles": ("brittle_admissible",)},
            lambda c, crit=crit: criteria.fig_ratio(crit, c[crit.name], c["profiles"]),
        ),
        FigureSpec(
            f"force_{name}",
            None,
            f"{crit.long_name}: F/(k u_s) = (F/(k u0))/{ratio} versus v (remote point force, "
            f"as the maps); thick = admissible{_over(crit)}.",
            {name: ("force", "admissible"), "profiles": ("force_ratio", "brittle_admissible")},
            lambda c, crit=crit: criteria.fig_force(crit, c[crit.name], c["profiles"]),
        ),
    )
    if not crit.parameters:
        return curves, None
    par = crit.parameter_names[0]
    star = f"{par}_star"
    reads = {name: ("admissible", "force")}
    boundary = ""
    if len(crit.parameters) == 1:
        if star in crit.extra_variables:
            reads = {name: ("admissible", "force", star)}
        else:
            reads = {**reads, "admissibility": (star,)}
        boundary = f" and {par}*(v)"
    figure_map = FigureSpec(
        f"map_{name}",
        None,
        f"{crit.long_name} admissibility over (v, {par}) with F/(k u_s) contours (remote point "
        f"force){boundary}{_over(crit)}; sand = no steady state.",
        {**reads, "profiles": ()},
        lambda c, crit=crit: maps.fig_map(
            crit, c[crit.name], c.get("admissibility"), profiles=c.get("profiles")
        ),
        optional=("profiles.steady_state_exists",),
    )
    return curves, figure_map


def figures_for(criteria_list) -> tuple[FigureSpec, ...]:
    """Every figure for these criteria (``AtlasConfig.cube_criteria``, in order): the steady
    figures, fig:admiss with one block of bars per criterion, each criterion's curves, the
    maps, and the radiated waves."""
    criteria_list = tuple(criteria_list)
    admiss = FigureSpec(
        "admiss",
        "fig:admiss",
        "Admissible crack speeds: brittle, then one block of bars per criterion (IT blue, TB "
        "red, as the paper); grey = not admissible; sand = no steady state (a forbidden band "
        "of the lattice, from the profiles' steady_state_exists).",
        {"admissibility": ("brittle", *(c.name for c in criteria_list)), "profiles": ()},
        lambda c: maps.fig_admiss(c["admissibility"], criteria_list, profiles=c.get("profiles")),
        optional=("profiles.steady_state_exists",),
    )
    parts = [criterion_figures(crit) for crit in criteria_list]
    curves = [spec for specs, _ in parts for spec in specs]
    maps_ = [m for _, m in parts if m is not None]
    return (*_STEADY, admiss, *curves, *maps_, _WAVES, links_figure(criteria_list))


def links_figure(criteria_list) -> FigureSpec:
    """rho*(v) of the horizontal links: brittle, and IT and TB where they are configured."""
    names = {c.name for c in criteria_list} & {"incubation", "tuler_butcher"}
    reads = {
        "profiles": ("link_strength_needed", "brittle_admissible"),
        **{n: ("link_strength_needed", "admissible") for n in sorted(names)},
    }
    return FigureSpec(
        "links",
        None,
        "Horizontal links: the link strength rho* = u_h/u_s each steady state needs (smallest "
        "rho at which no link between neighbouring masses meets the bonds' criterion, far "
        "field included) versus v, brittle, IT tau = 1, 5 and TB D = 0.03, 0.1; thick where "
        "the bonds admit the state; dotted: rho = 1.",
        reads,
        lambda c: links.fig_links(c["profiles"], c.get("incubation"), c.get("tuler_butcher")),
    )


#: the figures of the default configuration's criteria
FIGURES: tuple[FigureSpec, ...] = figures_for(stage_criteria_default())


def figure_names(specs=None) -> tuple[str, ...]:
    return tuple(f.name for f in (FIGURES if specs is None else specs))


def get(name: str, specs=None) -> FigureSpec:
    """The figure called ``name`` among ``specs`` (default: ``FIGURES``)."""
    specs = FIGURES if specs is None else specs
    for spec in specs:
        if spec.name == name:
            return spec
    raise ValueError(f"figure name must be one of {list(figure_names(specs))}, got {name!r}")


#: the swept-lattice figure (`make lattice-sweep`; not in the per-configuration list): reads the
#: lattice_sweep.nc of the gamma and of the beta sweep (atlas.plotting.lattice_sweep)
def _lattice_sweep_spec() -> FigureSpec:
    # lazy: cycle: atlas.plotting imports atlas.plotting.registry
    from atlas.plotting import lattice_sweep as ls

    return FigureSpec(
        "lattice_sweep",
        None,
        "Brittle threshold, speed of the G/G0 minimum and IT v_min(tau = 1, 5) in units of c "
        "against gamma (beta = 1) and against beta (gamma = 0).",
        {"lattice_sweep_gamma": ls.READS, "lattice_sweep_beta": ls.READS},
        lambda c: ls.fig_lattice_sweep([c["lattice_sweep_gamma"], c["lattice_sweep_beta"]]),
    )


LATTICE_SWEEP_FIGURE = _lattice_sweep_spec()

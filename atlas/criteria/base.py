"""The criterion interface: what a fracture criterion declares so the whole atlas follows from it.

A criterion is one object (a subclass of ``Criterion``). It declares

- its ``name`` (cube file ``<name>.nc``, configuration key, CLI name), a short ``label`` for
  legends ("IT", "TB"), a ``long_name`` and ``references``;
- the name and CF text of its strength ratio ``ratio = u_s/u0`` (``Psi`` for incubation time,
  ``Lambda`` for Tuler-Butcher) and of its admissibility mask;
- its parameter coordinates (``Parameter``: name, units text, valid range, default grid), one or
  more, spanning the outer grid on which it is evaluated;
- the steady-state functional ``evaluate(samples, grid)`` on the stored profile samples ahead of
  the tip (``atlas.steady.samples.AheadSamples``), vectorised over the parameter points: it returns
  the strength ratio and the admissibility (no bond ahead of the tip meets the criterion first, the
  undamped waves ahead included), plus any extra variables it declares;
- ``brittle_limit``: the parameter values in which it reduces to the ideally brittle criterion
  (checked by the tests of every registered criterion);
- optionally ``kernel(**params)``: its time-domain kernel for the simulator (``None``: the
  simulator cannot run this criterion; ``atlas.criteria.kernels`` is the protocol), and
  ``link_demand(history, grid)``: the same criterion on the horizontal links between
  neighbouring masses (``atlas.links``). The simulator and the links reach a criterion through
  these two hooks only.

Opening u0/u_s = 1/ratio and force F/(k u_s) = (F/(k u0))/ratio are computed here, once
(``opening_from_ratio``, ``force_from_ratio``), for every criterion.

Units: k = M = lattice spacing = v_c = 1; parameters and extras declare their own units text
(times such as tau and D are in units of spacing/v_c) and, as ``scale``, the machine-readable
form of it that the cubes carry as ``units_scale`` ("spacing / v_c").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

__all__ = [
    "Criterion",
    "Evaluation",
    "ExtraVariable",
    "LinkCriterionNotImplemented",
    "Parameter",
    "force_from_ratio",
    "grid_force",
    "solved_max",
    "opening_from_ratio",
]


class LinkCriterionNotImplemented(NotImplementedError):
    """The criterion has no horizontal-link functional (``Criterion.link_demand``)."""


@dataclass(frozen=True)
class Parameter:
    """One parameter coordinate of a criterion.

    ``name`` is the coordinate name in cubes and the configuration key (``[grid.<name>]``);
    ``lower``/``upper`` bound the valid range (open ends unless ``*_closed``); ``default_grid``
    is ``{"start", "stop", "step"}`` (stop included) or ``{"values": [...]}``.
    """

    name: str
    long_name: str
    description: str  # what the number is and its units, e.g. "... in units of spacing/v_c"
    default_grid: Mapping[str, Any]
    lower: float = 0.0
    upper: float = math.inf
    lower_closed: bool = False
    upper_closed: bool = False
    units: str = "1"  # CF units: everything is dimensionless in the atlas unit system
    #: what the number is measured in, the cubes' ``units_scale`` attribute (vocabulary:
    #: ``atlas.cubes.schema.SCALE_SYMBOLS``), e.g. "spacing / v_c" for a time, "spacing" for a
    #: length; "1" (the default) for a pure number such as an exponent
    scale: str = "1"

    @property
    def range_text(self) -> str:
        lo = "[" if self.lower_closed else "("
        hi = "]" if self.upper_closed else ")"
        return f"{self.name} in {lo}{self.lower:g}, {self.upper:g}{hi}"

    def validate(self, values, where: str = "") -> np.ndarray:
        """Finite float array inside the valid range, else ValueError naming the parameter."""
        prefix = f"{where}{self.name}"
        try:
            raw = np.asarray(values)
        except (TypeError, ValueError):  # ragged lists
            raw = np.asarray([None], dtype=object)
        # numbers only: strings, booleans and None are refused, never coerced
        if raw.dtype.kind not in "iuf":
            raise ValueError(
                f"{prefix} must be real numbers, got {values!r}; valid range {self.range_text}"
            )
        x = raw.astype(float)
        bad = ~np.isfinite(x)
        bad |= (x < self.lower) if self.lower_closed else (x <= self.lower)
        bad |= (x > self.upper) if self.upper_closed else (x >= self.upper)
        if np.any(bad):
            raise ValueError(
                f"{prefix} = {float(x[bad].ravel()[0])!r} is outside the valid range "
                f"{self.range_text}"
            )
        return x


@dataclass(frozen=True)
class ExtraVariable:
    """An extra cube variable a criterion writes (e.g. D_star(v)); dims are cube dims."""

    long_name: str
    description: str
    dims: tuple[str, ...]  # e.g. ("v",) or ("v", "D")
    units: str = "1"
    kind: str = "float"  # "float", "mask" (bool -> int8 with flag_values) or "count"
    #: the cubes' ``units_scale`` (see ``Parameter.scale``); "1" for pure numbers and masks
    scale: str = "1"


@dataclass(frozen=True)
class Evaluation:
    """Result of ``Criterion.evaluate`` for one speed.

    ``ratio`` (u_s/u0) and ``admissible`` have the shape of the outer parameter grid
    (len(p1), len(p2), ...); ``extras`` maps each declared extra variable to its value for this
    speed, shaped like its dims without the leading "v".
    """

    ratio: np.ndarray
    admissible: np.ndarray
    extras: Mapping[str, np.ndarray] = field(default_factory=dict)


class Criterion:
    """Base class of every fracture criterion (see the module docstring for the contract)."""

    name: ClassVar[str]
    label: ClassVar[str]
    long_name: ClassVar[str]
    references: ClassVar[str] = ""
    ratio_name: ClassVar[str]  # cube variable of u_s/u0, e.g. "Psi"
    ratio_long_name: ClassVar[str]
    ratio_description: ClassVar[str]  # the defining equation (paper label) in words
    admissible_description: ClassVar[str]
    parameters: ClassVar[tuple[Parameter, ...]] = ()
    extra_variables: ClassVar[Mapping[str, ExtraVariable]] = {}
    #: parameter values in which the criterion reduces to the ideally brittle one
    brittle_limit: ClassVar[Mapping[str, float]] = {}
    #: whether the generic criterion stage writes a cube ``<name>.nc`` for it
    has_cube: ClassVar[bool] = True
    #: (cube, variable) of the mask of a criterion without a cube that another cube carries
    #: (brittle: ("profiles", "brittle_admissible")); None otherwise
    mask_source: ClassVar[tuple[str, str] | None] = None
    #: a ratio <= 0 is legitimate (the criterion is never met: opening and force +inf), e.g.
    #: Psi when the window mean of w is negative; otherwise ratio must be > 0
    ratio_may_be_nonpositive: ClassVar[bool] = False
    #: NaN marks "no root" at points that must then be non-admissible (declare a flag extra
    #: saying so); otherwise a NaN ratio is a defect and the stage refuses it
    ratio_may_be_nan: ClassVar[bool] = False
    #: optional CF text of the cube's mask and of opening/force (the paper's equation labels);
    #: empty means "derived from long_name / ratio_name" (atlas.cubes.schema)
    admissible_long_name: ClassVar[str] = ""
    opening_equation: ClassVar[str] = ""  # e.g. "eq:uous"
    force_equation: ClassVar[str] = ""  # e.g. "eq:itforce"
    #: the cube's numerics_method attribute: how the functional is computed
    numerics_method: ClassVar[str] = ""
    #: keyword options of ``kernel`` beyond the parameters (e.g. the pseudo-instantaneous IT
    #: scheme's Psi table ``psi`` and ``pseudo_span``): what a campaign may pass
    kernel_options: ClassVar[tuple[str, ...]] = ()
    #: the simulator kernel's cost per step relative to the brittle one's (campaigns submit
    #: the costliest runs first; an estimate, never a result)
    kernel_cost: ClassVar[float] = 1.0
    #: the rule behind ``required_ahead_extent`` in words, for the configuration's error line
    #: (e.g. "max(v) * max(tau) + 10")
    ahead_extent_rule: ClassVar[str] = ""

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    def parameter(self, name: str) -> Parameter:
        for p in self.parameters:
            if p.name == name:
                return p
        raise ValueError(
            f"criterion {self.name!r} has no parameter {name!r}; it has {self.parameter_names}"
        )

    def validate_grid(self, grid: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """Each declared parameter as a validated 1-D array (unknown or missing keys refused)."""
        unknown = set(grid) - set(self.parameter_names)
        if unknown:
            raise ValueError(
                f"criterion {self.name!r}: unknown parameters {sorted(unknown)}; "
                f"it takes {list(self.parameter_names)}"
            )
        out = {}
        for p in self.parameters:
            if p.name not in grid:
                raise ValueError(f"criterion {self.name!r}: missing parameter {p.name!r}")
            out[p.name] = np.atleast_1d(p.validate(grid[p.name], where=f"{self.name}: "))
        return out

    def evaluate(self, samples, grid: Mapping[str, np.ndarray]) -> Evaluation:
        """Strength ratio u_s/u0 and admissibility at one speed on the outer parameter grid."""
        raise NotImplementedError

    def evaluate_ratio(self, samples, grid: Mapping[str, np.ndarray]) -> np.ndarray:
        """The strength ratio of ``evaluate`` alone (the error estimate's coarse levels,
        atlas.analysis.accuracy): the same numbers. Default ``evaluate(...).ratio``; a
        criterion whose extras cost more than its ratio returns the ratio without them."""
        return np.asarray(self.evaluate(samples, grid).ratio, dtype=float)

    def evaluate_answer(self, samples, grid: Mapping[str, np.ndarray]) -> Evaluation:
        """The ratio and admissibility of ``evaluate`` without its extras (an answer of
        ``atlas.query``, which reports no extras): the same numbers. Default ``evaluate``; a
        criterion whose extras cost more than its answer returns it without them."""
        return self.evaluate(samples, grid)

    def required_ahead_extent(self, v_max: float, grid: Mapping[str, np.ndarray]) -> float:
        """How far ahead of the tip (lattice spacings) the stored samples must reach for this
        grid; the configuration refuses a shorter ``numerics.ahead_extent``. Default 0."""
        return 0.0

    def numerics(self, data: Mapping[str, np.ndarray], profiles) -> dict:
        """Criterion-specific ``numerics_*`` attributes of its cube (achieved error estimates,
        counts) from the assembled cube arrays ``data`` and the profiles cube. Default none."""
        return {}

    def link_demand(self, history, grid: Mapping[str, np.ndarray]) -> np.ndarray:
        """Optional: the same criterion on a horizontal link (atlas.links.strength).

        ``history`` is an ``atlas.links.strength.LinkHistory`` (the link elongation delta(eta) =
        w(eta + 1) - w(eta) over the whole line, far field included, units of u0); returns x* =
        u_h*/u0, the smallest static link strength at which no link meets the criterion, on the
        outer parameter grid. rho* = x*/ratio. The history's methods do the numerics
        (``sup_abs``, ``far_sup``, ``window_sup``, ``damage_root``, ``smoothed``).
        """
        raise LinkCriterionNotImplemented(
            f"criterion {self.name!r} defines no horizontal-link functional link_demand()"
        )

    def kernel(self, **params):
        """The simulator's kernel spec at these parameters (``atlas.criteria.kernels``: the
        protocol), or None if the criterion has none (the simulator then refuses it)."""
        return None

    def kernel_example(self):
        """The kernel at a small parameter point (each parameter's first default-grid value):
        what the compiled engine's warm-up runs; None if the criterion has no kernel."""
        point = {}
        for p in self.parameters:
            grid = p.default_grid
            point[p.name] = float(grid["values"][0] if "values" in grid else grid["start"])
        return self.kernel(**point)

    @property
    def steady_criterion(self) -> Criterion:
        """The criterion whose steady-state functional decides this one's steady states: itself,
        or, for a time-domain variant of another criterion's rule (e.g. the pseudo-instantaneous
        IT scheme), that criterion (its cube and force curves serve both)."""
        return self

    def __repr__(self) -> str:
        return f"<criterion {self.name} ({', '.join(self.parameter_names)})>"


def opening_from_ratio(ratio) -> np.ndarray:
    """u0/u_s = 1/ratio; +inf where ratio <= 0 (the criterion is never met there)."""
    r = np.asarray(ratio, dtype=float)
    positive = r > 0
    with np.errstate(divide="ignore"):
        return np.where(positive, 1.0 / np.where(positive, r, 1.0), np.inf)


def solved_max(values) -> float:
    """Largest finite value (the speeds that were solved; NaN rows are speeds without a steady
    state), NaN if none is finite."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    return float(x.max()) if x.size else math.nan


def grid_force(vv, force_ratio, factor, *, divide: bool = False) -> np.ndarray:
    """(F/(k u0)) times ``factor`` (u0/u_s), or over it with ``divide`` (the ratio u_s/u0), on
    the (speeds, parameters) grid of the API functions. ``factor`` has the speeds' and a
    parameter's size, ``force_ratio`` the speeds' shape with a last axis over the lattice's load
    components when it has several (atlas.lattices.base.Lattice.load_components). Returns
    (nv, npar) or (nv, npar, ncomp): each speed's force with its own factor (the components
    broadcast, never the speeds against each other)."""
    nv = np.atleast_1d(vv).size
    phi = np.asarray(force_ratio, dtype=float)
    several = phi.ndim > np.ndim(vv)
    f = np.asarray(factor, dtype=float).reshape(nv, -1, 1)
    phi = phi.reshape(nv, 1, -1)
    out = phi / f if divide else phi * f
    return out if several else out[..., 0]


def force_from_ratio(ratio, force_ratio) -> np.ndarray:
    """F/(k u_s) = (F/(k u0)) / ratio for each load case (paper eq:itforce, eq:TBforce).

    ``ratio`` has shape (nv, ...params); ``force_ratio`` (nv, nload); the result
    (nv, ...params, nload); +inf where ratio <= 0.
    """
    r = np.asarray(ratio, dtype=float)
    per_load = np.asarray(force_ratio, dtype=float)
    shape = (per_load.shape[0],) + (1,) * (r.ndim - 1) + (per_load.shape[1],)
    positive = (r > 0)[..., None]
    # a division, not a product with 1/ratio: the cubes' bytes predate this helper
    with np.errstate(divide="ignore"):
        quotient = per_load.reshape(shape) / np.where(positive, r[..., None], 1.0)
    return np.where(positive, quotient, np.inf)

"""The lattice protocol: what a lattice supplies and what the base derives from it.

In the manner of scipy.stats: a lattice is a subclass of ``Lattice`` (a frozen dataclass whose
fields are its parameters) that supplies its kernel pieces, and the base derives everything
else. Units: spacing 1, the reference stiffness and mass 1 (v_c = 1), speeds in units of v_c,
u normalised by the bond elongation at the tip, w(0) = w0 = 1. Derivation: docs/lattices.md
("The lattice protocol").

The kernel. Every lattice here is a set of chains (components u_a) coupled by springs, with
breakable bonds of stiffness ``bond_stiffness`` that stretch by w = sum_a e_a u_a and are intact
for eta = x - vt > 0. Its Wiener-Hopf kernel is a ratio of products of dispersion factors

    L(k) = prod_{f in numerator} f(k) / prod_{f in denominator} f(k),
    f(k) = Omega_f^2(k) - v^2 k^2,

each Omega_f^2 a dispersion branch (even, 2 pi-periodic, bounded, real on the real axis): the
numerator's are the branches of the lattice with its bonds broken, the denominator's with them
intact (L = det(broken dynamic matrix)/det(intact), see ``EquationSystem``). Real roots are where
a branch crosses the ray Omega = v k; the causality rule v k -> v k - i0 puts a positive root r
in the lower half plane (wave ahead for a denominator factor) if the branch's group velocity at
r exceeds v (f'(r) > 0), in the upper (wave behind for a numerator factor) if it is below.

What a subclass supplies (``Lattice`` below lists the signatures):

- ``name`` (class attribute, the registry name) and its parameters (dataclass fields,
  validated in ``__post_init__``, one-line ValueError naming the parameter and its range);
- ``numerator``, ``denominator``: its branches (``Branch`` objects);
- ``characteristic_speeds``: the named long-wave speeds, the first being its reference c;
- ``speed_bands``: the speed axis split into bands where a steady state exists or not, with
  the reason for each gap and, per band, the range the solver supports (``SpeedBand``);
- ``bond_stiffness`` (G0 = bond_stiffness/2, the energy of one bond at w = 1) and ``system``:
  its equations of motion (masses, springs, bonds: ``EquationSystem``), from which the solver
  derives the derivative jumps at the integers;
- ``component_numerator``: U_a = P_a(k) W+ / prod_numerator f, the regular numerator P_a of
  each component's transform (default: the one-component chain, P = -bond_stiffness);
- ``force_ratio(v, load, energy_ratio)``: the remote load of each load case;
- optionally ``tail_means`` (exact periodic means), ``grid_hints`` (measured resolution rules).

What the base derives: the speed checks and the default speed grid, the kernel and ln|L0|,
L0(0), the real roots with their sides (``atlas.lattices.roots``), G/G0 by the closed form over
the signed roots (the numerical factorisation, ``atlas.solver``, is the independent route), the
large-k tail coefficients, the label, the mapping, its JSON, hash and cube attributes.

The time-domain model for the simulator (``time_domain_model()``, ``atlas.lattices.time_domain``)
is derived from ``system`` too, so that a lattice that declares its equations is simulated; a
lattice whose equations that model does not cover overrides it.
"""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from dataclasses import dataclass, field, fields
from functools import cached_property, lru_cache
from typing import Any, ClassVar

import numpy as np

from atlas.core.validation import FAST_SPEED, MIN_SPEED, as_float_array
from atlas.lattices.time_domain import TimeDomainModel, from_equation_system

__all__ = [
    "Branch",
    "EquationSystem",
    "Lattice",
    "MIN_SPEED",
    "LOW_SPEED_FRACTION",
    "TOP_SPEED_GAP",
    "SpeedBand",
    "Spring",
    "LOAD_CASES",
]

#: MIN_SPEED (atlas.core.validation): the lowest speed of Slepyan's chain, whose branches supply
#: their complex continuation (the low-speed method of atlas.solver.wiener_hopf)
#: lowest speed, as a fraction of c, of the other lattices: without complex roots near the real
#: axis the FFT period grows like 1/d near the many tangencies of low speeds
LOW_SPEED_FRACTION = 0.02
#: the supported range ends TOP_SPEED_GAP below an acoustic band edge c: v < c (1 - TOP_SPEED_GAP).
#: Closer to c the profile's long-wave root (k ~ sqrt(c^2 - v^2)) and its wave crowd k = 0 and
#: the transform loses its 1e-6 accuracy, with an error estimate that understates it: measured
#: |w(0) - 1| at 1 - v/c = 1e-4 / 10^-4.5 / 1e-5: Slepyan's chain 2.6e-8 / 8.3e-6 / 1.2e-5,
#: chain(0.2, 0.7) 2.3e-7 / 1.0e-6 / 9.6e-6, strip(3, 2) 7.1e-9 / 7.3e-6 / 1.2e-5 (the
#: contour quadrature agrees at 1e-4 to 2.6e-8); at 1 - 1e-11, w(0) = 6e6. Speeds at or above
#: the top are refused (ValueError naming it); a lattice with another limit documents its own.
TOP_SPEED_GAP = 1e-4
#: the load cases every lattice knows (atlas.steady.loads describes them)
LOAD_CASES = ("far_field_tension", "remote_point_force", "incident_wave", "paper_eq5")


# ---------------------------------------------------------------------------------------------
# dispersion branches
# ---------------------------------------------------------------------------------------------
class Branch:
    """A dispersion branch Omega^2(k) and its factor f(k) = Omega^2(k) - v^2 k^2.

    Omega^2 is even, 2 pi-periodic, bounded and real on the real axis. A subclass supplies
    ``omega2``, ``domega2``, ``d2omega2`` (the first two derivatives in k), ``omega2_max`` and,
    for an acoustic branch (``acoustic = True``: Omega^2(0) = 0, a long wave of speed
    sqrt(Omega^2/k^2 at 0)), ``omega2_over_k2`` in a form regular at k = 0. Optional:

    - ``curvature_zeros(v)``: the zeros in [0, 2 pi) of f'' = (Omega^2)'' - 2 v^2, a periodic
      function (default: sampled on 2048 points and refined; a branch with a closed form gives
      it, see ChainBranch);
    - ``complex_ok = True`` with ``omega2`` and ``domega2`` accepting complex arguments (the
      analytic continuation): the solver then factors complex roots near the real axis out
      exactly (low speeds, small imaginary roots); without it the lattice's lowest speed is
      LOW_SPEED_FRACTION c;
    - ``derivative_key``: branches with equal keys differ by a constant (equal f', f''), so
      they share their extrema (the strip's 2N factors).
    """

    acoustic: bool = False
    complex_ok: bool = False
    omega2_max: float = math.nan

    # ---- supplied -------------------------------------------------------------------------
    def omega2(self, k):  # pragma: no cover - interface
        raise NotImplementedError

    def domega2(self, k):  # pragma: no cover - interface
        raise NotImplementedError

    def d2omega2(self, k):  # pragma: no cover - interface
        raise NotImplementedError

    def omega2_over_k2(self, k):  # pragma: no cover - interface
        raise NotImplementedError(f"{type(self).__name__} is not acoustic")

    @property
    def derivative_key(self):
        return id(self)

    def curvature_zeros(self, v: float) -> np.ndarray:
        """Zeros in [0, 2 pi) of f''(k) = (Omega^2)''(k) - 2 v^2 (sampled, then refined)."""
        # lazy: keeps scipy off this module's import
        from atlas.lattices.roots import periodic_zeros

        return periodic_zeros(lambda k: self.d2omega2(k) - 2.0 * v * v)

    # ---- derived ----------------------------------------------------------------------------
    def f(self, k, v):
        """f = Omega^2 - v^2 k^2 in the factorised form (Omega - v k)(Omega + v k), accurate
        relative to f next to its roots."""
        k = np.asarray(k, dtype=float)
        om = np.sqrt(self.omega2(k))
        return (om - v * k) * (om + v * k)

    def f_reduced(self, k, v):
        """f/k^2 for an acoustic branch (regular at 0, where it is c_f^2 - v^2), else f."""
        if not self.acoustic:
            return self.f(k, v)
        a = np.sqrt(self.omega2_over_k2(np.asarray(k, dtype=float)))
        return (a - v) * (a + v)

    def f_grid(self, k, v):
        """``f`` on the solver's FFT grid (thousands of real points): ``f`` itself here; a branch
        may give a faster form within a few ulp of it (ChainBranch: atlas.lattices.trig)."""
        return self.f(k, v)

    def f_reduced_grid(self, k, v):
        """``f_reduced`` on the solver's FFT grid (as ``f_grid``)."""
        return self.f_reduced(k, v)

    def f_complex(self, z, v):
        """f at complex z (the analytic continuation; needs complex_ok)."""
        z = np.asarray(z, dtype=complex)
        return self.omega2(z) - v * v * z * z

    def df(self, k, v):
        """f'(k) = (Omega^2)'(k) - 2 v^2 k (real or complex k)."""
        return self.domega2(k) - 2.0 * v * v * np.asarray(k)

    def d2f(self, k, v):
        return self.d2omega2(k) - 2.0 * v * v

    def group_velocity(self, k) -> np.ndarray:
        """c_g = d Omega/dk = (Omega^2)'/(2 Omega) at real k."""
        k = np.asarray(k, dtype=float)
        return self.domega2(k) / (2.0 * np.sqrt(self.omega2(k)))

    @property
    def long_wave_speed(self) -> float:
        """sqrt(Omega^2/k^2) at k = 0 (acoustic branches; nan otherwise)."""
        if not self.acoustic:
            return math.nan
        return math.sqrt(float(self.omega2_over_k2(np.zeros(1))[0]))

    @property
    def omega2_at_zero(self) -> float:
        return 0.0 if self.acoustic else float(self.omega2(np.zeros(1))[0])


# ---------------------------------------------------------------------------------------------
# speed bands
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SpeedBand:
    """An interval lo < v < hi of the speed axis (units of v_c).

    ``steady``: whether a steady state exists there; ``reason``: why not (or what limits the
    band). For a steady band, ``supported`` = (first, last) is the range the solver serves,
    first <= v < last (the low-speed limit at the bottom, a documented top speed where the
    accuracy contract fails next to an edge).
    """

    lo: float
    hi: float
    name: str
    steady: bool
    reason: str = ""
    supported: tuple[float, float] | None = None

    def __post_init__(self):
        if self.steady and self.supported is None:
            object.__setattr__(self, "supported", (self.lo, self.hi))

    def contains(self, v: float) -> bool:
        return self.lo <= v < self.hi

    @property
    def text(self) -> str:
        hi = "inf" if math.isinf(self.hi) else f"{self.hi:.6g}"
        return f"({self.lo:.6g}, {hi})"


# ---------------------------------------------------------------------------------------------
# equations of motion
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Spring:
    """A spring of stiffness ``stiffness`` joining component ``a`` at eta to component ``b`` at
    eta + ``offset`` (every site, so it is a stencil entry of the advance-delay system)."""

    a: int
    b: int
    offset: int
    stiffness: float


@dataclass(frozen=True)
class EquationSystem:
    """The advance-delay equations of the steady state, one per component u_a(eta):

        v^2 m_a u_a'' = sum over springs of their forces on a - bond_stiffness e_a H(eta) w,
        w = sum_a e_a u_a   (the bond elongation; the bonds are intact for eta > 0),

    a spring (a, b, d, k) pulling a by k [u_b(eta + d) - u_a(eta)] and b by k [u_a(eta' - d) -
    u_b(eta')]; ``ground``: stiffness of each component's unbreakable springs to the ground.
    In Fourier (U = int u e^{i k eta}) this is D(k) U = -bond_stiffness e W+,
    D = K(k) - v^2 k^2 M, so L = det D/det(D + bond_stiffness e e^T): the lattice's branches
    are the eigenvalues of M^-1 K(k) and of M^-1 (K(k) + bond_stiffness e e^T) (tested).
    """

    masses: tuple[float, ...]
    springs: tuple[Spring, ...]
    bond: tuple[float, ...]
    bond_stiffness: float
    ground: tuple[float, ...] | None = None

    @property
    def n(self) -> int:
        return len(self.masses)

    @cached_property
    def stencil(self) -> dict[int, np.ndarray]:
        """{d: S_d}: the spring forces on the components, sum_d S_d u(eta + d) (matrices)."""
        n = self.n
        out: dict[int, np.ndarray] = {}

        def add(d, i, j, val):
            out.setdefault(d, np.zeros((n, n)))[i, j] += val

        for s in self.springs:
            add(s.offset, s.a, s.b, s.stiffness)
            add(0, s.a, s.a, -s.stiffness)
            add(-s.offset, s.b, s.a, s.stiffness)
            add(0, s.b, s.b, -s.stiffness)
        for i, kg in enumerate(self.ground or ()):
            if kg:
                add(0, i, i, -kg)
        return dict(sorted(out.items()))

    @property
    def reach(self) -> int:
        """Largest spring offset."""
        return max(abs(d) for d in self.stencil)

    def dynamic_matrix(self, k: float, v: float, intact: bool) -> np.ndarray:
        """D(k) = K(k) - v^2 k^2 M (+ bond_stiffness e e^T if intact), K = -sum_d S_d e^{-ikd}."""
        K = np.zeros((self.n, self.n), dtype=complex)
        for d, S in self.stencil.items():
            K -= S * np.exp(-1j * k * d)
        D = K.real - v * v * k * k * np.diag(self.masses)
        if intact:
            e = np.asarray(self.bond, dtype=float)
            D = D + self.bond_stiffness * np.outer(e, e)
        return D

    def residuals(self, u, v: float, eta) -> np.ndarray:
        """The equations' residuals for profiles u[a](eta, derivative), shape (n, len(eta))."""
        eta = np.asarray(eta, dtype=float)
        vals = [ua(eta, 0) for ua in u]
        w = sum(e * x for e, x in zip(self.bond, vals, strict=True))
        out = []
        for a in range(self.n):
            rhs = -self.bond_stiffness * self.bond[a] * (eta > 0) * w
            for d, S in self.stencil.items():
                for b in range(self.n):
                    if S[a, b]:
                        rhs = rhs + S[a, b] * (vals[b] if d == 0 else u[b](eta + d, 0))
            out.append(v * v * self.masses[a] * u[a](eta, 2) - rhs)
        return np.array(out)

    def jump_table(self, v: float, tip_values, max_order: int) -> np.ndarray:
        """J[n, a, c + C] = [u_a^(n)](c): the jumps of every component's derivatives at the
        integers c = -C..C, C = 3 reach, orders n = 0..max_order, from differentiating the
        equations n times (u in C^1 at the tip):

            v^2 m_a [u_a^(n+2)](c) = sum_d sum_b S_d[a, b] [u_b^(n)](c + d)
                                     - bond_stiffness e_a [(H w)^(n)](c),

        [(H w)^(n)](c) = [w^(n)](c) for c > 0, 0 for c < 0 and the one-sided tip value
        w^(n)(0+) = ``tip_values[n]`` at c = 0. Where that tip value is unknown
        (n >= len(tip_values)) the jumps it sets are left out (they stay in the remainder).
        """
        # lazy: numba's import (~0.3 s) is paid by the first solve, never by the command line
        from atlas.lattices._jumps_compiled import jump_recursion

        n_c = self.n
        C = 3 * self.reach
        nc = 2 * C + 1
        op, scale_m, tip_cols, bte, bonded = self._jump_operator
        # sum_d S_d [u^(n)](c + d) and -bond e_a [w^(n)](c) at c > 0, in one product per order;
        # an unknown tip value (order >= len(tip_values)): that jump stays in the remainder
        J = np.zeros((max_order + 1, n_c * nc))
        tips = np.asarray(tip_values, dtype=float).reshape(-1)
        jump_recursion(op, scale_m / (v * v), tip_cols, bte, tips, bonded, J)
        return J.reshape(max_order + 1, n_c, nc)

    @cached_property
    def _jump_operator(self):
        """jump_table's recursion as one matrix on the flattened (component, centre) table:
        sum_d S_d (x) shift_d minus bond (e e^T) (x) diag[c > 0]; 1/m per entry; the entries
        (a, c = 0) of the tip, bond e_a there, and those with e_a != 0."""
        C = 3 * self.reach
        nc = 2 * C + 1
        op = np.zeros((self.n * nc, self.n * nc))
        for d, S in self.stencil.items():
            op += np.kron(S, np.eye(nc, k=d))  # row c reads column c + d
        e = np.asarray(self.bond, dtype=float)
        right = np.diag((np.arange(-C, C + 1) > 0).astype(float))
        op -= self.bond_stiffness * np.kron(np.outer(e, e), right)
        tip_cols = np.arange(self.n) * nc + C
        return (
            op,
            1.0 / np.repeat(np.asarray(self.masses, dtype=float), nc),
            tip_cols,
            self.bond_stiffness * e,
            tip_cols[e != 0.0],
        )


@lru_cache(maxsize=32)
def _real_roots(lattice, v: float):
    """``lattice_real_roots`` per (lattice, v), its arrays read-only (a shared result)."""
    # lazy: keeps scipy off this module's import
    from atlas.lattices.roots import lattice_real_roots

    roots = lattice_real_roots(lattice, v)
    for f in fields(roots):
        x = getattr(roots, f.name)
        if isinstance(x, np.ndarray):
            x.flags.writeable = False
    return roots


# ---------------------------------------------------------------------------------------------
# the lattice
# ---------------------------------------------------------------------------------------------
class Lattice:
    """A lattice: the base of every lattice class (see the module docstring).

    Subclasses are frozen dataclasses whose fields are the parameters (hashable: a lattice is
    part of the solver's cache key), with a class attribute ``name``.
    """

    name: ClassVar[str] = ""
    #: one-line description of each parameter and its valid range (the error messages)
    parameter_text: ClassVar[dict[str, str]] = {}
    #: names of the components u_a (rows, chains), in the order of ``system``
    components: ClassVar[tuple[str, ...]] = ("u",)
    #: names of the load components (several forces, e.g. one per chain); () for one force
    load_components: ClassVar[tuple[str, ...]] = ()
    #: the load cases of ``force_ratio``
    load_cases: ClassVar[tuple[str, ...]] = LOAD_CASES
    #: parameters a mapping must give (the others take their defaults)
    required: ClassVar[tuple[str, ...]] = ()

    # ---- supplied by the subclass -----------------------------------------------------------
    @property
    def numerator(self) -> tuple[Branch, ...]:  # pragma: no cover - interface
        raise NotImplementedError

    @property
    def denominator(self) -> tuple[Branch, ...]:  # pragma: no cover - interface
        raise NotImplementedError

    @property
    def characteristic_speeds(self) -> dict[str, float]:  # pragma: no cover - interface
        raise NotImplementedError

    @property
    def speed_bands(self) -> tuple[SpeedBand, ...]:  # pragma: no cover - interface
        raise NotImplementedError

    @property
    def bond_stiffness(self) -> float:  # pragma: no cover - interface
        raise NotImplementedError

    @property
    def system(self) -> EquationSystem:  # pragma: no cover - interface
        raise NotImplementedError

    def force_ratio(self, v, load: str, energy_ratio):  # pragma: no cover - interface
        """Remote load over k w0 of ``load`` for a steady crack at ``v`` with G/G0 =
        ``energy_ratio``: an array of v's shape, with a last axis over ``load_components`` when
        the lattice has several loads."""
        raise NotImplementedError

    def component_numerator(self, a: int, k, v: float):
        """P_a(k) with U_a(k) = P_a(k) W+(k)/prod_numerator f(k), real or complex k.

        Default: the chain, one component with w = u: U = W+ (1 - 1/L) = W+ (h - g)/h and
        g - h = bond_stiffness, so P = -bond_stiffness."""
        return np.asarray(-self.bond_stiffness)  # a constant: broadcasts against k

    def component_far_field(self, a: int, v: float) -> float:
        """mu2_a = lim k^2 U_a/W+ at k -> 0 (U_a ~ mu2_a W+/k^2: the far field behind).

        Default: the component is w, U = W+ (1 - 1/L) ~ -W+/(L0(0) k^2)."""
        return -1.0 / self.L0_at_zero(v)

    def tail_means(self) -> tuple[float, ...]:
        """<sum_f e_f Omega_f^(2m)>, m = 1..4, the means over a period (e = +1 numerator, -1
        denominator). Default: 64 equispaced points, exact for trigonometric polynomials of
        degree < 64 (the sum is one for every lattice here, though a branch alone need not be)."""
        k = np.arange(64) * (2.0 * np.pi / 64)
        om = [(e, b.omega2(k)) for b, e in self.factors]
        return tuple(float(np.mean(sum(e * o**m for e, o in om))) for m in range(1, 5))

    def grid_hints(self, v: float) -> dict[str, float]:
        """Measured resolution rules of this lattice (keys of atlas.solver.wiener_hopf._grid:
        nyquist_factor, xi_min_factor, decay_factor, decay_min_distance); default none."""
        return {}

    @property
    def complex_ok(self) -> bool:
        """Every branch supplies its complex continuation (the low-speed method applies)."""
        return all(b.complex_ok for b, _ in self.factors)

    # ---- identity ---------------------------------------------------------------------------
    @property
    def parameters(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}  # type: ignore[arg-type]

    @property
    def label(self) -> str:
        """e.g. ``chain(gamma=0.1, beta=1)``."""
        args = ", ".join(f"{k}={_fmt(v)}" for k, v in self.parameters.items())
        return f"{self.name}({args})"

    def to_mapping(self) -> dict[str, Any]:
        """{"name": ..., every parameter}: the one mapping behind the configuration, its hash,
        the cube attribute ``atlas_lattice`` and read_cube's identity check."""
        return {"name": self.name, **self.parameters}

    @classmethod
    def check_keys(cls, mapping, others: str = "") -> None:
        """A mapping of parameters for this lattice (a "name" key, if any, is the caller's):
        keys among its parameters (unknown keys named with every valid one, and ``others``, the
        registry's list of the other lattices), the required ones present."""
        if not isinstance(mapping, dict):
            raise ValueError(f"lattice must be a table {{name = ..., parameters}}; got {mapping!r}")
        valid = ("name", *cls.parameter_names())
        unknown = sorted(set(mapping) - set(valid))
        if unknown:
            raise ValueError(
                f"lattice: unknown keys {unknown} for {cls.name} (valid: {', '.join(valid)}"
                f"{others})"
            )
        missing = [k for k in cls.required if k not in mapping]
        if missing:
            raise ValueError(
                f"lattice: {cls.name} needs {', '.join(missing)} "
                f"({'; '.join(cls.parameter_text.get(k, k) for k in missing)})"
            )

    @classmethod
    def from_mapping(cls, mapping) -> Lattice:
        """The inverse of ``to_mapping`` (validated; missing parameters take their defaults,
        unknown keys are refused naming the valid ones)."""
        if isinstance(mapping, dict) and mapping.get("name", cls.name) != cls.name:
            raise ValueError(f"lattice name {mapping.get('name')!r} is not {cls.name!r}")
        cls.check_keys(mapping)
        return cls(**{k: val for k, val in mapping.items() if k != "name"})

    @classmethod
    def parameter_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))  # type: ignore[arg-type]

    def to_json(self) -> str:
        return json.dumps(self.to_mapping(), sort_keys=True, separators=(",", ":"))

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.to_json().encode()).hexdigest()

    def cube_attributes(self) -> dict[str, Any]:
        """Global attributes of every cube built on this lattice: ``atlas_lattice`` (the
        mapping as JSON, read back by lattice_from_mapping), its label, reference speed and
        each parameter as ``lattice_<name>`` (for readers of the file)."""
        out: dict[str, Any] = {
            "atlas_lattice": self.to_json(),
            "lattice_name": self.name,
            "lattice_label": self.label,
            "lattice_c": self.c,
        }
        for key, val in self.parameters.items():
            out[f"lattice_{key}"] = int(val) if isinstance(val, (bool, np.bool_)) else val
        return out

    # ---- speeds -----------------------------------------------------------------------------
    @property
    def c(self) -> float:
        """The reference speed: the first characteristic speed (v/c in the cubes)."""
        return float(next(iter(self.characteristic_speeds.values())))

    @property
    def steady_bands(self) -> tuple[SpeedBand, ...]:
        return tuple(b for b in self.speed_bands if b.steady)

    @property
    def low_speed_limit(self) -> float:
        """Lowest supported speed (the bottom of the first steady band)."""
        return float(self.steady_bands[0].supported[0])

    @property
    def top_speed(self) -> float:
        """Speeds at or above it are refused (the top of the last steady band)."""
        return float(self.steady_bands[-1].supported[1])

    def band(self, v: float) -> SpeedBand | None:
        for b in self.speed_bands:
            if b.contains(v):
                return b
        return None

    def speed_problem(self, v, name: str = "v") -> str | None:
        """Why ``v`` cannot be solved on this lattice (one line), or None."""
        try:
            x = float(v)
        except (TypeError, ValueError):
            return f"{name} must be a real number (units of v_c); got {v!r}"
        if not math.isfinite(x) or x <= 0.0:
            return (
                f"{name} = {x} is not a positive finite speed (units of v_c) of {self.label}; "
                f"supported: {self.supported_text(name)}"
            )
        band = self.band(x)
        if x < self.low_speed_limit:
            return (
                f"{name} = {x} is below the low-speed limit {self.low_speed_limit:g} of "
                f"{self.label} (units of v_c); supported: {self.supported_text(name)}"
            )
        if x >= self.top_speed:
            if band is not None and band.steady:  # inside the band, above the supported top
                above = (
                    f" (between it and the band's edge {band.hi:.10g} the solver cannot meet "
                    "its 1e-6 accuracy)"
                )
            else:
                above = "" if band is None else f" ({band.reason})"
            return (
                f"{name} = {x} is at or above the top speed {self.top_speed:.10g} of "
                f"{self.label}{above}; supported: {self.supported_text(name)}"
            )
        if band is None or not band.steady:
            return (
                f"{name} = {x} lies in the band {band.name} {band.text} of {self.label} where no "
                f"steady state exists ({band.reason}); supported: {self.supported_text(name)}"
            )
        lo, hi = band.supported
        if not lo <= x < hi:
            return (
                f"{name} = {x} is outside the supported range [{lo:.10g}, {hi:.10g}) of the "
                f"{band.name} band of {self.label} ({band.reason}); supported: "
                f"{self.supported_text(name)}"
            )
        return None

    def supported_text(self, name: str = "v") -> str:
        parts = [
            f"{b.supported[0]:.10g} <= {name} < {b.supported[1]:.10g}" for b in self.steady_bands
        ]
        return " or ".join(parts)

    def check_speed(self, v, name: str = "v") -> float:
        """One speed for this lattice (ValueError in one line naming the band otherwise)."""
        arr = self.check_speeds(v, name)
        if arr.ndim != 0:
            raise ValueError(f"{name} must be a single speed (a scalar), got shape {arr.shape}")
        return float(arr)

    def check_speeds(self, v, name: str = "v") -> np.ndarray:
        """Speeds for this lattice: a real array (0-d or 1-D), each in a band where a steady
        state exists and inside the lattice's supported range; checked before any work."""

        arr = as_float_array(v, name)
        for x in np.atleast_1d(arr):
            problem = self.speed_problem(x, name)
            if problem is not None:
                raise ValueError(problem)
        near = [x for x in np.atleast_1d(arr) if x > FAST_SPEED * self.band(x).hi]
        if near:
            warnings.warn(
                f"{name} = {near[0]} above {FAST_SPEED} of its band's edge c = "
                f"{self.band(near[0]).hi:g}: the profile's scale 1/(c - v) makes the transform "
                "expensive; accuracy is still checked",
                RuntimeWarning,
                stacklevel=3,
            )
        return arr

    def steady_exists(self, v) -> np.ndarray:
        """True where ``v`` lies in a band with a steady state (units of v_c)."""
        vv = np.asarray(v, dtype=float)
        out = [bool(b is not None and b.steady) for b in map(self.band, np.atleast_1d(vv))]
        return np.array(out).reshape(vv.shape)

    def default_speed_grid(self) -> dict[str, Any]:
        """The speed grid of a configuration that gives no [grid.v] (a GridSpec mapping): each
        steady band (lo, hi) from lo + 0.02 (hi - lo) to hi - 0.02 (hi - lo) in steps of
        0.001 (hi - lo), inside its supported range (Slepyan's chain: 0.02, 0.021, ..., 0.98).
        One band whose points are all supported: {start, stop, step}; else explicit values."""
        out = []
        for b in self.steady_bands:
            width = b.hi - b.lo
            # the configuration rounds grids to 12 decimals: ends rounded inwards stay supported
            start = math.ceil((b.lo + 0.02 * width) * 1e12) / 1e12
            stop = math.floor((b.hi - 0.02 * width) * 1e12) / 1e12
            step = 0.001 * width
            n = round((stop - start) / step)
            x = np.round(start + step * np.arange(n + 1), 12)
            lo, hi = b.supported
            keep = x[(x >= lo) & (x < hi)]
            out.append(({"start": start, "stop": stop, "step": step}, keep, keep.size == x.size))
        if len(out) == 1 and out[0][2]:
            return out[0][0]
        return {"values": [float(x) for _, keep, _ in out for x in keep]}

    # ---- the kernel ----------------------------------------------------------------------
    @cached_property
    def factors(self) -> tuple[tuple[Branch, int], ...]:
        """(branch, e) for every factor: e = +1 numerator, -1 denominator."""
        out = tuple((b, 1) for b in self.numerator) + tuple((b, -1) for b in self.denominator)
        acoustic = sum(e for b, e in out if b.acoustic)
        if acoustic != 1 or sum(e for _, e in out) != 0:
            raise ValueError(
                f"{type(self).__name__}: the kernel needs as many numerator as denominator "
                f"factors and a net double zero at k = 0 (sum of e over acoustic branches = 1); "
                f"got {acoustic}"
            )
        return out

    def kernel(self, k, v: float) -> np.ndarray:
        """L(k) on the real axis (no causal limit: real values)."""
        k = np.asarray(k, dtype=float)
        out = np.ones(k.shape)
        for b, e in self.factors:
            f = b.f(k, v)
            out = out * f if e > 0 else out / f
        return out

    def log_abs_L0(self, xi, v: float, grid: bool = False) -> np.ndarray:
        """ln|L0| = ln|L (1 + k^2)/k^2| = sum_f e_f ln|f_reduced| + ln(1 + k^2) (``grid``: with
        the branches' grid forms, ``Branch.f_reduced_grid``)."""
        xi = np.asarray(xi, dtype=float)
        out = np.log1p(xi * xi)
        for b, e in self.factors:
            f = b.f_reduced_grid(xi, v) if grid else b.f_reduced(xi, v)
            out = out + e * np.log(np.abs(f))
        return out

    def L0_at_zero(self, v: float) -> float:
        """L0(0) = prod_f f_reduced(0)^e (positive in a band with a steady state)."""
        out = 1.0
        for b, e in self.factors:
            f0 = float(b.f_reduced(np.zeros(1), v)[0])
            out = out * f0 if e > 0 else out / f0
        return out

    def root_bound(self, v: float) -> float:
        """Every real root lies below sqrt(max Omega^2)/v."""
        return math.sqrt(max(b.omega2_max for b, _ in self.factors)) / v

    def tail_coefficient(self, m: int, v: float) -> float:
        """Non-oscillating k^-2m coefficient of ln|L0| - ln(1 + k^2):
        -<sum_f e_f Omega_f^(2m)>/(m v^2m) (from ln|1 - Omega^2/(v k)^2|)."""
        return -self._tail_means[m - 1] / (m * v ** (2 * m))

    @cached_property
    def _tail_means(self) -> tuple[float, ...]:
        return tuple(self.tail_means())

    # ---- roots and G/G0 -----------------------------------------------------------------------
    def real_roots(self, v: float):
        """Positive real roots of every factor with their causality sides
        (atlas.lattices.roots.LatticeRoots; read-only arrays, remembered for the last speeds:
        one solve and the G/G0 of each load case at that speed share one root search)."""
        return _real_roots(self, float(v))

    def energy_ratio(self, v: float) -> float:
        """G/G0 = L0+(0)/L0-(0) = exp[(2/pi) int_0^inf Arg L/xi dxi] in closed form: with the
        causal rule Arg L = pi (#negative numerator factors - #negative denominator factors),
        so ln(G/G0) = 2 sum_roots e sign(f'(r)) ln r (docs/lattices.md)."""
        r = self.real_roots(float(v))
        return float(np.exp(2.0 * np.sum(r.e * (-r.side) * np.log(r.r))))

    # ---- components ----------------------------------------------------------------------------
    def component_index(self, component) -> int:
        """0-based index of ``component`` (a name or a 1-based position)."""
        if isinstance(component, str):
            if component in self.components:
                return self.components.index(component)
        elif isinstance(component, (int, np.integer)) and not isinstance(component, bool):
            if 1 <= component <= len(self.components):
                return int(component) - 1
        raise ValueError(
            f"component must be one of {list(self.components)} or a position 1..."
            f"{len(self.components)} of {self.label}; got {component!r}"
        )

    def w_numerator(self, k, v: float):
        """P_w = sum_a e_a P_a: W = P_w W+/prod_numerator f (the bond elongation)."""
        out = 0.0
        for a, ea in enumerate(self.system.bond):
            if ea:
                out = out + ea * self.component_numerator(a, k, v)
        return out

    @property
    def G0(self) -> float:
        """Energy of one bond at its critical elongation w0 = 1: bond_stiffness/2."""
        return 0.5 * self.bond_stiffness

    def time_domain_model(self) -> TimeDomainModel:
        """The simulator's model of this lattice, from its equations of motion (``system``;
        ``atlas.lattices.time_domain.from_equation_system``): its rows, their springs, the
        breakable bond and how each load case acts on the rows (one force per row when the
        lattice has several ``load_components``). A lattice whose equations that model does
        not cover overrides this."""
        return from_equation_system(
            self.system, label=self.label, several_forces=bool(self.load_components)
        )


def _fmt(val) -> str:
    return f"{val:g}" if isinstance(val, float) else str(val)


def field_doc(**kw):
    """A dataclass field with metadata (kept for subclasses that document their parameters)."""
    return field(**kw)
